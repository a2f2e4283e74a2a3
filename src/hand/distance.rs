//! Signed distance from a point to the hand's collision primitives.
//!
//! The hand is the union of its geoms; its signed distance is the minimum of the geoms'
//! signed distances (positive outside, negative inside, in metres), and the gradient is
//! that of the closest geom (the outward unit normal direction ∇d).
use nalgebra::{Matrix3, Vector3};

use super::{GeomShape, HandModel, LinkFrames, POSE_DIM};

/// World placement of every collision geom (flat arrays, refilled by
/// [`HandModel::place_geoms`]).
#[derive(Clone, Debug)]
pub(crate) struct GeomFrames {
    /// World centre (xyz) and bounding radius (w) per geom.
    pub sphere: Vec<[f64; 4]>,
    /// World rotation of each geom frame (capsules use its z column; spheres ignore it).
    pub rot: Vec<Matrix3<f64>>,
    /// Set by `place_geoms`, cleared by `forward`.
    pub valid: bool,
}

impl GeomFrames {
    pub fn new(hand: &HandModel) -> Self {
        let n = hand.geoms.len();
        GeomFrames {
            sphere: vec![[0.0; 4]; n],
            rot: vec![Matrix3::identity(); n],
            valid: false,
        }
    }
}

/// Result of a signed-distance query against one hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandDistance {
    /// Signed distance, metres: positive outside every geom, negative inside one.
    pub distance: f64,
    /// ∇d with respect to the query point (world, unit length): the outward normal
    /// direction of the closest geom.
    pub gradient: Vector3<f64>,
    /// Index of the closest geom in [`HandModel::geoms`].
    pub geom: usize,
    /// The link that geom is fixed to.
    pub link: usize,
}

/// Signed distance of `v` (relative to the centre) to a shape whose frame rotation is
/// `rot`; without gradient.
#[inline]
pub(crate) fn shape_distance(shape: &GeomShape, rot: &Matrix3<f64>, v: &Vector3<f64>) -> f64 {
    match *shape {
        GeomShape::Sphere { radius } => v.norm() - radius,
        GeomShape::Capsule {
            radius,
            half_length,
        } => {
            let u = rot.column(2);
            let t = u.dot(v).clamp(-half_length, half_length);
            (v - u * t).norm() - radius
        }
        GeomShape::Box { half } => {
            let l = rot.transpose() * v;
            let q = l.abs() - half;
            let outside = Vector3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0)).norm();
            outside + q.max().min(0.0)
        }
    }
}

/// Signed distance and its gradient (world) of `v` relative to the centre. At the exact
/// centre of a sphere or on a capsule's core segment the gradient is undefined; an
/// arbitrary unit direction perpendicular to the capsule axis (or +z for a sphere) is
/// returned there.
#[inline]
pub(crate) fn shape_distance_grad(
    shape: &GeomShape,
    rot: &Matrix3<f64>,
    v: &Vector3<f64>,
) -> (f64, Vector3<f64>) {
    match *shape {
        GeomShape::Sphere { radius } => {
            let n = v.norm();
            let g = if n > 1e-15 { v / n } else { Vector3::z() };
            (n - radius, g)
        }
        GeomShape::Capsule {
            radius,
            half_length,
        } => {
            let u: Vector3<f64> = rot.column(2).into_owned();
            let t = u.dot(v).clamp(-half_length, half_length);
            let w = v - u * t;
            let n = w.norm();
            let g = if n > 1e-15 {
                w / n
            } else {
                rot.column(0).into_owned()
            };
            (n - radius, g)
        }
        GeomShape::Box { half } => {
            let l = rot.transpose() * v;
            let q = l.abs() - half;
            let sign = |x: f64| if x < 0.0 { -1.0 } else { 1.0 };
            if q.x > 0.0 || q.y > 0.0 || q.z > 0.0 {
                let o = Vector3::new(
                    q.x.max(0.0) * sign(l.x),
                    q.y.max(0.0) * sign(l.y),
                    q.z.max(0.0) * sign(l.z),
                );
                let n = o.norm();
                (n, rot * (o / n))
            } else {
                let k = q.imax();
                let mut g = Vector3::zeros();
                g[k] = sign(l[k]);
                (q[k], rot * g)
            }
        }
    }
}

