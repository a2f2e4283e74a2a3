//! The simulation of one grasp: penetration at the grasp pose, the grasp stages, the hold
//! tests, each from the same saved state. The validator and its workspace are here; the
//! stages ([`stages`]), the hold tests ([`holds`]) and the measurements ([`measure`]) are
//! apart.
//!
//! One compiled model per density serves every grasp of an object: the palms are mocap
//! bodies (held exactly at the wrist poses, the "hands fixed" of the Isaac validators) and
//! gravity is applied per test as a force m_b·g on every body (`xfrc_applied`), so nothing
//! in the shared model changes between simulations and each worker needs only its MjData.
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_data::MjtState;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{UnitQuaternion, Vector3};

use super::config::{LoadTest, Squeeze, ValidationConfig, LOST_WITHOUT_LIMITS};
use super::outcome::{
    ClosureMu, ConvexFcOutcome, DensityOutcome, FailurePattern, FcMissing, Gate, GraspOutcome,
    PenetrationDepths, TestOutcome,
};
use crate::energy::terms::convex_fc::{convex_force_closure, ConvexFcParams};
use crate::hand::{HandPose, Side, NUM_JOINTS};
use crate::scene::{Arm, JointLayout, SceneError};

mod build;
mod holds;
mod measure;
mod stages;

pub use build::{build_at_object_mass, drive_fingers};

/// The poses of one grasp's active hands (in the validator's side order).
#[derive(Debug, Clone)]
pub struct GraspPoses {
    pub index: usize,
    pub hands: Vec<HandPose>,
    /// The grasp's own (pregrasp, squeeze) finger angles per hand, in the same order, when
    /// its record has them ([`crate::optimize::closing`]); [`Squeeze::Designed`] closes on them.
    pub closing: Option<Vec<([f64; NUM_JOINTS], [f64; NUM_JOINTS])>>,
}

/// Errors setting up validation.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("no densities given (e.g. --rho 5000,2500,500)")]
    NoDensities,
    #[error("density {0} kg/m³ is not a positive number")]
    BadDensity(f64),
    #[error("invalid validation config: {0}")]
    Config(String),
    #[error("grasp {index}: {message}")]
    BadGrasp { index: usize, message: String },
}

/// How the validator holds one wrist.
#[derive(Debug, Clone, PartialEq)]
enum Wrist {
    /// The palm is this mocap body.
    Mocap(usize),
    /// The palm rides its dummy arm, whose joints and targets put it there.
    Arm(Arm),
}

/// Which part of the scene a geom belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Owner {
    World,
    Object,
    Hand(usize),
}

struct DensityModel {
    density: f64,
    model: MjModel,
    /// `model`'s body masses (gravity is applied as m_b·g per body).
    body_mass: Vec<f64>,
}

/// A prepared validator for one object and one set of hands.
pub struct Validator {
    config: ValidationConfig,
    sides: Vec<Side>,
    models: Vec<DensityModel>,
    layout: JointLayout,
    object_body: usize,
    /// How each hand's wrist is put at its pose, in `sides` order.
    wrists: Vec<Wrist>,
    object_qpos: usize,
    object_dof: usize,
    owner: Vec<Owner>,
    hand_geoms: Vec<Vec<usize>>,
    /// The object's collision geoms (its convex pieces).
    object_geoms: Vec<usize>,
    /// Per hand, per joint in `JOINT_NAMES` order: the dof address (for Jacobian columns).
    dofs: Vec<[usize; NUM_JOINTS]>,
    tests: Vec<LoadTest>,
    gravity: f64,
}

/// One hand link taking part in the contact-normal squeeze: its closest point to the
/// object at the grasp pose and the object's outward normal there.
#[derive(Debug, Clone, PartialEq)]
pub struct SqueezeContact {
    /// Index of the hand in the validator's side order.
    pub hand: usize,
    /// The link's body name in the scene (`rh_ffdistal`, ...).
    pub body: String,
    /// The closest point on the link, world frame, m.
    pub point: [f64; 3],
    /// The same point in the link's body frame.
    pub local: [f64; 3],
    /// The object's outward unit normal at the point.
    pub normal: [f64; 3],
    /// Signed distance to the object, m (negative: penetrating).
    pub distance: f64,
}

/// One worker's simulation state: an MjData per density, the buffer of the saved
/// post-squeeze state and the force-closure metric's buffers.
pub struct Workspace<'v> {
    data: Vec<MjData<&'v MjModel>>,
    saved: Vec<f64>,
    fc: FcScratch,
    /// The hold tests' object motion of the last grasp, when recording
    /// ([`Validator::recording_workspace`]).
    motion: Option<Vec<MotionSample>>,
}

