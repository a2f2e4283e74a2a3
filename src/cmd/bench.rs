//! `pipeline bench`: throughput on this machine, one line per measurement. The measuring is
//! [`dualgrasp::bench`]'s; this prints it. Figures for notes, never test gates.
use std::process::ExitCode;
use std::time::Instant;

use dualgrasp::bench::{self, Rate};
use dualgrasp::energy::{EnergyProfile, Variant};
use dualgrasp::validate::ValidationConfig;

use super::common::ObjectArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to measure.
    #[arg(value_enum, default_value_t = Target::All)]
    pub target: Target,
    /// Objects for the SDF benchmark (paths or embedded names).
    #[arg(long = "object", value_name = "PATH|NAME", default_values_t = vec!["mug".to_string(), "bottle".to_string()])]
    pub objects: Vec<String>,
    /// Object of the optimiser benchmark (and of `validate` and `gpis`); for `optimize`
    /// also a folder of meshes, each benchmarked, then their mean (e.g. `.cache/dexycb
    /// --scaling normalized`, the 21 DexYCB objects).
    #[arg(long, default_value = "can")]
    pub opt_object: String,
    /// Grasps in the optimiser benchmark's batch.
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Annealing iterations of the optimiser benchmark.
    #[arg(long, default_value_t = 5000)]
    pub iters: u32,
    /// Threads of the optimiser benchmark.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// A run config (`pipeline run --config`'s format): the optimiser benchmark uses its
    /// `energy.baseline` instead of the default baseline energy (for instance
    /// results/bimangrasp_released.json, BimanGrasp's released penetration terms), the
    /// validator benchmark its `validation` instead of `--protocol`'s defaults (on the same
    /// grasps: to measure a protocol change, e.g. a longer timestep).
    #[arg(long, value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
    /// The diffusion model of the diffusion benchmark.
    #[arg(long, default_value = dualgrasp::diffusion::DEFAULT_MODEL)]
    pub diffusion_model: String,
    /// Polish iterations of the diffusion benchmark, comma-separated (each measured on the
    /// same samples; default: the run's default).
    #[arg(long, value_delimiter = ',')]
    pub polish: Vec<u32>,
    /// DDIM steps of the diffusion benchmark.
    #[arg(long, default_value_t = dualgrasp::diffusion::DEFAULT_STEPS)]
    pub diffusion_steps: usize,
    /// Protocol of the validator benchmark.
    #[arg(long, value_enum, default_value_t = dualgrasp::validate::Protocol::Gravity6)]
    pub protocol: dualgrasp::validate::Protocol,
    #[command(flatten)]
    pub object: ObjectArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// Forward kinematics, point gradients and hand signed distance.
    Kinematics,
    /// Object signed distance grid queries (and grid build time).
    Sdf,
    /// One bimanual energy evaluation with its 62-number gradient (variant `all`).
    Energy,
    /// The annealing optimiser: optimised bimanual grasps per second (variant baseline).
    Optimize,
    /// The MuJoCo validator: validated grasps per second (--protocol, three densities).
    Validate,
    /// The diffusion sampler (sampling and polish) against the optimiser at its default
    /// length, on --opt-object, --batch grasps.
    Diffusion,
    /// Partial views: observing, fitting a GPIS and querying it, at 1, 2 and 3 views.
    Gpis,
    /// Everything.
    All,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    println!(
        "bench: {} threads available to rayon, release build: {}",
        rayon::current_num_threads(),
        !cfg!(debug_assertions)
    );
    if matches!(args.target, Target::Kinematics | Target::All) {
        bench_kinematics()?;
    }
    if matches!(args.target, Target::Sdf | Target::All) {
        bench_sdf(&args)?;
    }
    if matches!(args.target, Target::Energy | Target::All) {
        bench_energy(&args)?;
    }
    if matches!(args.target, Target::Optimize | Target::All) {
        bench_optimize(&args)?;
    }
    if matches!(args.target, Target::Validate | Target::All) {
        bench_validate(&args)?;
    }
    if matches!(args.target, Target::Gpis | Target::All) {
        bench_gpis(&args)?;
    }
    if matches!(args.target, Target::Diffusion | Target::All) {
        bench_diffusion(&args)?;
    }
    if let Some(m) = super::common::peak_memory_mib() {
        println!("bench: peak memory {m:.0} MiB");
    }
    Ok(ExitCode::SUCCESS)
}

