//! Mesh loaders: OBJ (tobj), STL binary and ASCII (stl_io), PLY (our own reader, `ply.rs`).
use super::error::ObjectError;
use super::mesh::Mesh;
use super::ply;
use super::validate::{validate_raw, LoadReport};
use nalgebra::Point3;
use std::path::Path;

/// File extensions [`load_mesh`] understands (lower case; matched case-insensitively).
pub const SUPPORTED_EXTENSIONS: [&str; 3] = ["obj", "stl", "ply"];

/// Loads and validates a mesh file (see [`load_mesh_with_report`]).
pub fn load_mesh(path: impl AsRef<Path>) -> Result<Mesh, ObjectError> {
    load_mesh_with_report(path).map(|(mesh, _)| mesh)
}

/// Loads an OBJ, STL or PLY file in the file's own units, welds duplicate vertices, drops
/// degenerate faces and reports what it found. Errors name the file and the problem.
pub fn load_mesh_with_report(path: impl AsRef<Path>) -> Result<(Mesh, LoadReport), ObjectError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !SUPPORTED_EXTENSIONS.contains(&ext.as_str()) {
        return Err(ObjectError::UnsupportedExtension { file, ext });
    }
    let bytes = read_bytes(path, &file)?;
    let (vertices, faces) = match ext.as_str() {
        "obj" => read_obj(&file, &bytes)?,
        "stl" => read_stl(&file, &bytes)?,
        _ => ply::read_ply(&bytes).map_err(|reason| ObjectError::Unreadable {
            file: file.clone(),
            reason,
        })?,
    };
    validate_raw(&file, vertices, faces)
}

type Raw = (Vec<Point3<f64>>, Vec<[i64; 3]>);

/// The bytes of `path` (named `file` in errors): a missing file and an unreadable one get
/// their own errors.
fn read_bytes(path: &Path, file: &str) -> Result<Vec<u8>, ObjectError> {
    if !path.exists() {
        return Err(ObjectError::NotFound { file: file.into() });
    }
    std::fs::read(path).map_err(|e| ObjectError::Unreadable {
        file: file.into(),
        reason: e.to_string(),
    })
}

fn read_obj(file: &str, bytes: &[u8]) -> Result<Raw, ObjectError> {
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for (_, v, f) in obj_models(file, bytes)? {
        let base = vertices.len() as i64;
        vertices.extend(v);
        faces.extend(f.into_iter().map(|f| f.map(|i| i + base)));
    }
    Ok((vertices, faces))
}

/// The models tobj reads from an OBJ file: (name, vertices, faces with model-local indices).
fn obj_models(
    file: &str,
    bytes: &[u8],
) -> Result<Vec<(String, Vec<Point3<f64>>, Vec<[i64; 3]>)>, ObjectError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::Cursor::new(bytes);
    // Materials are irrelevant here: never open .mtl files.
    let (models, _) = match tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    }) {
        Ok(r) => r,
        Err(tobj::LoadError::FaceVertexOutOfBounds) => {
            if let Some((face, index, vertices)) = obj_bad_index(bytes) {
                return Err(ObjectError::FaceIndexOutOfRange {
                    file: file.into(),
                    face,
                    index,
                    vertices,
                });
            }
            return Err(ObjectError::Unreadable {
                file: file.into(),
                reason: "a face vertex index is out of bounds".into(),
            });
        }
        Err(e) => {
            return Err(ObjectError::Unreadable {
                file: file.into(),
                reason: format!("invalid OBJ: {e}"),
            })
        }
    };
    Ok(models
        .into_iter()
        .map(|m| {
            let vertices = m
                .mesh
                .positions
                .chunks_exact(3)
                .map(|p| Point3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .collect();
            let faces = m
                .mesh
                .indices
                .chunks_exact(3)
                .map(|f| [f[0] as i64, f[1] as i64, f[2] as i64])
                .collect();
            (m.name, vertices, faces)
        })
        .collect())
}

/// Finds the first OBJ face corner that refers to a missing vertex: (face, 0-based index,
/// vertex count). Only used to explain tobj's out-of-bounds error.
fn obj_bad_index(bytes: &[u8]) -> Option<(usize, i64, usize)> {
    let text = String::from_utf8_lossy(bytes);
    let (mut nv, mut face) = (0usize, 0usize);
    let total = text
        .lines()
        .filter(|l| l.trim_start().starts_with("v "))
        .count();
    for line in text.lines() {
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => nv += 1,
            Some("f") => {
                for t in tok {
                    let i: i64 = t.split('/').next()?.parse().ok()?;
                    let i0 = if i < 0 { nv as i64 + i } else { i - 1 };
                    if i0 < 0 || i0 as usize >= total {
                        return Some((face, i0, total));
                    }
                }
                face += 1;
            }
            _ => {}
        }
    }
    None
}

fn read_stl(file: &str, bytes: &[u8]) -> Result<Raw, ObjectError> {
    let unreadable = |reason: String| ObjectError::Unreadable {
        file: file.into(),
        reason,
    };
    // stl_io takes any file it cannot parse as ASCII for binary: check the binary size first.
    let looks_ascii = bytes.len() >= 5
        && bytes[..5].eq_ignore_ascii_case(b"solid")
        && std::str::from_utf8(&bytes[..bytes.len().min(512)]).is_ok();
    if !looks_ascii {
        if bytes.len() < 84 {
            return Err(unreadable(format!(
                "binary STL too short: {} bytes, the header alone is 84",
                bytes.len()
            )));
        }
        let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
        let expected = 84 + 50 * n;
        if bytes.len() < expected {
            return Err(unreadable(format!("binary STL truncated: header says {n} triangles ({expected} bytes) but the file has {} bytes", bytes.len())));
        }
    }
    let mut cursor = std::io::Cursor::new(bytes);
    let mesh =
        stl_io::read_stl(&mut cursor).map_err(|e| unreadable(format!("invalid STL: {e}")))?;
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Point3::new(v.0[0] as f64, v.0[1] as f64, v.0[2] as f64))
        .collect();
    let faces = mesh
        .faces
        .iter()
        .map(|f| f.vertices.map(|i| i as i64))
        .collect();
    Ok((vertices, faces))
}

/// The objects (`o`) and groups (`g`) of an OBJ file, each as its own validated mesh, in file
/// order; parts with no face are skipped. A file without `o`/`g` lines is one part. Used for
/// collision files that hold a whole convex decomposition (`o convex_0`, `o convex_1`, …, as
/// pybullet's and V-HACD's exports write them), where each part is one convex piece.
pub fn load_obj_parts(path: impl AsRef<Path>) -> Result<Vec<(String, Mesh)>, ObjectError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let bytes = read_bytes(path, &file)?;
    let models = obj_models(&file, &bytes)?;
    let mut parts = Vec::new();
    for (k, (name, vertices, faces)) in models.into_iter().enumerate() {
        if faces.is_empty() {
            continue;
        }
        let label = if name.is_empty() || name == "unnamed_object" {
            format!("part {k}")
        } else {
            name
        };
        let (mesh, _) = validate_raw(&format!("{file} ({label})"), vertices, faces)?;
        parts.push((label, mesh));
    }
    if parts.is_empty() {
        return Err(ObjectError::Empty {
            file,
            vertices: 0,
            faces: 0,
        });
    }
    Ok(parts)
}
