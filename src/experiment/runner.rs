//! Running an experiment: every cell of a [`RunSpec`] optimised (and validated at every
//! density under every protocol), each written into the run folder as it finishes, then
//! the tables and the report.
//!
//! Resume: a cell that holds what the run asks for is skipped ([`CellState::needs_work`]),
//! so an interrupted run continues where it stopped and ends with the same tables as an
//! uninterrupted one. Shards: with [`RunOptions::shard`] only that share of the cells runs
//! ([`crate::shard`]), several processes sharing one folder; the last to finish writes the
//! tables.
use std::path::PathBuf;

use anyhow::Context as _;

use crate::diffusion::{DiffusionModel, DiffusionSettings};
use crate::energy::{Bimanual, Variant};
use crate::files::write_atomically;
use crate::hand::{HandModel, Side};
use crate::object::{ObjectInput, ObjectModel, ObjectOptions, ObjectRef};
use crate::optimize::{optimize_variant, optimize_variant_on, OptimizeSettings, ReportIterations};
use crate::partial::PartialObject;
use crate::progress::{Progress, Stage, Update};
use crate::report::write_report;
use crate::run::record::OptimizeResult;
use crate::run::{
    cells, cells_named, spec_difference, Cell, PlannedOn, RunDir, RunObject, RunSpec,
};
use crate::shard::{self, Assignment, Shard};
use crate::tables::Summary;
use crate::validate::validate_result;

/// How to run a spec: what does not change its results.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Worker threads (0: one per core). Results do not depend on it.
    pub threads: usize,
    /// Continue the run already in the folder (same spec), skipping what is done.
    pub resume: bool,
    /// Run only this share of the cells.
    pub shard: Option<Shard>,
    /// Where objects' grids and convex pieces are cached (`None`: always computed).
    pub cache_dir: Option<PathBuf>,
}

/// How a run ended.
#[derive(Debug)]
pub enum RunOutcome {
    /// Every cell of the run is finished and the tables and report are written.
    Complete(Box<Summary>),
    /// This shard's cells are done (`failed` of them failed) and `left` cells of the run
    /// are still to be done by other shards: the tables wait for them.
    ShardDone {
        shard: Shard,
        cells: usize,
        failed: usize,
        left: usize,
    },
}

/// Runs `spec` into `dir`: creates the folder and its `run.json` (or, with `resume`, checks
/// that it holds the same spec; a shard joins the folder), works through the cells this
/// process owns that still need work, object by object, and writes the tables once every
/// cell of the run is finished. An object that cannot be loaded, or a cell that fails,
/// is recorded in its cell's `error.txt`, said through `progress`, and the run goes on.
pub fn run(
    dir: &RunDir,
    spec: &RunSpec,
    options: &RunOptions,
    progress: &dyn Progress,
) -> anyhow::Result<RunOutcome> {
    // The lock is held while this shard runs, so the same shard never runs twice at once.
    let (mine, _lock) = own_cells(dir, spec, options)?;
    let hands = (HandModel::load(Side::Left)?, HandModel::load(Side::Right)?);
    let sampler = spec
        .diffusion
        .as_ref()
        .filter(|_| spec.variants.contains(&Variant::Diffusion))
        .map(load_sampler);
    // Progress counts this process's cells (all of them without a shard).
    let total = mine.len() as u64;
    let mut done = 0u64;
    let report = |done: u64, message: &str| {
        progress.update(&Update {
            stage: Stage::Run,
            done,
            total,
            message,
        })
    };
    for o in &spec.objects {
        let own: Vec<&Cell> = mine.iter().filter(|c| c.object == o.name).collect();
        let todo: Vec<&Cell> = own
            .iter()
            .copied()
            .filter(|c| dir.cell_state(spec, c).needs_work(spec.validate))
            .collect();
        if todo.is_empty() {
            done += own.len() as u64;
            report(done, &o.name);
            continue;
        }
        let object = match load_object(o, spec, options) {
            Ok(obj) => obj,
            Err(err) => {
                progress.println(&format!("run: {}: error: {err:#}", o.name));
                for c in &todo {
                    record_failure(dir, c, &format!("{err:#}"))?;
                }
                done += own.len() as u64;
                report(done, &o.name);
                continue;
            }
        };
        let mut partials: Vec<(usize, Result<PartialObject, String>)> = Vec::new();
        done += (own.len() - todo.len()) as u64;
        for c in todo {
            let key = c.folder();
            report(done, &format!("{} / {key}", o.name));
            let planned = match c.seen {
                PlannedOn::Full => Planned::Mesh,
                PlannedOn::Views(n) => {
                    if !partials.iter().any(|(m, _)| *m == n) {
                        let p = PartialObject::observe(&o.name, &object.mesh, n, &spec.partial)
                            .map_err(|e| e.to_string());
                        partials.push((n, p));
                    }
                    match &partials.iter().find(|(m, _)| *m == n).expect("just made").1 {
                        Ok(p) => Planned::Partial(p),
                        Err(msg) => {
                            progress.println(&format!("run: {} / {key}: error: {msg}", o.name));
                            record_failure(dir, c, msg)?;
                            done += 1;
                            continue;
                        }
                    }
                }
            };
            let job = CellJob {
                cell: c,
                source: o,
                object: &object,
                planned,
            };
            if let Err(err) = run_cell(dir, spec, &job, &hands, sampler.as_ref(), options, progress)
            {
                progress.println(&format!("run: {} / {key}: error: {err:#}", o.name));
                record_failure(dir, c, &format!("{err:#}"))?;
            }
            done += 1;
        }
        report(done, &o.name);
    }
    finish(dir, spec, options, &mine)
}

