//! The paper's fifth row: a conditional DDPM over both hands' grasps, trained on the grasps
//! this program verified itself, sampled for a new object and polished by a few
//! iterations of the annealer (variant `diffusion`).
//!
//! - [`features`]: the object encoding, a basis point set of signed distances;
//! - [`net`]: the denoiser (a residual MLP in our own f32 code, the same bits on every
//!   CPU), its gradients, its noise schedule and its optimiser; [`gemm`] its matrix
//!   product, [`detmath`] its exponential, logarithm, sine and cosine, [`safetensors`] its
//!   weights' file format;
//! - [`data`]: the training set from run folders (grasps that passed a protocol at a
//!   density and no gate), augmented by rotations;
//! - [`train`]: the training loop with checkpoints and resume;
//! - [`model`]: the model folder (weights and manifest) and DDIM sampling.
pub mod data;
pub mod detmath;
pub mod features;
pub mod gemm;
pub mod model;
pub mod net;
pub mod safetensors;
pub mod train;

pub use data::{build as build_training_set, mesh_sha256, DataOptions, TrainingSet};
pub use model::{DiffusionError, DiffusionModel, Manifest, GRASP_DIM, REBUILD_COMMAND};
pub use train::{train, train_until};

use crate::energy::{EnergyConfig, Variant};
use crate::hand::{Bimanual, HandModel};
use crate::object::{ObjectModel, PlanningObject};
use crate::optimize::{polish, Observer, OptimizeError, OptimizeSettings};
use crate::run::record::{OptimizeResult, SampledBy};

/// The default model folder, relative to the working directory (then to the source tree).
pub const DEFAULT_MODEL: &str = "models/diffusion";

/// DDIM steps of a sample (of the 1000 the model was trained with).
pub const DEFAULT_STEPS: usize = 25;

/// Annealer iterations that polish each sample.
pub const DEFAULT_POLISH: u32 = 1000;

/// How a run samples the `diffusion` variant, as its spec stores it.
pub use crate::run::DiffusionSettings;

/// The model folder a user means by `path`: as given when it exists, else the shipped one
/// in the source tree this program was built from.
pub fn resolve_model_path(path: &str) -> std::path::PathBuf {
    let p = std::path::PathBuf::from(path);
    if p.is_dir() || path != DEFAULT_MODEL {
        return p;
    }
    let built = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_MODEL);
    if built.is_dir() {
        built
    } else {
        p
    }
}

/// `settings.batch` grasps of `object` sampled from `model` (seed `settings.seed`) and
/// polished by `polish_iters` iterations under `energy_config`.
pub fn sample_and_polish(
    object: &ObjectModel,
    hands: Bimanual<&HandModel>,
    model: &DiffusionModel,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    steps: usize,
    polish_iters: u32,
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    let feature = model.feature(&object.sdf, &nalgebra::Matrix3::identity());
    let starts = model
        .sample(
            &feature,
            &object.name,
            settings.seed,
            settings.batch,
            steps,
            hands,
        )
        .map_err(|e| OptimizeError::Settings(e.to_string()))?;
    let planning = PlanningObject::from_model(object, energy_config)?;
    let mut result = polish(
        &planning,
        hands,
        Variant::Diffusion,
        energy_config,
        &OptimizeSettings {
            iters: polish_iters,
            ..settings.clone()
        },
        &starts,
        observer,
    )?;
    let seen = mesh_sha256(object)
        .map(|h| model.seen(&h).is_some())
        .map_err(|e| OptimizeError::Settings(format!("{e:#}")))?;
    result.sampled = Some(SampledBy {
        weights_sha256: model.manifest.weights_sha256.clone(),
        steps,
        seen_in_training: seen,
    });
    Ok(result)
}
