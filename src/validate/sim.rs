//! The simulation of one grasp: penetration at the grasp pose, the grasp stages, the hold
//! tests, each from the same saved state.
//!
//! One compiled model per density serves every grasp of an object: the palms are mocap
//! bodies (held exactly at the wrist poses, the "hands fixed" of the Isaac validators) and
//! gravity is applied per test as a force m_b·g on every body (`xfrc_applied`), so nothing
//! in the shared model changes between simulations and each worker needs only its MjData.
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_data::{MjtState, MjtWarning};
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{UnitQuaternion, Vector3};

use super::config::{LoadTest, Squeeze, ValidationConfig, LOST_WITHOUT_LIMITS};
use super::outcome::{ClosureMu, ConvexFcOutcome, DensityOutcome, FailurePattern, FcMissing, Gate, GraspOutcome, PenetrationDepths, TestOutcome};
use crate::energy::terms::convex_fc::{convex_force_closure, ConvexFcParams};
use crate::hand::{HandPose, Side, NUM_JOINTS};
use crate::object::Mesh;
use crate::scene::{JointLayout, PhysicsOptions, Scene, SceneError, SceneObject, OBJECT_BODY, OBJECT_JOINT};

/// The poses of one grasp's active hands (in the validator's side order).
#[derive(Debug, Clone)]
pub struct GraspPoses {
    pub index: usize,
    pub hands: Vec<HandPose>,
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
    /// Mocap index of each hand's palm, in `sides` order.
    mocap: Vec<usize>,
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
    /// Compiles one scene per density with the object's convex `pieces` and the hands of
    /// `sides`; checks the config.
    pub fn new(object_name: &str, pieces: &[Mesh], sides: &[Side], densities: &[f64], config: &ValidationConfig) -> Result<Self, ValidateError> {
        config.check().map_err(ValidateError::Config)?;
        if densities.is_empty() {
            return Err(ValidateError::NoDensities);
        }
        if let Some(&bad) = densities.iter().find(|r| !(**r > 0.0 && r.is_finite())) {
            return Err(ValidateError::BadDensity(bad));
        }
        // Gravity is applied per test; the compiled model has none.
        let physics = PhysicsOptions { gravity: [0.0; 3], ..config.physics.clone() };
        let mut models = Vec::with_capacity(densities.len());
        for &density in densities {
            let so = SceneObject { name: object_name, pieces, density, position: [0.0; 3] };
            let mut scene = Scene::build_mocap(sides, Some(&so), &physics)?;
            scene.scale_actuators(config.finger_kp_scale, config.finger_force_scale)?;
            if let Some(f) = &config.fingers {
                scene.set_finger_drive(f.kp, f.force_limit, f.armature, f.damping)?;
            }
            let model = scene.model;
            let body_mass = model.body_mass().to_vec();
            models.push(DensityModel { density, model, body_mass });
        }
        let model = &models[0].model;
        let layout = JointLayout::new(model, sides)?;
        let object_body = body_id(model, OBJECT_BODY)?;
        let joint = model.name_to_id(MjtObjBase::mjOBJ_JOINT, OBJECT_JOINT).ok_or_else(|| missing("joint", OBJECT_JOINT))?;
        let object_qpos = model.jnt_qposadr()[joint] as usize;
        let object_dof = model.jnt_dofadr()[joint] as usize;
        let palms: Vec<usize> =
            sides.iter().map(|s| body_id(model, &format!("{}palm", s.prefix()))).collect::<Result<_, _>>()?;
        let mocap: Vec<usize> = palms.iter().map(|&p| model.body_mocapid()[p] as usize).collect();
        let rootid = model.body_rootid();
        let owner: Vec<Owner> = model
            .geom_bodyid()
            .iter()
            .map(|&b| {
                let root = rootid[b as usize] as usize;
                if root == object_body {
                    Owner::Object
                } else if let Some(h) = palms.iter().position(|&p| p == root) {
                    Owner::Hand(h)
                } else {
                    Owner::World
                }
            })
            .collect();
        let hand_geoms = (0..sides.len()).map(|h| (0..owner.len()).filter(|&g| owner[g] == Owner::Hand(h)).collect()).collect();
        let object_geoms = (0..owner.len()).filter(|&g| owner[g] == Owner::Object).collect();
        let mut dofs = Vec::with_capacity(sides.len());
        for side in sides {
            let mut d = [0usize; NUM_JOINTS];
            for (k, name) in crate::hand::JOINT_NAMES.iter().enumerate() {
                let full = format!("{}{}", side.prefix(), name);
                let id = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &full).ok_or_else(|| missing("joint", &full))?;
                d[k] = model.jnt_dofadr()[id] as usize;
            }
            dofs.push(d);
        }
        let g = config.physics.gravity;
        let gravity = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        Ok(Validator {
            config: config.clone(),
            sides: sides.to_vec(),
            tests: config.protocol.tests(),
            models,
            layout,
            object_body,
            mocap,
            object_qpos,
            object_dof,
            owner,
            hand_geoms,
            object_geoms,
            dofs,
            gravity,
        })
    }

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
        self.models.iter().map(|m| m.body_mass[self.object_body]).collect()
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
        Workspace { data: self.models.iter().map(|m| MjData::new(&m.model)).collect(), saved: vec![0.0; state_size], fc: FcScratch::default(), motion: None }
    }

    /// A workspace that also records every hold test's object motion (see
    /// [`MotionSample`]; [`Workspace::take_motion`] after each grasp). Outcomes are the
    /// same: recording only reads the state.
    pub fn recording_workspace(&self) -> Workspace<'_> {
        Workspace { motion: Some(Vec::new()), ..self.workspace() }
    }

    /// Validates one grasp at every density. Never panics on bad physics: a divergence is a
    /// failure with a reason.
    pub fn validate(&self, grasp: &GraspPoses, ws: &mut Workspace) -> Result<GraspOutcome, ValidateError> {
        self.check_grasp(grasp)?;
        if let Some(m) = ws.motion.as_mut() {
            m.clear();
        }
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        let penetration = self.penetration(grasp, &joints, &mut ws.data[0]);
        let gate = self.gate(&penetration);
        let gated = gate.is_some();
        // The squeeze targets, from the grasp pose (the same at every density).
        let squeeze = if gated { Vec::new() } else { self.squeeze_targets(grasp, &joints, &mut ws.data[0]) };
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
                    convex_fc: self.config.convex_fc.enabled.then(|| ConvexFcOutcome::missing(FcMissing::Gated)),
                }
            } else {
                self.simulate(grasp, &joints, &squeeze, dm, &penetration, &mut ws.data[k], &mut ws.saved, &mut ws.fc, ws.motion.as_mut())
            };
            densities.push(outcome);
        }
        Ok(GraspOutcome { index: grasp.index, penetration, gated, gate, densities })
    }

    /// The squeeze targets of the config's [`Squeeze`] mode.
    fn squeeze_targets(&self, grasp: &GraspPoses, joints: &[[f64; NUM_JOINTS]], data: &mut MjData<&MjModel>) -> Vec<[f64; NUM_JOINTS]> {
        match self.config.stages.squeeze {
            Squeeze::Scale => joints.iter().map(|js| js.map(|q| q * self.config.stages.squeeze_scale)).collect(),
            Squeeze::ContactNormal => self.contact_normal_targets(grasp, data).0,
        }
    }

    /// The first penetration gate the grasp pose fails, in the order hand–object,
    /// inter-hand, self.
    fn gate(&self, p: &PenetrationDepths) -> Option<Gate> {
        let cfg = &self.config.penetration;
        if p.hand_object > cfg.gate {
            Some(Gate::HandObject)
        } else if cfg.inter_hand_gate.is_some_and(|t| p.inter_hand > t) {
            Some(Gate::InterHand)
        } else if cfg.self_gate.is_some_and(|t| p.self_collision > t) {
            Some(Gate::SelfCollision)
        } else {
            None
        }
    }

    /// DexGraspNet's contact-normal squeeze: at the grasp pose, every hand link (body)
    /// whose closest point to the object is within `stages.contact_reach` (or inside it)
    /// gets a target `stages.contact_push` inside the object along the outward normal at
    /// that point; then the finger joints take one gradient step on
    /// L = Σ‖p_i(q) − target_i‖², per hand: Δq = −α ∇L with ∇L = 2·push·Σ J_iᵀ n_i (J_i the
    /// point's translational Jacobian over that hand's finger joints). DexGraspNet uses a
    /// fixed step (500) tuned to its hand model and units, meant to push the contacts about
    /// 1 mm in; here α is set so that, to first order, the links that can move (not the
    /// palm) go in by `contact_push` on average, whatever the hand's lever arms. Targets
    /// are clamped to the joint ranges. Returns the targets per hand and the links used.
    ///
    /// Closest points from `mj_geomDistance` between each collision geom of the link and
    /// each convex piece of the object: fromto runs from the object's point to the link's,
    /// and (to − from)/distance is the object's outward normal for a separated and a
    /// penetrating pair alike.
    fn contact_normal_targets(&self, grasp: &GraspPoses, data: &mut MjData<&MjModel>) -> (Vec<[f64; NUM_JOINTS]>, Vec<SqueezeContact>) {
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        self.place(grasp, &joints, data);
        let reach = self.config.stages.contact_reach;
        let push = self.config.stages.contact_push;
        // Every density's model has the same bodies and geoms.
        let model = &self.models[0].model;
        let body_of = model.geom_bodyid().to_vec();
        let (contype, conaff) = (model.geom_contype().to_vec(), model.geom_conaffinity().to_vec());
        let nv = model.ffi().nv as usize;
        let mut contacts = Vec::new();
        let mut targets = Vec::with_capacity(self.sides.len());
        for (h, geoms) in self.hand_geoms.iter().enumerate() {
            // Per body: the closest (distance, point on the link, normal) over its geoms.
            let mut best: Vec<(usize, f64, [f64; 3], [f64; 3])> = Vec::new();
            for &g in geoms {
                if contype[g] == 0 && conaff[g] == 0 {
                    continue;
                }
                for &o in &self.object_geoms {
                    let mut ft = [0.0; 6];
                    let d = data.geom_distance(o, g, reach, Some(&mut ft));
                    if d > reach || d.abs() < 1e-12 {
                        continue;
                    }
                    let n = Vector3::new(ft[3] - ft[0], ft[4] - ft[1], ft[5] - ft[2]) / d;
                    if !(n.norm() > 0.5) {
                        continue;
                    }
                    let n = n.normalize();
                    let b = body_of[g] as usize;
                    let entry = (b, d, [ft[3], ft[4], ft[5]], [n.x, n.y, n.z]);
                    match best.iter_mut().find(|e| e.0 == b) {
                        Some(e) if d < e.1 => *e = entry,
                        Some(_) => {}
                        None => best.push(entry),
                    }
                }
            }
            best.sort_by_key(|e| e.0);
            // ∇L/2push = Σ J_iᵀ n_i over this hand's finger joints; the line search needs J_i.
            let dofs = &self.dofs[h];
            let mut jac: Vec<[[f64; NUM_JOINTS]; 3]> = Vec::with_capacity(best.len());
            let mut g = [0.0; NUM_JOINTS];
            for &(b, d, p, n) in &best {
                let (jp, _) = data.jac(true, false, &p, b);
                let mut j = [[0.0; NUM_JOINTS]; 3];
                for r in 0..3 {
                    for (k, &dof) in dofs.iter().enumerate() {
                        j[r][k] = jp[r * nv + dof];
                    }
                }
                for k in 0..NUM_JOINTS {
                    g[k] += j[0][k] * n[0] + j[1][k] * n[1] + j[2][k] * n[2];
                }
                jac.push(j);
                let xpos = data.xpos()[b];
                let xmat = data.xmat()[b];
                let rel = [p[0] - xpos[0], p[1] - xpos[1], p[2] - xpos[2]];
                // local = Rᵀ (p − x), R row-major.
                let local = std::array::from_fn(|c| (0..3).map(|r| xmat[3 * r + c] * rel[r]).sum());
                let body = model.id_to_name(MjtObjBase::mjOBJ_BODY, b).unwrap_or("").to_string();
                contacts.push(SqueezeContact { hand: h, body, point: p, local, normal: n, distance: d });
            }
            // Step direction −g: the linearised inward motion of contact i is α·(J_i g)·n_i.
            // α makes the mean over the links that can move (a palm is held by its wrist
            // and has no finger joints) equal to `push`.
            let (mut inward, mut moving) = (0.0, 0usize);
            for (j, &(_, _, _, n)) in jac.iter().zip(&best) {
                if j.iter().all(|row| row.iter().all(|x| *x == 0.0)) {
                    continue;
                }
                let jg: [f64; 3] = std::array::from_fn(|r| (0..NUM_JOINTS).map(|k| j[r][k] * g[k]).sum());
                inward += jg[0] * n[0] + jg[1] * n[1] + jg[2] * n[2];
                moving += 1;
            }
            let alpha = if inward > 1e-18 { push * moving as f64 / inward } else { 0.0 };
            let q = &joints[h];
            let target: [f64; NUM_JOINTS] = std::array::from_fn(|k| {
                let [lo, hi] = self.layout.range[h][k];
                (q[k] - alpha * g[k]).clamp(lo, hi)
            });
            targets.push(target);
        }
        (targets, contacts)
    }

    /// The contact-normal squeeze of `grasp` (see [`Squeeze::ContactNormal`]): the joint
    /// targets per hand, in the validator's side order, and the links that took part. For
    /// inspection and tests.
    pub fn contact_normal_squeeze(&self, grasp: &GraspPoses, ws: &mut Workspace) -> Result<(Vec<[f64; NUM_JOINTS]>, Vec<SqueezeContact>), ValidateError> {
        self.check_grasp(grasp)?;
        Ok(self.contact_normal_targets(grasp, &mut ws.data[0]))
    }

    /// The deepest hand–object, self and inter-hand penetrations of `grasp` at its pose, as
    /// [`Validator::validate`] measures them before any step (for comparing with the
    /// energy's own measure).
    pub fn penetration_at(&self, grasp: &GraspPoses, ws: &mut Workspace) -> Result<PenetrationDepths, ValidateError> {
        self.check_grasp(grasp)?;
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        Ok(self.penetration(grasp, &joints, &mut ws.data[0]))
    }

    /// A grasp this validator can simulate: one pose per hand, all finite.
    fn check_grasp(&self, grasp: &GraspPoses) -> Result<(), ValidateError> {
        if grasp.hands.len() != self.sides.len() {
            return Err(ValidateError::BadGrasp {
                index: grasp.index,
                message: format!("{} hand poses for a validator of {} hands", grasp.hands.len(), self.sides.len()),
            });
        }
        let finite = grasp.hands.iter().all(|h| {
            h.translation.iter().chain(h.rot6d.iter()).chain(h.joints.iter()).all(|v| v.is_finite())
        });
        if !finite {
            return Err(ValidateError::BadGrasp { index: grasp.index, message: "a hand pose holds NaN or infinity".into() });
        }
        Ok(())
    }

    /// Puts the scene at the start of a simulation: fresh reset, wrists at the grasp poses,
    /// finger joints and targets at `joints`, object at its planned pose, at rest.
    fn place(&self, grasp: &GraspPoses, joints: &[[f64; NUM_JOINTS]], data: &mut MjData<&MjModel>) {
        data.reset();
        for (pose, &m) in grasp.hands.iter().zip(&self.mocap) {
            let q = UnitQuaternion::from_matrix(&pose.rotation());
            data.mocap_pos_mut()[m] = [pose.translation.x, pose.translation.y, pose.translation.z];
            data.mocap_quat_mut()[m] = [q.w, q.i, q.j, q.k];
        }
        // Joint angles and targets clamped exactly as a saved scene's keyframes hold them.
        self.layout.write_positions(joints, data.qpos_mut());
        self.layout.write_targets(joints, data.ctrl_mut());
        data.forward();
    }

    /// Deepest penetrations at the grasp pose, from MuJoCo's contacts (hand–object, self)
    /// and from pairwise geom distances (hand–hand, which also covers the two palms that
    /// MuJoCo does not collide with each other).
    fn penetration(&self, grasp: &GraspPoses, joints: &[[f64; NUM_JOINTS]], data: &mut MjData<&MjModel>) -> PenetrationDepths {
        self.place(grasp, joints, data);
        let mut p = PenetrationDepths::default();
        for c in data.contact() {
            let (a, b) = (self.owner[c.geom[0] as usize], self.owner[c.geom[1] as usize]);
            let depth = (-c.dist).max(0.0);
            match (a, b) {
                (Owner::Object, Owner::Hand(_)) | (Owner::Hand(_), Owner::Object) => {
                    p.hand_object = p.hand_object.max(depth);
                    p.contacts += 1;
                }
                (Owner::Hand(i), Owner::Hand(j)) if i == j => p.self_collision = p.self_collision.max(depth),
                (Owner::Hand(_), Owner::Hand(_)) => p.inter_hand = p.inter_hand.max(depth),
                _ => {}
            }
        }
        if self.hand_geoms.len() == 2 {
            for &g1 in &self.hand_geoms[0] {
                for &g2 in &self.hand_geoms[1] {
                    let d = data.geom_distance(g1, g2, 0.01, None);
                    p.inter_hand = p.inter_hand.max(-d);
                }
            }
        }
        p
    }

    /// The stages without load, from a fresh start: the fingers close from pregrasp to the
    /// grasp, then to the `squeeze` targets. A stage of zero duration is skipped; the
    /// targets are the squeeze's at the end either way. Err: why the simulation diverged.
    fn close_hand(&self, grasp: &GraspPoses, joints: &[[f64; NUM_JOINTS]], squeeze: &[[f64; NUM_JOINTS]], data: &mut MjData<&MjModel>) -> Result<(), String> {
        self.close_hand_stepping(grasp, joints, squeeze, data, &mut |data| {
            data.step();
            self.diverged(data).map_or(Ok(()), Err)
        })
    }

    /// The grasp stages of [`Validator::close_hand`], each simulated step taken by `step`.
    fn close_hand_stepping(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        squeeze: &[[f64; NUM_JOINTS]],
        data: &mut MjData<&MjModel>,
        step: &mut impl FnMut(&mut MjData<&MjModel>) -> Result<(), String>,
    ) -> Result<(), String> {
        let cfg = &self.config;
        let scaled = |s: f64| -> Vec<[f64; NUM_JOINTS]> { joints.iter().map(|js| js.map(|q| q * s)).collect() };
        let pregrasp = scaled(cfg.stages.pregrasp_scale);
        self.place(grasp, &pregrasp, data);
        let dt = cfg.physics.timestep;
        let mut target = pregrasp.clone();
        let squeeze_steps = (cfg.stages.squeeze_seconds / dt).round() as usize;
        for (from, to, seconds) in [(&pregrasp[..], joints, cfg.stages.grasp_seconds), (joints, squeeze, cfg.stages.squeeze_seconds)] {
            let steps = (seconds / dt).round() as usize;
            for i in 1..=steps {
                let t = i as f64 / steps as f64;
                for ((out_h, a), b) in target.iter_mut().zip(from).zip(to) {
                    *out_h = std::array::from_fn(|k| a[k] + t * (b[k] - a[k]));
                }
                self.layout.write_targets(&target, data.ctrl_mut());
                step(data)?;
            }
        }
        if squeeze_steps == 0 {
            // No squeeze stage (`bimangrasp`): the hold tests start with its targets.
            self.layout.write_targets(squeeze, data.ctrl_mut());
        }
        Ok(())
    }

    /// Replays `grasp` as [`Validator::validate`] simulated it (`outcome` is that result),
    /// calling bare `mj_step`: the same stages, then per hold test the same number of steps
    /// from the same saved state, without the validator's checks, early stops, metric and
    /// bookkeeping. Returns the steps, the wall seconds spent inside them, and whether every
    /// test ended with the object where the validator's did (bit for bit). The reference of
    /// `pipeline bench validate`'s overhead ratio; never part of an outcome.
    pub fn replay_bare(&self, grasp: &GraspPoses, outcome: &GraspOutcome, ws: &mut Workspace) -> Result<BareReplay, ValidateError> {
        self.check_grasp(grasp)?;
        if outcome.gated {
            return Ok(BareReplay { steps: 0, seconds: 0.0, same: true, contacts: 0 });
        }
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        let squeeze = self.squeeze_targets(grasp, &joints, &mut ws.data[0]);
        let dt = self.config.physics.timestep;
        let (mut steps, mut seconds, mut same, mut contacts) = (0usize, 0.0f64, true, 0usize);
        for (k, dm) in self.models.iter().enumerate() {
            let data = &mut ws.data[k];
            let mut timed = |data: &mut MjData<&MjModel>| {
                let t0 = std::time::Instant::now();
                data.step();
                seconds += t0.elapsed().as_secs_f64();
                steps += 1;
                contacts += data.ncon() as usize;
                Ok(())
            };
            let _ = self.close_hand_stepping(grasp, &joints, &squeeze, data, &mut timed);
            if outcome.densities[k].tests.is_empty() {
                continue;
            }
            data.read_state_into(STATE, &mut ws.saved);
            for (test, result) in self.tests.iter().zip(&outcome.densities[k].tests) {
                data.set_state(&ws.saved, STATE).expect("a state read from the same model");
                self.apply_load(test, &dm.body_mass, data);
                let n = (result.seconds / dt).round() as usize;
                let t0 = std::time::Instant::now();
                for _ in 0..n {
                    data.step();
                    contacts += data.ncon() as usize;
                }
                seconds += t0.elapsed().as_secs_f64();
                steps += n;
                same &= self.object_motion(data).0 == result.displacement;
            }
        }
        Ok(BareReplay { steps, seconds, same, contacts })
    }

    /// The contacts the force-closure metric of `validate` uses for `grasp` at density
    /// `k` (in [`Validator::densities`] order): positions relative to the object's centre
    /// of mass and the object's outward normals at the post-squeeze state, world axes.
    /// None when the simulation diverged closing the hand. For inspection and tests: it
    /// replays the stages (200 of the 3200 steps of a `gravity6` density).
    pub fn convex_fc_contacts(&self, grasp: &GraspPoses, k: usize, ws: &mut Workspace) -> Result<Option<(Vec<Vector3<f64>>, Vec<Vector3<f64>>)>, ValidateError> {
        self.check_grasp(grasp)?;
        if k >= self.models.len() {
            return Err(ValidateError::BadGrasp { index: grasp.index, message: format!("density index {k} for a validator of {} densities", self.models.len()) });
        }
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        let squeeze = self.squeeze_targets(grasp, &joints, &mut ws.data[0]);
        let data = &mut ws.data[k];
        if self.close_hand(grasp, &joints, &squeeze, data).is_err() {
            return Ok(None);
        }
        self.convex_fc_contact_set(data, &mut ws.fc);
        Ok(Some((ws.fc.p.clone(), ws.fc.n.clone())))
    }

    /// The grasp stages and hold tests at one density.
    fn simulate(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        squeeze: &[[f64; NUM_JOINTS]],
        dm: &DensityModel,
        penetration: &PenetrationDepths,
        data: &mut MjData<&MjModel>,
        saved: &mut [f64],
        fc: &mut FcScratch,
        mut motion: Option<&mut Vec<MotionSample>>,
    ) -> DensityOutcome {
        let cfg = &self.config;
        let mut out = DensityOutcome {
            density: dm.density,
            mass: dm.body_mass[self.object_body],
            success: false,
            failure: None,
            stage_displacement: 0.0,
            stage_contacts: 0,
            tests: Vec::new(),
            convex_fc: self.config.convex_fc.enabled.then(|| ConvexFcOutcome::missing(FcMissing::Diverged)),
        };
        if let Err(reason) = self.close_hand(grasp, joints, squeeze, data) {
            out.failure = Some(FailurePattern::Unstable(format!("closing the hand: {reason}")));
            return out;
        }
        let dt = cfg.physics.timestep;
        let (disp, _) = self.object_motion(data);
        out.stage_displacement = disp;
        out.stage_contacts = self.hand_object_contacts(data);
        data.read_state_into(STATE, saved);
        if self.config.convex_fc.enabled {
            // After the state is saved: the metric's forward pass changes nothing the hold
            // tests see, each restores the saved state first.
            out.convex_fc = Some(self.convex_fc(data, fc));
        }

        let hold_steps = (cfg.stages.hold_seconds / dt).round().max(1.0) as usize;
        let lost = if cfg.criteria.pose_limits { cfg.criteria.max_displacement * cfg.criteria.early_stop_factor } else { LOST_WITHOUT_LIMITS };
        for test in &self.tests {
            data.set_state(saved, STATE).expect("a state read from the same model");
            self.apply_load(test, &dm.body_mass, data);
            let mut result = TestOutcome {
                test: test.name.to_string(),
                passed: false,
                displacement: 0.0,
                rotation_deg: 0.0,
                contacts: 0,
                seconds: 0.0,
                stopped_early: false,
                unstable: None,
            };
            for i in 1..=hold_steps {
                data.step();
                if let Some(reason) = self.diverged(data) {
                    result.unstable = Some(reason);
                    result.seconds = i as f64 * dt;
                    break;
                }
                if let Some(m) = motion.as_deref_mut() {
                    if i % CHECK_EVERY == 0 || i == hold_steps {
                        m.push(self.motion_sample(grasp.index, dm.density, test.name, i as f64 * dt, data));
                    }
                }
                // Checked every 10 steps: the object moves at most a few mm in between.
                if i % CHECK_EVERY == 0 && i < hold_steps && self.object_motion(data).0 > lost {
                    result.stopped_early = true;
                    result.seconds = i as f64 * dt;
                    break;
                }
                result.seconds = i as f64 * dt;
            }
            let (disp, rot) = self.object_motion(data);
            result.displacement = disp;
            result.rotation_deg = rot;
            result.contacts = self.hand_object_contacts(data);
            let within = !cfg.criteria.pose_limits || (disp < cfg.criteria.max_displacement && rot < cfg.criteria.max_rotation_deg);
            result.passed = result.unstable.is_none()
                && !result.stopped_early
                && within
                && (!cfg.criteria.require_contact || result.contacts > 0);
            let failed = !result.passed;
            out.tests.push(result);
            if failed && cfg.criteria.stop_at_first_failure {
                break;
            }
        }
        out.success = out.tests.iter().all(|t| t.passed);
        if !out.success {
            out.failure = Some(self.blame(&out, penetration));
        }
        out
    }

    /// The convex force-closure metric at the current (post-squeeze) state, from MuJoCo's
    /// hand–object contacts: positions relative to the object's centre of mass, normals the
    /// object's outward ones. MuJoCo's contact normal (`frame[0..3]`) points from
    /// `geom[0]` to `geom[1]`, so it is outward when the object is `geom[0]` and is flipped
    /// otherwise.
    ///
    /// The contact set, deterministic: one contact per hand geom, its deepest (MuJoCo makes
    /// one contact per hand geom × convex piece, so a link across a seam of the
    /// decomposition would otherwise count twice, at nearly the same point); then at most
    /// `max_contacts` of them, the deepest (ties by geom id), in geom order.
    fn convex_fc(&self, data: &mut MjData<&MjModel>, fc: &mut FcScratch) -> ConvexFcOutcome {
        let t0 = std::time::Instant::now();
        let settings = &self.config.convex_fc;
        let (contacts, mu) = self.convex_fc_contact_set(data, fc);
        let used = fc.p.len();
        let mut out = ConvexFcOutcome { value: None, missing: None, contacts, used, mu, closure_mu: None };
        if used < 2 {
            out.missing = Some(FcMissing::FewContacts);
            return out;
        }
        let closed = |mu: f64| convex_force_closure(&fc.p, &fc.n, &ConvexFcParams { mu, f_min: settings.f_min }).map(|r| r.value < FC_ZERO * settings.f_min);
        match convex_force_closure(&fc.p, &fc.n, &ConvexFcParams { mu, f_min: settings.f_min }) {
            Ok(r) => out.value = Some(if r.value < FC_ZERO * settings.f_min { 0.0 } else { r.value }),
            Err(e) => out.missing = Some(FcMissing::Solver(e.to_string())),
        }
        fc.solves += 1;
        out.closure_mu = match out.value {
            None => None,
            Some(v) if v > 0.0 => Some(ClosureMu::Above(mu)),
            Some(_) => {
                // Bisection on [0, μ]: closure holds at `hi`, not at `lo`. A solver
                // failure on the way counts as no closure there (the interval stays honest).
                let (mut lo, mut hi) = (0.0, mu);
                for _ in 0..CLOSURE_MU_BISECTIONS {
                    let mid = 0.5 * (lo + hi);
                    if closed(mid).unwrap_or(false) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                Some(ClosureMu::At(hi))
            }
        };
        fc.seconds += t0.elapsed().as_secs_f64();
        out
    }

    /// Fills `fc.p`, `fc.n` with the metric's contact set at the current state (see
    /// [`Validator::convex_fc`]); returns MuJoCo's hand–object contact count and the μ
    /// of the cones.
    fn convex_fc_contact_set(&self, data: &mut MjData<&MjModel>, fc: &mut FcScratch) -> (usize, f64) {
        let settings = &self.config.convex_fc;
        // Contacts and centre of mass at exactly the saved state (a step leaves the ones of
        // its start).
        data.forward();
        fc.pick.clear();
        for (i, c) in data.contact().iter().enumerate() {
            let hand_geom = match (self.owner[c.geom[0] as usize], self.owner[c.geom[1] as usize]) {
                (Owner::Object, Owner::Hand(_)) => c.geom[1],
                (Owner::Hand(_), Owner::Object) => c.geom[0],
                _ => continue,
            };
            fc.pick.push((hand_geom as usize, c.dist, i));
        }
        let contacts = fc.pick.len();
        fc.pick.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
        fc.pick.dedup_by_key(|e| e.0);
        if fc.pick.len() > settings.max_contacts {
            fc.pick.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            fc.pick.truncate(settings.max_contacts);
            fc.pick.sort_by_key(|e| e.0);
        }
        let all = data.contact();
        let com = Vector3::from(data.xipos()[self.object_body]);
        fc.p.clear();
        fc.n.clear();
        let mut mu = f64::INFINITY;
        for &(_, _, i) in &fc.pick {
            let c = &all[i];
            let normal = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
            let outward = if self.owner[c.geom[0] as usize] == Owner::Object { normal } else { -normal };
            fc.p.push(Vector3::from(c.pos) - com);
            fc.n.push(outward);
            mu = mu.min(c.friction[0]);
        }
        if let Some(fixed) = settings.mu {
            mu = fixed;
        }
        (contacts, if mu.is_finite() { mu } else { 0.0 })
    }

    /// The failure pattern of a failed density outcome, in the documented order.
    fn blame(&self, out: &DensityOutcome, p: &PenetrationDepths) -> FailurePattern {
        if let Some(t) = out.tests.iter().find(|t| t.unstable.is_some()) {
            return FailurePattern::Unstable(format!("test {}: {}", t.test, t.unstable.as_deref().unwrap_or("")));
        }
        let depth = self.config.penetration.pattern_depth;
        if p.inter_hand > depth {
            return FailurePattern::InterHandPenetration;
        }
        if p.self_collision > depth {
            return FailurePattern::SelfPenetration;
        }
        if out.stage_contacts == 0 {
            return FailurePattern::NoContact;
        }
        let failed: Vec<&str> = out.tests.iter().filter(|t| !t.passed).map(|t| t.test.as_str()).collect();
        FailurePattern::Slipped(failed.join(" "))
    }

    /// Gravity on every body along the test's direction, plus the test's extra force on the
    /// object, as Cartesian forces at the bodies' centres of mass.
    fn apply_load(&self, test: &LoadTest, masses: &[f64], data: &mut MjData<&MjModel>) {
        let g = Vector3::from(test.gravity_dir) * self.gravity;
        let extra = Vector3::from(test.force_dir) * (self.config.force_scale * masses[self.object_body] * self.gravity);
        let xfrc = data.xfrc_applied_mut();
        for (b, m) in masses.iter().enumerate() {
            let mut f = g * *m;
            if b == self.object_body {
                f += extra;
            }
            xfrc[b] = [f.x, f.y, f.z, 0.0, 0.0, 0.0];
        }
    }

    /// Object displacement (m) and rotation (degrees) from its planned pose (the origin).
    fn object_motion(&self, data: &MjData<&MjModel>) -> (f64, f64) {
        let q = &data.qpos()[self.object_qpos..self.object_qpos + 7];
        let disp = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        let norm = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
        let w = (q[3] / norm).abs().min(1.0);
        (disp, (2.0 * w.acos()).to_degrees())
    }

    fn motion_sample(&self, grasp: usize, density: f64, test: &'static str, seconds: f64, data: &MjData<&MjModel>) -> MotionSample {
        let (displacement, rotation_deg) = self.object_motion(data);
        let v = &data.qvel()[self.object_dof..self.object_dof + 6];
        MotionSample {
            grasp,
            density,
            test,
            seconds,
            displacement,
            rotation_deg,
            speed: Vector3::new(v[0], v[1], v[2]).norm(),
            angular_speed_deg: Vector3::new(v[3], v[4], v[5]).norm().to_degrees(),
            contacts: self.hand_object_contacts(data),
        }
    }

    fn hand_object_contacts(&self, data: &MjData<&MjModel>) -> usize {
        data.contact()
            .iter()
            .filter(|c| {
                let (a, b) = (self.owner[c.geom[0] as usize], self.owner[c.geom[1] as usize]);
                matches!((a, b), (Owner::Object, Owner::Hand(_)) | (Owner::Hand(_), Owner::Object))
            })
            .count()
    }

    /// Why the simulation can no longer be trusted, if it cannot: MuJoCo's bad-acceleration
    /// reset, a non-finite state, or the object flying off faster than 20 m/s.
    fn diverged(&self, data: &MjData<&MjModel>) -> Option<String> {
        if data.warning()[MjtWarning::mjWARN_BADQACC as usize].number > 0 {
            return Some("MuJoCo reported a NaN/huge acceleration and reset".into());
        }
        if !data.qpos().iter().all(|v| v.is_finite()) || !data.qvel().iter().all(|v| v.is_finite()) {
            return Some("non-finite state".into());
        }
        let v = data.qvel();
        let adr = self.object_dof;
        let speed = (v[adr] * v[adr] + v[adr + 1] * v[adr + 1] + v[adr + 2] * v[adr + 2]).sqrt();
        if speed > 20.0 {
            return Some(format!("object speed {speed:.0} m/s"));
        }
        None
    }
}

/// Steps between the hold tests' checks of the object (and motion samples).
const CHECK_EVERY: usize = 10;

fn body_id(model: &MjModel, name: &str) -> Result<usize, ValidateError> {
    model.name_to_id(MjtObjBase::mjOBJ_BODY, name).ok_or_else(|| missing("body", name))
}

fn missing(kind: &str, name: &str) -> ValidateError {
    ValidateError::Scene(SceneError::Mujoco { what: "validation scene".into(), message: format!("no {kind} named {name}") })
}

/// The validator's hands and the active-hand poses of every record. All records of one
/// file must use the same hands (one optimiser variant).
pub fn poses_from_records(records: &[crate::optimize::GraspRecord]) -> Result<(Vec<Side>, Vec<GraspPoses>), ValidateError> {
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
            let x = if *side == Side::Left { &r.left } else { &r.right };
            let pose = HandPose::from_slice(x).map_err(|e| ValidateError::BadGrasp { index: r.index, message: format!("{} hand: {e}", side.name()) })?;
            hands.push(pose);
        }
        out.push(GraspPoses { index: r.index, hands });
    }
    Ok((sides, out))
}
