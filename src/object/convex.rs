//! Convex decomposition for MuJoCo collision: parry3d's VHACD, one convex hull mesh a piece,
//! capped in count and vertex number, slivers dropped, cached on disk.
use super::cache;
use super::error::ObjectError;
use super::mesh::Mesh;
use nalgebra::Point3;
use parry3d_f64::transformation::vhacd::{VHACDParameters, VHACD};
use std::path::Path;

/// Decomposition settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvexParams {
    /// VHACD voxel resolution along the longest axis (default 64).
    pub resolution: u32,
    /// Largest number of pieces VHACD may produce (default 48).
    pub max_pieces: u32,
    /// Vertex cap per hull (MuJoCo meshes stay small; default 200).
    pub max_hull_vertices: usize,
    /// Pieces with less than this fraction of the total hull volume are dropped (default 1e-3).
    pub min_volume_fraction: f64,
}

impl Default for ConvexParams {
    fn default() -> Self {
        ConvexParams {
            resolution: 64,
            max_pieces: 48,
            max_hull_vertices: 200,
            min_volume_fraction: 1e-3,
        }
    }
}

/// The convex pieces of an object, each a closed outward convex hull in the object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexDecomposition {
    /// The hulls.
    pub pieces: Vec<Mesh>,
    /// Whether they were read from the cache rather than computed.
    pub from_cache: bool,
    /// Pieces dropped as slivers.
    pub dropped: usize,
    /// Where the pieces come from.
    pub source: PieceSource,
}

/// Where an object's convex pieces come from (the run's tables say which each object used).
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PieceSource {
    /// Our decomposition of the mesh (parry3d's VHACD).
    #[default]
    Vhacd,
    /// The collision meshes an object URDF lists (DexGraspNet/BimanGrasp's CoACD pieces).
    Urdf {
        /// The URDF file.
        urdf: String,
        /// The piece files as the URDF names them, in its order.
        files: Vec<String>,
    },
}

impl PieceSource {
    /// One line for the tables: `VHACD (N pieces)` or `coacd.urdf: a.obj, b.obj`.
    pub fn describe(&self, count: usize) -> String {
        match self {
            PieceSource::Vhacd => format!("VHACD of the mesh ({count} pieces)"),
            PieceSource::Urdf { urdf, files } => {
                format!("{urdf}: {} pieces ({})", files.len(), files.join(", "))
            }
        }
    }
}

const MAGIC: &[u8; 8] = b"DGCVX001";

/// Decomposes `mesh` (named `name` in errors), reading and writing `cache_dir` when given.
pub fn decompose(
    mesh: &Mesh,
    name: &str,
    params: &ConvexParams,
    cache_dir: Option<&Path>,
) -> Result<ConvexDecomposition, ObjectError> {
    let path = cache_dir.map(|dir| {
        cache::path(
            dir,
            "convex",
            &cache::key(&[
                MAGIC,
                &cache::mesh_bytes(mesh),
                &serde_json::to_vec(params).expect("plain data"),
            ]),
        )
    });
    if let Some(path) = &path {
        if let Some(pieces) = cache::read(path).and_then(|b| decode(&b)) {
            return Ok(ConvexDecomposition {
                pieces,
                from_cache: true,
                dropped: 0,
                source: PieceSource::Vhacd,
            });
        }
    }
    let (pieces, dropped) = compute(mesh, name, params)?;
    if let Some(path) = &path {
        cache::write(path, &encode(&pieces))?;
    }
    Ok(ConvexDecomposition {
        pieces,
        from_cache: false,
        dropped,
        source: PieceSource::Vhacd,
    })
}

