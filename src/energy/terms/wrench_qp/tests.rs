//! The wrench QP against hand-made cases and an independent conic solution.
use super::*;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};

/// Four contacts around a box's sides, two on each of ±x, ±y faces.
fn ring() -> (Vec<V3>, Vec<V3>) {
    let x = vec![
        V3::new(0.05, 0.0, 0.01),
        V3::new(-0.05, 0.0, -0.01),
        V3::new(0.0, 0.05, 0.0),
        V3::new(0.0, -0.05, 0.0),
    ];
    let n = x
        .iter()
        .map(|v| V3::new(v.x, v.y, 0.0).normalize())
        .collect();
    (x, n)
}

#[test]
fn projection_lands_in_the_set_and_keeps_points_inside() {
    let p = WrenchQpParams::default();
    let n = V3::new(0.0, 0.0, 1.0);
    for v in [
        V3::new(0.3, -0.2, 0.5),
        V3::new(0.0, 0.0, -0.5),
        V3::new(0.01, 0.0, -0.5),
        V3::new(2.0, 0.0, -3.0),
        V3::new(0.0, 0.0, 0.001),
    ] {
        let q = project(v, &n, &p);
        let a = -q.dot(&n);
        let t = (q + n * a).norm();
        assert!(
            a >= p.f_min - 1e-15 && a <= p.f_max + 1e-15,
            "{v:?} → {q:?}"
        );
        assert!(t <= p.mu * a + 1e-15, "{v:?} → {q:?}");
        // A point already inside stays.
        assert!((project(q, &n, &p) - q).norm() < 1e-15);
    }
}

#[test]
fn opposed_contacts_hold_sideways_forces_and_one_sided_ones_do_not() {
    let p = WrenchQpParams::default();
    let (x, n) = ring();
    let (good, ..) = wrench_qp(&x, &n, 0.1, &Layout::single(x.len(), &p), &p);
    // All four on one side (+x face): nothing resists +x pushes into that face's back.
    let x1: Vec<V3> = (0..4)
        .map(|i| V3::new(0.05, -0.03 + 0.02 * i as f64, 0.0))
        .collect();
    let n1 = vec![V3::new(1.0, 0.0, 0.0); 4];
    let (bad, ..) = wrench_qp(&x1, &n1, 0.1, &Layout::single(x1.len(), &p), &p);
    assert!(bad > 10.0 * good && bad > 0.01, "good {good}, bad {bad}");
}

/// The same program solved exactly by clarabel (friction cones as second-order cones,
/// each bound on a sum of normal pushes through slacks), an independent reference.
fn reference(x: &[V3], n: &[V3], length: f64, dir: V3, layout: &Layout, p: &WrenchQpParams) -> f64 {
    let (pmat, q, constant) = reference_objective(x, n, length, dir, layout, p);
    let (amat, b, nonnegative) = reference_constraints(n, layout, p);
    let m = x.len();
    let mut cones = vec![SupportedConeT::NonnegativeConeT(nonnegative)];
    cones.extend(std::iter::repeat_n(SupportedConeT::SecondOrderConeT(4), m));
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-12,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&pmat, &q, &amat, &b, &cones, settings).unwrap();
    solver.solve();
    solver.solution.obj_val + constant
}

/// The reference's quadratic objective: P (upper triangle), q and the constant, over the
/// 3m forces, then a shortfall and an excess slack per bound.
fn reference_objective(
    x: &[V3],
    n: &[V3],
    length: f64,
    dir: V3,
    layout: &Layout,
    p: &WrenchQpParams,
) -> (CscMatrix<f64>, Vec<f64>, f64) {
    let m = x.len();
    let nb = layout.bounds().len();
    // Variables: the 3m forces, then a shortfall and an excess slack per bound.
    let cols = 3 * m + 2 * nb;
    let r: Vec<V3> = x.iter().map(|v| v / length).collect();
    let mut pm = vec![vec![0.0; cols]; cols];
    let mut q = vec![0.0; cols];
    let mut constant = 0.0;
    for &(mask, w) in layout.groups() {
        // A_g: 6 × 3m, rows (Σ F, Σ r × F) over the group.
        let mut a = vec![vec![0.0; 3 * m]; 6];
        for i in (0..m).filter(|&i| member(mask, i)) {
            let rx = r[i].cross_matrix();
            for j in 0..3 {
                a[j][3 * i + j] = 1.0;
                for k in 0..3 {
                    a[3 + j][3 * i + k] = rx[(j, k)];
                }
            }
        }
        let target = [dir.x * p.k, dir.y * p.k, dir.z * p.k, 0.0, 0.0, 0.0];
        for (row, t) in a.iter().zip(target) {
            for u in 0..3 * m {
                q[u] -= 2.0 * w * t * row[u];
                for v in 0..3 * m {
                    pm[u][v] += 2.0 * w * row[u] * row[v];
                }
            }
            constant += w * t * t;
        }
    }
    for i in 0..m {
        for u in 0..3 {
            for v in 0..3 {
                pm[3 * i + u][3 * i + v] += 2.0 * p.regularization * n[i][u] * n[i][v];
            }
        }
    }
    for b in 0..2 * nb {
        pm[3 * m + b][3 * m + b] = 2.0 * p.total_weight;
    }
    let (mut ri, mut ci, mut vals) = (vec![], vec![], vec![]);
    for u in 0..cols {
        for v in u..cols {
            if pm[u][v] != 0.0 {
                ri.push(u);
                ci.push(v);
                vals.push(pm[u][v]);
            }
        }
    }
    let pmat = CscMatrix::new_from_triplets(cols, cols, ri, ci, vals);
    (pmat, q, constant)
}

