//! Training the denoiser on a [`TrainingSet`]: ε-prediction, AdamW with a warm-up and a
//! cosine decay, a validation loss on the held-out objects, checkpoints and resume.
//!
//! Every draw of step `s` (which grasps, which rotation, which time, which noise) comes from
//! the stream SHA-256("dualgrasp/train" ‖ seed ‖ s), so a resumed training takes exactly
//! the steps an uninterrupted one would, and the same seed gives the same weights.
use std::path::Path;

use anyhow::Context as _;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::data::{rotate_grasp, TrainingSet};
use super::model::{
    hands_sha256, hex, BasisSpec, DiffusionModel, Keep, LossRow, Manifest, Normalisation,
    TrainSettings, GRASP_DIM,
};
use super::net::{
    initial_weights, loss_and_gradients, normal, time_embedding, AdamW, Architecture,
    NoiseSchedule, Tensor, Weights,
};
use crate::progress::{Progress, Stage, Update};

/// Held-out draws the validation loss is measured on.
const VALIDATION_DRAWS: usize = 1024;

/// The checkpoint's sidecar.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct CheckpointInfo {
    step: u64,
    fingerprint: String,
    losses: Vec<LossRow>,
    /// The step and held-out loss of the best weights so far (kept under `b/`).
    #[serde(default)]
    best: Option<(u64, f64)>,
}

/// The folder a training keeps its checkpoint in, inside the output folder.
pub const CHECKPOINT_DIR: &str = ".checkpoint";

/// Mean and standard deviation of every number over the training objects' grasps under
/// all their rotations (the std at least 10⁻³).
pub fn normalisation(set: &TrainingSet) -> Normalisation {
    let mut sum = [0.0f64; GRASP_DIM];
    let mut sq = [0.0f64; GRASP_DIM];
    let mut n = 0.0;
    for o in set.objects.iter().filter(|o| !o.info.held_out) {
        for r in &o.rotations {
            for g in &o.grasps {
                let x = rotate_grasp(g, r);
                for j in 0..GRASP_DIM {
                    sum[j] += x[j];
                    sq[j] += x[j] * x[j];
                }
                n += 1.0;
            }
        }
    }
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let std = sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| (q / n - m * m).max(0.0).sqrt().max(1e-3))
        .collect();
    Normalisation { mean, std }
}

fn step_rng(seed: u64, tag: &[u8], step: u64) -> ChaCha8Rng {
    let mut h = Sha256::new();
    h.update(tag);
    h.update(seed.to_le_bytes());
    h.update(step.to_le_bytes());
    ChaCha8Rng::from_seed(h.finalize().into())
}

/// One batch: noisy inputs, time embeddings, features and the noise to predict.
struct Batch {
    x: Tensor,
    time: Tensor,
    feature: Tensor,
    noise: Tensor,
}

