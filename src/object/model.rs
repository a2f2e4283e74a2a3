//! The object model: a prepared mesh with its signed distance grid, surface samples and
//! (on first use) convex pieces.
use super::convex::{decompose, ConvexDecomposition, ConvexParams, PieceSource};
use super::embedded::{embedded, EMBEDDED_NAMES};
use super::error::ObjectError;
use super::io::load_mesh_with_report;
use super::mesh::{Bounds, Mesh};
use super::placement::{place, Placement, Scaling, Units};
use super::sampling::{sample_surface, SurfacePoint, DEFAULT_SURFACE_POINTS};
use super::sdf::{SdfGrid, SdfParams};
use super::sdf_cache::{convex_sdf_cached, sdf_cached};
use super::urdf;
use super::validate::{validate_mesh, LoadReport};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Where an object's mesh comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectSource {
    /// A mesh file (OBJ, STL, PLY).
    File(PathBuf),
    /// One of the embedded objects ([`EMBEDDED_NAMES`]).
    Embedded(String),
    /// A mesh handed over in memory.
    Memory,
    /// An object URDF of the DexGraspNet/BimanGrasp layout (`coacd/coacd.urdf`): its mesh
    /// for the grid, its collision pieces instead of a decomposition.
    Urdf(PathBuf),
}

/// Where an object came from and how it was sized: enough to load the same object again.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectRef {
    /// A mesh path, an object URDF (`…/coacd/coacd.urdf`) or `embedded:<name>` (as
    /// [`ObjectInput::parse`] reads it).
    pub input: String,
    pub scaling: Scaling,
    pub units: Units,
}

impl ObjectRef {
    /// How an object given as `input` (a path, an embedded name or `embedded:<name>`) is
    /// recorded in result files so it can be loaded again: embedded objects as
    /// `embedded:<name>`, paths as given (relative to the working directory, so result files
    /// stay portable).
    pub fn of(input: &str, scaling: Scaling, units: Units) -> Self {
        let input = match ObjectInput::parse(input) {
            ObjectInput::Embedded(n) => format!("embedded:{n}"),
            _ => input.to_string(),
        };
        ObjectRef {
            input,
            scaling,
            units,
        }
    }
}

/// What to load: a file, an embedded object, or a mesh already in memory.
#[derive(Debug, Clone)]
pub enum ObjectInput {
    /// A mesh file.
    File(PathBuf),
    /// An embedded object by name.
    Embedded(String),
    /// A mesh in memory (validated like a file).
    Mesh(Mesh),
    /// An object URDF of the DexGraspNet/BimanGrasp layout ([`super::urdf`]).
    Urdf(PathBuf),
}

impl ObjectInput {
    /// `embedded:<name>` or a bare embedded name selects an embedded object; a `.urdf` file
    /// or a folder holding `coacd/coacd.urdf` (or `urdf/coacd.urdf`) an object of the
    /// DexGraspNet/BimanGrasp layout; anything else is a mesh path.
    pub fn parse(s: &str) -> ObjectInput {
        let name = s.strip_prefix("embedded:").unwrap_or(s);
        if EMBEDDED_NAMES.contains(&name) {
            return ObjectInput::Embedded(name.into());
        }
        let path = std::path::Path::new(s);
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
        {
            return ObjectInput::Urdf(path.into());
        }
        if path.is_dir() {
            if let Some(u) = urdf::find_urdf(path) {
                return ObjectInput::Urdf(u);
            }
        }
        ObjectInput::File(s.into())
    }
}

impl ObjectInput {
    /// The name reports use for this input: the embedded name or the file stem.
    pub fn default_name(&self) -> String {
        match self {
            ObjectInput::Embedded(n) => n.clone(),
            ObjectInput::File(p) => p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string()),
            ObjectInput::Mesh(_) => "mesh".into(),
            ObjectInput::Urdf(p) => urdf::object_name(p),
        }
    }
}

impl From<PathBuf> for ObjectInput {
    fn from(p: PathBuf) -> Self {
        ObjectInput::File(p)
    }
}
impl From<&std::path::Path> for ObjectInput {
    fn from(p: &std::path::Path) -> Self {
        ObjectInput::File(p.into())
    }
}
impl From<Mesh> for ObjectInput {
    fn from(m: Mesh) -> Self {
        ObjectInput::Mesh(m)
    }
}

/// Settings for preparing an object.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectOptions {
    /// Where grids and decompositions are cached (`None`: always compute).
    pub cache_dir: Option<PathBuf>,
    /// Units of the file's coordinates (used with [`Scaling::Metric`]).
    pub units: Units,
    /// Signed distance grid layout.
    pub sdf: SdfParams,
    /// Number of surface points (default 2000).
    pub n_surface: usize,
    /// Candidates drawn per kept surface point before farthest-point thinning (default 10).
    pub oversample: usize,
    /// Seed of the surface sampler.
    pub seed: u64,
    /// Convex decomposition settings.
    pub convex: ConvexParams,
}

