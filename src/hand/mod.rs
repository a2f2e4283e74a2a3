//! The two Shadow hands (E3M5, no forearm or wrist): MJCF models, forward kinematics,
//! point Jacobians, hand points and signed distance to the collision primitives.
//!
//! Conventions (see `docs/ARCHITECTURE.md`):
//! - Units: metres, radians. f64 everywhere.
//! - The root link is the palm (`rh_palm` / `lh_palm`), same frame as the Shadow palm
//!   link: z from the wrist toward the fingers, −y out of the palm (palmar side), the
//!   right hand's thumb toward +x. The left hand is the exact mirror image of the right
//!   hand through the palm's x = 0 plane (same joint angle ⇒ mirror-image configuration).
//! - A hand pose is 31 numbers ([`HandPose`]): wrist translation (3), 6D rotation (6, the
//!   first two columns of the palm's world rotation, Gram–Schmidt orthonormalised), 22
//!   joint angles in the order of [`JOINT_NAMES`].
//! - Signed distance: positive outside the hand, negative inside; gradients are the
//!   outward direction ∇d.
//!
//! Everything numeric (link offsets, joint axes and ranges, geoms) is read from the
//! compiled MuJoCo model by name ([`HandModel::load`]), so the optimiser and the
//! simulator use identical kinematics and collision geometry.

mod bimanual;
mod collide;
mod distance;
mod drive;
mod error;
mod kinematics;
mod mirror;
mod model;
mod points;
mod pose;
mod rotation;

pub use bimanual::{Active, Bimanual};
pub use collide::{
    field_depth, pair_distance, pieces_depth, ConvexPiece, FieldDepth, PairDistance, PlacedGeom,
};
pub use distance::HandDistance;
pub use drive::{dexgraspbench_drive, dexgraspbench_drives};
pub use error::HandError;
pub use kinematics::LinkFrames;
pub use mirror::mirror_mjcf;
pub use model::{Geom, GeomShape, HandModel, Joint, Link};
pub use points::{HandPoint, Keypoint, SELF_PENETRATION_RADIUS};
pub use pose::HandPose;
pub use rotation::{matrix_to_quat, matrix_to_rot6d, quat_to_matrix, rot6d_to_matrix};

use serde::{Deserialize, Serialize};

/// Number of finger joints of one hand.
pub const NUM_JOINTS: usize = 22;

/// Length of one hand's pose vector: translation (3) + rot6d (6) + joints (22).
pub const POSE_DIM: usize = 31;

/// Offset of the rot6d block in the pose vector.
pub const ROT6D_OFFSET: usize = 3;

/// Offset of the joint block in the pose vector.
pub const JOINT_OFFSET: usize = 9;

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left hand (`lh_` names, thumb toward −x of its palm frame).
    Left,
    /// The right hand (`rh_` names, thumb toward +x of its palm frame).
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// Name prefix of every MJCF element of this hand: `"lh_"` or `"rh_"`.
    pub fn prefix(self) -> &'static str {
        match self {
            Side::Left => "lh_",
            Side::Right => "rh_",
        }
    }

    /// `"left"` or `"right"`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The other hand.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The 22 finger joints, unprefixed, in the order of every joint vector of this crate
/// (pose vectors, ranges, actuators). The MJCF names are `prefix + name`
/// (e.g. `rh_FFJ4`); actuators are `prefix + "A_" + name` (e.g. `rh_A_FFJ4`).
/// FF/MF/RF/LF = first/middle/ring/little finger, TH = thumb; J4 (LF: J5, J4) are
/// abduction joints, J3..J1 flexion from knuckle to fingertip.
pub const JOINT_NAMES: [&str; NUM_JOINTS] = [
    "FFJ4", "FFJ3", "FFJ2", "FFJ1", //
    "MFJ4", "MFJ3", "MFJ2", "MFJ1", //
    "RFJ4", "RFJ3", "RFJ2", "RFJ1", //
    "LFJ5", "LFJ4", "LFJ3", "LFJ2", "LFJ1", //
    "THJ5", "THJ4", "THJ3", "THJ2", "THJ1",
];

