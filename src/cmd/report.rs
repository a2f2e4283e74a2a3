//! `pipeline report RUN_DIR`: rebuild a run's tables and `report.html` from its stored
//! per-grasp results, without rerunning anything.
//!
//! For a run split into shards (`run --shard K/N`, assignments under `shards/`), the tables
//! are built only once every cell is finished; before then it lists the missing cells and
//! the shards that own them (exit 1). Failed cells are listed with their shards either way.
use std::path::PathBuf;
use std::process::ExitCode;

use dualgrasp::estimate::Calibration;
use dualgrasp::report::write_report;
use dualgrasp::run::{CellState, RunDir};
use dualgrasp::shard;

use super::common::print_summary;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run folder written by `pipeline run`.
    pub run_dir: PathBuf,
    /// Predict success with the models of this file (written by `pipeline calibrate`)
    /// instead of the shipped ones.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let dir = RunDir::new(&args.run_dir);
    let assignments = shard::read_assignments(&dir)?;
    if !assignments.is_empty() {
        let spec = dir.read_spec()?;
        let status = shard::status(&dir, &spec, &assignments);
        let failed: Vec<&shard::CellStatus> = status
            .iter()
            .filter(|c| matches!(c.state, CellState::Failed(_)))
            .collect();
        let missing: Vec<&shard::CellStatus> =
            status.iter().filter(|c| !c.finished(&spec)).collect();
        if !failed.is_empty() {
            println!(
                "report: {} failed cells (error.txt; a --resume of their shard retries them):",
                failed.len()
            );
            for c in &failed {
                let CellState::Failed(msg) = &c.state else {
                    unreachable!()
                };
                println!("  {} ({}): {msg}", c.cell, c.owners_text());
            }
        }
        if !missing.is_empty() {
            println!(
                "report: {} of {} cells of {} are not finished yet, so no tables were written:",
                missing.len(),
                status.len(),
                args.run_dir.display()
            );
            // Grouped by owner, in shard order.
            let mut groups: Vec<(String, Vec<String>)> = Vec::new();
            let mut sorted = missing.clone();
            sorted.sort_by_key(|c| {
                c.owners
                    .iter()
                    .map(|(s, _)| {
                        s.parse::<shard::Shard>()
                            .map(|s| (s.count, s.index))
                            .unwrap_or_default()
                    })
                    .collect::<Vec<_>>()
            });
            for c in sorted {
                let what = match c.state {
                    CellState::Optimized => format!("{} (optimised, not validated)", c.cell),
                    _ => c.cell.clone(),
                };
                match groups.iter_mut().find(|(o, _)| *o == c.owners_text()) {
                    Some((_, cells)) => cells.push(what),
                    None => groups.push((c.owners_text(), vec![what])),
                }
            }
            for (owner, cells) in &groups {
                println!("  {owner}: {} cells: {}", cells.len(), cells.join(", "));
            }
            println!("report: run (or resume, with --resume) those shards with the run's options, then `pipeline report` again");
            return Ok(ExitCode::from(1));
        }
    }
    let own;
    let cal = match &args.calibration {
        Some(path) => {
            own = Calibration::read(path)?;
            &own
        }
        None => Calibration::shipped(),
    };
    let summary = write_report(&dir, cal)?;
    print_summary(&summary, &args.run_dir);
    Ok(ExitCode::SUCCESS)
}
