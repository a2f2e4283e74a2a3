//! `pipeline calibrate RUN...`: fit the estimate's hold models (the chance a grasp holds,
//! from its energy terms) to validated runs, one model per validation config, and write
//! them as JSON. `pipeline report --calibration FILE` predicts with them; the shipped
//! `models/estimate_calibration.json` was made this way (docs/estimate.md).
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use dualgrasp::files::write_atomically;
use dualgrasp::run::RunDir;
use dualgrasp::tables::calibrate::{calibrate, RIDGE};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Validated run folders to learn from. Judge the models on runs of another seed: a
    /// model judged on its own training grasps flatters itself.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where the models go (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Ridge penalty on the standardised coefficients.
    #[arg(long, default_value_t = RIDGE)]
    pub ridge: f64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.ridge.is_finite() && args.ridge >= 0.0,
        "calibrate: --ridge must be a finite number ≥ 0, not {}",
        args.ridge
    );
    let runs: Vec<RunDir> = args.runs.iter().map(RunDir::new).collect();
    let cal = calibrate(&runs, args.ridge)?;
    let json = serde_json::to_string_pretty(&cal).context("cannot write the calibration")? + "\n";
    write_atomically(&args.out, json.as_bytes())?;
    for m in &cal.models {
        let f = &m.fitted_on;
        println!(
            "calibrate: {}: {} grasps × {} densities, {} of {} rows held ({:.1} %); coefficients {}",
            m.validation.protocol,
            f.grasps,
            f.densities.len(),
            f.held,
            f.rows,
            100.0 * f.held as f64 / f.rows.max(1) as f64,
            m.features.iter().zip(&m.coef[1..]).map(|(n, c)| format!("{n} {c:+.2}")).collect::<Vec<_>>().join(", ")
        );
    }
    println!(
        "calibrate: {} models written to {}",
        cal.models.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
