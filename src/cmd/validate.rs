//! `pipeline validate`: replay optimised grasps in MuJoCo at several densities.
//!
//! Reads `grasps.json` files (one, or every `<object>/grasps.json` under a folder written by
//! `pipeline optimize`) and writes into `--out`:
//! - `validation.json`: the validation config used (protocol, physics, stages, criteria);
//! - `<object>/validation.json`: every grasp's penetration depths and, per density, its
//!   outcome, failure pattern, per-test displacement, rotation and contacts, and the
//!   convex force-closure metric at the post-squeeze state;
//! - `<object>/tests.csv` and `tests.csv` (all objects): one row per grasp × density × test;
//! - `summary.csv`: success rate per object × density with failure-pattern counts and the
//!   mean force-closure metric of the held and the failed grasps;
//! - with `--motion`, `<object>/motion.csv`: the object's motion through every hold test.
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use dualgrasp::files::{csv_text, write_atomically};
use dualgrasp::run::record::grasp_files;
use dualgrasp::run::record::OptimizeResult;
use dualgrasp::validate::{
    motion_csv, tests_csv, validate_result, FailurePattern, MotionSample, ObjectValidation,
    Protocol, ValidationConfig, TESTS_CSV_HEADER,
};

use super::common::ObjectArgs;
use super::progress::Terminal;
use dualgrasp::progress::{Progress, Stage, Update};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A grasps.json file, or a folder holding `<object>/grasps.json` (from `pipeline optimize`).
    #[arg(long)]
    pub grasps: PathBuf,
    /// Object densities ρ, kg/m³, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "5000,2500,500")]
    pub rho: Vec<f64>,
    /// Protocol: gravity6 (six gravity directions with strict limits), force6 (gravity
    /// plus a force m·g along ±x, ±y, ±z, DexGraspBench's) or bimangrasp (BimanGrasp's
    /// Isaac validator mapped onto MuJoCo: six gravity directions, pass on contact).
    #[arg(long, value_enum, default_value_t = Protocol::Gravity6)]
    pub protocol: Protocol,
    /// A validation config (JSON, as written in validation.json); replaces the protocol's
    /// defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Validate only the first N grasps of each object.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Worker threads (0: one per core). Outcomes do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Stop each grasp's hold tests at its first failed test (as `pipeline run
    /// --fail-fast`): the same successes; the per-test pass rates become lower bounds.
    #[arg(long)]
    pub fail_fast: bool,
    /// Also write `<object>/motion.csv`: the object's displacement, rotation, speeds and
    /// hand contacts every 10 steps of every hold test and at its end (what the pass
    /// criteria see, over time; `scripts/hold_motion.py` reads it). Outcomes are the same.
    #[arg(long)]
    pub motion: bool,
    /// Output folder.
    #[arg(long, default_value = "runs/validate")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub object: ObjectArgs,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut config = match &args.config {
        Some(path) => ValidationConfig::load(path)?,
        None => ValidationConfig::for_protocol(args.protocol),
    };
    config.criteria.stop_at_first_failure |= args.fail_fast;
    let files = grasp_files(&args.grasps)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    write_atomically(
        &args.out.join("validation.json"),
        serde_json::to_string_pretty(&config)?.as_bytes(),
    )?;
    let started = Instant::now();
    let mut summary: Vec<Vec<String>> = vec![SUMMARY_HEADER.map(String::from).to_vec()];
    let mut all_tests = format!("{TESTS_CSV_HEADER}\n");
    let mut failed = 0;
    let mut lines = Vec::new();
    let terminal = Terminal::new(args.quiet, "files");
    for (k, file) in files.iter().enumerate() {
        terminal.update(&Update {
            stage: Stage::Run,
            done: k as u64,
            total: files.len() as u64,
            message: &file.display().to_string(),
        });
        match validate_file(file, &args, &config, &terminal) {
            Ok((v, motion)) => {
                let dir = args.out.join(&v.object);
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
                if args.motion {
                    write_atomically(
                        &dir.join("motion.csv"),
                        motion_csv(&v.object, &motion).as_bytes(),
                    )?;
                }
                write_atomically(
                    &dir.join("validation.json"),
                    serde_json::to_string_pretty(&v)?.as_bytes(),
                )?;
                let csv = tests_csv(&v.object, &v.grasps, true);
                write_atomically(&dir.join("tests.csv"), csv.as_bytes())?;
                all_tests.push_str(&tests_csv(&v.object, &v.grasps, false));
                summary.extend(summary_rows(&v));
                lines.push(summary_line(&v));
            }
            Err(err) => {
                failed += 1;
                terminal.println(&format!("validate: {}: error: {err:#}", file.display()));
                let name = file
                    .parent()
                    .and_then(|p| p.file_name())
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                // As many fields as the header: the reason in `status`, the rest empty.
                let mut row = vec![String::new(); SUMMARY_HEADER.len()];
                row[0] = name.clone();
                // The reason as one plain field: no comma, line break or quote.
                row[1] = format!(
                    "failed: {}",
                    format!("{err:#}")
                        .replace([',', '\n'], " ")
                        .replace('"', "'")
                );
                summary.push(row);
                lines.push(format!("{name:<24} failed: {err:#}"));
            }
        }
    }
    terminal.finish();
    write_atomically(&args.out.join("tests.csv"), all_tests.as_bytes())?;
    write_atomically(&args.out.join("summary.csv"), csv_text(summary).as_bytes())?;
    println!(
        "validate: protocol {}, ρ = {:?} kg/m³, {} object(s), {:.1} s",
        config.protocol,
        args.rho,
        files.len(),
        started.elapsed().as_secs_f64()
    );
    let header: Vec<String> = args.rho.iter().map(|r| format!("ρ={r}")).collect();
    println!(
        "{:<24} {:>7} {}",
        "object",
        "grasps",
        header
            .iter()
            .map(|h| format!("{h:>10}"))
            .collect::<String>()
    );
    for l in &lines {
        println!("{l}");
    }
    if config.criteria.pose_limits {
        println!("success = the object stays within {} m and {}° in every test and still touches a hand. Results in {}", config.criteria.max_displacement, config.criteria.max_rotation_deg, args.out.display());
    } else {
        println!(
            "success = the object still touches a hand at the end of every test. Results in {}",
            args.out.display()
        );
    }
    if failed > 0 {
        eprintln!(
            "validate: {failed} of {} files failed (see above); the others were validated",
            files.len()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn validate_file(
    file: &Path,
    args: &Args,
    config: &ValidationConfig,
    progress: &dyn Progress,
) -> anyhow::Result<(ObjectValidation, Vec<MotionSample>)> {
    let mut result = OptimizeResult::read(file)?;
    let (_, convex) = args.object.load_recorded(&result)?;
    if let Some(n) = args.limit {
        result.grasps.truncate(n);
    }
    let v = validate_result(
        &result,
        &convex.pieces,
        &args.rho,
        config,
        args.threads,
        Some((progress, &result.object)),
        args.motion,
    )?;
    Ok(v)
}

const SUMMARY_HEADER: [&str; 16] = [
    "object",
    "status",
    "density",
    "mass_kg",
    "grasps",
    "success",
    "success_pct",
    "penetration",
    "self_penetration",
    "inter_hand_penetration",
    "no_contact",
    "slipped",
    "unstable",
    "convex_fc_measured",
    "convex_fc_held_mean",
    "convex_fc_failed_mean",
];

/// The `summary.csv` rows of one object, one per density.
fn summary_rows(v: &ObjectValidation) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for (k, &rho) in v.densities.iter().enumerate() {
        let outcomes: Vec<_> = v.grasps.iter().filter_map(|g| g.densities.get(k)).collect();
        let success = outcomes.iter().filter(|d| d.success).count();
        let count = |name: &str| {
            outcomes
                .iter()
                .filter(|d| d.failure.as_ref().map(FailurePattern::name) == Some(name))
                .count()
        };
        let patterns: Vec<String> = FailurePattern::NAMES
            .iter()
            .map(|n| count(n).to_string())
            .collect();
        // The metric's mean over the grasps with a value, held and failed apart (empty
        // when there is none).
        let fc: Vec<(f64, bool)> = outcomes
            .iter()
            .filter_map(|d| Some((d.convex_fc.as_ref()?.value?, d.success)))
            .collect();
        let mean = |held: bool| {
            let v: Vec<f64> = fc.iter().filter(|x| x.1 == held).map(|x| x.0).collect();
            if v.is_empty() {
                String::new()
            } else {
                format!("{:.6}", v.iter().sum::<f64>() / v.len() as f64)
            }
        };
        let mut row = vec![
            v.object.clone(),
            "ok".into(),
            rho.to_string(),
            format!("{:.4}", v.masses[k]),
            outcomes.len().to_string(),
            success.to_string(),
            format!(
                "{:.2}",
                100.0 * success as f64 / outcomes.len().max(1) as f64
            ),
        ];
        row.extend(patterns);
        row.extend([fc.len().to_string(), mean(true), mean(false)]);
        rows.push(row);
    }
    rows
}

fn summary_line(v: &ObjectValidation) -> String {
    let n = v.grasps.len();
    let rates: String = (0..v.densities.len())
        .map(|k| {
            let ok = v.grasps.iter().filter(|g| g.densities[k].success).count();
            format!("{:>9.1}%", 100.0 * ok as f64 / n.max(1) as f64)
        })
        .collect();
    format!(
        "{:<24} {n:>7} {rates}   ({:.1} grasps/s)",
        v.object,
        n as f64 / v.seconds.max(1e-9)
    )
}
