//! The validator's throughput on real optimised grasps, against MuJoCo's own cost: validated
//! grasps per second, the same with `--fail-fast`, the validator's time per step against
//! bare `mj_step` calls replaying the same steps, the ceiling that cost allows, where
//! `mj_step`'s time goes, and what the convex force-closure metric costs.
use std::time::Instant;

use super::hands;
use crate::energy::Variant;
use crate::hand::{Bimanual, Side};
use crate::object::ObjectModel;
use crate::optimize::{optimize_variant, OptimizeSettings, Schedule};
use crate::validate::{
    poses_from_records, validate_batch, GraspOutcome, GraspPoses, ValidationConfig, Validator,
};

/// The densities the benchmark validates at, kg/m³.
pub const DENSITIES: [f64; 3] = [5000.0, 2500.0, 500.0];

/// What one validator benchmark measured.
#[derive(Debug, Clone)]
pub struct ValidateBench {
    pub object: String,
    pub grasps: usize,
    pub config: ValidationConfig,
    pub threads: usize,
    pub seconds: f64,
    /// Compiling the scenes.
    pub setup_seconds: f64,
    /// MuJoCo steps simulated over the batch (stages and holds, every density).
    pub steps: f64,
    pub gated: usize,
    /// Successes per density of [`DENSITIES`].
    pub successes: Vec<usize>,
    pub fail_fast: FailFastCompare,
    /// `None` when every grasp was gated (nothing to replay).
    pub bare: Option<BareStepCost>,
    pub convex_fc: ConvexFcCost,
}

impl ValidateBench {
    pub fn grasps_per_second(&self) -> f64 {
        self.grasps as f64 / self.seconds
    }

    /// Core time per simulated step, seconds.
    pub fn seconds_per_step(&self) -> f64 {
        self.seconds * self.threads.max(1) as f64 / self.steps.max(1.0)
    }
}

/// The same grasps with `--fail-fast`.
#[derive(Debug, Clone)]
pub struct FailFastCompare {
    pub seconds: f64,
    /// Whether every grasp × density has the same success.
    pub same_success: bool,
    /// Grasp × density whose failure pattern differs.
    pub other_pattern: usize,
}

/// The validator against bare `mj_step` calls, on one thread, on a few grasps.
#[derive(Debug, Clone)]
pub struct BareStepCost {
    pub grasps: usize,
    pub steps: usize,
    /// Validator wall time per step, seconds.
    pub validator_step: f64,
    /// Bare `mj_step` wall time per step, seconds.
    pub bare_step: f64,
    /// Whether the bare replay ends every test where the validator did.
    pub same_ends: bool,
    /// Contacts per step, on average.
    pub contacts_per_step: f64,
    /// Steps a simulated grasp took, and would take if every hold ran to its end.
    pub steps_per_grasp: f64,
    pub steps_per_grasp_full: f64,
    /// Shares of `mj_step`'s time (MuJoCo's own timers), percent: collision, its broad and
    /// narrow phases, making the constraints, the solver, kinematics and inertia.
    pub collision: f64,
    pub broad_phase: f64,
    pub narrow_phase: f64,
    pub make_constraints: f64,
    pub solver: f64,
    pub kinematics: f64,
}

impl BareStepCost {
    /// The validator's cost per step as a multiple of a bare `mj_step`.
    pub fn ratio(&self) -> f64 {
        self.validator_step / self.bare_step
    }

    /// The most grasps per second `threads` threads could validate at a bare step's cost,
    /// with this batch's steps a grasp (`full`: every hold to its end).
    pub fn ceiling(&self, threads: usize, full: bool) -> f64 {
        let steps = if full {
            self.steps_per_grasp_full
        } else {
            self.steps_per_grasp
        };
        threads.max(1) as f64 / (steps * self.bare_step)
    }
}

/// The cost of the convex force-closure metric.
#[derive(Debug, Clone)]
pub struct ConvexFcCost {
    pub solves: usize,
    pub seconds_per_solve: f64,
    pub mean_contacts: f64,
    pub max_contacts: usize,
    pub seconds_per_grasp: f64,
    /// Its share of the validation's core time, percent.
    pub share: f64,
    /// The batch without the metric: wall time, and whether its outcomes are the same.
    pub seconds_without: f64,
    pub same_without: bool,
}

