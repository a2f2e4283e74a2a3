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
use crate::energy::CONTACTS_PER_HAND;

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
    /// BimanBODex's bimanual form: the residual of both hands' forces, of the left hand's
    /// alone and of the right hand's alone, one third each and with one set of forces, so
    /// that each hand can resist the push by itself; and the normal pushes bounded per hand
    /// (`hand_min`), over the first three fingers (`fingers_min`) and over the thumb
    /// (`thumb_min` to `thumb_max`) instead of `total_min` over all contacts. Off: one
    /// residual over every contact (BODex's one-hand form, applied to both hands at once).
    pub per_hand: bool,
    /// With `per_hand`: each hand's normal pushes sum to at least this (BimanBODex 1).
    pub hand_min: f64,
    /// With `per_hand`: a hand's pushes by the first, middle and ring fingers sum to at
    /// least this (BimanBODex 0.4).
    pub fingers_min: f64,
    /// With `per_hand`: a hand's thumb pushes sum to between these (BimanBODex 0.5 and 1).
    pub thumb_min: f64,
    pub thumb_max: f64,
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
            per_hand: false,
            hand_min: 1.0,
            fingers_min: 0.4,
            thumb_min: 0.5,
            thumb_max: 1.0,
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
            && ok(self.regularization)
            && ok(self.hand_min)
            && ok(self.fingers_min)
            && ok(self.thumb_min)
            && self.thumb_max >= self.thumb_min)
        {
            return Err(format!("wrench_qp: mu, k, total_min, total_weight, regularization, hand_min, fingers_min and thumb_min must be finite and ≥ 0, and thumb_max ≥ thumb_min, got {self:?}"));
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

/// Most residual groups and push bounds of a layout (BimanBODex's: both hands and each
/// hand; three bounds a hand).
pub const MAX_GROUPS: usize = 3;
pub const MAX_BOUNDS: usize = 6;

/// Which contacts each residual and each bound on the normal pushes reads, as bit masks over
/// the contacts (at most 32). Fixed capacity, so that the energy's hot loop allocates nothing
/// for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// (contacts, weight) of each residual ‖Σ F − k w‖² + ‖Σ r × F‖² over those contacts.
    groups: [(u32, f64); MAX_GROUPS],
    n_groups: usize,
    /// Bounds lo ≤ Σ f_n ≤ hi over some contacts, each a penalty β·(shortfall² + excess²).
    bounds: [Bound; MAX_BOUNDS],
    n_bounds: usize,
}

/// A bound on the sum of some contacts' normal pushes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bound {
    pub contacts: u32,
    pub lo: f64,
    pub hi: f64,
}

/// Where a contact sits, for the bounds of [`WrenchQpParams::per_hand`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Digit {
    /// First, middle or ring finger.
    Finger,
    Thumb,
    /// Palm or little finger.
    Other,
}

impl Layout {
    fn empty() -> Layout {
        Layout {
            groups: [(0, 0.0); MAX_GROUPS],
            n_groups: 0,
            bounds: [Bound::default(); MAX_BOUNDS],
            n_bounds: 0,
        }
    }

    fn push_group(&mut self, contacts: u32, weight: f64) {
        self.groups[self.n_groups] = (contacts, weight);
        self.n_groups += 1;
    }

    fn push_bound(&mut self, bound: Bound) {
        self.bounds[self.n_bounds] = bound;
        self.n_bounds += 1;
    }

    /// (contacts, weight) of each residual group.
    pub fn groups(&self) -> &[(u32, f64)] {
        &self.groups[..self.n_groups]
    }

    /// The bounds on sums of normal pushes.
    pub fn bounds(&self) -> &[Bound] {
        &self.bounds[..self.n_bounds]
    }

    /// One residual over all `m` contacts and Σ f_n ≥ `total_min` (BODex's one-hand form).
    pub fn single(m: usize, p: &WrenchQpParams) -> Layout {
        let all = mask_of(0..m);
        let mut layout = Layout::empty();
        layout.push_group(all, 1.0);
        layout.push_bound(Bound {
            contacts: all,
            lo: p.total_min,
            hi: f64::INFINITY,
        });
        layout
    }

