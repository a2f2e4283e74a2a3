//! The optimiser stage: initialisation ([`Initializer`], BimanGrasp's mirrored
//! convex-hull placement) and the annealer ([`Annealer`], [`run`]), wired for one object
//! by [`optimize_object`] (what a CLI calls).
//!
//! Determinism: grasp `i` of object `name` with seed `s` draws everything (initial pose,
//! contacts, re-draws, Metropolis decisions) from its own ChaCha8 stream seeded by
//! SHA-256 of (`s`, `name`, `i`) ([`grasp_rng`]), and no state is shared between grasps,
//! so results are bit-identical for any thread count and for any batch size (grasp `i`
//! is the same in a batch of 8 and of 64).
//!
//! Measured on the embedded can (batch 64, 5000 iterations, 2 threads): with the seed's
//! slide form E_vew = (det GGᵀ)^(−1/2) at w_vew 1 (`vew_form: inverse_sqrt_det`), E_vew
//! is 10⁴–10⁷ while the hands are still far, the Metropolis test rejects almost every
//! proposal (acceptance < 2 %) and the hands never reach the object (mean E_dis stays
//! ≈ 2.1 m). With the release's (Πσ)^(−1/10) form, the default, acceptance starts near
//! 70 %, mean E_dis ends at 0.014 m and ≈ 13 grasps/s are optimised.
mod anneal;
mod init;

pub use anneal::{accept_or_reject, mean_breakdown, run, Annealer, Candidate, Chain, ContactRedraw, GraspProblem, HistoryRow, Observer, Progress, Schedule};
pub use init::{InitError, Initializer, CONE_HALF_ANGLE, HULL_INFLATION, JOINT_JITTER, SIDE_MARGIN, WRIST_DISTANCE};

use std::time::Instant;

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::energy::{Bimanual, BimanualEnergy, EnergyBreakdown, EnergyConfig, CONTACTS_PER_HAND};
use crate::hand::{HandModel, HandPose};
use crate::object::ObjectModel;

/// Settings of one optimisation run (serde; unknown keys rejected; missing keys default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimizeSettings {
    /// Annealing iterations (default 5000).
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
}

impl Default for OptimizeSettings {
    fn default() -> Self {
        OptimizeSettings { iters: 5000, batch: 64, seed: 0, threads: 0, contact_redraw: ContactRedraw::default(), record_every: 50, schedule: Schedule::default() }
    }
}

/// One optimised grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspRecord {
    /// Index in the batch (with the seed and object name it fixes the random stream).
    pub index: usize,
    /// Left pose, 31 numbers `[translation (3), rot6d (6), joints (22)]`.
    pub left: Vec<f64>,
    /// Right pose, same layout.
    pub right: Vec<f64>,
    /// Active contact candidates per hand.
    pub contacts: Bimanual<[usize; CONTACTS_PER_HAND]>,
    /// Final energy.
    pub energy: EnergyBreakdown,
    /// Energy of the initial grasp.
    pub initial_energy: EnergyBreakdown,
    /// Fraction of proposals accepted.
    pub acceptance: f64,
}

impl GraspRecord {
    /// The two poses.
    pub fn poses(&self) -> Bimanual<HandPose> {
        Bimanual::new(HandPose::from_slice(&self.left).expect("31 numbers"), HandPose::from_slice(&self.right).expect("31 numbers"))
    }
}

/// Wall-clock seconds of the stages.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OptimizeTimings {
    /// Hull, energy setup, initial grasps.
    pub setup_seconds: f64,
    /// The annealing loop.
    pub anneal_seconds: f64,
    /// Optimised bimanual grasps per second of annealing.
    pub grasps_per_second: f64,
}

/// The result for one object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimizeResult {
    /// Object name.
    pub object: String,
    /// The settings used.
    pub settings: OptimizeSettings,
    /// One record per grasp, in index order.
    pub grasps: Vec<GraspRecord>,
    /// Batch means per term, every `record_every` iterations (and at 0 and the end).
    pub history: Vec<HistoryRow>,
    /// Timings.
    pub timings: OptimizeTimings,
}

