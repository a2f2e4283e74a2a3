//! `pipeline bench`: throughput of the inner-loop primitives on this machine.
//!
//! Prints one line per measurement with its rate. Timings use the wall clock over a
//! fixed amount of work, after a warm-up; they are figures for notes, never test gates.
use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use dualgrasp::hand::{Bimanual, HandModel, HandPose, LinkFrames, Side, POSE_DIM};
use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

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
    /// --scaling normalized`, issue 14's 21 objects).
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
    if let Some(m) = super::common::peak_memory_mib() {
        println!("bench: peak memory {m:.0} MiB");
    }
    Ok(ExitCode::SUCCESS)
}

fn random_poses(hand: &HandModel, n: usize, seed: u64) -> Vec<HandPose> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let ranges = hand.joint_ranges();
    (0..n)
        .map(|_| {
            let axis = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            let r: Matrix3<f64> = Rotation3::new(axis * 4.0).into_inner();
            let t = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>()) * 0.3;
            let mut q = [0.0; 22];
            for (k, qk) in q.iter_mut().enumerate() {
                *qk = ranges[k][0] + rng.random::<f64>() * (ranges[k][1] - ranges[k][0]);
            }
            HandPose::from_rotation(t, &r, q)
        })
        .collect()
}

/// Runs `work` once to warm up, then `reps` times, and returns seconds per rep.
fn time<F: FnMut()>(reps: usize, mut work: F) -> f64 {
    work();
    let start = Instant::now();
    for _ in 0..reps {
        work();
    }
    start.elapsed().as_secs_f64() / reps as f64
}

fn rate(label: &str, count: f64, seconds: f64, unit: &str) {
    let per = seconds / count;
    let (scaled, suffix) = if per < 1e-6 { (per * 1e9, "ns") } else { (per * 1e6, "µs") };
    println!("{label:<44} {:>12.0} {unit}/s  ({scaled:.1} {suffix} each)", count / seconds);
}

fn bench_kinematics() -> anyhow::Result<()> {
    let hand = HandModel::load(Side::Right).context("cannot load the right hand model")?;
    let poses = random_poses(&hand, 4096, 7);
    let mut frames = LinkFrames::new(&hand);
    let s = time(20, || {
        for p in &poses {
            hand.forward(black_box(p), &mut frames);
        }
        black_box(&frames);
    });
    rate("kinematics: forward, 1 thread", poses.len() as f64, s, "poses");

    let mut batch = vec![LinkFrames::new(&hand); poses.len()];
    let s = time(20, || hand.forward_batch(black_box(&poses), &mut batch));
    rate(&format!("kinematics: forward_batch, {} threads", rayon::current_num_threads()), poses.len() as f64, s, "poses");

    // The optimiser's per-contact cost: a contact point and its gradient chained to 31 numbers.
    let candidates = hand.contact_candidates();
    hand.forward(&poses[0], &mut frames);
    let mut grad = [0.0; POSE_DIM];
    let s = time(200, || {
        for c in candidates {
            let p = frames.point(c.link, &c.position);
            hand.accumulate_point_gradient(&frames, c.link, &p, &Vector3::new(0.1, -0.2, 0.3), &mut grad);
        }
        black_box(&grad);
    });
    rate("kinematics: contact point + gradient", candidates.len() as f64, s, "points");

    // Object points against the hand's collision primitives (E_pen's inner query).
    hand.forward_with_geoms(&poses[0], &mut frames);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let origin = *frames.translation(0);
    let queries: Vec<Vector3<f64>> = (0..2000)
        .map(|_| origin + Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>()) * 0.2)
        .collect();
    let s = time(50, || {
        let mut acc = 0.0;
        for q in &queries {
            acc += hand.signed_distance(&frames, q).distance;
        }
        black_box(acc);
    });
    rate("kinematics: hand signed distance (all geoms)", queries.len() as f64, s, "queries");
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
            if object.sdf_from_cache { "grid from cache" } else { "grid built" }
        );
        // Points spread within 2 cm of the surface, as hand points are during a grasp.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let points: Vec<Point3<f64>> = (0..100_000)
            .map(|i| {
                let s = &object.surface[i % object.surface.len()];
                s.position + s.normal * (rng.random::<f64>() * 0.04 - 0.02)
            })
            .collect();
        let s = time(10, || {
            let mut acc = 0.0;
            for p in &points {
                acc += object.sdf.query(black_box(p)).0;
            }
            black_box(acc);
        });
        rate(&format!("sdf: query + gradient, 1 thread ({})", object.name), points.len() as f64, s, "queries");
        let s = time(10, || {
            let acc: f64 = points.par_iter().map(|p| object.sdf.query(p).0).sum();
            black_box(acc);
        });
        rate(&format!("sdf: query + gradient, {} threads ({})", rayon::current_num_threads(), object.name), points.len() as f64, s, "queries");
    }
    Ok(())
}

