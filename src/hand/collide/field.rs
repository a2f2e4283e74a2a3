//! A primitive's depth in a signed distance field (hand–object): the deepest point of its
//! core found from starting points, by a bracketed 1-D search along a capsule's segment and
//! by projected descent in a box.
use super::{FieldDepth, PlacedGeom};
use crate::hand::GeomShape;
use crate::V3;

/// Largest spacing of the starting points along a capsule's segment, metres.
const SEGMENT_SEED_SPACING: f64 = 0.004;

/// Most starting points along a capsule's segment (segments longer than 12.8 cm, none in the
/// Shadow hand, get a wider spacing).
const MAX_SEGMENT_SEEDS: usize = 32;

/// Descent steps after the best starting point (each one field query), for boxes.
const DESCENT_STEPS: usize = 12;

/// Most field queries of the 1-D search along a capsule's segment after its seeds.
const SEGMENT_SEARCH_STEPS: usize = 40;

/// A capsule's search stops once its bracket is narrower than this, metres.
const SEGMENT_TOLERANCE: f64 = 1e-9;

/// Queries after which a capsule's search gives up on a geom that does not penetrate
/// (the bracket then is far below the field's own error wide).
const SEGMENT_CLEAR_STEPS: usize = 6;

/// The deepest point of `g` inside the field `field(p) = (d, ∇d)`, or `None` when the
/// primitive is certainly more than `cutoff` clear of it (by the 1-Lipschitz bound on d,
/// widened by `slack`, the field's own error). `centre` is the field at `g.centre`
/// (the caller has it from its own culling). The core (a sphere's centre, a capsule's
/// segment, a solid box) is searched for the smallest d from starting points (the
/// segment at ≤ 4 mm spacing; a box's corners, edge midpoints and face centres):
/// along a capsule's segment, a bracketed 1-D root search on the slope of d next to the
/// best start ([`segment_search`]); in a box, projected descent on ∇d from the best
/// start with the step halved on every non-improving step. With a 1 mm grid the result
/// is within the grid's own error of the exact deepest point for the shapes of a hand
/// against an object (checked against MuJoCo in the tests).
pub fn field_depth(
    g: &PlacedGeom,
    centre: (f64, V3),
    field: &impl Fn(&V3) -> (f64, V3),
    cutoff: f64,
    slack: f64,
) -> Option<FieldDepth> {
    let (dc, gc) = centre;
    let (r, ext) = match *g.shape {
        GeomShape::Sphere { radius } => {
            let depth = radius - dc;
            return (depth > -cutoff).then_some(FieldDepth {
                depth,
                point: g.centre,
                gradient: gc,
            });
        }
        GeomShape::Capsule {
            radius,
            half_length,
        } => return segment_search(g, radius, half_length, centre, field, cutoff, slack),
        GeomShape::Box { half } => (0.0, half),
    };
    let reach = ext.norm();
    if dc - reach - r - slack >= cutoff {
        return None;
    }
    let at = |l: &V3| g.centre + g.rot * l;
    // Starting points, in the geom frame; the centre is one of them. The 26 surface points
    // of the 3 × 3 × 3 lattice: corners, edge midpoints, face centres.
    let mut best = (dc, V3::zeros(), gc);
    let spacing = 0.5 * ext.max();
    for k in 0..27 {
        let c = [k % 3, (k / 3) % 3, k / 9];
        if c == [1, 1, 1] {
            continue;
        }
        let l = V3::from_fn(|a, _| (c[a] as f64 - 1.0) * ext[a]);
        let (d, grad) = field(&at(&l));
        if d < best.0 {
            best = (d, l, grad);
        }
    }
    // No core point can be deeper than the best start by more than the box's half
    // diagonal (loose).
    if best.0 - reach - r - slack >= cutoff {
        return None;
    }
    let mut search = Descent {
        d: best.0,
        l: best.1,
        grad: best.2,
        step: 0.5 * spacing,
    };
    search.descend_and_polish(g, &ext, field, r);
    let Descent { d, l, grad, .. } = search;
    let depth = r - d;
    (depth > -cutoff).then_some(FieldDepth {
        depth,
        point: at(&l),
        gradient: grad,
    })
}

