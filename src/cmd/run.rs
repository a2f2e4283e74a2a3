//! `pipeline run`: the whole experiment. Every object × variant is optimised and (with
//! `--validate`) validated at every density, then the tables and report are built.
//!
//! Results are written as each object finishes (see `dualgrasp::experiment` for the run
//! folder); `--resume` skips what is already on disk, so an interrupted run continues where
//! it stopped and ends with the same tables as an uninterrupted one.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use dualgrasp::energy::{Bimanual, EnergyConfig, Variant};
use dualgrasp::run_config::RunConfig;
use dualgrasp::experiment::{spec_difference, CellState, PlannedOn, RunDir, RunObject, RunSpec};
use dualgrasp::files::write_atomically;
use dualgrasp::hand::{HandModel, Side};
use dualgrasp::object::ObjectModel;
use dualgrasp::optimize::{optimize_variant, optimize_variant_on, OptimizeResult, OptimizeSettings, Progress};
use dualgrasp::partial::{PartialObject, PartialSettings};
use dualgrasp::report::write_report;
use dualgrasp::shard::{self, Assignment, Shard};
use dualgrasp::validate::{tests_csv, validate_result, Protocol, ValidationConfig};
use indicatif::{MultiProgress, ProgressBar};

use super::common::{bar_style, object_list, print_summary, show_progress, ObjectArgs, OptimizerArgs};

/// The default `--variants`: the rows of the BimanGrasp tables, comma-separated.
static PAPER_VARIANTS: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| Variant::PAPER.map(Variant::name).join(","));

#[derive(Debug, clap::Args)]
#[command(mut_arg("batch", |a| a.default_value("32").help("Grasps per object and variant")))]
pub struct Args {
    /// Objects: a folder of OBJ/STL/PLY files (or of one folder per object), one mesh
    /// file, `embedded` (the objects that ship with the program) or one embedded name.
    #[arg(long, default_value = "embedded")]
    pub objects: String,
    /// Replay every grasp in MuJoCo at every density.
    #[arg(long)]
    pub validate: bool,
    /// Energy variants, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = PAPER_VARIANTS.as_str())]
    pub variants: Vec<Variant>,
    /// Object densities ρ for validation, kg/m³, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "5000,2500,500")]
    pub rho: Vec<f64>,
    #[command(flatten)]
    pub optimizer: OptimizerArgs,
    /// Validation protocols, comma-separated: gravity6 (six gravity directions, strict
    /// limits), force6 (DexGraspBench's), bimangrasp (BimanGrasp's Isaac validator mapped
    /// onto MuJoCo). The grasps are optimised once and validated under each; the tables put
    /// the protocols side by side.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "gravity6")]
    pub protocol: Vec<Protocol>,
    /// A run config (JSON): `{"energy": {"<variant>": <energy config>, ...}, "validation":
    /// <validation config>, "partial": <partial settings>}`, all parts optional; replaces
    /// those defaults (the validation config replaces the defaults of its own protocol,
    /// which must be among --protocol).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also plan from partial point clouds seen from these numbers of views (1–3,
    /// comma-separated): a GPIS is fitted to each cloud and the grasps planned on it are
    /// validated on the true mesh.
    #[arg(long, value_delimiter = ',')]
    pub observe: Vec<usize>,
    /// Stop each grasp's hold tests at its first failed test (its success at that density
    /// is then decided): the same successes, in a fraction of the time when most grasps
    /// fail; the per-test pass rates become lower bounds. For building data sets.
    #[arg(long)]
    pub fail_fast: bool,
    /// Output folder.
    #[arg(long, default_value = "runs/run")]
    pub out: PathBuf,
    /// Continue the run in --out (same settings), skipping finished objects.
    #[arg(long)]
    pub resume: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Run only shard K of N (1 ≤ K ≤ N) of the cells, split by their estimated cost; N
    /// processes (e.g. a Slurm job array) may share one --out at once. The last shard to
    /// finish writes the tables; `pipeline report` says which cells are missing before.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub object: ObjectArgs,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Threads are not part of the spec: results do not depend on them.
    let optimize = OptimizeSettings { threads: 0, ..args.optimizer.settings()? };
    if args.variants.is_empty() {
        anyhow::bail!("--variants is empty (known: {})", Variant::ALL.map(|v| v.name()).join(", "));
    }
    if let Some(bad) = args.observe.iter().find(|k| !(1..=3).contains(*k)) {
        anyhow::bail!("--observe takes numbers of views from 1 to 3, got {bad}");
    }
    if let Some(bad) = args.rho.iter().find(|r| !(**r > 0.0 && r.is_finite())) {
        anyhow::bail!("--rho must hold positive densities in kg/m³, got {bad}");
    }
    let spec = build_spec(&args, optimize)?;
    let dir = RunDir::new(&args.out);
    // Held while this shard runs, so the same shard never runs twice at once.
    let mut _lock = None;
    let mine: Option<std::collections::HashSet<String>> = match args.shard {
        Some(s) => {
            let (assignment, lock) = join_shared_run(&dir, &spec, s, args.resume)?;
            _lock = Some(lock);
            Some(assignment.cells.into_iter().collect())
        }
        None => None,
    };
    if args.shard.is_some() {
        // run.json is in place (written once by the first shard, checked by the others).
    } else if dir.spec_path().is_file() {
        if !args.resume {
            anyhow::bail!(
                "{} already holds a run; continue it with --resume (same options), or choose a new --out",
                args.out.display()
            );
        }
        let old = dir.read_spec()?;
        if let Some(field) = spec_difference(&old, &spec) {
            anyhow::bail!(
                "cannot resume {}: it was run with different settings (`{field}` differs); use the same options, or a new --out",
                args.out.display()
            );
        }
    }
    if args.shard.is_none() {
        std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
        write_atomically(&dir.spec_path(), serde_json::to_string_pretty(&spec)?.as_bytes())?;
    }
    let is_mine = |key: &str, object: &str| mine.as_ref().is_none_or(|cells| cells.contains(&format!("{key}/{object}")));

