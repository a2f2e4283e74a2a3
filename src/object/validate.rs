//! Checks on a freshly read mesh: empty, non-finite coordinates, indices out of range,
//! degenerate faces (dropped and counted).
use super::error::ObjectError;
use super::mesh::{Mesh, Topology};
use nalgebra::Point3;

/// What loading found and fixed.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LoadReport {
    /// Vertices after welding duplicates.
    pub vertices: usize,
    /// Faces kept.
    pub faces: usize,
    /// Degenerate faces dropped (a repeated vertex, or zero area).
    pub degenerate_dropped: usize,
    /// Edge statistics of the kept faces (holes, non-manifold edges).
    pub topology: Topology,
}

/// A face is degenerate when twice its area is below this fraction of its longest edge
/// squared (a needle with sine of angle under 1e-9: zero area up to f32 rounding) or it
/// repeats a vertex.
pub const DEGENERATE_SINE: f64 = 1e-9;

/// Degenerate faces are an error when more than this fraction of the mesh is degenerate.
pub const MAX_DEGENERATE_FRACTION: f64 = 0.5;

/// Is this triangle degenerate (see [`DEGENERATE_SINE`])?
pub fn is_degenerate(mesh: &Mesh, f: usize) -> bool {
    let [a, b, c] = mesh.faces[f];
    if a == b || b == c || a == c {
        return true;
    }
    let [pa, pb, pc] = mesh.triangle(f);
    let longest = (pb - pa)
        .norm_squared()
        .max((pc - pb).norm_squared())
        .max((pa - pc).norm_squared());
    mesh.face_cross(f).norm() <= DEGENERATE_SINE * longest
}

/// Validates raw loader output (indices still signed, as files may hold anything).
pub fn validate_raw(
    file: &str,
    vertices: Vec<Point3<f64>>,
    faces: Vec<[i64; 3]>,
) -> Result<(Mesh, LoadReport), ObjectError> {
    let n = vertices.len();
    let mut out = Vec::with_capacity(faces.len());
    for (fi, f) in faces.iter().enumerate() {
        for &i in f {
            if i < 0 || i as usize >= n {
                if n == 0 {
                    break;
                }
                return Err(ObjectError::FaceIndexOutOfRange {
                    file: file.into(),
                    face: fi,
                    index: i,
                    vertices: n,
                });
            }
        }
        out.push(f.map(|i| i as u32));
    }
    validate_mesh(file, Mesh::new(vertices, out))
}

/// Validates a mesh: non-empty, finite, indices in range; welds duplicate vertices and drops
/// degenerate faces, failing when none (or fewer than half) are left.
pub fn validate_mesh(file: &str, mesh: Mesh) -> Result<(Mesh, LoadReport), ObjectError> {
    let (nv, nf) = (mesh.vertices.len(), mesh.faces.len());
    if nv == 0 || nf == 0 {
        return Err(ObjectError::Empty {
            file: file.into(),
            vertices: nv,
            faces: nf,
        });
    }
    if let Some((index, v)) = mesh
        .vertices
        .iter()
        .enumerate()
        .find(|(_, v)| !v.coords.iter().all(|c| c.is_finite()))
    {
        return Err(ObjectError::NonFiniteVertex {
            file: file.into(),
            index,
            x: v.x,
            y: v.y,
            z: v.z,
        });
    }
    for (fi, f) in mesh.faces.iter().enumerate() {
        if let Some(&i) = f.iter().find(|&&i| i as usize >= nv) {
            return Err(ObjectError::FaceIndexOutOfRange {
                file: file.into(),
                face: fi,
                index: i as i64,
                vertices: nv,
            });
        }
    }
    let welded = mesh.welded();
    let keep: Vec<[u32; 3]> = (0..welded.faces.len())
        .filter(|&f| !is_degenerate(&welded, f))
        .map(|f| welded.faces[f])
        .collect();
    let degenerate = nf - keep.len();
    if keep.is_empty() || degenerate as f64 > MAX_DEGENERATE_FRACTION * nf as f64 {
        return Err(ObjectError::Degenerate {
            file: file.into(),
            degenerate,
            faces: nf,
            left: keep.len(),
        });
    }
    let mesh = Mesh::new(welded.vertices, keep).welded();
    let report = LoadReport {
        vertices: mesh.vertices.len(),
        faces: mesh.faces.len(),
        degenerate_dropped: degenerate,
        topology: mesh.topology(),
    };
    Ok((mesh, report))
}
