//! The signed distance grid on disk: keyed by the mesh and the grid parameters.
use super::cache;
use super::error::ObjectError;
use super::mesh::Mesh;
use super::sdf::{SdfGrid, SdfParams, SignStats};
use nalgebra::Point3;
use std::path::Path;

const MAGIC: &[u8; 8] = b"DGSDF001";
const MAGIC_CONVEX: &[u8; 8] = b"DGSDFCX1";

/// Builds the grid, or reads it from `cache_dir` when an intact copy for the same mesh and
/// parameters is there (then writes it for next time). Returns the grid and whether it came
/// from the cache.
pub fn sdf_cached(
    mesh: &Mesh,
    params: &SdfParams,
    cache_dir: Option<&Path>,
) -> Result<(SdfGrid, bool), ObjectError> {
    let Some(dir) = cache_dir else {
        return Ok((SdfGrid::build(mesh, params), false));
    };
    let key = cache::key(&[
        MAGIC,
        &cache::mesh_bytes(mesh),
        &serde_json::to_vec(params).expect("plain data"),
    ]);
    let path = cache::path(dir, "sdf", &key);
    if let Some(grid) = cache::read(&path).and_then(|b| decode(&b)) {
        return Ok((grid, true));
    }
    let grid = SdfGrid::build(mesh, params);
    cache::write(&path, &encode(&grid))?;
    Ok((grid, false))
}

/// [`SdfGrid::build_convex_union`] of `pieces`, cached like [`sdf_cached`] (keyed by every
/// piece and the parameters).
pub fn convex_sdf_cached(
    pieces: &[Mesh],
    params: &SdfParams,
    cache_dir: Option<&Path>,
) -> Result<(SdfGrid, bool), ObjectError> {
    let Some(dir) = cache_dir else {
        return Ok((SdfGrid::build_convex_union(pieces, params), false));
    };
    let mut parts: Vec<Vec<u8>> = vec![
        MAGIC_CONVEX.to_vec(),
        serde_json::to_vec(params).expect("plain data"),
    ];
    parts.extend(pieces.iter().map(cache::mesh_bytes));
    let refs: Vec<&[u8]> = parts.iter().map(|p| p.as_slice()).collect();
    let path = cache::path(dir, "sdf", &cache::key(&refs));
    if let Some(grid) = cache::read(&path).and_then(|b| decode(&b)) {
        return Ok((grid, true));
    }
    let grid = SdfGrid::build_convex_union(pieces, params);
    cache::write(&path, &encode(&grid))?;
    Ok((grid, false))
}

fn encode(g: &SdfGrid) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    for n in g.dims() {
        out.extend_from_slice(&(n as u64).to_le_bytes());
    }
    for c in g.origin().iter().chain([g.voxel()].iter()) {
        out.extend_from_slice(&c.to_le_bytes());
    }
    for s in [g.stats.by_normal, g.stats.by_winding, g.stats.flooded] {
        out.extend_from_slice(&(s as u64).to_le_bytes());
    }
    for v in g.values() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

fn decode(b: &[u8]) -> Option<SdfGrid> {
    let header = 8 + 3 * 8 + 4 * 8 + 3 * 8;
    if b.len() < header || &b[..8] != MAGIC {
        return None;
    }
    let u = |i: usize| u64::from_le_bytes(b[8 + 8 * i..16 + 8 * i].try_into().unwrap());
    let f = |i: usize| f64::from_le_bytes(b[8 + 8 * i..16 + 8 * i].try_into().unwrap());
    let dims = [u(0) as usize, u(1) as usize, u(2) as usize];
    let origin = Point3::new(f(3), f(4), f(5));
    let stats = SignStats {
        by_normal: u(7) as usize,
        by_winding: u(8) as usize,
        flooded: u(9) as usize,
    };
    let values: Vec<f32> = b[header..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    SdfGrid::from_parts(origin, f(6), dims, values, stats)
}
