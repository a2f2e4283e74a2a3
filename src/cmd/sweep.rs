//! `pipeline sweep`: energy settings, each a run of its own (`pipeline run --variants <v>
//! --config <setting>` with the base run's other options), against the base run's
//! baseline: `sweep.md`, `sweep.csv`, `sweep.json` and `sweep.svg` in --out.
//! `scripts/sweep_seed_terms.sh` runs the committed sweeps this way.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use dualgrasp::files::write_atomically;
use dualgrasp::run::RunDir;
use dualgrasp::tables::sweep::sweep;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The run whose `baseline` every setting is compared with (a validated `pipeline run`
    /// folder); its two-hand variants are rows too.
    #[arg(long)]
    pub base: PathBuf,
    /// Where the sweep tables go.
    #[arg(long)]
    pub out: PathBuf,
    /// The settings' run folders, each run with the base run's objects, optimiser
    /// settings, densities and protocols, and its own energy config.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let runs: Vec<RunDir> = args.runs.iter().map(RunDir::new).collect();
    let label = args
        .base
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| args.base.display().to_string());
    let table = sweep(&RunDir::new(&args.base), &label, &runs)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let md = table.to_markdown();
    write_atomically(&args.out.join("sweep.md"), md.as_bytes())?;
    write_atomically(&args.out.join("sweep.csv"), table.to_csv().as_bytes())?;
    write_atomically(&args.out.join("sweep.json"), table.to_json().as_bytes())?;
    write_atomically(&args.out.join("sweep.svg"), table.to_svg().as_bytes())?;
    println!("{md}");
    println!(
        "sweep: {} settings against {}'s baseline; tables in {}",
        table.rows.len(),
        args.base.display(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