fn draw_batch(
    set: &TrainingSet,
    pairs: &[(usize, usize)],
    norm: &Normalisation,
    alpha_bar: &[f64],
    arch: &Architecture,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Batch {
    let (mut x, mut noise, mut feature, mut times) = (
        Vec::with_capacity(n * GRASP_DIM),
        Vec::with_capacity(n * GRASP_DIM),
        Vec::with_capacity(n * arch.feature_dim),
        Vec::with_capacity(n),
    );
    for _ in 0..n {
        let (o, g) = pairs[rng.random_range(0..pairs.len())];
        let object = &set.objects[o];
        let r = rng.random_range(0..object.rotations.len());
        let t = rng.random_range(0..alpha_bar.len());
        let x0 = rotate_grasp(&object.grasps[g], &object.rotations[r]);
        let ab = alpha_bar[t];
        for j in 0..GRASP_DIM {
            let e = normal(rng);
            let z = (x0[j] - norm.mean[j]) / norm.std[j];
            x.push((ab.sqrt() * z + (1.0 - ab).sqrt() * e) as f32);
            noise.push(e as f32);
        }
        feature.extend_from_slice(&object.features[r]);
        times.push(t as f64);
    }
    Batch {
        x: Tensor::matrix(n, GRASP_DIM, x),
        time: time_embedding(&times, arch.time_dim),
        feature: Tensor::matrix(n, arch.feature_dim, feature),
        noise: Tensor::matrix(n, GRASP_DIM, noise),
    }
}

fn loss(arch: &Architecture, w: &Weights, b: &Batch) -> f64 {
    super::net::loss(arch, w, &b.x, &b.time, &b.feature, &b.noise)
}

/// The learning rate of step `s`: linear warm-up, then a cosine down to 1 % at the end.
pub fn learning_rate(settings: &TrainSettings, s: u64) -> f64 {
    let lr = settings.learning_rate;
    if s < settings.warmup_steps {
        return lr * (s + 1) as f64 / settings.warmup_steps as f64;
    }
    let span = settings.steps.saturating_sub(settings.warmup_steps).max(1) as f64;
    let f = ((s - settings.warmup_steps) as f64 / span).min(1.0);
    lr * (0.01 + 0.99 * 0.5 * (1.0 + super::detmath::cos(std::f64::consts::PI * f)))
}

/// Trains a model on `set` and writes it into `out` (`denoiser.safetensors`,
/// `manifest.json`); checkpoints into `out/.checkpoint/` every `checkpoint_every` steps,
/// which `resume` continues (refused when the data or settings differ). Returns the
/// manifest written.
pub fn train(
    set: &TrainingSet,
    arch: Architecture,
    basis: BasisSpec,
    settings: &TrainSettings,
    out: &Path,
    resume: bool,
    progress: &dyn Progress,
) -> anyhow::Result<Manifest> {
    Ok(
        train_until(set, arch, basis, settings, out, resume, None, progress)?
            .expect("a training without a stop runs to its end"),
    )
}

/// [`train`], stopping after `stop` steps (if given and before the end) with the
/// checkpoint written, as an interrupted training would leave it: `None` then.
#[allow(clippy::too_many_arguments)]
pub fn train_until(
    set: &TrainingSet,
    arch: Architecture,
    basis: BasisSpec,
    settings: &TrainSettings,
    out: &Path,
    resume: bool,
    stop: Option<u64>,
    progress: &dyn Progress,
) -> anyhow::Result<Option<Manifest>> {
    let noise = NoiseSchedule { steps: 1000 };
    let alpha_bar = noise.alpha_bar();
    let norm = normalisation(set);
    let train_pairs = set.pairs(false);
    let held_pairs = set.pairs(true);
    let fingerprint = fingerprint(set, &arch, &basis, settings)?;
    let ckpt = out.join(CHECKPOINT_DIR);
    let mut state = starting_state(out, resume, &fingerprint, &arch, settings)?;
    // The held-out draws are the same at every evaluation.
    let validation = if held_pairs.is_empty() {
        None
    } else {
        let mut rng = step_rng(settings.seed, b"dualgrasp/train/validation", 0);
        Some(draw_batch(
            set,
            &held_pairs,
            &norm,
            &alpha_bar,
            &arch,
            VALIDATION_DRAWS,
            &mut rng,
        ))
    };
    let save_checkpoint = |state: &TrainingState| write_checkpoint(&ckpt, &fingerprint, state);
    let (mut running, mut count) = (0.0f64, 0u64);
    for s in state.start..settings.steps {
        let value = train_step(
            set,
            &train_pairs,
            (&norm, &alpha_bar),
            &arch,
            settings,
            &mut state.adam,
            s,
        )?;
        running += value;
        count += 1;
        let done = s + 1;
        if done % settings.eval_every == 0 || done == settings.steps {
            let v = validation
                .as_ref()
                .map(|b| loss(&arch, &state.adam.weights, b));
            if let (Keep::Best, Some(v)) = (settings.keep, v) {
                if state.best.as_ref().is_none_or(|(_, b, _)| v < *b) {
                    state.best = Some((done, v, state.adam.weights.clone()));
                }
            }
            state.losses.push(LossRow {
                step: done,
                train: running / count as f64,
                validation: v,
            });
            running = 0.0;
            count = 0;
        }
        if done % settings.checkpoint_every == 0 && done < settings.steps {
            save_checkpoint(&state)?;
        }
        if stop.is_some_and(|k| done >= k) && done < settings.steps {
            save_checkpoint(&state)?;
            return Ok(None);
        }
        progress.update(&Update {
            stage: Stage::Train,
            done,
            total: settings.steps,
            message: &loss_message(state.losses.last(), value),
        });
    }
    let trained = Trained {
        arch,
        basis,
        noise,
        norm,
    };
    let manifest = write_model(out, set, settings, trained, state)?;
    if ckpt.is_dir() {
        std::fs::remove_dir_all(&ckpt)
            .with_context(|| format!("cannot remove {}", ckpt.display()))?;
    }
    Ok(Some(manifest))
}

/// What a model was trained as: the network, the object features, the noise schedule, the
/// grasps' normalisation.
struct Trained {
    arch: Architecture,
    basis: BasisSpec,
    noise: NoiseSchedule,
    norm: Normalisation,
}

/// Writes the finished model into `out` (the best held-out weights if they came before
/// the last step and `settings` keep them, the last otherwise) and returns its manifest.
fn write_model(
    out: &Path,
    set: &TrainingSet,
    settings: &TrainSettings,
    trained: Trained,
    state: TrainingState,
) -> anyhow::Result<Manifest> {
    let Trained {
        arch,
        basis,
        noise,
        norm,
    } = trained;
    let TrainingState {
        adam, losses, best, ..
    } = state;
    let last = adam.weights;
    let (weights, kept_step) = match best {
        Some((step, _, w)) if step < settings.steps => (w, Some(step)),
        _ => (last, None),
    };
    let mut manifest = Manifest {
        program: format!("dualgrasp {}", env!("CARGO_PKG_VERSION")),
        architecture: arch,
        parameters: arch.parameters(),
        noise,
        basis,
        normalisation: norm,
        hands_sha256: hands_sha256(),
        data: set.spec.clone(),
        objects: set.objects.iter().map(|o| o.info.clone()).collect(),
        training: settings.clone(),
        losses,
        kept_step,
        weights_sha256: String::new(),
    };
    DiffusionModel::write(out, &mut manifest, &weights)?;
    Ok(manifest)
}

/// Training step `s`: a batch drawn with the step's seed from `pairs`, the loss and its
/// gradients, one AdamW step. Returns the batch's loss; an error if it is not finite.
fn train_step(
    set: &TrainingSet,
    pairs: &[(usize, usize)],
    (norm, alpha_bar): (&Normalisation, &[f64]),
    arch: &Architecture,
    settings: &TrainSettings,
    adam: &mut AdamW,
    s: u64,
) -> anyhow::Result<f64> {
    let mut rng = step_rng(settings.seed, b"dualgrasp/train", s);
    let batch = draw_batch(set, pairs, norm, alpha_bar, arch, settings.batch, &mut rng);
    let (value, grads) = loss_and_gradients(
        arch,
        &adam.weights,
        &batch.x,
        &batch.time,
        &batch.feature,
        &batch.noise,
    );
    if !value.is_finite() {
        anyhow::bail!("the training loss became {value} at step {s}. Fix: lower --learning-rate");
    }
    adam.step(&grads, learning_rate(settings, s));
    Ok(value)
}

/// The step, held-out loss and weights of the best held-out loss so far.
type BestWeights = (u64, f64, Weights);

/// Where a training stands: the optimiser (weights, moments, step), the loss rows so far,
/// the step to go on from, the best held-out weights.
struct TrainingState {
    adam: AdamW,
    losses: Vec<LossRow>,
    start: u64,
    best: Option<BestWeights>,
}

/// The state a training starts from: the checkpoint in `out` if there is one (refused
/// without `resume`), fresh weights otherwise.
fn starting_state(
    out: &Path,
    resume: bool,
    fingerprint: &str,
    arch: &Architecture,
    settings: &TrainSettings,
) -> anyhow::Result<TrainingState> {
    let ckpt = out.join(CHECKPOINT_DIR);
    Ok(if ckpt.join("checkpoint.json").is_file() {
        if !resume {
            anyhow::bail!("{} holds an unfinished training. Fix: pass --resume to continue it, or delete {} to start again", out.display(), ckpt.display());
        }
        read_checkpoint(&ckpt, fingerprint, arch)?
    } else {
        TrainingState {
            adam: AdamW::new(initial_weights(arch, settings.seed)),
            losses: Vec::new(),
            start: 0,
            best: None,
        }
    })
}

/// What a checkpoint must match to be resumed: the settings, the data's description and
/// every grasp number, hashed.
fn fingerprint(
    set: &TrainingSet,
    arch: &Architecture,
    basis: &BasisSpec,
    settings: &TrainSettings,
) -> anyhow::Result<String> {
    let mut h = Sha256::new();
    h.update(
        serde_json::to_string(&(
            arch,
            basis,
            settings,
            &set.spec,
            set.objects.iter().map(|o| &o.info).collect::<Vec<_>>(),
        ))?
        .as_bytes(),
    );
    for o in &set.objects {
        for g in &o.grasps {
            for v in g {
                h.update(v.to_le_bytes());
            }
        }
    }
    Ok(hex(&h.finalize()))
}

/// The training state in the checkpoint folder `ckpt`, refused when it was made with
/// another `fingerprint`, is damaged, or does not hold `arch`'s layers.
fn read_checkpoint(
    ckpt: &Path,
    fingerprint: &str,
    arch: &Architecture,
) -> anyhow::Result<TrainingState> {
    let info: CheckpointInfo =
        serde_json::from_str(&std::fs::read_to_string(ckpt.join("checkpoint.json"))?)
            .context("the checkpoint is damaged; delete it to start again")?;
    if info.fingerprint != fingerprint {
        anyhow::bail!("the checkpoint in {} was made with other data or settings. Fix: train with the same options, or delete it to start again", ckpt.display());
    }
    let path = ckpt.join("checkpoint.safetensors");
    let tensors = super::safetensors::read(
        &std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?,
    )
    .with_context(|| {
        format!(
            "{} is damaged; delete {} to start again",
            path.display(),
            ckpt.display()
        )
    })?;
    let pick = |prefix: &str| -> Weights {
        tensors
            .iter()
            .filter_map(|(k, v)| k.strip_prefix(prefix).map(|n| (n.to_string(), v.clone())))
            .collect()
    };
    for prefix in ["w/", "m/", "v/"] {
        let t = pick(prefix);
        let fits = arch.layers().iter().all(|(name, inputs, outputs)| {
            t.get(&format!("{name}.weight"))
                .is_some_and(|w| w.shape == [*outputs, *inputs])
                && t.get(&format!("{name}.bias"))
                    .is_some_and(|b| b.shape == [*outputs])
        });
        if !fits || t.len() != 2 * arch.layers().len() {
            anyhow::bail!(
                "{} does not hold this network's layers; delete {} to start again",
                path.display(),
                ckpt.display()
            );
        }
    }
    let mut adam = AdamW::new(pick("w/"));
    adam.m = pick("m/");
    adam.v = pick("v/");
    adam.step = info.step;
    let best = info.best.map(|(step, loss)| (step, loss, pick("b/")));
    Ok(TrainingState {
        adam,
        losses: info.losses,
        start: info.step,
        best,
    })
}

/// Writes the training state into the checkpoint folder `ckpt`: the weights, moments and
/// best weights (prefixes `w/`, `m/`, `v/`, `b/`) and `checkpoint.json`.
fn write_checkpoint(ckpt: &Path, fingerprint: &str, state: &TrainingState) -> anyhow::Result<()> {
    let TrainingState {
        adam, losses, best, ..
    } = state;
    std::fs::create_dir_all(ckpt)?;
    let mut map = std::collections::BTreeMap::new();
    for (k, v) in &adam.weights {
        map.insert(format!("w/{k}"), v.clone());
    }
    for (k, v) in &adam.m {
        map.insert(format!("m/{k}"), v.clone());
    }
    for (k, v) in &adam.v {
        map.insert(format!("v/{k}"), v.clone());
    }
    if let Some((_, _, w)) = best {
        for (k, v) in w {
            map.insert(format!("b/{k}"), v.clone());
        }
    }
    super::model::save_tensors(&map, &ckpt.join("checkpoint.safetensors"))?;
    let info = CheckpointInfo {
        step: adam.step,
        fingerprint: fingerprint.to_string(),
        losses: losses.to_vec(),
        best: best.as_ref().map(|(s, l, _)| (*s, *l)),
    };
    Ok(crate::files::write_atomically(
        &ckpt.join("checkpoint.json"),
        serde_json::to_string(&info)?.as_bytes(),
    )?)
}

/// The progress line: the last logged losses, or this step's loss before the first.
fn loss_message(last: Option<&LossRow>, value: f64) -> String {
    match last {
        Some(LossRow {
            train,
            validation: Some(v),
            ..
        }) => format!("loss {train:.4}, held-out {v:.4}"),
        Some(LossRow { train, .. }) => format!("loss {train:.4}"),
        None => format!("loss {value:.4}"),
    }
}
