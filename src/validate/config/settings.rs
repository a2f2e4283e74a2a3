//! The parts of a validation config: the penetration gates' pose, the finger drives, the
//! squeeze, the stages' timing, the pass criteria, the penetration gate and the convex
//! force-closure metric, each with its documented defaults.
use serde::{Deserialize, Serialize};

/// Where the penetration gates measure the grasp.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GatePose {
    /// The grasp's joint angles (what the energy optimised).
    #[default]
    Grasp,
    /// The pregrasp's (`stages.pregrasp_scale` × the grasp's), as DexGraspBench gates.
    Pregrasp,
}

impl GatePose {
    pub(super) fn is_grasp(&self) -> bool {
        *self == GatePose::Grasp
    }
}

/// Finger drive gains.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FingerGains {
    /// The hand files' (kp 4 / 2 N·m/rad, ±2 / ±1 N·m), scaled by `finger_kp_scale` and
    /// `finger_force_scale`.
    #[default]
    HandFile,
    /// BimanDexGraspBench's bimanual Shadow hand, per joint: kp 0.4 (THJ5), 1 (THJ4, THJ1,
    /// LFJ5, J4, J3), 0.5 (THJ3, J2, J1), 1.5 (THJ2); force ±3 (THJ5), ±2 (THJ4), ±1 the
    /// rest; joint damping 0.05, armature 0.0002, frictionloss 0.01.
    #[serde(rename = "dexgraspbench")]
    DexGraspBench,
}

impl FingerGains {
    pub(super) fn is_hand_file(&self) -> bool {
        *self == FingerGains::HandFile
    }

    /// DexGraspBench's (kp N·m/rad, force limit N·m) of a finger joint by name (`rh_FFJ2`).
    pub fn dexgraspbench(joint: &str) -> (f64, f64) {
        crate::hand::dexgraspbench_drive(joint)
    }
}

/// How the pregrasp and the squeeze targets (the joint targets of the hold tests) are made
/// from the grasp.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Squeeze {
    /// `squeeze_scale` × the grasp's joint angles (DexGraspBench's static grasps: 1.1), the
    /// pregrasp `pregrasp_scale` × (0.9).
    #[default]
    Scale,
    /// The grasp's own pregrasp and squeeze, designed from its contacts and stored in its
    /// record (BODex's: each contact 1 cm out, and `2·q − q_pre`; `crate::optimize::closing`).
    /// A record written before grasps carried them closes by `scale`.
    Designed,
    /// DexGraspNet's: every hand link whose closest point is within `contact_reach` of the
    /// object gets a target `contact_push` inside the object along its outward normal, and
    /// the joint angles take one gradient step on Σ‖p − target‖² (exact line search on the
    /// linearised loss; see `Validator::contact_normal_targets`).
    ContactNormal,
}

fn default_contact_mm() -> f64 {
    0.001
}

/// Durations and joint targets of the stages before the hold tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stages {
    /// Pregrasp joints = this × grasp joints (DexGraspBench's static grasps: 0.9), clamped to
    /// the joint range: the fingers start a little open so they close onto the object.
    pub pregrasp_scale: f64,
    /// Squeeze targets = this × grasp joints (1.1), clamped to the actuator range: a target
    /// past the contact configuration is what makes a position-controlled hand press.
    pub squeeze_scale: f64,
    /// Pregrasp → grasp: the targets move linearly over this time, s (DexGraspBench 0.4–1).
    pub grasp_seconds: f64,
    /// Grasp → squeeze, a separate stage, s.
    pub squeeze_seconds: f64,
    /// Each hold test, s (Isaac validator: 120 steps of 1/60 s = 2 s).
    pub hold_seconds: f64,
    /// How the squeeze targets are made (default `scale`; files written before the option
    /// existed used `scale`).
    #[serde(default)]
    pub squeeze: Squeeze,
    /// `contact_normal`: links whose closest point is at most this far from the object
    /// take part, m (DexGraspNet: 1 mm; penetrating links always do).
    #[serde(default = "default_contact_mm")]
    pub contact_reach: f64,
    /// `contact_normal`: how far inside the object each link's target lies, m (1 mm).
    #[serde(default = "default_contact_mm")]
    pub contact_push: f64,
    /// The stages' targets move in this many equal steps, each held for its share of the
    /// stage (DexGraspBench: 25 targets of 10 steps each); None (default): a new target every
    /// simulation step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_levels: Option<usize>,
}

