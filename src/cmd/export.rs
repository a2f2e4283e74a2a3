//! `pipeline export`: a run's grasps in BimanGrasp's or DexGraspBench's files.
use std::path::PathBuf;
use std::process::ExitCode;

use dualgrasp::export::{export_run, Format};

use super::common::ObjectArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The run folder (written by `pipeline run`).
    pub run: PathBuf,
    /// `bimangrasp`: BimanGrasp-Dataset's per-object files; `dexgraspbench`: one file per
    /// grasp for DexGraspBench / BimanDexGraspBench's `dual_dummy_arm_shadow` hand.
    #[arg(long, value_enum)]
    pub format: FormatArg,
    /// Where to write: `<cell folder>/…` grasp files and `objects/<object>/`.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub object: ObjectArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    Bimangrasp,
    Dexgraspbench,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let format = match args.format {
        FormatArg::Bimangrasp => Format::Bimangrasp,
        FormatArg::Dexgraspbench => Format::Dexgraspbench,
    };
    let summary = export_run(&args.run, format, &args.out, &args.object.options())?;
    for f in &summary.failed {
        eprintln!("export: error: {f}");
    }
    println!(
        "export: {} grasps in {} files, {} objects, to {}",
        summary.grasps,
        summary.files,
        summary.objects,
        args.out.display()
    );
    if summary.scaled > 0 {
        println!(
            "export: {} grasps carry no pregrasp and squeeze of their own (their files predate them): exported with 0.9 × and 1.1 × their finger angles; run the cells again to design theirs",
            summary.scaled
        );
    }
    Ok(if summary.failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
