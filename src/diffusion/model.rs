//! The model on disk (a folder: `denoiser.safetensors` and `manifest.json`) and sampling
//! from it (DDIM, deterministic under the seed).
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::features::{basis_points, encode};
use super::net::{normal, time_embedding, Architecture, Denoiser, NoiseSchedule, Tensor, Weights};
use crate::hand::{Bimanual, HandModel, HandPose, Side, NUM_JOINTS, POSE_DIM};
use crate::object::ObjectField;

/// The weights' file in a model folder.
pub const WEIGHTS_FILE: &str = "denoiser.safetensors";
/// The manifest's file in a model folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The numbers in a grasp vector: both hands' poses.
pub const GRASP_DIM: usize = 2 * POSE_DIM;

/// The command that rebuilds the shipped model (README, errors).
pub const REBUILD_COMMAND: &str = "scripts/train_diffusion.sh";

/// Errors of loading and using a model, each with the way out.
#[derive(Debug, thiserror::Error)]
pub enum DiffusionError {
    #[error("no diffusion model at {path}. Fix: build it with `{REBUILD_COMMAND}` (or `pipeline train --data RUN_DIR --out {path}`), or pass --diffusion-model DIR")]
    Missing { path: String },
    #[error("the diffusion model at {path} does not fit: {reason}. Fix: train it again for these hands with `{REBUILD_COMMAND}` (or `pipeline train --data RUN_DIR --out {path}`)")]
    Mismatch { path: String, reason: String },
    #[error("the diffusion model at {path} is damaged: {reason}. Fix: rebuild it with `{REBUILD_COMMAND}`")]
    Damaged { path: String, reason: String },
}

/// The basis point set a model was trained with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BasisSpec {
    pub seed: u64,
    pub points: usize,
    pub radius: f64,
}

/// Per-number mean and standard deviation of the training grasps (the network sees
/// (x − mean) / std).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalisation {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

/// One object of the training data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainedObject {
    pub name: String,
    /// SHA-256 of the mesh file (or of an embedded mesh's numbers): what "seen in
    /// training" is decided by.
    pub mesh_sha256: String,
    /// Verified grasps of it in the data.
    pub grasps: usize,
    /// Held back from the gradient steps: its grasps give the validation loss and choose
    /// the polish length.
    pub held_out: bool,
}

/// Where the training grasps came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSpec {
    /// The run folders read.
    pub runs: Vec<String>,
    /// Variants whose grasps were used.
    pub variants: Vec<String>,
    /// A grasp is used when it passed this protocol …
    pub protocol: String,
    /// … at this density, kg/m³, and no penetration gate.
    pub rho: f64,
    /// Rotated copies of each object (the identity first) the training draws from.
    pub rotations: usize,
    /// Grasps in the data (training and held out).
    pub grasps: usize,
    /// Grasps the run folders hold in all, verified or not.
    pub candidates: usize,
}

/// The training's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSettings {
    pub seed: u64,
    pub steps: u64,
    pub batch: usize,
    pub learning_rate: f64,
    pub warmup_steps: u64,
    /// Validation loss every this many steps.
    pub eval_every: u64,
    /// Checkpoint every this many steps.
    pub checkpoint_every: u64,
    /// Which weights the model keeps (models trained before the choice kept the last).
    #[serde(default)]
    pub keep: Keep,
}

/// Which of a training's weights the model file holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Keep {
    /// The weights at the end of the training.
    #[default]
    Last,
    /// The weights at the evaluation with the lowest held-out loss (the last ones when no
    /// object is held out): a denoiser that starts to learn its training objects' grasps by
    /// heart stops generalising long before the end.
    Best,
}

/// One row of the loss curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossRow {
    pub step: u64,
    /// Mean training loss over the steps since the previous row.
    pub train: f64,
    /// Loss on the held-out objects' grasps (fixed draws).
    pub validation: Option<f64>,
}

/// Everything that decides a model, beside its weights (`manifest.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub program: String,
    pub architecture: Architecture,
    pub parameters: usize,
    pub noise: NoiseSchedule,
    pub basis: BasisSpec,
    pub normalisation: Normalisation,
    /// SHA-256 of the two hands' MJCF: a model fits only the hands it was trained for.
    pub hands_sha256: String,
    pub data: DataSpec,
    pub objects: Vec<TrainedObject>,
    pub training: TrainSettings,
    pub losses: Vec<LossRow>,
    /// The step whose weights the file holds, when not the last ([`Keep::Best`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kept_step: Option<u64>,
    /// SHA-256 of `denoiser.safetensors`.
    pub weights_sha256: String,
}

/// SHA-256 of the hands' MJCF, the fingerprint a model is matched on.
pub fn hands_sha256() -> String {
    let mut h = Sha256::new();
    for side in Side::BOTH {
        h.update(crate::hand::mjcf(side).as_bytes());
    }
    hex(&h.finalize())
}

pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A loaded model: the manifest, the weights and what sampling precomputes.
pub struct DiffusionModel {
    pub manifest: Manifest,
    pub path: PathBuf,
    denoiser: Denoiser,
    basis: Vec<Vector3<f64>>,
    alpha_bar: Vec<f64>,
}

impl DiffusionModel {
    /// Reads the model folder `dir` and checks it against the hands in this build.
    pub fn load(dir: &Path) -> Result<DiffusionModel, DiffusionError> {
        let path = dir.display().to_string();
        let (wf, mf) = (dir.join(WEIGHTS_FILE), dir.join(MANIFEST_FILE));
        if !wf.is_file() || !mf.is_file() {
            return Err(DiffusionError::Missing { path });
        }
        let damaged = |reason: String| DiffusionError::Damaged {
            path: path.clone(),
            reason,
        };
        let manifest: Manifest =
            serde_json::from_slice(&std::fs::read(&mf).map_err(|e| damaged(e.to_string()))?)
                .map_err(|e| damaged(format!("{}: {e}", mf.display())))?;
        let bytes = std::fs::read(&wf).map_err(|e| damaged(e.to_string()))?;
        if hex(&Sha256::digest(&bytes)) != manifest.weights_sha256 {
            return Err(damaged(format!(
                "{WEIGHTS_FILE} does not match the manifest's weights_sha256"
            )));
        }
        if manifest.hands_sha256 != hands_sha256() {
            return Err(DiffusionError::Mismatch {
                path,
                reason: "it was trained for other hand models (hands_sha256 differs)".into(),
            });
        }
        if manifest.architecture.grasp_dim != GRASP_DIM {
            return Err(DiffusionError::Mismatch {
                path,
                reason: format!(
                    "its grasps have {} numbers, these hands {GRASP_DIM}",
                    manifest.architecture.grasp_dim
                ),
            });
        }
        let weights: Weights =
            super::safetensors::read(&bytes).map_err(|e| damaged(e.to_string()))?;
        for (name, inputs, outputs) in manifest.architecture.layers() {
            let ok = weights
                .get(&format!("{name}.weight"))
                .is_some_and(|t| t.shape == [outputs, inputs])
                && weights
                    .get(&format!("{name}.bias"))
                    .is_some_and(|t| t.shape == [outputs]);
            if !ok {
                return Err(damaged(format!(
                    "layer {name} is missing or has the wrong shape"
                )));
            }
        }
        Ok(Self::from_parts(manifest, weights, dir.to_path_buf()))
    }

    /// A model from a manifest and weights in memory.
    pub fn from_parts(manifest: Manifest, weights: Weights, path: PathBuf) -> DiffusionModel {
        let basis = basis_points(
            manifest.basis.seed,
            manifest.basis.points,
            manifest.basis.radius,
        );
        let alpha_bar = manifest.noise.alpha_bar();
        DiffusionModel {
            path,
            denoiser: Denoiser::new(manifest.architecture, weights),
            manifest,
            basis,
            alpha_bar,
        }
    }

    /// The training object with this mesh hash, if the model saw it.
    pub fn seen(&self, mesh_sha256: &str) -> Option<&TrainedObject> {
        self.manifest
            .objects
            .iter()
            .find(|o| o.mesh_sha256 == mesh_sha256)
    }

    /// The object feature of `field` as the model reads it (rotated by `rotation`).
    pub fn feature(&self, field: &dyn ObjectField, rotation: &Matrix3<f64>) -> Vec<f32> {
        encode(field, &self.basis, self.manifest.basis.radius, rotation)
    }

