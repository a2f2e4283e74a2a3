//! `pipeline optimize`: optimise a batch of bimanual grasps for every object.
//!
//! Writes into `--out`:
//! - `config.json`: everything that decided the result (variant, energy config, optimiser
//!   settings, object preparation, estimate thresholds, program version);
//! - `<object>/grasps.json`: the object's grasps (both wrist poses and 22 joints per hand,
//!   contacts, every energy term, initial energy, acceptance) and settings, written by
//!   `OptimizeResult::write` (no timings: they go to the terminal);
//! - `<object>/history.csv`: the batch-mean energy per term over iterations;
//! - `summary.csv`: one row per object: status, the energy gate's pass count (`gate_pass`:
//!   grasps whose terms are all below [`EstimateThresholds`]; not a prediction, see
//!   `pipeline report`), grasps/s.
//!
//! Every file is written atomically; an object that cannot be loaded is reported in
//! `summary.csv` and on the terminal, and the run goes on (exit code 1 at the end).
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use dualgrasp::energy::{EnergyConfig, Variant};
use dualgrasp::estimate::{Estimate, EstimateThresholds};
use dualgrasp::files::{csv_text, write_atomically};
use dualgrasp::hand::{Bimanual, HandModel, Side};
use dualgrasp::optimize::{optimize_variant, OptimizeSettings, ReportIterations};
use dualgrasp::progress::{Progress, Stage, Update};
use dualgrasp::run::record::OptimizeResult;
use dualgrasp::run_config::RunConfig;
use serde::Serialize;

use super::common::{object_list, ObjectArgs, OptimizerArgs};
use super::progress::Terminal;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Objects: a folder of OBJ/STL/PLY files (or of one folder per object), one mesh
    /// file, `embedded` for the objects that ship with the program, or one of their names.
    #[arg(long, default_value = "embedded")]
    pub objects: String,
    /// Energy variant: baseline, sep, gravity, all; convex, spring, uncer (SpringGrasp terms); left / right (one hand optimised, the
    /// other parked 2 m away); uni2bim (independent left and right runs joined).
    #[arg(long, default_value = "baseline")]
    pub variant: Variant,
    /// A config (JSON): as `pipeline run --config`, `{"energy": {"<variant>": <energy
    /// config>}}` (its energy for --variant is used), or a bare energy config (as written
    /// in a run's run.json under "energy"); replaces the variant's weights.
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub optimizer: OptimizerArgs,
    /// Output folder.
    #[arg(long, default_value = "runs/optimize")]
    pub out: PathBuf,
    /// No progress bar (also off when standard error is not a terminal).
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub object: ObjectArgs,
}

/// What `config.json` records.
#[derive(Serialize)]
struct ConfigJson<'a> {
    program: String,
    variant: Variant,
    energy: &'a EnergyConfig,
    optimize: &'a OptimizeSettings,
    objects: &'a str,
    scaling: String,
    units: String,
    estimate: EstimateThresholds,
}

/// One row of `summary.csv`.
struct ObjectRow {
    name: String,
    status: String,
    estimate: Estimate,
    grasps_per_second: f64,
    mean_dis: f64,
    mean_pen: f64,
    mean_total: f64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut settings = args.optimizer.settings()?;
    let energy = match &args.config {
        // A run's config: its energy for this variant and its schedule (the other parts are
        // not used here).
        Some(path) if RunConfig::is_run_config(path)? => {
            let file = RunConfig::load(path)?;
            file.apply_schedule(&mut settings)?;
            file.energies(&[args.variant])?.remove(0)
        }
        Some(path) => EnergyConfig::load(path)?,
        None => args.variant.config(),
    };
    let objects = object_list(&args.objects)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let thresholds = EstimateThresholds::default();
    let config = ConfigJson {
        program: format!("dualgrasp {}", env!("CARGO_PKG_VERSION")),
        variant: args.variant,
        energy: &energy,
        // As in grasps.json: the thread count does not decide the result.
        optimize: &OptimizeSettings {
            threads: 0,
            ..settings.clone()
        },
        objects: &args.objects,
        scaling: format!("{:?}", args.object.scaling()),
        units: format!("{:?}", args.object.units),
        estimate: thresholds,
    };
    write_atomically(
        &args.out.join("config.json"),
        serde_json::to_string_pretty(&config)?.as_bytes(),
    )?;

