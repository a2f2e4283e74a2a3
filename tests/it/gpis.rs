//! Partial observations, the GPIS shape model, and SpringGrasp's terms (E_uncer, the
//! convex force-closure metric, E_sp).
use std::time::Instant;

use dualgrasp::energy::terms::convex_fc::{convex_force_closure, ConvexFcParams};
use dualgrasp::energy::terms::spring::{
    contact_margin, margin_energy, spring_energy, SpringContact, SpringError, SpringGrad,
};
use dualgrasp::energy::terms::uncertainty::uncertainty;
use dualgrasp::energy::ObjectField;
use dualgrasp::object::{embedded, exact_distance, place, sample_surface, Mesh, Scaling, Units};
use dualgrasp::partial::gpis::{Gpis, GpisError, GpisGrid, GpisParams};
use dualgrasp::partial::observe::{default_views, observe, positions, ObserveError, Sensor};
use nalgebra::Point3;

use dualgrasp::V3;

/// An embedded object, centred on its bounding box (the object frame).
fn object(name: &str) -> Mesh {
    let mut m = embedded(name).unwrap();
    place("test", &mut m, Units::Metres, Scaling::Metric).unwrap();
    m
}

fn cloud(mesh: &Mesh, views: usize, seed: u64) -> Vec<Point3<f64>> {
    positions(
        &observe(
            mesh,
            &default_views(views).unwrap(),
            &Sensor::default(),
            seed,
        )
        .unwrap(),
    )
}

fn fit(mesh: &Mesh, views: usize) -> Gpis {
    Gpis::fit(&cloud(mesh, views, 1), &GpisParams::default()).unwrap()
}

/// First-order distance estimate |m| / ‖∇m‖ of the GPIS at p, metres.
fn gpis_distance(g: &Gpis, p: &Point3<f64>) -> f64 {
    let (m, grad) = g.mean_gradient(p);
    m.abs() / grad.norm().max(1e-12)
}