    /// BimanBODex's form for contacts of `hands` (0 or 1 per contact) on `digits`: the
    /// residual over every contact and over each hand's alone, equally weighted, and each
    /// hand's bounds (a hand with no contact has none; a bound over digits a hand does not
    /// touch with stays short, a constant that makes grasps without them cost more).
    pub fn per_hand(hands: &[u8], digits: &[Digit], p: &WrenchQpParams) -> Layout {
        let m = hands.len();
        let all = mask_of(0..m);
        let of = |keep: &dyn Fn(usize) -> bool| mask_of((0..m).filter(|&i| keep(i)));
        let present = |h: u8| hands.contains(&h);
        let both = present(0) && present(1);
        let mut layout = Layout::empty();
        if both {
            let w = 1.0 / 3.0;
            layout.push_group(all, w);
            for h in [0u8, 1] {
                layout.push_group(of(&|i| hands[i] == h), w);
            }
        } else {
            layout.push_group(all, 1.0);
        }
        for h in [0u8, 1].into_iter().filter(|&h| present(h)) {
            let open = f64::INFINITY;
            layout.push_bound(Bound {
                contacts: of(&|i| hands[i] == h),
                lo: p.hand_min,
                hi: open,
            });
            let on = |d: Digit| of(&|i| hands[i] == h && digits[i] == d);
            layout.push_bound(Bound {
                contacts: on(Digit::Finger),
                lo: p.fingers_min,
                hi: open,
            });
            layout.push_bound(Bound {
                contacts: on(Digit::Thumb),
                lo: p.thumb_min,
                hi: p.thumb_max,
            });
        }
        layout
    }

    /// The most bounds any one contact is in.
    fn bounds_per_contact(&self, m: usize) -> usize {
        (0..m)
            .map(|i| {
                self.bounds
                    .iter()
                    .filter(|b| b.contacts >> i & 1 == 1)
                    .count()
            })
            .max()
            .unwrap_or(0)
    }
}

fn mask_of(contacts: impl Iterator<Item = usize>) -> u32 {
    contacts.fold(0, |m, i| m | 1 << i)
}

fn member(mask: u32, i: usize) -> bool {
    mask >> i & 1 == 1
}

/// The solution for one direction.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionSolution {
    /// φ_d at the forces found.
    pub value: f64,
    /// The contact forces on the object (world vectors).
    pub forces: Vec<V3>,
    /// ρ_g = (Σ F_i − k w, Σ r_i × F_i) of each group of the layout (the first
    /// `layout.groups().len()`).
    pub residuals: [(V3, V3); MAX_GROUPS],
}

