//! The experiment of `pipeline run` on top of the run layer ([`crate::run`]: the spec, the
//! folder, the cells, the records): running a spec ([`run`]: resumable, shardable, then the
//! tables and the report) and the friction sweep on a run's grasps ([`friction`]).

pub mod friction;
mod runner;

pub use runner::{join_shared_run, run, RunOptions, RunOutcome};
