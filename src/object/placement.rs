//! Units, centring and scaling: how file coordinates become the object frame.
use super::error::ObjectError;
use super::mesh::Mesh;
use nalgebra::{Point3, Vector3};

/// The unit of the coordinates in a mesh file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Units {
    /// Metres (YCB, most robotics assets).
    #[default]
    Metres,
    /// Centimetres.
    Centimetres,
    /// Millimetres (CAD exports, 3D printing).
    Millimetres,
}

impl Units {
    /// Metres per file unit.
    pub fn to_metres(self) -> f64 {
        match self {
            Units::Metres => 1.0,
            Units::Centimetres => 0.01,
            Units::Millimetres => 0.001,
        }
    }
}

/// How the object is sized after centring.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Scaling {
    /// Keep the file's size (converted to metres by [`Units`]).
    Metric,
    /// As BimanGrasp: the largest vertex radius becomes `scale / 1.03` metres (normalised to
    /// radius 1/1.03, then multiplied by `scale`; their "large" objects use 0.15–0.17).
    Normalized {
        /// The scale factor applied to the normalised mesh.
        scale: f64,
    },
    /// As the processed objects of DexGraspNet and BimanGrasp, whose meshes are normalised
    /// already: the file's coordinates times `scale` (their loaders multiply by it; BimanGrasp's
    /// large objects 0.15–0.17, DexGraspNet 0.06–0.15), centred like the others.
    Factor {
        /// The factor applied to the file's coordinates.
        scale: f64,
    },
}

/// Diagonal above which a metric mesh is taken for millimetres, metres.
pub const MAX_METRIC_DIAGONAL: f64 = 1.0;

/// The transform applied to the file's coordinates: `p_object = scale · p_file + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Uniform scale (units and normalisation together).
    pub scale: f64,
    /// Translation after scaling, metres (minus the scaled bounding-box centre).
    pub offset: Vector3<f64>,
}

impl Placement {
    /// Maps a point from file to object coordinates.
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(p.coords * self.scale + self.offset)
    }
}

/// Centres `mesh` at its bounding-box centre and scales it in place; returns the transform.
/// A metric mesh in [`Units::Metres`] with a diagonal over 1 m is refused as probably
/// millimetres.
pub fn place(
    file: &str,
    mesh: &mut Mesh,
    units: Units,
    scaling: Scaling,
) -> Result<Placement, ObjectError> {
    let unit = units.to_metres();
    let bounds = mesh.bounds();
    let center = bounds.center().coords;
    let scale = match scaling {
        Scaling::Metric => {
            let diagonal = bounds.diagonal() * unit;
            if units == Units::Metres && diagonal > MAX_METRIC_DIAGONAL {
                return Err(ObjectError::LooksLikeMillimetres {
                    file: file.into(),
                    diagonal,
                });
            }
            unit
        }
        Scaling::Factor { scale } => {
            if !(scale > 0.0 && scale.is_finite()) {
                return Err(ObjectError::InvalidOption {
                    file: file.into(),
                    reason: format!("scale factor must be positive and finite, got {scale}"),
                });
            }
            scale * unit
        }
        Scaling::Normalized { scale } => {
            if !(scale > 0.0 && scale.is_finite()) {
                return Err(ObjectError::InvalidOption {
                    file: file.into(),
                    reason: format!("normalised scale must be positive and finite, got {scale}"),
                });
            }
            let radius = mesh
                .vertices
                .iter()
                .map(|v| (v.coords - center).norm())
                .fold(0.0, f64::max);
            scale / (1.03 * radius)
        }
    };
    let placement = Placement {
        scale,
        offset: -center * scale,
    };
    mesh.transform(placement.scale, &placement.offset);
    Ok(placement)
}
