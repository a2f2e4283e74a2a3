//! Validation settings: protocol, physics, stage timing, pass criteria, penetration gate.
//! Every field has a documented default; a run writes the config it used next to its results.
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::scene::PhysicsOptions;

mod protocol;
mod settings;

use protocol::FORCE_ONLY;
pub use protocol::{LoadTest, Loads, Protocol};
pub use settings::{
    ConvexFcSettings, Criteria, FingerDrive, FingerGains, GatePose, Penetration, Squeeze, Stages,
    LOST_WITHOUT_LIMITS,
};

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
        self.check_numbers()?;
        self.check_hand_friction()?;
        self.check_fingers()?;
        self.check_options()
    }

    /// The numbers that must be positive, or zero or positive, and the optional gates.
    fn check_numbers(&self) -> Result<(), String> {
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
        Ok(())
    }

    /// The hands' own friction: a number ≥ 0, only with friction everywhere and without the
    /// hands' contact softness.
    fn check_hand_friction(&self) -> Result<(), String> {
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
        Ok(())
    }

    /// The finger drives set outright: positive gain and limits, the scales left at 1.
    fn check_fingers(&self) -> Result<(), String> {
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
        Ok(())
    }

    /// The optional settings: the metric's contacts and μ, the check interval, the target
    /// levels, the fixed mass, the loads, the finger gains, the contact distance and the
    /// early stop.
    fn check_options(&self) -> Result<(), String> {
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
