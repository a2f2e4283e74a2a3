//! Validation settings: protocol, physics, stage timing, pass criteria, penetration gate.
//! Every field has a documented default; a run writes the config it used next to its results.
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::scene::PhysicsOptions;

/// Which load tests follow the grasp stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// The Isaac Gym validator of DexGraspNet/BimanGrasp: six tests, gravity along −z, +z,
    /// +x, −x, +y, −y of the object (grasp) frame in turn.
    Gravity6,
    /// DexGraspBench: gravity stays along −z; a gravity-only test, then six tests adding an
    /// external force of `force_scale`·m·g on the object along ±x, ±y, ±z.
    Force6,
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Protocol::Gravity6 => "gravity6",
            Protocol::Force6 => "force6",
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
            Protocol::Gravity6 => AXES.iter().map(|&(name, d)| LoadTest { name, gravity_dir: d, force_dir: [0.0; 3] }).collect(),
            Protocol::Force6 => {
                let down = [0.0, 0.0, -1.0];
                let mut v = vec![LoadTest { name: "gravity", gravity_dir: down, force_dir: [0.0; 3] }];
                v.extend(AXES.iter().map(|&(name, d)| LoadTest { name, gravity_dir: down, force_dir: d }));
                v
            }
        }
    }

    /// The physics each protocol is defined with.
    pub fn physics(self) -> PhysicsOptions {
        match self {
            Protocol::Gravity6 => PhysicsOptions::isaac_like(),
            Protocol::Force6 => PhysicsOptions::dexgraspbench(),
        }
    }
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
}

impl Default for Stages {
    fn default() -> Self {
        Stages { pregrasp_scale: 0.9, squeeze_scale: 1.1, grasp_seconds: 0.4, squeeze_seconds: 0.4, hold_seconds: 2.0 }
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
    /// A hold stops early once the object is this many times `max_displacement` away: it is
    /// then falling freely and cannot come back, so the outcome cannot change.
    pub early_stop_factor: f64,
}

impl Default for Criteria {
    fn default() -> Self {
        Criteria { max_displacement: 0.05, max_rotation_deg: 15.0, require_contact: true, early_stop_factor: 3.0 }
    }
}

/// Penetration measured at the grasp pose (MuJoCo contact depths between the collision
/// geoms, before any step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Penetration {
    /// Grasps whose deepest hand–object penetration exceeds this are rejected without
    /// simulation (failure pattern "penetration"), m. DexGraspBench rejects above 1 cm.
    pub gate: f64,
    /// A failed grasp is blamed on inter-hand or self-penetration above this depth, m.
    pub pattern_depth: f64,
    /// Success is also reported among grasps whose hand–object depth is at most each of
    /// these, m (BimanGrasp's data set used 1.5 mm).
    pub thresholds: Vec<f64>,
}

impl Default for Penetration {
    fn default() -> Self {
        Penetration { gate: 0.01, pattern_depth: 0.002, thresholds: vec![0.0005, 0.001, 0.0015, 0.002, 0.005] }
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
    /// (at most 23), so the cap rarely bites; it bounds the solve time (0.4–0.7 ms at 10
    /// contacts, 1.3 ms at 24, on this 2-core machine under load) and keeps a grasp pressing with every link from scoring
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
        ConvexFcSettings { enabled: true, f_min: 1.0, max_contacts: 24, mu: None }
    }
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
}

impl ValidationConfig {
    /// The defaults of a protocol: its physics preset, the stages and criteria above.
    ///
    /// `gravity6` stiffens the fingers (kp ×5, force limit ×2) as the Isaac validator's
    /// stiff PD hold does; `force6` keeps the hand files' gains, like DexGraspBench's hand.
    pub fn for_protocol(protocol: Protocol) -> Self {
        let (kp, force) = match protocol {
            Protocol::Gravity6 => (5.0, 2.0),
            Protocol::Force6 => (1.0, 1.0),
        };
        ValidationConfig {
            protocol,
            physics: protocol.physics(),
            stages: Stages::default(),
            criteria: Criteria::default(),
            penetration: Penetration::default(),
            finger_kp_scale: kp,
            finger_force_scale: force,
            force_scale: 1.0,
            convex_fc: ConvexFcSettings::default(),
        }
    }

    /// Reads a config from JSON; unknown keys are refused, naming the key and the file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read { file: path.display().to_string(), source: e })?;
        let cfg: ValidationConfig =
            serde_json::from_str(&text).map_err(|e| ConfigError::Parse { file: path.display().to_string(), message: e.to_string() })?;
        cfg.check().map_err(|message| ConfigError::Invalid { file: path.display().to_string(), message })?;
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
        ];
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{name} must be zero or positive, got {v}"));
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
        if self.criteria.early_stop_factor.is_nan() || self.criteria.early_stop_factor < 1.0 {
            return Err(format!("criteria.early_stop_factor must be at least 1, got {}", self.criteria.early_stop_factor));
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
    Read { file: String, source: std::io::Error },
    #[error("validation config {file}: {message} (see `pipeline validate --help` and a run's validation.json)")]
    Parse { file: String, message: String },
    #[error("validation config {file}: {message}")]
    Invalid { file: String, message: String },
}