impl Default for Stages {
    fn default() -> Self {
        Stages {
            pregrasp_scale: crate::optimize::closing::SCALED_PREGRASP,
            squeeze_scale: crate::optimize::closing::SCALED_SQUEEZE,
            grasp_seconds: 0.4,
            squeeze_seconds: 0.4,
            hold_seconds: 2.0,
            squeeze: Squeeze::Scale,
            contact_reach: 0.001,
            contact_push: 0.001,
            target_levels: None,
        }
    }
}

/// When a hold test passes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// Largest object displacement from its planned position at the end of a hold, m.
    pub max_displacement: f64,
    /// Largest object rotation from its planned orientation at the end of a hold, degrees.
    pub max_rotation_deg: f64,
    /// The object must still touch a hand at the end of the hold.
    pub require_contact: bool,
    /// Apply `max_displacement` and `max_rotation_deg` (default true). Off (`bimangrasp`,
    /// as the Isaac validator): a test passes on contact alone, and a hold stops early only
    /// once the object is [`LOST_WITHOUT_LIMITS`] away.
    #[serde(default = "yes")]
    pub pose_limits: bool,
    /// A hold stops early once the object is this many times `max_displacement` away: it is
    /// then falling freely and cannot come back, so the outcome cannot change.
    pub early_stop_factor: f64,
    /// Stop a grasp's hold tests at its first failed test (`--fail-fast`): its success at
    /// that density is decided, so the tests after it are not run. Success and the failure
    /// pattern's class are unchanged; the per-test pass rates count a test not run as not
    /// passed (lower bounds), and a divergence in a later test goes unseen. Off by default;
    /// written to the config file only when on.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub stop_at_first_failure: bool,
    /// A hand counts as touching the object at a test's end when one of its geoms is less
    /// than this far from the object's pieces, m (`mj_geomDistance`), besides MuJoCo's own
    /// contacts. 0 (default): contacts only. PhysX reports contacts up to its contact offset
    /// apart (the Isaac validators: 0.01 m), so "a hand still touches" there counts a hand
    /// that is near; this follows that for the pass rule only, the physics unchanged.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub contact_distance: f64,
    /// Check the pose limits every this many seconds during a hold and fail the test at the
    /// first check beyond them (DexGraspBench: every 0.2 s); None (default): at its end only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub check_every: Option<f64>,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn yes() -> bool {
    true
}

/// Without pose limits a hold stops early once the object is this far from its planned
/// position, m: no hand reaches it there (a wrist is within about 0.2 m of the object's
/// centre and a finger is under 0.2 m long), and an object falling freely does not come
/// back up, so its contact at the end cannot change.
pub const LOST_WITHOUT_LIMITS: f64 = 1.0;

impl Default for Criteria {
    fn default() -> Self {
        Criteria {
            max_displacement: 0.05,
            max_rotation_deg: 15.0,
            require_contact: true,
            pose_limits: true,
            early_stop_factor: 3.0,
            stop_at_first_failure: false,
            contact_distance: 0.0,
            check_every: None,
        }
    }
}

/// Penetration measured at the grasp pose: the hands at the grasp's wrist poses and joint
/// angles (not the pregrasp), the object at its planned pose, before any step; MuJoCo's
/// contact depths between collision geoms (hand–object, self) and pairwise geom distances
/// (hand–hand).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Penetration {
    /// Grasps whose deepest hand–object penetration exceeds this are rejected without
    /// simulation (failure pattern "penetration"), m. DexGraspBench rejects above 1 cm.
    pub gate: f64,
    /// Grasps whose two hands overlap deeper than this are rejected without simulation
    /// (failure pattern "inter_hand_penetration"), m. Default 2 mm: two rigid hands cannot
    /// pass through each other, and 2 mm is already beyond what the capsule geoms' fit to
    /// the links explains; DexGraspBench's bimanual gate is 1 cm, shallower than many of
    /// our grasps' overlaps but still lenient. None (files written before the gate): no gate.
    #[serde(default)]
    pub inter_hand_gate: Option<f64>,
    /// Grasps with links of one hand overlapping deeper than this are rejected without
    /// simulation (failure pattern "self_penetration"), m. Default 2 mm, for the same reason.
    /// None (files written before the gate): no gate.
    #[serde(default)]
    pub self_gate: Option<f64>,
    /// A failed grasp is blamed on inter-hand or self-penetration above this depth, m.
    pub pattern_depth: f64,
    /// Success is also reported among grasps whose hand–object depth is at most each of
    /// these, m (BimanGrasp's data set used 1.5 mm).
    pub thresholds: Vec<f64>,
    /// Success is also reported among grasps whose deeper of the self and inter-hand
    /// penetrations is at most each of these, m (what a gate at that depth would give).
    #[serde(default = "default_hand_thresholds")]
    pub hand_thresholds: Vec<f64>,
    /// Where the gates measure (default the grasp pose; DexGraspBench: the pregrasp). The
    /// depths the tables report are the grasp pose's either way.
    #[serde(default, skip_serializing_if = "GatePose::is_grasp")]
    pub gate_at: GatePose,
}

