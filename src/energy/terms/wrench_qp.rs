//! Force closure as BODex poses it (REFERENCE §7): for each of six unit pure forces w_d
//! (±x, ±y, ±z of the object frame, no torque), the contact forces that best resist k·w_d,
//!
//! φ_d = min over F of ‖Σ F_i − k w_d‖² + ‖Σ r_i × F_i‖² + λ Σ f_n,i² + β·max(0, S − Σ f_n,i)²
//! s.t. f_min ≤ f_n,i ≤ f_max, ‖F_i,t‖ ≤ μ f_n,i   (f_n,i = −F_i·n_i, F_i,t its tangential part)
//!
//! with r_i = x_i / L (the contact relative to the object centre over the object's length, so
//! that torques weigh like forces), and E = mean_d φ_d. μ = 0.1 is BODex's margin against
//! the simulator's friction; k = 0.2 its pinned scale; f_n ∈ [0.01, 1]; S = 1 its bound on
//! the sum of the normal pushes; λ = 0.01 its penalty on large pushes (more contacts share
//! the load). Two departures, both to keep the term a smooth function of the grasp that a
//! CPU solves in microseconds: the friction cone is the circular cone (BODex: an 8-facet
//! pyramid around it), and Σ f_n ≥ S is a quadratic penalty of weight β rather than a hard
//! row.
//!
//! Solved by accelerated projected gradient (FISTA with adaptive restart) from a fixed
//! start for a fixed number of iterations, so the value is a deterministic function of the
//! contacts; each contact's set projects in closed form. Gradient: the solution held fixed
//! (BODex's "treat the QP's solution as fixed"), which is the envelope theorem's exact
//! gradient at the optimum: ∂E/∂x_i = 2 (F_i × ρ_τ) / L and, the contact frame turning with
//! n_i by the smallest rotation, ∂E/∂n_i = −f_n,i g_i − (g_i·n_i) F_i,t with
//! g_i = 2 (ρ_f + ρ_τ × r_i) the residual's part of ∂φ/∂F_i.
use super::contact::{ContactGrad, Contacts, Span};

use crate::V3;

/// The QP's settings (defaults: BODex's).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WrenchQpParams {
    /// Friction coefficient of the cones (BODex 0.1, a margin below the simulator's 0.6).
    pub mu: f64,
    /// Scale k of the wrench to resist (BODex pins it near 0.2).
    pub k: f64,
    /// Bounds of each normal push (BODex 0.01 and 1).
    pub f_min: f64,
    pub f_max: f64,
    /// The normal pushes must sum to at least this (BODex 1, over all contacts).
    pub total_min: f64,
    /// Weight of the penalty on Σ f_n below `total_min`.
    pub total_weight: f64,
    /// λ on Σ f_n² (BODex 0.01).
    pub regularization: f64,
    /// Projected-gradient iterations per direction: the value is that of the forces reached,
    /// above the optimum by what the iterations left. On two hands' eight contacts 25 (about
    /// 20 µs for all six directions) leave 0.0001–0.006 against the term's scale k² = 0.04
    /// (the most where only friction resists), 120 leave < 0.0001.
    pub iterations: usize,
}

impl Default for WrenchQpParams {
    fn default() -> Self {
        WrenchQpParams {
            mu: 0.1,
            k: 0.2,
            f_min: 0.01,
            f_max: 1.0,
            total_min: 1.0,
            total_weight: 1.0,
            regularization: 0.01,
            iterations: 25,
        }
    }
}

impl WrenchQpParams {
    /// Why these settings cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(self.mu)
            && ok(self.k)
            && ok(self.total_min)
            && ok(self.total_weight)
            && ok(self.regularization))
        {
            return Err(format!("wrench_qp: mu, k, total_min, total_weight and regularization must be finite and ≥ 0, got {self:?}"));
        }
        if !(self.f_min.is_finite() && self.f_min >= 0.0 && self.f_max > self.f_min) {
            return Err(format!(
                "wrench_qp: need 0 ≤ f_min < f_max, got {} and {}",
                self.f_min, self.f_max
            ));
        }
        if self.iterations == 0 || self.iterations > 100_000 {
            return Err(format!(
                "wrench_qp.iterations must be 1–100000, got {}",
                self.iterations
            ));
        }
        Ok(())
    }
}

/// The six directions: −x, +x, −y, +y, −z, +z (the benchmark's order).
pub const DIRECTIONS: [[f64; 3]; 6] = [
    [-1.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, -1.0],
    [0.0, 0.0, 1.0],
];