fn bench_energy(args: &Args) -> anyhow::Result<()> {
    use dualgrasp::energy::{BimanualEnergy, GraspState, Variant, GRASP_DIM};
    use dualgrasp::hand::FLEXED_POSE;
    use dualgrasp::scene::HandPlacement;

    let left = HandModel::load(Side::Left).context("cannot load the left hand model")?;
    let right = HandModel::load(Side::Right).context("cannot load the right hand model")?;
    let object = args.object.load("can")?;
    // What the optimiser reads by default: the grid of the convex pieces, and the pieces.
    let planning = dualgrasp::optimize::PlanningObject::from_model(&object, &Variant::All.config())?;
    let energy = BimanualEnergy::new(Bimanual::new(&left, &right), planning.field, &planning.surface, Point3::origin(), Variant::All.config()).with_pieces(&planning.pieces);
    // Near-grasps: the hands facing the can from both sides, fingers flexed, jittered.
    let placements = HandPlacement::facing_pair(0.04);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let states: Vec<GraspState> = (0..64)
        .map(|_| {
            let mut pose = |p: &HandPlacement, hand: &HandModel| {
                let ranges = hand.joint_ranges();
                let q = std::array::from_fn(|j| (FLEXED_POSE[j] + (rng.random::<f64>() - 0.5) * 0.4).clamp(ranges[j][0], ranges[j][1]));
                let t = p.position + Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 0.02;
                HandPose::from_rotation(t, p.rotation.to_rotation_matrix().matrix(), q)
            };
            let poses = Bimanual::new(pose(&placements[0], &left), pose(&placements[1], &right));
            let contacts = Bimanual::new(std::array::from_fn(|_| rng.random_range(0..140)), std::array::from_fn(|_| rng.random_range(0..140)));
            GraspState::new(poses, contacts)
        })
        .collect();
    let mut scratch = energy.scratch();
    let mut grad = [0.0; GRASP_DIM];
    let n = 3000;
    let s = time(3, || {
        for i in 0..n {
            black_box(energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad)));
        }
    });
    rate("energy: evaluation + gradient (variant all, can)", n as f64, s, "grasps");
    scratch.profile = true;
    for i in 0..n {
        energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad));
    }
    print_shares("energy: time shares", &scratch.timings);
    // SpringGrasp's terms: the convex E_fc is a conic program per evaluation.
    for v in [Variant::Convex, Variant::Spring] {
        let energy = BimanualEnergy::new(Bimanual::new(&left, &right), planning.field, &planning.surface, Point3::origin(), v.config()).with_pieces(&planning.pieces);
        let mut scratch = energy.scratch();
        let n = if v == Variant::Convex { 300 } else { 3000 };
        let s = time(3, || {
            for i in 0..n {
                black_box(energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad)));
            }
        });
        rate(&format!("energy: evaluation + gradient (variant {v}, can)"), n as f64, s, "grasps");
    }
    Ok(())
}