/// Validates 16 baseline grasps of `object` (2000 iterations of the proposal's per-iteration
/// schedule, seed 0, so the figures stay comparable over time) under `config` at
/// [`DENSITIES`], with the self and inter-hand gates off so that every grasp is simulated;
/// then the comparisons of [`ValidateBench`].
pub fn validate(
    object: &ObjectModel,
    config: &ValidationConfig,
    threads: usize,
) -> anyhow::Result<ValidateBench> {
    let mut config = config.clone();
    config.penetration.inter_hand_gate = None;
    config.penetration.self_gate = None;
    let (sides, grasps) = bench_grasps(object, threads)?;
    let pieces = &object.convex()?.pieces;
    let t0 = Instant::now();
    let validator = Validator::new(&object.name, pieces, &sides, &DENSITIES, &config)?;
    let setup_seconds = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let outcomes = validate_batch(&validator, &grasps, threads, None)?;
    let seconds = t0.elapsed().as_secs_f64();
    let dt = config.physics.timestep;
    let (steps, stage_steps, simulated_densities) = simulated_steps(&config, &outcomes);
    let gated = outcomes.iter().filter(|g| g.gated).count();
    let successes = (0..DENSITIES.len())
        .map(|k| outcomes.iter().filter(|g| g.densities[k].success).count())
        .collect();

    // The batch validated again under a changed config: its outcomes and wall time.
    let again =
        |change: &dyn Fn(&mut ValidationConfig)| -> anyhow::Result<(Vec<GraspOutcome>, f64)> {
            let mut changed = config.clone();
            change(&mut changed);
            let validator = Validator::new(&object.name, pieces, &sides, &DENSITIES, &changed)?;
            let t0 = Instant::now();
            let outcomes = validate_batch(&validator, &grasps, threads, None)?;
            Ok((outcomes, t0.elapsed().as_secs_f64()))
        };
    let (fast, fast_seconds) = again(&|c| c.criteria.stop_at_first_failure = true)?;
    let fail_fast = compare_fail_fast(&outcomes, &fast, fast_seconds);

    let simulated = outcomes.iter().filter(|g| !g.gated).count().max(1) as f64;
    let hold_steps = (config.stages.hold_seconds / dt).round();
    let full =
        simulated_densities as f64 * (stage_steps + validator.tests().len() as f64 * hold_steps);
    let bare = bare_step_cost(&validator, &grasps, &outcomes, steps / simulated, full)?;

    // The metric's cost: the same batch without it, then its own time, read from one
    // worker's timers over the stages (the holds come after it and do not change it).
    let (outcomes_off, seconds_without) = again(&|c| c.convex_fc.enabled = false)?;
    let same_without = outcomes.iter().zip(&outcomes_off).all(|(a, b)| {
        a.densities
            .iter()
            .zip(&b.densities)
            .all(|(x, y)| x.success == y.success && x.tests == y.tests)
    });
    let mut stages_only = config.clone();
    stages_only.stages.hold_seconds = dt;
    let timer = Validator::new(&object.name, pieces, &sides, &DENSITIES, &stages_only)?;
    let mut ws = timer.workspace();
    for g in &grasps {
        timer.validate(g, &mut ws)?;
    }
    let (solves, solve_seconds) = ws.convex_fc_timing();
    let used: Vec<usize> = outcomes
        .iter()
        .flat_map(|g| &g.densities)
        .filter_map(|d| d.convex_fc.as_ref())
        .filter(|f| f.value.is_some())
        .map(|f| f.used)
        .collect();
    let core_seconds = seconds * threads.max(1) as f64;
    let convex_fc = ConvexFcCost {
        solves,
        seconds_per_solve: solve_seconds / solves.max(1) as f64,
        mean_contacts: used.iter().sum::<usize>() as f64 / used.len().max(1) as f64,
        max_contacts: used.iter().max().copied().unwrap_or(0),
        seconds_per_grasp: solve_seconds / grasps.len() as f64,
        share: 100.0 * solve_seconds / core_seconds,
        seconds_without,
        same_without,
    };
    Ok(ValidateBench {
        object: object.name.clone(),
        grasps: grasps.len(),
        config,
        threads,
        seconds,
        setup_seconds,
        steps,
        gated,
        successes,
        fail_fast,
        bare,
        convex_fc,
    })
}

/// The benchmark's grasps: 16 baseline grasps of `object` from 2000 iterations of the
/// proposal's per-iteration schedule, seed 0, with the sides they use.
fn bench_grasps(
    object: &ObjectModel,
    threads: usize,
) -> anyhow::Result<(Vec<Side>, Vec<GraspPoses>)> {
    let (left, right) = hands()?;
    let settings = OptimizeSettings {
        iters: 2000,
        batch: 16,
        threads,
        record_every: 2000,
        schedule: Schedule {
            length: 0,
            ..Default::default()
        },
        ..Default::default()
    };
    let variant = Variant::Baseline;
    let result = optimize_variant(
        object,
        Bimanual::new(&left, &right),
        variant,
        &variant.config(),
        &settings,
        &mut (),
    )?;
    Ok(poses_from_records(&result.grasps)?)
}

