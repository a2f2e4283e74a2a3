//! The grasp record: the optimiser's output for one object ([`OptimizeResult`], one
//! [`GraspRecord`] per grasp) and its files, `grasps.json` and `history.csv`. This module
//! owns the format: one writer ([`OptimizeResult::write`]), one reader
//! ([`OptimizeResult::read`]), and one rule: the files hold nothing of the machine that
//! made them (no wall-clock timings, no thread count), so the same seed gives the same
//! bytes; timings are for the terminal and `pipeline bench`.
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use serde::{Deserialize, Serialize};

mod settings;
pub use settings::{
    Closing, ContactRedraw, HistoryRow, OptimizeSettings, Schedule, SqueezeDesign, DEFAULT_ITERS,
    SCALED_PREGRASP, SCALED_SQUEEZE,
};

use crate::energy::terms::NUM_CONTACTS;
use crate::energy::{EnergyBreakdown, GraspState, Variant, CONTACTS_PER_HAND};
use crate::files::{read_json, write_atomically, StoredFileError};
use crate::hand::{Active, Bimanual, HandPose};
use crate::object::{
    ConvexDecomposition, ObjectInput, ObjectOptions, ObjectRef, PreparedMesh, Scaling, Units,
};

/// The grasps file of an object's folder.
pub const GRASPS_FILE: &str = "grasps.json";
/// The energy history of an object's folder.
pub const HISTORY_FILE: &str = "history.csv";
/// What a grasps file is called in errors.
const WHAT: &str = "grasps file";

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
    /// The hands of the grasp: `both`, or `left` / `right` for a single-hand grasp
    /// (the other hand is parked at [`parked_pose`](crate::optimize::parked_pose), outside the energy, and is to be
    /// left out of validation). Missing in older files: `both`.
    #[serde(default)]
    pub hands: Active,
    /// E_sp's optimised controller log-gains s_i (gain = base_gain · e^{s_i}, contact slots
    /// as in `contacts`, left then right). Written only when one is non-zero (E_sp was on).
    #[serde(default, skip_serializing_if = "all_zero")]
    pub log_gains: [f64; NUM_CONTACTS],
    /// The grasp's own pregrasp and squeeze finger angles ([`crate::optimize::closing`]), what the
    /// protocols with a closing stage and both exports use. Missing in files written before
    /// they were designed: those grasps close by the stages' 0.9 / 1.1 scaling.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closing: Option<Closing>,
}

fn all_zero(x: &[f64; NUM_CONTACTS]) -> bool {
    x.iter().all(|&v| v == 0.0)
}

impl GraspRecord {
    /// The two poses, or why they are not poses (31 numbers each; a record read by
    /// [`OptimizeResult::read`] has been checked).
    pub fn poses(&self) -> Result<Bimanual<HandPose>, crate::hand::HandError> {
        Ok(Bimanual::new(
            HandPose::from_slice(&self.left)?,
            HandPose::from_slice(&self.right)?,
        ))
    }

    /// The grasp's pregrasp and squeeze: its own, or, for a record written before grasps
    /// carried one, [`Closing::scaled`]; `true` when it is its own.
    pub fn closing_or_scaled(&self) -> Result<(Closing, bool), crate::hand::HandError> {
        match self.closing {
            Some(c) => Ok((c, true)),
            None => Ok((Closing::scaled(&self.poses()?), false)),
        }
    }

    /// The optimiser state this record holds (poses, contacts, log-gains).
    pub fn state(&self) -> Result<GraspState, crate::hand::HandError> {
        Ok(GraspState {
            poses: self.poses()?,
            contacts: self.contacts,
            log_gains: self.log_gains,
        })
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
    /// How to load the object again (file or embedded name, sizing), so the validator and
    /// the report can rebuild it from this file alone. Set by the caller that loaded it.
    #[serde(default)]
    pub source: Option<ObjectRef>,
    /// The variant run by [`optimize_variant`](crate::optimize::optimize_variant) (`None` from [`optimize_object`](crate::optimize::optimize_object), whose
    /// caller chose the weights).
    #[serde(default)]
    pub variant: Option<Variant>,
    /// The settings used.
    pub settings: OptimizeSettings,
    /// One record per grasp, in index order.
    pub grasps: Vec<GraspRecord>,
    /// Batch means per term, every `record_every` iterations (and at 0 and the end).
    pub history: Vec<HistoryRow>,
    /// Timings.
    pub timings: OptimizeTimings,
    /// For grasps sampled by the diffusion model: which model, and whether it was trained
    /// on this object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampled: Option<SampledBy>,
}

/// The diffusion model that sampled a cell's grasps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampledBy {
    /// SHA-256 of the model's weights.
    pub weights_sha256: String,
    /// DDIM steps per sample.
    pub steps: usize,
    /// The object's mesh is in the model's training manifest.
    pub seen_in_training: bool,
}

