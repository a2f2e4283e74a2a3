//! Forward kinematics and point Jacobians of one hand.
//!
//! Pose vector layout (31): `[t (3), r (6 raw rot6d), q (22 joints)]`. A point `p` fixed
//! on link `l` moves as `p = t + R(r) · p_palm(q)`; its derivative is
//! - `∂p/∂t = I`,
//! - `∂p/∂r` through the Gram–Schmidt map (see [`super::rot6d_to_matrix`]),
//! - `∂p/∂q_j = a_j × (p − o_j)` for the joints on the chain of `l` (world axis `a_j`,
//!   world anchor `o_j`), zero for the others.
//!
//! A direction `n` fixed on a link (a normal) moves as `n = R · n_palm(q)`, with
//! `∂n/∂t = 0` and `∂n/∂q_j = a_j × n`.
use nalgebra::{Matrix3, SMatrix, Vector3};
use rayon::prelude::*;

use super::distance::GeomFrames;
use super::rotation::GramSchmidt;
use super::{HandModel, HandPose, JOINT_OFFSET, NUM_JOINTS, POSE_DIM, ROT6D_OFFSET};

/// World frames of every link of one hand for one pose, plus what Jacobians need (world
/// joint axes and anchors, the Gram–Schmidt intermediates) and, after
/// [`HandModel::place_geoms`], the world placement of the collision geoms.
///
/// Allocate once per hand with [`LinkFrames::new`]; [`HandModel::forward`] then refills
/// it without allocating.
#[derive(Clone, Debug)]
pub struct LinkFrames {
    pub(crate) rot: Vec<Matrix3<f64>>,
    pub(crate) pos: Vec<Vector3<f64>>,
    pub(crate) axis: [Vector3<f64>; NUM_JOINTS],
    pub(crate) anchor: [Vector3<f64>; NUM_JOINTS],
    pub(crate) gs: GramSchmidt,
    pub(crate) geoms: GeomFrames,
}

