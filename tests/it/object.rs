//! Tests of the object module.
use dualgrasp::object::*;
use mujoco_rs::prelude::*;
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// A cache folder kept between runs (grids of real scans take seconds to build).
fn test_cache() -> PathBuf {
    crate::common::repo_root()
        .join("target")
        .join("test-cache")
        .join("object")
}

fn grid(mesh: &Mesh, voxel: f64) -> SdfGrid {
    sdf_cached(
        mesh,
        &SdfParams {
            voxel,
            ..Default::default()
        },
        Some(&test_cache()),
    )
    .unwrap()
    .0
}

/// Exact signed distance: parry's unsigned distance, sign from the winding number.
fn exact_signed(mesh: &Mesh, tm: &parry3d_f64::shape::TriMesh, p: &Point3<f64>) -> f64 {
    let d = exact_distance(tm, p);
    if winding_number(mesh, p) > 0.5 {
        -d
    } else {
        d
    }
}

/// Random points within `max` of the surface (a surface point plus a random offset).
fn near_surface(mesh: &Mesh, n: usize, max: f64, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    sample_surface(mesh, n, 1, seed)
        .iter()
        .map(|s| {
            let dir = Vector3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            )
            .normalize();
            s.position + dir * rng.random_range(0.0..max)
        })
        .collect()
}

/// Largest |grid − exact| over random points within 2 cm of the surface.
fn worst_grid_error(mesh: &Mesh, g: &SdfGrid, n: usize) -> f64 {
    let tm = mesh.to_trimesh();
    near_surface(mesh, n, 0.02, 7)
        .iter()
        .map(|p| (g.distance(p) - exact_signed(mesh, &tm, p)).abs())
        .fold(0.0, f64::max)
}

fn centred(mut mesh: Mesh) -> Mesh {
    place("test", &mut mesh, Units::Metres, Scaling::Metric).unwrap();
    mesh
}

#[test]
fn grid_matches_exact_distance_on_embedded_mug_and_bottle() {
    for name in ["mug", "bottle"] {
        let mesh = centred(embedded(name).unwrap());
        let g = grid(&mesh, 0.001);
        let worst = worst_grid_error(&mesh, &g, 400);
        assert!(
            worst < 5e-4,
            "{name}: worst grid error {worst:.6} m over 0.5 mm"
        );
    }
}

#[test]
fn grid_matches_exact_distance_on_ycb_scans() {
    let mut files = Vec::new();
    if let Some(dir) = crate::common::ycb_dir() {
        files.push(dir.join("025_mug.stl"));
        files.push(dir.join("024_bowl.stl"));
    }
    if let Some(assets) = crate::common::shared_assets() {
        files.push(assets.join("ycb_dexycb/ycb/025_mug/textured.obj"));
    }
    for file in files {
        let mesh = centred(load_mesh(&file).unwrap());
        let g = grid(&mesh, 0.001);
        let worst = worst_grid_error(&mesh, &g, 300);
        assert!(
            worst < 5e-4,
            "{}: worst grid error {worst:.6} m over 0.5 mm",
            file.display()
        );
    }
}

#[test]
fn signs_on_the_open_ycb_mug() {
    let Some(dir) = crate::common::ycb_dir() else {
        return;
    };
    let (mesh, report) = load_mesh_with_report(dir.join("025_mug.stl")).unwrap();
    // The scan has degenerate faces (dropped) and non-manifold edges: not watertight.
    assert!(
        report.degenerate_dropped > 0 && !report.topology.is_watertight(),
        "{report:?}"
    );
    let mesh = centred(mesh);
    let tm = mesh.to_trimesh();
    let g = grid(&mesh, 0.001);
    // Wall interior: scan across the wall (y ≈ 0.032..0.038 at x = z = 0) for material points.
    let wall: Vec<Point3<f64>> = (0..40)
        .map(|k| Point3::new(0.0, 0.028 + 0.0005 * k as f64, 0.0))
        .filter(|p| winding_number(&mesh, p) > 0.9 && exact_distance(&tm, p) > 0.001)
        .collect();
    assert!(!wall.is_empty(), "no point inside the mug wall found");
    for p in &wall {
        assert!(
            g.distance(p) < 0.0,
            "wall interior {p:?} should be inside, grid says {}",
            g.distance(p)
        );
    }
    // The open cavity is outside the material, down to just above the bottom.
    for z in [-0.03, -0.015, 0.0, 0.015, 0.03] {
        let p = Point3::new(0.0, 0.0, z);
        let d = g.distance(&p);
        assert!(
            d > 0.005,
            "cavity point {p:?} should be outside (>5 mm), grid says {d}"
        );
        assert!((d - exact_distance(&tm, &p)).abs() < 5e-4);
    }
    for p in [
        Point3::new(0.15, 0.0, 0.0),
        Point3::new(0.0, -0.2, 0.1),
        Point3::new(0.0, 0.0, 0.5),
    ] {
        assert!(g.distance(&p) > 0.05, "far point {p:?}");
    }
}