/// The reference's constraints s = b − A x: the nonnegative rows (pushes, bounds, slacks;
/// how many, the third number) and a friction cone per contact.
fn reference_constraints(
    n: &[V3],
    layout: &Layout,
    p: &WrenchQpParams,
) -> (CscMatrix<f64>, Vec<f64>, usize) {
    let m = n.len();
    let nb = layout.bounds().len();
    let cols = 3 * m + 2 * nb;
    let (mut ri, mut ci, mut vals) = (vec![], vec![], vec![]);
    let mut b = vec![];
    let mut row = 0;
    let mut put = |r: usize, c: usize, v: f64| {
        if v != 0.0 {
            ri.push(r);
            ci.push(c);
            vals.push(v);
        }
    };
    // Nonnegative rows: n·F ≤ −f_min and −n·F ≤ f_max per contact; per bound
    // Σ n·F − s ≤ −lo, −Σ n·F − e ≤ hi (when finite), −s ≤ 0, −e ≤ 0.
    for i in 0..m {
        for u in 0..3 {
            put(row, 3 * i + u, n[i][u]);
            put(row + 1, 3 * i + u, -n[i][u]);
        }
        b.push(-p.f_min);
        b.push(p.f_max);
        row += 2;
    }
    for (k, bound) in layout.bounds().iter().enumerate() {
        let (s, e) = (3 * m + 2 * k, 3 * m + 2 * k + 1);
        for i in (0..m).filter(|&i| member(bound.contacts, i)) {
            for u in 0..3 {
                put(row, 3 * i + u, n[i][u]);
                if bound.hi.is_finite() {
                    put(row + 1, 3 * i + u, -n[i][u]);
                }
            }
        }
        put(row, s, -1.0);
        b.push(-bound.lo);
        put(row + 1, e, -1.0);
        b.push(if bound.hi.is_finite() { bound.hi } else { 0.0 });
        put(row + 2, s, -1.0);
        put(row + 3, e, -1.0);
        b.extend([0.0, 0.0]);
        row += 4;
    }
    let nonnegative = row;
    // Cones: (−μ n·F, (I − nnᵀ) F) ∈ SOC.
    for i in 0..m {
        for u in 0..3 {
            put(row, 3 * i + u, p.mu * n[i][u]);
            for v in 0..3 {
                let pt = if u == v { 1.0 } else { 0.0 } - n[i][u] * n[i][v];
                put(row + 1 + u, 3 * i + v, -pt);
            }
        }
        b.extend([0.0; 4]);
        row += 4;
    }
    let amat = CscMatrix::new_from_triplets(row, cols, ri, ci, vals);
    (amat, b, nonnegative)
}

/// Eight contacts of two hands on a box, one side poorly placed.
fn two_hands() -> (Vec<V3>, Vec<V3>) {
    let x = vec![
        V3::new(0.06, 0.01, 0.02),
        V3::new(0.06, -0.02, -0.01),
        V3::new(0.03, 0.04, 0.0),
        V3::new(0.02, -0.04, 0.03),
        V3::new(-0.06, 0.0, 0.01),
        V3::new(-0.06, 0.02, -0.02),
        V3::new(-0.02, 0.04, 0.01),
        V3::new(0.0, 0.0, 0.05),
    ];
    let n = vec![
        V3::new(1.0, 0.0, 0.0),
        V3::new(1.0, 0.0, 0.0),
        V3::new(0.0, 1.0, 0.0),
        V3::new(0.0, -1.0, 0.0),
        V3::new(-1.0, 0.0, 0.0),
        V3::new(-1.0, 0.0, 0.0),
        V3::new(0.0, 1.0, 0.0),
        V3::new(0.0, 0.0, 1.0),
    ];
    (x, n)
}

