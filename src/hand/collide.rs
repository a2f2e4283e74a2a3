//! Penetration between the collision primitives MuJoCo simulates: primitive against
//! primitive (self and inter-hand pairs), and primitive against an object's signed
//! distance field (hand–object), each as a signed distance with the witness points the
//! gradients need.
//!
//! Conventions: world frame, metres; a distance is positive when apart, negative when
//! overlapping (minus the penetration depth); normals point from the first shape to the
//! second.
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use parry3d_f64::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, Shape};

use super::{GeomShape, HandModel, LinkFrames};

use crate::V3;

/// A collision primitive placed in the world.
#[derive(Clone, Copy, Debug)]
pub struct PlacedGeom<'a> {
    /// Its shape (geom frame).
    pub shape: &'a GeomShape,
    /// World position of the geom frame's origin (the shape's centre).
    pub centre: V3,
    /// Geom frame → world rotation (a capsule's axis is its z column).
    pub rot: Matrix3<f64>,
}

/// The signed distance between two primitives and where it is attained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairDistance {
    /// Signed distance, metres (negative: the penetration depth).
    pub distance: f64,
    /// The witness point on (or, overlapping, deepest in) the first shape, world.
    pub point_a: V3,
    /// The witness point on the second shape, world.
    pub point_b: V3,
    /// Unit direction from the first shape to the second: moving the second shape by δ
    /// changes the distance by `normal · δ`.
    pub normal: V3,
}

/// The deepest point of a primitive inside an object's signed-distance field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldDepth {
    /// Penetration depth, metres: `r − d(p)` at the deepest core point `p` (r the sphere or
    /// capsule radius, 0 for a box). Negative: the primitive is that far clear.
    pub depth: f64,
    /// The core point where it is attained (world): a sphere's centre, a point of a
    /// capsule's segment, a point of a box.
    pub point: V3,
    /// ∇d at `point` (world).
    pub gradient: V3,
}

impl HandModel {
    /// Geom `g` placed for the frames of the last [`HandModel::forward_with_geoms`].
    pub fn placed_geom<'a>(&'a self, frames: &LinkFrames, g: usize) -> PlacedGeom<'a> {
        assert!(
            frames.geoms.valid,
            "place_geoms must be called after forward before collision queries"
        );
        let s = frames.geoms.sphere[g];
        PlacedGeom {
            shape: &self.geoms[g].shape,
            centre: V3::new(s[0], s[1], s[2]),
            rot: frames.geoms.rot[g],
        }
    }

    /// The pairs of this hand's geoms (indices into [`HandModel::geoms`], first < second)
    /// that MuJoCo collides with each other: geoms on different bodies that are not parent
    /// and child, not excluded by the model's `<contact><exclude>`, with compatible
    /// contype/conaffinity (read from the compiled model by [`HandModel::load`]).
    pub fn self_pairs(&self) -> &[[usize; 2]] {
        &self.self_pairs
    }
}