impl LinkFrames {
    /// Storage for `hand` (identity frames until [`HandModel::forward`] is called).
    pub fn new(hand: &HandModel) -> Self {
        let n = hand.links.len();
        LinkFrames {
            rot: vec![Matrix3::identity(); n],
            pos: vec![Vector3::zeros(); n],
            axis: [Vector3::zeros(); NUM_JOINTS],
            anchor: [Vector3::zeros(); NUM_JOINTS],
            gs: GramSchmidt::new(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            geoms: GeomFrames::new(hand),
        }
    }

    /// Number of links.
    pub fn len(&self) -> usize {
        self.rot.len()
    }

    /// Always false (a hand has links).
    pub fn is_empty(&self) -> bool {
        self.rot.is_empty()
    }

    /// Link-to-world rotation of `link`.
    pub fn rotation(&self, link: usize) -> &Matrix3<f64> {
        &self.rot[link]
    }

    /// World position of the origin of `link`, metres.
    pub fn translation(&self, link: usize) -> &Vector3<f64> {
        &self.pos[link]
    }

    /// World unit axis of finger joint `j` ([`super::JOINT_NAMES`] order).
    pub fn joint_axis(&self, j: usize) -> &Vector3<f64> {
        &self.axis[j]
    }

    /// World anchor point of finger joint `j`, metres.
    pub fn joint_anchor(&self, j: usize) -> &Vector3<f64> {
        &self.anchor[j]
    }

    /// World position of a point given in the frame of `link`.
    pub fn point(&self, link: usize, local: &Vector3<f64>) -> Vector3<f64> {
        self.rot[link] * local + self.pos[link]
    }

    /// World direction of a vector given in the frame of `link`.
    pub fn direction(&self, link: usize, local: &Vector3<f64>) -> Vector3<f64> {
        self.rot[link] * local
    }
}

/// `m · Rot(e_k, θ)` for a coordinate axis `e_k`, given `s = sin θ`, `c = cos θ`.
#[inline]
fn rotate_columns(m: &Matrix3<f64>, k: usize, s: f64, c: f64) -> Matrix3<f64> {
    // Rot(e_k, θ) maps e_a → c e_a + s e_b and e_b → −s e_a + c e_b, with (k, a, b) cyclic.
    // Constant column indices let the compiler keep everything in registers.
    match k {
        0 => rotate_pair::<1, 2>(m, s, c),
        1 => rotate_pair::<2, 0>(m, s, c),
        _ => rotate_pair::<0, 1>(m, s, c),
    }
}

#[inline(always)]
fn rotate_pair<const A: usize, const B: usize>(m: &Matrix3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let cols = &m.data.0; // column-major [[f64; 3]; 3]
    let mut out = *cols;
    for row in 0..3 {
        let (xa, xb) = (cols[A][row], cols[B][row]);
        out[A][row] = xa * c + xb * s;
        out[B][row] = xb * c - xa * s;
    }
    Matrix3::from_data(nalgebra::ArrayStorage(out))
}

impl HandModel {
    /// Forward kinematics: fills `frames` with the world frame of every link for `pose`
    /// (same numbers as MuJoCo's `mj_kinematics` with qpos = [t, quat(R), joints]).
    /// No allocation. Geom placements are *not* updated; call
    /// [`HandModel::place_geoms`] before distance queries.
    pub fn forward(&self, pose: &HandPose, frames: &mut LinkFrames) {
        let gs = GramSchmidt::new(&pose.rot6d);
        frames.gs = gs;
        frames.rot[0] = Matrix3::from_columns(&[gs.b1, gs.b2, gs.b3]);
        frames.pos[0] = pose.translation;
        frames.geoms.valid = false;
        for (i, link) in self.links.iter().enumerate().skip(1) {
            // Invariant from load: every non-root link has a parent and a joint.
            let (Some(p), Some(j)) = (link.parent, link.joint) else {
                continue;
            };
            let joint = &self.joints[j];
            let (s, c) = (pose.joints[j] - joint.qpos0).sin_cos();
            let rp = frames.rot[p];
            let anchor = frames.pos[p] + rp * link.anchor_in_parent;
            let (r, axis) = match link.fast_axis {
                // R = R_parent · Rot(±e_k, θ): only two columns change.
                Some((k, sign)) => {
                    let r = rotate_columns(&rp, k, sign * s, c);
                    let col = r.data.0[k];
                    let axis = Vector3::new(col[0], col[1], col[2]) * sign;
                    (r, axis)
                }
                None => {
                    let r = rp * (link.k2 + link.k0 * c + link.k1 * s);
                    (r, r * joint.axis)
                }
            };
            frames.axis[j] = axis;
            frames.anchor[j] = anchor;
            frames.pos[i] = if link.anchor_at_origin {
                anchor
            } else {
                anchor - r * joint.anchor
            };
            frames.rot[i] = r;
        }
    }

    /// [`HandModel::forward`] followed by [`HandModel::place_geoms`].
    pub fn forward_with_geoms(&self, pose: &HandPose, frames: &mut LinkFrames) {
        self.forward(pose, frames);
        self.place_geoms(frames);
    }

    /// Forward kinematics of many poses in parallel (rayon): `frames[i]` ← `poses[i]`.
    /// Panics if the lengths differ.
    pub fn forward_batch(&self, poses: &[HandPose], frames: &mut [LinkFrames]) {
        assert_eq!(
            poses.len(),
            frames.len(),
            "forward_batch: one LinkFrames per pose"
        );
        poses
            .par_iter()
            .zip(frames.par_iter_mut())
            .for_each(|(pose, f)| self.forward(pose, f));
    }

