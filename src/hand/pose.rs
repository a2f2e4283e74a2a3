//! The 31-number pose of one hand.
use nalgebra::{Matrix3, Vector3};

use super::rotation::{matrix_to_rot6d, rot6d_to_matrix};
use super::{HandError, JOINT_OFFSET, NUM_JOINTS, POSE_DIM, ROT6D_OFFSET};

/// Pose of one hand: where its palm frame is in the world and its joint angles.
///
/// As a vector (see [`HandPose::to_vec`]): `[translation (3), rot6d (6), joints (22)]`,
/// 31 numbers, the layout used by gradients ([`super::LinkFrames`] Jacobians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandPose {
    /// World position of the palm frame origin, metres.
    pub translation: Vector3<f64>,
    /// Palm orientation as raw 6D rotation: the intended first two columns of the
    /// palm-to-world rotation matrix; need not be orthonormal (Gram–Schmidt is applied,
    /// see [`super::rot6d_to_matrix`]).
    pub rot6d: [f64; 6],
    /// Finger joint angles, radians, in [`super::JOINT_NAMES`] order.
    pub joints: [f64; NUM_JOINTS],
}

impl Default for HandPose {
    /// Palm at the world origin, identity rotation, all joints 0.
    fn default() -> Self {
        HandPose::from_rotation(Vector3::zeros(), &Matrix3::identity(), [0.0; NUM_JOINTS])
    }
}

impl HandPose {
    /// A pose from a palm translation, a palm-to-world rotation matrix (orthonormal) and
    /// joint angles.
    pub fn from_rotation(
        translation: Vector3<f64>,
        rotation: &Matrix3<f64>,
        joints: [f64; NUM_JOINTS],
    ) -> Self {
        HandPose {
            translation,
            rot6d: matrix_to_rot6d(rotation),
            joints,
        }
    }

    /// The palm-to-world rotation (Gram–Schmidt of [`HandPose::rot6d`]).
    pub fn rotation(&self) -> Matrix3<f64> {
        rot6d_to_matrix(&self.rot6d)
    }

    /// The 31-vector `[translation, rot6d, joints]`.
    pub fn to_array(&self) -> [f64; POSE_DIM] {
        let mut x = [0.0; POSE_DIM];
        self.write_to(&mut x);
        x
    }

    /// The 31-vector `[translation, rot6d, joints]` as a `Vec`.
    pub fn to_vec(&self) -> Vec<f64> {
        self.to_array().to_vec()
    }

    /// Writes the 31-vector into `out[..31]`. Panics if `out` is shorter than 31.
    pub fn write_to(&self, out: &mut [f64]) {
        out[0] = self.translation.x;
        out[1] = self.translation.y;
        out[2] = self.translation.z;
        out[ROT6D_OFFSET..JOINT_OFFSET].copy_from_slice(&self.rot6d);
        out[JOINT_OFFSET..POSE_DIM].copy_from_slice(&self.joints);
    }

    /// Reads a 31-vector `[translation, rot6d, joints]`; any other length is an error.
    pub fn from_slice(x: &[f64]) -> Result<Self, HandError> {
        if x.len() != POSE_DIM {
            return Err(HandError::PoseLength {
                expected: POSE_DIM,
                got: x.len(),
            });
        }
        let mut rot6d = [0.0; 6];
        rot6d.copy_from_slice(&x[ROT6D_OFFSET..JOINT_OFFSET]);
        let mut joints = [0.0; NUM_JOINTS];
        joints.copy_from_slice(&x[JOINT_OFFSET..POSE_DIM]);
        Ok(HandPose {
            translation: Vector3::new(x[0], x[1], x[2]),
            rot6d,
            joints,
        })
    }
}