/// The solution for one direction.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionSolution {
    /// φ_d at the forces found.
    pub value: f64,
    /// The contact forces on the object (world vectors).
    pub forces: Vec<V3>,
    /// ρ = (Σ F_i − k w, Σ r_i × F_i).
    pub residual: (V3, V3),
}

/// The QP for contacts at `x` (relative to the object centre, metres) with outward unit
/// normals `n`, torques measured over `length` (metres), resisting `direction`.
pub fn solve_direction(
    x: &[V3],
    n: &[V3],
    length: f64,
    direction: V3,
    p: &WrenchQpParams,
) -> DirectionSolution {
    let m = x.len();
    let r: Vec<V3> = x.iter().map(|xi| xi / length).collect();
    let lipschitz = 2.0
        * (m as f64
            + r.iter().map(|ri| ri.norm_squared()).sum::<f64>()
            + p.regularization
            + p.total_weight * m as f64);
    let step = 1.0 / lipschitz;
    // Start: every contact pushes straight in with an equal share of the required sum.
    let start = (p.total_min / m.max(1) as f64).clamp(p.f_min, p.f_max);
    let mut f: Vec<V3> = n.iter().map(|ni| -ni * start).collect();
    let mut prev = f.clone();
    let mut y = f.clone();
    let mut t = 1.0f64;
    let mut grad = vec![V3::zeros(); m];
    for _ in 0..p.iterations {
        gradient(&y, &r, n, direction, p, &mut grad);
        for i in 0..m {
            f[i] = project(y[i] - grad[i] * step, &n[i], p);
        }
        // Restart when the momentum points uphill (O'Donoghue & Candès).
        let uphill: f64 = (0..m).map(|i| (y[i] - f[i]).dot(&(f[i] - prev[i]))).sum();
        if uphill > 0.0 {
            t = 1.0;
            y.copy_from_slice(&f);
        } else {
            let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
            let beta = (t - 1.0) / t_next;
            for i in 0..m {
                y[i] = f[i] + (f[i] - prev[i]) * beta;
            }
            t = t_next;
        }
        prev.copy_from_slice(&f);
    }
    let (rf, rt) = residual(&f, &r, direction, p.k);
    let value = objective(&f, n, (rf, rt), p);
    DirectionSolution {
        value,
        forces: f,
        residual: (rf, rt),
    }
}

fn residual(f: &[V3], r: &[V3], direction: V3, k: f64) -> (V3, V3) {
    let mut rf = -direction * k;
    let mut rt = V3::zeros();
    for (fi, ri) in f.iter().zip(r) {
        rf += fi;
        rt += ri.cross(fi);
    }
    (rf, rt)
}

fn objective(f: &[V3], n: &[V3], (rf, rt): (V3, V3), p: &WrenchQpParams) -> f64 {
    let mut sum_fn = 0.0;
    let mut sq = 0.0;
    for (fi, ni) in f.iter().zip(n) {
        let fnorm = -fi.dot(ni);
        sum_fn += fnorm;
        sq += fnorm * fnorm;
    }
    let short = (p.total_min - sum_fn).max(0.0);
    rf.norm_squared() + rt.norm_squared() + p.regularization * sq + p.total_weight * short * short
}

/// ∂φ/∂F_i for every contact.
fn gradient(f: &[V3], r: &[V3], n: &[V3], direction: V3, p: &WrenchQpParams, out: &mut [V3]) {
    let (rf, rt) = residual(f, r, direction, p.k);
    let sum_fn: f64 = f.iter().zip(n).map(|(fi, ni)| -fi.dot(ni)).sum();
    let short = (p.total_min - sum_fn).max(0.0);
    for i in 0..f.len() {
        let fnorm = -f[i].dot(&n[i]);
        out[i] = (rf + rt.cross(&r[i])) * 2.0
            + n[i] * (2.0 * p.total_weight * short - 2.0 * p.regularization * fnorm);
    }
}

/// The nearest force to `v` with f_n = −v·n in [f_min, f_max] and its tangential part within
/// μ f_n: the projection on the friction cone, then on the face f_n = bound it crosses.
fn project(v: V3, n: &V3, p: &WrenchQpParams) -> V3 {
    let a = -v.dot(n);
    let t = v + n * a;
    let s = t.norm();
    let mu = p.mu;
    let (mut a2, mut t2) = if s <= mu * a {
        (a, t)
    } else if mu * s <= -a {
        (0.0, V3::zeros())
    } else {
        let a2 = (a + mu * s) / (1.0 + mu * mu);
        (a2, t * (mu * a2 / s))
    };
    if a2 < p.f_min || a2 > p.f_max {
        a2 = a2.clamp(p.f_min, p.f_max);
        let radius = mu * a2;
        t2 = if s > radius { t * (radius / s) } else { t };
    }
    t2 - n * a2
}

