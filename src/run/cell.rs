//! The cells of a run, one object under one variant and one planning condition, the one
//! rule of what a cell on disk still needs, and the run folder's cells as stored
//! ([`RunDir::folders`], [`StoredCell`]): what the tables, the exports and the training set
//! read a run through.
use super::record::OptimizeResult;
use super::{PlannedOn, RunDir, RunSpec};
use crate::energy::Variant;
use crate::files::StoredFileError;
use crate::validate::ObjectValidation;

/// One cell of a run: an object under one variant and one planning condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub seen: PlannedOn,
    /// Index of the variant in the spec's `variants` (and `energy`).
    pub variant_index: usize,
    pub variant: Variant,
    pub object: String,
}

impl Cell {
    /// The cell's folder under the run folder's root ([`PlannedOn::folder`]).
    pub fn folder(&self) -> String {
        self.seen.folder(self.variant)
    }

    /// `<folder>/<object>`, as the tables, the shard files and the terminal name a cell.
    pub fn name(&self) -> String {
        format!("{}/{}", self.folder(), self.object)
    }
}

/// Every cell of a run in the order `pipeline run` works: per object, per condition, per
/// variant.
pub fn cells(spec: &RunSpec) -> Vec<Cell> {
    let mut out = Vec::new();
    for o in &spec.objects {
        for seen in spec.conditions() {
            for (k, &v) in spec.variants.iter().enumerate() {
                out.push(Cell {
                    seen,
                    variant_index: k,
                    variant: v,
                    object: o.name.clone(),
                });
            }
        }
    }
    out
}

/// The cells of `spec` named in `names` (as [`Cell::name`] writes them), in run order; a
/// name that is no cell of the spec is left out.
pub fn cells_named(spec: &RunSpec, names: &[String]) -> Vec<Cell> {
    let wanted: std::collections::HashSet<&str> = names.iter().map(String::as_str).collect();
    cells(spec)
        .into_iter()
        .filter(|c| wanted.contains(c.name().as_str()))
        .collect()
}

/// The state of one cell on disk.
#[derive(Debug, Clone, PartialEq)]
pub enum CellState {
    /// Nothing usable yet.
    Pending,
    /// Optimised, not (yet) validated.
    Optimized,
    /// Optimised and validated.
    Validated,
    /// Failed with this message.
    Failed(String),
}

impl CellState {
    /// Whether the cell holds all its run asks for: validated, or optimised in a run that
    /// does not validate. The one rule the run loop, the shards and the tables share.
    pub fn is_complete(&self, validate: bool) -> bool {
        match self {
            CellState::Validated => true,
            CellState::Optimized => !validate,
            CellState::Pending | CellState::Failed(_) => false,
        }
    }

    /// Whether no process will work on the cell again until a `--resume`: complete, or
    /// failed (a failure is retried only by a resume).
    pub fn is_finished(&self, validate: bool) -> bool {
        self.is_complete(validate) || matches!(self, CellState::Failed(_))
    }

    /// Whether a run (or a resume) has work to do on the cell: everything not complete,
    /// failures included.
    pub fn needs_work(&self, validate: bool) -> bool {
        !self.is_complete(validate)
    }
}

impl RunDir {
    /// What is on disk for `cell` of `spec`'s run ([`RunDir::state_of`]).
    pub fn cell_state(&self, spec: &RunSpec, cell: &Cell) -> CellState {
        self.state_of(spec, &cell.folder(), &cell.object)
    }

    /// The folders of `spec`'s run in the order of the tables and the exports: per planning
    /// condition, per variant, each with its objects' cells in the spec's order. What
    /// every reader of a whole run loops over.
    pub fn folders<'a>(&'a self, spec: &'a RunSpec) -> impl Iterator<Item = StoredFolder<'a>> {
        spec.conditions().into_iter().flat_map(move |seen| {
            spec.variants
                .iter()
                .enumerate()
                .map(move |(variant_index, &variant)| StoredFolder {
                    seen,
                    variant_index,
                    variant,
                    cells: spec
                        .objects
                        .iter()
                        .map(|o| {
                            self.stored_cell(
                                spec,
                                Cell {
                                    seen,
                                    variant_index,
                                    variant,
                                    object: o.name.clone(),
                                },
                            )
                        })
                        .collect(),
                })
        })
    }

    /// `cell` of `spec`'s run, to read.
    pub fn stored_cell<'a>(&'a self, spec: &'a RunSpec, cell: Cell) -> StoredCell<'a> {
        StoredCell {
            dir: self,
            spec,
            cell,
        }
    }
}

/// One folder of a run: a variant under a planning condition, and its cells.
pub struct StoredFolder<'a> {
    pub seen: PlannedOn,
    /// Index of the variant in the spec's `variants`.
    pub variant_index: usize,
    pub variant: Variant,
    /// One cell per object of the spec, in its order.
    pub cells: Vec<StoredCell<'a>>,
}

impl StoredFolder<'_> {
    /// The folder's name under the run folder ([`PlannedOn::folder`]).
    pub fn name(&self) -> String {
        self.seen.folder(self.variant)
    }
}

/// A cell of a run folder as stored: what is on disk for it and the checked reads of its
/// files ([`RunDir::read_cell`], [`RunDir::read_validation`]).
pub struct StoredCell<'a> {
    dir: &'a RunDir,
    spec: &'a RunSpec,
    pub cell: Cell,
}

impl StoredCell<'_> {
    /// What is on disk for the cell ([`RunDir::cell_state`]).
    pub fn state(&self) -> CellState {
        self.dir.cell_state(self.spec, &self.cell)
    }

    /// Whether its grasps are on disk.
    pub fn is_optimized(&self) -> bool {
        self.dir
            .grasps_path(&self.cell.folder(), &self.cell.object)
            .is_file()
    }

    /// Its grasps.
    pub fn grasps(&self) -> Result<OptimizeResult, StoredFileError> {
        OptimizeResult::read(&self.dir.grasps_path(&self.cell.folder(), &self.cell.object))
    }

    /// Its validation under the run's `k`-th validation, if it is on disk.
    pub fn validation(&self, k: usize) -> Result<Option<ObjectValidation>, StoredFileError> {
        self.dir
            .read_validation(self.spec, &self.cell.folder(), &self.cell.object, k)
    }

    /// Its grasps and its validation under the run's first validation, if it has one.
    pub fn read(&self) -> Result<(OptimizeResult, Option<ObjectValidation>), StoredFileError> {
        self.dir
            .read_cell(self.spec, &self.cell.folder(), &self.cell.object)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_of_a_cell() {
        let failed = CellState::Failed("bad mesh".into());
        // A run that validates needs the validation; one that does not, the grasps.
        assert!(!CellState::Optimized.is_complete(true) && CellState::Optimized.is_complete(false));
        assert!(CellState::Validated.is_complete(true) && CellState::Validated.is_complete(false));
        assert!(!CellState::Pending.is_complete(false) && !failed.is_complete(false));
        // A failure is finished (no shard waits on it) but a resume retries it.
        assert!(failed.is_finished(true) && failed.needs_work(true));
        assert!(!CellState::Pending.is_finished(false) && CellState::Pending.needs_work(false));
        assert!(CellState::Optimized.needs_work(true) && !CellState::Optimized.needs_work(false));
        assert!(!CellState::Validated.needs_work(true));
    }
}
