//! The convex force-closure metric of SpringGrasp's baseline (appendix C, after Wu et al.
//! 2022), solved as a second-order cone program with `clarabel`:
//!
//! E_fc = min over forces f_i of ‖Σ f_i‖₂ + ‖Σ p_i × f_i‖₂
//! s.t. f_i · n_i ≤ −‖f_i‖ / √(1 + μ²)   (friction cone, half-angle atan μ, around −n_i)
//!      f_i · n_i ≤ −F_min                (every contact pushes at least F_min)
//!
//! Units: f in newtons, p in metres (relative to the object centre), so E_fc is N + N·m;
//! it is proportional to F_min. n_i are the object's **outward** unit normals (a contact
//! pushes along −n, the repo's convention). E_fc = 0 exactly when the contacts can hold
//! the object in equilibrium with every contact pressing (force closure, for μ > 0, in the
//! usual sense of a strictly pushing equilibrium); it is positive for a contact set that
//! cannot cancel its own pushes (e.g. all contacts on one side).
//!
//! Gradient: from the solution's dual variables. With clarabel's form min qᵀx s.t.
//! Ax + s = b, s ∈ K and the duals z, the optimal value V(θ) of a convex program with
//! strong duality has dV/dθ = zᵀ(∂A/∂θ)x − zᵀ∂b/∂θ (the envelope theorem applied to the
//! Lagrangian qᵀx + zᵀ(Ax − b) at the saddle point). Here b does not depend on the
//! contacts, and p_i, n_i enter A only in the torque rows (−[p_i]×), the friction-cone
//! axis row (√(1+μ²) n_iᵀ) and the F_min row (n_iᵀ), which gives
//! ∂E/∂p_i = −f_i × z_τ and ∂E/∂n_i = (√(1+μ²) z_cone,i + z_min,i) f_i.
//! This is exact where the optimum is unique and smooth; at E_fc = 0 (a kink of the norms,
//! and many optimal forces) it is one subgradient, ≈ 0. Normals are used as passed (the
//! caller chains through its normalisation); they should be unit length.
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::contact::{ContactGrad, Contacts, Span};

use crate::V3;

/// Friction and minimum push.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConvexFcParams {
    /// Friction coefficient μ (default 0.6, DexGraspBench's object friction, a common
    /// planning value; the appendix does not give its μ). The validator's own contacts run
    /// at μ 3 (`gravity6`) or 1 (`force6`), so the planner's cones are the narrower ones.
    pub mu: f64,
    /// Minimum normal push F_min, newtons (default 1; the appendix does not give it, and
    /// the metric scales linearly with it).
    pub f_min: f64,
}

impl Default for ConvexFcParams {
    fn default() -> Self {
        ConvexFcParams {
            mu: 0.6,
            f_min: 1.0,
        }
    }
}

/// The solution: value, optimal forces, gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexFc {
    /// E_fc = `net_force + net_torque`.
    pub value: f64,
    /// ‖Σ f_i‖ at the optimum, newtons.
    pub net_force: f64,
    /// ‖Σ p_i × f_i‖ at the optimum, N·m.
    pub net_torque: f64,
    /// The optimal contact forces, newtons (on the object).
    pub forces: Vec<V3>,
    /// ∂E_fc/∂p_i.
    pub grad_p: Vec<V3>,
    /// ∂E_fc/∂n_i.
    pub grad_n: Vec<V3>,
}

/// Why the metric could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvexFcError {
    /// No contacts, or positions and normals of different lengths.
    #[error("the force-closure metric needs one normal per contact and at least one contact; got {points} positions and {normals} normals")]
    Shape { points: usize, normals: usize },
    /// A position or normal is not finite, or a normal is zero.
    #[error("contact {index}: {what}; pass finite positions and unit outward normals")]
    BadContact { index: usize, what: String },
    /// μ or F_min out of range.
    #[error("invalid force-closure setting: {reason}")]
    BadParams { reason: String },
    /// The conic solver did not reach a solution.
    #[error("the conic solver stopped with status {status} on {contacts} contacts; check for nearly parallel or zero normals, or loosen the tolerances")]
    Solver { status: String, contacts: usize },
}

