//! Terms over the 8 active contacts: indices 0..4 are the left hand's, 4..8 the
//! right hand's. Positions `x` are relative to the object centre (metres), normals `n`
//! are the object's outward unit normals at the contacts, `d` and `g` the object's
//! signed distance and its gradient there. Every function returns the unweighted value
//! and, given `grad`, adds `w · ∂E/∂x_i` and `w · ∂E/∂n_i`.
//!
//! Single-hand energies use the `*_over` forms, which read only the contacts in a
//! [`Span`] (`0..4` the left hand, `4..8` the right); the entries outside it are neither
//! read nor given a gradient.
use std::ops::Range;

use nalgebra::{Matrix6, Vector6};

/// Active contacts per grasp (4 per hand).
pub const NUM_CONTACTS: usize = 8;

/// Contacts of the left hand are `0..HALF`, of the right hand `HALF..`.
const HALF: usize = NUM_CONTACTS / 2;

use crate::V3;

/// The contacts a term reads: `0..8` both hands, [`LEFT_SPAN`] or [`RIGHT_SPAN`] one.
pub type Span = Range<usize>;

/// Every contact.
pub const ALL_SPAN: Span = 0..NUM_CONTACTS;
/// The left hand's contacts.
pub const LEFT_SPAN: Span = 0..HALF;
/// The right hand's contacts.
pub const RIGHT_SPAN: Span = HALF..NUM_CONTACTS;

/// What the contact terms read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Contacts {
    /// Positions relative to the object centre, metres.
    pub x: [V3; NUM_CONTACTS],
    /// Outward unit normals of the object at the contacts.
    pub n: [V3; NUM_CONTACTS],
    /// Signed distance of each contact to the object, metres.
    pub d: [f64; NUM_CONTACTS],
    /// ∇d at each contact.
    pub g: [V3; NUM_CONTACTS],
    /// The hand link each contact is on (an index of [`crate::hand::LINK_NAMES`]).
    pub link: [usize; NUM_CONTACTS],
}

/// Gradients of the contact terms with respect to positions and normals.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactGrad {
    /// ∂E/∂x_i.
    pub x: [V3; NUM_CONTACTS],
    /// ∂E/∂n_i (taken with the normal as an independent input; the caller chains it
    /// through ∂n/∂x if the object provides it).
    pub n: [V3; NUM_CONTACTS],
}

impl ContactGrad {
    /// Zeroes every entry.
    pub fn clear(&mut self) {
        *self = ContactGrad::default();
    }
}

/// E_dis = Σ_i |d(x_i)|, metres. ∂/∂x_i = sign(d_i) ∇d_i (zero at d = 0).
pub fn distance(c: &Contacts, w: f64, grad: Option<&mut ContactGrad>) -> f64 {
    distance_over(c, ALL_SPAN, w, grad)
}

/// [`distance`] over the contacts in `span`.
pub fn distance_over(c: &Contacts, span: Span, w: f64, grad: Option<&mut ContactGrad>) -> f64 {
    let e = c.d[span.clone()].iter().map(|d| d.abs()).sum();
    if let Some(gr) = grad {
        for i in span {
            let s = if c.d[i] > 0.0 {
                1.0
            } else if c.d[i] < 0.0 {
                -1.0
            } else {
                0.0
            };
            gr.x[i] += c.g[i] * (w * s);
        }
    }
    e
}

/// E_fc, DexGraspNet form: ‖Σ n_i‖² + ‖Σ x_i × n_i‖² (unit forces along the normals;
/// zero when the normals and their moments balance).
pub fn force_closure_dexgraspnet(c: &Contacts, w: f64, grad: Option<&mut ContactGrad>) -> f64 {
    force_closure_dexgraspnet_over(c, ALL_SPAN, w, grad)
}

/// [`force_closure_dexgraspnet`] over the contacts in `span`.
pub fn force_closure_dexgraspnet_over(
    c: &Contacts,
    span: Span,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let mut a = V3::zeros();
    let mut b = V3::zeros();
    for i in span.clone() {
        a += c.n[i];
        b += c.x[i].cross(&c.n[i]);
    }
    if let Some(gr) = grad {
        for i in span {
            // d‖b‖² = 2 b·(dx × n + x × dn).
            gr.n[i] += (a * 2.0 + b.cross(&c.x[i]) * 2.0) * w;
            gr.x[i] += c.n[i].cross(&b) * (2.0 * w);
        }
    }
    a.norm_squared() + b.norm_squared()
}

/// Column `i` of the 6×8 grasp matrix G: `[n_i; x_i × n_i]`.
#[inline]
fn column(c: &Contacts, i: usize) -> Vector6<f64> {
    let t = c.x[i].cross(&c.n[i]);
    Vector6::new(c.n[i].x, c.n[i].y, c.n[i].z, t.x, t.y, t.z)
}

