//! A procedural family of training objects: boxes, cylinders, capsules, ellipsoids,
//! superquadrics, convex hulls of random points, rings (a hole) and cups with a handle,
//! each with its proportions drawn from a seeded stream. They are what the diffusion
//! sampler learns from beside the YCB objects outside DexYCB (`pipeline shapes` writes
//! them as OBJ files); runs size them like any mesh (`--scaling normalized`), so only
//! their proportions matter. Every shape is closed and outward-oriented.
use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

use super::embedded::{cuboid, cup_with_handle, icosphere, lathe};
use super::mesh::Mesh;

/// The kinds of the family, in the order shape `i` cycles through (`i mod 8`).
pub const SHAPE_KINDS: [&str; 8] = [
    "box",
    "cylinder",
    "capsule",
    "ellipsoid",
    "superquadric",
    "hull",
    "ring",
    "cup",
];

/// Shape `index` of the family under `seed`: its name (`shape_<index>_<kind>`) and mesh, in
/// metres (about 0.1–0.3 m across). The same seed and index give the same mesh.
pub fn procedural_shape(seed: u64, index: usize) -> (String, Mesh) {
    let kind = SHAPE_KINDS[index % SHAPE_KINDS.len()];
    let mut h = Sha256::new();
    h.update(b"dualgrasp/shapes");
    h.update(seed.to_le_bytes());
    h.update((index as u64).to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(h.finalize().into());
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let l = u(0.12, 0.3);
    let mesh = match kind {
        "box" => cuboid(l * u(0.2, 1.0), l * u(0.2, 1.0), l),
        "cylinder" => {
            let r = l * u(0.12, 0.5);
            lathe(&[(0.0, 0.0), (r, 0.0), (r, l), (0.0, l)], 40, |_, _| false).0
        }
        "capsule" => {
            let r = l * u(0.12, 0.35);
            let mut profile = vec![(0.0, 0.0)];
            let n = 8;
            for k in 1..=n {
                let a = -PI / 2.0 + PI / 2.0 * k as f64 / n as f64;
                profile.push((r * a.cos(), r + r * a.sin()));
            }
            for k in 0..=n {
                let a = PI / 2.0 * k as f64 / n as f64;
                profile.push((r * a.cos(), l - r + r * a.sin()));
            }
            profile.pop();
            profile.push((0.0, l));
            lathe(&profile, 32, |_, _| false).0
        }
        "ellipsoid" => scaled_sphere(
            Vector3::new(l * u(0.15, 0.5), l * u(0.15, 0.5), l / 2.0),
            2.0,
        ),
        "superquadric" => {
            let p = u(1.3, 6.0);
            scaled_sphere(Vector3::new(l * u(0.15, 0.5), l * u(0.15, 0.5), l / 2.0), p)
        }
        "hull" => {
            let n = 10 + (u(0.0, 1.0) * 30.0) as usize;
            let half = Vector3::new(l * u(0.15, 0.5), l * u(0.15, 0.5), l / 2.0);
            let points: Vec<Point3<f64>> = (0..n)
                .map(|_| {
                    Point3::new(
                        half.x * u(-1.0, 1.0),
                        half.y * u(-1.0, 1.0),
                        half.z * u(-1.0, 1.0),
                    )
                })
                .collect();
            super::urdf::convex_hull_mesh(&points)
                .unwrap_or_else(|| cuboid(2.0 * half.x, 2.0 * half.y, 2.0 * half.z))
        }
        "ring" => {
            let major = l / 2.0;
            torus(major, major * u(0.15, 0.45), 40, 16)
        }
        "cup" => {
            let r = l * u(0.15, 0.35);
            cup_with_handle(r, l * u(0.6, 1.0), 0.12 * r, 0.15 * r, 0.35 * r)
        }
        _ => unreachable!("every kind is listed"),
    };
    (format!("shape_{index:04}_{kind}"), mesh)
}

/// The unit icosphere pushed out along each direction to the superellipsoid
/// |x/a|^p + |y/b|^p + |z/c|^p = 1 (p = 2: an ellipsoid; large p: a rounded box). Star-shaped
/// about the centre, so the mapped sphere stays a closed, outward-oriented mesh.
fn scaled_sphere(half: Vector3<f64>, p: f64) -> Mesh {
    let mut mesh = icosphere(1.0, 3);
    for v in &mut mesh.vertices {
        let d = v.coords;
        let s = ((d.x / half.x).abs().powf(p)
            + (d.y / half.y).abs().powf(p)
            + (d.z / half.z).abs().powf(p))
        .powf(-1.0 / p);
        *v = Point3::from(d * s);
    }
    mesh
}

/// A torus about z: `major` radius to the tube's centre, `minor` the tube's radius.
fn torus(major: f64, minor: f64, around: usize, tube: usize) -> Mesh {
    let mut vertices = Vec::with_capacity(around * tube);
    for i in 0..around {
        let a = 2.0 * PI * i as f64 / around as f64;
        for j in 0..tube {
            let b = 2.0 * PI * j as f64 / tube as f64;
            let r = major + minor * b.cos();
            vertices.push(Point3::new(r * a.cos(), r * a.sin(), minor * b.sin()));
        }
    }
    let id = |i: usize, j: usize| ((i % around) * tube + j % tube) as u32;
    let mut faces = Vec::with_capacity(2 * around * tube);
    for i in 0..around {
        for j in 0..tube {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    let mut mesh = Mesh::new(vertices, faces);
    if mesh.signed_volume() < 0.0 {
        mesh.flip();
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_is_closed_outward_and_deterministic() {
        for i in 0..16 {
            let (name, mesh) = procedural_shape(3, i);
            assert!(name.ends_with(SHAPE_KINDS[i % 8]), "{name}");
            let t = mesh.topology();
            assert!(t.is_watertight(), "{name} is not closed: {t:?}");
            assert_eq!(t.misoriented_edges, 0, "{name}");
            assert!(mesh.signed_volume() > 0.0, "{name} is inside out");
            let d = mesh.bounds().diagonal();
            assert!(d > 0.05 && d < 0.6, "{name}: diagonal {d}");
            assert_eq!(procedural_shape(3, i).1.vertices, mesh.vertices);
        }
        assert_ne!(
            procedural_shape(3, 0).1.vertices,
            procedural_shape(4, 0).1.vertices
        );
    }
}