/// The QP for contacts at `x` (relative to the object centre, metres) with outward unit
/// normals `n`, torques measured over `length` (metres), resisting `direction`.
pub fn solve_direction(
    x: &[V3],
    n: &[V3],
    length: f64,
    direction: V3,
    layout: &Layout,
    p: &WrenchQpParams,
) -> DirectionSolution {
    let m = x.len();
    assert!(m <= 32, "the wrench QP takes at most 32 contacts");
    let r: Vec<V3> = x.iter().map(|xi| xi / length).collect();
    let mut residual_part = 0.0;
    for &(g, w) in layout.groups() {
        let (mut count, mut r2) = (0.0, 0.0);
        for (i, ri) in r.iter().enumerate() {
            if member(g, i) {
                count += 1.0;
                r2 += ri.norm_squared();
            }
        }
        residual_part += w * (count + r2);
    }
    let bounds = (layout.bounds_per_contact(m) * m) as f64;
    let lipschitz = 2.0 * (residual_part + p.regularization + p.total_weight * bounds);
    let step = 1.0 / lipschitz;
    // Start: every contact pushes straight in with an equal share of the required sum.
    let start = (p.total_min / m.max(1) as f64).clamp(p.f_min, p.f_max);
    let mut f: Vec<V3> = n.iter().map(|ni| -ni * start).collect();
    let mut prev = f.clone();
    let mut y = f.clone();
    let mut t = 1.0f64;
    let mut grad = vec![V3::zeros(); m];
    let mut res = [(V3::zeros(), V3::zeros()); MAX_GROUPS];
    let res_used = layout.groups().len();
    for _ in 0..p.iterations {
        gradient(
            &y,
            &r,
            n,
            direction,
            layout,
            p,
            &mut res[..res_used],
            &mut grad,
        );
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
    residuals(&f, &r, direction, layout, p.k, &mut res[..res_used]);
    let value = objective(&f, n, &res[..res_used], layout, p);
    DirectionSolution {
        value,
        forces: f,
        residuals: res,
    }
}

fn residuals(f: &[V3], r: &[V3], direction: V3, layout: &Layout, k: f64, out: &mut [(V3, V3)]) {
    for (&(g, _), o) in layout.groups().iter().zip(out.iter_mut()) {
        let mut rf = -direction * k;
        let mut rt = V3::zeros();
        for (i, (fi, ri)) in f.iter().zip(r).enumerate() {
            if member(g, i) {
                rf += fi;
                rt += ri.cross(fi);
            }
        }
        *o = (rf, rt);
    }
}

/// Each bound's shortfall below lo and excess above hi.
fn bound_misses(f: &[V3], n: &[V3], b: &Bound) -> (f64, f64) {
    let mut sum = 0.0;
    for (i, (fi, ni)) in f.iter().zip(n).enumerate() {
        if member(b.contacts, i) {
            sum += -fi.dot(ni);
        }
    }
    ((b.lo - sum).max(0.0), (sum - b.hi).max(0.0))
}

fn objective(f: &[V3], n: &[V3], res: &[(V3, V3)], layout: &Layout, p: &WrenchQpParams) -> f64 {
    let mut sq = 0.0;
    for (fi, ni) in f.iter().zip(n) {
        let fnorm = -fi.dot(ni);
        sq += fnorm * fnorm;
    }
    let mut value = 0.0;
    for (&(_, w), (rf, rt)) in layout.groups().iter().zip(res) {
        value += w * (rf.norm_squared() + rt.norm_squared());
    }
    value += p.regularization * sq;
    for b in layout.bounds() {
        let (short, excess) = bound_misses(f, n, b);
        value += p.total_weight * short * short + p.total_weight * excess * excess;
    }
    value
}

/// ∂φ/∂F_i for every contact (the groups' residuals left in `res`).
#[allow(clippy::too_many_arguments)]
fn gradient(
    f: &[V3],
    r: &[V3],
    n: &[V3],
    direction: V3,
    layout: &Layout,
    p: &WrenchQpParams,
    res: &mut [(V3, V3)],
    out: &mut [V3],
) {
    residuals(f, r, direction, layout, p.k, res);
    let mut pushes = [0.0f64; 32];
    for b in layout.bounds() {
        let (short, excess) = bound_misses(f, n, b);
        for (i, push) in pushes.iter_mut().enumerate().take(f.len()) {
            if member(b.contacts, i) {
                *push += 2.0 * p.total_weight * short - 2.0 * p.total_weight * excess;
            }
        }
    }
    for i in 0..f.len() {
        let fnorm = -f[i].dot(&n[i]);
        out[i] =
            residual_pull(layout, res, r, i) + n[i] * (pushes[i] - 2.0 * p.regularization * fnorm);
    }
}

/// Σ over the groups holding contact i of 2 w_g (ρ_f,g + ρ_τ,g × r_i): the residuals' part
/// of ∂φ/∂F_i.
fn residual_pull(layout: &Layout, res: &[(V3, V3)], r: &[V3], i: usize) -> V3 {
    let mut g = V3::zeros();
    for (&(mask, w), (rf, rt)) in layout.groups().iter().zip(res) {
        if member(mask, i) {
            g += (rf + rt.cross(&r[i])) * 2.0 * w;
        }
    }
    g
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
    layout: &Layout,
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
        let s = solve_direction(x, n, length, dir, layout, p);
        total += s.value * scale;
        for i in 0..m {
            let fi = s.forces[i];
            let fnorm = -fi.dot(&n[i]);
            let ft = fi + n[i] * fnorm;
            // Only the residuals move with the contact frame: the push terms read the local
            // normal force, which the frame's turn leaves as it is.
            let g = residual_pull(layout, &s.residuals, &r, i);
            let mut torque = V3::zeros();
            for (&(mask, w), (_, rt)) in layout.groups().iter().zip(&s.residuals) {
                if member(mask, i) {
                    torque += rt * w;
                }
            }
            gx[i] += fi.cross(&torque) * (2.0 * scale / length);
            gn[i] += (-g * fnorm - ft * g.dot(&n[i])) * scale;
        }
        sols.push(s);
    }
    (total, gx, gn, sols)
}

/// Which digit a link of [`crate::hand::LINK_NAMES`] belongs to.
pub fn digit_of_link(link: usize) -> Digit {
    let name = crate::hand::LINK_NAMES[link];
    if name.starts_with("th") {
        Digit::Thumb
    } else if ["ff", "mf", "rf"].iter().any(|f| name.starts_with(f)) {
        Digit::Finger
    } else {
        Digit::Other
    }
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
    let layout = if params.per_hand {
        let hands: Vec<u8> = usable
            .iter()
            .map(|&i| (i / CONTACTS_PER_HAND) as u8)
            .collect();
        let digits: Vec<Digit> = usable.iter().map(|&i| digit_of_link(c.link[i])).collect();
        Layout::per_hand(&hands, &digits, params)
    } else {
        Layout::single(usable.len(), params)
    };
    let (value, gx, gn, _) = wrench_qp(&x, &n, length, &layout, params);
    if let Some(g) = grad {
        for (k, &i) in usable.iter().enumerate() {
            g.x[i] += gx[k] * w;
            g.n[i] += gn[k] * w;
        }
    }
    value
}

#[cfg(test)]
mod tests;