fn bench_optimize(args: &Args) -> anyhow::Result<()> {
    use dualgrasp::energy::{BimanualEnergy, GraspState, Variant, GRASP_DIM};
    use dualgrasp::optimize::{optimize_variant, OptimizeSettings};

    let left = HandModel::load(Side::Left).context("cannot load the left hand model")?;
    let right = HandModel::load(Side::Right).context("cannot load the right hand model")?;
    let config = match &args.config {
        Some(path) => dualgrasp::run_config::RunConfig::load(path)?.energies(&[Variant::Baseline])?.remove(0),
        None => Variant::Baseline.config(),
    };
    let settings = OptimizeSettings { iters: args.iters, batch: args.batch, threads: args.threads, record_every: args.iters, ..Default::default() };
    // A folder of meshes: each object's rate (grids and pieces built or read from the cache
    // first, outside the timing), then their mean.
    let objects = super::common::object_list(&args.opt_object)?;
    if objects.len() > 1 {
        let mut rates = Vec::with_capacity(objects.len());
        for (name, spec) in &objects {
            let object = args.object.load(spec)?;
            dualgrasp::optimize::PlanningObject::from_model(&object, &config)?;
            let result = optimize_variant(&object, Bimanual::new(&left, &right), Variant::Baseline, &config, &settings, &mut ())?;
            println!("optimize: {name}: {:.2} grasps/s", result.timings.grasps_per_second);
            rates.push(result.timings.grasps_per_second);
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
    let result = optimize_variant(&object, Bimanual::new(&left, &right), Variant::Baseline, &config, &settings, &mut ())?;
    let t = result.timings;
    println!(
        "optimize: {} ({} grasps x {} iterations, {} threads, variant baseline{}): {:.2} grasps/s (annealing {:.1} s, setup {:.2} s)",
        object.name,
        args.batch,
        args.iters,
        args.threads,
        args.config.as_ref().map(|p| format!(", energy of {}", p.display())).unwrap_or_default(), t.grasps_per_second, t.anneal_seconds, t.setup_seconds
    );
    // Where the time goes: the energy stages, profiled on the optimised grasps (the late,
    // close-contact phase where most iterations are spent), against the annealing time.
    // On what the optimiser reads: the grid of the convex pieces, and the pieces.
    let planning = dualgrasp::optimize::PlanningObject::from_model(&object, &config)?;
    let energy = BimanualEnergy::new(Bimanual::new(&left, &right), planning.field, &planning.surface, Point3::origin(), config.clone()).with_pieces(&planning.pieces);
    let states: Vec<GraspState> =
        result.grasps.iter().map(|g| g.state()).collect();
    let mut scratch = energy.scratch();
    scratch.profile = true;
    let mut grad = [0.0; GRASP_DIM];
    let reps = 2000;
    for i in 0..reps {
        energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad));
    }
    let p = scratch.timings;
    let per_eval = (p.kinematics + p.contacts + p.pen + p.spen + p.bimpen + p.joints) / reps as f64 * 1e-9;
    let run_mean = t.anneal_seconds * args.threads.max(1) as f64 / (args.batch as f64 * args.iters as f64);
    println!(
        "optimize: {:.1} µs per grasp-iteration over the run (core time / iterations); energy + gradient at the optimised grasps {:.1} µs",
        run_mean * 1e6,
        per_eval * 1e6
    );
    print_shares("optimize: energy time shares at the optimised grasps", &p);
    let per = |x: u64| x as f64 / reps as f64;
    println!(
        "optimize: E_pen per evaluation at the optimised grasps: {:.1} geoms within reach ({:.1} boxes against the convex pieces), {:.0} field queries",
        per(p.pen_geoms),
        per(p.pen_boxes),
        per(p.pen_queries)
    );
    Ok(())
}

