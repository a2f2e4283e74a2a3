//! The optimiser's throughput: optimised grasps per second, and where an energy evaluation's
//! time goes at the optimised grasps.
use nalgebra::Point3;

use super::hands;
use crate::energy::{BimanualEnergy, EnergyConfig, EnergyProfile, GraspState, Variant, GRASP_DIM};
use crate::hand::Bimanual;
use crate::object::ObjectModel;
use crate::optimize::{optimize_variant, OptimizeSettings, PlanningObject};

/// One optimiser benchmark on one object.
#[derive(Debug, Clone)]
pub struct OptimizeBench {
    pub object: String,
    pub batch: usize,
    pub iters: u32,
    pub threads: usize,
    pub grasps_per_second: f64,
    pub anneal_seconds: f64,
    pub setup_seconds: f64,
    /// Core time per grasp-iteration over the run (annealing time × threads / iterations).
    pub seconds_per_grasp_iteration: f64,
    /// One energy evaluation with its gradient at the optimised grasps (the late,
    /// close-contact phase where most iterations are spent).
    pub seconds_per_evaluation: f64,
    /// The evaluations' profile at the optimised grasps, over `evaluations` of them.
    pub profile: EnergyProfile,
    pub evaluations: usize,
}

/// The settings of the benchmark: `batch` grasps × `iters` iterations on `threads`.
fn settings(batch: usize, iters: u32, threads: usize) -> OptimizeSettings {
    OptimizeSettings {
        iters,
        batch,
        threads,
        record_every: iters,
        ..Default::default()
    }
}

/// Optimises `batch` baseline grasps of `object` (energy `config`) and profiles the energy at
/// the optimised grasps.
pub fn optimize(
    object: &ObjectModel,
    config: &EnergyConfig,
    batch: usize,
    iters: u32,
    threads: usize,
) -> anyhow::Result<OptimizeBench> {
    let (left, right) = hands()?;
    let result = optimize_variant(
        object,
        Bimanual::new(&left, &right),
        Variant::Baseline,
        config,
        &settings(batch, iters, threads),
        &mut (),
    )?;
    let t = result.timings;
    // Where the time goes, on what the optimiser reads: the grid of the convex pieces, and
    // the pieces.
    let planning = PlanningObject::from_model(object, config)?;
    let energy = BimanualEnergy::new(
        Bimanual::new(&left, &right),
        planning.field,
        &planning.surface,
        Point3::origin(),
        config.clone(),
    )
    .with_pieces(&planning.pieces);
    let states = result
        .grasps
        .iter()
        .map(|g| g.state())
        .collect::<Result<Vec<GraspState>, _>>()?;
    let mut scratch = energy.scratch();
    scratch.profile = true;
    let mut grad = [0.0; GRASP_DIM];
    let evaluations = 2000;
    for i in 0..evaluations {
        energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad));
    }
    let p = scratch.timings;
    Ok(OptimizeBench {
        object: object.name.clone(),
        batch,
        iters,
        threads,
        grasps_per_second: t.grasps_per_second,
        anneal_seconds: t.anneal_seconds,
        setup_seconds: t.setup_seconds,
        seconds_per_grasp_iteration: t.anneal_seconds * threads.max(1) as f64
            / (batch as f64 * iters as f64),
        seconds_per_evaluation: (p.kinematics + p.contacts + p.pen + p.spen + p.bimpen + p.joints)
            / evaluations as f64
            * 1e-9,
        profile: p,
        evaluations,
    })
}

/// The optimised grasps per second on `object` alone (its grid and pieces built or read
/// from the cache first, outside the timing): for a folder of objects, one at a time.
pub fn optimize_rate(
    object: &ObjectModel,
    config: &EnergyConfig,
    batch: usize,
    iters: u32,
    threads: usize,
) -> anyhow::Result<f64> {
    let (left, right) = hands()?;
    PlanningObject::from_model(object, config)?;
    let result = optimize_variant(
        object,
        Bimanual::new(&left, &right),
        Variant::Baseline,
        config,
        &settings(batch, iters, threads),
        &mut (),
    )?;
    Ok(result.timings.grasps_per_second)
}