impl Default for ObjectOptions {
    fn default() -> Self {
        ObjectOptions {
            cache_dir: None,
            units: Units::Metres,
            sdf: SdfParams::default(),
            n_surface: DEFAULT_SURFACE_POINTS,
            oversample: 10,
            seed: 0,
            convex: ConvexParams::default(),
        }
    }
}

/// A prepared object, in its own frame (bounding-box centre at the origin, metres).
///
/// The mesh, grid and surface points are computed by [`ObjectModel::load`]; the convex
/// pieces only on the first call of [`ObjectModel::convex`] (the optimiser never needs them).
#[derive(Debug)]
pub struct ObjectModel {
    /// Name used in reports and errors.
    pub name: String,
    /// Where the mesh came from.
    pub source: ObjectSource,
    /// The centred, scaled mesh.
    pub mesh: Mesh,
    /// What loading found (degenerate faces dropped, holes).
    pub report: LoadReport,
    /// File coordinates → object frame.
    pub placement: Placement,
    /// How the object was sized.
    pub scaling: Scaling,
    /// Bounding box in the object frame.
    pub bounds: Bounds,
    /// Signed distance grid (positive outside).
    pub sdf: SdfGrid,
    /// Whether the grid came from the cache.
    pub sdf_from_cache: bool,
    /// Evenly spread surface points with outward normals.
    pub surface: Vec<SurfacePoint>,
    convex_params: ConvexParams,
    cache_dir: Option<PathBuf>,
    convex: OnceLock<ConvexDecomposition>,
    collision_sdf: OnceLock<SdfGrid>,
    sdf_params: SdfParams,
}

/// A mesh read, validated, centred and scaled: the first half of [`ObjectModel::load`],
/// for callers that need the geometry but not the signed distance grid (scene export).
#[derive(Debug, Clone)]
pub struct PreparedMesh {
    /// Where the mesh came from.
    pub source: ObjectSource,
    /// How errors name it (`path` or `embedded:name`).
    pub file: String,
    /// The centred, scaled mesh.
    pub mesh: Mesh,
    /// What loading found.
    pub report: LoadReport,
    /// File coordinates → object frame.
    pub placement: Placement,
    /// The collision pieces an object URDF lists, placed like the mesh (`None`: the mesh is
    /// decomposed, [`PreparedMesh::convex`]).
    pub collision: Option<ConvexDecomposition>,
}

impl PreparedMesh {
    /// Reads and validates the mesh of `input` (named `name` when in memory), then centres
    /// and scales it.
    pub fn load(
        input: impl Into<ObjectInput>,
        name: &str,
        scaling: Scaling,
        units: Units,
    ) -> Result<PreparedMesh, ObjectError> {
        let mut pieces = None;
        let (source, file, mesh, report) = match input.into() {
            ObjectInput::Urdf(path) => {
                let u = urdf::read(&path)?;
                let file = path.display().to_string();
                let (mesh, report, mesh_name) = match &u.mesh {
                    urdf::ObjectMesh::File(m) => {
                        let (mesh, report) = load_mesh_with_report(m)?;
                        (mesh, report, m.display().to_string())
                    }
                    urdf::ObjectMesh::Pieces => {
                        let hulls: Vec<Mesh> = u.pieces.iter().map(|(_, m)| m.clone()).collect();
                        let (mesh, report) = validate_mesh(&file, urdf::pieces_surface(&hulls))?;
                        (mesh, report, format!("{file} (its collision pieces)"))
                    }
                };
                let diagonal = mesh.bounds().diagonal() * units.to_metres();
                if scaling == Scaling::Metric && diagonal > super::placement::MAX_METRIC_DIAGONAL {
                    return Err(ObjectError::InvalidOption {
                        file,
                        reason: format!(
                            "its mesh {} spans {diagonal:.3} m: DexGraspNet/BimanGrasp meshes are normalised, give the scale as their loaders do: --scaling factor --scale 0.16 (BimanGrasp's large objects 0.15–0.17, DexGraspNet 0.06–0.15)",
                            mesh_name
                        ),
                    });
                }
                pieces = Some(u.pieces);
                (ObjectSource::Urdf(path), file, mesh, report)
            }
            ObjectInput::File(path) => {
                let (mesh, report) = load_mesh_with_report(&path)?;
                let file = path.display().to_string();
                (ObjectSource::File(path), file, mesh, report)
            }
            ObjectInput::Embedded(n) => {
                let file = format!("embedded:{n}");
                let mesh = embedded(&n).ok_or_else(|| ObjectError::NotFound {
                    file: format!("{file} (embedded objects: {})", EMBEDDED_NAMES.join(", ")),
                })?;
                let (mesh, report) = validate_mesh(&file, mesh)?;
                (ObjectSource::Embedded(n), file, mesh, report)
            }
            ObjectInput::Mesh(m) => {
                let file = format!("{name} (in memory)");
                let (mesh, report) = validate_mesh(&file, m)?;
                (ObjectSource::Memory, file, mesh, report)
            }
        };
        let mut mesh = mesh;
        let placement = place(&file, &mut mesh, units, scaling)?;
        let collision = pieces.map(|pieces| {
            let files = pieces.iter().map(|(f, _)| f.clone()).collect();
            let pieces = pieces
                .into_iter()
                .map(|(_, mut m)| {
                    m.transform(placement.scale, &placement.offset);
                    m
                })
                .collect();
            ConvexDecomposition {
                pieces,
                from_cache: false,
                dropped: 0,
                source: PieceSource::Urdf {
                    urdf: file.clone(),
                    files,
                },
            }
        });
        Ok(PreparedMesh {
            source,
            file,
            mesh,
            report,
            placement,
            collision,
        })
    }