#[test]
fn the_projected_gradient_reaches_the_exact_optimum() {
    let (x, n) = two_hands();
    let (x1, n1): (Vec<V3>, Vec<V3>) = (x[..3].to_vec(), n[..3].to_vec());
    for (x, n) in [(&x, &n), (&x1, &n1)] {
        for d in DIRECTIONS {
            let dir = V3::new(d[0], d[1], d[2]);
            let exact = reference(
                x,
                n,
                0.12,
                dir,
                &Layout::single(x.len(), &WrenchQpParams::default()),
                &WrenchQpParams::default(),
            );
            let long = WrenchQpParams {
                iterations: 5000,
                ..Default::default()
            };
            let ours =
                solve_direction(x, n, 0.12, dir, &Layout::single(x.len(), &long), &long).value;
            assert!(
                (ours - exact).abs() < 1e-7 * (1.0 + exact),
                "{d:?}: {ours} against {exact}"
            );
            // The default iterations stay above the optimum (their forces are feasible)
            // and within a sixth of the term's scale k² = 0.04 of it (the hardest
            // direction here, +z, which only friction at μ 0.1 resists, is the slowest).
            let short = solve_direction(
                x,
                n,
                0.12,
                dir,
                &Layout::single(x.len(), &WrenchQpParams::default()),
                &WrenchQpParams::default(),
            )
            .value;
            assert!(
                short >= exact - 1e-9 && short - exact < 0.04 / 6.0,
                "{d:?}: {short} against {exact}"
            );
        }
    }
}

/// [`wrench_qp`]'s gradient against central differences of its value, by position and
/// by normal (moved within the sphere's tangent plane; the caller normalises).
fn assert_gradient_matches_fd(x: &[V3], n: &[V3], layout: &Layout, p: &WrenchQpParams) {
    let value = |x: &[V3], n: &[V3]| wrench_qp(x, n, 0.12, layout, p).0;
    let (_, gx, gn, _) = wrench_qp(x, n, 0.12, layout, p);
    let h = 1e-6;
    for i in 0..x.len() {
        for a in 0..3 {
            let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
            xp[i][a] += h;
            xm[i][a] -= h;
            let fd = (value(&xp, n) - value(&xm, n)) / (2.0 * h);
            assert!(
                (fd - gx[i][a]).abs() < 1e-4 * (1.0 + fd.abs()),
                "x[{i}][{a}]: fd {fd}, analytic {}",
                gx[i][a]
            );
            let mut e = V3::zeros();
            e[a] = 1.0;
            let e = e - n[i] * n[i].dot(&e);
            if e.norm() < 1e-9 {
                continue;
            }
            let (mut np, mut nm) = (n.to_vec(), n.to_vec());
            np[i] = (n[i] + e * h).normalize();
            nm[i] = (n[i] - e * h).normalize();
            let fd = (value(x, &np) - value(x, &nm)) / (2.0 * h);
            let an = gn[i].dot(&e);
            assert!(
                (fd - an).abs() < 1e-4 * (1.0 + fd.abs()),
                "n[{i}] along {e:?}: fd {fd}, analytic {an}"
            );
        }
    }
}

#[test]
fn the_gradient_matches_finite_differences_of_the_optimum() {
    let (x, n) = two_hands();
    let p = WrenchQpParams {
        iterations: 20000,
        ..Default::default()
    };
    assert_gradient_matches_fd(&x, &n, &Layout::single(x.len(), &p), &p);
}

/// The hands and digits of [`two_hands`]' contacts: the left hand's first, middle finger,
/// thumb and palm, the right hand's first finger, thumb, ring finger and little finger.
fn two_hands_layout(p: &WrenchQpParams) -> Layout {
    use Digit::*;
    let hands = [0, 0, 0, 0, 1, 1, 1, 1];
    let digits = [Finger, Finger, Thumb, Other, Finger, Thumb, Finger, Other];
    Layout::per_hand(&hands, &digits, p)
}