fn print_rates(rates: &[Rate]) {
    for r in rates {
        println!("{}", r.line());
    }
}

fn bench_kinematics() -> anyhow::Result<()> {
    print_rates(&bench::kinematics()?);
    Ok(())
}

fn bench_sdf(args: &Args) -> anyhow::Result<()> {
    for spec in &args.objects {
        let start = Instant::now();
        let object = args.object.load(spec)?;
        let load = start.elapsed().as_secs_f64();
        let dims = object.sdf.dims();
        println!(
            "sdf: {:<20} grid {}x{}x{} voxel {:.2} mm, prepared in {:.2} s ({})",
            object.name,
            dims[0],
            dims[1],
            dims[2],
            object.sdf.voxel() * 1e3,
            load,
            if object.sdf_from_cache {
                "grid from cache"
            } else {
                "grid built"
            }
        );
        print_rates(&bench::sdf(&object));
    }
    Ok(())
}

fn bench_energy(args: &Args) -> anyhow::Result<()> {
    let object = args.object.load("can")?;
    let (rates, profile) = bench::energy(&object)?;
    print_rates(&rates[..1]);
    print_shares("energy: time shares", &profile);
    print_rates(&rates[1..]);
    Ok(())
}

/// The baseline energy of `--config`, or the default one.
fn baseline_energy(args: &Args) -> anyhow::Result<dualgrasp::energy::EnergyConfig> {
    Ok(match &args.config {
        Some(path) => dualgrasp::run_config::RunConfig::load(path)?
            .energies(&[Variant::Baseline])?
            .remove(0),
        None => Variant::Baseline.config(),
    })
}

fn bench_optimize(args: &Args) -> anyhow::Result<()> {
    let config = baseline_energy(args)?;
    // A folder of meshes: each object's rate, then their mean.
    let objects = super::common::object_list(&args.opt_object)?;
    if objects.len() > 1 {
        let mut rates = Vec::with_capacity(objects.len());
        for (name, spec) in &objects {
            let object = args.object.load(spec)?;
            let rate =
                bench::optimize_rate(&object, &config, args.batch, args.iters, args.threads)?;
            println!("optimize: {name}: {rate:.2} grasps/s");
            rates.push(rate);
        }
        println!(
            "optimize: {} objects ({} grasps x {} iterations each, {} threads, variant baseline): mean {:.2} grasps/s (slowest {:.2}, fastest {:.2})",
            rates.len(),
            args.batch,
            args.iters,
            args.threads,
            rates.iter().sum::<f64>() / rates.len() as f64,
            rates.iter().copied().fold(f64::INFINITY, f64::min),
            rates.iter().copied().fold(0.0, f64::max)
        );
        return Ok(());
    }
    let object = args.object.load(&objects[0].1)?;
    let b = bench::optimize(&object, &config, args.batch, args.iters, args.threads)?;
    println!(
        "optimize: {} ({} grasps x {} iterations, {} threads, variant baseline{}): {:.2} grasps/s (annealing {:.1} s, setup {:.2} s)",
        b.object,
        b.batch,
        b.iters,
        b.threads,
        args.config.as_ref().map(|p| format!(", energy of {}", p.display())).unwrap_or_default(),
        b.grasps_per_second,
        b.anneal_seconds,
        b.setup_seconds
    );
    println!(
        "optimize: {:.1} µs per grasp-iteration over the run (core time / iterations); energy + gradient at the optimised grasps {:.1} µs",
        b.seconds_per_grasp_iteration * 1e6,
        b.seconds_per_evaluation * 1e6
    );
    print_shares(
        "optimize: energy time shares at the optimised grasps",
        &b.profile,
    );
    let per = |x: u64| x as f64 / b.evaluations as f64;
    println!(
        "optimize: E_pen per evaluation at the optimised grasps: {:.1} geoms within reach ({:.1} boxes against the convex pieces), {:.0} field queries",
        per(b.profile.pen_geoms),
        per(b.profile.pen_boxes),
        per(b.profile.pen_queries)
    );
    Ok(())
}

