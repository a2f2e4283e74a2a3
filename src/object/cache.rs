//! On-disk cache files: content keyed by a sha256 of the inputs, written to a temporary file
//! and renamed (a killed run leaves no partial file), with a trailing sha256 checksum so a
//! corrupt file is detected and rebuilt.
use super::error::ObjectError;
use super::mesh::Mesh;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Hex sha256 of the concatenated parts.
pub(crate) fn key(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The mesh as bytes (vertices then faces, little endian), for keys.
pub(crate) fn mesh_bytes(mesh: &Mesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(mesh.vertices.len() * 24 + mesh.faces.len() * 12);
    for v in &mesh.vertices {
        for c in v.iter() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in &mesh.faces {
        for i in f {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

/// The cache file for `kind` and `key` in `dir`.
pub(crate) fn path(dir: &Path, kind: &str, key: &str) -> PathBuf {
    dir.join(format!("{kind}-{}.bin", &key[..32]))
}

/// Reads a cache file; `None` when missing, truncated or corrupt.
pub(crate) fn read(path: &Path) -> Option<Vec<u8>> {
    let mut bytes = std::fs::read(path).ok()?;
    if bytes.len() < 32 {
        return None;
    }
    let sum = bytes.split_off(bytes.len() - 32);
    (Sha256::digest(&bytes).as_slice() == sum.as_slice()).then_some(bytes)
}

/// Writes `payload` and its checksum atomically (temporary file in the same folder, then rename).
pub(crate) fn write(path: &Path, payload: &[u8]) -> Result<(), ObjectError> {
    let fail = |e: std::io::Error| ObjectError::Cache {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(fail)?;
    }
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let tmp = path.with_extension(format!("tmp.{}.{nonce}", std::process::id()));
    let mut data = payload.to_vec();
    data.extend_from_slice(&Sha256::digest(payload));
    std::fs::write(&tmp, &data).map_err(fail)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail(e)
    })
}
