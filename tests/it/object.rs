//! Tests of the object module.
use dualgrasp::object::*;

#[test]
#[ignore]
fn ycb_stats() {
    let Some(dir) = crate::common::ycb_dir() else { return };
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    for p in names {
        let (m, r) = load_mesh_with_report(&p).unwrap();
        // boundary loop sizes
        let mut edges = std::collections::HashMap::<(u32, u32), i32>::new();
        for f in &m.faces { for k in 0..3 { let (a, b) = (f[k], f[(k + 1) % 3]); *edges.entry((a.min(b), a.max(b))).or_default() += 1; } }
        let bverts: Vec<u32> = edges.iter().filter(|(_, &c)| c == 1).flat_map(|(&(a, b), _)| [a, b]).collect();
        let mut ext = 0.0f64;
        if !bverts.is_empty() {
            // crude: diameter of all boundary vertices
            let pts: Vec<_> = bverts.iter().map(|&i| m.vertices[i as usize]).collect();
            for a in pts.iter().step_by(7) { for b in pts.iter().step_by(7) { ext = ext.max((a - b).norm()); } }
        }
        println!("{:32} v{:6} f{:6} degen {:3} boundary {:5} nonman {:4} misor {:4} vol {:+.2e} diag {:.3} bdiam {:.4}", p.file_name().unwrap().to_string_lossy(), r.vertices, r.faces, r.degenerate_dropped, r.topology.boundary_edges, r.topology.non_manifold_edges, r.topology.misoriented_edges, m.signed_volume(), m.bounds().diagonal(), ext);
    }
}

#[test]
#[ignore]
fn sdf_probe() {
    use nalgebra::{Point3, Vector3};
    use rand::{Rng, SeedableRng};
    let mut items: Vec<(String, Mesh)> = embedded_objects().into_iter().map(|(n, m)| (n.to_string(), m)).collect();
    if let Some(dir) = crate::common::ycb_dir() {
        for n in ["025_mug", "024_bowl", "006_mustard_bottle", "035_power_drill"] {
            items.push((n.into(), load_mesh(dir.join(format!("{n}.stl"))).unwrap()));
        }
    }
    for (name, m) in items {
        let t = m.topology();
        let t0 = std::time::Instant::now();
        let g = SdfGrid::build(&m, &SdfParams::default());
        let bt = t0.elapsed();
        let tm = m.to_trimesh();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut worst = 0.0f64; let mut bad = 0;
        let n = 2000;
        for _ in 0..n {
            let f = rng.random_range(0..m.faces.len());
            let [a, b, c] = m.triangle(f);
            let (u, v): (f64, f64) = (rng.random(), rng.random());
            let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
            let s = a + (b - a) * u + (c - a) * v;
            let dir = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5).normalize();
            let p: Point3<f64> = s + dir * rng.random_range(0.0..0.02);
            let w = winding_number(&m, &p);
            let exact = exact_distance(&tm, &p) * if w > 0.5 { -1.0 } else { 1.0 };
            let e = (g.distance(&p) - exact).abs();
            if e > 0.0005 { bad += 1; }
            worst = worst.max(e);
        }
        println!("{name:20} {t:?} vol {:.2e} dims {:?} build {:?} stats {:?} worst {:.5} bad {bad}/{n}", m.signed_volume(), g.dims(), bt, g.stats, worst);
    }
}
