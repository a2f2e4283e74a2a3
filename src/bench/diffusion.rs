//! The diffusion sampler against the optimiser on one object: sampling, polishing, and
//! the optimiser at its default length, each timed over the same batch.
use std::time::Instant;

use crate::diffusion::DiffusionModel;
use crate::energy::{Bimanual, EnergyConfig, Variant};
use crate::object::{ObjectModel, PlanningObject};
use crate::optimize::{optimize_variant, polish, OptimizeSettings};

/// What [`diffusion`] measured (seconds for the whole batch).
#[derive(Clone, Debug)]
pub struct DiffusionBench {
    pub batch: usize,
    pub steps: usize,
    pub optimise_iters: u32,
    pub sample_seconds: f64,
    /// (iterations, seconds) of each polish length measured.
    pub polish_seconds: Vec<(u32, f64)>,
    pub optimise_seconds: f64,
}

impl DiffusionBench {
    /// Sampled-and-polished grasps per second with the `k`-th polish length.
    pub fn diffusion_rate(&self, k: usize) -> f64 {
        self.batch as f64 / (self.sample_seconds + self.polish_seconds[k].1).max(1e-12)
    }
    /// Optimised grasps per second.
    pub fn optimiser_rate(&self) -> f64 {
        self.batch as f64 / self.optimise_seconds.max(1e-12)
    }
}

/// Samples `batch` grasps of `object` with `steps` DDIM steps, polishes them with each
/// of `polish_iters` iterations, and optimises `batch` grasps with `optimise_iters`, all on
/// `threads` threads (the optimiser's pool; the network on rayon's global pool).
pub fn diffusion(
    object: &ObjectModel,
    model: &DiffusionModel,
    config: &EnergyConfig,
    batch: usize,
    steps: usize,
    polish_iters: &[u32],
    optimise_iters: u32,
    threads: usize,
) -> anyhow::Result<DiffusionBench> {
    let (left, right) = super::hands()?;
    let hands = Bimanual::new(&left, &right);
    let settings = OptimizeSettings {
        iters: 0,
        batch,
        seed: 0,
        threads,
        record_every: 0,
        ..OptimizeSettings::default()
    };
    let planning = PlanningObject::from_model(object, config)?;
    let t0 = Instant::now();
    let feature = model.feature(&object.sdf, &nalgebra::Matrix3::identity());
    let starts = model.sample(&feature, &object.name, 0, batch, steps, hands)?;
    let sample_seconds = t0.elapsed().as_secs_f64();
    let mut polish_seconds = Vec::new();
    for &k in polish_iters {
        let t1 = Instant::now();
        polish(
            &planning,
            hands,
            Variant::Diffusion,
            config,
            &OptimizeSettings {
                iters: k,
                ..settings.clone()
            },
            &starts,
            &mut (),
        )?;
        polish_seconds.push((k, t1.elapsed().as_secs_f64()));
    }
    let t2 = Instant::now();
    optimize_variant(
        object,
        hands,
        Variant::Baseline,
        config,
        &OptimizeSettings {
            iters: optimise_iters,
            ..settings.clone()
        },
        &mut (),
    )?;
    let optimise_seconds = t2.elapsed().as_secs_f64();
    Ok(DiffusionBench {
        batch,
        steps,
        optimise_iters,
        sample_seconds,
        polish_seconds,
        optimise_seconds,
    })
}