impl OptimizeResult {
    /// The history as CSV: `iteration,temperature,step,acceptance,best_total,` then the
    /// mean of every term.
    pub fn history_csv(&self) -> String {
        let header: Vec<String> = [
            "iteration",
            "temperature",
            "step",
            "acceptance",
            "best_total",
        ]
        .into_iter()
        .chain(EnergyBreakdown::NAMES)
        .map(String::from)
        .collect();
        let rows = self.history.iter().map(|r| {
            let head = [
                r.iteration.to_string(),
                r.temperature.to_string(),
                r.step.to_string(),
                r.acceptance.to_string(),
                r.best_total.to_string(),
            ];
            head.into_iter()
                .chain(r.mean.values().into_iter().map(|v| v.to_string()))
                .collect::<Vec<_>>()
        });
        crate::files::csv_text(std::iter::once(header).chain(rows))
    }

    /// Writes `history.csv`, then `grasps.json` (compact: these files are data, a run holds
    /// hundreds) into `dir`, both atomically; `grasps.json` last, so its presence marks the
    /// object optimised. Timings and the thread count are left out (zeroed).
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write_atomically(&dir.join(HISTORY_FILE), self.history_csv().as_bytes())?;
        let mut r = self.clone();
        r.timings = OptimizeTimings::default();
        r.settings.threads = 0;
        write_atomically(
            &dir.join(GRASPS_FILE),
            serde_json::to_string(&r)?.as_bytes(),
        )?;
        Ok(())
    }

    /// Reads a `grasps.json` file: a named error when it is truncated or garbled (not JSON,
    /// not a grasps file, a pose that is not 31 numbers).
    pub fn read(file: &Path) -> Result<Self, StoredFileError> {
        let result: OptimizeResult = read_json(file, WHAT)?;
        for g in &result.grasps {
            if let Err(e) = g.poses() {
                return Err(StoredFileError::garbled(
                    file,
                    WHAT,
                    format!("grasp {}: {e}", g.index),
                ));
            }
        }
        Ok(result)
    }

    /// The object of these grasps and its convex pieces: loaded from the recorded
    /// [`source`](Self::source), or, for an older file without one, from the object name
    /// with `scaling` and `units`; decomposed with `options` (pieces and cache folder).
    pub fn load_object(
        &self,
        scaling: Scaling,
        units: Units,
        options: &ObjectOptions,
    ) -> anyhow::Result<(PreparedMesh, ConvexDecomposition)> {
        let (input, scaling, units) = match &self.source {
            Some(s) => (s.input.clone(), s.scaling, s.units),
            None => (self.object.clone(), scaling, units),
        };
        let prepared = PreparedMesh::load(ObjectInput::parse(&input), &self.object, scaling, units)
            .with_context(|| format!("cannot load the object `{input}` of these grasps (paths are relative to the folder `pipeline optimize` ran in)"))?;
        let convex = prepared
            .convex(&self.object, &options.convex, options.cache_dir.as_deref())
            .with_context(|| format!("cannot decompose `{input}` into convex pieces"))?;
        Ok((prepared, convex))
    }
}

/// The grasps files named by `path`: the file itself, or `<path>/*/grasps.json` sorted
/// (a folder written by `pipeline optimize`).
pub fn grasp_files(path: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    if !path.is_dir() {
        anyhow::bail!("{} does not exist (give a grasps.json file or a folder written by `pipeline optimize`)", path.display());
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .with_context(|| format!("cannot list {}", path.display()))?
        .filter_map(|e| e.ok())
        .map(|e| e.path().join(GRASPS_FILE))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!(
            "no <object>/grasps.json under {} (run `pipeline optimize --out {}` first)",
            path.display(),
            path.display()
        );
    }
    Ok(files)
}
