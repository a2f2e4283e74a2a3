//! `pipeline train --data RUN_DIR[,…] --out DIR`: the diffusion model from a run's verified
//! grasps.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use dualgrasp::diffusion::{
    self, features,
    model::{BasisSpec, Keep, TrainSettings},
    net::Architecture,
    DataOptions,
};
use dualgrasp::energy::Variant;

use dualgrasp::progress::Progress as _;

use super::progress::Terminal;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run folders (`pipeline run --validate`) whose verified grasps are the data,
    /// comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub data: Vec<PathBuf>,
    /// The model folder to write (`denoiser.safetensors`, `manifest.json`).
    #[arg(long, default_value = diffusion::DEFAULT_MODEL)]
    pub out: PathBuf,
    /// A grasp is data when it passed this protocol …
    #[arg(long, default_value = "bimangrasp")]
    pub protocol: String,
    /// … at this density (kg/m³), and no penetration gate.
    #[arg(long, default_value_t = 2500.0)]
    pub rho: f64,
    /// Variants whose grasps are read, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "baseline")]
    pub variants: Vec<Variant>,
    /// Gradient steps.
    #[arg(long, default_value_t = 5000)]
    pub steps: u64,
    /// Samples a step.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Peak learning rate (AdamW; linear warm-up over the first 5 % of the steps, then a
    /// cosine to 1 % of it).
    #[arg(long, default_value_t = 1e-3)]
    pub learning_rate: f64,
    /// Seed of the initial weights and of every draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Rotated copies of each object the training draws from (the identity first).
    #[arg(long, default_value_t = 8)]
    pub rotations: usize,
    /// Fraction of the objects held back for the validation loss (by a hash of the name).
    #[arg(long, default_value_t = 0.1)]
    pub held_out: f64,
    /// Width of the residual blocks (the shipped model: 512).
    #[arg(long, default_value_t = 512)]
    pub hidden: usize,
    /// Residual blocks (the shipped model: 3).
    #[arg(long, default_value_t = 3)]
    pub blocks: usize,
    /// Which weights the model keeps: `last`, the final ones (the shipped model); `best`,
    /// those of the evaluation (every 40th of the steps) with the lowest held-out loss.
    #[arg(long, value_enum, default_value = "last")]
    pub keep: Keep,
    /// Continue the training checkpointed in --out.
    #[arg(long)]
    pub resume: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Where the objects' signed distance grids are cached.
    #[arg(long, default_value = ".cache/dualgrasp")]
    pub cache_dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if args.steps == 0 || args.batch == 0 {
        anyhow::bail!("--steps and --batch must be at least 1");
    }
    if !(args.held_out >= 0.0 && args.held_out < 1.0) {
        anyhow::bail!("--held-out is a fraction in [0, 1), got {}", args.held_out);
    }
    if args.rotations == 0 {
        anyhow::bail!("--rotations must be at least 1 (the identity)");
    }
    let started = Instant::now();
    let basis = BasisSpec {
        seed: 0,
        points: features::BASIS_POINTS,
        radius: features::BASIS_RADIUS,
    };
    let options = DataOptions {
        runs: args.data.clone(),
        variants: args.variants.clone(),
        protocol: args.protocol.clone(),
        rho: args.rho,
        rotations: args.rotations,
        held_out_fraction: args.held_out,
        basis: basis.clone(),
        cache_dir: Some(args.cache_dir.clone()),
    };
    let terminal = Terminal::new(args.quiet, "steps");
    let set = diffusion::build_training_set(&options, &terminal)?;
    let held = set.objects.iter().filter(|o| o.info.held_out).count();
    let held_grasps: usize = set
        .objects
        .iter()
        .filter(|o| o.info.held_out)
        .map(|o| o.grasps.len())
        .sum();
    terminal.println(&format!(
        "train: {} verified grasps (of {} in the runs) of {} objects; {} objects ({} grasps) held out; {} left out: {}",
        set.spec.grasps,
        set.spec.candidates,
        set.objects.len(),
        held,
        held_grasps,
        set.skipped.len(),
        if set.skipped.is_empty() { "none".to_string() } else { set.skipped.iter().take(5).cloned().collect::<Vec<_>>().join("; ") + if set.skipped.len() > 5 { "; …" } else { "" } }
    ));
    let arch = Architecture {
        hidden: args.hidden,
        blocks: args.blocks,
        ..Architecture::standard(diffusion::GRASP_DIM, basis.points)
    };
    let settings = TrainSettings {
        seed: args.seed,
        steps: args.steps,
        batch: args.batch,
        learning_rate: args.learning_rate,
        warmup_steps: (args.steps / 20).max(1),
        eval_every: (args.steps / 40).max(1),
        checkpoint_every: (args.steps / 10).max(1),
        keep: args.keep,
    };
    terminal.println(&format!(
        "train: {} parameters, {} steps of {} samples",
        arch.parameters(),
        settings.steps,
        settings.batch
    ));
    let t0 = Instant::now();
    let manifest = diffusion::train(
        &set,
        arch,
        basis,
        &settings,
        &args.out,
        args.resume,
        &terminal,
    )?;
    terminal.finish();
    let seconds = t0.elapsed().as_secs_f64();
    let last = manifest.losses.last();
    println!(
        "train: wrote {} in {:.1} s ({:.0} samples/s; {:.1} s in all{}); loss {:.4}, held-out {}",
        args.out.display(),
        seconds,
        (settings.steps as f64 * settings.batch as f64) / seconds.max(1e-9),
        started.elapsed().as_secs_f64(),
        super::common::peak_memory_mib()
            .map(|m| format!(", peak memory {m:.0} MiB"))
            .unwrap_or_default(),
        last.map(|l| l.train).unwrap_or(f64::NAN),
        last.and_then(|l| l.validation)
            .map(|v| format!("{v:.4}"))
            .unwrap_or_else(|| "none".into())
    );
    Ok(ExitCode::SUCCESS)
}