/// Checks the contacts (as many normals as points, finite, no zero normal) and the
/// settings (μ ≥ 0, F_min > 0, both finite).
fn check_contacts(p: &[V3], n: &[V3], params: &ConvexFcParams) -> Result<(), ConvexFcError> {
    let m = p.len();
    if m == 0 || n.len() != m {
        return Err(ConvexFcError::Shape {
            points: m,
            normals: n.len(),
        });
    }
    if !(params.mu >= 0.0 && params.mu.is_finite()) {
        return Err(ConvexFcError::BadParams {
            reason: format!("mu must be finite and ≥ 0, got {}", params.mu),
        });
    }
    if !(params.f_min > 0.0 && params.f_min.is_finite()) {
        return Err(ConvexFcError::BadParams {
            reason: format!(
                "f_min must be a positive force in newtons, got {}",
                params.f_min
            ),
        });
    }
    for i in 0..m {
        if !p[i].iter().chain(n[i].iter()).all(|c| c.is_finite()) {
            return Err(ConvexFcError::BadContact {
                index: i,
                what: "position or normal is not finite".into(),
            });
        }
        if n[i].norm() < 1e-9 {
            return Err(ConvexFcError::BadContact {
                index: i,
                what: "normal is zero".into(),
            });
        }
    }
    Ok(())
}