    /// Adds `∂E/∂x` to `grad` (31, pose-vector layout) for a point fixed on `link` that
    /// is now at `world_point`, given `de_dp = ∂E/∂p` (world, 3). This is `Jᵀ · de_dp`
    /// with `J` the 3×31 point Jacobian, computed without forming `J`.
    pub fn accumulate_point_gradient(
        &self,
        frames: &LinkFrames,
        link: usize,
        world_point: &Vector3<f64>,
        de_dp: &Vector3<f64>,
        grad: &mut [f64; POSE_DIM],
    ) {
        grad[0] += de_dp.x;
        grad[1] += de_dp.y;
        grad[2] += de_dp.z;
        let rel = world_point - frames.pos[0];
        let local = frames.rot[0].transpose() * rel;
        self.accumulate_rotation(frames, &local, de_dp, grad);
        for &j in &self.links[link].chain {
            let lever = world_point - frames.anchor[j];
            grad[JOINT_OFFSET + j] += frames.axis[j].dot(&lever.cross(de_dp));
        }
    }

    /// Adds `∂E/∂x` to `grad` (31) for a direction fixed on `link` that is now
    /// `world_dir`, given `de_dn = ∂E/∂n` (world, 3). Directions do not translate;
    /// `∂n/∂q_j = a_j × n`.
    pub fn accumulate_direction_gradient(
        &self,
        frames: &LinkFrames,
        link: usize,
        world_dir: &Vector3<f64>,
        de_dn: &Vector3<f64>,
        grad: &mut [f64; POSE_DIM],
    ) {
        let local = frames.rot[0].transpose() * world_dir;
        self.accumulate_rotation(frames, &local, de_dn, grad);
        for &j in &self.links[link].chain {
            grad[JOINT_OFFSET + j] += frames.axis[j].dot(&world_dir.cross(de_dn));
        }
    }

    /// Rot6d part: `v = R · local`, so `∂E/∂b_k = g · local_k`.
    fn accumulate_rotation(
        &self,
        frames: &LinkFrames,
        local: &Vector3<f64>,
        g: &Vector3<f64>,
        grad: &mut [f64; POSE_DIM],
    ) {
        let d = frames.gs.vjp(g * local.x, g * local.y, g * local.z);
        for k in 0..6 {
            grad[ROT6D_OFFSET + k] += d[k];
        }
    }

    /// The 3×31 Jacobian of the world position of a point fixed on `link` (given in the
    /// link frame) with respect to the pose vector, at the pose of `frames`.
    pub fn point_jacobian(
        &self,
        frames: &LinkFrames,
        link: usize,
        local_point: &Vector3<f64>,
    ) -> SMatrix<f64, 3, POSE_DIM> {
        let p = frames.point(link, local_point);
        jacobian_rows(|row, g| self.accumulate_point_gradient(frames, link, &p, &row, g))
    }

    /// The 3×31 Jacobian of a direction fixed on `link` (given in the link frame).
    pub fn direction_jacobian(
        &self,
        frames: &LinkFrames,
        link: usize,
        local_dir: &Vector3<f64>,
    ) -> SMatrix<f64, 3, POSE_DIM> {
        let n = frames.direction(link, local_dir);
        jacobian_rows(|row, g| self.accumulate_direction_gradient(frames, link, &n, &row, g))
    }
}

/// Builds a 3×31 Jacobian row by row from a gradient accumulator: row i is the gradient
/// of the i-th world coordinate (accumulated with the unit vector e_i as dE/dx).
fn jacobian_rows(
    mut accumulate: impl FnMut(Vector3<f64>, &mut [f64; POSE_DIM]),
) -> SMatrix<f64, 3, POSE_DIM> {
    let mut jac = SMatrix::<f64, 3, POSE_DIM>::zeros();
    for row in 0..3 {
        let mut g = [0.0; POSE_DIM];
        accumulate(Vector3::ith(row, 1.0), &mut g);
        for (col, v) in g.iter().enumerate() {
            jac[(row, col)] = *v;
        }
    }
    jac
}