fn nearest(cloud: &[Point3<f64>], p: &Point3<f64>) -> f64 {
    cloud
        .iter()
        .map(|q| (q - p).norm())
        .fold(f64::INFINITY, f64::min)
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

// ---------------------------------------------------------------- observe

#[test]
fn observe_is_deterministic_for_a_seed() {
    let mesh = object("can");
    let views = default_views(2).unwrap();
    let a = observe(&mesh, &views, &Sensor::default(), 5).unwrap();
    let b = observe(&mesh, &views, &Sensor::default(), 5).unwrap();
    let c = observe(&mesh, &views, &Sensor::default(), 6).unwrap();
    assert!(!a.is_empty());
    assert_eq!(a, b, "same seed, same cloud");
    assert_ne!(a, c, "another seed draws other noise");
    assert!(a.iter().any(|o| o.view == 0) && a.iter().any(|o| o.view == 1));
}

#[test]
fn observed_points_lie_on_the_mesh_within_the_noise_with_outward_normals() {
    let mesh = object("can");
    let tri = mesh.to_trimesh();
    for noise in [0.0, 0.002] {
        let sensor = Sensor {
            noise,
            ..Sensor::default()
        };
        let pts = observe(&mesh, &default_views(3).unwrap(), &sensor, 3).unwrap();
        let worst = pts
            .iter()
            .map(|o| exact_distance(&tri, &o.point.position).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 5.0 * noise + 1e-9,
            "noise {noise}: a point is {worst:.5} m off the mesh"
        );
        for o in &pts {
            let p = o.point.position;
            assert!((o.point.normal.norm() - 1.0).abs() < 1e-9);
            // The can (r 0.034, h 0.1, centred, 48 facets): outward is ±z on the caps,
            // radial on the side; points near the rim may be on either.
            let tol = 5.0 * noise + 1e-6;
            let r = (p.x * p.x + p.y * p.y).sqrt();
            let on_cap =
                p.z.abs() > 0.05 - tol && o.point.normal.dot(&(V3::z() * p.z.signum())) > 0.9;
            let on_side = r > 0.034 * (std::f64::consts::PI / 48.0).cos() - tol
                && o.point.normal.dot(&V3::new(p.x, p.y, 0.0).normalize()) > 0.9;
            assert!(
                on_cap || on_side,
                "normal {:?} at {p:?} is not outward",
                o.point.normal
            );
        }
    }
}

#[test]
fn more_views_cover_more_of_the_surface() {
    let mesh = object("box");
    let truth = sample_surface(&mesh, 400, 4, 11);
    let coverage = |views: usize| {
        let c = cloud(&mesh, views, 2);
        truth
            .iter()
            .filter(|s| nearest(&c, &s.position) < 0.006)
            .count() as f64
            / truth.len() as f64
    };
    let (c1, c2, c3) = (coverage(1), coverage(2), coverage(3));
    eprintln!("box coverage: 1 view {c1:.2}, 2 views {c2:.2}, 3 views {c3:.2}");
    assert!(
        c1 > 0.1 && c1 < c2 && c2 < c3,
        "coverage 1/2/3 views: {c1:.2} {c2:.2} {c3:.2}"
    );
}

#[test]
fn observe_rejects_bad_requests() {
    let mesh = object("ball");
    assert_eq!(
        default_views(0).unwrap_err(),
        ObserveError::ViewCount { count: 0 }
    );
    assert!(matches!(
        default_views(4),
        Err(ObserveError::ViewCount { count: 4 })
    ));
    assert!(matches!(
        observe(&mesh, &[V3::zeros()], &Sensor::default(), 0),
        Err(ObserveError::BadView { index: 0, .. })
    ));
    let close = Sensor {
        distance: 0.01,
        ..Sensor::default()
    };
    let e = observe(&mesh, &default_views(1).unwrap(), &close, 0).unwrap_err();
    assert!(e.to_string().contains("move the camera back"), "{e}");
    let nan = Sensor {
        noise: f64::NAN,
        ..Sensor::default()
    };
    assert!(matches!(
        observe(&mesh, &default_views(1).unwrap(), &nan, 0),
        Err(ObserveError::BadSensor { .. })
    ));
}

// ---------------------------------------------------------------- GPIS

#[test]
fn gpis_mean_is_near_zero_on_held_out_surface_points() {
    for name in ["can", "box"] {
        let mesh = object(name);
        let c = cloud(&mesh, 3, 1);
        let g = Gpis::fit(&c, &GpisParams::default()).unwrap();
        // True surface samples the fit never saw (another sampler, not the sensor), in the
        // observed region.
        let truth = sample_surface(&mesh, 400, 4, 99);
        let seen: Vec<f64> = truth
            .iter()
            .filter(|s| nearest(&c, &s.position) < 0.005)
            .map(|s| gpis_distance(&g, &s.position))
            .collect();
        let all: Vec<f64> = truth
            .iter()
            .map(|s| gpis_distance(&g, &s.position))
            .collect();
        let (med, p90, all_med) = (
            quantile(seen.clone(), 0.5),
            quantile(seen.clone(), 0.9),
            quantile(all, 0.5),
        );
        eprintln!("{name}, 3 views: {} seen held-out points, |d| median {med:.4} m, 90% {p90:.4} m; all points median {all_med:.4} m", seen.len());
        assert!(seen.len() > 100);
        assert!(
            med < 0.003 && p90 < 0.008,
            "{name}: held-out error median {med:.4} m, 90 % {p90:.4} m"
        );
    }
}

#[test]
fn gpis_has_the_right_sign_inside_and_outside() {
    let mesh = object("can");
    let tri = mesh.to_trimesh();
    for views in [1, 3] {
        let g = fit(&mesh, views);
        // Inside: the axis, well within the can (r 0.034, half height 0.05).
        for p in [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.02],
            [-0.015, 0.0, -0.02],
            [0.0, -0.015, 0.03],
        ] {
            let p = Point3::from(p);
            assert!(
                g.query(&p).mean < 0.0,
                "{views} views: inside point {p:?} has mean {}",
                g.query(&p).mean
            );
        }
        // Outside: 2 cm off the side. With one view (from +x)
        // only the seen half: the back is a guess there (the variance test covers it); with
        // three views all around.
        let around: &[i32] = if views == 1 {
            &[-1, 0, 1]
        } else {
            &[0, 1, 2, 3, 4, 5, 6, 7]
        };
        for &k in around {
            let a = k as f64 * std::f64::consts::TAU / 8.0;
            let p = Point3::new(0.054 * a.cos(), 0.054 * a.sin(), 0.0);
            assert!(exact_distance(&tri, &p) > 0.0);
            let q = g.query(&p);
            assert!(
                q.mean > 0.0,
                "{views} views: outside point {p:?} has mean {}",
                q.mean
            );
        }
        // Above the top (every default view looks down at 30°; the bottom is never seen).
        for p in [[0.0, 0.0, 0.07], [0.01, -0.01, 0.065]] {
            let p = Point3::from(p);
            assert!(
                g.query(&p).mean > 0.0,
                "{views} views: outside point {p:?} has mean {}",
                g.query(&p).mean
            );
        }
    }
}