/// The embedded mug with a hole in its outer wall (near +y) and one in the cavity floor.
fn holed_mug() -> Mesh {
    let mut m = centred(embedded("mug").unwrap());
    let before = m.faces.len();
    let verts = m.vertices.clone();
    m.faces.retain(|f| {
        let c = f
            .iter()
            .fold(Vector3::zeros(), |a, &i| a + verts[i as usize].coords)
            / 3.0;
        let (r, angle) = (c.x.hypot(c.y), c.y.atan2(c.x).to_degrees());
        let outer_wall_hole = r > 0.035 && (80.0..100.0).contains(&angle) && c.z > -0.02;
        let floor_hole =
            c.z < -0.03 && c.z > -0.04 && (170.0..200.0).contains(&angle) && r < 0.03 && r > 0.0;
        !(outer_wall_hole || floor_hole)
    });
    assert!(
        before - m.faces.len() >= 2 && before - m.faces.len() < 10,
        "removed {}",
        before - m.faces.len()
    );
    m
}

#[test]
fn signs_on_a_mug_with_holes() {
    let mesh = holed_mug();
    assert!(
        mesh.topology().boundary_edges > 0,
        "the test mug should be open"
    );
    let g = SdfGrid::build(
        &mesh,
        &SdfParams {
            voxel: 0.0015,
            ..Default::default()
        },
    );
    // Mug frame after centring: z from about -0.045 to 0.045, wall at radius 0.035..0.04
    // (x is shifted by the handle; find the cup axis from the mesh).
    let b = mesh.bounds();
    let axis_x = b.min.x + 0.04;
    let at = |r: f64, deg: f64, z: f64| {
        Point3::new(
            axis_x + r * deg.to_radians().cos(),
            r * deg.to_radians().sin(),
            z,
        )
    };
    let z0 = b.min.z;
    for (what, p, inside) in [
        ("wall opposite the hole", at(0.0375, 270.0, z0 + 0.05), true),
        ("wall beside the hole", at(0.0375, 130.0, z0 + 0.05), true),
        ("wall on the far side", at(0.0375, 200.0, z0 + 0.075), true),
        ("floor away from its hole", at(0.015, 0.0, z0 + 0.003), true),
        ("cavity centre", at(0.0, 0.0, z0 + 0.05), false),
        ("cavity near the floor", at(0.01, 90.0, z0 + 0.012), false),
        ("outside near the wall", at(0.045, 270.0, z0 + 0.05), false),
        ("far away", at(0.2, 0.0, 0.0), false),
    ] {
        let d = g.distance(&p);
        assert_eq!(
            d < 0.0,
            inside,
            "{what} at {p:?}: grid says {d}, stats {:?}",
            g.stats
        );
    }
}

#[test]
fn gradient_matches_finite_differences() {
    for name in ["ball", "bottle", "mug"] {
        let mesh = centred(embedded(name).unwrap());
        let tm = mesh.to_trimesh();
        let g = grid(&mesh, 0.001);
        let mut checked = 0;
        for p in near_surface(&mesh, 300, 0.015, 3) {
            let d0 = exact_signed(&mesh, &tm, &p);
            if d0.abs() < 0.002 {
                continue;
            }
            let exact_grad = |q: &Point3<f64>| {
                let e = 1e-4;
                Vector3::from_fn(|a, _| {
                    let mut hi = *q;
                    let mut lo = *q;
                    hi[a] += e;
                    lo[a] -= e;
                    (exact_signed(&mesh, &tm, &hi) - exact_signed(&mesh, &tm, &lo)) / (2.0 * e)
                })
            };
            let fd = exact_grad(&p);
            // Away from kinks: the distance gradient has unit length and does not turn within
            // a voxel around p (else a medial surface crosses the grid cell).
            let turns = (0..6).any(|k| {
                let mut q = p;
                q[k / 2] += if k % 2 == 0 { 0.0015 } else { -0.0015 };
                exact_grad(&q).angle(&fd) > 0.25
            });
            if (fd.norm() - 1.0).abs() > 1e-3 || turns {
                continue;
            }
            let (_, grad) = g.query(&p);
            let angle = grad.angle(&fd);
            assert!(
                angle < 0.15,
                "{name}: gradient {grad:?} vs finite differences {fd:?} at {p:?} ({angle} rad)"
            );
            assert!(
                (grad.norm() - 1.0).abs() < 0.1,
                "{name}: |grad| = {}",
                grad.norm()
            );
            // And it is the derivative of the interpolated value itself.
            let s = 1e-7;
            let own = Vector3::from_fn(|a, _| {
                let mut hi = p;
                let mut lo = p;
                hi[a] += s;
                lo[a] -= s;
                (g.distance(&hi) - g.distance(&lo)) / (2.0 * s)
            });
            assert!(
                (own - grad).norm() < 1e-3,
                "{name}: grid gradient {grad:?} vs its own differences {own:?}"
            );
            checked += 1;
        }
        assert!(
            checked > 100,
            "{name}: only {checked} points away from kinks"
        );
    }
}

