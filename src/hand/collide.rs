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

mod field;

pub use field::field_depth;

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