#[test]
fn gpis_variance_grows_away_from_observed_points() {
    let mesh = object("can");
    let one = fit(&mesh, 1);
    let three = fit(&mesh, 3);
    // The single view looks from +x (azimuth 0): the front side x > 0 is seen, the back not.
    let truth = sample_surface(&mesh, 300, 4, 5);
    let mean_var = |g: &Gpis, front: bool| {
        let v: Vec<f64> = truth
            .iter()
            .filter(|s| (s.position.x > 0.02) == front && s.position.x.abs() > 0.02)
            .map(|s| g.query(&s.position).variance)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (front, back, back3) = (
        mean_var(&one, true),
        mean_var(&one, false),
        mean_var(&three, false),
    );
    eprintln!(
        "can variance: 1 view front {front:.3e}, back {back:.3e}; 3 views back {back3:.3e} (m³)"
    );
    assert!(
        back > 3.0 * front,
        "1 view: back {back:.3e} vs front {front:.3e}"
    );
    assert!(
        back3 < 0.5 * back,
        "back side: 3 views {back3:.3e} vs 1 view {back:.3e}"
    );
    // And it keeps growing away from the object along a ray.
    let v: Vec<f64> = [0.04, 0.06, 0.08]
        .iter()
        .map(|&x| one.query(&Point3::new(x, 0.0, 0.0)).variance)
        .collect();
    assert!(v[0] < v[1] && v[1] < v[2], "variance along +x: {v:?}");
}

#[test]
fn gpis_gradients_match_finite_differences() {
    let mesh = object("box");
    let g = fit(&mesh, 2);
    let h = 1e-6;
    for p in [
        [0.03, 0.01, 0.05],
        [-0.07, 0.02, -0.09],
        [0.0, -0.035, 0.0],
        [0.05, 0.04, 0.1],
    ] {
        let p = Point3::from(p);
        let q = g.query(&p);
        let (vm, gm) = g.mean_gradient(&p);
        let (vv, gv) = g.variance_gradient(&p);
        assert_eq!((vm, gm), (q.mean, q.gradient));
        assert!((vv - q.variance).abs() <= 1e-12 * vv.abs().max(1e-9));
        for a in 0..3 {
            let mut e = V3::zeros();
            e[a] = h;
            let fd_m = (g.query(&(p + e)).mean - g.query(&(p - e)).mean) / (2.0 * h);
            let fd_v = (g.query(&(p + e)).variance - g.query(&(p - e)).variance) / (2.0 * h);
            assert!(
                (fd_m - gm[a]).abs() < 1e-5 * gm.norm().max(1.0),
                "mean grad {a} at {p:?}: {} vs fd {fd_m}",
                gm[a]
            );
            assert!(
                (fd_v - gv[a]).abs() < 1e-4 * gv.norm().max(1e-6),
                "variance grad {a} at {p:?}: {} vs fd {fd_v}",
                gv[a]
            );
        }
    }
}

#[test]
fn gpis_as_the_energys_object_field() {
    let mesh = object("can");
    let g = fit(&mesh, 2);
    // Far away (past the exterior box): positive, growing, gradient pointing away.
    let far = V3::new(0.4, 0.1, 0.2);
    let (d, grad) = g.distance_gradient(&far);
    let (d2, _) = g.distance_gradient(&(far * 1.5));
    assert!(d > 0.3 && d2 > d, "far distances {d} {d2}");
    assert!(grad.dot(&far) > 0.0);
    // Inside negative; on the seen side, scaled by the Lipschitz estimate, it does not
    // overstate the true distance (E_pen's culling relies on that) beyond the fit's noise.
    assert!(g.distance(&V3::zeros()) < 0.0);
    let s = g.sample(&V3::new(0.034, 0.0, 0.0));
    assert!(
        (s.normal.norm() - 1.0).abs() < 1e-9 && s.normal.x > 0.8,
        "normal on the seen side {:?}",
        s.normal
    );
    for k in 0..20 {
        let x = 0.034 + 0.005 * k as f64;
        let d = g.distance(&V3::new(x, 0.0, 0.0));
        assert!(
            d <= (x - 0.034) + 0.01,
            "at x = {x}: GPIS distance {d} over the true {}",
            x - 0.034
        );
    }
}

#[test]
fn gpis_rejects_bad_clouds() {
    let p = GpisParams::default();
    assert_eq!(Gpis::fit(&[], &p).unwrap_err(), GpisError::EmptyCloud);
    let nan = [Point3::new(0.0, 0.0, 0.0), Point3::new(f64::NAN, 0.0, 0.0)];
    let e = Gpis::fit(&nan, &p).unwrap_err();
    assert!(
        matches!(e, GpisError::NonFinitePoint { index: 1, .. }),
        "{e}"
    );
    let spot = [Point3::new(0.1, 0.1, 0.1); 10];
    assert!(matches!(
        Gpis::fit(&spot, &p),
        Err(GpisError::Degenerate { .. })
    ));
    let bad = GpisParams {
        surface_noise: 0.0,
        ..p
    };
    let e = Gpis::fit(&cloud(&object("ball"), 1, 0), &bad).unwrap_err();
    assert!(e.to_string().contains("surface_noise"), "{e}");
}

#[test]
fn uncertainty_energy_sums_variances_with_their_gradient() {
    let g = fit(&object("ball"), 1);
    let pts = [
        V3::new(0.04, 0.0, 0.0),
        V3::new(-0.04, 0.0, 0.01),
        V3::new(0.0, 0.03, -0.02),
    ];
    let mut grad = [V3::zeros(); 3];
    let e = uncertainty(&pts, &g, 2.0, Some(&mut grad));
    let sum: f64 = pts
        .iter()
        .map(|p| g.query(&Point3::from(*p)).variance)
        .sum();
    assert!((e - sum).abs() < 1e-15);
    let h = 1e-6;
    for i in 0..3 {
        for a in 0..3 {
            let mut q = pts;
            q[i][a] += h;
            let up = uncertainty(&q, &g, 0.0, None);
            q[i][a] -= 2.0 * h;
            let fd = (up - uncertainty(&q, &g, 0.0, None)) / (2.0 * h);
            assert!(
                (2.0 * fd - grad[i][a]).abs() < 1e-4 * grad[i].norm().max(1e-6),
                "E_uncer grad [{i}][{a}]: {} vs fd {}",
                grad[i][a],
                2.0 * fd
            );
        }
    }
}

/// `cargo test --release -- --ignored --nocapture gpis_benchmark`: fit and query cost and
/// held-out error at 1, 2 and 3 views.
#[test]
#[ignore]
fn gpis_benchmark() {
    for name in ["can", "box", "bottle"] {
        let mesh = object(name);
        let truth = sample_surface(&mesh, 500, 4, 99);
        for views in 1..=3 {
            let t = Instant::now();
            let c = cloud(&mesh, views, 1);
            let t_obs = t.elapsed().as_secs_f64();
            let reps = 5;
            let t = Instant::now();
            let mut g = None;
            for _ in 0..reps {
                g = Some(Gpis::fit(&c, &GpisParams::default()).unwrap());
            }
            let t_fit = t.elapsed().as_secs_f64() / reps as f64;
            let g = g.unwrap();
            let probes: Vec<Point3<f64>> = truth.iter().map(|s| s.position).collect();
            let t = Instant::now();
            let mut acc = 0.0;
            for p in &probes {
                acc += g.mean_gradient(p).0;
            }
            let t_mean = t.elapsed().as_secs_f64() / probes.len() as f64;
            let t = Instant::now();
            for p in &probes {
                acc += g.query(p).variance;
            }
            let t_query = t.elapsed().as_secs_f64() / probes.len() as f64;
            let t = Instant::now();
            for p in &probes {
                acc += g.variance_gradient(p).0;
            }
            let t_vg = t.elapsed().as_secs_f64() / probes.len() as f64;
            let seen: Vec<f64> = truth
                .iter()
                .filter(|s| nearest(&c, &s.position) < 0.005)
                .map(|s| gpis_distance(&g, &s.position))
                .collect();
            let all: Vec<f64> = truth
                .iter()
                .map(|s| gpis_distance(&g, &s.position))
                .collect();
            println!(
                "{name:7} {views} view(s): cloud {:5} pts ({:.1} ms), fit {} pts {:.2} ms, mean+grad {:.2} µs, query (mean, grad, var) {:.1} µs, var+grad {:.1} µs | held-out |d| seen median {:.2} mm (n {}), all median {:.2} mm, all 90% {:.2} mm, R {:.3} m, scale {:.2} [{acc:.1e}]",
                c.len(), t_obs * 1e3, g.training_points().len(), t_fit * 1e3, t_mean * 1e6, t_query * 1e6, t_vg * 1e6,
                quantile(seen.clone(), 0.5) * 1e3, seen.len(), quantile(all.clone(), 0.5) * 1e3, quantile(all, 0.9) * 1e3, g.kernel_radius(), g.distance_scale()
            );
        }
    }
    let p: Vec<V3> = (0..8)
        .map(|k| {
            let a = k as f64 * 0.785;
            V3::new(0.04 * a.cos(), 0.04 * a.sin(), 0.01 * (k % 3) as f64 - 0.01)
        })
        .collect();
    let n: Vec<V3> = p.iter().map(|x| x.normalize()).collect();
    let t = Instant::now();
    for _ in 0..50 {
        convex_force_closure(&p, &n, &ConvexFcParams::default()).unwrap();
    }
    println!(
        "convex force closure, 8 contacts: {:.0} µs per solve",
        t.elapsed().as_secs_f64() / 50.0 * 1e6
    );
}

// ---------------------------------------------------------------- convex force closure

fn sphere_contacts(dirs: &[[f64; 3]], r: f64) -> (Vec<V3>, Vec<V3>) {
    let n: Vec<V3> = dirs.iter().map(|d| V3::from(*d).normalize()).collect();
    (n.iter().map(|n| n * r).collect(), n)
}

#[test]
fn convex_metric_is_zero_for_force_closure_contacts() {
    let params = ConvexFcParams {
        mu: 0.5,
        f_min: 1.0,
    };
    let tetra = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    let octa = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    // Two antipodal pairs off the centre line, balanced only with friction.
    let pinch = [
        [1.0, 0.2, 0.1],
        [-1.0, -0.2, -0.1],
        [0.3, 1.0, 0.0],
        [-0.3, -1.0, 0.0],
    ];
    for (name, dirs) in [
        ("tetrahedron", &tetra[..]),
        ("octahedron", &octa[..]),
        ("pinch", &pinch[..]),
    ] {
        let (p, n) = sphere_contacts(dirs, 0.04);
        let r = convex_force_closure(&p, &n, &params).unwrap();
        assert!(r.value < 1e-6, "{name}: E_fc {}", r.value);
        for (f, n) in r.forces.iter().zip(&n) {
            assert!(
                f.dot(n) <= -params.f_min * (1.0 - 1e-6),
                "{name}: a force does not push F_min: {f:?}"
            );
            let tangential = (f - n * f.dot(n)).norm();
            assert!(
                tangential <= params.mu * -f.dot(n) * (1.0 + 1e-6) + 1e-9,
                "{name}: a force leaves the friction cone"
            );
        }
        let g = r
            .grad_p
            .iter()
            .chain(&r.grad_n)
            .map(|g| g.norm())
            .fold(0.0, f64::max);
        assert!(g < 1e-3, "{name}: gradient {g} at a force-closure optimum");
    }
}

#[test]
fn convex_metric_is_positive_when_contacts_cannot_resist_a_wrench() {
    let params = ConvexFcParams {
        mu: 0.5,
        f_min: 1.0,
    };
    // All on the upper cap: nothing pushes up.
    let (p, n) = sphere_contacts(
        &[
            [0.3, 0.0, 1.0],
            [-0.2, 0.3, 1.0],
            [-0.1, -0.3, 1.0],
            [0.0, 0.0, 1.0],
        ],
        0.04,
    );
    let r = convex_force_closure(&p, &n, &params).unwrap();
    // Each contact pushes down by at least F_min·cos(tilt) − μ·… : clearly positive.
    assert!(r.value > 1.0, "one-sided E_fc {}", r.value);
    assert!((r.value - (r.net_force + r.net_torque)).abs() < 1e-6);
    // A single contact never balances: E_fc ≥ F_min.
    let (p, n) = sphere_contacts(&[[1.0, 0.0, 0.0]], 0.04);
    assert!(convex_force_closure(&p, &n, &params).unwrap().value > 0.99);
    // More friction can only help.
    let (p, n) = sphere_contacts(&[[1.0, 0.0, 0.3], [-1.0, 0.0, 0.3], [0.0, 1.0, 0.3]], 0.04);
    let lo = convex_force_closure(
        &p,
        &n,
        &ConvexFcParams {
            mu: 0.1,
            f_min: 1.0,
        },
    )
    .unwrap()
    .value;
    let hi = convex_force_closure(
        &p,
        &n,
        &ConvexFcParams {
            mu: 0.6,
            f_min: 1.0,
        },
    )
    .unwrap()
    .value;
    assert!(lo > 0.1 && hi < 1e-6, "μ 0.1: {lo}, μ 0.6: {hi}");
}

#[test]
fn convex_metric_gradient_matches_finite_differences() {
    let params = ConvexFcParams {
        mu: 0.3,
        f_min: 1.0,
    };
    // A one-sided, asymmetric set on a box-like object (not a sphere: torques matter).
    let p = vec![
        V3::new(0.03, 0.01, 0.05),
        V3::new(-0.02, 0.03, 0.05),
        V3::new(0.05, -0.02, 0.01),
        V3::new(-0.01, -0.03, 0.04),
    ];
    let n = vec![
        V3::new(0.1, 0.0, 1.0).normalize(),
        V3::new(-0.2, 0.1, 1.0).normalize(),
        V3::new(1.0, 0.0, 0.3).normalize(),
        V3::new(0.0, -0.3, 1.0).normalize(),
    ];
    let r = convex_force_closure(&p, &n, &params).unwrap();
    assert!(
        r.value > 0.5 && r.net_force > 1e-3,
        "a smooth, positive case: {} ({} N, {} N·m)",
        r.value,
        r.net_force,
        r.net_torque
    );
    let h = 1e-5;
    let val = |p: &[V3], n: &[V3]| convex_force_closure(p, n, &params).unwrap().value;
    for i in 0..p.len() {
        for a in 0..3 {
            let (mut pu, mut pd) = (p.clone(), p.clone());
            pu[i][a] += h;
            pd[i][a] -= h;
            let fd = (val(&pu, &n) - val(&pd, &n)) / (2.0 * h);
            assert!(
                (fd - r.grad_p[i][a]).abs() < 2e-3 * (1.0 + fd.abs()),
                "∂E/∂p[{i}][{a}]: dual {} vs fd {fd}",
                r.grad_p[i][a]
            );
            let (mut nu, mut nd) = (n.clone(), n.clone());
            nu[i][a] += h;
            nd[i][a] -= h;
            let fd = (val(&p, &nu) - val(&p, &nd)) / (2.0 * h);
            assert!(
                (fd - r.grad_n[i][a]).abs() < 2e-3 * (1.0 + fd.abs()),
                "∂E/∂n[{i}][{a}]: dual {} vs fd {fd}",
                r.grad_n[i][a]
            );
        }
    }
}

#[test]
fn convex_metric_rejects_bad_input() {
    let p = [V3::new(0.04, 0.0, 0.0)];
    assert!(convex_force_closure(&p, &[], &ConvexFcParams::default()).is_err());
    assert!(
        convex_force_closure(&p, &[V3::zeros()], &ConvexFcParams::default())
            .unwrap_err()
            .to_string()
            .contains("normal is zero")
    );
    assert!(convex_force_closure(
        &[V3::new(f64::NAN, 0.0, 0.0)],
        &[V3::x()],
        &ConvexFcParams::default()
    )
    .is_err());
    assert!(convex_force_closure(
        &p,
        &[V3::x()],
        &ConvexFcParams {
            mu: -1.0,
            f_min: 1.0
        }
    )
    .is_err());
}

// ---------------------------------------------------------------- E_sp

fn ring(r: f64, depth: f64, gain: f64) -> Vec<SpringContact> {
    (0..3)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 3.0;
            let n = V3::new(a.cos(), a.sin(), 0.0);
            SpringContact {
                p: n * r,
                n,
                target: n * (r - depth),
                gain,
            }
        })
        .collect()
}