/// [`field_depth`] of a capsule: d along its core segment `c + z·u`, `z ∈ [−h, h]`, at
/// evenly spaced seeds (≤ 4 mm apart, the centre one of them), then a root search of the
/// slope u·∇d in the seed interval next to the best seed where the slope changes sign
/// (regula falsi with the Illinois modification: each query replaces the end of the
/// bracket whose slope has the same sign, so the bracket always holds the minimum).
/// The depth is polished to a bracket of 1e-9 m when the capsule penetrates, so its pose
/// gradient (with the point fixed on the link) is the true one; a capsule clear of the
/// field stops as soon as the bracket's Lipschitz bound shows it cannot reach (or after a
/// few queries). Where the best seed has no sign change beside it (d not unimodal there),
/// projected descent takes over, as for a box.
fn segment_search(
    g: &PlacedGeom,
    r: f64,
    h: f64,
    centre: (f64, V3),
    field: &impl Fn(&V3) -> (f64, V3),
    cutoff: f64,
    slack: f64,
) -> Option<FieldDepth> {
    let (dc, _) = centre;
    if dc - h - r - slack >= cutoff {
        return None;
    }
    let u: V3 = g.rot.column(2).into_owned();
    let at = |z: f64| g.centre + u * z;
    let seg = SegmentSeeds::query(&at, u, h, centre, field, (r, slack, cutoff));
    let (n, spacing, seeds, queried) = (seg.n, seg.spacing, &seg.seeds, &seg.queried);
    let z_of = |k: usize| -h + spacing * k as f64;
    let mut kbest = n / 2;
    for k in 0..=n {
        if queried[k] && seeds[k].0 < seeds[kbest].0 {
            kbest = k;
        }
    }
    // No point of the segment is deeper than the best seed by more than half a spacing.
    if seeds[kbest].0 - 0.5 * spacing - r - slack >= cutoff {
        return None;
    }
    let (fb, sb, gb) = seeds[kbest];
    let mut best = (fb, z_of(kbest), gb);
    // The interval beside the best seed toward which d falls.
    // (Not queried: its interval was cut off, so nothing there reaches.)
    let other = if sb > 0.0 && kbest > 0 {
        Some(kbest - 1)
    } else if sb < 0.0 && kbest < n {
        Some(kbest + 1)
    } else {
        None // the best seed is at an end with d rising inward, or flat: it is the minimum
    }
    .filter(|&k| queried[k]);
    if let Some(k2) = other {
        let (lo, hi) = (kbest.min(k2), kbest.max(k2));
        let (ga, gb) = (seeds[lo].1, seeds[hi].1);
        if !(ga <= 0.0 && gb >= 0.0) {
            // No sign change: d is not unimodal between the seeds; descend instead.
            let ext = V3::new(0.0, 0.0, h);
            let mut search = Descent {
                d: best.0,
                l: V3::new(0.0, 0.0, best.1),
                grad: best.2,
                step: 0.5 * spacing,
            };
            search.descend_and_polish(g, &ext, field, r);
            best = (search.d, search.l.z, search.grad);
        } else {
            let bracket = [
                (z_of(lo), seeds[lo].0, seeds[lo].1),
                (z_of(hi), seeds[hi].0, seeds[hi].1),
            ];
            best = bracket_minimum(&at, u, bracket, best, field, (r, slack, cutoff))?;
        }
    }
    let (d, z, grad) = best;
    let depth = r - d;
    (depth > -cutoff).then_some(FieldDepth {
        depth,
        point: at(z),
        gradient: grad,
    })
}

/// The seeds of [`segment_search`]: d, its slope u·∇d and ∇d at `n + 1` evenly spaced
/// points of the segment (`spacing` apart), where `queried`.
struct SegmentSeeds {
    n: usize,
    spacing: f64,
    seeds: [(f64, f64, V3); MAX_SEGMENT_SEEDS + 1],
    queried: [bool; MAX_SEGMENT_SEEDS + 1],
}

impl SegmentSeeds {
    /// Queries the seeds of the segment `at(z)`, `z ∈ [−h, h]` along `u`, its centre's d
    /// and ∇d known (`centre`), coarse to fine: an interval between two queried seeds is
    /// split at its middle seed unless the 1-Lipschitz bound from its ends shows that
    /// nothing in it can reach within the radius `r` and `slack` of `cutoff` (then its
    /// seeds are not needed: none of them could be a penetrating best).
    fn query(
        at: &impl Fn(f64) -> V3,
        u: V3,
        h: f64,
        (dc, gc): (f64, V3),
        field: &impl Fn(&V3) -> (f64, V3),
        (r, slack, cutoff): (f64, f64, f64),
    ) -> SegmentSeeds {
        // An even number of intervals, so that the centre is the middle seed.
        let n = ((((2.0 * h / SEGMENT_SEED_SPACING).ceil() as usize).max(2) + 1) & !1)
            .min(MAX_SEGMENT_SEEDS);
        let spacing = 2.0 * h / n as f64;
        let z_of = |k: usize| -h + spacing * k as f64;
        let mut seeds = [(0.0f64, 0.0f64, V3::zeros()); MAX_SEGMENT_SEEDS + 1];
        let mut queried = [false; MAX_SEGMENT_SEEDS + 1];
        for k in [0, n / 2, n] {
            let (d, grad) = if k == n / 2 {
                (dc, gc)
            } else {
                field(&at(z_of(k)))
            };
            seeds[k] = (d, u.dot(&grad), grad);
            queried[k] = true;
        }
        let mut stack = [(0usize, 0usize); 16];
        let mut depth = 0;
        for iv in [(0, n / 2), (n / 2, n)] {
            stack[depth] = iv;
            depth += 1;
        }
        while depth > 0 {
            depth -= 1;
            let (i, j) = stack[depth];
            if j - i < 2
                || 0.5 * (seeds[i].0 + seeds[j].0 - spacing * (j - i) as f64) - r - slack >= cutoff
            {
                continue;
            }
            let m = (i + j) / 2;
            let (d, grad) = field(&at(z_of(m)));
            seeds[m] = (d, u.dot(&grad), grad);
            queried[m] = true;
            stack[depth] = (i, m);
            stack[depth + 1] = (m, j);
            depth += 2;
        }
        SegmentSeeds {
            n,
            spacing,
            seeds,
            queried,
        }
    }
}

