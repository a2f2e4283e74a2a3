//! Validation settings: protocol, physics, stage timing, pass criteria, penetration gate.
//! Every field has a documented default; a run writes the config it used next to its results.
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::scene::PhysicsOptions;

/// Which load tests follow the grasp stages, with which physics and pass criteria. Each
/// protocol's settings are in [`ValidationConfig::for_protocol`]; docs/validation.md maps
/// them, setting by setting, to the validator they follow.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum,
)]
pub enum Protocol {
    /// Strict six-direction gravity test: gravity along −z, +z, +x, −x, +y, −y of the
    /// object (grasp) frame in turn (the directions of the Isaac Gym validators), with
    /// DexGraspBench's pass limits (5 cm, 15°, contact) and stages. Not the Isaac validator:
    /// that one is `bimangrasp`.
    #[serde(rename = "gravity6")]
    #[value(name = "gravity6")]
    Gravity6,
    /// BimanDexGraspBench's `fc` test, setting by setting where MuJoCo allows: its finger
    /// gains, no gravity, 1 N along −x, +x, −y, +y, −z, +z on a 0.1 kg object, 1 s stages
    /// of 25 targets, the pose checked every 0.2 s (5 cm, 15°, no contact needed), gated at
    /// the pregrasp (1 cm), its contact softness and noslip, the hands on its PD-held dummy
    /// arms and with its collision geometry (Menagerie's primitives, the distal links'
    /// hulls).
    #[serde(rename = "force6")]
    #[value(name = "force6")]
    Force6,
    /// BimanGrasp's (DexGraspNet's) Isaac Gym validator mapped onto MuJoCo: friction 3,
    /// finger kp 1000 with the authors' hand files' force limits (±0.9 N·m, ±0.7245 on J1),
    /// elliptic friction cones with impratio 10 (stiff against slip, as PhysX's rigid
    /// friction), the contact-normal squeeze, gravity along the six axes for 2 s each from the grasp
    /// pose, success = a hand still touches the object (within PhysX's 1 cm contact offset).
    #[serde(rename = "bimangrasp")]
    #[value(name = "bimangrasp")]
    Bimangrasp,
    /// `force6` as it was until 2026-12-20: gravity −z and m·g side forces, the hand files'
    /// finger gains, 0.4 s stages once, the pose checked at the end with contact required,
    /// gated at the grasp pose (1 cm, hand–hand 2 mm).
    #[serde(rename = "force6-v1")]
    #[value(name = "force6-v1")]
    Force6V1,
    /// `bimangrasp` as it was until 2026-12-20: fingers without a force limit, pyramidal
    /// cones at impratio 1, MuJoCo's own contacts only.
    #[serde(rename = "bimangrasp-v1")]
    #[value(name = "bimangrasp-v1")]
    BimangraspV1,
    /// `force6` as it was until 2026-12-24: mocap wrists, held exactly, and the hands'
    /// collision geometry our own primitives (the optimiser's).
    #[serde(rename = "force6-v2")]
    #[value(name = "force6-v2")]
    Force6V2,
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Protocol::Gravity6 => "gravity6",
            Protocol::Force6 => "force6",
            Protocol::Bimangrasp => "bimangrasp",
            Protocol::Force6V1 => "force6-v1",
            Protocol::BimangraspV1 => "bimangrasp-v1",
            Protocol::Force6V2 => "force6-v2",
        })
    }
}

/// One hold test: the direction of gravity and of the extra force on the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadTest {
    /// Short name used in tables: `-z`, `+x`, ..., or `gravity`.
    pub name: &'static str,
    /// Unit direction of gravity.
    pub gravity_dir: [f64; 3],
    /// Unit direction of the extra force on the object (zero: none).
    pub force_dir: [f64; 3],
}

