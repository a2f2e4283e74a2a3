//! Errors of the object module: every message names the file (or embedded object), the
//! problem, and the fix where there is one.
use std::path::PathBuf;

/// What went wrong while loading or preparing an object.
///
/// `file` is the path of the mesh file, or `embedded:<name>` / the caller's name for a mesh
/// passed in memory.
#[derive(Debug, thiserror::Error)]
pub enum ObjectError {
    /// The mesh file does not exist.
    #[error("{file}: mesh file not found (check the path; it is resolved relative to the current directory)")]
    NotFound { file: String },

    /// The file's extension is not one we can read.
    #[error("{file}: unsupported mesh format {ext:?}; supported extensions are .obj, .stl, .ply (any case)")]
    UnsupportedExtension { file: String, ext: String },

    /// The file exists but could not be read or parsed.
    #[error("{file}: cannot read mesh ({reason})")]
    Unreadable { file: String, reason: String },

    /// The mesh has no vertices or no faces.
    #[error("{file}: empty mesh: {vertices} vertices, {faces} faces (a mesh needs at least one triangle)")]
    Empty {
        file: String,
        vertices: usize,
        faces: usize,
    },

    /// A vertex coordinate is NaN or infinite.
    #[error("{file}: vertex {index} has a non-finite coordinate ({x}, {y}, {z}); fix or remove that vertex")]
    NonFiniteVertex {
        file: String,
        index: usize,
        x: f64,
        y: f64,
        z: f64,
    },

    /// A face refers to a vertex that does not exist.
    #[error("{file}: face {face} refers to vertex {index}, but the mesh has only {vertices} vertices (indices 0..{vertices})")]
    FaceIndexOutOfRange {
        file: String,
        face: usize,
        index: i64,
        vertices: usize,
    },

    /// Too many faces are degenerate (zero area or a repeated vertex).
    #[error("{file}: {degenerate} of {faces} faces are degenerate (zero area or a repeated vertex), leaving {left}; the mesh is unusable, re-export or repair it")]
    Degenerate {
        file: String,
        degenerate: usize,
        faces: usize,
        left: usize,
    },

    /// The mesh is far larger than a graspable object: most likely not in metres.
    #[error("{file}: bounding-box diagonal is {diagonal:.3} (over 1 m): the mesh looks like it is in millimetres; say so with Units::Millimetres (CLI: --units mm) or normalise it with Scaling::Normalized (CLI: --scaling normalized)")]
    LooksLikeMillimetres { file: String, diagonal: f64 },

    /// An option value is out of range.
    #[error("{file}: invalid option: {reason}")]
    InvalidOption { file: String, reason: String },

    /// The convex decomposition failed.
    #[error("object {name:?}: convex decomposition failed: {reason}")]
    Decomposition { name: String, reason: String },

    /// An object URDF (DexGraspNet/BimanGrasp layout) cannot be used: it does not parse,
    /// a piece is missing or unreadable, or no mesh is beside it.
    #[error("{file}: cannot use this object URDF: {reason}")]
    Urdf { file: String, reason: String },

    /// A collision piece listed in an object URDF is not convex.
    #[error("{file}: collision piece of {urdf} is not convex: vertices lie up to {excess:.3e} on both sides of one of its face planes (tolerance {tol:.1e}, file units); the simulator collides each piece's convex hull, so a concave piece would be filled in. Fix: decompose the mesh again (CoACD) or split this piece into convex ones and list them in the URDF")]
    NonConvexPiece {
        file: String,
        urdf: String,
        excess: f64,
        tol: f64,
    },

    /// A cache file could not be written (a corrupt cache file is rebuilt, not an error).
    #[error("{}: cannot write object cache ({reason}); check that the cache directory is writable or choose another", path.display())]
    Cache { path: PathBuf, reason: String },
}