/// E = mean over the six directions of φ_d, and its gradient ∂E/∂x_i, ∂E/∂n_i.
pub fn wrench_qp(
    x: &[V3],
    n: &[V3],
    length: f64,
    p: &WrenchQpParams,
) -> (f64, Vec<V3>, Vec<V3>, Vec<DirectionSolution>) {
    let m = x.len();
    let r: Vec<V3> = x.iter().map(|xi| xi / length).collect();
    let mut gx = vec![V3::zeros(); m];
    let mut gn = vec![V3::zeros(); m];
    let mut total = 0.0;
    let mut sols = Vec::with_capacity(6);
    let scale = 1.0 / DIRECTIONS.len() as f64;
    for d in DIRECTIONS {
        let dir = V3::new(d[0], d[1], d[2]);
        let s = solve_direction(x, n, length, dir, p);
        total += s.value * scale;
        let (rf, rt) = s.residual;
        for i in 0..m {
            let fi = s.forces[i];
            let fnorm = -fi.dot(&n[i]);
            let ft = fi + n[i] * fnorm;
            // Only the residual moves with the contact frame: the push terms read the local
            // normal force, which the frame's turn leaves as it is.
            let g = (rf + rt.cross(&r[i])) * 2.0;
            gx[i] += fi.cross(&rt) * (2.0 * scale / length);
            gn[i] += (-g * fnorm - ft * g.dot(&n[i])) * scale;
        }
        sols.push(s);
    }
    (total, gx, gn, sols)
}