/// `M = G Gᵀ + ε I` with G the 6×|span| grasp matrix of the contacts in `span`.
pub fn gram_over(c: &Contacts, span: Span, eps: f64) -> Matrix6<f64> {
    let mut m = Matrix6::identity() * eps;
    for i in span {
        let col = column(c, i);
        m += col * col.transpose();
    }
    m
}

/// Adds the gradient of a term whose derivative with respect to G is `A G` (A
/// symmetric 6×6, weight included) to `gr`: column i's gradient `(g_f, g_t) = A G_i`,
/// then `∂/∂n_i += g_f + g_t × x_i`, `∂/∂x_i += n_i × g_t`.
fn chain_gram(c: &Contacts, span: Span, a: &Matrix6<f64>, gr: &mut ContactGrad) {
    for i in span {
        let g = a * column(c, i);
        let gf = V3::new(g[0], g[1], g[2]);
        let gt = V3::new(g[3], g[4], g[5]);
        gr.n[i] += gf + gt.cross(&c.x[i]);
        gr.x[i] += c.n[i].cross(&gt);
    }
}

/// E_vew = det(G Gᵀ + εI)^(−p): p = 1/2 is the proposal's (det GGᵀ)^(−1/2) = 1/Π σ_i,
/// p = 1/20 the release's (Π σ_i)^(−1/10). ∂E/∂G = −2p E M⁻¹ G. Returns +∞ (and no
/// gradient) if M is not positive definite, which needs ε = 0 and a rank-deficient G.
pub fn wrench_volume(
    c: &Contacts,
    p: f64,
    eps: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    wrench_volume_over(c, ALL_SPAN, p, eps, w, grad)
}

/// [`wrench_volume`] over the contacts in `span` (G is 6×|span|; with 4 contacts of one
/// hand GGᵀ has rank ≤ 4 < 6, so the value is set by ε and the grasp's 4 largest σ²).
pub fn wrench_volume_over(
    c: &Contacts,
    span: Span,
    p: f64,
    eps: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let m = gram_over(c, span.clone(), eps);
    let Some(ch) = m.cholesky() else {
        return f64::INFINITY;
    };
    let l = ch.l_dirty();
    let log_det: f64 = (0..6).map(|k| 2.0 * l[(k, k)].ln()).sum();
    let e = (-p * log_det).exp();
    if let Some(gr) = grad {
        let a = ch.inverse() * (-2.0 * p * e * w);
        chain_gram(c, span, &a, gr);
    }
    e
}

/// E_fc, BimanGrasp release form: log(σ_max/σ_min + 1)/10 with σ the singular values
/// of G (square roots of the eigenvalues λ of M = GGᵀ + εI). With κ = √(λmax/λmin),
/// ∂λ_k/∂G = 2 u_k u_kᵀ G, so ∂E/∂G = κ/(10(κ+1)) (u_max u_maxᵀ/λmax − u_min u_minᵀ/λmin) G.
/// Smooth where the largest and smallest eigenvalues are simple.
pub fn force_closure_log_condition(
    c: &Contacts,
    eps: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    force_closure_log_condition_over(c, ALL_SPAN, eps, w, grad)
}

/// [`force_closure_log_condition`] over the contacts in `span`.
pub fn force_closure_log_condition_over(
    c: &Contacts,
    span: Span,
    eps: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let m = gram_over(c, span.clone(), eps);
    let eig = m.symmetric_eigen();
    let (mut kmax, mut kmin) = (0, 0);
    for k in 1..6 {
        if eig.eigenvalues[k] > eig.eigenvalues[kmax] {
            kmax = k;
        }
        if eig.eigenvalues[k] < eig.eigenvalues[kmin] {
            kmin = k;
        }
    }
    let (lmax, lmin) = (eig.eigenvalues[kmax], eig.eigenvalues[kmin]);
    if lmin.is_nan() || lmin <= 0.0 {
        return f64::INFINITY;
    }
    let kappa = (lmax / lmin).sqrt();
    let e = (kappa + 1.0).ln() / 10.0;
    if let Some(gr) = grad {
        let (umax, umin) = (eig.eigenvectors.column(kmax), eig.eigenvectors.column(kmin));
        let a = (umax * umax.transpose() / lmax - umin * umin.transpose() / lmin)
            * (kappa / (10.0 * (kappa + 1.0)) * w);
        chain_gram(c, span, &a, gr);
    }
    e
}

/// The closest left–right contact pair: (distance, left index, right index).
fn closest_pair(c: &Contacts) -> (f64, usize, usize) {
    let mut best = (f64::INFINITY, 0, HALF);
    for i in 0..HALF {
        for j in HALF..NUM_CONTACTS {
            let d = (c.x[i] - c.x[j]).norm();
            if d < best.0 {
                best = (d, i, j);
            }
        }
    }
    best
}

