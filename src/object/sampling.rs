//! Surface samples: area-weighted random points (deterministic from a seed), thinned to an
//! even spread by farthest-point sampling, each with its outward normal.
use super::mesh::Mesh;
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};

/// A point on the surface and the outward unit normal there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Position, object frame, metres.
    pub position: Point3<f64>,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
}

/// Default number of surface points (as DexGraspNet / BimanGrasp).
pub const DEFAULT_SURFACE_POINTS: usize = 2000;

/// Draws `n · oversample` points uniformly by area (ChaCha8 seeded with `seed`), then keeps
/// `n` of them by farthest-point sampling. Normals are the face normals (outward for an
/// oriented mesh). Returns all candidates when there are fewer than `n`.
pub fn sample_surface(mesh: &Mesh, n: usize, oversample: usize, seed: u64) -> Vec<SurfacePoint> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut cumulative = Vec::with_capacity(mesh.faces.len());
    let mut total = 0.0;
    for f in 0..mesh.faces.len() {
        total += mesh.face_cross(f).norm();
        cumulative.push(total);
    }
    let m = n.saturating_mul(oversample.max(1));
    let candidates: Vec<SurfacePoint> = (0..m)
        .map(|_| {
            let r = rng.random::<f64>() * total;
            let f = cumulative
                .partition_point(|&c| c < r)
                .min(mesh.faces.len() - 1);
            let [a, b, c] = mesh.triangle(f);
            let (mut u, mut v): (f64, f64) = (rng.random(), rng.random());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let normal = mesh
                .face_cross(f)
                .try_normalize(0.0)
                .unwrap_or_else(Vector3::z);
            SurfacePoint {
                position: a + (b - a) * u + (c - a) * v,
                normal,
            }
        })
        .collect();
    farthest_points(&candidates, n)
}

/// Greedy farthest-point subset of `n` points, starting from the first.
fn farthest_points(points: &[SurfacePoint], n: usize) -> Vec<SurfacePoint> {
    let positions: Vec<Point3<f64>> = points.iter().map(|p| p.position).collect();
    farthest_point_indices(&positions, n)
        .into_iter()
        .map(|i| points[i])
        .collect()
}

/// Indices of a greedy farthest-point subset of at most `n` of `points`, starting from the
/// first: each next point is the one farthest from those already kept (deterministic;
/// spreads the kept points evenly). All indices, in order, when there are at most `n`.
pub(crate) fn farthest_point_indices(points: &[Point3<f64>], n: usize) -> Vec<usize> {
    if points.len() <= n {
        return (0..points.len()).collect();
    }
    let mut nearest = vec![f64::INFINITY; points.len()];
    let mut chosen = Vec::with_capacity(n);
    let mut next = 0;
    for _ in 0..n {
        chosen.push(next);
        let p = points[next];
        let mut best = (0.0, 0);
        for (i, q) in points.iter().enumerate() {
            nearest[i] = nearest[i].min((q - p).norm_squared());
            if nearest[i] > best.0 {
                best = (nearest[i], i);
            }
        }
        next = best.1;
    }
    chosen
}
