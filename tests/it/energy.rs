//! Tests of the energy module: every term's gradient against central finite
//! differences, zeros where a term should vanish, configs and variants, a timing.

use crate::common::{can, hands};
use dualgrasp::energy::terms::{contact, ContactGrad, Contacts};
use dualgrasp::energy::*;
use dualgrasp::hand::*;
use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Fibonacci points on a sphere.
fn sphere_points(s: &SphereField, n: usize) -> Vec<Point3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Point3::from(s.centre + Vector3::new(r * phi.cos(), r * phi.sin(), z) * s.radius)
        })
        .collect()
}

/// Only one weight on (all others 0).
fn only(term: &str) -> EnergyConfig {
    let mut c = EnergyConfig::default();
    let w = &mut c.weights;
    for t in Term::ALL {
        *t.weight_mut(w) = if t.name() == term { 1.0 } else { 0.0 };
    }
    c
}

fn term_value(b: &EnergyBreakdown, term: &str) -> f64 {
    Term::named(term).expect("a term's name").value(b)
}

fn small_rotation(rng: &mut ChaCha8Rng, angle: f64) -> Matrix3<f64> {
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    Rotation3::new(axis.normalize() * rng.random_range(-angle..angle)).into_inner()
}

/// Two hands on opposite sides of the origin, palms facing it (left at −x, right at +x),
/// fingers up, perturbed: `gap` is the palm origin's distance from the z axis. Joints
/// around the flexed pose; raw rot6d scaled and mixed so Gram–Schmidt is exercised.
fn random_state(rng: &mut ChaCha8Rng, gap: f64, z: f64) -> GraspState {
    let h = hands();
    let base = Bimanual::new(
        // Palm −y toward +x: y = −x_w, z = z_w, x = y × z = +y_w.
        Matrix3::from_columns(&[Vector3::y(), -Vector3::x(), Vector3::z()]),
        Matrix3::from_columns(&[-Vector3::y(), Vector3::x(), Vector3::z()]),
    );
    let pose = |side: Side, rng: &mut ChaCha8Rng| {
        let sign = if side == Side::Left { -1.0 } else { 1.0 };
        let r = small_rotation(rng, 0.3) * base[side];
        let t = Vector3::new(sign * gap, 0.0, z)
            + Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
        let ranges = h[side].joint_ranges();
        let q = std::array::from_fn(|j| {
            (FLEXED_POSE[j] + rng.random_range(-0.2..0.2)).clamp(ranges[j][0], ranges[j][1])
        });
        let mut p = HandPose::from_rotation(t, &r, q);
        let k = rng.random_range(-0.5..0.5);
        let s = rng.random_range(0.7..1.5);
        for i in 0..3 {
            p.rot6d[i] *= s;
            p.rot6d[3 + i] += k * p.rot6d[i];
        }
        p
    };
    let contacts = |rng: &mut ChaCha8Rng| std::array::from_fn(|_| rng.random_range(0..140));
    GraspState::new(
        Bimanual::new(pose(Side::Left, rng), pose(Side::Right, rng)),
        Bimanual::new(contacts(rng), contacts(rng)),
    )
}

/// Central finite differences of the total energy against the analytic gradient;
/// returns (relative error of the whole 62-vector, ‖analytic‖). On smooth fields (the
/// analytic sphere) one Richardson step ((4 D(h/2) − D(h))/3, h = 1e-5, error O(h⁴):
/// E_vew is steep); on the grid plain central differences with h = 1e-6, so that
/// points rarely cross a trilinear cell face or a penetration kink within the step.
fn gradient_error<F: ObjectField>(energy: &BimanualEnergy<F>, state: &GraspState) -> (f64, f64) {
    let smooth = energy_is_smooth(energy);
    let mut s = energy.scratch();
    let mut g = [0.0; GRASP_DIM];
    energy.evaluate(state, &mut s, Some(&mut g));
    let x0 = state.to_array();
    let mut fd = [0.0; GRASP_DIM];
    let mut st = *state;
    let mut central = |k: usize, h: f64, st: &mut GraspState| {
        let mut x = x0;
        x[k] = x0[k] + h;
        st.set_from_array(&x);
        let ep = energy.evaluate(st, &mut s, None).total;
        x[k] = x0[k] - h;
        st.set_from_array(&x);
        let em = energy.evaluate(st, &mut s, None).total;
        (ep - em) / (2.0 * h)
    };
    for (k, f) in fd.iter_mut().enumerate() {
        *f = if smooth {
            (4.0 * central(k, 0.5e-5, &mut st) - central(k, 1e-5, &mut st)) / 3.0
        } else {
            central(k, 1e-6, &mut st)
        };
    }
    let diff: f64 = g
        .iter()
        .zip(&fd)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    let norm: f64 = fd.iter().map(|a| a * a).sum::<f64>().sqrt();
    let gn: f64 = g.iter().map(|a| a * a).sum::<f64>().sqrt();
    (diff / norm.max(1e-12), gn)
}

/// Whether the field is analytic (exact normals, smooth).
fn energy_is_smooth<F: ObjectField>(_: &BimanualEnergy<F>) -> bool {
    !on_grid::<F>()
}

/// Whether `F` is a trilinear grid.
fn on_grid<F>() -> bool {
    let name = std::any::type_name::<F>();
    name.ends_with("SdfGrid") || name.ends_with("GpisGrid")
}

/// Contacts spread over the hand: the distal phalanges of the first, middle and little
/// fingers and of the thumb (well-conditioned grasp matrix, as in a real grasp).
fn spread_contacts(rng: &mut ChaCha8Rng) -> [usize; 4] {
    [20, 50, 110, 130].map(|base| base + rng.random_range(0..10))
}