/// Adds `s · ∂d/∂x` for the distance `d = ‖x_i − x_j‖`.
fn add_pair_distance_grad(c: &Contacts, i: usize, j: usize, s: f64, gr: &mut ContactGrad) {
    let v = c.x[i] - c.x[j];
    let d = v.norm();
    if d > 1e-15 {
        let u = v * (s / d);
        gr.x[i] += u;
        gr.x[j] -= u;
    }
}

/// E_sep = (δ − d_min)² if d_min < δ, else 0; d_min = the closest left–right pair of
/// contacts (metres). The gradient flows through that pair.
pub fn separation(c: &Contacts, delta: f64, w: f64, grad: Option<&mut ContactGrad>) -> f64 {
    let (d, i, j) = closest_pair(c);
    if d >= delta {
        return 0.0;
    }
    if let Some(gr) = grad {
        add_pair_distance_grad(c, i, j, -2.0 * (delta - d) * w, gr);
    }
    (delta - d) * (delta - d)
}

/// E_div = exp(−α d_min) + β (mean d_LL + mean d_RR): d_min as in [`separation`],
/// mean d_LL (d_RR) the mean distance over the 6 pairs of left (right) contacts. See
/// [`crate::energy::EnergyConfig::div_beta`] for the sign of β.
pub fn diversity(
    c: &Contacts,
    alpha: f64,
    beta: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let (d, i, j) = closest_pair(c);
    let pen = (-alpha * d).exp();
    let pairs = (HALF * (HALF - 1) / 2) as f64;
    let mut spread = 0.0;
    for base in [0, HALF] {
        for a in base..base + HALF {
            for b in a + 1..base + HALF {
                spread += (c.x[a] - c.x[b]).norm() / pairs;
            }
        }
    }
    if let Some(gr) = grad {
        add_pair_distance_grad(c, i, j, -alpha * pen * w, gr);
        for base in [0, HALF] {
            for a in base..base + HALF {
                for b in a + 1..base + HALF {
                    add_pair_distance_grad(c, a, b, beta * w / pairs, gr);
                }
            }
        }
    }
    pen + beta * spread
}

/// E_div of one hand: β · mean d over the 6 pairs of that hand's contacts in `span`.
/// The exp(−α d_min) part needs both hands (d_min is a left–right distance) and is
/// absent, as the single-hand energy has no cross-hand terms.
pub fn diversity_single(
    c: &Contacts,
    span: Span,
    beta: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let k = span.len();
    if k < 2 {
        return 0.0;
    }
    let pairs = (k * (k - 1) / 2) as f64;
    let mut spread = 0.0;
    for a in span.clone() {
        for b in a + 1..span.end {
            spread += (c.x[a] - c.x[b]).norm() / pairs;
        }
    }
    if let Some(gr) = grad {
        for a in span.clone() {
            for b in a + 1..span.end {
                add_pair_distance_grad(c, a, b, beta * w / pairs, gr);
            }
        }
    }
    beta * spread
}

/// E_gravity_support = ReLU(threshold − Σ_i f_i,z), with f_i = −n_i the unit direction
/// in which contact i pushes the object (inward normal) and world z up (gravity −z).
/// Contacts under the object push up (f_z > 0) and lower the energy.
pub fn gravity_support(
    c: &Contacts,
    threshold: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    gravity_support_over(c, ALL_SPAN, threshold, w, grad)
}

/// [`gravity_support`] over the contacts in `span`.
pub fn gravity_support_over(
    c: &Contacts,
    span: Span,
    threshold: f64,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let up: f64 = c.n[span.clone()].iter().map(|n| -n.z).sum();
    let e = threshold - up;
    if e <= 0.0 {
        return 0.0;
    }
    if let Some(gr) = grad {
        for g in gr.n[span].iter_mut() {
            g.z += w;
        }
    }
    e
}

/// E_vertical_stability = ‖Σ_i r_i × f_i‖ with r_i = x_i (relative to the object
/// centre) and f_i = −n_i, a unit force pushing along the inward normal at each contact:
/// the net torque equal unit contact forces would exert about the centre. Its gradient
/// at a zero torque is taken as zero (a subgradient).
pub fn vertical_stability(c: &Contacts, w: f64, grad: Option<&mut ContactGrad>) -> f64 {
    vertical_stability_over(c, ALL_SPAN, w, grad)
}

/// [`vertical_stability`] over the contacts in `span`.
pub fn vertical_stability_over(
    c: &Contacts,
    span: Span,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let mut tau = V3::zeros();
    for i in span.clone() {
        tau -= c.x[i].cross(&c.n[i]);
    }
    let e = tau.norm();
    if let Some(gr) = grad {
        if e > 1e-15 {
            let u = tau * (w / e);
            for i in span {
                // dτ = −(dx × n + x × dn).
                gr.x[i] += u.cross(&c.n[i]);
                gr.n[i] += c.x[i].cross(&u);
            }
        }
    }
    e
}
