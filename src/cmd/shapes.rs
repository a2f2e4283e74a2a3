//! `pipeline shapes --count N --out DIR [--seed S] [--ycb DIR]`: the training objects of
//! the diffusion sampler, as a folder `pipeline run --objects` reads.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use dualgrasp::{object, ycb};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder to write the shapes into (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Shapes of the procedural family to write (`shape_<i>_<kind>.obj`, the kinds in turn:
    /// box, cylinder, capsule, ellipsoid, superquadric, hull, ring, cup).
    #[arg(long, default_value_t = 96)]
    pub count: usize,
    /// Seed of the shapes' proportions.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A YCB install (`pipeline fetch-ycb DIR`): its objects outside the 21 of DexYCB (the
    /// test set, never trained on) are linked into --out beside the shapes.
    #[arg(long)]
    pub ycb: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    for i in 0..args.count {
        let (name, mesh) = object::procedural_shape(args.seed, i);
        dualgrasp::export::write_obj(&args.out.join(format!("{name}.obj")), &mesh)?;
    }
    let mut linked = 0;
    if let Some(dir) = &args.ycb {
        let dir = dir.canonicalize().with_context(|| {
            format!(
                "--ycb {}: no such folder. Fix: run `pipeline fetch-ycb {}` first",
                dir.display(),
                dir.display()
            )
        })?;
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("cannot read {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "stl"))
            .collect();
        files.sort();
        for file in files {
            let stem = file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            if ycb::DEXYCB_OBJECTS.contains(&stem.as_str()) {
                continue;
            }
            let to = args.out.join(format!("{stem}.stl"));
            if !to.exists() {
                std::os::unix::fs::symlink(&file, &to)
                    .or_else(|_| std::fs::copy(&file, &to).map(|_| ()))
                    .with_context(|| {
                        format!("cannot link {} to {}", file.display(), to.display())
                    })?;
            }
            linked += 1;
        }
        if linked == 0 {
            anyhow::bail!("--ycb {}: no YCB mesh outside DexYCB there. Fix: run `pipeline fetch-ycb {}` (all 78 objects)", dir.display(), dir.display());
        }
    }
    println!(
        "shapes: wrote {} procedural shapes{} into {}",
        args.count,
        if linked > 0 {
            format!(" and linked {linked} YCB objects outside DexYCB")
        } else {
            String::new()
        },
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