/// The cells this process owns once the spec is checked and the folder opened: all of
/// them, or its shard's (with the shard's lock).
fn own_cells(
    dir: &RunDir,
    spec: &RunSpec,
    options: &RunOptions,
) -> anyhow::Result<(Vec<Cell>, Option<std::fs::File>)> {
    if let Err(e) = spec.check() {
        return Err(anyhow::Error::new(e).context("the run spec is not valid"));
    }
    match options.shard {
        Some(s) => {
            let (assignment, lock) = join_shared_run(dir, spec, s, options.resume)?;
            Ok((cells_named(spec, &assignment.cells), Some(lock)))
        }
        None => {
            open_run(dir, spec, options.resume)?;
            Ok((cells(spec), None))
        }
    }
}

/// After this process's cells (`mine`): a shard that leaves cells of the run unfinished
/// says so; otherwise the tables and the report are written.
fn finish(
    dir: &RunDir,
    spec: &RunSpec,
    options: &RunOptions,
    mine: &[Cell],
) -> anyhow::Result<RunOutcome> {
    if let Some(s) = options.shard {
        let left = cells(spec)
            .iter()
            .filter(|c| !dir.cell_state(spec, c).is_finished(spec.validate))
            .count();
        if left > 0 {
            let failed = mine
                .iter()
                .filter(|c| matches!(dir.cell_state(spec, c), crate::run::CellState::Failed(_)))
                .count();
            return Ok(RunOutcome::ShardDone {
                shard: s,
                cells: mine.len(),
                failed,
                left,
            });
        }
    }
    Ok(RunOutcome::Complete(Box::new(write_report(
        dir,
        crate::estimate::Calibration::shipped(),
    )?)))
}

/// Starts the run folder of a single process: refuses a folder that holds a run unless
/// resuming it with the same spec; writes `run.json`.
fn open_run(dir: &RunDir, spec: &RunSpec, resume: bool) -> anyhow::Result<()> {
    let out = dir.root.display();
    if dir.spec_path().is_file() {
        if !resume {
            anyhow::bail!("{out} already holds a run; continue it with --resume (same options), or choose a new --out");
        }
        let old = dir.read_spec()?;
        if let Some(field) = spec_difference(&old, spec) {
            anyhow::bail!("cannot resume {out}: it was run with different settings (`{field}` differs); use the same options, or a new --out");
        }
    }
    std::fs::create_dir_all(&dir.root).with_context(|| format!("cannot create {out}"))?;
    write_atomically(
        &dir.spec_path(),
        serde_json::to_string_pretty(spec)?.as_bytes(),
    )?;
    Ok(())
}