/// Checks one term's gradient on `tries` random states where the term is non-zero.
fn check_term<F: ObjectField>(
    field: &F,
    surface: &[Point3<f64>],
    term: &str,
    make: impl Fn(&mut ChaCha8Rng) -> GraspState,
    seed: u64,
) {
    let mut cfg = only(term);
    cfg.hand_in_object = term == "pen";
    if term == "pen" && on_grid::<F>() {
        // The primitives' depth is a minimum over each geom's core, which on a trilinear
        // grid sits on cell-face kinks where finite differences are meaningless; it is
        // checked on the analytic fields. On the grid, check the released form.
        cfg.penetration = PenetrationModel::Bimangrasp;
    }
    let energy = BimanualEnergy::new(hands(), field, surface, Point3::origin(), cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = energy.scratch();
    let mut checked = 0;
    for _ in 0..200 {
        let state = make(&mut rng);
        let b = energy.evaluate(&state, &mut s, None);
        if term_value(&b, term).abs() < 1e-9 {
            continue;
        }
        let (err, gn) = gradient_error(&energy, &state);
        assert!(gn > 0.0, "{term}: zero gradient at a non-zero value {b:?}");
        assert!(
            err < 1e-4,
            "{term}: relative gradient error {err:.3e} (value {}, |g| {gn:.3e})",
            term_value(&b, term)
        );
        checked += 1;
        if checked == 3 {
            return;
        }
    }
    panic!("{term}: found only {checked} states with a non-zero value");
}

/// An analytic ellipsoid field φ = s (‖D(p − c)‖ − 1), D = diag(1/a, 1/b, 1/c): not a
/// true distance away from the surface, but smooth with exact normals and normal
/// Jacobian. Unlike a sphere (radial normals, no torque: G has rank 5) it gives a
/// well-conditioned grasp matrix, which E_vew and the log-condition E_fc need.
struct Ellipsoid {
    centre: Vector3<f64>,
    axes: Vector3<f64>,
}

impl Ellipsoid {
    fn scale(&self) -> f64 {
        self.axes.min()
    }
}

impl ObjectField for Ellipsoid {
    fn distance_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let f = self.sample(p);
        (f.distance, f.gradient)
    }

    fn sample(&self, p: &Vector3<f64>) -> FieldSample {
        let d = Matrix3::from_diagonal(&self.axes.map(|a| 1.0 / a));
        let q = d * (p - self.centre);
        let rho = q.norm();
        let s = self.scale();
        let g = d * q * (s / rho);
        let dg = d * (Matrix3::identity() - q * q.transpose() / (rho * rho)) * d * (s / rho);
        let gn = g.norm();
        let n = g / gn;
        let jn = (Matrix3::identity() - n * n.transpose()) * dg / gn;
        FieldSample {
            distance: s * (rho - 1.0),
            gradient: g,
            normal: n,
            normal_jacobian: Some(jn),
        }
    }

    fn cull_margin(&self) -> f64 {
        // φ underestimates the distance by at most the axis ratio; generous margin.
        0.02
    }
}

fn analytic_ellipsoid() -> (Ellipsoid, Vec<Point3<f64>>) {
    let e = Ellipsoid {
        centre: Vector3::new(0.005, -0.003, 0.04),
        axes: Vector3::new(0.045, 0.035, 0.06),
    };
    let unit = SphereField {
        centre: Vector3::zeros(),
        radius: 1.0,
    };
    let pts = sphere_points(&unit, 2000)
        .into_iter()
        .map(|p| Point3::from(e.centre + p.coords.component_mul(&e.axes)))
        .collect();
    (e, pts)
}

fn analytic_ball() -> (SphereField, Vec<Point3<f64>>) {
    let s = SphereField {
        centre: Vector3::new(0.0, 0.0, 0.04),
        radius: 0.05,
    };
    let pts = sphere_points(&s, 2000);
    (s, pts)
}

// ---- gradients ----

/// Terms reading contact normals, on an analytic sphere and ellipsoid (the normal
/// Jacobian is exact, so the full chain rule is checked).
#[test]
fn normal_terms_gradients_on_analytic_fields() {
    let (ball, pts) = analytic_ball();
    let (ell, epts) = analytic_ellipsoid();
    let near = |rng: &mut ChaCha8Rng| {
        let mut st = random_state(rng, 0.075, -0.03);
        st.contacts = Bimanual::new(spread_contacts(rng), spread_contacts(rng));
        st
    };
    for (i, term) in [
        "fc",
        "vew",
        "gravity_support",
        "vertical_stability",
        "dis",
        "pen",
    ]
    .iter()
    .enumerate()
    {
        // On a sphere every normal is radial, so G has rank 5 and E_vew is only the
        // regularisation (1e12 and up): no meaningful gradient to check there.
        if *term != "vew" {
            check_term(&ball, &pts, term, near, 10 + i as u64);
        }
        check_term(&ell, &epts, term, near, 20 + i as u64);
    }
}

