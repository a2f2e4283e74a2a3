//! What the annealer steps and what an evaluation returns: the grasp state (both hand
//! poses, the active contacts, E_sp's gains) and the energy's per-term breakdown.
use serde::{Deserialize, Serialize};

use super::{CONTACTS_PER_HAND, GRASP_DIM, STATE_DIM};
use crate::energy::terms::NUM_CONTACTS;
use crate::hand::{Bimanual, HandPose, POSE_DIM};

/// One bimanual grasp being optimised: both hand poses and, per hand, 4 indices into
/// that hand's [`HandModel::contact_candidates`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspState {
    /// The two hand poses.
    pub poses: Bimanual<HandPose>,
    /// Active contact candidates per hand.
    pub contacts: Bimanual<[usize; CONTACTS_PER_HAND]>,
    /// E_sp's controller log-gains s_i, one per active contact slot (left 0..4, right
    /// 4..8): gain k_i = base_gain · exp(s_i) (see [`crate::energy::SpringSettings`]).
    /// Start at 0; only E_sp reads them, so without it they stay 0.
    pub log_gains: [f64; NUM_CONTACTS],
}

impl GraspState {
    /// Both poses and contacts, log-gains 0.
    pub fn new(poses: Bimanual<HandPose>, contacts: Bimanual<[usize; CONTACTS_PER_HAND]>) -> Self {
        GraspState {
            poses,
            contacts,
            log_gains: [0.0; NUM_CONTACTS],
        }
    }

    /// The 62-vector `[left pose (31), right pose (31)]`.
    pub fn to_array(&self) -> [f64; GRASP_DIM] {
        let mut x = [0.0; GRASP_DIM];
        self.poses.left.write_to(&mut x[..POSE_DIM]);
        self.poses.right.write_to(&mut x[POSE_DIM..]);
        x
    }

    /// Replaces both poses from a 62-vector (contacts unchanged).
    pub fn set_from_array(&mut self, x: &[f64; GRASP_DIM]) {
        self.poses.left = HandPose::from_slice(&x[..POSE_DIM]).expect("31 numbers");
        self.poses.right = HandPose::from_slice(&x[POSE_DIM..]).expect("31 numbers");
    }

    /// The 70-vector the annealer steps: [`GraspState::to_array`], then the log-gains.
    pub fn to_state_array(&self) -> [f64; STATE_DIM] {
        let mut x = [0.0; STATE_DIM];
        x[..GRASP_DIM].copy_from_slice(&self.to_array());
        x[GRASP_DIM..].copy_from_slice(&self.log_gains);
        x
    }

    /// Replaces poses and log-gains from a 70-vector (contacts unchanged).
    pub fn set_from_state_array(&mut self, x: &[f64; STATE_DIM]) {
        self.set_from_array(x[..GRASP_DIM].try_into().expect("62 numbers"));
        self.log_gains.copy_from_slice(&x[GRASP_DIM..]);
    }
}

/// Every term's unweighted value and the weighted total (always returned); its name and
/// value lists are derived from the terms' declaration ([`crate::energy::Term`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyBreakdown {
    /// E_dis, metres (Σ |d| over the 8 contacts).
    pub dis: f64,
    /// E_fc (form of [`EnergyConfig::fc_form`]).
    pub fc: f64,
    /// E_vew (form of [`EnergyConfig::vew_form`]).
    pub vew: f64,
    /// E_pen, metres: object points inside either hand (plus hand points inside the
    /// object if [`EnergyConfig::hand_in_object`]).
    pub pen: f64,
    /// E_spen, metres: both hands' self-penetration.
    pub spen: f64,
    /// E_bimpen, metres: points of each hand inside the other, both ways.
    pub bimpen: f64,
    /// E_joint, radians: limit violation over 44 joints.
    pub joints: f64,
    /// E_sep, m².
    pub sep: f64,
    /// E_div.
    pub div: f64,
    /// E_gravity_support.
    pub gravity_support: f64,
    /// E_vertical_stability.
    pub vertical_stability: f64,
    /// E_uncer: Σ shape variance at the contacts (0 on exact shapes). Missing in older
    /// files: 0.
    #[serde(default)]
    pub uncer: f64,
    /// E_sp, SpringGrasp's spring-equilibrium energy (0 unless w_spring > 0). Missing in
    /// older files: 0.
    #[serde(default)]
    pub spring: f64,
    /// Σ w · E.
    pub total: f64,
}

/// Nanoseconds spent per stage, accumulated over evaluations while
/// [`EnergyScratch::profile`] is on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyProfile {
    /// Evaluations counted.
    pub evaluations: u64,
    /// Forward kinematics and geom placement of both hands.
    pub kinematics: f64,
    /// Object queries at the contacts, all contact terms, chaining them to the poses.
    pub contacts: f64,
    /// E_pen.
    pub pen: f64,
    /// E_spen.
    pub spen: f64,
    /// E_bimpen.
    pub bimpen: f64,
    /// E_joint.
    pub joints: f64,
    /// Object field queries of E_pen's primitive search (beyond the one at each geom's
    /// centre that every evaluation makes).
    pub pen_queries: u64,
    /// Geoms E_pen searched (within reach of the object).
    pub pen_geoms: u64,
    /// Of [`EnergyProfile::pen_geoms`], the boxes measured against the convex pieces.
    pub pen_boxes: u64,
}