#[test]
fn grid_outside_its_box_stays_positive_and_grows() {
    let mesh = centred(embedded("can").unwrap());
    let g = grid(&mesh, 0.002);
    let mut last = 0.0;
    for k in 0..50 {
        let p = Point3::new(0.01 * k as f64, 0.003, 0.02);
        let (d, grad) = g.query(&p);
        assert!(
            d > last - 1e-9 || k < 4,
            "distance not growing at {p:?}: {d} after {last}"
        );
        assert!(grad.iter().all(|c| c.is_finite()));
        last = d;
    }
    assert!(last > 0.4);
}

#[test]
fn signs_of_every_embedded_object() {
    for (name, mesh) in embedded_objects() {
        let mesh = centred(mesh);
        let g = grid(&mesh, 0.002);
        let b = mesh.bounds();
        let inside: Vec<Point3<f64>> = match name {
            // The mug's centre is in its open cavity: test its wall and handle instead.
            "mug" => vec![
                Point3::new(b.min.x + 0.0025, 0.0, 0.0),
                Point3::new(b.max.x - 0.004, 0.0, 0.0),
            ],
            _ => vec![Point3::origin(), Point3::new(0.0, 0.0, b.min.z + 0.004)],
        };
        for p in inside {
            assert!(
                g.distance(&p) < 0.0,
                "{name}: {p:?} should be inside, grid says {}",
                g.distance(&p)
            );
        }
        let outside = [
            Point3::new(b.max.x + 0.005, 0.0, 0.0),
            Point3::new(0.0, 0.0, b.max.z + 0.01),
            Point3::new(1.0, 1.0, 1.0),
        ];
        for p in outside {
            assert!(g.distance(&p) > 0.0, "{name}: {p:?} should be outside");
        }
        if name == "mug" {
            assert!(
                g.distance(&Point3::new(b.min.x + 0.04, 0.0, 0.0)) > 0.02,
                "mug cavity should be outside"
            );
        }
    }
}

#[test]
fn embedded_objects_are_closed_and_sized_like_ycb() {
    let expected = [
        ("box", [0.16, 0.06, 0.21]),
        ("can", [0.068, 0.068, 0.10]),
        ("ball", [0.08, 0.08, 0.08]),
        ("bottle", [0.064, 0.064, 0.20]),
        ("mug", [0.117, 0.08, 0.09]),
    ];
    assert_eq!(EMBEDDED_NAMES.len(), expected.len());
    for (name, size) in expected {
        let mesh = embedded(name).unwrap();
        let t = mesh.topology();
        assert!(
            t.is_watertight() && t.misoriented_edges == 0,
            "{name}: {t:?}"
        );
        assert!(mesh.signed_volume() > 0.0, "{name}: inward oriented");
        let e = mesh.bounds().extent();
        for a in 0..3 {
            assert!(
                (e[a] - size[a]).abs() < 0.01,
                "{name}: extent {e:?} vs {size:?}"
            );
        }
        assert_eq!(
            validate_mesh(name, mesh).unwrap().1.degenerate_dropped,
            0,
            "{name}"
        );
    }
    assert!(embedded("teapot").is_none());
}

// ---- convex decomposition and MuJoCo ----

fn mjcf_for(pieces: &[Mesh], drop_z: f64) -> String {
    let mut assets = String::new();
    let mut geoms = String::new();
    for (i, p) in pieces.iter().enumerate() {
        let v: Vec<String> = p
            .vertices
            .iter()
            .map(|v| format!("{} {} {}", v.x, v.y, v.z))
            .collect();
        let f: Vec<String> = p
            .faces
            .iter()
            .map(|f| format!("{} {} {}", f[0], f[1], f[2]))
            .collect();
        assets += &format!(
            "<mesh name=\"p{i}\" vertex=\"{}\" face=\"{}\"/>\n",
            v.join(" "),
            f.join(" ")
        );
        geoms += &format!("<geom type=\"mesh\" mesh=\"p{i}\" density=\"400\"/>\n");
    }
    format!(
        "<mujoco><option timestep=\"0.002\"/><asset>{assets}</asset><worldbody><geom type=\"plane\" size=\"2 2 0.1\"/>\
         <body name=\"object\" pos=\"0 0 {drop_z}\"><freejoint/>{geoms}</body></worldbody></mujoco>"
    )
}

