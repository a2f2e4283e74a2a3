//! `pipeline run`: the whole experiment. Parses the flags into a run spec and runs it with
//! [`dualgrasp::experiment::run`] (the cells, resume, shards and the run folder are
//! there), drawing its progress and printing the one-screen table.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use dualgrasp::energy::Variant;
use dualgrasp::experiment::{self, RunOptions, RunOutcome};
use dualgrasp::optimize::OptimizeSettings;
use dualgrasp::partial::PartialSettings;
use dualgrasp::run::{RunDir, RunObject, RunSpec, SpecError};
use dualgrasp::run_config::RunConfig;
use dualgrasp::shard::Shard;
use dualgrasp::validate::{Protocol, ValidationConfig};

use super::common::{object_list, print_summary, ObjectArgs, OptimizerArgs};
use super::progress::Terminal;

/// The default `--variants`: the rows of the BimanGrasp tables, comma-separated.
static PAPER_VARIANTS: std::sync::LazyLock<String> =
    std::sync::LazyLock::new(|| Variant::PAPER.map(Variant::name).join(","));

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
    /// The diffusion model folder the `diffusion` variant samples from (`pipeline train`).
    #[arg(long, default_value = dualgrasp::diffusion::DEFAULT_MODEL)]
    pub diffusion_model: String,
    /// Annealer iterations that polish each diffusion sample.
    #[arg(long, default_value_t = dualgrasp::diffusion::DEFAULT_POLISH)]
    pub polish: u32,
    /// DDIM denoising steps of each diffusion sample.
    #[arg(long, default_value_t = dualgrasp::diffusion::DEFAULT_STEPS)]
    pub diffusion_steps: usize,
    #[command(flatten)]
    pub object: ObjectArgs,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Threads are not part of the spec: results do not depend on them.
    let optimize = OptimizeSettings {
        threads: 0,
        ..args.optimizer.settings()?
    };
    let spec = build_spec(&args, optimize)?;
    spec.check().map_err(flag_advice)?;
    let dir = RunDir::new(&args.out);
    let options = RunOptions {
        threads: args.optimizer.threads,
        resume: args.resume,
        shard: args.shard,
        cache_dir: args.object.options().cache_dir,
    };
    let started = Instant::now();
    let terminal = Terminal::new(args.quiet, "object×variant");
    let outcome = experiment::run(&dir, &spec, &options, &terminal);
    terminal.finish();
    match outcome? {
        RunOutcome::ShardDone {
            shard,
            cells,
            failed,
            left,
        } => {
            println!(
                "run: shard {shard}: its {cells} cells done in {:.1} s ({failed} failed); {left} cells of the run are left to other shards; `pipeline report {}` builds the tables once they are in",
                started.elapsed().as_secs_f64(),
                args.out.display()
            );
            Ok(if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        RunOutcome::Complete(summary) => {
            if let Some(s) = args.shard {
                println!("run: shard {s}: its cells are done, and every cell of the run is finished: the tables are written");
            }
            println!(
                "run: {} objects × {} variants × {} conditions in {:.1} s{}",
                spec.objects.len(),
                spec.variants.len(),
                spec.conditions().len(),
                started.elapsed().as_secs_f64(),
                super::common::peak_memory_mib()
                    .map(|m| format!(", peak memory {m:.0} MiB"))
                    .unwrap_or_default()
            );
            print_summary(&summary, &args.out);
            Ok(if summary.failed.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}

/// What to change on the command line for a spec that is not valid.
fn flag_advice(err: SpecError) -> anyhow::Error {
    match err {
        SpecError::NoVariants => anyhow::anyhow!(
            "--variants is empty (known: {})",
            Variant::ALL.map(|v| v.name()).join(", ")
        ),
        SpecError::Views(bad) => {
            anyhow::anyhow!("--observe takes numbers of views from 1 to 3, got {bad}")
        }
        SpecError::Density(bad) => {
            anyhow::anyhow!("--rho must hold positive densities in kg/m³, got {bad}")
        }
        SpecError::ProtocolTwice(p) => anyhow::anyhow!("--protocol names {p} twice"),
        SpecError::Validation { .. } => anyhow::anyhow!("run config: {err}"),
        SpecError::Schedule(_) | SpecError::EnergyCount { .. } => {
            anyhow::anyhow!("run config: {err} (see --config)")
        }
    }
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
    if let Some(v) = &file.validation {
        v.check()
            .map_err(|e| anyhow::anyhow!("run config: validation: {e}"))?;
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
    let objects: Vec<RunObject> = object_list(&args.objects)?
        .into_iter()
        .map(|(name, input)| RunObject { name, input })
        .collect();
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
        partial: PartialSettings {
            seed,
            ..file.partial.clone().unwrap_or_default()
        },
        diffusion: args.variants.contains(&Variant::Diffusion).then(|| {
            let model = dualgrasp::diffusion::resolve_model_path(&args.diffusion_model);
            // A missing model fails the diffusion cells with the way out; the rest runs.
            let weights_sha256 = dualgrasp::diffusion::DiffusionModel::load(&model)
                .map(|m| m.manifest.weights_sha256)
                .unwrap_or_default();
            dualgrasp::diffusion::DiffusionSettings {
                model: args.diffusion_model.clone(),
                weights_sha256,
                steps: args.diffusion_steps,
                polish_iters: args.polish,
            }
        }),
    })
}