    let hands = (HandModel::load(Side::Left)?, HandModel::load(Side::Right)?);
    let conditions = spec.conditions();
    // The progress bar counts this process's cells (all of them without --shard).
    let own = |o: &RunObject| {
        conditions.iter().map(|seen| spec.variants.iter().filter(|v| is_mine(&seen.folder(**v), &o.name)).count()).sum::<usize>()
    };
    let bars = Bars::new(args.quiet, spec.objects.iter().map(own).sum::<usize>() as u64);
    let started = Instant::now();
    let mut done_before = 0;
    for o in &spec.objects {
        let per_object = own(o);
        let todo: Vec<(PlannedOn, usize, Variant)> = conditions
            .iter()
            .flat_map(|&seen| spec.variants.iter().copied().enumerate().map(move |(k, v)| (seen, k, v)))
            .filter(|(seen, _, v)| is_mine(&seen.folder(*v), &o.name))
            .filter(|(seen, _, v)| match dir.state_of(&spec, &seen.folder(*v), &o.name) {
                CellState::Validated => false,
                CellState::Optimized => spec.validate,
                _ => true,
            })
            .collect();
        if todo.is_empty() {
            done_before += per_object;
            bars.total.set_position(done_before as u64);
            continue;
        }
        let object = match load_object(o, &args) {
            Ok(obj) => obj,
            Err(err) => {
                bars.println(format!("run: {}: error: {err:#}", o.name));
                for (seen, _, v) in &todo {
                    record_failure(&dir, &seen.folder(*v), &o.name, &format!("{err:#}"))?;
                }
                done_before += per_object;
                bars.total.set_position(done_before as u64);
                continue;
            }
        };
        let mut partials: Vec<(usize, Result<PartialObject, String>)> = Vec::new();
        for (seen, k, variant) in &todo {
            let key = seen.folder(*variant);
            bars.total.set_message(format!("{} / {key}", o.name));
            let planned = match seen {
                PlannedOn::Full => Planned::Mesh,
                PlannedOn::Views(n) => {
                    if !partials.iter().any(|(m, _)| m == n) {
                        let p = PartialObject::observe(&o.name, &object.mesh, *n, &spec.partial).map_err(|e| e.to_string());
                        partials.push((*n, p));
                    }
                    match &partials.iter().find(|(m, _)| m == n).expect("just made").1 {
                        Ok(p) => Planned::Partial(p),
                        Err(msg) => {
                            bars.println(format!("run: {} / {key}: error: {msg}", o.name));
                            record_failure(&dir, &key, &o.name, msg)?;
                            bars.total.inc(1);
                            continue;
                        }
                    }
                }
            };
            let job = CellJob { source: o, object: &object, folder: &key, planned, variant: *variant, energy: &spec.energy[*k] };
            if let Err(err) = run_cell(&dir, &spec, &job, &hands, &args, &bars) {
                bars.println(format!("run: {} / {key}: error: {err:#}", o.name));
                record_failure(&dir, &key, &o.name, &format!("{err:#}"))?;
            }
            bars.total.inc(1);
        }
        done_before += per_object;
        bars.total.set_position(done_before as u64);
    }
    bars.finish();
    if let (Some(s), Some(cells)) = (args.shard, &mine) {
        let left = shard::cells(&spec).iter().filter(|c| !finished(&dir, &spec, &c.folder(), &c.object)).count();
        if left > 0 {
            let failed = cells
                .iter()
                .filter(|c| c.rsplit_once('/').is_some_and(|(key, object)| matches!(dir.state_of(&spec, key, object), CellState::Failed(_))))
                .count();
            println!(
                "run: shard {s}: its {} cells done in {:.1} s ({failed} failed); {left} cells of the run are left to other shards; `pipeline report {}` builds the tables once they are in",
                cells.len(),
                started.elapsed().as_secs_f64(),
                args.out.display()
            );
            return Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) });
        }
        println!("run: shard {s}: its {} cells done, and every cell of the run is finished: writing the tables", cells.len());
    }
    let summary = write_report(&dir, dualgrasp::estimate::Calibration::shipped())?;
    println!(
        "run: {} objects × {} variants × {} conditions in {:.1} s{}",
        spec.objects.len(),
        spec.variants.len(),
        conditions.len(),
        started.elapsed().as_secs_f64(),
        super::common::peak_memory_mib().map(|m| format!(", peak memory {m:.0} MiB")).unwrap_or_default()
    );
    print_summary(&summary, &args.out);
    Ok(if summary.failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// Whether a cell needs no more work (validated, or optimised in a run without validation,
/// or failed: failures are retried only by a `--resume`).
fn finished(dir: &RunDir, spec: &RunSpec, key: &str, object: &str) -> bool {
    match dir.state_of(spec, key, object) {
        CellState::Pending => false,
        CellState::Optimized => !spec.validate,
        CellState::Validated | CellState::Failed(_) => true,
    }
}

/// Joins (or starts) a run folder shared by the shards of one run: writes `run.json` if no
/// shard has yet (exclusively, so concurrent shards never replace each other's), or checks
/// that it holds these settings; refuses another shard count than the folder's; takes the
/// shard's lock; records its assignment in `shards/K-of-N.json`.
fn join_shared_run(dir: &RunDir, spec: &RunSpec, s: Shard, resume: bool) -> anyhow::Result<(Assignment, std::fs::File)> {
    let out = dir.root.display();
    std::fs::create_dir_all(&dir.root).with_context(|| format!("cannot create {out}"))?;
    let text = serde_json::to_string_pretty(spec)?;
    let created = dualgrasp::files::create_once(&dir.spec_path(), text.as_bytes()).with_context(|| format!("cannot write {}", dir.spec_path().display()))?;
    if !created {
        let old = dir.read_spec()?;
        if let Some(field) = spec_difference(&old, spec) {
            anyhow::bail!("cannot join the run in {out} as shard {s}: it was started with different settings (`{field}` differs); use the same options as the other shards, or a new --out");
        }
    }
    let folder = shard::shards_dir(dir);
    std::fs::create_dir_all(&folder).with_context(|| format!("cannot create {}", folder.display()))?;
    if let Some(other) = shard::read_assignments(dir)?.iter().find(|a| a.count != s.count) {
        anyhow::bail!(
            "{out} is split into {} shards (shards/{}-of-{}.json), not {}: give --shard K/{}, so that no two shards share a cell",
            other.count,
            other.index,
            other.count,
            s.count,
            other.count
        );
    }
    let lock_path = folder.join(format!("{}.lock", s.stem()));
    let lock = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&lock_path).with_context(|| format!("cannot open {}", lock_path.display()))?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
            anyhow::bail!("shard {s} of {out} is being run by another process ({}); wait for it to end or stop it", holder.trim());
        }
        Err(std::fs::TryLockError::Error(e)) => anyhow::bail!("cannot lock {}: {e}", lock_path.display()),
    }
    {
        use std::io::Write as _;
        let mut l = &lock;
        let _ = l.set_len(0);
        let _ = writeln!(l, "process {} on {}", std::process::id(), dualgrasp::files::host_name());
    }
    let assignment = Assignment::of(spec, s);
    let path = shard::assignment_path(dir, s);
    if path.is_file() && !resume {
        anyhow::bail!("shard {s} of {out} has already started ({}); continue it with --resume (same options)", path.display());
    }
    write_atomically(&path, (serde_json::to_string_pretty(&assignment)? + "\n").as_bytes())?;
    Ok((assignment, lock))
}

