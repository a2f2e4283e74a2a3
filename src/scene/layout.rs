//! Where the hands' finger joints, actuators and dummy arms live in a compiled scene.
use mujoco_rs::prelude::*;

use super::SceneError;
use nalgebra::Vector3;

use crate::hand::{Side, JOINT_NAMES};

/// Where each hand's finger joints and actuators live in a compiled scene, by name.
pub struct JointLayout {
    /// Per hand, per joint in [`JOINT_NAMES`] order: qpos address.
    pub qpos: Vec<[usize; 22]>,
    /// Per hand, per joint: the actuator driving that joint, if any.
    pub actuator: Vec<[Option<usize>; 22]>,
    /// Per hand, per joint: the range angles are clamped to (the actuator's ctrlrange,
    /// which the hand files set to the joint range; unbounded without an actuator).
    pub range: Vec<[[f64; 2]; 22]>,
}

impl JointLayout {
    /// Resolves every finger joint and its actuator by name.
    pub fn new(model: &MjModel, sides: &[Side]) -> Result<Self, SceneError> {
        let adr = model.jnt_qposadr();
        let trnid = model.actuator_trnid();
        let ctrlrange = model.actuator_ctrlrange();
        let mut qpos = Vec::new();
        let mut actuator = Vec::new();
        let mut range = Vec::new();
        for side in sides {
            let mut q = [0usize; 22];
            let mut a = [None; 22];
            for (k, name) in JOINT_NAMES.iter().enumerate() {
                let full = format!("{}{}", side.prefix(), name);
                let id = model
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, &full)
                    .ok_or_else(|| SceneError::Mujoco {
                        what: "hand model".into(),
                        message: format!("no joint named {full}"),
                    })?;
                q[k] = adr[id] as usize;
                a[k] = (0..trnid.len()).find(|&u| {
                    model.actuator_trntype()[u] == MjtTrn::mjTRN_JOINT && trnid[u][0] as usize == id
                });
            }
            range.push(a.map(|u| u.map_or([f64::NEG_INFINITY, f64::INFINITY], |u| ctrlrange[u])));
            qpos.push(q);
            actuator.push(a);
        }
        Ok(JointLayout {
            qpos,
            actuator,
            range,
        })
    }

    /// Writes the hands' joint angles, clamped to [`JointLayout::range`], into `qpos` and,
    /// as position targets, into `ctrl` (the validator and saved keyframes alike).
    pub fn write(&self, joints: &[[f64; 22]], qpos: &mut [f64], ctrl: &mut [f64]) {
        self.write_positions(joints, qpos);
        self.write_targets(joints, ctrl);
    }

    /// Writes the clamped joint angles into `qpos` only.
    pub fn write_positions(&self, joints: &[[f64; 22]], qpos: &mut [f64]) {
        for (h, js) in joints.iter().enumerate() {
            for (k, q) in js.iter().enumerate() {
                let [lo, hi] = self.range[h][k];
                qpos[self.qpos[h][k]] = q.clamp(lo, hi);
            }
        }
    }

    /// Writes the clamped joint angles as position targets into `ctrl` only.
    pub fn write_targets(&self, joints: &[[f64; 22]], ctrl: &mut [f64]) {
        for (h, js) in joints.iter().enumerate() {
            for (k, q) in js.iter().enumerate() {
                if let Some(u) = self.actuator[h][k] {
                    let [lo, hi] = self.range[h][k];
                    ctrl[u] = q.clamp(lo, hi);
                }
            }
        }
    }
}

/// The qpos addresses and actuators of one hand's dummy arm ([`crate::dummy_arm`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    pub qpos: [usize; 6],
    pub actuator: [usize; 6],
}

impl Arm {
    /// Writes the joint values (and, as targets, the controls) that put the palm at rotation
    /// `r`, position `p` (world; the arm's base is at the origin).
    pub fn place(
        &self,
        r: &nalgebra::Matrix3<f64>,
        p: &Vector3<f64>,
        qpos: &mut [f64],
        ctrl: &mut [f64],
    ) {
        let q = crate::dummy_arm::joint_values(r, p);
        for k in 0..6 {
            qpos[self.qpos[k]] = q[k];
            ctrl[self.actuator[k]] = q[k];
        }
    }
}

/// The dummy arms of a scene, in the order of the sides given.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmLayout {
    pub arms: Vec<Arm>,
}

impl ArmLayout {
    /// Resolves the arm joints and actuators of `sides` by name.
    pub fn new(model: &MjModel, sides: &[Side]) -> Result<Self, SceneError> {
        let missing = |kind: &str, name: &str| SceneError::Mujoco {
            what: "dummy arm".into(),
            message: format!("no {kind} named {name}"),
        };
        let mut arms = Vec::with_capacity(sides.len());
        for side in sides {
            let mut arm = Arm {
                qpos: [0; 6],
                actuator: [0; 6],
            };
            for (k, joint) in crate::dummy_arm::ARM_JOINTS.iter().enumerate() {
                let j = crate::dummy_arm::joint_name(side.prefix(), joint);
                let id = model
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, &j)
                    .ok_or_else(|| missing("joint", &j))?;
                arm.qpos[k] = model.jnt_qposadr()[id] as usize;
                let a = crate::dummy_arm::actuator_name(side.prefix(), joint);
                arm.actuator[k] = model
                    .name_to_id(MjtObjBase::mjOBJ_ACTUATOR, &a)
                    .ok_or_else(|| missing("actuator", &a))?;
            }
            arms.push(arm);
        }
        Ok(ArmLayout { arms })
    }
}