/// The object's motion at one moment of a hold test (recorded every [`CHECK_EVERY`] steps
/// and at the end, by `pipeline validate --motion`): what the pass criteria see, over time.
/// A test that diverged has no sample at its end (its state is not finite there).
#[derive(Debug, Clone, PartialEq)]
pub struct MotionSample {
    pub grasp: usize,
    pub density: f64,
    pub test: &'static str,
    /// Time into the hold, s.
    pub seconds: f64,
    /// Displacement (m) and rotation (degrees) from the planned pose.
    pub displacement: f64,
    pub rotation_deg: f64,
    /// Speed (m/s) and angular speed (degrees/s), from the free joint's `qvel`.
    pub speed: f64,
    pub angular_speed_deg: f64,
    /// Hand–object contacts.
    pub contacts: usize,
}

/// The force-closure metric's buffers, reused across grasps, and its time spent.
#[derive(Default)]
struct FcScratch {
    /// (hand geom, contact distance, contact index) of every hand–object contact.
    pick: Vec<(usize, f64, usize)>,
    p: Vec<Vector3<f64>>,
    n: Vec<Vector3<f64>>,
    solves: usize,
    seconds: f64,
}

/// What [`Validator::replay_bare`] measured.
#[derive(Debug, Clone, Copy)]
pub struct BareReplay {
    /// `mj_step` calls.
    pub steps: usize,
    /// Wall seconds inside them.
    pub seconds: f64,
    /// Every hold test ended with the object where the validator's did, bit for bit.
    pub same: bool,
    /// MuJoCo contacts summed over the steps (`ncon` after each).
    pub contacts: usize,
}

impl Workspace<'_> {
    /// MuJoCo's own timers (`mjData.timer` durations, in the unit of the installed
    /// `mjcb_time`; all 0 without one), summed over this workspace's densities.
    pub fn mujoco_timers(&self) -> [f64; 15] {
        let mut t = [0.0; 15];
        for d in &self.data {
            for (acc, stat) in t.iter_mut().zip(d.timer().iter()) {
                *acc += stat.duration;
            }
        }
        t
    }

    /// Conic solves of the force-closure metric done with this workspace and their
    /// wall-clock seconds (contact collection included): for `pipeline bench validate`;
    /// never part of an outcome.
    pub fn convex_fc_timing(&self) -> (usize, f64) {
        (self.fc.solves, self.fc.seconds)
    }

    /// The motion recorded for the last grasp validated, taken (empty unless recording).
    pub fn take_motion(&mut self) -> Vec<MotionSample> {
        self.motion.as_mut().map(std::mem::take).unwrap_or_default()
    }
}

/// Metric values below this many F_min are the conic solver's noise (its tolerances are
/// 1e-10), stored as exactly 0 so that grasps in force closure tie in the tables.
const FC_ZERO: f64 = 1e-6;

/// Bisection steps of [`ClosureMu`]: μ to 1/256 of the cones' (0.012 at μ = 3).
const CLOSURE_MU_BISECTIONS: usize = 8;

const STATE: u32 = MjtState::mjSTATE_INTEGRATION as u32;

impl Validator {
    /// The hands, in the order grasp poses are given.
    pub fn sides(&self) -> &[Side] {
        &self.sides
    }

    /// The densities, in the order of each grasp's outcomes.
    pub fn densities(&self) -> Vec<f64> {
        self.models.iter().map(|m| m.density).collect()
    }

    /// The object's mass at each density, kg.
    pub fn masses(&self) -> Vec<f64> {
        self.models
            .iter()
            .map(|m| m.body_mass[self.object_body])
            .collect()
    }

    /// The config in use.
    pub fn config(&self) -> &ValidationConfig {
        &self.config
    }

    /// The hold tests of the protocol.
    pub fn tests(&self) -> &[LoadTest] {
        &self.tests
    }