fn build_spec(args: &Args, mut optimize: OptimizeSettings) -> anyhow::Result<RunSpec> {
    let file = match &args.config {
        Some(path) => RunConfig::load(path)?,
        None => RunConfig::default(),
    };
    file.apply_schedule(&mut optimize)?;
    let energy = file.energies(&args.variants)?;
    file.check_partial()?;
    if args.protocol.is_empty() {
        anyhow::bail!("--protocol is empty (known: gravity6, force6, bimangrasp)");
    }
    for (i, p) in args.protocol.iter().enumerate() {
        if args.protocol[..i].contains(p) {
            anyhow::bail!("--protocol names {p} twice");
        }
    }
    if let Some(v) = &file.validation {
        v.check().map_err(|e| anyhow::anyhow!("run config: validation: {e}"))?;
        if !args.protocol.contains(&v.protocol) {
            anyhow::bail!("run config: the validation config is for protocol {}, which is not among --protocol", v.protocol);
        }
    }
    let mut validations: Vec<ValidationConfig> = args
        .protocol
        .iter()
        .map(|&p| match &file.validation {
            Some(v) if v.protocol == p => v.clone(),
            _ => ValidationConfig::for_protocol(p),
        })
        .collect();
    for v in &mut validations {
        v.criteria.stop_at_first_failure |= args.fail_fast;
    }
    let validation = validations.remove(0);
    let objects: Vec<RunObject> = object_list(&args.objects)?.into_iter().map(|(name, input)| RunObject { name, input }).collect();
    let seed = optimize.seed;
    Ok(RunSpec {
        program: format!("dualgrasp {}", env!("CARGO_PKG_VERSION")),
        objects_arg: args.objects.clone(),
        objects,
        scaling: args.object.scaling(),
        units: args.object.options().units,
        variants: args.variants.clone(),
        optimize,
        energy,
        validate: args.validate,
        densities: args.rho.clone(),
        validation,
        more_validations: validations,
        observe: args.observe.clone(),
        partial: PartialSettings { seed, ..file.partial.clone().unwrap_or_default() },
    })
}