#[test]
fn spring_energy_follows_the_appendix_on_hand_made_cases() {
    let mu = 0.5;
    let c = 1.0 / (1.0f64 + mu * mu).sqrt();
    // The two branches of the per-contact term, by hand.
    assert!(
        (margin_energy(0.2, mu) - -(1.2f64).ln()).abs() < 1e-15,
        "main branch"
    );
    assert!(
        (margin_energy(-0.5, mu) - -(0.5f64).ln()).abs() < 1e-15,
        "main branch"
    );
    let eps = -1.2; // f̂·n_in = ε + c = −0.306: leaky
    assert!(
        (margin_energy(eps, mu) - -(eps + c + 1.0).ln()).abs() < 1e-15,
        "leaky branch"
    );
    assert!(
        margin_energy(-1.0, mu).is_finite(),
        "ε = −1 is in the leaky branch"
    );
    // The margin: a force along the inward normal has ε = 1 − c; tangential ε = −c; outward −1 − c.
    assert!((contact_margin(&-V3::x(), &V3::x(), mu) - (1.0 - c)).abs() < 1e-15);
    assert!((contact_margin(&V3::y(), &V3::x(), mu) + c).abs() < 1e-15);
    assert!((contact_margin(&V3::x(), &V3::x(), mu) + 1.0 + c).abs() < 1e-15);

    // Three springs pushing straight in, 120° apart on a sphere: already in equilibrium,
    // ε = 1 − c at both states, E_sp = −6 log(2 − c).
    let e = spring_energy(&ring(0.04, 0.01, 100.0), mu, None).unwrap();
    assert!(
        (e.value - -6.0 * (2.0 - c).ln()).abs() < 1e-9,
        "E_sp {} vs {}",
        e.value,
        -6.0 * (2.0 - c).ln()
    );
    assert!(
        (e.rotation - nalgebra::Matrix3::identity()).norm() < 1e-9 && e.translation.norm() < 1e-12
    );
    assert_eq!(e.leaky, 0);

    // One target outside the object (pulling, 80° off the outward normal): ε(t₀) ≤ −1 is in
    // the leaky branch; the value is the appendix's sum over both states of the
    // per-contact terms, with the margins at the reported equilibrium.
    let mut s = ring(0.04, 0.01, 100.0);
    let t = V3::new(-s[0].n.y, s[0].n.x, 0.0);
    s[0].target =
        s[0].p + (s[0].n * 10f64.to_radians().sin() + t * 10f64.to_radians().cos()) * 0.01;
    s[1].gain = 150.0;
    let e = spring_energy(&s, mu, None).unwrap();
    assert!(
        e.margins_initial[0] <= -1.0 && e.leaky >= 1,
        "margins {:?}",
        e.margins_initial
    );
    let mut by_hand = 0.0;
    for (i, sc) in s.iter().enumerate() {
        let f0 = (sc.target - sc.p) * sc.gain;
        let q = e.rotation * sc.p + e.translation;
        let feq = (sc.target - q) * sc.gain;
        let (m0, m1) = (
            contact_margin(&f0, &sc.n, mu),
            contact_margin(&feq, &(e.rotation * sc.n), mu),
        );
        assert!(
            (m0 - e.margins_initial[i]).abs() < 1e-12
                && (m1 - e.margins_equilibrium[i]).abs() < 1e-12
        );
        by_hand += margin_energy(m0, mu) + margin_energy(m1, mu);
    }
    assert!(
        (e.value - by_hand).abs() < 1e-12,
        "E_sp {} vs the appendix's sum {by_hand}",
        e.value
    );
    // The equilibrium is one: spring forces and torques balance there.
    let (mut force, mut torque) = (V3::zeros(), V3::zeros());
    for sc in &s {
        let q = e.rotation * sc.p + e.translation;
        let f = (sc.target - q) * sc.gain;
        force += f;
        torque += q.cross(&f);
    }
    assert!(
        force.norm() < 1e-9 && torque.norm() < 1e-10,
        "net force {force:?}, torque {torque:?} at the equilibrium"
    );

    // Degenerate layouts are errors, not NaNs.
    assert!(matches!(
        spring_energy(&ring(0.04, 0.01, 1.0)[..2], mu, None),
        Err(SpringError::TooFew { contacts: 2 })
    ));
    let mut same = ring(0.04, 0.01, 1.0);
    for sc in &mut same {
        sc.target = V3::zeros();
    }
    assert_eq!(
        spring_energy(&same, mu, None).unwrap_err(),
        SpringError::Degenerate
    );
    let mut bad = ring(0.04, 0.01, 1.0);
    bad[2].gain = 0.0;
    assert!(spring_energy(&bad, mu, None)
        .unwrap_err()
        .to_string()
        .contains("gain"));
}