impl HandModel {
    /// Places the collision geoms in the world for the link frames in `frames` (call
    /// after [`HandModel::forward`]; [`HandModel::forward_with_geoms`] does both).
    pub fn place_geoms(&self, frames: &mut LinkFrames) {
        for (g, geom) in self.geoms.iter().enumerate() {
            let r = frames.rot[geom.link];
            let c = r * geom.pos + frames.pos[geom.link];
            frames.geoms.sphere[g] = [c.x, c.y, c.z, geom.shape.bounding_radius()];
            if !matches!(geom.shape, GeomShape::Sphere { .. }) {
                frames.geoms.rot[g] = r * geom.rot;
            }
        }
        frames.geoms.valid = true;
    }

    /// Signed distance from the world point `p` to the hand (see the module doc), with
    /// its gradient and the closest geom. Geoms whose bounding sphere cannot beat the
    /// current best are skipped. Panics if the geoms were not placed for the current
    /// frames ([`HandModel::place_geoms`]).
    pub fn signed_distance(&self, frames: &LinkFrames, p: &Vector3<f64>) -> HandDistance {
        self.signed_distance_below(frames, p, f64::INFINITY)
            .expect("a hand has at least one geom, so some distance is below infinity")
    }

    /// Like [`HandModel::signed_distance`], but only looks for distances `< cutoff` and
    /// returns `None` if the hand is at least `cutoff` away. With `cutoff = 0` this finds
    /// exactly the points inside the hand (penetration), culling almost every geom.
    pub fn signed_distance_below(
        &self,
        frames: &LinkFrames,
        p: &Vector3<f64>,
        cutoff: f64,
    ) -> Option<HandDistance> {
        assert!(
            frames.geoms.valid,
            "place_geoms must be called after forward before distance queries"
        );
        let mut best = cutoff;
        let mut best_g = usize::MAX;
        for (g, s) in frames.geoms.sphere.iter().enumerate() {
            let v = Vector3::new(p.x - s[0], p.y - s[1], p.z - s[2]);
            // The geom's distance is at least ‖v‖ − bound: skip if that cannot be < best.
            let lim = best + s[3];
            if lim <= 0.0 || v.norm_squared() >= lim * lim {
                continue;
            }
            let d = shape_distance(&self.geoms[g].shape, &frames.geoms.rot[g], &v);
            if d < best {
                best = d;
                best_g = g;
            }
        }
        if best_g == usize::MAX {
            return None;
        }
        let s = frames.geoms.sphere[best_g];
        let v = Vector3::new(p.x - s[0], p.y - s[1], p.z - s[2]);
        let (distance, gradient) =
            shape_distance_grad(&self.geoms[best_g].shape, &frames.geoms.rot[best_g], &v);
        Some(HandDistance {
            distance,
            gradient,
            geom: best_g,
            link: self.geoms[best_g].link,
        })
    }

    /// Signed distance from `p` to one geom `g` with its world gradient, without culling.
    pub fn geom_signed_distance(
        &self,
        frames: &LinkFrames,
        g: usize,
        p: &Vector3<f64>,
    ) -> (f64, Vector3<f64>) {
        assert!(
            frames.geoms.valid,
            "place_geoms must be called after forward before distance queries"
        );
        let s = frames.geoms.sphere[g];
        let v = Vector3::new(p.x - s[0], p.y - s[1], p.z - s[2]);
        shape_distance_grad(&self.geoms[g].shape, &frames.geoms.rot[g], &v)
    }

    /// Adds `weight · ∂d/∂x` to `grad` (31, pose layout), where `d` is the signed distance
    /// `hit` of the world point `p`, *fixed in the world*, to the hand: moving the hand
    /// by the pose changes the distance by `∂d/∂x = −(∇d)ᵀ · J_link(p)`, with `J_link(p)`
    /// the Jacobian of a point fixed on the closest geom's link that is now at `p`.
    pub fn accumulate_distance_gradient(
        &self,
        frames: &LinkFrames,
        hit: &HandDistance,
        p: &Vector3<f64>,
        weight: f64,
        grad: &mut [f64; POSE_DIM],
    ) {
        self.accumulate_point_gradient(frames, hit.link, p, &(-weight * hit.gradient), grad);
    }
}
