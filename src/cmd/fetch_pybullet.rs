//! `pipeline fetch-pybullet DIR`.
use std::path::PathBuf;
use std::process::ExitCode;

use dualgrasp::pybullet_objects::{fetch, PYBULLET_OBJECTS, PYBULLET_PACKAGE};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder to install the objects into (created if needed), e.g. `.cache/pybullet/`;
    /// `pipeline run --objects DIR` then reads all of them, `DIR/042` one.
    pub dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let n = fetch(&args.dir)?;
    if n == 0 {
        println!(
            "fetch-pybullet: the {PYBULLET_OBJECTS} objects are already in {}",
            args.dir.display()
        );
    } else {
        println!(
            "fetch-pybullet: installed the {n} procedural objects of {PYBULLET_PACKAGE} into {} (NNN/NNN.urdf, NNN.obj)",
            args.dir.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