    /// `n` grasps of the object with feature `feature`, by `steps` DDIM steps (η = 0)
    /// from noise drawn for grasp i from its own stream (tag `dualgrasp/diffusion`, `seed`,
    /// `object`, i): the same seed gives the same grasps, bit for bit on any CPU and thread
    /// count, and grasp i does not depend on the others in the batch. Joints are clamped
    /// into the hands' ranges.
    pub fn sample(
        &self,
        feature: &[f32],
        object: &str,
        seed: u64,
        n: usize,
        steps: usize,
        hands: Bimanual<&HandModel>,
    ) -> Result<Vec<Bimanual<HandPose>>, DiffusionError> {
        let arch = &self.manifest.architecture;
        let dim = arch.grasp_dim;
        if feature.len() != arch.feature_dim {
            return Err(DiffusionError::Mismatch {
                path: self.path.display().to_string(),
                reason: format!(
                    "it reads object features of {} numbers, not {}",
                    arch.feature_dim,
                    feature.len()
                ),
            });
        }
        let mut x = Vec::with_capacity(n * dim);
        for i in 0..n {
            let mut rng = noise_rng(seed, object, i);
            x.extend((0..dim).map(|_| normal(&mut rng)));
        }
        // Every grasp shares the feature and, at each step, the time: one row of each.
        let features = Tensor::matrix(1, feature.len(), feature.to_vec());
        let t_max = self.alpha_bar.len();
        let steps = steps.clamp(1, t_max);
        let times: Vec<usize> = (0..steps)
            .map(|i| (steps - i) * t_max / steps - 1)
            .collect();
        // The whole loop on one of rayon's threads, so that its products split between
        // them without a hand-over from this thread at every layer.
        rayon::scope(|_| {
            for (k, &t) in times.iter().enumerate() {
                let ab = self.alpha_bar[t];
                let ab_prev = if k + 1 < times.len() {
                    self.alpha_bar[times[k + 1]]
                } else {
                    1.0
                };
                let xt = Tensor::matrix(n, dim, x.iter().map(|&v| v as f32).collect());
                let temb = time_embedding(&[t as f64], arch.time_dim);
                let eps = self.denoiser.predict_noise(&xt, &temb, &features).data;
                for (xi, &e) in x.iter_mut().zip(&eps) {
                    let e = e as f64;
                    let x0 = ((*xi - (1.0 - ab).sqrt() * e) / ab.sqrt()).clamp(-5.0, 5.0);
                    *xi = ab_prev.sqrt() * x0 + (1.0 - ab_prev).sqrt() * e;
                }
            }
        });
        let norm = &self.manifest.normalisation;
        let ranges = hands.map(|h| h.joint_ranges());
        Ok(x.chunks(dim)
            .map(|g| {
                let v: Vec<f64> = g
                    .iter()
                    .enumerate()
                    .map(|(j, z)| z * norm.std[j] + norm.mean[j])
                    .collect();
                let pose = |side: Side, off: usize| {
                    let mut p = HandPose::from_slice(&v[off..off + POSE_DIM]).expect("31 numbers");
                    for (q, r) in p.joints.iter_mut().zip(&ranges[side]).take(NUM_JOINTS) {
                        *q = q.clamp(r[0], r[1]);
                    }
                    // Gram–Schmidt now, so the stored 6D rotation is orthonormal.
                    HandPose::from_rotation(p.translation, &p.rotation(), p.joints)
                };
                Bimanual::new(pose(Side::Left, 0), pose(Side::Right, POSE_DIM))
            })
            .collect())
    }

    /// Writes `weights` and `manifest` (its `weights_sha256` filled in) into `dir`, each
    /// atomically.
    pub fn write(dir: &Path, manifest: &mut Manifest, weights: &Weights) -> anyhow::Result<()> {
        use anyhow::Context as _;
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        manifest.weights_sha256 = hex(&Sha256::digest(save_tensors(
            weights,
            &dir.join(WEIGHTS_FILE),
        )?));
        crate::files::write_atomically(
            &dir.join(MANIFEST_FILE),
            (serde_json::to_string_pretty(manifest)? + "\n").as_bytes(),
        )?;
        Ok(())
    }
}

/// Writes `tensors` as safetensors to `path` through a temporary file renamed into place
/// (an interrupted write leaves no partial file); returns the bytes written.
pub(crate) fn save_tensors(
    tensors: &std::collections::BTreeMap<String, Tensor>,
    path: &Path,
) -> anyhow::Result<Vec<u8>> {
    use anyhow::Context as _;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let bytes = super::safetensors::write(tensors);
    std::fs::write(&tmp, &bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(bytes)
}

fn noise_rng(seed: u64, object: &str, index: usize) -> ChaCha8Rng {
    crate::optimize::tagged_rng(b"dualgrasp/diffusion", seed, object, index)
}

#[cfg(test)]
mod speed {
    /// Sampling throughput of the shipped model, wall and CPU time (`cargo test --release
    /// --lib sampling_speed -- --ignored --nocapture`).
    #[test]
    #[ignore]
    fn sampling_speed() {
        use crate::hand::{Bimanual, HandModel, Side};
        let model = super::DiffusionModel::load(&crate::diffusion::resolve_model_path(
            crate::diffusion::DEFAULT_MODEL,
        ))
        .unwrap();
        let (l, r) = (
            HandModel::load(Side::Left).unwrap(),
            HandModel::load(Side::Right).unwrap(),
        );
        let field = crate::object::SphereField {
            centre: nalgebra::Vector3::zeros(),
            radius: 0.08,
        };
        let feature = model.feature(&field, &nalgebra::Matrix3::identity());
        let cpu = || -> f64 {
            std::fs::read_dir("/proc/self/task")
                .map(|d| {
                    d.filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
                        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
                        .sum::<f64>()
                        / 1e9
                })
                .unwrap_or(0.0)
        };
        for n in [16, 32, 64] {
            let (t, c) = (std::time::Instant::now(), cpu());
            let reps = 4u64;
            for i in 0..reps {
                model
                    .sample(&feature, "sphere", i, n, 25, Bimanual::new(&l, &r))
                    .unwrap();
            }
            let per = (reps as usize * n) as f64;
            println!(
                "{n} grasps × 25 steps: {:.2} ms a grasp, {:.2} CPU-ms a grasp ({} threads)",
                t.elapsed().as_secs_f64() / per * 1e3,
                (cpu() - c) / per * 1e3,
                rayon::current_num_threads()
            );
        }
    }
}