    let hands = (HandModel::load(Side::Left)?, HandModel::load(Side::Right)?);
    let terminal = Terminal::new(args.quiet, "objects");
    let started = Instant::now();
    let mut rows = Vec::new();
    for (k, (name, spec)) in objects.iter().enumerate() {
        terminal.update(&Update {
            stage: Stage::Run,
            done: k as u64,
            total: objects.len() as u64,
            message: name,
        });
        let row = match optimize_one(name, spec, &args, &energy, &settings, &hands, &terminal) {
            Ok((result, estimate)) => ObjectRow {
                name: name.clone(),
                status: "ok".into(),
                estimate,
                grasps_per_second: result.timings.grasps_per_second,
                mean_dis: mean(&result, |g| g.energy.dis),
                mean_pen: mean(&result, |g| g.energy.pen),
                mean_total: mean(&result, |g| g.energy.total),
            },
            Err(err) => {
                terminal.println(&format!("optimize: {name}: error: {err:#}"));
                ObjectRow {
                    name: name.clone(),
                    // The reason as one plain field: no comma, line break or quote.
                    status: format!(
                        "failed: {}",
                        format!("{err:#}")
                            .replace(['\n', ','], " ")
                            .replace('"', "'")
                    ),
                    estimate: Estimate::default(),
                    grasps_per_second: 0.0,
                    mean_dis: f64::NAN,
                    mean_pen: f64::NAN,
                    mean_total: f64::NAN,
                }
            }
        };
        terminal.update(&Update {
            stage: Stage::Run,
            done: k as u64 + 1,
            total: objects.len() as u64,
            message: name,
        });
        rows.push(row);
    }
    terminal.finish();
    write_atomically(&args.out.join("summary.csv"), summary_csv(&rows).as_bytes())?;
    print_summary(&args, &rows, started.elapsed().as_secs_f64());
    let failed = rows.iter().filter(|r| r.status != "ok").count();
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

#[allow(clippy::too_many_arguments)]
fn optimize_one(
    name: &str,
    spec: &str,
    args: &Args,
    energy: &EnergyConfig,
    settings: &OptimizeSettings,
    hands: &(HandModel, HandModel),
    progress: &dyn Progress,
) -> anyhow::Result<(OptimizeResult, Estimate)> {
    let mut object = args.object.load(spec)?;
    object.name = name.to_string();
    let mut observer = ReportIterations {
        progress,
        message: name,
    };
    let mut result = optimize_variant(
        &object,
        Bimanual::new(&hands.0, &hands.1),
        args.variant,
        energy,
        settings,
        &mut observer,
    )
    .with_context(|| format!("optimising {name}"))?;
    result.source = Some(args.object.object_ref(spec));
    let estimate = Estimate::of(
        result.grasps.iter().map(|g| &g.energy),
        &EstimateThresholds::default(),
    );
    result.write(&args.out.join(name))?;
    Ok((result, estimate))
}

fn mean(result: &OptimizeResult, f: impl Fn(&dualgrasp::run::record::GraspRecord) -> f64) -> f64 {
    result.grasps.iter().map(f).sum::<f64>() / result.grasps.len().max(1) as f64
}

fn summary_csv(rows: &[ObjectRow]) -> String {
    const HEADER: [&str; 12] = [
        "object",
        "status",
        "grasps",
        "gate_pass",
        "gate_pass_pct",
        "dis_ok",
        "pen_ok",
        "fc_ok",
        "mean_dis",
        "mean_pen",
        "mean_total",
        "grasps_per_second",
    ];
    let records = rows.iter().map(|r| {
        let e = &r.estimate;
        vec![
            r.name.clone(),
            r.status.clone(),
            e.grasps.to_string(),
            e.success.to_string(),
            format!("{:.2}", e.rate()),
            e.dis_ok.to_string(),
            e.pen_ok.to_string(),
            e.fc_ok.to_string(),
            format!("{:.6}", r.mean_dis),
            format!("{:.6}", r.mean_pen),
            format!("{:.6}", r.mean_total),
            format!("{:.3}", r.grasps_per_second),
        ]
    });
    csv_text(std::iter::once(HEADER.map(String::from).to_vec()).chain(records))
}

fn print_summary(args: &Args, rows: &[ObjectRow], seconds: f64) {
    println!(
        "optimize: variant {}, {} grasps × {} iterations per object, seed {}, {:.1} s",
        args.variant, args.optimizer.batch, args.optimizer.iters, args.optimizer.seed, seconds
    );
    println!(
        "{:<24} {:>8} {:>12} {:>10} {:>10} {:>9}",
        "object", "grasps", "energy gate", "mean E_dis", "mean E_pen", "grasps/s"
    );
    for r in rows {
        if r.status == "ok" {
            println!(
                "{:<24} {:>8} {:>11.1}% {:>10.4} {:>10.4} {:>9.1}",
                r.name,
                r.estimate.grasps,
                r.estimate.rate(),
                r.mean_dis,
                r.mean_pen,
                r.grasps_per_second
            );
        } else {
            println!("{:<24} {}", r.name, r.status);
        }
    }
    let t = EstimateThresholds::default();
    println!(
        "energy gate: E_dis < {} m, E_pen < {} m, E_fc < {} (energy only, not a prediction: `pipeline validate` decides). Results in {}",
        t.dis,
        t.pen,
        t.fc,
        args.out.display()
    );
}