/// Joins (or starts) a run folder shared by the shards of one run: writes `run.json` if no
/// shard has yet (exclusively, so concurrent shards never replace each other's), or checks
/// that it holds these settings; refuses another shard count than the folder's; takes the
/// shard's lock; records its assignment in `shards/K-of-N.json`.
pub fn join_shared_run(
    dir: &RunDir,
    spec: &RunSpec,
    s: Shard,
    resume: bool,
) -> anyhow::Result<(Assignment, std::fs::File)> {
    let out = dir.root.display();
    std::fs::create_dir_all(&dir.root).with_context(|| format!("cannot create {out}"))?;
    let text = serde_json::to_string_pretty(spec)?;
    let created = crate::files::create_once(&dir.spec_path(), text.as_bytes())
        .with_context(|| format!("cannot write {}", dir.spec_path().display()))?;
    if !created {
        let old = dir.read_spec()?;
        if let Some(field) = spec_difference(&old, spec) {
            anyhow::bail!("cannot join the run in {out} as shard {s}: it was started with different settings (`{field}` differs); use the same options as the other shards, or a new --out");
        }
    }
    let folder = shard::shards_dir(dir);
    std::fs::create_dir_all(&folder)
        .with_context(|| format!("cannot create {}", folder.display()))?;
    if let Some(other) = shard::read_assignments(dir)?
        .iter()
        .find(|a| a.count != s.count)
    {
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
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .with_context(|| format!("cannot open {}", lock_path.display()))?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
            anyhow::bail!("shard {s} of {out} is being run by another process ({}); wait for it to end or stop it", holder.trim());
        }
        Err(std::fs::TryLockError::Error(e)) => {
            anyhow::bail!("cannot lock {}: {e}", lock_path.display())
        }
    }
    {
        use std::io::Write as _;
        let mut l = &lock;
        let _ = l.set_len(0);
        let _ = writeln!(
            l,
            "process {} on {}",
            std::process::id(),
            crate::files::host_name()
        );
    }
    let assignment = Assignment::of(spec, s);
    let path = shard::assignment_path(dir, s);
    if path.is_file() && !resume {
        anyhow::bail!(
            "shard {s} of {out} has already started ({}); continue it with --resume (same options)",
            path.display()
        );
    }
    write_atomically(
        &path,
        (serde_json::to_string_pretty(&assignment)? + "\n").as_bytes(),
    )?;
    Ok((assignment, lock))
}

/// Loads one object of the run as the spec sizes it.
fn load_object(o: &RunObject, spec: &RunSpec, options: &RunOptions) -> anyhow::Result<ObjectModel> {
    let input = ObjectInput::parse(&o.input);
    let name = input.default_name();
    let object_options = ObjectOptions {
        cache_dir: options.cache_dir.clone(),
        units: spec.units,
        ..ObjectOptions::default()
    };
    let mut object = ObjectModel::load(input, &name, spec.scaling, &object_options)
        .with_context(|| format!("cannot prepare object `{}`", o.input))?;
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

fn record_failure(dir: &RunDir, cell: &Cell, message: &str) -> anyhow::Result<()> {
    crate::files::record_failure(&dir.cell(&cell.folder(), &cell.object), message)
}

/// One cell to optimise (and validate), with its object loaded.
struct CellJob<'a> {
    cell: &'a Cell,
    source: &'a RunObject,
    object: &'a ObjectModel,
    planned: Planned<'a>,
}

/// Optimises the cell's grasps (unless its `grasps.json` is there), then validates them
/// under every protocol whose files are missing.
/// The run's diffusion model, checked against the weights its spec names; the error (the
/// way out included) fails the diffusion cells only.
fn load_sampler(settings: &DiffusionSettings) -> Result<DiffusionModel, String> {
    let path = crate::diffusion::resolve_model_path(&settings.model);
    let model = DiffusionModel::load(&path).map_err(|e| e.to_string())?;
    if model.manifest.weights_sha256 != settings.weights_sha256 {
        return Err(format!(
            "the diffusion model at {} is not the one this run was started with (weights {} against {} in run.json). Fix: start a new run, or put that model back",
            path.display(),
            &model.manifest.weights_sha256[..12.min(model.manifest.weights_sha256.len())],
            if settings.weights_sha256.is_empty() { "none" } else { &settings.weights_sha256[..12.min(settings.weights_sha256.len())] }
        ));
    }
    Ok(model)
}

