//! E_sp, SpringGrasp's spring-equilibrium energy (appendix E), with the leaky-log switch.
//!
//! Model: fingertip i touches the object at p_i (outward normal n_i) and is driven by an
//! impedance controller of gain k_i (N/m) toward a target o_i inside the object, so it
//! pushes with f_i = k_i (o_i − p_i) (newtons). The object is free: it moves rigidly until
//! the springs balance, at the pose (R, t) that minimises their potential
//! ½ Σ k_i ‖R p_i + t − o_i‖² (weighted Kabsch; no gravity or external wrench). At the
//! initial state t₀ and at that equilibrium t_eq each contact has a **contact margin**
//!
//! ε_i(t) = f̂_i(t) · n_in,i(t) − 1/√(1 + μ²),   n_in = −n (inward),
//!
//! the cosine of the angle between the force and the inward normal minus the cosine of the
//! friction-cone half-angle: > 0 inside the cone, in [−2, 1] as the appendix says. (The
//! appendix uses ε without restating it; this is the definition its range and SpringGrasp's
//! public release agree with.) Then, per state, appendix E:
//!
//! E_sp = −Σ_i { log(ε_i + 1)            if ε_i > −1
//!             { log(f̂_i · n_in,i + 1)   if ε_i ≤ −1   (leaky branch)
//!
//! summed over t₀ and t_eq. The appendix prints the leaky branch as log(f̂·n); read
//! literally that is undefined there (ε ≤ −1 means f̂·n_in ≤ 1/√(1+μ²) − 1 ≤ 0), so the
//! "+ 1" of the release's auxiliary term log(cos + 1) is kept: it is defined unless the
//! force points straight out (floored at 1e-12 there) and falls as the force turns toward
//! the inward normal, which is what the appendix says the branch is for. The two branches
//! do not meet at ε = −1 (the first → +∞, the second → −log(1/√(1+μ²))).
//!
//! Gradients with respect to p_i, n_i, o_i and the gains k_i. The gains act only through
//! the equilibrium (f̂(t₀) is a direction), by implicit differentiation of the equilibrium
//! condition ∇V = 0 over a rigid perturbation (ω, τ) of the object: dE/dθ = ∂E/∂θ −
//! λᵀ ∂(∇V)/∂θ with H λ = ∂E/∂(ω, τ), H the 6×6 Hessian of V at the equilibrium.
use std::ops::AddAssign;

use nalgebra::{Matrix3, Matrix6, Vector6};

use crate::V3;

/// One spring contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringContact {
    /// Contact point on the object at t₀, metres (object frame).
    pub p: V3,
    /// Outward unit normal of the object at p.
    pub n: V3,
    /// Controller target, metres (inside the object for a pushing grasp).
    pub target: V3,
    /// Controller gain k_i, N/m (> 0).
    pub gain: f64,
}

/// Gradients of E_sp (one entry per contact).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpringGrad {
    /// ∂E/∂p_i.
    pub p: Vec<V3>,
    /// ∂E/∂n_i.
    pub n: Vec<V3>,
    /// ∂E/∂o_i.
    pub target: Vec<V3>,
    /// ∂E/∂k_i.
    pub gain: Vec<f64>,
}

/// E_sp and what it was made of.
#[derive(Debug, Clone, PartialEq)]
pub struct SpringEnergy {
    /// E_sp (dimensionless).
    pub value: f64,
    /// ε_i(t₀).
    pub margins_initial: Vec<f64>,
    /// ε_i(t_eq).
    pub margins_equilibrium: Vec<f64>,
    /// Object motion from t₀ to t_eq: p ↦ R p + t.
    pub rotation: Matrix3<f64>,
    /// See `rotation`, metres.
    pub translation: V3,
    /// Contact-states in the leaky branch (ε ≤ −1), out of 2 × contacts.
    pub leaky: usize,
}