const AXES: [(&str, [f64; 3]); 6] = [
    ("-z", [0.0, 0.0, -1.0]),
    ("+z", [0.0, 0.0, 1.0]),
    ("+x", [1.0, 0.0, 0.0]),
    ("-x", [-1.0, 0.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
];

impl Protocol {
    /// The hold tests in the order they are run and reported.
    pub fn tests(self) -> Vec<LoadTest> {
        match self {
            Protocol::Gravity6 | Protocol::Bimangrasp | Protocol::BimangraspV1 => AXES
                .iter()
                .map(|&(name, d)| LoadTest {
                    name,
                    gravity_dir: d,
                    force_dir: [0.0; 3],
                })
                .collect(),
            Protocol::Force6 | Protocol::Force6V1 | Protocol::Force6V2 => {
                let down = [0.0, 0.0, -1.0];
                let mut v = vec![LoadTest {
                    name: "gravity",
                    gravity_dir: down,
                    force_dir: [0.0; 3],
                }];
                v.extend(AXES.iter().map(|&(name, d)| LoadTest {
                    name,
                    gravity_dir: down,
                    force_dir: d,
                }));
                v
            }
        }
    }

    /// The physics each protocol is defined with.
    pub fn physics(self) -> PhysicsOptions {
        match self {
            Protocol::Gravity6 => PhysicsOptions {
                friction_everywhere: true,
                ..PhysicsOptions::isaac_like()
            },
            Protocol::Force6V1 => PhysicsOptions {
                friction_everywhere: true,
                ..PhysicsOptions::dexgraspbench()
            },
            // DexGraspBench's hand geoms' contact softness and its two noslip iterations, its
            // dummy arms and its hand geometry.
            Protocol::Force6 => PhysicsOptions {
                wrists: crate::scene::Wrists::Arms,
                hand_geometry: crate::scene::HandGeometry::Dexgraspbench,
                ..Protocol::Force6V2.physics()
            },
            Protocol::Force6V2 => PhysicsOptions {
                friction_everywhere: true,
                noslip_iterations: 2,
                hand_solref: Some([0.005, 1.0]),
                hand_solimp: Some([0.5, 0.99, 0.0001]),
                ..PhysicsOptions::dexgraspbench()
            },
            // PhysX's friction is rigid, MuJoCo's soft: elliptic cones with impratio 10 make
            // friction stiff against slip, as MuJoCo recommends for grasping (and
            // DexGraspBench uses); docs/validation.md has the measurements.
            Protocol::Bimangrasp => PhysicsOptions {
                cone: crate::scene::Cone::Elliptic,
                impratio: 10.0,
                ..PhysicsOptions::bimangrasp()
            },
            Protocol::BimangraspV1 => PhysicsOptions::bimangrasp(),
        }
    }
}

/// The loads of the hold tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loads {
    /// The protocol's own (see [`Protocol::tests`]).
    #[default]
    Protocol,
    /// DexGraspBench's: no gravity in any phase, and a force of `newtons` on the object
    /// along −x, +x, −y, +y, −z, +z in turn (its `10 · obj_mass` with its 0.1 kg: 1 N).
    ForceOnly { newtons: f64 },
}

impl Loads {
    fn is_protocol(&self) -> bool {
        *self == Loads::Protocol
    }
}

/// DexGraspBench's six force directions, in its order.
const FORCE_ONLY: [(&str, [f64; 3]); 6] = [
    ("-x", [-1.0, 0.0, 0.0]),
    ("+x", [1.0, 0.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-z", [0.0, 0.0, -1.0]),
    ("+z", [0.0, 0.0, 1.0]),
];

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
    fn is_grasp(&self) -> bool {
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
    fn is_hand_file(&self) -> bool {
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

/// Everything the validator needs besides the grasps and densities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationConfig {
    pub protocol: Protocol,
    /// Timestep, integrator, cone, friction, solver iterations. Gravity is applied by the
    /// validator per test (its magnitude is `physics.gravity`'s norm).
    pub physics: PhysicsOptions,
    pub stages: Stages,
    pub criteria: Criteria,
    pub penetration: Penetration,
    /// Multiplies the hand files' finger position gains kp (4 and 2 N·m/rad).
    pub finger_kp_scale: f64,
    /// Multiplies the hand files' finger force limits (±2 and ±1 N·m).
    pub finger_force_scale: f64,
    /// The extra force of `force6`, in units of the object's weight m·g.
    pub force_scale: f64,
    /// The grasp-quality metric reported beside the outcome. Defaulted, so configs and
    /// run.json files written before it existed still load.
    #[serde(default)]
    pub convex_fc: ConvexFcSettings,
    /// Finger drives set outright; None (default of `gravity6` and `force6`): the hand files'
    /// drives scaled by `finger_kp_scale` and `finger_force_scale`. With it those scales
    /// must be 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingers: Option<FingerDrive>,
    /// The finger drives' gains (default the hand files'). With `dexgraspbench` the scales
    /// must be 1 and `fingers` unset.
    #[serde(default, skip_serializing_if = "FingerGains::is_hand_file")]
    pub finger_gains: FingerGains,
    /// The hold tests' loads (default the protocol's).
    #[serde(default, skip_serializing_if = "Loads::is_protocol")]
    pub loads: Loads,
    /// The object's mass, kg, whatever the density (DexGraspBench: 0.1); None (default):
    /// density × the volume of its pieces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_mass: Option<f64>,
}

impl ValidationConfig {
    /// The hold tests in the order they are run and reported.
    pub fn tests(&self) -> Vec<LoadTest> {
        match self.loads {
            Loads::Protocol => self.protocol.tests(),
            Loads::ForceOnly { .. } => FORCE_ONLY
                .iter()
                .map(|&(name, d)| LoadTest {
                    name,
                    gravity_dir: [0.0; 3],
                    force_dir: d,
                })
                .collect(),
        }
    }
}

impl ValidationConfig {
    /// The defaults of a protocol: its physics preset, the stages and criteria above.
    ///
    /// `gravity6` stiffens the fingers (kp ×5, force limit ×2) for a firmer hold. `force6`
    /// is BimanDexGraspBench's `fc` test (see [`Protocol::Force6`]); `force6-v2` holds its hands
    /// on mocap wrists with our geometry; `force6-v1` keeps the hand files' gains. `bimangrasp` is the Isaac validator: fingers at kp 1000 (armature
    /// 0.1, damping 0, see [`FingerDrive`]) limited to the authors' hand files' ±0.9 N·m
    /// (±0.7245 on J1), no pregrasp or squeeze stage (the hold tests start at the grasp pose
    /// with the squeezed targets, gravity on from the first step), the contact-normal
    /// squeeze, elliptic cones at impratio 10, pass on a hand within PhysX's 1 cm contact
    /// offset; `bimangrasp-v1` without the force limit, the stiff friction and the offset.
    pub fn for_protocol(protocol: Protocol) -> Self {
        let (kp, force) = match protocol {
            Protocol::Gravity6 => (5.0, 2.0),
            _ => (1.0, 1.0),
        };
        let mut cfg = ValidationConfig {
            protocol,
            physics: protocol.physics(),
            stages: Stages::default(),
            criteria: Criteria::default(),
            penetration: Penetration::default(),
            finger_kp_scale: kp,
            finger_force_scale: force,
            force_scale: 1.0,
            convex_fc: ConvexFcSettings::default(),
            fingers: None,
            finger_gains: FingerGains::HandFile,
            loads: Loads::Protocol,
            object_mass: None,
        };
        if matches!(protocol, Protocol::Bimangrasp | Protocol::BimangraspV1) {
            cfg.stages = Stages {
                pregrasp_scale: 1.0,
                squeeze_scale: 1.0,
                grasp_seconds: 0.0,
                squeeze_seconds: 0.0,
                squeeze: Squeeze::ContactNormal,
                ..Stages::default()
            };
            cfg.criteria.pose_limits = false;
            cfg.fingers = Some(FingerDrive {
                kp: 1000.0,
                force_limit: None,
                distal_force_limit: None,
                armature: 0.1,
                damping: 0.0,
            });
        }
        if protocol == Protocol::Bimangrasp {
            cfg.fingers = Some(FingerDrive {
                kp: 1000.0,
                force_limit: Some(0.9),
                distal_force_limit: Some(0.7245),
                armature: 0.1,
                damping: 0.0,
            });
            cfg.criteria.contact_distance = 0.01;
        }
        if matches!(protocol, Protocol::Force6 | Protocol::Force6V2) {
            // Each grasp's own closing (BimanDexGraspBench reads the file's). `gravity6` keeps
            // the 0.9 / 1.1 scaling: with its stiff fingers (kp ×5) the 1 cm squeeze held
            // fewer grasps of the embedded objects (docs/validation.md).
            cfg.stages.squeeze = Squeeze::Designed;
            cfg.finger_gains = FingerGains::DexGraspBench;
            cfg.loads = Loads::ForceOnly { newtons: 1.0 };
            cfg.object_mass = Some(0.1);
            cfg.stages.grasp_seconds = 1.0;
            cfg.stages.squeeze_seconds = 1.0;
            cfg.stages.target_levels = Some(25);
            cfg.criteria.check_every = Some(0.2);
            cfg.criteria.require_contact = false;
            cfg.penetration.gate_at = GatePose::Pregrasp;
            cfg.penetration.inter_hand_gate = Some(0.01);
            cfg.penetration.self_gate = Some(0.01);
        }
        cfg
    }

    /// Reads a config from JSON; unknown keys are refused, naming the key and the file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            file: path.display().to_string(),
            source: e,
        })?;
        let cfg: ValidationConfig =
            serde_json::from_str(&text).map_err(|e| ConfigError::Parse {
                file: path.display().to_string(),
                message: e.to_string(),
            })?;
        cfg.check().map_err(|message| ConfigError::Invalid {
            file: path.display().to_string(),
            message,
        })?;
        Ok(cfg)
    }

    /// Checks ranges; the message names the field.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("physics.timestep", self.physics.timestep),
            ("stages.hold_seconds", self.stages.hold_seconds),
            ("criteria.max_displacement", self.criteria.max_displacement),
            ("criteria.max_rotation_deg", self.criteria.max_rotation_deg),
            ("finger_kp_scale", self.finger_kp_scale),
            ("finger_force_scale", self.finger_force_scale),
            ("penetration.gate", self.penetration.gate),
            ("convex_fc.f_min", self.convex_fc.f_min),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{name} must be a positive number, got {v}"));
            }
        }
        let non_negative = [
            ("stages.grasp_seconds", self.stages.grasp_seconds),
            ("stages.squeeze_seconds", self.stages.squeeze_seconds),
            ("force_scale", self.force_scale),
            ("penetration.pattern_depth", self.penetration.pattern_depth),
            ("stages.contact_reach", self.stages.contact_reach),
            ("stages.contact_push", self.stages.contact_push),
        ];
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{name} must be zero or positive, got {v}"));
            }
        }
        for (name, v) in [
            (
                "penetration.inter_hand_gate",
                self.penetration.inter_hand_gate,
            ),
            ("penetration.self_gate", self.penetration.self_gate),
        ] {
            if let Some(v) = v {
                if !(v >= 0.0 && v.is_finite()) {
                    return Err(format!(
                        "{name} must be zero or positive (or null for no gate), got {v}"
                    ));
                }
            }
        }
        if let Some(h) = self.physics.hand_friction {
            if !(h >= 0.0 && h.is_finite()) {
                return Err(format!("physics.hand_friction must be zero or positive (or null for the object's), got {h}"));
            }
            if !self.physics.friction_everywhere {
                return Err("physics.hand_friction needs physics.friction_everywhere true (without it the hand files' own friction applies)".into());
            }
            if self.physics.hand_solref.is_some() || self.physics.hand_solimp.is_some() {
                return Err("physics.hand_friction cannot go with physics.hand_solref / hand_solimp: the object's geoms take priority in their contacts with a hand, so the hands' contact softness would be ignored".into());
            }
        }
        if let Some(f) = &self.fingers {
            if !(f.kp > 0.0 && f.kp.is_finite()) {
                return Err(format!(
                    "fingers.kp must be a positive number, got {}",
                    f.kp
                ));
            }
            if !(f.armature >= 0.0
                && f.armature.is_finite()
                && f.damping >= 0.0
                && f.damping.is_finite())
            {
                return Err(format!(
                    "fingers.armature and fingers.damping must be zero or positive, got {} and {}",
                    f.armature, f.damping
                ));
            }
            for (name, limit) in [
                ("fingers.force_limit", f.force_limit),
                ("fingers.distal_force_limit", f.distal_force_limit),
            ] {
                if let Some(l) = limit {
                    if !(l > 0.0 && l.is_finite()) {
                        return Err(format!(
                            "{name} must be a positive number (or null for none), got {l}"
                        ));
                    }
                }
            }
            if self.finger_kp_scale != 1.0 || self.finger_force_scale != 1.0 {
                return Err(format!(
                    "fingers sets the finger drives outright: finger_kp_scale and finger_force_scale must be 1, got {} and {}",
                    self.finger_kp_scale, self.finger_force_scale
                ));
            }
        }
        if self.convex_fc.enabled && self.convex_fc.max_contacts < 2 {
            return Err(format!(
                "convex_fc.max_contacts must be at least 2 (force closure needs two contacts), got {}; set convex_fc.enabled to false to skip the metric",
                self.convex_fc.max_contacts
            ));
        }
        if let Some(mu) = self.convex_fc.mu {
            if !(mu >= 0.0 && mu.is_finite()) {
                return Err(format!("convex_fc.mu must be zero or positive (or null for MuJoCo's contact friction), got {mu}"));
            }
        }
        if let Some(t) = self.criteria.check_every {
            if !(t > 0.0 && t.is_finite()) {
                return Err(format!("criteria.check_every must be a positive number of seconds (or null for the end only), got {t}"));
            }
        }
        if let Some(n) = self.stages.target_levels {
            if n == 0 {
                return Err(
                    "stages.target_levels must be at least 1 (or null for a new target every step)"
                        .into(),
                );
            }
        }
        if let Some(m) = self.object_mass {
            if !(m > 0.0 && m.is_finite()) {
                return Err(format!("object_mass must be a positive number of kilograms (or null for density × volume), got {m}"));
            }
        }
        if let Loads::ForceOnly { newtons } = self.loads {
            if !(newtons >= 0.0 && newtons.is_finite()) {
                return Err(format!(
                    "loads.force_only.newtons must be zero or positive, got {newtons}"
                ));
            }
        }
        if self.finger_gains == FingerGains::DexGraspBench
            && (self.fingers.is_some()
                || self.finger_kp_scale != 1.0
                || self.finger_force_scale != 1.0)
        {
            return Err("finger_gains dexgraspbench sets every finger drive: leave fingers unset and finger_kp_scale, finger_force_scale at 1".into());
        }
        if !(self.criteria.contact_distance >= 0.0 && self.criteria.contact_distance.is_finite()) {
            return Err(format!(
                "criteria.contact_distance must be zero or positive, got {}",
                self.criteria.contact_distance
            ));
        }
        if self.criteria.early_stop_factor.is_nan() || self.criteria.early_stop_factor < 1.0 {
            return Err(format!(
                "criteria.early_stop_factor must be at least 1, got {}",
                self.criteria.early_stop_factor
            ));
        }
        Ok(())
    }
}

impl Default for ValidationConfig {
    fn default() -> Self {
        Self::for_protocol(Protocol::Gravity6)
    }
}

/// A config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read validation config {file}: {source}")]
    Read {
        file: String,
        source: std::io::Error,
    },
    #[error("validation config {file}: {message} (see `pipeline validate --help` and a run's validation.json)")]
    Parse { file: String, message: String },
    #[error("validation config {file}: {message}")]
    Invalid { file: String, message: String },
}