#[test]
fn the_per_hand_form_reaches_the_exact_optimum_and_its_gradient_is_right() {
    let (x, n) = two_hands();
    let long = WrenchQpParams {
        per_hand: true,
        iterations: 20000,
        ..Default::default()
    };
    let layout = two_hands_layout(&long);
    assert_eq!(layout.groups().len(), 3);
    assert_eq!(layout.bounds().len(), 6);
    for d in DIRECTIONS {
        let dir = V3::new(d[0], d[1], d[2]);
        let exact = reference(&x, &n, 0.12, dir, &layout, &long);
        let ours = solve_direction(&x, &n, 0.12, dir, &layout, &long).value;
        assert!(
            (ours - exact).abs() < 1e-6 * (1.0 + exact),
            "{d:?}: {ours} against {exact}"
        );
    }
    assert_gradient_matches_fd(&x, &n, &layout, &long);
}

/// Each hand pinching a box between its thumb and fingers holds by itself; each hand
/// pressing one face only holds only with the other. The one-residual form sees little
/// difference between the two, the per-hand form a large one.
#[test]
fn the_per_hand_form_asks_each_hand_to_hold_by_itself() {
    use Digit::*;
    let p = WrenchQpParams {
        per_hand: true,
        ..Default::default()
    };
    let face = |s: f64, y: f64, z: f64| (V3::new(s * 0.05, y, z), V3::new(s, 0.0, 0.0));
    let top = |s: f64, x: f64, y: f64| (V3::new(x, y, s * 0.05), V3::new(0.0, 0.0, s));
    // Pinches: the left hand on ±z near −x, the right hand on ±z near +x.
    let pinch = [
        top(1.0, -0.03, 0.01),
        top(1.0, -0.03, -0.01),
        top(-1.0, -0.03, 0.0),
        face(-1.0, 0.0, 0.0),
        top(1.0, 0.03, 0.01),
        top(1.0, 0.03, -0.01),
        top(-1.0, 0.03, 0.0),
        face(1.0, 0.0, 0.0),
    ];
    // One face each: the left hand on −x, the right hand on +x, and a contact each on ±z.
    let faces = [
        face(-1.0, 0.01, 0.01),
        face(-1.0, -0.01, 0.01),
        face(-1.0, 0.0, -0.01),
        top(1.0, -0.03, 0.0),
        face(1.0, 0.01, 0.01),
        face(1.0, -0.01, 0.01),
        face(1.0, 0.0, -0.01),
        top(-1.0, 0.03, 0.0),
    ];
    let digits = [Finger, Finger, Thumb, Other, Finger, Finger, Thumb, Other];
    let hands = [0, 0, 0, 0, 1, 1, 1, 1];
    let value = |set: &[(V3, V3); 8], layout: &Layout| {
        let (x, n): (Vec<V3>, Vec<V3>) = set.iter().copied().unzip();
        wrench_qp(&x, &n, 0.1, layout, &p).0
    };
    let per_hand = Layout::per_hand(&hands, &digits, &p);
    let single = Layout::single(8, &WrenchQpParams::default());
    let (pinch_hands, faces_hands) = (value(&pinch, &per_hand), value(&faces, &per_hand));
    let (pinch_one, faces_one) = (value(&pinch, &single), value(&faces, &single));
    assert!(
        faces_hands > 3.0 * pinch_hands,
        "per hand: pinch {pinch_hands}, faces {faces_hands}"
    );
    eprintln!("one residual: pinch {pinch_one}, faces {faces_one}; per hand: pinch {pinch_hands}, faces {faces_hands}");
    assert!(
        faces_hands / pinch_hands > 2.0 * (faces_one / pinch_one),
        "one residual: pinch {pinch_one}, faces {faces_one}; per hand: pinch {pinch_hands}, faces {faces_hands}"
    );
}

#[test]
fn a_hand_without_a_thumb_contact_costs_its_thumb_bound() {
    use Digit::*;
    let p = WrenchQpParams {
        per_hand: true,
        ..Default::default()
    };
    let (x, n) = two_hands();
    let with = Layout::per_hand(
        &[0, 0, 0, 0, 1, 1, 1, 1],
        &[Finger, Finger, Thumb, Other, Finger, Thumb, Finger, Other],
        &p,
    );
    let without = Layout::per_hand(
        &[0, 0, 0, 0, 1, 1, 1, 1],
        &[Finger, Finger, Other, Other, Finger, Thumb, Finger, Other],
        &p,
    );
    let (a, ..) = wrench_qp(&x, &n, 0.12, &with, &p);
    let (b, ..) = wrench_qp(&x, &n, 0.12, &without, &p);
    // The left thumb's bound then stays 0.5 short: β · 0.25 in every direction at least.
    assert!(
        b >= 0.25 * p.total_weight - 1e-12 && b > a,
        "with a thumb {a}, without {b}"
    );
}
