//! The run folder ([`RunDir`]): where each file of a run lives, what is on disk for each
//! cell, and the checked reads of its files.
use std::path::PathBuf;

use super::record::{OptimizeResult, GRASPS_FILE};
use super::{CellState, RunSpec};
use crate::validate::{ObjectValidation, ValidationConfig};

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
