//! What the grasp record holds of the optimiser's settings and of each grasp's closing:
//! the settings a run was made with ([`OptimizeSettings`], its [`Schedule`] and
//! [`ContactRedraw`]), a row of its energy history ([`HistoryRow`]) and a grasp's designed
//! pregrasp and squeeze ([`Closing`]). They are data here, below the optimiser; the
//! optimiser (`crate::optimize`, which re-exports them) anneals with them and designs the
//! closings (`crate::optimize::closing`).
use serde::{Deserialize, Serialize};

use crate::energy::EnergyBreakdown;
use crate::hand::{Bimanual, HandPose, NUM_JOINTS};

/// Settings of one optimisation run (serde; unknown keys rejected; missing keys default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimizeSettings {
    /// Annealing iterations (default [`DEFAULT_ITERS`]; the schedule is stretched over them, see
    /// [`Schedule::over`]).
    pub iters: u32,
    /// Grasps per object (default 64).
    pub batch: usize,
    /// Random seed (default 0).
    pub seed: u64,
    /// Worker threads (default 0: rayon's default, one per core).
    pub threads: usize,
    /// Contact re-draw rule (default: probability 0.5).
    pub contact_redraw: ContactRedraw,
    /// Record the history (and call the observer) every this many iterations
    /// (default 50; 0: only at the start and the end).
    pub record_every: u32,
    /// Temperature, step and RMSProp constants.
    pub schedule: Schedule,
    /// How each grasp's squeeze is designed after the optimiser (default BODex's; left out
    /// of the files when it is, so files written before the choice existed read as they were).
    #[serde(skip_serializing_if = "SqueezeDesign::is_bodex")]
    pub squeeze: SqueezeDesign,
}

/// The default annealing length: the proposal's cooling (written for 5000 iterations) spread
/// eight times slower, which holds more grasps in simulation and keeps the contacts on the
/// surface (docs/results.md). The CLI's `--iters` default is this constant too.
pub const DEFAULT_ITERS: u32 = 40000;

impl Default for OptimizeSettings {
    fn default() -> Self {
        OptimizeSettings {
            iters: DEFAULT_ITERS,
            batch: 64,
            seed: 0,
            threads: 0,
            contact_redraw: ContactRedraw::default(),
            record_every: 50,
            schedule: Schedule::default(),
            squeeze: SqueezeDesign::default(),
        }
    }
}

/// How the squeeze past each grasp is designed (`crate::optimize::closing`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SqueezeDesign {
    /// BODex's: `2·q_grasp − q_pre`, every contact commanded as far in as it was opened.
    #[default]
    Bodex,
    /// The balanced squeeze (`crate::optimize::closing::balanced_squeeze`): forces that
    /// balance on the object, against BimanDexGraspBench's finger drives.
    Balanced,
}

impl SqueezeDesign {
    /// Whether this is the default (kept out of settings files, which then read as before).
    pub fn is_bodex(&self) -> bool {
        *self == SqueezeDesign::Bodex
    }
}

/// Temperature, step and RMSProp constants (defaults: BimanGrasp / DexGraspNet).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    /// T_0 (18).
    pub starting_temperature: f64,
    /// Temperature factor per period (0.95).
    pub temperature_decay: f64,
    /// Iterations per temperature period (30).
    pub annealing_period: u32,
    /// s_0, the step size (0.005).
    pub step_size: f64,
    /// Step factor per period (0.95).
    pub step_size_decay: f64,
    /// Iterations per step period (50).
    pub step_size_period: u32,
    /// RMSProp averaging factor of g² (0.98).
    pub mu: f64,
    /// ε of Δ = s g / (√ema + ε) (1e-6).
    pub epsilon: f64,
    /// The run length, in iterations, the two periods are written for (5000): a run of
    /// `iters` iterations uses periods × iters / length, rounded ([`Schedule::over`]), so
    /// that every run cools to the same final temperature and step size whatever its
    /// length. At 5000 iterations the periods are exactly BimanGrasp's per-iteration
    /// schedule; 0 keeps the periods as written (per iteration) at any length. Missing in
    /// files written before it existed: 5000, as those runs' periods were used at 5000 or
    /// as written.
    #[serde(default = "default_schedule_length")]
    pub length: u32,
}

fn default_schedule_length() -> u32 {
    5000
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule {
            starting_temperature: 18.0,
            temperature_decay: 0.95,
            annealing_period: 30,
            step_size: 0.005,
            step_size_decay: 0.95,
            step_size_period: 50,
            mu: 0.98,
            epsilon: 1e-6,
            length: default_schedule_length(),
        }
    }
}