fn default_hand_thresholds() -> Vec<f64> {
    vec![0.001, 0.002, 0.005, 0.01, 0.02]
}

impl Default for Penetration {
    fn default() -> Self {
        Penetration {
            gate: 0.01,
            inter_hand_gate: Some(0.002),
            self_gate: Some(0.002),
            pattern_depth: 0.002,
            thresholds: vec![0.0005, 0.001, 0.0015, 0.002, 0.005],
            hand_thresholds: default_hand_thresholds(),
            gate_at: GatePose::Grasp,
        }
    }
}

/// SpringGrasp's convex force-closure metric, computed at the post-squeeze state from
/// MuJoCo's hand–object contacts: a reported grasp quality, not a pass criterion (the hold
/// tests decide success). See `Validator` in `sim.rs` for how the contacts are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConvexFcSettings {
    /// Compute the metric (default true; about 1 ms per grasp against about 1 s of
    /// simulation, see `pipeline bench validate`). Off, outcomes carry no metric and the
    /// tables say it was not recorded.
    pub enabled: bool,
    /// Minimum normal push of every contact F_min, newtons (default 1). SpringGrasp's
    /// appendix gives none; the metric is linear in it, so 1 N makes it read "newtons of
    /// unbalanced force (+ N·m of torque) per newton of grip".
    pub f_min: f64,
    /// At most this many contacts enter the conic program (default 24), after merging to one
    /// contact per hand geom; the deepest are kept. The hands have 27 collision geoms each,
    /// and the optimised embedded-object grasps touch with 13 on average after the squeeze
    /// (at most 23), so the cap rarely bites; it bounds the solve time (docs/performance.md's measured
    /// figures) and keeps a grasp pressing with every link from scoring
    /// large merely for that (a set that is not in force closure scores about its unbalanced
    /// pushes, which grow with the number of contacts).
    pub max_contacts: usize,
    /// The friction coefficient of the metric's cones. None (default): the sliding friction
    /// MuJoCo applies at the contacts, the larger of the hand geoms' (1.0) and the object's
    /// (`physics.friction[0]`): 3.0 under `gravity6`, 1.0 under `force6`. A value here
    /// rates the same contacts as if friction were lower (SpringGrasp plans with an
    /// assumed μ), without changing the simulation.
    pub mu: Option<f64>,
}

impl Default for ConvexFcSettings {
    fn default() -> Self {
        ConvexFcSettings {
            enabled: true,
            f_min: 1.0,
            max_contacts: 24,
            mu: None,
        }
    }
}

/// Finger position drives set outright (instead of scaling the hand files' gains): every
/// finger actuator gets gain `kp`, every finger joint `armature` and `damping`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerDrive {
    /// Position gain of every finger actuator, N·m/rad (Isaac validators: stiffness 1000).
    pub kp: f64,
    /// Force limit of every finger actuator, N·m; None: unlimited (the Isaac validators set
    /// no effort limit of their own).
    pub force_limit: Option<f64>,
    /// Force limit of the distal J1 actuators, N·m, where it differs from `force_limit`
    /// (BimanGrasp's hand files: ±0.9 N·m on the fingers, ±0.7245 on J1). None: `force_limit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distal_force_limit: Option<f64>,
    /// Armature of every finger joint, kg·m². MuJoCo's implicitfast integrates actuator
    /// stiffness explicitly, so kp 1000 needs ω·dt = √(kp/armature)·dt well below 2: with
    /// the hand files' 0.001 (or 0.01) it diverges at dt 1/120 on every grasp tried, with 0.1
    /// (ω·dt = 0.83) it is stable. PhysX integrates drive stiffness implicitly and needs none.
    pub armature: f64,
    /// Damping of every finger joint, N·m·s/rad (the Isaac validators: 0).
    pub damping: f64,
}