/// The minimum of d on the segment `at(z)` in `bracket` (its two ends' z, d and slope, the
/// slope ≤ 0 at the first and ≥ 0 at the second): regula falsi on the slope with the
/// Illinois modification, `best` (d, z, ∇d) updated with every query. `None` as soon as
/// the bracket's Lipschitz bound, or a few queries on a clear capsule, show that nothing
/// in it reaches within the radius `r` and `slack` of `cutoff`.
fn bracket_minimum(
    at: &impl Fn(f64) -> V3,
    u: V3,
    bracket: [(f64, f64, f64); 2],
    mut best: (f64, f64, V3),
    field: &impl Fn(&V3) -> (f64, V3),
    (r, slack, cutoff): (f64, f64, f64),
) -> Option<(f64, f64, V3)> {
    let [(mut a, mut fa, mut ga), (mut b, mut fb, mut gb)] = bracket;
    let mut last = 0i8;
    for step in 0..SEGMENT_SEARCH_STEPS {
        if b - a < SEGMENT_TOLERANCE || ga == gb {
            break;
        }
        // Nothing in the bracket can be deep enough to matter (d is 1-Lipschitz).
        if 0.5 * (fa + fb - (b - a)) - r - slack >= cutoff {
            return None;
        }
        if step >= SEGMENT_CLEAR_STEPS && r - best.0 <= -cutoff {
            return None;
        }
        let mut z = (a * gb - b * ga) / (gb - ga);
        if !(z > a && z < b) {
            z = 0.5 * (a + b);
        }
        let (fz, grad) = field(&at(z));
        let gz = u.dot(&grad);
        if fz < best.0 {
            best = (fz, z, grad);
        }
        if gz < 0.0 {
            (a, fa, ga) = (z, fz, gz);
            if last < 0 {
                gb *= 0.5;
            }
            last = -1;
        } else if gz > 0.0 {
            (b, fb, gb) = (z, fz, gz);
            if last > 0 {
                ga *= 0.5;
            }
            last = 1;
        } else {
            break;
        }
    }
    Some(best)
}

/// Projected descent on d over a geom's core box `[−ext, ext]` (geom frame): the point
/// `l`, its value `d` and ∇d there, and the step length.
struct Descent {
    d: f64,
    l: V3,
    grad: V3,
    step: f64,
}

impl Descent {
    /// [`DESCENT_STEPS`] of descent; then a penetrating core point (r − d > 0) is polished
    /// until the step is below 1e-9 m, so that the depth is stationary in the search
    /// variable and its pose gradient (taken with the point fixed on the link) is the true
    /// one.
    fn descend_and_polish(
        &mut self,
        g: &PlacedGeom,
        ext: &V3,
        field: &impl Fn(&V3) -> (f64, V3),
        r: f64,
    ) {
        self.run(g, ext, field, DESCENT_STEPS, 1e-5, 1e-14, 1.5);
        if r - self.d > 0.0 {
            self.run(g, ext, field, 60, 1e-9, 1e-20, 1.0);
        }
    }

    /// At most `steps` field queries: a step along −∇d (clamped into the box) is kept if it
    /// lowers d, the step then growing by `grow`, else halved; stops once the step is below
    /// `min_step`, the move below √`min_move2`, or ∇d vanishes.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        g: &PlacedGeom,
        ext: &V3,
        field: &impl Fn(&V3) -> (f64, V3),
        steps: usize,
        min_step: f64,
        min_move2: f64,
        grow: f64,
    ) {
        for _ in 0..steps {
            let local_grad = g.rot.tr_mul(&self.grad);
            let n = local_grad.norm();
            if n < 1e-12 || self.step < min_step {
                break;
            }
            let trial = (self.l - local_grad * (self.step / n)).zip_map(ext, |x, e| x.clamp(-e, e));
            if (trial - self.l).norm_squared() < min_move2 {
                break;
            }
            let (dt, gt) = field(&(g.centre + g.rot * trial));
            if dt < self.d {
                (self.d, self.l, self.grad) = (dt, trial, gt);
                self.step *= grow;
            } else {
                self.step *= 0.5;
            }
        }
    }
}
