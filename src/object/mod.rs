//! Objects: meshes (OBJ/STL/PLY) validated with clear errors, centred and scaled; a signed
//! distance grid (positive outside, gradient = outward normal) robust to open scans; evenly
//! spread surface samples; convex pieces for MuJoCo (decomposed, or read from an object URDF
//! of the DexGraspNet/BimanGrasp layout, [`urdf`]); embedded default objects. Grids and
//! decompositions are cached on disk.
mod cache;
mod convex;
mod discover;
mod embedded;
mod error;
mod field;
mod io;
mod mesh;
mod model;
mod placement;
mod planning;
mod ply;
mod procedural;
mod pseudo_normal;
mod sampling;
mod sdf;
mod sdf_cache;
pub mod urdf;
mod validate;
mod winding;

pub(crate) use cache::mesh_bytes;
pub use convex::{decompose, ConvexDecomposition, ConvexParams, PieceSource};
pub use discover::{discover, FoundObject};
pub use embedded::{embedded, embedded_objects, EMBEDDED_NAMES};
pub use error::ObjectError;
pub(crate) use field::unit_or_zero;
pub use field::{FieldSample, ObjectField, SphereField};
pub use io::{load_mesh, load_mesh_with_report, SUPPORTED_EXTENSIONS};
pub use mesh::{Bounds, Mesh, Topology};
pub use model::{ObjectInput, ObjectModel, ObjectOptions, ObjectRef, ObjectSource, PreparedMesh};
pub use placement::{place, Placement, Scaling, Units, MAX_METRIC_DIAGONAL};
pub use planning::PlanningObject;
pub use ply::point_cloud_ply;
pub use procedural::{procedural_shape, SHAPE_KINDS};
pub(crate) use sampling::farthest_point_indices;
pub use sampling::{sample_surface, SurfacePoint, DEFAULT_SURFACE_POINTS};
pub(crate) use sdf::extend_past_box;
pub use sdf::{SdfGrid, SdfParams, SignStats};
pub use sdf_cache::{convex_sdf_cached, sdf_cached};
pub use validate::{
    is_degenerate, validate_mesh, LoadReport, DEGENERATE_SINE, MAX_DEGENERATE_FRACTION,
};
pub use winding::{exact_distance, winding_number};