/// The 23 links (MJCF bodies), unprefixed, in the order of [`LinkFrames`]: the palm
/// first, then every link after its parent.
pub const LINK_NAMES: [&str; 23] = [
    "palm", //
    "ffknuckle",
    "ffproximal",
    "ffmiddle",
    "ffdistal", //
    "mfknuckle",
    "mfproximal",
    "mfmiddle",
    "mfdistal", //
    "rfknuckle",
    "rfproximal",
    "rfmiddle",
    "rfdistal", //
    "lfmetacarpal",
    "lfknuckle",
    "lfproximal",
    "lfmiddle",
    "lfdistal", //
    "thbase",
    "thproximal",
    "thhub",
    "thmiddle",
    "thdistal",
];

/// Name of the free joint of the palm (the floating wrist), unprefixed.
pub const ROOT_JOINT: &str = "root";

/// Number of links of one hand.
pub const NUM_LINKS: usize = LINK_NAMES.len();

/// The open pose (radians, [`JOINT_NAMES`] order): fingers straight (J3 = J2 = J1 = 0),
/// first, ring and little fingers spread 0.15/0.15/0.25 rad away from the middle finger,
/// thumb lifted out of the palm plane (THJ4 = 0.6) and straight. The hand has no
/// self-contact in this pose (tested).
pub const OPEN_POSE: [f64; NUM_JOINTS] = [
    -0.15, 0.0, 0.0, 0.0, // FF: J4 < 0 spreads toward +x (away from MF)
    0.0, 0.0, 0.0, 0.0, // MF
    -0.15, 0.0, 0.0, 0.0, // RF: J4 < 0 spreads toward −x
    0.0, -0.25, 0.0, 0.0, 0.0, // LF
    0.0, 0.6, 0.0, 0.0, 0.0, // TH
];

/// The slightly flexed pose that grasp initialisation samples around (radians,
/// [`JOINT_NAMES`] order). It follows the mean used by DexGraspNet and BimanGrasp for
/// their truncated-normal joint initialisation: middle phalanges flexed 0.6 rad
/// (J2 = 0.6), proximal and distal joints straight, a small spread (0.1 rad first and
/// ring finger, 0.2 rad little finger, signed here so that they spread away from the
/// middle finger with this model's axes), thumb opposed (THJ4 = 1.2 rad, THJ2 = −0.2).
pub const FLEXED_POSE: [f64; NUM_JOINTS] = [
    -0.1, 0.0, 0.6, 0.0, // FF
    0.0, 0.0, 0.6, 0.0, // MF
    -0.1, 0.0, 0.6, 0.0, // RF
    0.0, -0.2, 0.0, 0.6, 0.0, // LF
    0.0, 1.2, 0.0, -0.2, 0.0, // TH
];

/// [`FLEXED_POSE`] as a value.
pub fn flexed_pose() -> [f64; NUM_JOINTS] {
    FLEXED_POSE
}

/// Index of a finger joint (unprefixed name, e.g. `"FFJ3"`) in [`JOINT_NAMES`].
pub fn joint_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|n| *n == name)
}

/// Index of a link (unprefixed name, e.g. `"ffdistal"`) in [`LINK_NAMES`].
pub fn link_index(name: &str) -> Option<usize> {
    LINK_NAMES.iter().position(|n| *n == name)
}

const RIGHT_MJCF: &str = include_str!("../../models/right_hand.xml");
const LEFT_MJCF: &str = include_str!("../../models/left_hand.xml");

/// The MJCF text of one hand (`models/right_hand.xml` / `models/left_hand.xml`, embedded
/// in the binary). A standalone model: root body `<prefix>palm` with the free joint
/// `<prefix>root`, 22 finger hinges, primitive collision geoms, 22 position actuators.
pub fn mjcf(side: Side) -> &'static str {
    match side {
        Side::Left => LEFT_MJCF,
        Side::Right => RIGHT_MJCF,
    }
}