/// Adds `d` to coordinate `a` of the contact's p (0), n (1) or target (2).
fn bump(c: &mut SpringContact, field: usize, a: usize, d: f64) {
    match field {
        0 => c.p[a] += d,
        1 => c.n[a] += d,
        _ => c.target[a] += d,
    }
}

#[test]
fn spring_energy_gradient_matches_finite_differences() {
    let mu = 0.5;
    // A generic 4-contact grasp, one contact in the leaky branch at t₀.
    let mut s = vec![
        SpringContact {
            p: V3::new(0.04, 0.0, 0.01),
            n: V3::new(1.0, 0.0, 0.2).normalize(),
            target: V3::new(0.02, 0.005, 0.0),
            gain: 80.0,
        },
        SpringContact {
            p: V3::new(-0.03, 0.025, 0.0),
            n: V3::new(-0.8, 0.6, 0.0),
            target: V3::new(-0.01, 0.01, 0.005),
            gain: 120.0,
        },
        SpringContact {
            p: V3::new(0.0, -0.04, -0.01),
            n: V3::new(0.0, -1.0, -0.1).normalize(),
            target: V3::new(0.003, -0.015, 0.0),
            gain: 100.0,
        },
        SpringContact {
            p: V3::new(0.0, 0.0, 0.05),
            n: V3::z(),
            target: V3::new(0.0, 0.02, 0.05),
            gain: 160.0,
        },
    ];
    s[3].target = s[3].p + V3::new(0.0, 0.02, 0.001);
    let mut g = SpringGrad::default();
    let e = spring_energy(&s, mu, Some(&mut g)).unwrap();
    assert!(
        e.leaky >= 1,
        "the case covers the leaky branch: margins {:?} / {:?}",
        e.margins_initial,
        e.margins_equilibrium
    );
    let val = |s: &[SpringContact]| spring_energy(s, mu, None).unwrap().value;
    let h = 1e-7;
    let close = |fd: f64, an: f64, what: &str| {
        assert!(
            (fd - an).abs() < 1e-4 * (1.0 + fd.abs()),
            "{what}: analytic {an} vs fd {fd}"
        )
    };
    for i in 0..s.len() {
        for a in 0..3 {
            for (field, an) in [(0, g.p[i][a]), (1, g.n[i][a]), (2, g.target[i][a])] {
                let (mut up, mut dn) = (s.clone(), s.clone());
                bump(&mut up[i], field, a, h);
                bump(&mut dn[i], field, a, -h);
                close(
                    (val(&up) - val(&dn)) / (2.0 * h),
                    an,
                    &format!("∂E/∂{}[{i}][{a}]", ["p", "n", "o"][field]),
                );
            }
        }
        let hk = 1e-4;
        let (mut up, mut dn) = (s.clone(), s.clone());
        up[i].gain += hk;
        dn[i].gain -= hk;
        close(
            (val(&up) - val(&dn)) / (2.0 * hk),
            g.gain[i],
            &format!("∂E/∂k[{i}]"),
        );
    }
    assert!(
        g.gain.iter().any(|k| k.abs() > 1e-6),
        "the gains matter: {:?}",
        g.gain
    );
}