/// The conic program's constraint matrix A (s = b − A x): columns f_0 … f_{m−1} (3 each),
/// t_force, t_torque; rows the two net-wrench cones, the friction cones (`cone` =
/// √(1 + μ²)) and the minimal pushes.
fn constraints(p: &[V3], n: &[V3], cone: f64) -> CscMatrix<f64> {
    let m = p.len();
    // Columns: f_0 .. f_{m−1} (3 each), t_force, t_torque.
    let (tf, tt) = (3 * m, 3 * m + 1);
    let cols = 3 * m + 2;
    let (mut ri, mut ci, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    let mut put = |r: usize, c: usize, v: f64| {
        if v != 0.0 {
            ri.push(r);
            ci.push(c);
            vals.push(v);
        }
    };
    // Rows 0..4: s = (t_force, Σ f) ∈ SOC.
    put(0, tf, -1.0);
    for i in 0..m {
        for a in 0..3 {
            put(1 + a, 3 * i + a, -1.0);
        }
    }
    // Rows 4..8: s = (t_torque, Σ p × f) ∈ SOC; p × f = [p]× f.
    put(4, tt, -1.0);
    for (i, pi) in p.iter().enumerate() {
        let px = pi.cross_matrix();
        for a in 0..3 {
            for b in 0..3 {
                put(5 + a, 3 * i + b, -px[(a, b)]);
            }
        }
    }
    // Per contact, rows 8 + 4i ..: s = (−√(1+μ²) n·f, f) ∈ SOC.
    for (i, ni) in n.iter().enumerate() {
        let r = 8 + 4 * i;
        for a in 0..3 {
            put(r, 3 * i + a, cone * ni[a]);
            put(r + 1 + a, 3 * i + a, -1.0);
        }
    }
    // Rows 8 + 4m + i: s = −F_min − n·f ≥ 0.
    let nn = 8 + 4 * m;
    for (i, ni) in n.iter().enumerate() {
        for a in 0..3 {
            put(nn + i, 3 * i + a, ni[a]);
        }
    }
    let rows = nn + m;
    CscMatrix::new_from_triplets(rows, cols, ri, ci, vals)
}

/// E_fc for contacts at `p` (relative to the object centre) with outward normals `n`.
pub fn convex_force_closure(
    p: &[V3],
    n: &[V3],
    params: &ConvexFcParams,
) -> Result<ConvexFc, ConvexFcError> {
    check_contacts(p, n, params)?;
    let m = p.len();
    let cone = (1.0 + params.mu * params.mu).sqrt();
    // Columns: f_0 .. f_{m−1} (3 each), t_force, t_torque.
    let (tf, tt) = (3 * m, 3 * m + 1);
    let cols = 3 * m + 2;
    let nn = 8 + 4 * m;
    let rows = nn + m;
    let a = constraints(p, n, cone);
    let mut b = vec![0.0; rows];
    for bi in b.iter_mut().skip(nn) {
        *bi = -params.f_min;
    }
    let mut q = vec![0.0; cols];
    q[tf] = 1.0;
    q[tt] = 1.0;
    let pmat = CscMatrix::<f64>::zeros((cols, cols));
    let mut cones = vec![
        SupportedConeT::SecondOrderConeT(4),
        SupportedConeT::SecondOrderConeT(4),
    ];
    cones.extend(std::iter::repeat_n(SupportedConeT::SecondOrderConeT(4), m));
    cones.push(SupportedConeT::NonnegativeConeT(m));
    // Tight tolerances: the value is differenced by the annealer and the tests; looser
    // ones (1e-6, 1e-8) were measured to save < 15 % of the solve time.
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&pmat, &q, &a, &b, &cones, settings).map_err(|e| {
        ConvexFcError::Solver {
            status: format!("setup failed ({e})"),
            contacts: m,
        }
    })?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(ConvexFcError::Solver {
            status: format!("{:?}", sol.status),
            contacts: m,
        });
    }
    let (x, z) = (&sol.x, &sol.z);
    let forces: Vec<V3> = (0..m)
        .map(|i| V3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]))
        .collect();
    let net_force = forces.iter().sum::<V3>().norm();
    let net_torque = p
        .iter()
        .zip(&forces)
        .map(|(pi, f)| pi.cross(f))
        .sum::<V3>()
        .norm();
    let z_tau = V3::new(z[5], z[6], z[7]);
    let grad_p = forces.iter().map(|f| -f.cross(&z_tau)).collect();
    let grad_n = (0..m)
        .map(|i| forces[i] * (cone * z[8 + 4 * i] + z[nn + i]))
        .collect();
    Ok(ConvexFc {
        value: net_force + net_torque,
        net_force,
        net_torque,
        forces,
        grad_p,
        grad_n,
    })
}

/// E_fc in the energy ([`crate::energy::FcForm::Convex`]): [`convex_force_closure`] over
/// the contacts of `span` whose normal is defined (a field's normal is zero where its
/// gradient vanishes, and such a contact can push nowhere), adding `w · ∂E` to `grad`.
/// Where no program can be posed or solved (fewer than one usable contact, a solver
/// failure) it returns `m · F_min` for the `m` contacts of the span, with no gradient: the
/// net force of `m` pushes that cancel nothing, an upper-end value, so the annealer moves
/// away from such states rather than stalling on a NaN.
pub fn convex_force_closure_energy(
    c: &Contacts,
    span: Span,
    params: &ConvexFcParams,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let usable: Vec<usize> = span.clone().filter(|&i| c.n[i].norm() > 1e-9).collect();
    let fallback = span.len() as f64 * params.f_min;
    if usable.is_empty() {
        return fallback;
    }
    let p: Vec<V3> = usable.iter().map(|&i| c.x[i]).collect();
    let n: Vec<V3> = usable.iter().map(|&i| c.n[i]).collect();
    match convex_force_closure(&p, &n, params) {
        Ok(r) => {
            if let Some(g) = grad {
                for (k, &i) in usable.iter().enumerate() {
                    g.x[i] += r.grad_p[k] * w;
                    g.n[i] += r.grad_n[k] * w;
                }
            }
            r.value
        }
        Err(_) => fallback,
    }
}
