//! The experiment of `pipeline run`: what was asked for ([`RunSpec`]), its cells and what
//! each still needs ([`Cell`], [`CellState`]), running it ([`run`]: resumable, shardable),
//! where each result lives in the run folder ([`RunDir`]), and reading it back for the
//! tables.
//!
//! Layout of a run folder:
//! - `run.json`: the [`RunSpec`] (objects, variants, densities, optimiser settings, energy
//!   and validation configs, program version): everything that decides the results;
//! - `<variant>/<object>/grasps.json`, `history.csv`: the optimiser's output (planned on
//!   the full mesh; `<variant>-<k>views/<object>/` when planned on k observed views);
//! - `<variant>/<object>/validation.json`, `tests.csv`: the validator's (with `--validate`)
//!   under the run's first protocol (`validation` in run.json); under each further
//!   protocol (`more_validations`, from `--protocol a,b,c`) `validation.<protocol>.json`
//!   and `tests.<protocol>.csv` beside them, validating the same grasps;
//! - `<variant>/<object>/error.txt`: why that object failed (it is retried on resume);
//! - `summary.md`, `summary.csv`, `summary.json`, `report.html`: built from the above.
//!
//! Every file is written atomically, and an object counts as finished only once its last
//! file is in place, so a killed run resumes at the first unfinished object.
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::energy::{EnergyConfig, Variant};
use crate::object::{Scaling, Units};
use crate::optimize::record::GRASPS_FILE;
use crate::optimize::{OptimizeResult, OptimizeSettings};
use crate::partial::PartialSettings;
use crate::validate::{ObjectValidation, ValidationConfig};

mod cell;
pub mod friction;
mod runner;

pub use cell::{cells, cells_named, Cell, CellState};
pub use runner::{join_shared_run, run, RunOptions, RunOutcome};

/// One object of a run: its name in tables and how to load it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunObject {
    pub name: String,
    /// A mesh path or `embedded:<name>`.
    pub input: String,
}

/// Everything that decides a run's results (not the thread count: results do not depend on it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// `dualgrasp <version>`.
    pub program: String,
    /// `--objects` as given (`embedded` for the default objects).
    pub objects_arg: String,
    pub objects: Vec<RunObject>,
    pub scaling: Scaling,
    pub units: Units,
    pub variants: Vec<Variant>,
    /// Optimiser settings (batch, iterations, seed, schedule); `threads` is stored as 0.
    pub optimize: OptimizeSettings,
    /// The energy config per variant, in `variants` order.
    pub energy: Vec<EnergyConfig>,
    /// Whether grasps are validated in MuJoCo.
    pub validate: bool,
    /// Object densities of the validation, kg/m³.
    pub densities: Vec<f64>,
    /// The validation under the first protocol asked for.
    pub validation: ValidationConfig,
    /// The validations under the further protocols, in the order asked for (each a
    /// different protocol; absent from single-protocol runs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub more_validations: Vec<ValidationConfig>,
    /// Numbers of views to plan from besides the full mesh (`--observe 1,2,3`): the
    /// planner sees a GPIS fitted to a partial point cloud; validation uses the true mesh.
    #[serde(default)]
    pub observe: Vec<usize>,
    /// Sensor and GPIS settings of those observations.
    #[serde(default)]
    pub partial: PartialSettings,
    /// How the `diffusion` variant samples (absent when it is not run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diffusion: Option<crate::diffusion::DiffusionSettings>,
}

/// What the planner saw of the object: the grasps of a cell were planned on this.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannedOn {
    /// The full mesh (signed-distance grid).
    Full,
    /// A GPIS fitted to this many observed views.
    Views(usize),
}

impl PlannedOn {
    /// The folder name of a variant's cells under this condition: `baseline`,
    /// `baseline-3views`.
    pub fn folder(self, variant: Variant) -> String {
        match self {
            PlannedOn::Full => variant.to_string(),
            PlannedOn::Views(k) => format!("{variant}-{k}views"),
        }
    }

    /// `full mesh`, `1 view`, `3 views`.
    pub fn label(self) -> String {
        match self {
            PlannedOn::Full => "full mesh".into(),
            PlannedOn::Views(1) => "1 view".into(),
            PlannedOn::Views(k) => format!("{k} views"),
        }
    }
}

impl RunSpec {
    /// Every validation of the run: `validation`, then `more_validations`.
    pub fn validations(&self) -> Vec<&ValidationConfig> {
        std::iter::once(&self.validation)
            .chain(&self.more_validations)
            .collect()
    }

    /// The full mesh, then each number of views asked for.
    pub fn conditions(&self) -> Vec<PlannedOn> {
        std::iter::once(PlannedOn::Full)
            .chain(self.observe.iter().map(|&k| PlannedOn::Views(k)))
            .collect()
    }
}