/// Planning on the GPIS of a partial view works end to end: the optimiser runs on the
/// fitted field unchanged, its contacts end near the *true* surface (which it never saw),
/// and the grasps go through the MuJoCo validator on the true mesh.
#[test]
fn grasps_planned_on_a_partial_view_land_on_the_true_surface() {
    use dualgrasp::energy::Variant;
    use dualgrasp::optimize::{optimize_variant_on, OptimizeSettings};
    use dualgrasp::partial::{PartialObject, PartialSettings};
    use dualgrasp::validate::{poses_from_records, validate_batch, ValidationConfig, Validator};

    let can = crate::common::can();
    let partial = PartialObject::observe("can", &can.mesh, 3, &PartialSettings::default()).unwrap();
    let plan = partial.planning("can");
    assert!(plan.surface.len() <= dualgrasp::partial::MAX_PEN_POINTS);
    let settings = OptimizeSettings {
        iters: 1500,
        batch: 4,
        seed: 2,
        threads: 2,
        ..OptimizeSettings::default()
    };
    let r = optimize_variant_on(
        &plan,
        crate::common::hands(),
        Variant::Baseline,
        &Variant::Baseline.config(),
        &settings,
        &mut (),
    )
    .unwrap();
    // E_dis on the true grid, from the grasps' own contact points.
    let hands = crate::common::hands();
    let mut true_dis = Vec::new();
    for g in &r.grasps {
        let poses = g.poses().unwrap();
        let mut sum = 0.0;
        for side in dualgrasp::hand::Side::BOTH {
            let hand = hands[side];
            let mut frames = dualgrasp::hand::LinkFrames::new(hand);
            hand.forward(&poses[side], &mut frames);
            for &c in &g.contacts[side] {
                let hp = &hand.contact_candidates()[c];
                let p = frames.point(hp.link, &hp.position);
                sum += can.sdf.distance(&Point3::from(p)).abs();
            }
        }
        true_dis.push(sum);
        assert!(g.left.iter().chain(&g.right).all(|v| v.is_finite()));
    }
    let initial: f64 = r.grasps.iter().map(|g| g.initial_energy.dis).sum::<f64>() / 4.0;
    let mean = true_dis.iter().sum::<f64>() / 4.0;
    eprintln!("planned on 3 views: E_dis on the true can {true_dis:?} (mean {mean:.4} m; initial on the GPIS {initial:.3} m)");
    assert!(
        mean < 0.1 * initial && mean < 0.08,
        "contacts near the true surface: {true_dis:?}"
    );
    let (sides, poses) = poses_from_records(&r.grasps).unwrap();
    let v = Validator::new(
        "can",
        &can.convex().unwrap().pieces,
        &sides,
        &[500.0],
        &ValidationConfig::default(),
    )
    .unwrap();
    let outcomes = validate_batch(&v, &poses, 2, None).unwrap();
    assert_eq!(outcomes.len(), 4);
}