fn load_object(o: &RunObject, args: &Args) -> anyhow::Result<ObjectModel> {
    let mut object = args.object.load(&o.input)?;
    object.name = o.name.clone();
    Ok(object)
}

/// What a cell plans on.
#[derive(Clone, Copy)]
enum Planned<'a> {
    /// The object's own grid.
    Mesh,
    /// A GPIS of a partial view.
    Partial(&'a PartialObject),
}

fn record_failure(dir: &RunDir, key: &str, object: &str, message: &str) -> anyhow::Result<()> {
    dualgrasp::files::record_failure(&dir.cell(key, object), message)
}

/// One object × variant × condition to optimise (and validate).
struct CellJob<'a> {
    source: &'a RunObject,
    object: &'a ObjectModel,
    /// The cell's folder name ([`PlannedOn::folder`]).
    folder: &'a str,
    planned: Planned<'a>,
    variant: Variant,
    energy: &'a EnergyConfig,
}

fn run_cell(dir: &RunDir, spec: &RunSpec, job: &CellJob, hands: &(HandModel, HandModel), args: &Args, bars: &Bars) -> anyhow::Result<()> {
    let CellJob { source, object, folder: key, planned, variant, energy } = *job;
    let cell = dir.cell(key, &object.name);
    std::fs::create_dir_all(&cell).with_context(|| format!("cannot create {}", cell.display()))?;
    let _ = std::fs::remove_file(dir.error_path(key, &object.name));
    let result: OptimizeResult = if dir.grasps_path(key, &object.name).is_file() {
        dir.read_cell(key, &object.name)?.0
    } else {
        let settings = OptimizeSettings { threads: args.optimizer.threads, ..spec.optimize.clone() };
        bars.stage(&format!("optimize {} / {key}", object.name), spec.optimize.iters as u64);
        let mut observer = |p: &Progress| bars.step.set_position(p.iteration as u64 * spec.optimize.iters as u64 / p.iters.max(1) as u64);
        let both = Bimanual::new(&hands.0, &hands.1);
        let mut result = match planned {
            Planned::Mesh => optimize_variant(object, both, variant, energy, &settings, &mut observer),
            Planned::Partial(p) => optimize_variant_on(&p.planning(&object.name), both, variant, energy, &settings, &mut observer),
        }
        .with_context(|| format!("optimising {}", object.name))?;
        result.source = Some(args.object.object_ref(&source.input));
        result.write(&cell)?;
        result
    };
    if spec.validate {
        let convex = object.convex().with_context(|| format!("cannot decompose {} into convex pieces", object.name))?;
        // The further protocols first: `validation.json`, written last, marks the cell
        // finished for runs of one protocol (and `pipeline report` of older code).
        let validations = spec.validations();
        let order = (1..validations.len()).chain(std::iter::once(0));
        for k in order {
            let config = validations[k];
            if dir.validation_path_of(key, &object.name, k, config).is_file() {
                continue;
            }
            bars.stage(&format!("validate {} / {key} / {}", object.name, config.protocol), result.grasps.len() as u64);
            let progress = |n: usize| bars.step.set_position(n as u64);
            let (mut v, _) = validate_result(&result, &convex.pieces, &spec.densities, config, args.optimizer.threads, Some(&progress), false)?;
            v.seconds = 0.0;
            write_atomically(&dir.tests_path_of(key, &object.name, k, config), tests_csv(&object.name, &v.grasps, true).as_bytes())?;
            write_atomically(&dir.validation_path_of(key, &object.name, k, config), serde_json::to_string(&v)?.as_bytes())?;
        }
    }
    Ok(())
}

