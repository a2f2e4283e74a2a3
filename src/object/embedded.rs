//! Default objects generated in code (no files): closed, outward-oriented meshes sized like
//! their YCB namesakes, in metres, resting on z = 0 (the object model centres them).
use super::mesh::Mesh;
use nalgebra::Point3;
use std::f64::consts::PI;

/// Names of the embedded objects.
pub const EMBEDDED_NAMES: [&str; 5] = ["box", "can", "ball", "bottle", "mug"];

/// All embedded objects, in [`EMBEDDED_NAMES`] order.
pub fn embedded_objects() -> Vec<(&'static str, Mesh)> {
    EMBEDDED_NAMES
        .iter()
        .map(|&n| (n, embedded(n).expect("every listed name is generated")))
        .collect()
}

/// The embedded object called `name`, if there is one.
pub fn embedded(name: &str) -> Option<Mesh> {
    Some(match name {
        // 003 cracker box: 0.16 × 0.06 × 0.21 m.
        "box" => cuboid(0.16, 0.06, 0.21),
        // 005 tomato soup can: r 0.034, h 0.10.
        "can" => {
            lathe(
                &[(0.0, 0.0), (0.034, 0.0), (0.034, 0.10), (0.0, 0.10)],
                48,
                |_, _| false,
            )
            .0
        }
        // A ball of radius 0.04 (between the tennis ball and the softball).
        "ball" => icosphere(0.04, 3),
        // 006 mustard bottle: body r 0.032, shoulder, neck r 0.013, cap; 0.2 m tall.
        "bottle" => {
            lathe(
                &[
                    (0.0, 0.0),
                    (0.030, 0.0),
                    (0.032, 0.005),
                    (0.032, 0.13),
                    (0.028, 0.15),
                    (0.020, 0.165),
                    (0.013, 0.175),
                    (0.013, 0.19),
                    (0.015, 0.19),
                    (0.015, 0.20),
                    (0.0, 0.20),
                ],
                48,
                |_, _| false,
            )
            .0
        }
        // 025 mug: r 0.04, 0.09 tall, 5 mm wall, open top, a handle.
        "mug" => mug(),
        _ => return None,
    })
}

pub(super) fn cuboid(x: f64, y: f64, z: f64) -> Mesh {
    let vertices = (0..8)
        .map(|i| {
            Point3::new(
                if i & 1 == 0 { -x / 2.0 } else { x / 2.0 },
                if i & 2 == 0 { -y / 2.0 } else { y / 2.0 },
                if i & 4 == 0 { 0.0 } else { z },
            )
        })
        .collect();
    // Two triangles per side, counter-clockwise seen from outside.
    let quads = [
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

pub(super) fn icosphere(radius: f64, subdivisions: usize) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Point3<f64>> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Point3::from(nalgebra::Vector3::from(*p).normalize()))
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid = std::collections::HashMap::<(u32, u32), u32>::new();
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<Point3<f64>>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(Point3::from(
                    (v[a as usize].coords + v[b as usize].coords).normalize(),
                ));
                (v.len() - 1) as u32
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (
                    midpoint(a, b, &mut v),
                    midpoint(b, c, &mut v),
                    midpoint(c, a, &mut v),
                );
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    let vertices = v.iter().map(|p| Point3::from(p.coords * radius)).collect();
    Mesh::new(vertices, faces)
}

/// Revolves a profile of (radius, height) points about z. The profile starts and ends on the
/// axis (radius 0), so the result is closed. Column k spans angles ((k + ½)·Δ, (k + 1½)·Δ);
/// `skip(j, k)` drops the quad between profile points j, j+1 in column k. Returns the mesh
/// and, per profile point, the index of its first ring vertex (None on the axis).
pub(super) fn lathe(
    profile: &[(f64, f64)],
    segments: usize,
    skip: impl Fn(usize, usize) -> bool,
) -> (Mesh, Vec<Option<u32>>) {
    let mut vertices = Vec::new();
    let mut ring = Vec::new();
    for &(r, z) in profile {
        if r == 0.0 {
            ring.push(None);
            vertices.push(Point3::new(0.0, 0.0, z));
        } else {
            ring.push(Some(vertices.len() as u32));
            for k in 0..segments {
                let a = (k as f64 + 0.5) * 2.0 * PI / segments as f64;
                vertices.push(Point3::new(r * a.cos(), r * a.sin(), z));
            }
        }
    }
    let start: Vec<u32> = {
        let mut s = Vec::new();
        let mut i = 0u32;
        for r in &ring {
            s.push(i);
            i += if r.is_some() { segments as u32 } else { 1 };
        }
        s
    };
    let at = |j: usize, k: usize| -> u32 {
        if ring[j].is_some() {
            start[j] + (k % segments) as u32
        } else {
            start[j]
        }
    };
    let mut faces = Vec::new();
    for j in 0..profile.len() - 1 {
        for k in 0..segments {
            if skip(j, k) {
                continue;
            }
            let (a, b, c, d) = (at(j, k), at(j, k + 1), at(j + 1, k + 1), at(j + 1, k));
            if ring[j].is_some() || ring[j + 1].is_some() {
                // Profile segments run with the material on their left; seen from outside
                // the quad a b c d is counter-clockwise.
                if ring[j].is_some() {
                    faces.push([a, b, c]);
                }
                if ring[j + 1].is_some() {
                    faces.push([a, c, d]);
                }
            }
        }
    }
    let mut mesh = Mesh::new(vertices, faces);
    if profile_area(profile) < 0.0 {
        mesh.flip();
    }
    (mesh, ring)
}