/// Observing the optimiser benchmark's object from 1, 2, 3 views, fitting the GPIS, and
/// the energy's query (mean + gradient) and the full query with variance; then the GPIS on
/// 2, 3 and 4 mm grids: build time, accuracy near the surface, query cost.
fn bench_gpis(args: &Args) -> anyhow::Result<()> {
    use dualgrasp::gpis::GpisGrid;
    use dualgrasp::object::ObjectField;
    use dualgrasp::partial::{PartialObject, PartialSettings};
    let object = args.object.load_mesh(&args.opt_object)?;
    let settings = PartialSettings::default();
    let extent = object.mesh.bounds().extent();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let points: Vec<Vector3<f64>> = (0..20_000).map(|_| Vector3::from_fn(|i, _| rng.random_range(-0.6..0.6) * extent[i])).collect();
    for views in 1..=3 {
        let reps = 5;
        let t0 = Instant::now();
        let mut fitted = None;
        for _ in 0..reps {
            fitted = Some(black_box(PartialObject::observe(&args.opt_object, &object.mesh, views, &settings)?));
        }
        let fit = t0.elapsed().as_secs_f64() / reps as f64;
        let p = fitted.expect("reps > 0");
        let t0 = Instant::now();
        let mut acc = 0.0;
        for q in &points {
            acc += p.gpis.distance_gradient(q).0;
        }
        let mean_q = t0.elapsed().as_secs_f64() / points.len() as f64;
        let t0 = Instant::now();
        for q in points.iter().take(2000) {
            acc += p.gpis.query(&Point3::from(*q)).variance;
        }
        let full_q = t0.elapsed().as_secs_f64() / 2000.0;
        black_box(acc);
        println!(
            "gpis: {} from {views} view(s): {} observed points, {} training points; observe + fit {:.1} ms; distance + gradient {:.2} µs; with variance {:.1} µs",
            args.opt_object,
            p.cloud.len(),
            p.gpis.training_points().len(),
            fit * 1e3,
            mean_q * 1e6,
            full_q * 1e6
        );
        // The same GPIS on grids: build time, |grid − exact| near the surface (random points
        // of the scaled box with |exact distance| < 2 cm, at most 3000), and the query cost.
        let (lo, hi) = p.gpis.bounds();
        let near: Vec<Vector3<f64>> = (0..40_000)
            .map(|_| Vector3::from_fn(|i, _| rng.random_range(lo[i]..hi[i])))
            .filter(|q| p.gpis.distance(q).abs() < 0.02)
            .take(3000)
            .collect();
        for voxel in [0.002, 0.003, 0.004] {
            let reps = 3;
            let t0 = Instant::now();
            let mut built = None;
            for _ in 0..reps {
                built = Some(black_box(GpisGrid::build(&p.gpis, voxel)?));
            }
            let build = t0.elapsed().as_secs_f64() / reps as f64;
            let g = built.expect("reps > 0");
            let a = g.accuracy(&p.gpis, &near);
            let t0 = Instant::now();
            let mut acc = 0.0;
            for q in &points {
                acc += g.distance_gradient(q).0;
            }
            let dq = t0.elapsed().as_secs_f64() / points.len() as f64;
            let t0 = Instant::now();
            for q in &points {
                acc += g.distance_gradient(q).0 + g.distance_std_gradient(q).map_or(0.0, |s| s.0);
            }
            let sq = t0.elapsed().as_secs_f64() / points.len() as f64;
            black_box(acc);
            let [nx, ny, nz] = g.dims();
            println!(
                "gpis grid: {views} view(s), voxel {:.0} mm: {nx}×{ny}×{nz} nodes, build {:.0} ms; |grid − exact| at {} points with |d| < 2 cm: distance max {:.3} mean {:.4} mm, σ max {:.3} mean {:.4} mm (σ up to {:.1} mm); distance + gradient {:.0} ns; with σ {:.0} ns",
                voxel * 1e3,
                build * 1e3,
                a.points,
                a.distance_max * 1e3,
                a.distance_mean * 1e3,
                a.std_max * 1e3,
                a.std_mean * 1e3,
                g.max_std() * 1e3,
                dq * 1e9,
                sq * 1e9
            );
        }
    }
    Ok(())
}