/// Closest points of the segments `p0 + s·d0`, `s ∈ [0, 1]`, and `p1 + t·d1`, `t ∈ [0, 1]`
/// (either may be a point, d = 0). Returns (s, t).
fn segment_segment(p0: &V3, d0: &V3, p1: &V3, d1: &V3) -> (f64, f64) {
    let r = p0 - p1;
    let (a, e, f) = (d0.norm_squared(), d1.norm_squared(), d1.dot(&r));
    const EPS: f64 = 1e-18;
    if a <= EPS && e <= EPS {
        return (0.0, 0.0);
    }
    if a <= EPS {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d0.dot(&r);
    if e <= EPS {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d0.dot(d1);
    let denom = a * e - b * b;
    let mut s = if denom > EPS * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// A sphere or capsule as its core segment (start, direction to the end) and radius.
fn core_segment(g: &PlacedGeom) -> Option<(V3, V3, f64)> {
    match *g.shape {
        GeomShape::Sphere { radius } => Some((g.centre, V3::zeros(), radius)),
        GeomShape::Capsule {
            radius,
            half_length,
        } => {
            let u: V3 = g.rot.column(2).into_owned();
            Some((g.centre - u * half_length, u * (2.0 * half_length), radius))
        }
        GeomShape::Box { .. } => None,
    }
}

/// Any unit vector perpendicular to `v` (for coincident cores).
fn perpendicular(v: &V3) -> V3 {
    let a = if v.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let p = v.cross(&a);
    let n = p.norm();
    if n > 1e-12 {
        p / n
    } else {
        V3::z()
    }
}

/// Signed distance between two placed primitives, or `None` when they are at least
/// `cutoff` apart. Spheres and capsules in closed form (closest points of their core
/// segments); pairs with a box through parry3d's contact query (separating axes for
/// box–box, GJK/EPA otherwise), which measures overlap as the minimal translation
/// distance, as MuJoCo's collision functions do.
pub fn pair_distance(a: &PlacedGeom, b: &PlacedGeom, cutoff: f64) -> Option<PairDistance> {
    if let (Some((p0, d0, r0)), Some((p1, d1, r1))) = (core_segment(a), core_segment(b)) {
        let (s, t) = segment_segment(&p0, &d0, &p1, &d1);
        let (ca, cb) = (p0 + d0 * s, p1 + d1 * t);
        let w = cb - ca;
        let len = w.norm();
        let distance = len - r0 - r1;
        if distance >= cutoff {
            return None;
        }
        let normal = if len > 1e-12 {
            w / len
        } else {
            perpendicular(&if d0 != V3::zeros() { d0 } else { d1 })
        };
        return Some(PairDistance {
            distance,
            point_a: ca + normal * r0,
            point_b: cb - normal * r1,
            normal,
        });
    }
    // A box against a sphere or capsule: its signed distance at the other's bounding
    // sphere centre bounds the pair's distance from below (cheap cull).
    for (bx, other) in [(a, b), (b, a)] {
        if matches!(bx.shape, GeomShape::Box { .. })
            && !matches!(other.shape, GeomShape::Box { .. })
        {
            let d = super::distance::shape_distance(bx.shape, &bx.rot, &(other.centre - bx.centre));
            if d - other.shape.bounding_radius() >= cutoff {
                return None;
            }
        }
    }
    let (ia, ib) = (isometry(a), isometry(b));
    let c = with_parry_shape(a.shape, |sa| {
        with_parry_shape(b.shape, |sb| {
            parry3d_f64::query::contact(&ia, sa, &ib, sb, cutoff)
                .ok()
                .flatten()
        })
    })?;
    if c.dist >= cutoff {
        return None;
    }
    Some(PairDistance {
        distance: c.dist,
        point_a: c.point1.coords,
        point_b: c.point2.coords,
        normal: c.normal1.into_inner(),
    })
}

fn isometry(g: &PlacedGeom) -> Isometry3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(g.rot));
    Isometry3::from_parts(Translation3::from(g.centre), q)
}

/// Calls `f` with the parry shape of `s`, built on the stack.
fn with_parry_shape<R>(s: &GeomShape, f: impl FnOnce(&dyn Shape) -> R) -> R {
    match *s {
        GeomShape::Sphere { radius } => f(&Ball::new(radius)),
        GeomShape::Capsule {
            radius,
            half_length,
        } => f(&Capsule::new_z(half_length, radius)),
        GeomShape::Box { half } => f(&Cuboid::new(half)),
    }
}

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
    let (dc, gc) = centre;
    if dc - h - r - slack >= cutoff {
        return None;
    }
    let u: V3 = g.rot.column(2).into_owned();
    let at = |z: f64| g.centre + u * z;
    // An even number of intervals, so that the centre is the middle seed.
    let n = ((((2.0 * h / SEGMENT_SEED_SPACING).ceil() as usize).max(2) + 1) & !1)
        .min(MAX_SEGMENT_SEEDS);
    let spacing = 2.0 * h / n as f64;
    let z_of = |k: usize| -h + spacing * k as f64;
    // The seeds coarse to fine: an interval between two queried seeds is split at its
    // middle seed unless the 1-Lipschitz bound from its ends shows that nothing in it can
    // reach (then its seeds are not needed: none of them could be a penetrating best).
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
        let (mut a, mut fa, mut ga) = (z_of(lo), seeds[lo].0, seeds[lo].1);
        let (mut b, mut fb, mut gb) = (z_of(hi), seeds[hi].0, seeds[hi].1);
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

/// One convex piece of an object as the simulator collides it, ready for exact
/// box–piece queries (object frame).
#[derive(Clone, Debug)]
pub struct ConvexPiece {
    shape: ConvexPolyhedron,
    centre: V3,
    radius: f64,
}

impl ConvexPiece {
    /// The hull of `vertices` (a piece's vertices; faces are recomputed). `None` when they
    /// span no volume.
    pub fn new(vertices: &[nalgebra::Point3<f64>]) -> Option<ConvexPiece> {
        let shape = ConvexPolyhedron::from_convex_hull(vertices)?;
        let n = vertices.len() as f64;
        let centre = vertices.iter().map(|p| p.coords).sum::<V3>() / n;
        let radius = vertices
            .iter()
            .map(|p| (p.coords - centre).norm())
            .fold(0.0, f64::max);
        Some(ConvexPiece {
            shape,
            centre,
            radius,
        })
    }
}

/// The deepest overlap of a placed primitive with any of `pieces`, as the minimal
/// translation distance of each primitive–piece pair (MuJoCo's measure; parry3d's
/// GJK/EPA), or `None` when it overlaps none. `point` is the witness point on the
/// primitive and `gradient` the unit direction from the piece toward the primitive there
/// (the piece's outward normal), so the depth grows as the primitive moves along
/// −gradient.
pub fn pieces_depth(g: &PlacedGeom, pieces: &[ConvexPiece]) -> Option<FieldDepth> {
    let iso = isometry(g);
    let reach = g.shape.bounding_radius();
    with_parry_shape(g.shape, |shape| {
        let mut best: Option<FieldDepth> = None;
        for p in pieces {
            if (p.centre - g.centre).norm() >= reach + p.radius {
                continue;
            }
            // Tighter for a box: its own signed distance at the piece's bounding centre.
            if matches!(g.shape, GeomShape::Box { .. })
                && super::distance::shape_distance(g.shape, &g.rot, &(p.centre - g.centre))
                    >= p.radius
            {
                continue;
            }
            // Most pairs near a grasp only touch or are apart: the boolean GJK test exits
            // at the first separating direction, the penetration depth is computed only
            // for overlapping pairs.
            if !parry3d_f64::query::intersection_test(&iso, shape, &Isometry3::identity(), &p.shape)
                .unwrap_or(true)
            {
                continue;
            }
            let Ok(Some(c)) =
                parry3d_f64::query::contact(&iso, shape, &Isometry3::identity(), &p.shape, 0.0)
            else {
                continue;
            };
            if c.dist < 0.0 && best.is_none_or(|b| -c.dist > b.depth) {
                best = Some(FieldDepth {
                    depth: -c.dist,
                    point: c.point1.coords,
                    gradient: -c.normal1.into_inner(),
                });
            }
        }
        best
    })
}