    /// Simulation state for one worker.
    pub fn workspace(&self) -> Workspace<'_> {
        let state_size = self.models[0].model.state_size(STATE);
        Workspace {
            data: self.models.iter().map(|m| MjData::new(&m.model)).collect(),
            saved: vec![0.0; state_size],
            fc: FcScratch::default(),
            motion: None,
        }
    }

    /// A workspace that also records every hold test's object motion (see
    /// [`MotionSample`]; [`Workspace::take_motion`] after each grasp). Outcomes are the
    /// same: recording only reads the state.
    pub fn recording_workspace(&self) -> Workspace<'_> {
        Workspace {
            motion: Some(Vec::new()),
            ..self.workspace()
        }
    }

    /// Validates one grasp at every density. Never panics on bad physics: a divergence is a
    /// failure with a reason.
    pub fn validate(
        &self,
        grasp: &GraspPoses,
        ws: &mut Workspace,
    ) -> Result<GraspOutcome, ValidateError> {
        self.check_grasp(grasp)?;
        if let Some(m) = ws.motion.as_mut() {
            m.clear();
        }
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        let penetration = self.penetration(grasp, &joints, &mut ws.data[0]);
        let gate = match self.config.penetration.gate_at {
            super::GatePose::Grasp => self.gate(&penetration),
            super::GatePose::Pregrasp => {
                let at_pregrasp = self.penetration(
                    grasp,
                    &self.pregrasp_joints(grasp, &joints),
                    &mut ws.data[0],
                );
                self.gate(&at_pregrasp)
            }
        };
        let gated = gate.is_some();
        // The squeeze targets, from the grasp pose (the same at every density).
        let squeeze = if gated {
            Vec::new()
        } else {
            self.squeeze_targets(grasp, &joints, &mut ws.data[0])
        };
        let mut densities = Vec::with_capacity(self.models.len());
        for (k, dm) in self.models.iter().enumerate() {
            let outcome = if let Some(gate) = gate {
                DensityOutcome {
                    density: dm.density,
                    mass: dm.body_mass[self.object_body],
                    success: false,
                    failure: Some(gate.pattern()),
                    stage_displacement: 0.0,
                    stage_contacts: penetration.contacts,
                    tests: Vec::new(),
                    convex_fc: self
                        .config
                        .convex_fc
                        .enabled
                        .then(|| ConvexFcOutcome::missing(FcMissing::Gated)),
                }
            } else if let (Some(_), Some(first)) = (self.config.object_mass, densities.first()) {
                // A fixed mass makes every density's model the same: simulated once.
                DensityOutcome {
                    density: dm.density,
                    ..Clone::clone(first)
                }
            } else {
                self.simulate(
                    grasp,
                    &joints,
                    &squeeze,
                    dm,
                    &penetration,
                    &mut ws.data[k],
                    &mut ws.saved,
                    &mut ws.fc,
                    ws.motion.as_mut(),
                )
            };
            densities.push(outcome);
        }
        Ok(GraspOutcome {
            index: grasp.index,
            penetration,
            gated,
            gate,
            densities,
        })
    }

    /// A grasp this validator can simulate: one pose per hand, all finite.
    fn check_grasp(&self, grasp: &GraspPoses) -> Result<(), ValidateError> {
        if grasp.hands.len() != self.sides.len() {
            return Err(ValidateError::BadGrasp {
                index: grasp.index,
                message: format!(
                    "{} hand poses for a validator of {} hands",
                    grasp.hands.len(),
                    self.sides.len()
                ),
            });
        }
        let finite = grasp.hands.iter().all(|h| {
            h.translation
                .iter()
                .chain(h.rot6d.iter())
                .chain(h.joints.iter())
                .all(|v| v.is_finite())
        });
        if !finite {
            return Err(ValidateError::BadGrasp {
                index: grasp.index,
                message: "a hand pose holds NaN or infinity".into(),
            });
        }
        Ok(())
    }
}

/// Steps between the hold tests' checks of the object (and motion samples).
const CHECK_EVERY: usize = 10;

fn body_id(model: &MjModel, name: &str) -> Result<usize, ValidateError> {
    model
        .name_to_id(MjtObjBase::mjOBJ_BODY, name)
        .ok_or_else(|| missing("body", name))
}

fn missing(kind: &str, name: &str) -> ValidateError {
    ValidateError::Scene(SceneError::Mujoco {
        what: "validation scene".into(),
        message: format!("no {kind} named {name}"),
    })
}

/// The validator's hands and the active-hand poses of every record. All records of one
/// file must use the same hands (one optimiser variant).
pub fn poses_from_records(
    records: &[crate::run::record::GraspRecord],
) -> Result<(Vec<Side>, Vec<GraspPoses>), ValidateError> {
    let active = records.first().map(|r| r.hands).unwrap_or_default();
    let sides = active.sides();
    let mut out = Vec::with_capacity(records.len());
    for r in records {
        if r.hands != active {
            return Err(ValidateError::BadGrasp {
                index: r.index,
                message: format!("uses hands {:?} but the first grasp uses {active:?}; validate one variant per file", r.hands),
            });
        }
        let mut hands = Vec::with_capacity(sides.len());
        for side in &sides {
            let x = if *side == Side::Left {
                &r.left
            } else {
                &r.right
            };
            let pose = HandPose::from_slice(x).map_err(|e| ValidateError::BadGrasp {
                index: r.index,
                message: format!("{} hand: {e}", side.name()),
            })?;
            hands.push(pose);
        }
        let closing = r.closing.map(|c| {
            sides
                .iter()
                .map(|&side| (c.pregrasp[side], c.squeeze[side]))
                .collect()
        });
        out.push(GraspPoses {
            index: r.index,
            hands,
            closing,
        });
    }
    Ok((sides, out))
}
