//! Triangle meshes of the hands' collision primitives, and decimation of large object
//! meshes, for the 3D viewer. Every mesh made here is closed and outward-oriented, with
//! its vertices exactly on the primitive's surface (so what is drawn is what collides).
use std::collections::HashMap;

use nalgebra::{Point3, Vector3};

use crate::hand::{GeomShape, HandModel, HandPose, LinkFrames};
use crate::object::Mesh;

/// How finely round primitives are cut: `rings` latitude bands from pole to pole (even,
/// ≥ 2) and `segments` around the axis (≥ 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tessellation {
    /// Latitude bands of a sphere (a capsule's two caps share them).
    pub rings: usize,
    /// Vertices around each ring.
    pub segments: usize,
}

impl Default for Tessellation {
    /// 8 bands × 12 segments: round enough at a finger's size, ≈ 90 vertices a geom.
    fn default() -> Self {
        Tessellation {
            rings: 8,
            segments: 12,
        }
    }
}

impl Tessellation {
    fn checked(self) -> (usize, usize) {
        (self.rings.max(2).next_multiple_of(2), self.segments.max(3))
    }
}

/// Surface of revolution about z of `profile` (ρ, z), from the top pole to the bottom pole;
/// the first and last points are the poles (ρ = 0) and get one vertex each.
fn revolve(profile: &[(f64, f64)], segments: usize) -> Mesh {
    let inner = &profile[1..profile.len() - 1];
    let mut vertices = Vec::with_capacity(2 + inner.len() * segments);
    vertices.push(Point3::new(0.0, 0.0, profile[0].1));
    for &(rho, z) in inner {
        for j in 0..segments {
            let (s, c) = (std::f64::consts::TAU * j as f64 / segments as f64).sin_cos();
            vertices.push(Point3::new(rho * c, rho * s, z));
        }
    }
    let bottom = vertices.len() as u32;
    vertices.push(Point3::new(0.0, 0.0, profile[profile.len() - 1].1));
    let ring = |i: usize, j: usize| (1 + i * segments + j % segments) as u32;
    let mut faces = Vec::with_capacity(2 * segments * inner.len());
    for j in 0..segments {
        faces.push([0, ring(0, j), ring(0, j + 1)]);
        for i in 0..inner.len() - 1 {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i + 1, j),
                ring(i + 1, j + 1),
                ring(i, j + 1),
            );
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
        faces.push([
            ring(inner.len() - 1, j),
            bottom,
            ring(inner.len() - 1, j + 1),
        ]);
    }
    Mesh::new(vertices, faces)
}

/// A UV sphere of `radius` about the origin: `2 + (rings − 1) · segments` vertices.
pub fn sphere(radius: f64, t: Tessellation) -> Mesh {
    let (rings, segments) = t.checked();
    let profile: Vec<(f64, f64)> = (0..=rings)
        .map(|i| {
            let (s, c) = (std::f64::consts::PI * i as f64 / rings as f64).sin_cos();
            (radius * s, radius * c)
        })
        .collect();
    revolve(&profile, segments)
}

/// A capsule around z ∈ [−half_length, half_length]: two half spheres joined by a
/// cylinder, `2 + rings · segments` vertices.
pub fn capsule(radius: f64, half_length: f64, t: Tessellation) -> Mesh {
    let (rings, segments) = t.checked();
    let half = rings / 2;
    let cap = |i: usize, z0: f64| {
        let (s, c) = (std::f64::consts::PI * i as f64 / rings as f64).sin_cos();
        (radius * s, z0 + radius * c)
    };
    let profile: Vec<(f64, f64)> = (0..=half)
        .map(|i| cap(i, half_length))
        .chain((half..=rings).map(|i| cap(i, -half_length)))
        .collect();
    revolve(&profile, segments)
}