impl OptimizeResult {
    /// The history as CSV: `iteration,temperature,step,acceptance,best_total,` then the
    /// mean of every term.
    pub fn history_csv(&self) -> String {
        use std::fmt::Write as _;
        let mut s = format!("iteration,temperature,step,acceptance,best_total,{}\n", EnergyBreakdown::NAMES.join(","));
        for r in &self.history {
            let _ = write!(s, "{},{},{},{},{}", r.iteration, r.temperature, r.step, r.acceptance, r.best_total);
            for v in r.mean.values() {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
        s
    }
}

/// Errors of [`optimize_object`].
#[derive(Debug, thiserror::Error)]
pub enum OptimizeError {
    /// Settings out of range.
    #[error("invalid optimiser settings: {0}")]
    Settings(String),
    /// The initialiser could not be built.
    #[error(transparent)]
    Init(#[from] InitError),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
}

/// The random stream of grasp `index` of `object` under `seed`: ChaCha8 seeded with
/// SHA-256("dualgrasp/optimize" ‖ seed ‖ len(object) ‖ object ‖ index), integers little-endian.
pub fn grasp_rng(seed: u64, object: &str, index: usize) -> ChaCha8Rng {
    let mut h = Sha256::new();
    h.update(b"dualgrasp/optimize");
    h.update(seed.to_le_bytes());
    h.update((object.len() as u64).to_le_bytes());
    h.update(object.as_bytes());
    h.update((index as u64).to_le_bytes());
    ChaCha8Rng::from_seed(h.finalize().into())
}

/// Optimises `settings.batch` bimanual grasps of `object` (world = object frame, centred:
/// contact positions in E_fc etc. are taken relative to the origin) with both hands
/// (`hands.left` the left hand) under `energy_config`, calling `observer` every
/// `record_every` iterations. Runs on a local rayon pool of `settings.threads` threads.
pub fn optimize_object(
    object: &ObjectModel,
    hands: Bimanual<&HandModel>,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    if settings.batch == 0 {
        return Err(OptimizeError::Settings("batch must be at least 1".into()));
    }
    if let Err(e) = energy_config.validate() {
        return Err(OptimizeError::Settings(format!("energy config: {e}")));
    }
    let t0 = Instant::now();
    let mut builder = rayon::ThreadPoolBuilder::new();
    if settings.threads > 0 {
        builder = builder.num_threads(settings.threads);
    }
    let pool = builder.build()?;
    let init = Initializer::new(&object.mesh, &object.name, hands)?;
    let surface: Vec<Point3<f64>> = object.surface.iter().map(|s| s.position).collect();
    let energy = BimanualEnergy::new(hands, &object.sdf, &surface, Point3::origin(), energy_config.clone());
    let annealer = Annealer { schedule: settings.schedule, contact_redraw: settings.contact_redraw };
    let mut chains: Vec<Chain> = {
        use rayon::prelude::*;
        pool.install(|| {
            (0..settings.batch)
                .into_par_iter()
                .map_init(
                    || GraspProblem::scratch(&energy),
                    |scratch, i| {
                        let mut rng = grasp_rng(settings.seed, &object.name, i);
                        let state = init.sample(&mut rng);
                        Chain::new(&energy, state, rng, scratch)
                    },
                )
                .collect()
        })
    };
    let setup_seconds = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let history = run(&energy, &annealer, &mut chains, settings.iters, settings.record_every, &pool, observer);
    let anneal_seconds = t1.elapsed().as_secs_f64();
    let grasps = chains
        .iter()
        .enumerate()
        .map(|(index, c)| GraspRecord {
            index,
            left: c.current.state.poses.left.to_vec(),
            right: c.current.state.poses.right.to_vec(),
            contacts: c.current.state.contacts,
            energy: c.current.energy,
            initial_energy: c.initial,
            acceptance: if settings.iters > 0 { c.accepted as f64 / settings.iters as f64 } else { 0.0 },
        })
        .collect();
    Ok(OptimizeResult {
        object: object.name.clone(),
        settings: settings.clone(),
        grasps,
        history,
        timings: OptimizeTimings { setup_seconds, anneal_seconds, grasps_per_second: settings.batch as f64 / anneal_seconds.max(1e-12) },
    })
}