fn bench_gpis(args: &Args) -> anyhow::Result<()> {
    let object = args.object.load_mesh(&args.opt_object)?;
    for f in bench::gpis(&args.opt_object, &object.mesh)? {
        println!(
            "gpis: {} from {} view(s): {} observed points, {} training points; observe + fit {:.1} ms; distance + gradient {:.2} µs; with variance {:.1} µs",
            args.opt_object,
            f.views,
            f.observed_points,
            f.training_points,
            f.fit_seconds * 1e3,
            f.query_seconds * 1e6,
            f.variance_query_seconds * 1e6
        );
        for g in &f.grids {
            let [nx, ny, nz] = g.dims;
            println!(
                "gpis grid: {} view(s), voxel {:.0} mm: {nx}×{ny}×{nz} nodes, build {:.0} ms; |grid − exact| at {} points with |d| < 2 cm: distance max {:.3} mean {:.4} mm, σ max {:.3} mean {:.4} mm (σ up to {:.1} mm); distance + gradient {:.0} ns; with σ {:.0} ns",
                f.views,
                g.voxel * 1e3,
                g.build_seconds * 1e3,
                g.points,
                g.distance_max * 1e3,
                g.distance_mean * 1e3,
                g.std_max * 1e3,
                g.std_mean * 1e3,
                g.max_std * 1e3,
                g.query_seconds * 1e9,
                g.std_query_seconds * 1e9
            );
        }
    }
    Ok(())
}

/// Validation of real optimised grasps (the can: 16 grasps × 2000 iterations, seed 0) under
/// `--protocol` (or `--config`'s validation) at ρ = 5000, 2500, 500, the hand–hand gates
/// off; see [`dualgrasp::bench::validate`].
fn bench_validate(args: &Args) -> anyhow::Result<()> {
    // The config first: a bad file is refused before any work.
    let from_file = match &args.config {
        Some(path) => dualgrasp::run_config::RunConfig::load(path)?.validation,
        None => None,
    };
    let source = match (&from_file, &args.config) {
        (Some(_), Some(path)) => format!(", validation of {}", path.display()),
        _ => String::new(),
    };
    let config = match from_file {
        Some(c) => {
            c.check().map_err(|e| {
                anyhow::anyhow!(
                    "run config {}: validation: {e}",
                    args.config.as_ref().expect("a file").display()
                )
            })?;
            c
        }
        None => ValidationConfig::for_protocol(args.protocol),
    };
    let object = args.object.load(&args.opt_object)?;
    let b = bench::validate(&object, &config, args.threads)?;
    println!(
        "validate: {} ({} grasps, {} protocol{}, hand–hand gates off, ρ = 5000/2500/500, dt {:.6} s, {} threads): {:.2} grasps/s (scene setup {:.2} s)",
        b.object,
        b.grasps,
        b.config.protocol,
        source,
        b.config.physics.timestep,
        b.threads,
        b.grasps_per_second(),
        b.setup_seconds
    );
    println!(
        "validate: {:.0} MuJoCo steps/s over all workers, {:.1} µs per step per core; {} gated without simulation; successes per ρ {:?}",
        b.steps / b.seconds,
        b.seconds_per_step() * 1e6,
        b.gated,
        b.successes
    );
    let f = &b.fail_fast;
    println!(
        "validate: with --fail-fast {:.2} grasps/s ({:.2}× the full tests); successes {}, failure patterns differing in {} grasp × density",
        b.grasps as f64 / f.seconds,
        b.seconds / f.seconds,
        if f.same_success { "identical" } else { "DIFFERENT: report this" },
        f.other_pattern
    );
    if let Some(c) = &b.bare {
        println!(
            "validate: {:.2}× a bare mj_step ({} grasps on one thread, {} steps: {:.1} µs per step in the validator, {:.1} µs in mj_step alone; the bare replay ends every test {})",
            c.ratio(),
            c.grasps,
            c.steps,
            c.validator_step * 1e6,
            c.bare_step * 1e6,
            if c.same_ends { "where the validator did" } else { "ELSEWHERE: report this" }
        );
        // An upper bound: two threads on a shared machine step slower than one alone.
        println!(
            "validate: {:.0} steps a simulated grasp here ({:.0} when every test holds to its end); at a bare mj_step's cost {} threads could validate at most {:.2} grasps/s here ({:.2} with every hold full)",
            c.steps_per_grasp,
            c.steps_per_grasp_full,
            b.threads.max(1),
            c.ceiling(b.threads, false),
            c.ceiling(b.threads, true)
        );
        println!(
            "validate: inside mj_step ({:.1} contacts a step on average): collision {:.0} % (broad phase {:.0} %, narrow phase {:.0} %), making the constraints {:.0} %, the constraint solver {:.0} %, kinematics and inertia {:.0} %",
            c.contacts_per_step, c.collision, c.broad_phase, c.narrow_phase, c.make_constraints, c.solver, c.kinematics
        );
    }
    let m = &b.convex_fc;
    println!(
        "validate: convex force-closure metric {:.0} µs per grasp × density ({} solves, {:.1} contacts on average, at most {}), {:.2} ms per grasp = {:.2} % of the validation's core time; without it {:.2} grasps/s (outcomes {})",
        m.seconds_per_solve * 1e6,
        m.solves,
        m.mean_contacts,
        m.max_contacts,
        m.seconds_per_grasp * 1e3,
        m.share,
        b.grasps as f64 / m.seconds_without,
        if m.same_without { "identical" } else { "DIFFER: report this" }
    );
    Ok(())
}