fn run_cell(
    dir: &RunDir,
    spec: &RunSpec,
    job: &CellJob,
    hands: &(HandModel, HandModel),
    sampler: Option<&Result<DiffusionModel, String>>,
    options: &RunOptions,
    progress: &dyn Progress,
) -> anyhow::Result<()> {
    let CellJob {
        cell: c,
        source,
        object,
        planned,
    } = *job;
    let key = c.folder();
    let cell = dir.cell(&key, &object.name);
    std::fs::create_dir_all(&cell).with_context(|| format!("cannot create {}", cell.display()))?;
    let _ = std::fs::remove_file(dir.error_path(&key, &object.name));
    let result: OptimizeResult = if dir.grasps_path(&key, &object.name).is_file() {
        let result = dir.stored_cell(spec, c.clone()).grasps()?;
        // A cell kept lean (grasps.json alone) gets its history back: the same bytes the
        // optimiser wrote, both files coming from the one record.
        let history = cell.join(crate::run::record::HISTORY_FILE);
        if !history.is_file() {
            write_atomically(&history, result.history_csv().as_bytes())?;
        }
        result
    } else {
        let settings = OptimizeSettings {
            threads: options.threads,
            ..spec.optimize.clone()
        };
        let message = format!("{} / {key}", object.name);
        let mut observer = ReportIterations {
            progress,
            message: &message,
        };
        let both = Bimanual::new(&hands.0, &hands.1);
        let energy = &spec.energy[c.variant_index];
        let mut result = match planned {
            Planned::Mesh if c.variant == Variant::Diffusion => {
                let (Some(d), Some(sampler)) = (&spec.diffusion, sampler) else {
                    anyhow::bail!("run.json has no diffusion settings for the diffusion variant")
                };
                let model = sampler.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
                crate::diffusion::sample_and_polish(
                    object,
                    both,
                    model,
                    energy,
                    &settings,
                    d.steps,
                    d.polish_iters,
                    &mut observer,
                )
            }
            Planned::Partial(_) if c.variant == Variant::Diffusion => {
                anyhow::bail!("the diffusion variant samples on the full mesh only")
            }
            Planned::Mesh => {
                optimize_variant(object, both, c.variant, energy, &settings, &mut observer)
            }
            Planned::Partial(p) => optimize_variant_on(
                &p.planning(&object.name),
                both,
                c.variant,
                energy,
                &settings,
                &mut observer,
            ),
        }
        .with_context(|| format!("optimising {}", object.name))?;
        result.source = Some(ObjectRef::of(&source.input, spec.scaling, spec.units));
        result.write(&cell)?;
        result
    };
    if spec.validate {
        validate_cell(dir, spec, &key, object, &result, options, progress)?;
    }
    Ok(())
}

/// Validates the grasps `result` of the cell in folder `key` under each validation of the
/// run it does not hold yet, each written by [`RunDir::write_validation`].
fn validate_cell(
    dir: &RunDir,
    spec: &RunSpec,
    key: &str,
    object: &ObjectModel,
    result: &OptimizeResult,
    options: &RunOptions,
    progress: &dyn Progress,
) -> anyhow::Result<()> {
    let convex = object
        .convex()
        .with_context(|| format!("cannot decompose {} into convex pieces", object.name))?;
    // The further protocols first: `validation.json`, written last, marks the cell
    // finished for runs of one protocol (and `pipeline report` of older code).
    let validations = spec.validations();
    let order = (1..validations.len()).chain(std::iter::once(0));
    for k in order {
        let config = validations[k];
        if dir
            .validation_path_of(key, &object.name, k, config)
            .is_file()
        {
            continue;
        }
        let message = format!("{} / {key} / {}", object.name, config.protocol);
        let (v, _) = validate_result(
            result,
            &convex.pieces,
            &spec.densities,
            config,
            options.threads,
            Some((progress, &message)),
            false,
        )?;
        dir.write_validation(key, &object.name, k, config, &v)?;
    }
    Ok(())
}