/// Drops the pieces from 1 cm above the floor and checks they come to rest after 2 s.
fn assert_rests(name: &str, pieces: &[Mesh], bounds: &Bounds) {
    let drop_z = -bounds.min.z + 0.01;
    let model = MjModel::from_xml_string(&mjcf_for(pieces, drop_z))
        .unwrap_or_else(|e| panic!("{name}: MuJoCo refused the pieces: {e:?}"));
    let mut data = MjData::new(&model);
    for _ in 0..1000 {
        data.step();
    }
    let qpos = data.qpos().to_vec();
    let qvel = data.qvel().to_vec();
    assert!(
        qpos.iter().chain(&qvel).all(|x| x.is_finite()),
        "{name}: NaN in the state"
    );
    let speed = qvel.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(speed < 0.05, "{name}: still moving after 2 s ({speed})");
    let (x, y, z) = (qpos[0], qpos[1], qpos[2]);
    assert!(x.hypot(y) < 0.1, "{name}: slid {x} {y}");
    let smallest = bounds.extent().min() / 2.0;
    assert!(
        z > smallest * 0.5 - 0.005 && z < drop_z + 1e-3,
        "{name}: rests at height {z} (dropped at {drop_z})"
    );
}

#[test]
fn decomposed_embedded_objects_rest_in_mujoco() {
    let dir = crate::common::temp_dir("object-convex-embedded");
    for (name, mesh) in embedded_objects() {
        let mesh = centred(mesh);
        let d = decompose(&mesh, name, &ConvexParams::default(), Some(&dir)).unwrap();
        assert!(
            !d.pieces.is_empty() && d.pieces.len() <= 48,
            "{name}: {} pieces",
            d.pieces.len()
        );
        for p in &d.pieces {
            assert!(
                p.vertices.len() <= 200 && p.signed_volume() > 0.0,
                "{name}: bad hull"
            );
        }
        if name == "mug" {
            assert!(
                d.pieces.len() >= 4,
                "a hollow mug needs several pieces, got {}",
                d.pieces.len()
            );
        }
        assert_rests(name, &d.pieces, &mesh.bounds());
    }
}

#[test]
fn decomposed_ycb_objects_rest_in_mujoco() {
    let Some(dir) = crate::common::ycb_dir() else {
        return;
    };
    for name in ["025_mug", "006_mustard_bottle"] {
        let mesh = centred(load_mesh(dir.join(format!("{name}.stl"))).unwrap());
        let d = decompose(&mesh, name, &ConvexParams::default(), Some(&test_cache())).unwrap();
        assert_rests(name, &d.pieces, &mesh.bounds());
    }
}

#[test]
fn decomposition_is_cached() {
    let dir = crate::common::temp_dir("object-convex-cache");
    let mesh = centred(embedded("bottle").unwrap());
    let first = decompose(&mesh, "bottle", &ConvexParams::default(), Some(&dir)).unwrap();
    let second = decompose(&mesh, "bottle", &ConvexParams::default(), Some(&dir)).unwrap();
    assert!(!first.from_cache && second.from_cache);
    assert_eq!(first.pieces, second.pieces);
    // Other parameters, other entry.
    let coarse = ConvexParams {
        resolution: 32,
        ..Default::default()
    };
    assert!(
        !decompose(&mesh, "bottle", &coarse, Some(&dir))
            .unwrap()
            .from_cache
    );
    // A corrupt file is rebuilt; no temporary files are left behind.
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        assert!(
            p.extension().unwrap() == "bin",
            "left over: {}",
            p.display()
        );
        let len = std::fs::metadata(&p).unwrap().len();
        std::fs::OpenOptions::new()
            .write(true)
            .open(&p)
            .unwrap()
            .set_len(len / 2)
            .unwrap();
    }
    let again = decompose(&mesh, "bottle", &ConvexParams::default(), Some(&dir)).unwrap();
    assert!(!again.from_cache);
    assert_eq!(
        again.pieces, first.pieces,
        "a recomputed decomposition must equal the first one"
    );
    assert!(
        decompose(&mesh, "bottle", &ConvexParams::default(), Some(&dir))
            .unwrap()
            .from_cache
    );
}