impl Schedule {
    /// Checks ranges; the message names the field.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("starting_temperature", self.starting_temperature),
            ("step_size", self.step_size),
            ("epsilon", self.epsilon),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!(
                    "schedule.{name} must be a positive number, got {v}"
                ));
            }
        }
        for (name, v) in [
            ("temperature_decay", self.temperature_decay),
            ("step_size_decay", self.step_size_decay),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(format!(
                    "schedule.{name} must be in (0, 1] (a factor per period), got {v}"
                ));
            }
        }
        if !(self.mu >= 0.0 && self.mu < 1.0) {
            return Err(format!(
                "schedule.mu must be in [0, 1) (RMSProp's averaging factor), got {}",
                self.mu
            ));
        }
        for (name, v) in [
            ("annealing_period", self.annealing_period),
            ("step_size_period", self.step_size_period),
        ] {
            if v == 0 {
                return Err(format!("schedule.{name} must be at least 1 iteration"));
            }
        }
        Ok(())
    }

    /// The schedule a run of `iters` iterations anneals with: both periods stretched by
    /// iters / length (rounded, at least 1), `length` then equal to `iters`. The identity
    /// when `iters` equals `length` or `length` is 0.
    pub fn over(&self, iters: u32) -> Schedule {
        if self.length == 0 || iters == self.length {
            return *self;
        }
        let stretch = |period: u32| {
            ((period as f64 * iters as f64 / self.length as f64).round() as u32).max(1)
        };
        Schedule {
            annealing_period: stretch(self.annealing_period),
            step_size_period: stretch(self.step_size_period),
            length: iters,
            ..*self
        }
    }

    /// T_k.
    pub fn temperature(&self, k: u32) -> f64 {
        self.starting_temperature
            * self
                .temperature_decay
                .powi((k / self.annealing_period.max(1)) as i32)
    }

    /// s_k.
    pub fn step(&self, k: u32) -> f64 {
        self.step_size
            * self
                .step_size_decay
                .powi((k / self.step_size_period.max(1)) as i32)
    }
}

/// How often a contact index is re-drawn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ContactRedraw {
    /// A fixed probability per index and iteration (DexGraspNet: 0.5).
    Constant(f64),
    /// BimanGrasp's release: min(0.9, 0.5 · √(T_k / T_0)).
    Release,
}

impl Default for ContactRedraw {
    fn default() -> Self {
        ContactRedraw::Constant(0.5)
    }
}

impl ContactRedraw {
    /// The probability at temperature `t` (starting temperature `t0`).
    pub fn probability(&self, t: f64, t0: f64) -> f64 {
        match *self {
            ContactRedraw::Constant(p) => p,
            ContactRedraw::Release => (0.5 * (t / t0).sqrt()).min(0.9),
        }
    }
}

/// One row of the energy history: batch means after `iteration` iterations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// Iterations completed.
    pub iteration: u32,
    /// Temperature of the last iteration (T_0 at iteration 0).
    pub temperature: f64,
    /// Step size of the last iteration.
    pub step: f64,
    /// Fraction of proposals accepted since the previous row.
    pub acceptance: f64,
    /// Lowest total energy in the batch.
    pub best_total: f64,
    /// Per-term means over the batch.
    pub mean: EnergyBreakdown,
}

/// The closing of a grasp without its own (a record written before grasps carried one):
/// DexGraspBench's recipe for static grasps, the finger angles × 0.9 (pregrasp) and × 1.1
/// (squeeze).
pub const SCALED_PREGRASP: f64 = 0.9;
/// See [`SCALED_PREGRASP`].
pub const SCALED_SQUEEZE: f64 = 1.1;
/// A grasp's designed finger joint angles before (pregrasp) and past (squeeze) its grasp, per
/// hand; the wrist poses are the grasp's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Closing {
    /// The fingers opened until each contact is [`CLOSING_DEPTH`](crate::optimize::closing::CLOSING_DEPTH) out.
    pub pregrasp: Bimanual<[f64; NUM_JOINTS]>,
    /// The targets past the grasp ([`SqueezeDesign`]), clamped to the joint ranges.
    pub squeeze: Bimanual<[f64; NUM_JOINTS]>,
}

impl Closing {
    /// The [`SCALED_PREGRASP`] / [`SCALED_SQUEEZE`] closing of `poses`.
    pub fn scaled(poses: &Bimanual<HandPose>) -> Closing {
        Closing {
            pregrasp: poses.map(|p| p.joints.map(|q| q * SCALED_PREGRASP)),
            squeeze: poses.map(|p| p.joints.map(|q| q * SCALED_SQUEEZE)),
        }
    }
}