/// Signed area of the profile polygon in the (r, z) plane (positive: counter-clockwise).
fn profile_area(profile: &[(f64, f64)]) -> f64 {
    let n = profile.len();
    (0..n)
        .map(|i| profile[i].0 * profile[(i + 1) % n].1 - profile[(i + 1) % n].0 * profile[i].1)
        .sum::<f64>()
        / 2.0
}

/// A hollow cup (5 mm wall, 6 mm bottom) with a D-shaped handle welded to one flat facet of
/// the outer wall, so the whole is one closed manifold.
fn mug() -> Mesh {
    cup_with_handle(0.04, 0.09, 0.005, 0.006, 0.012)
}

/// A hollow cup of radius `r` and height `h` (wall `wall`, bottom `floor`) with a D-shaped
/// handle reaching `arm` out from the wall, welded to one flat facet, one closed manifold.
/// The handle's attachment heights scale with `h` (the mug's at h = 0.09).
pub(super) fn cup_with_handle(r: f64, h: f64, wall: f64, floor: f64, arm: f64) -> Mesh {
    let f = h / 0.09;
    let (z1, z2, z3, z4) = (0.062 * f, 0.070 * f, 0.020 * f, 0.028 * f);
    let segments = 32;
    let profile = [
        (0.0, 0.0),
        (r, 0.0),
        (r, z3),
        (r, z4),
        (r, z1),
        (r, z2),
        (r, h),
        (r - wall, h),
        (r - wall, floor),
        (0.0, floor),
    ];
    // The facet centred on +x lies between columns segments-1 and 0, i.e. column segments-1.
    let (lower, upper) = (2, 4);
    let (mut mesh, ring) = lathe(&profile, segments, |j, k| {
        k == segments - 1 && (j == lower || j == upper)
    });
    let vid = |j: usize, k: usize| ring[j].unwrap() + k as u32;
    // The end rings are the removed facets' corners: column 0 (+y) and segments-1 (−y).
    let corner = |j: usize, k: usize| mesh.vertices[vid(j, k) as usize];
    let (xf, yp, ym) = (
        corner(upper, 0).x,
        corner(upper, 0).y,
        corner(upper, segments - 1).y,
    );
    let thick = z2 - z1;
    let (zu, zl) = ((z1 + z2) / 2.0, (z3 + z4) / 2.0);
    let rho = (zu - zl) / 2.0;
    let zc = (zu + zl) / 2.0;
    // Centreline samples as (x, z, outward offset direction) in the xz-plane.
    let mut path: Vec<(f64, f64, f64, f64)> = vec![(xf, zu, 0.0, 1.0)];
    let steps = 12;
    for s in 0..=steps {
        let phi = PI / 2.0 - PI * s as f64 / steps as f64;
        path.push((
            xf + arm + rho * phi.cos(),
            zc + rho * phi.sin(),
            phi.cos(),
            phi.sin(),
        ));
    }
    path.push((xf, zl, 0.0, -1.0));
    // Four vertices per sample: (outer, +y), (outer, −y), (inner, −y), (inner, +y).
    let mut ids: Vec<[u32; 4]> = Vec::new();
    for (i, &(x, z, nx, nz)) in path.iter().enumerate() {
        let (ox, oz, ix, iz) = (
            x + nx * thick / 2.0,
            z + nz * thick / 2.0,
            x - nx * thick / 2.0,
            z - nz * thick / 2.0,
        );
        if i == 0 {
            ids.push([
                vid(upper + 1, 0),
                vid(upper + 1, segments - 1),
                vid(upper, segments - 1),
                vid(upper, 0),
            ]);
        } else if i == path.len() - 1 {
            ids.push([
                vid(lower, 0),
                vid(lower, segments - 1),
                vid(lower + 1, segments - 1),
                vid(lower + 1, 0),
            ]);
        } else {
            let base = mesh.vertices.len() as u32;
            mesh.vertices.extend([
                Point3::new(ox, yp, oz),
                Point3::new(ox, ym, oz),
                Point3::new(ix, ym, iz),
                Point3::new(ix, yp, iz),
            ]);
            ids.push([base, base + 1, base + 2, base + 3]);
        }
    }
    let mut handle = Vec::new();
    for w in ids.windows(2) {
        for k in 0..4 {
            let (a, b, c, d) = (w[0][k], w[0][(k + 1) % 4], w[1][(k + 1) % 4], w[1][k]);
            handle.push([a, b, c]);
            handle.push([a, c, d]);
        }
    }
    // Orient the handle like the body: the shared edges must run in opposite directions.
    let body = mesh.faces.len();
    mesh.faces.extend(handle);
    if mesh.topology().misoriented_edges > 0 {
        for f in &mut mesh.faces[body..] {
            f.swap(1, 2);
        }
    }
    mesh
}