#[test]
fn sdf_grid_is_cached_and_corruption_is_detected() {
    let dir = crate::common::temp_dir("object-sdf-cache");
    let mesh = centred(embedded("can").unwrap());
    let params = SdfParams {
        voxel: 0.003,
        ..Default::default()
    };
    let (a, hit_a) = sdf_cached(&mesh, &params, Some(&dir)).unwrap();
    let (b, hit_b) = sdf_cached(&mesh, &params, Some(&dir)).unwrap();
    assert!(!hit_a && hit_b);
    assert_eq!(a, b);
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let mut bytes = std::fs::read(&file).unwrap();
    bytes[100] ^= 0xff;
    std::fs::write(&file, &bytes).unwrap();
    let (c, hit_c) = sdf_cached(&mesh, &params, Some(&dir)).unwrap();
    assert!(!hit_c, "a corrupt grid file must be rebuilt");
    assert_eq!(a, c);
    assert!(sdf_cached(&mesh, &params, Some(&dir)).unwrap().1);
}

// ---- the object model ----

#[test]
fn object_model_from_embedded_and_file() {
    let dir = crate::common::temp_dir("object-model");
    let options = ObjectOptions {
        cache_dir: Some(dir.clone()),
        sdf: SdfParams {
            voxel: 0.003,
            ..Default::default()
        },
        n_surface: 500,
        ..Default::default()
    };
    let m = ObjectModel::load(
        ObjectInput::parse("embedded:can"),
        "can",
        Scaling::Metric,
        &options,
    )
    .unwrap();
    assert_eq!(m.source, ObjectSource::Embedded("can".into()));
    assert!(
        m.bounds.center().coords.norm() < 1e-12,
        "not centred: {:?}",
        m.bounds
    );
    assert!(!m.sdf_from_cache);
    assert_eq!(m.surface.len(), 500);
    for s in &m.surface {
        assert!((s.normal.norm() - 1.0).abs() < 1e-9);
        assert!(m.sdf.distance(&s.position).abs() < 0.002);
        assert!(
            m.sdf.distance(&(s.position + 0.004 * s.normal)) > 0.0,
            "normal not outward at {:?}",
            s.position
        );
    }
    let again =
        ObjectModel::load(ObjectInput::parse("can"), "can", Scaling::Metric, &options).unwrap();
    assert!(again.sdf_from_cache);
    assert_eq!(
        again.surface, m.surface,
        "surface samples must be deterministic"
    );
    let c = m.convex().unwrap();
    assert!(!c.pieces.is_empty());
    assert!(std::ptr::eq(c, m.convex().unwrap()), "decomposed once");

    // Normalised as BimanGrasp: largest radius scale / 1.03.
    let path = dir.join("can.stl");
    write_stl_binary(&path, &embedded("can").unwrap());
    let n = ObjectModel::load(
        path.as_path(),
        "can-file",
        Scaling::Normalized { scale: 0.16 },
        &options,
    )
    .unwrap();
    let radius = n
        .mesh
        .vertices
        .iter()
        .map(|v| v.coords.norm())
        .fold(0.0, f64::max);
    assert!((radius - 0.16 / 1.03).abs() < 1e-6, "radius {radius}");
    assert_eq!(n.source, ObjectSource::File(path.clone()));
    assert!(
        (n.placement.apply(&embedded("can").unwrap().vertices[0]) - n.mesh.vertices[0]).norm()
            < 1e-6
    );
}

#[test]
fn surface_points_are_spread_out() {
    let mesh = centred(embedded("bottle").unwrap());
    let pts = sample_surface(&mesh, 1000, 10, 42);
    assert_eq!(pts.len(), 1000);
    assert_eq!(pts, sample_surface(&mesh, 1000, 10, 42));
    assert_ne!(pts, sample_surface(&mesh, 1000, 10, 43));
    let spacing = (mesh.area() / 1000.0).sqrt();
    let tm = mesh.to_trimesh();
    for (i, p) in pts.iter().enumerate() {
        assert!(exact_distance(&tm, &p.position) < 1e-9);
        let nearest = pts
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, q)| (q.position - p.position).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest > 0.3 * spacing,
            "points {nearest} apart, spacing {spacing}"
        );
    }
}

// ---- loaders and bad input ----

fn write_stl_binary(path: &Path, m: &Mesh) {
    let mut b = vec![0u8; 80];
    b.extend((m.faces.len() as u32).to_le_bytes());
    for f in 0..m.faces.len() {
        let n = m.face_cross(f).normalize();
        for c in n.iter().chain(m.triangle(f).iter().flat_map(|p| p.iter())) {
            b.extend((*c as f32).to_le_bytes());
        }
        b.extend([0, 0]);
    }
    std::fs::write(path, b).unwrap();
}

