//! `pipeline friction RUN_DIR`: a run's grasps validated again at several friction
//! coefficients ([`dualgrasp::experiment::friction`]), the paper's sweep beside ours.
use std::path::PathBuf;
use std::process::ExitCode;

use dualgrasp::energy::Variant;
use dualgrasp::experiment::friction::{self, FrictionSettings, FrictionVary};
use dualgrasp::run::RunDir;
use dualgrasp::validate::Protocol;

use super::progress::Terminal;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A validated run folder (`pipeline run --validate`).
    pub run: PathBuf,
    /// Sliding friction coefficients, comma-separated (the paper's sweep: 0.5 to 3).
    #[arg(long, value_delimiter = ',', default_value = "0.5,1,1.5,2,2.5,3")]
    pub mu: Vec<f64>,
    /// What μ is the friction of: `object` (the object's; the hands keep the protocol's,
    /// and each hand–object contact runs at the mean of the two, PhysX's default rule, as in
    /// the paper's Isaac validator; written to RUN/friction/) or `contacts` (every contact
    /// at μ; RUN/friction_contacts/).
    #[arg(long, value_enum, default_value_t = FrictionVary::Object)]
    pub vary: FrictionVary,
    /// The density of the sweep, kg/m³ (the paper's: 2500).
    #[arg(long, default_value_t = friction::PAPER_SWEEP_DENSITY)]
    pub rho: f64,
    /// The run's variants to sweep, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "baseline")]
    pub variants: Vec<Variant>,
    /// The run's protocol to sweep (default: its first).
    #[arg(long, value_enum)]
    pub protocol: Option<Protocol>,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Where objects' convex pieces are cached.
    #[arg(long, default_value = ".cache/dualgrasp")]
    pub cache_dir: PathBuf,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let dir = RunDir::new(&args.run);
    let settings = FrictionSettings {
        vary: args.vary,
        mus: args.mu.clone(),
        density: args.rho,
        variants: args.variants.clone(),
        protocol: args.protocol,
    };
    let terminal = Terminal::new(args.quiet, "cell×μ");
    let table = friction::sweep(
        &dir,
        &settings,
        args.threads,
        Some(args.cache_dir.clone()),
        &terminal,
    );
    terminal.finish();
    let table = table?;
    print!("{}", table.to_markdown());
    println!(
        "Written to {}",
        friction::friction_dir(&dir, args.vary).display()
    );
    let missing = table.rows.iter().any(|r| !r.missing.is_empty());
    Ok(if missing {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
