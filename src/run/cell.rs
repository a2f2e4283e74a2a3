//! The cells of a run, one object under one variant and one planning condition, and the
//! one rule of what a cell on disk still needs.
use super::{PlannedOn, RunDir, RunSpec};
use crate::energy::Variant;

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