fn write_stl_ascii(path: &Path, m: &Mesh) {
    let mut s = String::from("solid test\n");
    for f in 0..m.faces.len() {
        let n = m.face_cross(f).normalize();
        s += &format!("facet normal {} {} {}\nouter loop\n", n.x, n.y, n.z);
        for p in m.triangle(f) {
            s += &format!("vertex {} {} {}\n", p.x as f32, p.y as f32, p.z as f32);
        }
        s += "endloop\nendfacet\n";
    }
    s += "endsolid test\n";
    std::fs::write(path, s).unwrap();
}

fn write_obj(path: &Path, m: &Mesh) {
    let mut s = String::from("# test\no box\n");
    for v in &m.vertices {
        s += &format!("v {} {} {}\n", v.x as f32, v.y as f32, v.z as f32);
    }
    for f in &m.faces {
        s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(path, s).unwrap();
}

/// PLY with the box's faces merged back into quads (fan-triangulated on reading).
fn write_ply(path: &Path, m: &Mesh, format: &str) {
    assert_eq!(m.faces.len() % 2, 0);
    let quads: Vec<[u32; 4]> = m
        .faces
        .chunks(2)
        .map(|t| [t[0][0], t[0][1], t[0][2], t[1][2]])
        .collect();
    let double = format == "binary_big_endian";
    let mut b = format!(
        "ply\nformat {format} 1.0\ncomment test\nelement vertex {}\nproperty {t} x\nproperty {t} y\nproperty {t} z\nproperty uchar red\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        m.vertices.len(),
        quads.len(),
        t = if double { "double" } else { "float" }
    )
    .into_bytes();
    let num = |b: &mut Vec<u8>, x: f64| match format {
        "ascii" => b.extend(format!("{} ", x as f32).bytes()),
        "binary_little_endian" => b.extend((x as f32).to_le_bytes()),
        _ => b.extend(((x as f32) as f64).to_be_bytes()),
    };
    for v in &m.vertices {
        for c in v.iter() {
            num(&mut b, *c);
        }
        match format {
            "ascii" => b.extend(b"200\n"),
            _ => b.push(200),
        }
    }
    for q in &quads {
        match format {
            "ascii" => b.extend(format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]).bytes()),
            "binary_little_endian" => {
                b.push(4);
                q.iter().for_each(|i| b.extend((*i as i32).to_le_bytes()));
            }
            _ => {
                b.push(4);
                q.iter().for_each(|i| b.extend((*i as i32).to_be_bytes()));
            }
        }
    }
    std::fs::write(path, b).unwrap();
}

/// Triangles as sorted corner lists (independent of vertex numbering).
fn triangles(m: &Mesh) -> Vec<[[i64; 3]; 3]> {
    let mut t: Vec<[[i64; 3]; 3]> = (0..m.faces.len())
        .map(|f| {
            let mut c = m
                .triangle(f)
                .map(|p| [0, 1, 2].map(|a| (p[a] * 1e6).round() as i64));
            // Keep orientation: rotate the smallest corner first.
            let k = (0..3).min_by_key(|&k| c[k]).unwrap();
            c.rotate_left(k);
            c
        })
        .collect();
    t.sort();
    t
}

#[test]
fn all_formats_give_the_same_mesh() {
    let dir = crate::common::temp_dir("object-formats");
    let shape = embedded("box").unwrap();
    let reference = triangles(&shape);
    write_obj(&dir.join("box.obj"), &shape);
    write_stl_binary(&dir.join("box.stl"), &shape);
    write_stl_ascii(&dir.join("box_ascii.STL"), &shape);
    write_ply(&dir.join("box.ply"), &shape, "ascii");
    write_ply(&dir.join("box_le.ply"), &shape, "binary_little_endian");
    write_ply(&dir.join("box_be.ply"), &shape, "binary_big_endian");
    for file in [
        "box.obj",
        "box.stl",
        "box_ascii.STL",
        "box.ply",
        "box_le.ply",
        "box_be.ply",
    ] {
        let (m, report) = load_mesh_with_report(dir.join(file)).unwrap();
        assert_eq!(m.vertices.len(), 8, "{file}");
        assert_eq!(triangles(&m), reference, "{file}");
        assert!(
            report.topology.is_watertight() && report.degenerate_dropped == 0,
            "{file}: {report:?}"
        );
    }
    // A real scan in OBJ form, when available, loads with shared vertices.
    if let Some(assets) = crate::common::shared_assets() {
        let (m, r) =
            load_mesh_with_report(assets.join("ycb_dexycb/ycb/025_mug/textured.obj")).unwrap();
        assert!(
            m.faces.len() > 1000 && r.topology.boundary_edges < m.faces.len() / 10,
            "{r:?}"
        );
    }
}