/// A run folder.
#[derive(Debug, Clone)]
pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        RunDir { root: root.into() }
    }

    pub fn spec_path(&self) -> PathBuf {
        self.root.join("run.json")
    }

    /// `<root>/<folder>/<object>/`, the folder being a variant's under a condition
    /// ([`PlannedOn::folder`]).
    pub fn cell(&self, folder: &str, object: &str) -> PathBuf {
        self.root.join(folder).join(object)
    }

    pub fn grasps_path(&self, folder: &str, object: &str) -> PathBuf {
        self.cell(folder, object).join(GRASPS_FILE)
    }

    pub fn validation_path(&self, folder: &str, object: &str) -> PathBuf {
        self.cell(folder, object).join("validation.json")
    }

    /// The validation file of the run's `k`-th validation (0: `validation.json`, then
    /// `validation.<protocol>.json`).
    pub fn validation_path_of(
        &self,
        key: &str,
        object: &str,
        k: usize,
        config: &ValidationConfig,
    ) -> PathBuf {
        if k == 0 {
            self.validation_path(key, object)
        } else {
            self.cell(key, object)
                .join(format!("validation.{}.json", config.protocol))
        }
    }

    /// The per-test CSV of the run's `k`-th validation (0: `tests.csv`, then
    /// `tests.<protocol>.csv`).
    pub fn tests_path_of(
        &self,
        key: &str,
        object: &str,
        k: usize,
        config: &ValidationConfig,
    ) -> PathBuf {
        if k == 0 {
            self.cell(key, object).join("tests.csv")
        } else {
            self.cell(key, object)
                .join(format!("tests.{}.csv", config.protocol))
        }
    }

    /// What is on disk for one object × variant of `spec`'s run: validated only once every
    /// validation of the spec is.
    pub fn state_of(&self, spec: &RunSpec, key: &str, object: &str) -> CellState {
        match self.state(key, object) {
            CellState::Validated => {
                let all = spec
                    .validations()
                    .iter()
                    .enumerate()
                    .all(|(k, c)| self.validation_path_of(key, object, k, c).is_file());
                if all {
                    CellState::Validated
                } else {
                    CellState::Optimized
                }
            }
            other => other,
        }
    }

    /// Reads the `k`-th validation of a cell, if it is on disk.
    pub fn read_validation(
        &self,
        key: &str,
        object: &str,
        k: usize,
        config: &ValidationConfig,
    ) -> anyhow::Result<Option<ObjectValidation>> {
        let vp = self.validation_path_of(key, object, k, config);
        if !vp.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&vp)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", vp.display()))?;
        Ok(Some(serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{} is damaged ({e}); delete it and rerun with --resume",
                vp.display()
            )
        })?))
    }

    pub fn error_path(&self, folder: &str, object: &str) -> PathBuf {
        self.cell(folder, object).join(crate::files::ERROR_FILE)
    }

    /// Reads `run.json`.
    pub fn read_spec(&self) -> anyhow::Result<RunSpec> {
        let path = self.spec_path();
        let text = std::fs::read_to_string(&path).map_err(|e| {
            anyhow::anyhow!(
                "{} is not a run folder: cannot read {}: {e}",
                self.root.display(),
                path.display()
            )
        })?;
        serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: not a run spec written by `pipeline run`: {e}",
                path.display()
            )
        })
    }

    /// What is on disk for one object × variant.
    pub fn state(&self, folder: &str, object: &str) -> CellState {
        if self.validation_path(folder, object).is_file() {
            return CellState::Validated;
        }
        if self.grasps_path(folder, object).is_file() {
            return CellState::Optimized;
        }
        match std::fs::read_to_string(self.error_path(folder, object)) {
            Ok(msg) => CellState::Failed(msg.trim().to_string()),
            Err(_) => CellState::Pending,
        }
    }

    /// Reads one cell's results.
    pub fn read_cell(
        &self,
        folder: &str,
        object: &str,
    ) -> anyhow::Result<(OptimizeResult, Option<ObjectValidation>)> {
        let damaged =
            |e: anyhow::Error| anyhow::anyhow!("{e:#}; delete it and rerun with --resume");
        let grasps = OptimizeResult::read(&self.grasps_path(folder, object)).map_err(damaged)?;
        let vp = self.validation_path(folder, object);
        let validation = if vp.is_file() {
            let text = std::fs::read_to_string(&vp)
                .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", vp.display()))?;
            Some(serde_json::from_str(&text).map_err(|e| {
                anyhow::anyhow!(
                    "{} is damaged ({e}); delete it and rerun with --resume",
                    vp.display()
                )
            })?)
        } else {
            None
        };
        Ok((grasps, validation))
    }
}

/// The first field in which two specs differ (for a clear resume error), if any.
pub fn spec_difference(a: &RunSpec, b: &RunSpec) -> Option<String> {
    let (va, vb) = (serde_json::to_value(a).ok()?, serde_json::to_value(b).ok()?);
    first_difference("", &va, &vb)
}

fn first_difference(path: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(&p, v, w) {
                            return Some(d);
                        }
                    }
                    None => return Some(p),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).map(|k| {
                if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                }
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(&format!("{path}[{i}]"), v, w)),
        _ if a == b => None,
        _ => Some(if path.is_empty() {
            "(root)".into()
        } else {
            path.to_string()
        }),
    }
}