/// The two progress bars: cells done (with ETA) and the current stage.
struct Bars {
    multi: MultiProgress,
    total: ProgressBar,
    step: ProgressBar,
}

impl Bars {
    fn new(quiet: bool, cells: u64) -> Self {
        if !show_progress(quiet) {
            return Bars { multi: MultiProgress::with_draw_target(indicatif::ProgressDrawTarget::hidden()), total: ProgressBar::hidden(), step: ProgressBar::hidden() };
        }
        let multi = MultiProgress::new();
        let total = multi.add(ProgressBar::new(cells).with_style(bar_style(
            "run      {msg:32} [{bar:30}] {pos}/{len} object×variant  {elapsed_precise} ETA {eta}",
        )));
        let step = multi.add(ProgressBar::new(1).with_style(bar_style("  {msg:39} [{bar:30}] {percent:>3}%  ETA {eta}")));
        Bars { multi, total, step }
    }

    fn stage(&self, name: &str, len: u64) {
        self.step.reset();
        self.step.set_length(len);
        self.step.set_position(0);
        self.step.set_message(name.to_string());
    }

    fn println(&self, line: String) {
        if self.total.is_hidden() {
            eprintln!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }

    fn finish(&self) {
        self.step.finish_and_clear();
        self.total.finish_and_clear();
    }
}