/// Validation of real optimised grasps (the can: 16 grasps × 2000 iterations, seed 0) under
/// `--protocol` (default gravity6: stages plus six 2 s holds) at ρ = 5000, 2500, 500, with
/// the self and inter-hand gates off so that every grasp is simulated (the gates would
/// reject most of these and measure nothing); then
/// the cost of the convex force-closure metric: the same validation with it switched off,
/// and its solve time per grasp × density (a pass through the stages on one worker).
fn bench_validate(args: &Args) -> anyhow::Result<()> {
    use dualgrasp::energy::Variant;
    use dualgrasp::optimize::{optimize_variant, OptimizeSettings};
    use dualgrasp::validate::{poses_from_records, validate_batch, ValidationConfig, Validator};

    // The config first: a bad file is refused before any work.
    let from_file = match &args.config {
        Some(path) => dualgrasp::run_config::RunConfig::load(path)?.validation,
        None => None,
    };
    let source = match (&from_file, &args.config) {
        (Some(_), Some(path)) => format!(", validation of {}", path.display()),
        _ => String::new(),
    };
    let mut config = match from_file {
        Some(c) => {
            c.check().map_err(|e| anyhow::anyhow!("run config {}: validation: {e}", args.config.as_ref().expect("a file").display()))?;
            c
        }
        None => ValidationConfig::for_protocol(args.protocol),
    };
    config.penetration.inter_hand_gate = None;
    config.penetration.self_gate = None;
    let left = HandModel::load(Side::Left).context("cannot load the left hand model")?;
    let right = HandModel::load(Side::Right).context("cannot load the right hand model")?;
    let object = args.object.load(&args.opt_object)?;
    // The schedule per iteration (length 0): the same 16 grasps as before the schedule
    // stretched over the run, so validation figures stay comparable across sessions.
    let settings = OptimizeSettings {
        iters: 2000,
        batch: 16,
        threads: args.threads,
        record_every: 2000,
        schedule: dualgrasp::optimize::Schedule { length: 0, ..Default::default() },
        ..Default::default()
    };
    let variant = Variant::Baseline;
    let result = optimize_variant(&object, Bimanual::new(&left, &right), variant, &variant.config(), &settings, &mut ())?;
    let (sides, grasps) = poses_from_records(&result.grasps)?;
    let densities = [5000.0, 2500.0, 500.0];
    let t0 = Instant::now();
    let validator = Validator::new(&object.name, &object.convex()?.pieces, &sides, &densities, &config)?;
    let setup = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let outcomes = validate_batch(&validator, &grasps, args.threads, None)?;
    let seconds = t0.elapsed().as_secs_f64();
    let dt = config.physics.timestep;
    let stage_steps = ((config.stages.grasp_seconds + config.stages.squeeze_seconds) / dt).round();
    let mut steps = 0.0;
    for g in &outcomes {
        for d in &g.densities {
            if !g.gated {
                steps += stage_steps;
            }
            steps += d.tests.iter().map(|t| (t.seconds / dt).round()).sum::<f64>();
        }
    }
    let gated = outcomes.iter().filter(|g| g.gated).count();
    let ok: Vec<usize> = (0..densities.len()).map(|k| outcomes.iter().filter(|g| g.densities[k].success).count()).collect();
    println!(
        "validate: {} ({} grasps, {} protocol{}, hand–hand gates off, ρ = 5000/2500/500, dt {:.6} s, {} threads): {:.2} grasps/s (scene setup {:.2} s)",
        object.name,
        grasps.len(),
        config.protocol,
        source,
        dt,
        args.threads,
        grasps.len() as f64 / seconds,
        setup
    );
    println!(
        "validate: {:.0} MuJoCo steps/s over all workers, {:.1} µs per step per core; {} gated without simulation; successes per ρ {:?}",
        steps / seconds,
        seconds * args.threads.max(1) as f64 / steps.max(1.0) * 1e6,
        gated,
        ok
    );

    // The same grasps with `--fail-fast`: a grasp's tests stop at its first failure.
    // The batch validated again under a changed config: its outcomes and wall time.
    let again = |change: &dyn Fn(&mut ValidationConfig)| -> anyhow::Result<(Vec<_>, f64)> {
        let mut changed = config.clone();
        change(&mut changed);
        let validator = Validator::new(&object.name, &object.convex()?.pieces, &sides, &densities, &changed)?;
        let t0 = Instant::now();
        let outcomes = validate_batch(&validator, &grasps, args.threads, None)?;
        Ok((outcomes, t0.elapsed().as_secs_f64()))
    };
    let (fast, fast_seconds) = again(&|c| c.criteria.stop_at_first_failure = true)?;
    let same_success = outcomes.iter().zip(&fast).all(|(a, b)| a.densities.iter().zip(&b.densities).all(|(x, y)| x.success == y.success));
    let other_pattern = outcomes
        .iter()
        .zip(&fast)
        .flat_map(|(a, b)| a.densities.iter().zip(&b.densities))
        .filter(|(x, y)| x.failure.as_ref().map(|f| f.name()) != y.failure.as_ref().map(|f| f.name()))
        .count();
    println!(
        "validate: with --fail-fast {:.2} grasps/s ({:.2}× the full tests); successes {}, failure patterns differing in {} grasp × density",
        grasps.len() as f64 / fast_seconds,
        seconds / fast_seconds,
        if same_success { "identical" } else { "DIFFERENT: report this" },
        other_pattern
    );

    // The validator against MuJoCo alone, on one thread, back to back on the same grasps:
    // its wall time per simulated step over that of bare mj_step calls replaying the same
    // stages and the same number of steps per test from the same states.
    let sample: Vec<usize> = (0..grasps.len()).filter(|&i| !outcomes[i].gated).take(4).collect();
    let mut ws = validator.workspace();
    let t0 = Instant::now();
    let mut check = Vec::with_capacity(sample.len());
    for &i in &sample {
        check.push(validator.validate(&grasps[i], &mut ws)?);
    }
    let validator_seconds = t0.elapsed().as_secs_f64();
    let (mut bare_steps, mut bare_seconds, mut same, mut contacts) = (0usize, 0.0, true, 0usize);
    for (&i, outcome) in sample.iter().zip(&check) {
        let r = validator.replay_bare(&grasps[i], outcome, &mut ws)?;
        bare_steps += r.steps;
        bare_seconds += r.seconds;
        same &= r.same;
        contacts += r.contacts;
    }
    if bare_steps > 0 {
        let per_step = validator_seconds / bare_steps as f64;
        let bare = bare_seconds / bare_steps as f64;
        println!(
            "validate: {:.2}× a bare mj_step ({} grasps on one thread, {} steps: {:.1} µs per step in the validator, {:.1} µs in mj_step alone; the bare replay ends every test {})",
            per_step / bare,
            sample.len(),
            bare_steps,
            per_step * 1e6,
            bare * 1e6,
            if same { "where the validator did" } else { "ELSEWHERE: report this" }
        );
        // The ceiling at MuJoCo's own cost: the protocol's steps a grasp, each at a bare
        // mj_step's time, on every thread (an upper bound: two threads on a shared machine
        // step slower than one alone).
        let simulated = outcomes.iter().filter(|g| !g.gated).count().max(1) as f64;
        let hold_steps = (config.stages.hold_seconds / dt).round();
        let full = densities.len() as f64 * (stage_steps + validator.tests().len() as f64 * hold_steps);
        let threads = args.threads.max(1) as f64;
        println!(
            "validate: {:.0} steps a simulated grasp here ({:.0} when every test holds to its end); at a bare mj_step's cost {} threads could validate at most {:.2} grasps/s here ({:.2} with every hold full)",
            steps / simulated,
            full,
            args.threads.max(1),
            threads / (steps / simulated * bare),
            threads / (full * bare)
        );
        // Where MuJoCo's step goes, from its own timers (installed for this replay only).
        unsafe extern "C" fn now_ms() -> f64 {
            static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
            START.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e3
        }
        let before = ws.mujoco_timers();
        // SAFETY: set while no other thread steps MuJoCo (the batches above have joined),
        // and reset right after.
        unsafe { mujoco_rs::mujoco_c::mjcb_time = Some(now_ms) };
        for (&i, outcome) in sample.iter().zip(&check) {
            validator.replay_bare(&grasps[i], outcome, &mut ws)?;
        }
        unsafe { mujoco_rs::mujoco_c::mjcb_time = None };
        let after = ws.mujoco_timers();
        let t: Vec<f64> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
        use mujoco_rs::mujoco_c::mjtTimer as T;
        let share = |k: T| 100.0 * t[k as usize] / t[T::mjTIMER_STEP as usize].max(1e-12);
        println!(
            "validate: inside mj_step ({:.1} contacts a step on average): collision {:.0} % (broad phase {:.0} %, narrow phase {:.0} %), making the constraints {:.0} %, the constraint solver {:.0} %, kinematics and inertia {:.0} %",
            contacts as f64 / bare_steps as f64,
            share(T::mjTIMER_POS_COLLISION),
            share(T::mjTIMER_COL_BROAD),
            share(T::mjTIMER_COL_NARROW),
            share(T::mjTIMER_POS_MAKE) + share(T::mjTIMER_POS_PROJECT),
            share(T::mjTIMER_CONSTRAINT),
            share(T::mjTIMER_POS_KINEMATICS) + share(T::mjTIMER_POS_INERTIA)
        );
    }

    // The metric's cost: the same batch without it, then its own time, read from one
    // worker's timers over the stages (the holds come after it and do not change it).
    let (outcomes_off, seconds_off) = again(&|c| c.convex_fc.enabled = false)?;
    let same = outcomes.iter().zip(&outcomes_off).all(|(a, b)| {
        a.densities.iter().zip(&b.densities).all(|(x, y)| x.success == y.success && x.tests == y.tests)
    });
    let mut stages_only = config.clone();
    stages_only.stages.hold_seconds = dt;
    let timer = Validator::new(&object.name, &object.convex()?.pieces, &sides, &densities, &stages_only)?;
    let mut ws = timer.workspace();
    for g in &grasps {
        timer.validate(g, &mut ws)?;
    }
    let (solves, solve_seconds) = ws.convex_fc_timing();
    let used: Vec<usize> = outcomes.iter().flat_map(|g| &g.densities).filter_map(|d| d.convex_fc.as_ref()).filter(|f| f.value.is_some()).map(|f| f.used).collect();
    let core_seconds = seconds * args.threads.max(1) as f64;
    println!(
        "validate: convex force-closure metric {:.0} µs per grasp × density ({} solves, {:.1} contacts on average, at most {}), {:.2} ms per grasp = {:.2} % of the validation's core time; without it {:.2} grasps/s (outcomes {})",
        solve_seconds / solves.max(1) as f64 * 1e6,
        solves,
        used.iter().sum::<usize>() as f64 / used.len().max(1) as f64,
        used.iter().max().copied().unwrap_or(0),
        solve_seconds / grasps.len() as f64 * 1e3,
        100.0 * solve_seconds / core_seconds,
        grasps.len() as f64 / seconds_off,
        if same { "identical" } else { "DIFFER: report this" }
    );
    Ok(())
}

/// One line with each energy stage's share of the profiled time.
fn print_shares(label: &str, p: &dualgrasp::energy::EnergyProfile) {
    let total = p.kinematics + p.contacts + p.pen + p.spen + p.bimpen + p.joints;
    let share = |x: f64| 100.0 * x / total;
    println!(
        "{label}: kinematics {:.0}%, contact terms (E_dis, E_fc, E_vew, E_sep, E_div, gravity) {:.0}%, E_pen {:.0}%, E_spen {:.0}%, E_bimpen {:.0}%, E_joint {:.0}%",
        share(p.kinematics),
        share(p.contacts),
        share(p.pen),
        share(p.spen),
        share(p.bimpen),
        share(p.joints)
    );
}