/// Why E_sp could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpringError {
    /// Fewer than 3 contacts: the equilibrium rotation is not unique.
    #[error(
        "E_sp needs at least 3 contacts (the equilibrium rotation is not unique with {contacts})"
    )]
    TooFew { contacts: usize },
    /// Bad input on one contact.
    #[error("spring contact {index}: {what}")]
    BadContact { index: usize, what: String },
    /// μ out of range.
    #[error("invalid friction coefficient {mu}: it must be finite and ≥ 0")]
    BadMu { mu: f64 },
    /// The equilibrium is degenerate (contacts collinear).
    #[error("the spring equilibrium is degenerate (contacts and targets collinear, so the rotation about that line is free); spread the contacts")]
    Degenerate,
}

/// Contact margin ε = f̂ · (−n) − 1/√(1+μ²) of a force `f` at outward normal `n`.
pub fn contact_margin(f: &V3, n: &V3, mu: f64) -> f64 {
    -f.normalize().dot(n) - 1.0 / (1.0 + mu * mu).sqrt()
}

/// One contact's term of E_sp at one state: −log(ε + 1) if ε > −1, else the leaky
/// −log(ε + 1/√(1+μ²) + 1) = −log(f̂·n_in + 1) (see the module notes).
pub fn margin_energy(eps: f64, mu: f64) -> f64 {
    state_term(eps, 1.0 / (1.0 + mu * mu).sqrt()).0
}

/// [`margin_energy`] with c = 1/√(1+μ²), its derivative in ε, and whether it is leaky.
fn state_term(eps: f64, c: f64) -> (f64, f64, bool) {
    if eps > -1.0 {
        (-(eps + 1.0).ln(), -1.0 / (eps + 1.0), false)
    } else {
        let a = (eps + c + 1.0).max(1e-12);
        (-a.ln(), if a > 1e-12 { -1.0 / a } else { 0.0 }, true)
    }
}

/// ε and its derivatives for a contact at q with outward normal m and target o:
/// u = q − o, ε = u·m/‖u‖ − c; returns (ε, ∂ε/∂u, ∂ε/∂m).
fn margin_parts(u: &V3, m: &V3, c: f64) -> (f64, V3, V3) {
    let r = u.norm();
    let uh = u / r;
    let eps = uh.dot(m) - c;
    (eps, (m - uh * uh.dot(m)) / r, uh)
}

/// Checks the springs (at least 3, finite, positive gains, targets off the contacts) and μ.
fn check_springs(contacts: &[SpringContact], mu: f64) -> Result<(), SpringError> {
    let m = contacts.len();
    if m < 3 {
        return Err(SpringError::TooFew { contacts: m });
    }
    if !(mu >= 0.0 && mu.is_finite()) {
        return Err(SpringError::BadMu { mu });
    }
    for (index, s) in contacts.iter().enumerate() {
        if !s
            .p
            .iter()
            .chain(s.n.iter())
            .chain(s.target.iter())
            .all(|v| v.is_finite())
        {
            return Err(SpringError::BadContact {
                index,
                what: "a position, normal or target is not finite".into(),
            });
        }
        if !(s.gain > 0.0 && s.gain.is_finite()) {
            return Err(SpringError::BadContact {
                index,
                what: format!("gain must be a positive stiffness in N/m, got {}", s.gain),
            });
        }
        if (s.target - s.p).norm() < 1e-9 {
            return Err(SpringError::BadContact { index, what: "target coincides with the contact (no force, no direction); move the target into the object".into() });
        }
    }
    Ok(())
}

/// Where the springs hold the contacts: the rigid motion x ↦ `rot` x + `trans` taking them
/// onto their targets in least squares, weighted by the gains; `obar` the targets'
/// weighted mean.
struct Equilibrium {
    rot: Matrix3<f64>,
    trans: V3,
    obar: V3,
}