/// E_fc in the energy ([`crate::energy::FcForm::WrenchQp`]): [`wrench_qp`] over the
/// contacts of `span` whose normal is defined, adding `w · ∂E` to `grad`. With no usable
/// contact it returns the value of contacts that push nothing, k² + β S².
pub fn wrench_qp_energy(
    c: &Contacts,
    span: Span,
    length: f64,
    params: &WrenchQpParams,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let usable: Vec<usize> = span.filter(|&i| c.n[i].norm() > 1e-9).collect();
    if usable.is_empty() {
        return params.k * params.k + params.total_weight * params.total_min.powi(2);
    }
    let x: Vec<V3> = usable.iter().map(|&i| c.x[i]).collect();
    let n: Vec<V3> = usable.iter().map(|&i| c.n[i]).collect();
    let (value, gx, gn, _) = wrench_qp(&x, &n, length, params);
    if let Some(g) = grad {
        for (k, &i) in usable.iter().enumerate() {
            g.x[i] += gx[k] * w;
            g.n[i] += gn[k] * w;
        }
    }
    value
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let (good, ..) = wrench_qp(&x, &n, 0.1, &p);
        // All four on one side (+x face): nothing resists +x pushes into that face's back.
        let x1: Vec<V3> = (0..4)
            .map(|i| V3::new(0.05, -0.03 + 0.02 * i as f64, 0.0))
            .collect();
        let n1 = vec![V3::new(1.0, 0.0, 0.0); 4];
        let (bad, ..) = wrench_qp(&x1, &n1, 0.1, &p);
        assert!(bad > 10.0 * good && bad > 0.01, "good {good}, bad {bad}");
    }

    /// The same program solved exactly by clarabel (friction cones as second-order cones,
    /// the sum bound through a slack), an independent reference.
    fn reference(x: &[V3], n: &[V3], length: f64, dir: V3, p: &WrenchQpParams) -> f64 {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
        let m = x.len();
        let cols = 3 * m + 1;
        let r: Vec<V3> = x.iter().map(|v| v / length).collect();
        // A: 6 × 3m, rows (Σ F, Σ r × F).
        let mut a = vec![vec![0.0; 3 * m]; 6];
        for i in 0..m {
            let rx = r[i].cross_matrix();
            for j in 0..3 {
                a[j][3 * i + j] = 1.0;
                for k in 0..3 {
                    a[3 + j][3 * i + k] = rx[(j, k)];
                }
            }
        }
        let mut pm = vec![vec![0.0; cols]; cols];
        for row in &a {
            for u in 0..3 * m {
                for v in 0..3 * m {
                    pm[u][v] += 2.0 * row[u] * row[v];
                }
            }
        }
        for i in 0..m {
            for u in 0..3 {
                for v in 0..3 {
                    pm[3 * i + u][3 * i + v] += 2.0 * p.regularization * n[i][u] * n[i][v];
                }
            }
        }
        pm[3 * m][3 * m] = 2.0 * p.total_weight;
        let mut q = vec![0.0; cols];
        let target = [dir.x * p.k, dir.y * p.k, dir.z * p.k, 0.0, 0.0, 0.0];
        for (row, t) in a.iter().zip(target) {
            for u in 0..3 * m {
                q[u] -= 2.0 * t * row[u];
            }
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
        let (mut ri, mut ci, mut vals) = (vec![], vec![], vec![]);
        let mut b = vec![];
        let mut row = 0;
        let put = |r: usize,
                   c: usize,
                   v: f64,
                   ri: &mut Vec<usize>,
                   ci: &mut Vec<usize>,
                   vals: &mut Vec<f64>| {
            if v != 0.0 {
                ri.push(r);
                ci.push(c);
                vals.push(v);
            }
        };
        // Nonnegative rows: n·F ≤ −f_min, −n·F ≤ f_max, Σ n·F − s ≤ −S, −s ≤ 0.
        for i in 0..m {
            for u in 0..3 {
                put(row, 3 * i + u, n[i][u], &mut ri, &mut ci, &mut vals);
                put(row + 1, 3 * i + u, -n[i][u], &mut ri, &mut ci, &mut vals);
                put(2 * m, 3 * i + u, n[i][u], &mut ri, &mut ci, &mut vals);
            }
            b.push(-p.f_min);
            b.push(p.f_max);
            row += 2;
        }
        put(2 * m, 3 * m, -1.0, &mut ri, &mut ci, &mut vals);
        b.push(-p.total_min);
        put(2 * m + 1, 3 * m, -1.0, &mut ri, &mut ci, &mut vals);
        b.push(0.0);
        row = 2 * m + 2;
        // Cones: (−μ n·F, (I − nnᵀ) F) ∈ SOC.
        for i in 0..m {
            for u in 0..3 {
                put(row, 3 * i + u, p.mu * n[i][u], &mut ri, &mut ci, &mut vals);
                for v in 0..3 {
                    let pt = if u == v { 1.0 } else { 0.0 } - n[i][u] * n[i][v];
                    put(row + 1 + u, 3 * i + v, -pt, &mut ri, &mut ci, &mut vals);
                }
            }
            b.extend([0.0; 4]);
            row += 4;
        }
        let amat = CscMatrix::new_from_triplets(row, cols, ri, ci, vals);
        let mut cones = vec![SupportedConeT::NonnegativeConeT(2 * m + 2)];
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
        let target_sq = p.k * p.k;
        solver.solution.obj_val + target_sq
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
                let exact = reference(x, n, 0.12, dir, &WrenchQpParams::default());
                let long = WrenchQpParams {
                    iterations: 5000,
                    ..Default::default()
                };
                let ours = solve_direction(x, n, 0.12, dir, &long).value;
                assert!(
                    (ours - exact).abs() < 1e-7 * (1.0 + exact),
                    "{d:?}: {ours} against {exact}"
                );
                // The default iterations stay above the optimum (their forces are feasible)
                // and within a sixth of the term's scale k² = 0.04 of it (the hardest
                // direction here, +z, which only friction at μ 0.1 resists, is the slowest).
                let short = solve_direction(x, n, 0.12, dir, &WrenchQpParams::default()).value;
                assert!(
                    short >= exact - 1e-9 && short - exact < 0.04 / 6.0,
                    "{d:?}: {short} against {exact}"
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
        let value = |x: &[V3], n: &[V3]| wrench_qp(x, n, 0.12, &p).0;
        let (_, gx, gn, _) = wrench_qp(&x, &n, 0.12, &p);
        let h = 1e-6;
        for i in 0..x.len() {
            for a in 0..3 {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[i][a] += h;
                xm[i][a] -= h;
                let fd = (value(&xp, &n) - value(&xm, &n)) / (2.0 * h);
                assert!(
                    (fd - gx[i][a]).abs() < 1e-4 * (1.0 + fd.abs()),
                    "x[{i}][{a}]: fd {fd}, analytic {}",
                    gx[i][a]
                );
                // Normals: moved within the sphere's tangent plane (the caller normalises).
                let mut e = V3::zeros();
                e[a] = 1.0;
                let e = e - n[i] * n[i].dot(&e);
                if e.norm() < 1e-9 {
                    continue;
                }
                let (mut np, mut nm) = (n.clone(), n.clone());
                np[i] = (n[i] + e * h).normalize();
                nm[i] = (n[i] - e * h).normalize();
                let fd = (value(&x, &np) - value(&x, &nm)) / (2.0 * h);
                let an = gn[i].dot(&e);
                assert!(
                    (fd - an).abs() < 1e-4 * (1.0 + fd.abs()),
                    "n[{i}] along {e:?}: fd {fd}, analytic {an}"
                );
            }
        }
    }
}