fn expect_error(path: &Path, needles: &[&str]) -> ObjectError {
    let err = ObjectModel::load(
        path,
        "t",
        Scaling::Metric,
        &ObjectOptions {
            sdf: SdfParams {
                voxel: 0.005,
                ..Default::default()
            },
            n_surface: 10,
            ..Default::default()
        },
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "message does not name the file: {msg}"
    );
    for n in needles {
        assert!(msg.contains(n), "message lacks {n:?}: {msg}");
    }
    err
}

#[test]
fn missing_file_is_reported() {
    let dir = crate::common::temp_dir("object-err-missing");
    let e = expect_error(&dir.join("nope.stl"), &["not found"]);
    assert!(matches!(e, ObjectError::NotFound { .. }));
}

#[test]
fn unsupported_extension_lists_the_supported_ones() {
    let dir = crate::common::temp_dir("object-err-ext");
    let p = dir.join("mesh.fbx");
    std::fs::write(&p, "x").unwrap();
    let e = expect_error(&p, &["unsupported", "fbx", ".obj", ".stl", ".ply"]);
    assert!(matches!(e, ObjectError::UnsupportedExtension { .. }));
}

#[test]
fn corrupt_files_are_reported() {
    let dir = crate::common::temp_dir("object-err-corrupt");
    let stl = dir.join("short.stl");
    write_stl_binary(&stl, &embedded("box").unwrap());
    let bytes = std::fs::read(&stl).unwrap();
    std::fs::write(&stl, &bytes[..bytes.len() - 30]).unwrap();
    assert!(matches!(
        expect_error(&stl, &["truncated"]),
        ObjectError::Unreadable { .. }
    ));
    let ply = dir.join("garbage.ply");
    std::fs::write(&ply, b"\x00\x01 not a mesh at all").unwrap();
    assert!(matches!(
        expect_error(&ply, &["cannot read", "PLY"]),
        ObjectError::Unreadable { .. }
    ));
    let ply = dir.join("cut.ply");
    write_ply(&ply, &embedded("box").unwrap(), "binary_little_endian");
    let bytes = std::fs::read(&ply).unwrap();
    std::fs::write(&ply, &bytes[..bytes.len() - 7]).unwrap();
    assert!(matches!(
        expect_error(&ply, &["truncated"]),
        ObjectError::Unreadable { .. }
    ));
}

#[test]
fn empty_mesh_is_reported() {
    let dir = crate::common::temp_dir("object-err-empty");
    let p = dir.join("points.obj");
    std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    let e = expect_error(&p, &["empty mesh", "0 faces"]);
    assert!(matches!(e, ObjectError::Empty { .. }));
}