/// The equilibrium: the weighted Kabsch fit of the contacts onto the targets.
fn equilibrium(contacts: &[SpringContact]) -> Result<Equilibrium, SpringError> {
    let ksum: f64 = contacts.iter().map(|s| s.gain).sum();
    let pbar = contacts.iter().map(|s| s.p * s.gain).sum::<V3>() / ksum;
    let obar = contacts.iter().map(|s| s.target * s.gain).sum::<V3>() / ksum;
    let h: Matrix3<f64> = contacts
        .iter()
        .map(|s| (s.p - pbar) * (s.target - obar).transpose() * s.gain)
        .sum();
    let svd = h.svd(true, true);
    let (u, vt) = (
        svd.u.ok_or(SpringError::Degenerate)?,
        svd.v_t.ok_or(SpringError::Degenerate)?,
    );
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let rot = v * Matrix3::from_diagonal(&V3::new(1.0, 1.0, d)) * u.transpose();
    let trans = obar - rot * pbar;
    Ok(Equilibrium { rot, trans, obar })
}

/// Hessian of V = ½ Σ k ‖q(ω, τ) − o‖² in (ω, τ) at the equilibrium contacts `q`,
/// q(ω, τ) = Exp(ω)(q − c) + c + τ about the chart centre c = `centre`.
fn equilibrium_hessian(contacts: &[SpringContact], q: &[V3], centre: &V3) -> Matrix6<f64> {
    let mut hm = Matrix6::zeros();
    for (i, s) in contacts.iter().enumerate() {
        let r = q[i] - *centre;
        let e = q[i] - s.target;
        let rx = r.cross_matrix();
        let ww = -rx * rx + (e * r.transpose() + r * e.transpose()) * 0.5
            - Matrix3::identity() * r.dot(&e);
        let mut blk = Matrix6::zeros();
        blk.fixed_view_mut::<3, 3>(0, 0).copy_from(&ww);
        blk.fixed_view_mut::<3, 3>(0, 3).copy_from(&rx);
        blk.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rx));
        blk.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&Matrix3::identity());
        hm += blk * s.gain;
    }
    hm
}

/// E_sp of `contacts` with friction `mu`; with `grad`, fills it (overwriting).
pub fn spring_energy(
    contacts: &[SpringContact],
    mu: f64,
    grad: Option<&mut SpringGrad>,
) -> Result<SpringEnergy, SpringError> {
    check_springs(contacts, mu)?;
    let m = contacts.len();
    let c = 1.0 / (1.0 + mu * mu).sqrt();

    let Equilibrium { rot, trans, obar } = equilibrium(contacts)?;

    let mut value = 0.0;
    let mut leaky = 0;
    let (mut eps0, mut eps1) = (Vec::with_capacity(m), Vec::with_capacity(m));
    let mut gp = vec![V3::zeros(); m];
    let mut gn = vec![V3::zeros(); m];
    let mut go = vec![V3::zeros(); m];
    let mut gk = vec![0.0; m];
    // ∂E/∂(ω, τ) of the equilibrium terms.
    let mut ge = Vector6::zeros();
    let q: Vec<V3> = contacts.iter().map(|s| rot * s.p + trans).collect();
    let centre = obar; // chart centre (any fixed point)
    for (i, s) in contacts.iter().enumerate() {
        // t₀: u = p − o, m = n.
        let (e, de_du, de_dm) = margin_parts(&(s.p - s.target), &s.n, c);
        let (t, dt, lk) = state_term(e, c);
        value += t;
        leaky += lk as usize;
        eps0.push(e);
        gp[i] += de_du * dt;
        go[i] -= de_du * dt;
        gn[i] += de_dm * dt;
        // t_eq: u = q − o, m = R n.
        let mn = rot * s.n;
        let (e, de_du, de_dm) = margin_parts(&(q[i] - s.target), &mn, c);
        let (t, dt, lk) = state_term(e, c);
        value += t;
        leaky += lk as usize;
        eps1.push(e);
        let (a, b) = (de_du * dt, de_dm * dt);
        gp[i] += rot.transpose() * a;
        go[i] -= a;
        gn[i] += rot.transpose() * b;
        let r = q[i] - centre;
        let w = r.cross(&a) + mn.cross(&b);
        ge.fixed_rows_mut::<3>(0).add_assign(&w);
        ge.fixed_rows_mut::<3>(3).add_assign(&a);
    }

    let hm = equilibrium_hessian(contacts, &q, &centre);
    let hm = (hm + hm.transpose()) * 0.5;
    // A free rotation (collinear contacts, or all targets at one point) makes H singular.
    let eig = hm.symmetric_eigenvalues();
    if !(eig.min() > 1e-9 * eig.max().max(1e-300)) {
        return Err(SpringError::Degenerate);
    }
    if let Some(g) = grad {
        let lambda = hm.cholesky().ok_or(SpringError::Degenerate)?.solve(&ge);
        let (lw, lt): (V3, V3) = (
            lambda.fixed_rows::<3>(0).into(),
            lambda.fixed_rows::<3>(3).into(),
        );
        for (i, s) in contacts.iter().enumerate() {
            let r = q[i] - centre;
            let e = q[i] - s.target;
            // ∇V = Σ k [r × e; e]: ∂/∂k_i, ∂/∂o_i, ∂/∂q_i (q_i = R p_i + t).
            gk[i] -= lw.dot(&r.cross(&e)) + lt.dot(&e);
            go[i] += (lw.cross(&r) + lt) * s.gain;
            let dq = -(lw.cross(&(s.target - centre)) + lt) * s.gain;
            gp[i] += rot.transpose() * dq;
        }
        *g = SpringGrad {
            p: gp,
            n: gn,
            target: go,
            gain: gk,
        };
    }
    Ok(SpringEnergy {
        value,
        margins_initial: eps0,
        margins_equilibrium: eps1,
        rotation: rot,
        translation: trans,
        leaky,
    })
}

