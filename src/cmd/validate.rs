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
//!   mean force-closure metric of the held and the failed grasps.
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use dualgrasp::files::write_atomically;
use dualgrasp::object::{decompose, ConvexDecomposition, ObjectInput, PreparedMesh};
use dualgrasp::optimize::OptimizeResult;
use dualgrasp::validate::{
    tests_csv, validate_result, FailurePattern, ObjectValidation, Protocol, ValidationConfig,
    TESTS_CSV_HEADER,
};

use super::common::{progress_bar, ObjectArgs};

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
    let config = match &args.config {
        Some(path) => ValidationConfig::load(path)?,
        None => ValidationConfig::for_protocol(args.protocol),
    };
    let files = grasp_files(&args.grasps)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    write_atomically(&args.out.join("validation.json"), serde_json::to_string_pretty(&config)?.as_bytes())?;
    let started = Instant::now();
    let mut summary = String::from(SUMMARY_HEADER);
    summary.push('\n');
    let mut all_tests = format!("{TESTS_CSV_HEADER}\n");
    let mut failed = 0;
    let mut lines = Vec::new();
    for file in &files {
        match validate_file(file, &args, &config) {
            Ok(v) => {
                let dir = args.out.join(&v.object);
                std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
                write_atomically(&dir.join("validation.json"), serde_json::to_string_pretty(&v)?.as_bytes())?;
                let csv = tests_csv(&v.object, &v.grasps, true);
                write_atomically(&dir.join("tests.csv"), csv.as_bytes())?;
                all_tests.push_str(&tests_csv(&v.object, &v.grasps, false));
                summary.push_str(&summary_rows(&v));
                lines.push(summary_line(&v));
            }
            Err(err) => {
                failed += 1;
                eprintln!("validate: {}: error: {err:#}", file.display());
                let name = file.parent().and_then(|p| p.file_name()).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                // As many fields as the header: the reason in `status`, the rest empty.
                let empty = ",".repeat(SUMMARY_HEADER.matches(',').count() - 1);
                summary.push_str(&format!("{name},failed: {}{empty}\n", format!("{err:#}").replace([',', '\n'], " ")));
                lines.push(format!("{name:<24} failed: {err:#}"));
            }
        }
    }
    write_atomically(&args.out.join("tests.csv"), all_tests.as_bytes())?;
    write_atomically(&args.out.join("summary.csv"), summary.as_bytes())?;
    println!(
        "validate: protocol {}, ρ = {:?} kg/m³, {} object(s), {:.1} s",
        config.protocol,
        args.rho,
        files.len(),
        started.elapsed().as_secs_f64()
    );
    let header: Vec<String> = args.rho.iter().map(|r| format!("ρ={r}")).collect();
    println!("{:<24} {:>7} {}", "object", "grasps", header.iter().map(|h| format!("{h:>10}")).collect::<String>());
    for l in &lines {
        println!("{l}");
    }
    if config.criteria.pose_limits {
        println!("success = the object stays within {} m and {}° in every test and still touches a hand. Results in {}", config.criteria.max_displacement, config.criteria.max_rotation_deg, args.out.display());
    } else {
        println!("success = the object still touches a hand at the end of every test. Results in {}", args.out.display());
    }
    if failed > 0 {
        eprintln!("validate: {failed} of {} files failed (see above); the others were validated", files.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The grasps.json files named by `path`: the file itself, or `<dir>/*/grasps.json` sorted.
pub fn grasp_files(path: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    if !path.is_dir() {
        anyhow::bail!("{} does not exist (give a grasps.json file or a folder written by `pipeline optimize`)", path.display());
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .with_context(|| format!("cannot list {}", path.display()))?
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("grasps.json"))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!("no <object>/grasps.json under {} (run `pipeline optimize --out {}` first)", path.display(), path.display());
    }
    Ok(files)
}

/// Reads a grasps.json file.
pub fn read_grasps(file: &Path) -> anyhow::Result<OptimizeResult> {
    let text = std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a grasps file written by `pipeline optimize`", file.display()))
}

/// The object of a grasps file, and its convex pieces: from the file's recorded source, or
/// from `--scaling`/`--units` defaults when an older file has none.
pub fn load_pieces(result: &OptimizeResult, object: &ObjectArgs) -> anyhow::Result<(PreparedMesh, ConvexDecomposition)> {
    let (input, scaling, units) = match &result.source {
        Some(s) => (s.input.clone(), s.scaling, s.units),
        None => (result.object.clone(), object.scaling(), object.options().units),
    };
    let prepared = PreparedMesh::load(ObjectInput::parse(&input), &result.object, scaling, units)
        .with_context(|| format!("cannot load the object `{input}` of these grasps (paths are relative to the folder `pipeline optimize` ran in)"))?;
    let options = object.options();
    let convex = decompose(&prepared.mesh, &result.object, &options.convex, options.cache_dir.as_deref())
        .with_context(|| format!("cannot decompose `{input}` into convex pieces"))?;
    Ok((prepared, convex))
}

fn validate_file(file: &Path, args: &Args, config: &ValidationConfig) -> anyhow::Result<ObjectValidation> {
    let mut result = read_grasps(file)?;
    let (_, convex) = load_pieces(&result, &args.object)?;
    if let Some(n) = args.limit {
        result.grasps.truncate(n);
    }
    let bar = progress_bar(args.quiet, result.grasps.len() as u64, "validate {msg:20} [{bar:30}] {pos}/{len} grasps {elapsed_precise} ETA {eta}");
    bar.set_message(result.object.clone());
    let progress = |n: usize| bar.set_position(n as u64);
    let v = validate_result(&result, &convex.pieces, &args.rho, config, args.threads, Some(&progress))?;
    bar.finish_and_clear();
    Ok(v)
}

const SUMMARY_HEADER: &str =
    "object,status,density,mass_kg,grasps,success,success_pct,penetration,self_penetration,inter_hand_penetration,no_contact,slipped,unstable,convex_fc_measured,convex_fc_held_mean,convex_fc_failed_mean";

fn summary_rows(v: &ObjectValidation) -> String {
    let mut s = String::new();
    for (k, &rho) in v.densities.iter().enumerate() {
        let outcomes: Vec<_> = v.grasps.iter().filter_map(|g| g.densities.get(k)).collect();
        let success = outcomes.iter().filter(|d| d.success).count();
        let count = |name: &str| outcomes.iter().filter(|d| d.failure.as_ref().map(FailurePattern::name) == Some(name)).count();
        let patterns: Vec<String> = FailurePattern::NAMES.iter().map(|n| count(n).to_string()).collect();
        // The metric's mean over the grasps with a value, held and failed apart (empty
        // when there is none).
        let fc: Vec<(f64, bool)> = outcomes.iter().filter_map(|d| Some((d.convex_fc.as_ref()?.value?, d.success))).collect();
        let mean = |held: bool| {
            let v: Vec<f64> = fc.iter().filter(|x| x.1 == held).map(|x| x.0).collect();
            if v.is_empty() { String::new() } else { format!("{:.6}", v.iter().sum::<f64>() / v.len() as f64) }
        };
        s.push_str(&format!(
            "{},ok,{rho},{:.4},{},{success},{:.2},{},{},{},{}\n",
            v.object,
            v.masses[k],
            outcomes.len(),
            100.0 * success as f64 / outcomes.len().max(1) as f64,
            patterns.join(","),
            fc.len(),
            mean(true),
            mean(false)
        ));
    }
    s
}

fn summary_line(v: &ObjectValidation) -> String {
    let n = v.grasps.len();
    let rates: String = (0..v.densities.len())
        .map(|k| {
            let ok = v.grasps.iter().filter(|g| g.densities[k].success).count();
            format!("{:>9.1}%", 100.0 * ok as f64 / n.max(1) as f64)
        })
        .collect();
    format!("{:<24} {n:>7} {rates}   ({:.1} grasps/s)", v.object, n as f64 / v.seconds.max(1e-9))
}
