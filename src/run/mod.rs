//! The run layer: what a run asked for ([`RunSpec`], `run.json`), its cells and what each
//! still needs ([`Cell`], [`CellState`]), the run folder that stores it ([`RunDir`]: where
//! each file lives, the checked reads of them), and the grasp record, the crate's
//! interchange format ([`record`]: `grasps.json`, `history.csv`). Running a spec is
//! `crate::experiment`, on top; the tables, the report, the exports, the diffusion
//! training set and the shards read a run through this layer.
//!
//! Its place in the module order: [`record`] sits below the optimiser (which writes it) and
//! the validator (which reads it); the spec, the folder and the cell sit above the
//! validator and the sampler, whose settings and outcomes they hold, and below everything
//! that reads a run.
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
mod cell;
mod dir;
pub mod record;
mod spec;

pub use cell::{cells, cells_named, Cell, CellState, StoredCell, StoredFolder};
pub use dir::RunDir;
pub use spec::{spec_difference, DiffusionSettings, PlannedOn, RunObject, RunSpec, SpecError};
