//! The run folder ([`RunDir`]): where each file of a run lives, what is on disk for each
//! cell, the checked reads of its files and the writes of its validations.
use std::path::{Path, PathBuf};

use super::record::{OptimizeResult, GRASPS_FILE};
use super::{CellState, RunSpec};
use crate::files::{read_json, write_atomically, StoredFileError};
use crate::validate::{tests_csv, ObjectValidation, ValidationConfig};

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

    /// Reads the validation of a cell of `spec`'s run under the run's `k`-th validation
    /// ([`RunSpec::validations`]), if it is on disk: a named error when it is truncated or
    /// garbled (not JSON, not a validation file, not at the run's densities, a grasp without
    /// a result at each of them).
    pub fn read_validation(
        &self,
        spec: &RunSpec,
        folder: &str,
        object: &str,
        k: usize,
    ) -> Result<Option<ObjectValidation>, StoredFileError> {
        let Some(config) = spec.validations().get(k).copied() else {
            return Ok(None);
        };
        let path = self.validation_path_of(folder, object, k, config);
        if !path.is_file() {
            return Ok(None);
        }
        let v: ObjectValidation = read_json(&path, VALIDATION)?;
        check_validation(&path, spec, &v)?;
        Ok(Some(v))
    }

    /// Writes a cell's validation under the run's `k`-th validation (`config`): its
    /// `tests*.csv`, then its `validation*.json`, whose presence marks it done, each
    /// atomically; with no wall-clock seconds in it.
    pub fn write_validation(
        &self,
        folder: &str,
        object: &str,
        k: usize,
        config: &ValidationConfig,
        v: &ObjectValidation,
    ) -> anyhow::Result<()> {
        write_atomically(
            &self.tests_path_of(folder, object, k, config),
            tests_csv(object, &v.grasps, true).as_bytes(),
        )?;
        let untimed = ObjectValidation {
            seconds: 0.0,
            ..v.clone()
        };
        write_atomically(
            &self.validation_path_of(folder, object, k, config),
            serde_json::to_string(&untimed)?.as_bytes(),
        )?;
        Ok(())
    }

    pub fn error_path(&self, folder: &str, object: &str) -> PathBuf {
        self.cell(folder, object).join(crate::files::ERROR_FILE)
    }

    /// Reads `run.json`: a named error when it is missing, truncated or garbled.
    pub fn read_spec(&self) -> Result<RunSpec, StoredFileError> {
        read_json(&self.spec_path(), "run spec")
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

    /// Reads one cell's results: its grasps and its validation under the run's first
    /// validation, if it has one; named errors as [`OptimizeResult::read`] and
    /// [`RunDir::read_validation`] give them.
    pub fn read_cell(
        &self,
        spec: &RunSpec,
        folder: &str,
        object: &str,
    ) -> Result<(OptimizeResult, Option<ObjectValidation>), StoredFileError> {
        let grasps = OptimizeResult::read(&self.grasps_path(folder, object))?;
        Ok((grasps, self.read_validation(spec, folder, object, 0)?))
    }
}

/// What a validation file is called in errors.
const VALIDATION: &str = "validation file";

/// The checks of a validation file of `spec`'s run beyond its JSON structure: what the
/// tables index by density holds one entry per density of the run.
fn check_validation(
    path: &Path,
    spec: &RunSpec,
    v: &ObjectValidation,
) -> Result<(), StoredFileError> {
    let garbled = |detail: String| Err(StoredFileError::garbled(path, VALIDATION, detail));
    if v.densities != spec.densities {
        return garbled(format!(
            "validated at ρ = {:?}, the run at {:?}",
            v.densities, spec.densities
        ));
    }
    if v.masses.len() != v.densities.len() {
        return garbled(format!(
            "{} masses for {} densities",
            v.masses.len(),
            v.densities.len()
        ));
    }
    match v
        .grasps
        .iter()
        .find(|g| g.densities.len() != v.densities.len())
    {
        Some(g) => garbled(format!(
            "grasp {} has results at {} densities, not {}",
            g.index,
            g.densities.len(),
            v.densities.len()
        )),
        None => Ok(()),
    }
}