#[test]
fn non_finite_vertex_is_reported_with_its_index() {
    let dir = crate::common::temp_dir("object-err-nan");
    let p = dir.join("nan.obj");
    std::fs::write(
        &p,
        "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv nan 0 0.1\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let e = expect_error(&p, &["vertex 3", "non-finite"]);
    assert!(matches!(e, ObjectError::NonFiniteVertex { index: 3, .. }));
    let p = dir.join("inf.ply");
    std::fs::write(&p, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_index\nend_header\n0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n").unwrap();
    assert!(matches!(
        expect_error(&p, &["vertex 1"]),
        ObjectError::NonFiniteVertex { index: 1, .. }
    ));
}

#[test]
fn face_index_out_of_range_is_reported() {
    let dir = crate::common::temp_dir("object-err-index");
    let p = dir.join("index.obj");
    std::fs::write(&p, "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\nf 1 3 9\n").unwrap();
    let e = expect_error(&p, &["face 1", "vertex 8", "only 3 vertices"]);
    assert!(matches!(
        e,
        ObjectError::FaceIndexOutOfRange {
            face: 1,
            index: 8,
            ..
        }
    ));
    let p = dir.join("index.ply");
    std::fs::write(&p, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 2\n3 0 -1 2\n").unwrap();
    assert!(matches!(
        expect_error(&p, &["face 1", "vertex -1"]),
        ObjectError::FaceIndexOutOfRange {
            face: 1,
            index: -1,
            ..
        }
    ));
}

#[test]
fn degenerate_faces_are_dropped_or_reported() {
    let dir = crate::common::temp_dir("object-err-degenerate");
    // The box plus two degenerate faces: dropped and counted.
    let mut m = embedded("box").unwrap();
    m.faces.push([0, 0, 1]);
    m.vertices.push(Point3::new(-0.08, -0.03, 0.105)); // on the edge between vertices 0 and 4
    m.faces.push([0, 4, 8]);
    let p = dir.join("few.obj");
    write_obj(&p, &m);
    let (_, report) = load_mesh_with_report(&p).unwrap();
    assert_eq!(report.degenerate_dropped, 2);
    assert_eq!(report.faces, 12);
    // Only degenerate faces: an error.
    let p = dir.join("all.obj");
    std::fs::write(&p, "v 0 0 0\nv 0.1 0 0\nv 0.2 0 0\nf 1 2 3\nf 1 1 2\n").unwrap();
    let e = expect_error(&p, &["2 of 2 faces are degenerate", "leaving 0"]);
    assert!(matches!(e, ObjectError::Degenerate { .. }));
    // Mostly degenerate: an error too.
    let mut s = String::from("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 2 3\n");
    for _ in 0..5 {
        s += "f 1 1 2\n";
    }
    let p = dir.join("most.obj");
    std::fs::write(&p, s).unwrap();
    expect_error(&p, &["5 of 6 faces"]);
}

#[test]
fn millimetre_mesh_is_refused_unless_declared() {
    let dir = crate::common::temp_dir("object-err-mm");
    let mut m = embedded("can").unwrap();
    m.transform(1000.0, &Vector3::zeros());
    let p = dir.join("can_mm.stl");
    write_stl_binary(&p, &m);
    let e = expect_error(&p, &["millimetres", "Units::Millimetres"]);
    assert!(matches!(e, ObjectError::LooksLikeMillimetres { .. }));
    let options = ObjectOptions {
        units: Units::Millimetres,
        sdf: SdfParams {
            voxel: 0.004,
            ..Default::default()
        },
        n_surface: 10,
        ..Default::default()
    };
    let model = ObjectModel::load(p.as_path(), "can", Scaling::Metric, &options).unwrap();
    assert!(
        (model.bounds.extent().z - 0.1).abs() < 1e-5,
        "{:?}",
        model.bounds
    );
}

#[test]
fn decomposition_failure_names_the_object() {
    // A flat square has no volume to decompose.
    let flat = Mesh::new(
        vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.1, 0.0, 0.0),
            Point3::new(0.1, 0.1, 0.0),
            Point3::new(0.0, 0.1, 0.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    let e = decompose(&flat, "flat-square", &ConvexParams::default(), None).unwrap_err();
    assert!(matches!(e, ObjectError::Decomposition { .. }));
    assert!(e.to_string().contains("flat-square"), "{e}");
}

#[test]
#[ignore]
fn measure_ycb() {
    let Some(dir) = crate::common::ycb_dir() else {
        return;
    };
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    let (mut degenerate, mut open) = (0, 0);
    for p in &paths {
        let (_, r) = load_mesh_with_report(p).unwrap();
        degenerate += (r.degenerate_dropped > 0) as usize;
        open += (!r.topology.is_watertight()) as usize;
    }
    println!(
        "{} meshes: {degenerate} with degenerate faces, {open} not watertight after dropping them",
        paths.len()
    );
    let mut items: Vec<(String, Mesh)> = embedded_objects()
        .into_iter()
        .map(|(n, m)| (n.to_string(), centred(m)))
        .collect();
    for n in [
        "025_mug",
        "024_bowl",
        "006_mustard_bottle",
        "035_power_drill",
    ] {
        items.push((
            n.into(),
            centred(load_mesh(dir.join(format!("{n}.stl"))).unwrap()),
        ));
    }
    for (name, m) in items {
        let t = std::time::Instant::now();
        let g = SdfGrid::build(&m, &SdfParams::default());
        let build = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let d = decompose(&m, &name, &ConvexParams::default(), None).unwrap();
        let dt = t.elapsed().as_secs_f64();
        let verts = d.pieces.iter().map(|p| p.vertices.len()).max().unwrap();
        println!("{name:20} grid {:?} build {build:.2} s (winding-settled {}) | vhacd {dt:.2} s, {} pieces (max {verts} vertices, {} slivers dropped)", g.dims(), g.stats.by_winding, d.pieces.len(), d.dropped);
    }
}

#[test]
fn convex_decomposition_is_deterministic_without_a_cache() {
    // Validation results must not depend on whether a machine had the cache.
    let mesh = centred(embedded("mug").unwrap());
    let a = decompose(&mesh, "mug", &ConvexParams::default(), None).unwrap();
    let b = decompose(&mesh, "mug", &ConvexParams::default(), None).unwrap();
    assert!(!a.from_cache && !b.from_cache);
    assert_eq!(a.pieces, b.pieces);
}