/// E_sp in the energy: the contacts of `span` ([`Contacts`], positions relative to the
/// object centre, outward normals) as springs of gain `base_gain · exp(s_i)` (`log_gains`,
/// clamped to ±`max_log_gain`) toward targets `x_i − squeeze_depth · n_i`
/// ([`crate::energy::SpringSettings`]). Adds `w · ∂E/∂x_i`, `w · ∂E/∂n_i` to `grad` (the
/// target moves with both) and `w · ∂E/∂s_i` to `gain_grad` (0 where a log-gain is
/// clamped). A contact without a normal (zero) or a degenerate equilibrium gives
/// `2 m ln 2` with no gradient: every one of the 2m contact-states at margin −½, a bad but
/// finite value, so the annealer leaves such states.
pub fn spring_energy_over(
    c: &super::contact::Contacts,
    span: super::contact::Span,
    log_gains: &[f64; super::contact::NUM_CONTACTS],
    settings: &crate::energy::SpringSettings,
    w: f64,
    mut grad: Option<&mut super::contact::ContactGrad>,
    mut gain_grad: Option<&mut [f64; super::contact::NUM_CONTACTS]>,
) -> f64 {
    let fallback = 2.0 * span.len() as f64 * std::f64::consts::LN_2;
    if span.clone().any(|i| c.n[i].norm() < 1e-9) {
        return fallback;
    }
    let lim = settings.max_log_gain;
    let springs: Vec<SpringContact> = span
        .clone()
        .map(|i| SpringContact {
            p: c.x[i],
            n: c.n[i],
            target: c.x[i] - c.n[i] * settings.squeeze_depth,
            gain: settings.base_gain * log_gains[i].clamp(-lim, lim).exp(),
        })
        .collect();
    let want = grad.is_some() || gain_grad.is_some();
    let mut g = SpringGrad::default();
    match spring_energy(&springs, settings.mu, want.then_some(&mut g)) {
        Ok(e) => {
            if want {
                for (k, i) in span.enumerate() {
                    if let Some(cg) = grad.as_deref_mut() {
                        cg.x[i] += (g.p[k] + g.target[k]) * w;
                        cg.n[i] += (g.n[k] - g.target[k] * settings.squeeze_depth) * w;
                    }
                    if let Some(gg) = gain_grad.as_deref_mut() {
                        if log_gains[i].abs() < lim {
                            gg[i] += w * springs[k].gain * g.gain[k];
                        }
                    }
                }
            }
            e.value
        }
        Err(_) => fallback,
    }
}