fn compute(
    mesh: &Mesh,
    name: &str,
    params: &ConvexParams,
) -> Result<(Vec<Mesh>, usize), ObjectError> {
    let fail = |reason: String| ObjectError::Decomposition {
        name: name.into(),
        reason,
    };
    if params.resolution < 8 || params.max_pieces == 0 || params.max_hull_vertices < 4 {
        return Err(fail(format!(
            "invalid parameters {params:?} (resolution ≥ 8, max_pieces ≥ 1, max_hull_vertices ≥ 4)"
        )));
    }
    let vhacd_params = VHACDParameters {
        resolution: params.resolution,
        max_convex_hulls: params.max_pieces,
        ..Default::default()
    };
    let hulls = std::panic::catch_unwind(|| {
        let d = VHACD::decompose(&vhacd_params, &mesh.vertices, &mesh.faces, true);
        d.compute_exact_convex_hulls(&mesh.vertices, &mesh.faces)
    })
    .map_err(|_| fail("VHACD panicked (is the mesh degenerate or flat?)".into()))?;
    let mut pieces: Vec<(Mesh, f64)> = hulls
        .into_iter()
        .filter(|(v, f)| v.len() >= 4 && !f.is_empty())
        .map(|(v, f)| {
            let hull = cap_vertices(Mesh::new(v, f), params.max_hull_vertices);
            let vol = hull.signed_volume();
            (hull, vol)
        })
        .collect();
    let total: f64 = pieces.iter().map(|(_, v)| v.abs()).sum();
    let before = pieces.len();
    pieces.retain(|(_, v)| v.abs() > params.min_volume_fraction * total && v.abs() > 0.0);
    let dropped = before - pieces.len();
    if pieces.is_empty() {
        return Err(fail(
            "no convex piece with a positive volume (is the mesh flat or open everywhere?)".into(),
        ));
    }
    Ok((
        pieces
            .into_iter()
            .map(|(mut m, v)| {
                if v < 0.0 {
                    m.flip();
                }
                m
            })
            .collect(),
        dropped,
    ))
}

/// Keeps at most `max` hull vertices (farthest-point subset) and re-hulls.
fn cap_vertices(hull: Mesh, max: usize) -> Mesh {
    if hull.vertices.len() <= max {
        return hull;
    }
    let keep: Vec<Point3<f64>> = super::sampling::farthest_point_indices(&hull.vertices, max)
        .into_iter()
        .map(|i| hull.vertices[i])
        .collect();
    let (v, f) = parry3d_f64::transformation::convex_hull(&keep);
    Mesh::new(v, f)
}

/// Binary layout: magic, piece count, then per piece vertex and face counts, vertices
/// (f64 LE), faces (u32 LE). Exact, unlike a decimal text round trip.
fn encode(pieces: &[Mesh]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend((pieces.len() as u64).to_le_bytes());
    for m in pieces {
        out.extend((m.vertices.len() as u64).to_le_bytes());
        out.extend((m.faces.len() as u64).to_le_bytes());
        m.vertices
            .iter()
            .flat_map(|p| p.iter().copied())
            .for_each(|c| out.extend(c.to_le_bytes()));
        m.faces
            .iter()
            .flatten()
            .for_each(|i| out.extend(i.to_le_bytes()));
    }
    out
}

fn decode(b: &[u8]) -> Option<Vec<Mesh>> {
    let mut at = 0;
    let mut take = |n: usize| -> Option<&[u8]> {
        let s = b.get(at..at + n)?;
        at += n;
        Some(s)
    };
    if take(8)? != MAGIC {
        return None;
    }
    let count = |s: &[u8]| u64::from_le_bytes(s.try_into().unwrap()) as usize;
    let pieces = count(take(8)?);
    let mut out = Vec::with_capacity(pieces.min(4096));
    for _ in 0..pieces {
        let (nv, nf) = (count(take(8)?), count(take(8)?));
        let v = take(nv.checked_mul(24)?)?;
        let f = take(nf.checked_mul(12)?)?;
        let vertices = v
            .chunks_exact(24)
            .map(|c| {
                Point3::from(std::array::from_fn(|k| {
                    f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap())
                }))
            })
            .collect();
        let faces = f
            .chunks_exact(12)
            .map(|c| {
                std::array::from_fn(|k| u32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
            })
            .collect();
        out.push(Mesh::new(vertices, faces));
    }
    Some(out)
}