/// The MuJoCo steps the validation of `outcomes` under `config` took (the stages of each
/// grasp not gated, every hold test's), the steps of one grasp's stages, and how many
/// densities were simulated (one with a fixed mass: the others copy its outcome).
fn simulated_steps(config: &ValidationConfig, outcomes: &[GraspOutcome]) -> (f64, f64, usize) {
    let dt = config.physics.timestep;
    let stage_steps = ((config.stages.grasp_seconds + config.stages.squeeze_seconds) / dt).round();
    // A fixed mass simulates one density for all (the others are copies of its outcome).
    let simulated_densities = if config.object_mass.is_some() {
        1
    } else {
        DENSITIES.len()
    };
    let mut steps = 0.0;
    for g in outcomes {
        for d in g.densities.iter().take(simulated_densities) {
            if !g.gated {
                steps += stage_steps;
            }
            steps += d
                .tests
                .iter()
                .map(|t| (t.seconds / dt).round())
                .sum::<f64>();
        }
    }
    (steps, stage_steps, simulated_densities)
}

/// The fail-fast batch `fast` (validated in `seconds`) against the full one.
fn compare_fail_fast(
    outcomes: &[GraspOutcome],
    fast: &[GraspOutcome],
    seconds: f64,
) -> FailFastCompare {
    FailFastCompare {
        seconds,
        same_success: outcomes.iter().zip(fast).all(|(a, b)| {
            a.densities
                .iter()
                .zip(&b.densities)
                .all(|(x, y)| x.success == y.success)
        }),
        other_pattern: outcomes
            .iter()
            .zip(fast)
            .flat_map(|(a, b)| a.densities.iter().zip(&b.densities))
            .filter(|(x, y)| {
                x.failure.as_ref().map(|f| f.name()) != y.failure.as_ref().map(|f| f.name())
            })
            .count(),
    }
}

/// The validator against MuJoCo alone, on one thread, back to back on the same grasps: its
/// wall time per simulated step over that of bare `mj_step` calls replaying the same stages
/// and the same number of steps per test from the same states; then where `mj_step`'s time
/// goes, from MuJoCo's own timers.
fn bare_step_cost(
    validator: &Validator,
    grasps: &[crate::validate::GraspPoses],
    outcomes: &[GraspOutcome],
    steps_per_grasp: f64,
    steps_per_grasp_full: f64,
) -> anyhow::Result<Option<BareStepCost>> {
    let sample: Vec<usize> = (0..grasps.len())
        .filter(|&i| !outcomes[i].gated)
        .take(4)
        .collect();
    let mut ws = validator.workspace();
    let t0 = Instant::now();
    let mut check = Vec::with_capacity(sample.len());
    for &i in &sample {
        check.push(validator.validate(&grasps[i], &mut ws)?);
    }
    let validator_seconds = t0.elapsed().as_secs_f64();
    let (mut bare_steps, mut bare_seconds, mut same, mut contacts) = (0usize, 0.0, true, 0usize);
    for (&i, outcome) in sample.iter().zip(&check) {
        let r = validator.replay_bare(&grasps[i], outcome, &mut ws)?;
        bare_steps += r.steps;
        bare_seconds += r.seconds;
        same &= r.same;
        contacts += r.contacts;
    }
    if bare_steps == 0 {
        return Ok(None);
    }
    unsafe extern "C" fn now_ms() -> f64 {
        static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
        START.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e3
    }
    let before = ws.mujoco_timers();
    // SAFETY: set while no other thread steps MuJoCo (the batches have joined), and reset
    // right after.
    unsafe { mujoco_rs::mujoco_c::mjcb_time = Some(now_ms) };
    for (&i, outcome) in sample.iter().zip(&check) {
        validator.replay_bare(&grasps[i], outcome, &mut ws)?;
    }
    unsafe { mujoco_rs::mujoco_c::mjcb_time = None };
    let after = ws.mujoco_timers();
    let t: Vec<f64> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
    use mujoco_rs::mujoco_c::mjtTimer as T;
    let share = |k: T| 100.0 * t[k as usize] / t[T::mjTIMER_STEP as usize].max(1e-12);
    Ok(Some(BareStepCost {
        grasps: sample.len(),
        steps: bare_steps,
        validator_step: validator_seconds / bare_steps as f64,
        bare_step: bare_seconds / bare_steps as f64,
        same_ends: same,
        contacts_per_step: contacts as f64 / bare_steps as f64,
        steps_per_grasp,
        steps_per_grasp_full,
        collision: share(T::mjTIMER_POS_COLLISION),
        broad_phase: share(T::mjTIMER_COL_BROAD),
        narrow_phase: share(T::mjTIMER_COL_NARROW),
        make_constraints: share(T::mjTIMER_POS_MAKE) + share(T::mjTIMER_POS_PROJECT),
        solver: share(T::mjTIMER_CONSTRAINT),
        kinematics: share(T::mjTIMER_POS_KINEMATICS) + share(T::mjTIMER_POS_INERTIA),
    }))
}