    /// The convex pieces the simulator and the energy collide: the URDF's pieces for an object
    /// URDF, else the mesh's decomposition ([`decompose`], cached in `cache_dir`).
    pub fn convex(
        &self,
        name: &str,
        params: &ConvexParams,
        cache_dir: Option<&std::path::Path>,
    ) -> Result<ConvexDecomposition, ObjectError> {
        match &self.collision {
            Some(c) => Ok(c.clone()),
            None => decompose(&self.mesh, name, params, cache_dir),
        }
    }
}

impl ObjectModel {
    /// Loads, validates, centres and scales the mesh, then builds (or reads from the cache)
    /// its signed distance grid and samples its surface.
    pub fn load(
        input: impl Into<ObjectInput>,
        name: &str,
        scaling: Scaling,
        options: &ObjectOptions,
    ) -> Result<ObjectModel, ObjectError> {
        let PreparedMesh {
            source,
            file,
            mesh,
            report,
            placement,
            collision,
        } = PreparedMesh::load(input, name, scaling, options.units)?;
        if options.n_surface == 0 {
            return Err(ObjectError::InvalidOption {
                file,
                reason: "n_surface must be at least 1".into(),
            });
        }
        if !(options.sdf.voxel > 0.0 && options.sdf.voxel.is_finite()) {
            return Err(ObjectError::InvalidOption {
                file,
                reason: format!("grid voxel must be positive, got {}", options.sdf.voxel),
            });
        }
        let (sdf, sdf_from_cache) = sdf_cached(&mesh, &options.sdf, options.cache_dir.as_deref())?;
        let mut surface =
            sample_surface(&mesh, options.n_surface, options.oversample, options.seed);
        // Trust the grid's sign over the face orientation of a scan.
        for s in &mut surface {
            if sdf.query(&s.position).1.dot(&s.normal) < 0.0 {
                s.normal = -s.normal;
            }
        }
        Ok(ObjectModel {
            name: name.into(),
            source,
            bounds: mesh.bounds(),
            mesh,
            report,
            placement,
            scaling,
            sdf,
            sdf_from_cache,
            surface,
            convex_params: options.convex,
            cache_dir: options.cache_dir.clone(),
            convex: collision.map(OnceLock::from).unwrap_or_default(),
            collision_sdf: OnceLock::new(),
            sdf_params: options.sdf,
        })
    }

    /// The convex pieces: an object URDF's own pieces, or the mesh decomposed (or read from
    /// the cache) on the first call.
    pub fn convex(&self) -> Result<&ConvexDecomposition, ObjectError> {
        if let Some(c) = self.convex.get() {
            return Ok(c);
        }
        let c = decompose(
            &self.mesh,
            &self.name,
            &self.convex_params,
            self.cache_dir.as_deref(),
        )?;
        Ok(self.convex.get_or_init(|| c))
    }

    /// The signed distance grid of what the simulator collides: the union of the convex
    /// pieces ([`SdfGrid::build_convex_union`], same layout parameters as [`ObjectModel::sdf`]),
    /// built (or read from the cache) on the first call.
    pub fn collision_sdf(&self) -> Result<&SdfGrid, ObjectError> {
        if let Some(g) = self.collision_sdf.get() {
            return Ok(g);
        }
        let pieces = &self.convex()?.pieces;
        let (g, _) = convex_sdf_cached(pieces, &self.sdf_params, self.cache_dir.as_deref())?;
        Ok(self.collision_sdf.get_or_init(|| g))
    }
}