// ---------------------------------------------------------------- GPIS grid

/// Points within 2 cm of the true can surface: surface samples moved along their normals.
fn near_surface(mesh: &Mesh) -> Vec<V3> {
    let truth = sample_surface(mesh, 400, 4, 9);
    let mut out = Vec::new();
    for (i, s) in truth.iter().enumerate() {
        let t = -0.015 + 0.03 * ((i * 7) % 11) as f64 / 10.0;
        out.push(s.position.coords + s.normal * t);
    }
    out
}

#[test]
fn gpis_grid_agrees_with_the_exact_gpis_near_the_surface() {
    let mesh = object("can");
    let points = near_surface(&mesh);
    for views in [1, 3] {
        let g = fit(&mesh, views);
        // The blocked variance solve is the per-point one up to rounding.
        let vs = g.variances(&points[..50]);
        for (p, v) in points.iter().zip(&vs) {
            let exact = g.query(&Point3::from(*p)).variance;
            assert!(
                (v - exact).abs() <= 1e-9 * exact.max(1e-9),
                "variance {v} vs {exact}"
            );
        }
        let t0 = Instant::now();
        let grid = GpisGrid::build(&g, 0.003).unwrap();
        let build = t0.elapsed().as_secs_f64();
        let a = grid.accuracy(&g, &points);
        eprintln!(
            "can, {views} view(s), 3 mm grid {:?} built in {build:.2} s: {a:?}",
            grid.dims()
        );
        assert!(
            a.distance_max < 1.5e-3 && a.distance_mean < 2e-4,
            "distance error {a:?}"
        );
        assert!(a.std_max < 1e-3 && a.std_mean < 2e-4, "σ error {a:?}");
        // The variance it reports is the GPIS's (m³), from the σ channel.
        let p = points[3];
        let (v, _) = ObjectField::variance_gradient(&grid, &p).unwrap();
        let exact = g.query(&Point3::from(p)).variance;
        assert!(
            (v - exact).abs() < 0.05 * exact + 1e-7,
            "variance {v} vs {exact}"
        );
        assert!(grid.max_std() >= g.distance_std_gradient(&Point3::from(p)).0);
    }
}

