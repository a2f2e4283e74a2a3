//! `pipeline report RUN_DIR`: rebuild a run's tables and `report.html` from its stored
//! per-grasp results, without rerunning anything.
use std::path::PathBuf;
use std::process::ExitCode;

use dualgrasp::experiment::RunDir;
use dualgrasp::report::write_report;

use super::common::print_summary;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run folder written by `pipeline run`.
    pub run_dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let summary = write_report(&RunDir::new(&args.run_dir))?;
    print_summary(&summary, &args.run_dir);
    Ok(ExitCode::SUCCESS)
}