/// Both published E_fc / E_vew forms, on the analytic ellipsoid.
#[test]
fn release_forms_gradients_on_analytic_ellipsoid() {
    let (ball, pts) = analytic_ellipsoid();
    for (fc, vew) in [
        (FcForm::LogCondition, VewForm::ProductPow),
        (FcForm::DexGraspNet, VewForm::ProductPow),
    ] {
        let mut cfg = EnergyConfig::default();
        cfg.fc_form = fc;
        cfg.vew_form = vew;
        cfg.weights = EnergyWeights {
            w_dis: 0.0,
            w_pen: 0.0,
            w_spen: 0.0,
            w_bimpen: 0.0,
            w_joints: 0.0,
            ..cfg.weights
        };
        let energy = BimanualEnergy::new(hands(), &ball, &pts, Point3::origin(), cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..3 {
            let mut state = random_state(&mut rng, 0.075, -0.03);
            state.contacts = Bimanual::new(spread_contacts(&mut rng), spread_contacts(&mut rng));
            let (err, _) = gradient_error(&energy, &state);
            assert!(
                err < 1e-4,
                "{fc:?}/{vew:?}: relative gradient error {err:.3e}"
            );
        }
    }
}

/// SpringGrasp's convex force-closure form of E_fc through the whole energy: the conic
/// program's dual-variable gradient, chained through the exact normal Jacobian of the
/// analytic ellipsoid to the 62 pose numbers, against finite differences of the solved
/// metric (at states where it is not 0, i.e. off the kink of force closure).
#[test]
fn convex_fc_form_gradient_through_the_energy() {
    let (ell, pts) = analytic_ellipsoid();
    let near = |rng: &mut ChaCha8Rng| {
        let mut st = random_state(rng, 0.075, -0.03);
        st.contacts = Bimanual::new(spread_contacts(rng), spread_contacts(rng));
        st
    };
    let mut cfg = only("fc");
    cfg.fc_form = FcForm::Convex;
    let energy = BimanualEnergy::new(hands(), &ell, &pts, Point3::origin(), cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut s = energy.scratch();
    let mut checked = 0;
    for _ in 0..200 {
        let state = near(&mut rng);
        let b = energy.evaluate(&state, &mut s, None);
        assert!(b.fc.is_finite() && b.fc >= -1e-9, "convex E_fc {}", b.fc);
        if b.fc < 1e-3 {
            continue;
        }
        let (err, gn) = gradient_error(&energy, &state);
        assert!(gn > 0.0);
        assert!(
            err < 1e-3,
            "convex E_fc: relative gradient error {err:.3e} (value {})",
            b.fc
        );
        checked += 1;
        if checked == 3 {
            break;
        }
    }
    assert_eq!(
        checked, 3,
        "found too few states with a positive convex E_fc"
    );
}

/// The convex E_fc in the energy agrees with the metric solved on the same contacts, and
/// the same contacts all pushing along one normal score at least 8 F_min, worse than the
/// grasp.
#[test]
fn convex_fc_form_matches_the_metric_and_ranks_grasps() {
    use dualgrasp::energy::terms::convex_fc::{convex_force_closure, ConvexFcParams};
    let (ell, pts) = analytic_ellipsoid();
    let mut cfg = only("fc");
    cfg.fc_form = FcForm::Convex;
    let energy = BimanualEnergy::new(hands(), &ell, &pts, Point3::origin(), cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut state = random_state(&mut rng, 0.075, -0.03);
    state.contacts = Bimanual::new(spread_contacts(&mut rng), spread_contacts(&mut rng));
    let mut s = energy.scratch();
    let b = energy.evaluate(&state, &mut s, None);
    // Rebuild the 8 contacts by hand: positions from the frames, normals from the field.
    let mut p = Vec::new();
    let mut n = Vec::new();
    for side in Side::BOTH {
        let hand = hands()[side];
        for &k in &state.contacts[side] {
            let c = &hand.contact_candidates()[k];
            let x = s.frames()[side].point(c.link, &c.position);
            p.push(x);
            n.push(ell.sample(&x).normal);
        }
    }
    let direct = convex_force_closure(&p, &n, &ConvexFcParams::default()).unwrap();
    assert!(
        (b.fc - direct.value).abs() < 1e-9,
        "energy {} vs metric {}",
        b.fc,
        direct.value
    );
    // The same positions all pushing along one normal cannot cancel their pushes: each
    // presses ≥ F_min along −n, so ‖Σ f‖ ≥ 8 F_min.
    let same = vec![n[0]; 8];
    let one_way = convex_force_closure(&p, &same, &ConvexFcParams::default()).unwrap();
    assert!(
        one_way.value >= 8.0 - 1e-6 && one_way.value > b.fc + 1.0,
        "one way {} vs the grasp {}",
        one_way.value,
        b.fc
    );
}

/// BODex's wrench QP as E_fc through the whole energy: the gradient with the QP's solution
/// held fixed, chained through the normal Jacobian of the analytic ellipsoid to the 62
/// pose numbers, against finite differences of the solved QP (solved to convergence here,
/// so that the envelope theorem applies), at states where the term is well above 0.
#[test]
fn wrench_qp_form_gradient_through_the_energy() {
    let (ell, pts) = analytic_ellipsoid();
    let mut cfg = only("fc");
    cfg.fc_form = FcForm::WrenchQp;
    cfg.wrench_qp.iterations = 20_000;
    let energy = BimanualEnergy::new(hands(), &ell, &pts, Point3::origin(), cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(37);
    let mut s = energy.scratch();
    let mut checked = 0;
    for _ in 0..50 {
        let mut state = random_state(&mut rng, 0.075, -0.03);
        state.contacts = Bimanual::new(spread_contacts(&mut rng), spread_contacts(&mut rng));
        let b = energy.evaluate(&state, &mut s, None);
        assert!(b.fc.is_finite() && b.fc >= 0.0, "wrench QP E_fc {}", b.fc);
        if b.fc < 5e-3 {
            continue;
        }
        let (err, gn) = gradient_error(&energy, &state);
        assert!(gn > 0.0);
        assert!(
            err < 1e-3,
            "wrench QP E_fc: relative gradient error {err:.3e} (value {})",
            b.fc
        );
        checked += 1;
        if checked == 2 {
            break;
        }
    }
    assert_eq!(checked, 2, "found too few states with a positive wrench QP");
}

/// E_sp through the whole energy: its gradient with respect to the 62 pose numbers (the
/// contacts, their normals and the targets that move with them) and to the 8 log-gains,
/// against finite differences on the analytic ellipsoid.
#[test]
fn spring_energy_gradients_through_the_energy() {
    let (ell, pts) = analytic_ellipsoid();
    let near = |rng: &mut ChaCha8Rng| {
        let mut st = random_state(rng, 0.075, -0.03);
        st.contacts = Bimanual::new(spread_contacts(rng), spread_contacts(rng));
        st.log_gains = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        st
    };
    check_term(&ell, &pts, "spring", near, 41);
    let energy = BimanualEnergy::new(hands(), &ell, &pts, Point3::origin(), only("spring"));
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let mut s = energy.scratch();
    for _ in 0..3 {
        let state = near(&mut rng);
        let mut g = [0.0; GRASP_DIM];
        energy.evaluate(&state, &mut s, Some(&mut g));
        let analytic = *s.gain_gradient();
        assert!(
            analytic.iter().any(|v| v.abs() > 1e-6),
            "no gain gradient: {analytic:?}"
        );
        for i in 0..8 {
            let h = 1e-6;
            let mut st = state;
            st.log_gains[i] += h;
            let ep = energy.evaluate(&st, &mut s, None).spring;
            st.log_gains[i] -= 2.0 * h;
            let em = energy.evaluate(&st, &mut s, None).spring;
            let fd = (ep - em) / (2.0 * h);
            assert!(
                (fd - analytic[i]).abs() < 1e-5 * (1.0 + fd.abs()),
                "gain {i}: analytic {} vs fd {fd}",
                analytic[i]
            );
        }
    }
}

/// E_sp ignores the log-gains' common scale (the equilibrium has no external load), so
/// adding the same constant to every log-gain leaves it unchanged, while changing one
/// gain moves it; and without E_sp the gains get no gradient.
#[test]
fn spring_energy_depends_on_gain_ratios_only() {
    let (ell, pts) = analytic_ellipsoid();
    let energy = BimanualEnergy::new(hands(), &ell, &pts, Point3::origin(), only("spring"));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut state = random_state(&mut rng, 0.075, -0.03);
    state.contacts = Bimanual::new(spread_contacts(&mut rng), spread_contacts(&mut rng));
    state.log_gains = [0.3, -0.2, 0.1, 0.0, 0.5, -0.4, 0.2, 0.1];
    let mut s = energy.scratch();
    let e0 = energy.evaluate(&state, &mut s, None).spring;
    let mut shifted = state;
    shifted.log_gains = state.log_gains.map(|v| v + 0.7);
    let e1 = energy.evaluate(&shifted, &mut s, None).spring;
    assert!((e0 - e1).abs() < 1e-9 * (1.0 + e0.abs()), "{e0} vs {e1}");
    let mut one = state;
    one.log_gains[2] += 1.0;
    let e2 = energy.evaluate(&one, &mut s, None).spring;
    assert!(
        (e2 - e0).abs() > 1e-6,
        "one gain changed, E_sp did not: {e0} vs {e2}"
    );
    let base = BimanualEnergy::new(
        hands(),
        &ell,
        &pts,
        Point3::origin(),
        EnergyConfig::default(),
    );
    let mut sb = base.scratch();
    let mut g = [0.0; GRASP_DIM];
    let b = base.evaluate(&state, &mut sb, Some(&mut g));
    assert_eq!(b.spring, 0.0);
    assert_eq!(*sb.gain_gradient(), [0.0; 8]);
}

/// Terms reading only positions (or the hands), on the can's grid.
#[test]
fn position_terms_gradients_on_grid_object() {
    let can = can();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let near = |rng: &mut ChaCha8Rng| random_state(rng, 0.06, -0.05);
    check_term(&can.sdf, &surface, "dis", near, 1);
    check_term(&can.sdf, &surface, "pen", near, 2);
    check_term(&can.sdf, &surface, "div", near, 3);
    // Self-penetration: joints drawn over the full ranges.
    let wild = |rng: &mut ChaCha8Rng| {
        let mut st = random_state(rng, 0.06, -0.05);
        for side in Side::BOTH {
            let r = hands()[side].joint_ranges();
            st.poses[side].joints = std::array::from_fn(|j| rng.random_range(r[j][0]..r[j][1]));
        }
        st
    };
    check_term(&can.sdf, &surface, "spen", wild, 4);
    // Joint limits: joints pushed past their limits.
    let out = |rng: &mut ChaCha8Rng| {
        let mut st = random_state(rng, 0.06, -0.05);
        for side in Side::BOTH {
            let r = hands()[side].joint_ranges();
            st.poses[side].joints =
                std::array::from_fn(|j| rng.random_range(r[j][0] - 0.3..r[j][1] + 0.3));
        }
        st
    };
    check_term(&can.sdf, &surface, "joints", out, 5);
    // Hands close together: inter-hand penetration and contact separation.
    let close = |rng: &mut ChaCha8Rng| random_state(rng, 0.01, -0.05);
    check_term(&can.sdf, &surface, "bimpen", close, 6);
    check_term(&can.sdf, &surface, "sep", close, 7);
}

/// E_uncer through the whole energy on a GPIS of the can seen from one view (its unseen
/// back is uncertain): the variance at the contacts, chained to the 62 pose numbers,
/// against finite differences; and 0 on the exact grid.
#[test]
fn uncertainty_gradient_on_a_gpis_and_zero_on_a_grid() {
    use dualgrasp::partial::{PartialObject, PartialSettings};
    let can = can();
    let partial = PartialObject::observe("can", &can.mesh, 1, &PartialSettings::default()).unwrap();
    let plan = partial.planning("can");
    let near = |rng: &mut ChaCha8Rng| random_state(rng, 0.06, -0.05);
    check_term(plan.field, &plan.surface, "uncer", near, 8);
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let energy = BimanualEnergy::new(hands(), &can.sdf, &surface, Point3::origin(), only("uncer"));
    let b = energy.evaluate(
        &near(&mut ChaCha8Rng::seed_from_u64(1)),
        &mut energy.scratch(),
        None,
    );
    assert_eq!(b.uncer, 0.0);
}

/// The can seen from one view (+x), its GPIS on a 3 mm grid.
fn can_one_view_grid() -> dualgrasp::partial::PartialObject {
    use dualgrasp::partial::{PartialObject, PartialSettings};
    let settings = PartialSettings {
        grid_voxel: Some(0.003),
        ..PartialSettings::default()
    };
    PartialObject::observe("can", &can().mesh, 1, &settings).unwrap()
}

fn pen_with_margin(k: f64) -> EnergyConfig {
    let mut cfg = only("pen");
    // The released form, so that E_pen is the hand points' part alone besides the object
    // points (the primitives' grid kinks: see check_term).
    cfg.penetration = PenetrationModel::Bimangrasp;
    cfg.hand_in_object = true;
    cfg.uncertain_margin = k;
    cfg
}

/// E_pen with the uncertain margin (d − kσ at the hand points) through the whole energy on
/// the GPIS grid of the can seen from one view, against finite differences.
#[test]
fn uncertain_margin_gradient_on_a_gpis_grid() {
    let partial = can_one_view_grid();
    let grid = partial.grid.as_ref().unwrap();
    let plan = partial.planning("can");
    let energy = BimanualEnergy::new(
        hands(),
        grid,
        &plan.surface,
        Point3::origin(),
        pen_with_margin(2.0),
    );
    let plain = BimanualEnergy::new(
        hands(),
        grid,
        &plan.surface,
        Point3::origin(),
        pen_with_margin(0.0),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut s, mut checked) = (energy.scratch(), 0);
    for _ in 0..200 {
        let state = random_state(&mut rng, 0.06, -0.05);
        let b = energy.evaluate(&state, &mut s, None);
        let b0 = plain.evaluate(&state, &mut s, None);
        // The margin only adds depth; look for states where it adds some.
        assert!(
            b.pen >= b0.pen - 1e-12,
            "margin lowered E_pen: {} < {}",
            b.pen,
            b0.pen
        );
        if b.pen - b0.pen < 1e-6 {
            continue;
        }
        let (err, gn) = gradient_error(&energy, &state);
        assert!(gn > 0.0 && err < 1e-4, "uncertain margin: relative gradient error {err:.3e} (E_pen {} vs {} without, |g| {gn:.3e})", b.pen, b0.pen);
        checked += 1;
        if checked == 3 {
            return;
        }
    }
    panic!("found only {checked} states where the margin adds to E_pen");
}

/// The margin pushes the hand off the unseen back of the can (seen from +x) more than off
/// its seen front, and changes nothing on the exact mesh grid (no σ), bit for bit.
#[test]
fn uncertain_margin_weighs_unseen_sides_and_not_exact_shapes() {
    let partial = can_one_view_grid();
    let plan = partial.planning("can");
    let with = BimanualEnergy::new(
        hands(),
        plan.field,
        &plan.surface,
        Point3::origin(),
        pen_with_margin(2.0),
    );
    let without = BimanualEnergy::new(
        hands(),
        plan.field,
        &plan.surface,
        Point3::origin(),
        pen_with_margin(0.0),
    );
    let mut s = with.scratch();
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    // random_state puts the left hand at −x (the back), the right at +x (the front); move
    // the other one far away so that each E_pen is one side's.
    let (mut back, mut front) = (0.0, 0.0);
    for _ in 0..40 {
        let state = random_state(&mut rng, 0.07, -0.05);
        let (mut only_left, mut only_right) = (state, state);
        only_left.poses.right.translation += Vector3::new(1.0, 0.0, 0.0);
        only_right.poses.left.translation -= Vector3::new(1.0, 0.0, 0.0);
        back += with.evaluate(&only_left, &mut s, None).pen
            - without.evaluate(&only_left, &mut s, None).pen;
        front += with.evaluate(&only_right, &mut s, None).pen
            - without.evaluate(&only_right, &mut s, None).pen;
    }
    eprintln!("uncertain margin k = 2: added E_pen over 40 states, unseen back {back:.4} m, seen front {front:.4} m");
    // σ grows away from the data on every side (in the free space in front of the seen
    // surface too: the GPIS does not know what the camera saw empty), so the front pays as
    // well; the unseen back about 3 times as much (measured with σ above the seen level).
    assert!(
        back > 0.0 && back > 2.0 * front,
        "back {back} vs front {front}"
    );

    let can = can();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let with = BimanualEnergy::new(
        hands(),
        &can.sdf,
        &surface,
        Point3::origin(),
        pen_with_margin(2.0),
    );
    let without = BimanualEnergy::new(
        hands(),
        &can.sdf,
        &surface,
        Point3::origin(),
        pen_with_margin(0.0),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for _ in 0..10 {
        let state = random_state(&mut rng, 0.03, -0.05);
        let (mut g1, mut g0) = ([0.0; GRASP_DIM], [0.0; GRASP_DIM]);
        let b1 = with.evaluate(&state, &mut with.scratch(), Some(&mut g1));
        let b0 = without.evaluate(&state, &mut without.scratch(), Some(&mut g0));
        assert_eq!((b1.pen, g1), (b0.pen, g0));
    }
}

/// The margin is refused without the hand-point check it acts through, and when negative.
#[test]
fn uncertain_margin_needs_hand_in_object() {
    let mut cfg = EnergyConfig {
        uncertain_margin: 1.0,
        ..EnergyConfig::default()
    };
    let e = cfg.validate().unwrap_err();
    assert!(e.contains("hand_in_object"), "{e}");
    cfg.hand_in_object = true;
    cfg.validate().unwrap();
    cfg.uncertain_margin = -1.0;
    assert!(cfg.validate().is_err());
    // Off by default, and absent from what is written (results made without it unchanged).
    assert!(!EnergyConfig::default()
        .to_json()
        .contains("uncertain_margin"));
    let parsed = EnergyConfig::from_json_str(
        r#"{"hand_in_object": true, "uncertain_margin": 2}"#,
        "<string>",
    )
    .unwrap();
    assert_eq!(parsed.uncertain_margin, 2.0);
}

/// The total with the default weights of every variant, on the analytic ellipsoid.
#[test]
fn total_gradient_of_every_variant() {
    let (ball, pts) = analytic_ellipsoid();
    for v in [
        Variant::Baseline,
        Variant::Sep,
        Variant::Gravity,
        Variant::All,
    ] {
        let mut cfg = v.config();
        cfg.weights.w_div = 1.0;
        let energy = BimanualEnergy::new(hands(), &ball, &pts, Point3::origin(), cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let mut state = random_state(&mut rng, 0.07, -0.03);
        state.contacts = Bimanual::new(spread_contacts(&mut rng), spread_contacts(&mut rng));
        // random_state clamps joints onto their limits, where E_joint has a kink; keep
        // them 0.01 rad inside so the total is smooth at the test point.
        for side in Side::BOTH {
            let r = hands()[side].joint_ranges();
            for (j, q) in state.poses[side].joints.iter_mut().enumerate() {
                *q = q.clamp(r[j][0] + 0.01, r[j][1] - 0.01);
            }
        }
        let (err, _) = gradient_error(&energy, &state);
        assert!(err < 1e-4, "{v}: relative gradient error {err:.3e}");
    }
}

/// The contact units against finite differences in their own inputs (x, n independent).
#[test]
fn contact_units_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut c = Contacts::default();
    for i in 0..8 {
        c.x[i] = Vector3::from_fn(|_, _| rng.random_range(-0.06..0.06));
        c.n[i] = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize();
        c.d[i] = rng.random_range(-0.01..0.01);
        c.g[i] = c.n[i];
    }
    type Unit = fn(&Contacts, Option<&mut ContactGrad>) -> f64;
    let units: [(&str, Unit); 8] = [
        ("fc", |c, g| contact::force_closure_dexgraspnet(c, 1.0, g)),
        ("fc-log", |c, g| {
            contact::force_closure_log_condition(c, 1e-9, 1.0, g)
        }),
        ("vew", |c, g| contact::wrench_volume(c, 0.5, 1e-9, 1.0, g)),
        ("vew-release", |c, g| {
            contact::wrench_volume(c, 0.05, 1e-9, 1.0, g)
        }),
        ("sep", |c, g| contact::separation(c, 0.2, 1.0, g)),
        ("div", |c, g| contact::diversity(c, 50.0, -1.0, 1.0, g)),
        ("gravity", |c, g| contact::gravity_support(c, 5.0, 1.0, g)),
        ("stability", |c, g| contact::vertical_stability(c, 1.0, g)),
    ];
    for (name, f) in units {
        let mut g = ContactGrad::default();
        f(&c, Some(&mut g));
        let h = 1e-7;
        let (mut diff, mut norm) = (0.0, 0.0);
        for i in 0..8 {
            for a in 0..3 {
                for which in 0..2 {
                    let mut p = c;
                    let mut m = c;
                    if which == 0 {
                        p.x[i][a] += h;
                        m.x[i][a] -= h;
                    } else {
                        p.n[i][a] += h;
                        m.n[i][a] -= h;
                    }
                    let fd = (f(&p, None) - f(&m, None)) / (2.0 * h);
                    let an = if which == 0 { g.x[i][a] } else { g.n[i][a] };
                    diff += (fd - an) * (fd - an);
                    norm += fd * fd;
                }
            }
        }
        let err = diff.sqrt() / norm.sqrt().max(1e-12);
        assert!(norm > 0.0 && err < 1e-5, "{name}: relative error {err:.3e}");
    }
}

// ---- zeros ----

#[test]
fn terms_vanish_where_they_should() {
    let can = can();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let energy = BimanualEnergy::new(
        hands(),
        &can.sdf,
        &surface,
        Point3::origin(),
        EnergyConfig {
            hand_in_object: true,
            ..Default::default()
        },
    );
    let mut s = energy.scratch();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // Hands 0.5 m either side: no penetration of any kind, contacts far apart.
    for _ in 0..5 {
        let state = random_state(&mut rng, 0.5, 0.0);
        let mut g = [0.0; GRASP_DIM];
        let b = energy.evaluate(&state, &mut s, Some(&mut g));
        assert_eq!((b.pen, b.bimpen, b.sep), (0.0, 0.0, 0.0), "{b:?}");
        assert!(b.dis > 8.0 * 0.3, "{b:?}");
        // Joints within limits (random_state clamps them).
        assert_eq!(b.joints, 0.0);
    }
    // The flexed pose is within limits and has no self-penetration.
    let mut state = random_state(&mut rng, 0.5, 0.0);
    for side in Side::BOTH {
        state.poses[side].joints = FLEXED_POSE;
    }
    let b = energy.evaluate(&state, &mut s, None);
    assert_eq!((b.joints, b.spen), (0.0, 0.0), "{b:?}");
    // Pushed past a limit: violation equals the overshoot.
    let hi = hands().left.joint_ranges()[2][1];
    state.poses.left.joints[2] = hi + 0.1;
    let b = energy.evaluate(&state, &mut s, None);
    assert!((b.joints - 0.1).abs() < 1e-12, "{b:?}");
}

/// Contacts exactly on the surface: the right hand is the world mirror (x → −x) of the
/// left hand, all contacts use one candidate, and the analytic sphere is centred on the
/// mirror plane through both contact points: E_dis = 0 (to rounding) and E_sep = 0 when
/// the pair is farther apart than δ.
#[test]
fn contacts_on_the_surface_have_zero_distance() {
    let h = hands();
    let m = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let st = random_state(&mut rng, 0.06, 0.0);
    let right = st.poses.right;
    let rot = right.rotation();
    let left = HandPose::from_rotation(m * right.translation, &(m * rot * m), right.joints);
    let k = 57;
    let state = GraspState::new(Bimanual::new(left, right), Bimanual::new([k; 4], [k; 4]));
    let mut frames = LinkFrames::new(h.right);
    h.right.forward(&right, &mut frames);
    let cp = h.right.contact_candidates()[k];
    let p = frames.point(cp.link, &cp.position);
    let ball = SphereField {
        centre: Vector3::new(0.0, p.y, p.z),
        radius: p.x.abs(),
    };
    let pts = sphere_points(&ball, 500);
    let energy = BimanualEnergy::new(h, &ball, &pts, Point3::origin(), EnergyConfig::default());
    let mut s = energy.scratch();
    let b = energy.evaluate(&state, &mut s, None);
    assert!(b.dis < 1e-12, "{b:?}");
    assert!(
        2.0 * p.x.abs() > 0.02 && b.sep == 0.0,
        "{b:?} (pair {} m apart)",
        2.0 * p.x.abs()
    );
}

// ---- configs and variants ----

#[test]
fn config_round_trip_and_unknown_keys() {
    let mut c = Variant::All.config();
    c.fc_form = FcForm::LogCondition;
    c.vew_form = VewForm::ProductPow;
    c.div_beta = 0.5;
    let text = c.to_json();
    assert_eq!(EnergyConfig::from_json_str(&text, "x.json").unwrap(), c);
    // Files too.
    let dir = crate::common::temp_dir("energy-config");
    let path = dir.join("energy.json");
    std::fs::write(&path, &text).unwrap();
    assert_eq!(EnergyConfig::load(&path).unwrap(), c);
    // Missing keys take defaults; the seed's "w_view" spelling is accepted.
    let partial = EnergyConfig::from_json_str(
        r#"{"weights": {"w_view": 0.5}, "fc_form": "log_condition"}"#,
        "p.json",
    )
    .unwrap();
    assert_eq!(partial.weights.w_vew, 0.5);
    assert_eq!(partial.weights.w_dis, 150.0);
    assert_eq!(partial.fc_form, FcForm::LogCondition);
    // Unknown keys, top level and nested, are errors naming the key and the file.
    for (text, key) in [
        (r#"{"w_dis": 1}"#, "w_dis"),
        (r#"{"weights": {"w_pne": 1}}"#, "w_pne"),
        (r#"{"fc_form": "svd"}"#, "svd"),
    ] {
        let e = EnergyConfig::from_json_str(text, "bad.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains("bad.json"), "{e}");
    }
    let e = EnergyConfig::from_json_str(r#"{"separation_threshold": -1}"#, "neg.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("separation_threshold"), "{e}");
    let e = EnergyConfig::load(&dir.join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.json"), "{e}");
}

#[test]
fn variants_have_the_documented_weights() {
    let d = EnergyConfig::default();
    let w = d.weights;
    assert_eq!(
        [
            w.w_dis,
            w.w_pen,
            w.w_spen,
            w.w_joints,
            w.w_bimpen,
            w.w_vew,
            w.w_contact_sep,
            w.w_gravity_support,
            w.w_vertical_stability
        ],
        [150.0, 1000.0, 300.0, 40.0, 1000.0, 1.0, 0.0, 0.0, 0.0]
    );
    assert_eq!(
        (d.penetration, d.object_geometry),
        (PenetrationModel::Primitives, ObjectGeometry::ConvexPieces)
    );
    // The released formulation, as results/bimangrasp_released.json selects it.
    let text = std::fs::read_to_string(
        crate::common::repo_root().join("results/bimangrasp_released.json"),
    )
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let released =
        EnergyConfig::from_json_str(&v["energy"]["baseline"].to_string(), "released").unwrap();
    let rw = released.weights;
    assert_eq!([rw.w_pen, rw.w_spen, rw.w_bimpen], [160.0, 10.0, 10.0]);
    assert_eq!(
        (released.penetration, released.object_geometry),
        (PenetrationModel::Bimangrasp, ObjectGeometry::Mesh)
    );
    assert_eq!(d.separation_threshold, 0.02);
    assert_eq!(
        (d.fc_form, d.vew_form),
        (FcForm::DexGraspNet, VewForm::ProductPow)
    );
    assert_eq!(Variant::Baseline.config(), d);
    let sep = Variant::Sep.config().weights;
    assert_eq!(
        sep,
        EnergyWeights {
            w_contact_sep: 5.0,
            ..w
        }
    );
    let grav = Variant::Gravity.config().weights;
    assert_eq!(
        grav,
        EnergyWeights {
            w_gravity_support: 10.0,
            w_vertical_stability: 20.0,
            ..w
        }
    );
    assert_eq!(
        Variant::All.config().weights,
        EnergyWeights {
            w_contact_sep: 5.0,
            w_gravity_support: 10.0,
            w_vertical_stability: 20.0,
            ..w
        }
    );
    // One hand's 4 contacts leave E_vew undefined (det GGᵀ = 0): the single-hand variants
    // run without it, and are the baseline otherwise.
    for v in [Variant::Left, Variant::Right, Variant::Uni2bim] {
        let c = v.config();
        assert_eq!(
            c.weights,
            EnergyWeights { w_vew: 0.0, ..w },
            "{v} uses the baseline weights but E_vew"
        );
        assert_eq!(
            EnergyConfig {
                weights: d.weights,
                ..c
            },
            d,
            "{v}: every other setting the baseline's"
        );
    }
    for v in Variant::ALL {
        assert_eq!(v.name().parse::<Variant>().unwrap(), v);
        assert_eq!(
            serde_json::to_string(&v).unwrap(),
            format!("\"{}\"", v.name())
        );
    }
    assert!("both".parse::<Variant>().unwrap_err().contains("baseline"));
}

/// Joints 0.01 rad inside their limits (E_joint has a kink on the limit).
fn inside_limits(state: &mut GraspState) {
    for side in Side::BOTH {
        let r = hands()[side].joint_ranges();
        for (j, q) in state.poses[side].joints.iter_mut().enumerate() {
            *q = q.clamp(r[j][0] + 0.01, r[j][1] - 0.01);
        }
    }
}

/// The single-hand energy (every term weighted) against finite differences on the
/// analytic ellipsoid; the inactive hand's 31 gradient entries are exactly 0 and the
/// cross terms vanish.
#[test]
fn single_hand_gradients_on_analytic_ellipsoid() {
    let (field, pts) = analytic_ellipsoid();
    for side in Side::BOTH {
        let mut cfg = Variant::All.config();
        cfg.weights.w_div = 1.0;
        let energy = BimanualEnergy::new(hands(), &field, &pts, Point3::origin(), cfg)
            .with_active(Active::only(side));
        assert_eq!(energy.active(), Active::only(side));
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        let mut checked = 0;
        // (At gap 0.07 of this stream an object sample sits on a right-hand geom's
        // boundary, an E_pen kink the bimanual energy has as well.)
        for gap in [0.075, 0.08, 0.085] {
            let mut state = random_state(&mut rng, gap, -0.03);
            state.contacts = Bimanual::new(spread_contacts(&mut rng), spread_contacts(&mut rng));
            inside_limits(&mut state);
            let mut s = energy.scratch();
            let mut g = [f64::NAN; GRASP_DIM];
            let b = energy.evaluate(&state, &mut s, Some(&mut g));
            assert_eq!(
                (b.bimpen, b.sep),
                (0.0, 0.0),
                "{side:?}: cross terms in a single-hand energy"
            );
            let off = if side == Side::Left {
                POSE_DIM..GRASP_DIM
            } else {
                0..POSE_DIM
            };
            assert!(
                g[off].iter().all(|&v| v == 0.0),
                "{side:?}: inactive hand has a gradient"
            );
            let (err, gn) = gradient_error(&energy, &state);
            assert!(gn > 0.0);
            assert!(
                err < 1e-4,
                "{side:?} gap {gap}: relative gradient error {err:.3e} ({b:?})"
            );
            checked += 1;
        }
        assert_eq!(checked, 3);
    }
}

/// Single-hand E_dis and E_pen gradients on the can's grid (fingers near and in the
/// surface).
#[test]
fn single_hand_position_terms_on_grid_object() {
    let can = can();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    for side in Side::BOTH {
        for term in ["dis", "pen"] {
            let mut cfg = only(term);
            cfg.hand_in_object = term == "pen";
            if term == "pen" {
                cfg.penetration = PenetrationModel::Bimangrasp; // grid: see check_term
            }
            let energy = BimanualEnergy::new(hands(), &can.sdf, &surface, Point3::origin(), cfg)
                .with_active(Active::only(side));
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut s = energy.scratch();
            let mut checked = 0;
            for _ in 0..200 {
                let mut state = random_state(&mut rng, 0.06, -0.05);
                inside_limits(&mut state);
                let b = energy.evaluate(&state, &mut s, None);
                if term_value(&b, term).abs() < 1e-9 {
                    continue;
                }
                let (err, _) = gradient_error(&energy, &state);
                assert!(
                    err < 1e-4,
                    "{side:?} {term}: relative gradient error {err:.3e}"
                );
                checked += 1;
                if checked == 2 {
                    break;
                }
            }
            assert_eq!(
                checked, 2,
                "{side:?} {term}: too few states with a non-zero value"
            );
        }
    }
}

/// Moving, bending or overlapping the inactive hand changes neither the value nor the
/// gradient (bit for bit); the single-hand terms equal the bimanual energy's share of
/// that hand when the other hand is far away.
#[test]
fn inactive_hand_changes_nothing() {
    let can = can();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let mut cfg = Variant::All.config();
    cfg.weights.w_div = 1.0;
    cfg.hand_in_object = true;
    for side in Side::BOTH {
        let energy =
            BimanualEnergy::new(hands(), &can.sdf, &surface, Point3::origin(), cfg.clone())
                .with_active(Active::only(side));
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut s = energy.scratch();
        for _ in 0..5 {
            let state = random_state(&mut rng, 0.05, -0.04);
            let mut g0 = [0.0; GRASP_DIM];
            let b0 = energy.evaluate(&state, &mut s, Some(&mut g0));
            assert!(b0.total.is_finite() && b0.total > 0.0);
            for k in 0..4 {
                let mut moved = state;
                let other = side.other();
                // Into the object, onto the active hand, far away, and a random bend.
                moved.poses[other] = match k {
                    0 => HandPose::default(),
                    1 => state.poses[side],
                    2 => HandPose::from_rotation(
                        Vector3::new(5.0, -3.0, 1.0),
                        &Matrix3::identity(),
                        [0.3; NUM_JOINTS],
                    ),
                    _ => random_state(&mut rng, 0.02, 0.0).poses[other],
                };
                moved.contacts[other] = std::array::from_fn(|i| 30 + 7 * i + k);
                let mut g = [0.0; GRASP_DIM];
                let b = energy.evaluate(&moved, &mut s, Some(&mut g));
                assert_eq!(b, b0, "{side:?} move {k}: the value changed");
                assert_eq!(
                    g.map(f64::to_bits),
                    g0.map(f64::to_bits),
                    "{side:?} move {k}: the gradient changed"
                );
            }
            // Against the bimanual energy with the other hand 5 m away and w_div off
            // (E_div's exp(−α d_min) is a cross term): the hand's own terms agree.
            let mut c2 = cfg.clone();
            c2.weights.w_div = 0.0;
            let both =
                BimanualEnergy::new(hands(), &can.sdf, &surface, Point3::origin(), c2.clone());
            let single = BimanualEnergy::new(hands(), &can.sdf, &surface, Point3::origin(), c2)
                .with_active(Active::only(side));
            let mut far = state;
            far.poses[side.other()].translation += Vector3::new(0.0, 0.0, 5.0);
            let (bb, bs) = (
                both.evaluate(&far, &mut both.scratch(), None),
                single.evaluate(&far, &mut single.scratch(), None),
            );
            assert!((bb.spen - bs.spen - both_spen_other(&both, &far, side)).abs() < 1e-12);
            assert!(
                (bs.pen - bb.pen).abs() < 1e-12,
                "{side:?}: E_pen {} vs {}",
                bs.pen,
                bb.pen
            );
            assert!(bs.joints <= bb.joints + 1e-12);
        }
    }
}

/// E_spen of the other hand alone (for the comparison above).
fn both_spen_other<F: ObjectField>(
    both: &BimanualEnergy<F>,
    state: &GraspState,
    side: Side,
) -> f64 {
    let can = can();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let other = BimanualEnergy::new(
        hands(),
        &can.sdf,
        &surface,
        Point3::origin(),
        both.config().clone(),
    )
    .with_active(Active::only(side.other()));
    other.evaluate(state, &mut other.scratch(), None).spen
}

/// `evaluate_below` either finishes with exactly `evaluate`'s energy and gradient, or gives
/// up only when `evaluate`'s total is above the limit; with a term that could lower the
/// total (a negative penalty weight) it never gives up.
#[test]
fn evaluation_stops_only_above_its_limit() {
    // The optimiser's own object: the grid of the can's convex pieces, and the pieces.
    let planning =
        dualgrasp::optimize::PlanningObject::from_model(can(), &EnergyConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut negative = EnergyConfig::default();
    negative.weights.w_pen = -1.0;
    // BODex's QP as E_fc stops before the QP when the other contact terms exceed the limit.
    let qp = dualgrasp::energy::Variant::WrenchQp.config();
    for (config, may_stop) in [
        (EnergyConfig::default(), true),
        (negative, false),
        (qp, true),
    ] {
        let energy = BimanualEnergy::new(
            hands(),
            planning.field,
            &planning.surface,
            Point3::origin(),
            config,
        )
        .with_pieces(&planning.pieces);
        let mut s = energy.scratch();
        let (mut stopped, mut finished) = (0, 0);
        for i in 0..300 {
            let state = random_state(&mut rng, if i % 2 == 0 { 0.06 } else { 0.03 }, -0.05);
            let mut g_full = [0.0; GRASP_DIM];
            let full = energy.evaluate(&state, &mut s, Some(&mut g_full));
            let contact_part = full.total
                - energy.config().weights.w_pen * full.pen
                - energy.config().weights.w_spen * full.spen
                - energy.config().weights.w_bimpen * full.bimpen
                - energy.config().weights.w_joints * full.joints;
            let without_fc = contact_part - energy.config().weights.w_fc * full.fc;
            for limit in [
                full.total - 1e-9,
                full.total + 1e-9,
                0.5 * (contact_part + full.total),
                contact_part - 1e-9,
                contact_part + 1e-9,
                without_fc - 1e-6,
                without_fc + 1e-6,
                f64::NEG_INFINITY,
            ] {
                let mut g = [0.0; GRASP_DIM];
                match energy.evaluate_below(&state, &mut s, Some(&mut g), limit) {
                    Some(b) => {
                        finished += 1;
                        assert_eq!(
                            b.total.to_bits(),
                            full.total.to_bits(),
                            "state {i}, limit {limit}"
                        );
                        assert_eq!(b, full);
                        assert_eq!(g.map(f64::to_bits), g_full.map(f64::to_bits));
                    }
                    None => {
                        stopped += 1;
                        assert!(
                            may_stop,
                            "state {i}: stopped with a negative penalty weight"
                        );
                        assert!(
                            full.total > limit,
                            "state {i}: stopped below the limit {limit} (total {})",
                            full.total
                        );
                    }
                }
            }
        }
        if may_stop {
            assert!(
                stopped > 400 && finished > 400,
                "stopped {stopped}, finished {finished}"
            );
        }
    }
}