#[test]
fn gpis_grid_sign_and_variance_follow_the_exact_gpis() {
    let mesh = object("can");
    let one = fit(&mesh, 1);
    let (g1, g3) = (
        GpisGrid::build(&one, 0.003).unwrap(),
        GpisGrid::build(&fit(&mesh, 3), 0.003).unwrap(),
    );
    // Inside negative, outside positive, and past the grid box still positive and growing.
    assert!(g1.distance(&V3::zeros()) < 0.0);
    assert!(g1.distance(&V3::new(0.06, 0.0, 0.0)) > 0.0);
    let (d, grad) = g1.distance_gradient(&V3::new(0.5, 0.1, 0.0));
    assert!(
        d > 0.3 && g1.distance(&V3::new(0.7, 0.1, 0.0)) > d && grad.x > 0.0,
        "far: {d} {grad:?}"
    );
    // σ constant past the grid box (it must not grow with the distance there).
    let (s1, gs) = g1.std_gradient(&V3::new(0.5, 0.0, 0.0));
    assert_eq!(gs.x, 0.0);
    assert_eq!(s1, g1.std_gradient(&V3::new(0.9, 0.0, 0.0)).0);
    // The view looks from +x: the back (x < 0) is uncertain, less so with 3 views.
    let truth = sample_surface(&mesh, 300, 4, 5);
    let mean_var = |g: &GpisGrid, front: bool| {
        let v: Vec<f64> = truth
            .iter()
            .filter(|s| (s.position.x > 0.02) == front && s.position.x.abs() > 0.02)
            .map(|s| {
                ObjectField::variance_gradient(g, &s.position.coords)
                    .unwrap()
                    .0
            })
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (front, back, back3) = (
        mean_var(&g1, true),
        mean_var(&g1, false),
        mean_var(&g3, false),
    );
    eprintln!("can grid variance: 1 view front {front:.3e}, back {back:.3e}; 3 views back {back3:.3e} (m³)");
    assert!(back > 3.0 * front && back3 < 0.5 * back);
    let v: Vec<f64> = [0.04, 0.06, 0.08]
        .iter()
        .map(|&x| g1.std_gradient(&V3::new(x, 0.0, 0.0)).0)
        .collect();
    assert!(v[0] < v[1] && v[1] < v[2], "σ along +x: {v:?}");
    // The seen surface's σ level (what the uncertain margin subtracts): the median at the
    // fit's surface points, the same for the grid, and well below σ on the unseen back.
    let seen = ObjectField::observed_std(&one);
    assert!(
        seen > 0.0 && seen == ObjectField::observed_std(&g1),
        "{seen}"
    );
    let back_std: Vec<f64> = truth
        .iter()
        .filter(|s| s.position.x < -0.02)
        .map(|s| g1.std_gradient(&s.position.coords).0)
        .collect();
    let median_back = {
        let mut b = back_std.clone();
        b.sort_by(f64::total_cmp);
        b[b.len() / 2]
    };
    eprintln!(
        "can, 1 view: σ on the seen surface {:.2} mm, median σ on the unseen back {:.2} mm",
        seen * 1e3,
        median_back * 1e3
    );
    assert!(
        median_back > 2.0 * seen,
        "back σ {median_back} vs seen {seen}"
    );
    // A bad voxel is refused with its reason.
    for bad in [0.0, -0.003, f64::NAN, 1e-5] {
        let e = GpisGrid::build(&one, bad).unwrap_err().to_string();
        assert!(e.contains("grid_voxel"), "{e}");
    }
}

#[test]
fn gpis_grid_gradients_match_finite_differences() {
    let mesh = object("box");
    let g = GpisGrid::build(&fit(&mesh, 2), 0.003).unwrap();
    let h = 1e-7;
    for p in [
        [0.031, 0.011, 0.052],
        [-0.071, 0.021, -0.089],
        [0.0011, -0.0351, 0.0013],
        [0.051, 0.041, 0.1001],
    ] {
        let p = V3::from(p);
        let (_, gd) = g.distance_gradient(&p);
        let (_, gs) = g.std_gradient(&p);
        let (_, gv) = ObjectField::variance_gradient(&g, &p).unwrap();
        for a in 0..3 {
            let mut e = V3::zeros();
            e[a] = h;
            let fd = |f: &dyn Fn(&V3) -> f64| (f(&(p + e)) - f(&(p - e))) / (2.0 * h);
            let fd_d = fd(&|q| g.distance(q));
            let fd_s = fd(&|q| g.std_gradient(q).0);
            let fd_v = fd(&|q| ObjectField::variance_gradient(&g, q).unwrap().0);
            assert!(
                (fd_d - gd[a]).abs() < 1e-5 * gd.norm().max(1.0),
                "distance grad {a} at {p:?}: {} vs fd {fd_d}",
                gd[a]
            );
            assert!(
                (fd_s - gs[a]).abs() < 1e-5 * gs.norm().max(1e-3),
                "σ grad {a} at {p:?}: {} vs fd {fd_s}",
                gs[a]
            );
            assert!(
                (fd_v - gv[a]).abs() < 1e-4 * gv.norm().max(1e-6),
                "variance grad {a} at {p:?}: {} vs fd {fd_v}",
                gv[a]
            );
        }
    }
}