/// One line with each energy stage's share of the profiled time.
fn print_shares(label: &str, p: &EnergyProfile) {
    let [kinematics, contacts, pen, spen, bimpen, joints] = bench::shares(p);
    println!(
        "{label}: kinematics {kinematics:.0}%, contact terms (E_dis, E_fc, E_vew, E_sep, E_div, gravity) {contacts:.0}%, E_pen {pen:.0}%, E_spen {spen:.0}%, E_bimpen {bimpen:.0}%, E_joint {joints:.0}%"
    );
}

fn bench_diffusion(args: &Args) -> anyhow::Result<()> {
    let model = dualgrasp::diffusion::DiffusionModel::load(
        &dualgrasp::diffusion::resolve_model_path(&args.diffusion_model),
    )?;
    let object = args.object.load(&args.opt_object)?;
    let optimise_iters = dualgrasp::optimize::DEFAULT_ITERS;
    let polish = if args.polish.is_empty() {
        vec![dualgrasp::diffusion::DEFAULT_POLISH]
    } else {
        args.polish.clone()
    };
    let b = bench::diffusion(
        &object,
        &model,
        &Variant::Baseline.config(),
        args.batch,
        args.diffusion_steps,
        &polish,
        optimise_iters,
        args.threads,
    )?;
    let per = |s: f64| s / b.batch as f64 * 1e3;
    println!(
        "diffusion: {} ({} grasps, {} threads, model {} parameters)",
        object.name, b.batch, args.threads, model.manifest.parameters
    );
    println!(
        "  sample ({} DDIM steps)            {:>9.1} grasps/s  ({:.2} ms each)",
        b.steps,
        b.batch as f64 / b.sample_seconds,
        per(b.sample_seconds)
    );
    println!(
        "  optimiser ({} iterations)      {:>9.2} grasps/s  ({:.1} ms each)",
        b.optimise_iters,
        b.optimiser_rate(),
        per(b.optimise_seconds)
    );
    for (k, &(iters, seconds)) in b.polish_seconds.iter().enumerate() {
        println!(
            "  sample + polish ({iters:>4} iterations) {:>9.1} grasps/s  ({:.2} ms each; polish {:.2} ms): {:.0}x the optimiser",
            b.diffusion_rate(k),
            per(b.sample_seconds + seconds),
            per(seconds),
            b.diffusion_rate(k) / b.optimiser_rate()
        );
    }
    Ok(())
}