/// A box with half extents `half`: 8 vertices, 12 triangles.
pub fn cuboid(half: &Vector3<f64>) -> Mesh {
    let vertices = (0..8)
        .map(|i| {
            let sign = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
            Point3::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z)
        })
        .collect();
    // Corners of each side, counter-clockwise seen from outside.
    let quads: [[u32; 4]; 6] = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let faces = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh::new(vertices, faces)
}

/// The mesh of one primitive in its own frame.
pub fn shape_mesh(shape: &GeomShape, t: Tessellation) -> Mesh {
    match *shape {
        GeomShape::Sphere { radius } => sphere(radius, t),
        GeomShape::Capsule {
            radius,
            half_length,
        } => capsule(radius, half_length, t),
        GeomShape::Box { half } => cuboid(&half),
    }
}

/// Every collision geom of `hand` at `pose` as one world-frame mesh, geom after geom in
/// [`HandModel::geoms`] order. The faces depend only on the hand and `t`, never on the
/// pose, so grasps of one hand can share them.
pub fn hand_mesh(hand: &HandModel, pose: &HandPose, t: Tessellation) -> Mesh {
    let mut frames = LinkFrames::new(hand);
    hand.forward_with_geoms(pose, &mut frames);
    let mut out = Mesh::new(Vec::new(), Vec::new());
    for geom in hand.geoms() {
        // Same placement as `HandModel::place_geoms`: link frame ∘ geom frame.
        let rot = frames.rotation(geom.link) * geom.rot;
        let centre = frames.point(geom.link, &geom.pos);
        let mut m = shape_mesh(&geom.shape, t);
        for v in &mut m.vertices {
            *v = Point3::from(rot * v.coords + centre);
        }
        out.append(&m);
    }
    out
}

/// At most `max_faces` triangles of `mesh` by vertex clustering: vertices in one cell of
/// a grid are merged into their mean and collapsed triangles dropped; the cell grows until
/// the count fits. Coarse but robust for scans (no manifoldness needed). Meshes already
/// small enough come back unchanged.
pub fn decimate(mesh: &Mesh, max_faces: usize) -> Mesh {
    if mesh.faces.len() <= max_faces || mesh.vertices.is_empty() {
        return mesh.clone();
    }
    let bounds = mesh.bounds();
    // A surface of area A cut into cells of size h holds about 2·A/h² triangles.
    let area = mesh.area().max(1e-12);
    let mut cell = (2.0 * area / max_faces.max(1) as f64)
        .sqrt()
        .max(bounds.diagonal() * 1e-6);
    loop {
        let m = cluster(mesh, &bounds.min, cell);
        if m.faces.len() <= max_faces {
            return m;
        }
        cell *= 1.2;
    }
}

fn cluster(mesh: &Mesh, origin: &Point3<f64>, cell: f64) -> Mesh {
    let mut index = HashMap::<[i64; 3], u32>::new();
    let mut sums: Vec<(Vector3<f64>, f64)> = Vec::new();
    let remap: Vec<u32> = mesh
        .vertices
        .iter()
        .map(|v| {
            let key = [0, 1, 2].map(|k| ((v[k] - origin[k]) / cell).floor() as i64);
            let i = *index.entry(key).or_insert_with(|| {
                sums.push((Vector3::zeros(), 0.0));
                (sums.len() - 1) as u32
            });
            sums[i as usize].0 += v.coords;
            sums[i as usize].1 += 1.0;
            i
        })
        .collect();
    let mut seen = std::collections::HashSet::new();
    let mut faces = Vec::new();
    for f in &mesh.faces {
        let g = f.map(|i| remap[i as usize]);
        if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
            continue;
        }
        let mut key = g;
        key.sort_unstable();
        if seen.insert(key) {
            faces.push(g);
        }
    }
    let vertices = sums.iter().map(|(s, n)| Point3::from(s / *n)).collect();
    // Drop the clusters no face uses any more.
    Mesh::new(vertices, faces).welded()
}
