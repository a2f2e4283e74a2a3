//! Designs the pregrasp and squeeze of stored grasps anew, as `pipeline run --squeeze
//! DESIGN` and `pipeline optimize --squeeze DESIGN` design them: every `grasps.json` under
//! the given folders (a run folder, a variant's or one object's) that carries closings gets
//! them rewritten in place, with the design recorded in its settings; the poses, contacts,
//! energies and histories stay byte for byte. Files without closings are left alone. A
//! run's `run.json` must then record the design too (`"squeeze": "balanced"` in
//! `optimize`), and the protocols that close on the designed poses (`force6`) be validated
//! again: delete their outcome files and `pipeline run … --squeeze DESIGN --resume`.
//!
//!     cargo run --release --example redesign_closing -- balanced results/ycb_dexycb
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use dualgrasp::hand::{Bimanual, HandModel, Side};
use dualgrasp::object::{ObjectInput, ObjectModel, ObjectOptions};
use dualgrasp::optimize::{with_closing, PlanningObject, SqueezeDesign};
use dualgrasp::run::record::OptimizeResult;
use dualgrasp::run::record::GRASPS_FILE;

fn grasps_files(dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    entries.sort();
    for e in entries {
        if e.is_dir() {
            grasps_files(&e, out)?;
        } else if e.file_name().is_some_and(|n| n == GRASPS_FILE) {
            out.push(e);
        }
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let hands = (HandModel::load(Side::Left)?, HandModel::load(Side::Right)?);
    let mut args = std::env::args().skip(1);
    let design = match args.next().as_deref() {
        Some("bodex") => SqueezeDesign::Bodex,
        Some("balanced") => SqueezeDesign::Balanced,
        other => anyhow::bail!("usage: redesign_closing bodex|balanced FOLDER…, got {other:?}"),
    };
    let mut files = Vec::new();
    for dir in args {
        grasps_files(Path::new(&dir), &mut files)?;
    }
    let (mut rewritten, mut skipped) = (0, 0);
    for file in files {
        let mut result = OptimizeResult::read(&file)?;
        if result.grasps.iter().all(|g| g.closing.is_none()) {
            skipped += 1;
            continue;
        }
        let source = result
            .source
            .clone()
            .with_context(|| format!("{}: no object source recorded", file.display()))?;
        let options = ObjectOptions {
            units: source.units,
            cache_dir: Some(".cache/dualgrasp".into()),
            ..ObjectOptions::default()
        };
        let object = ObjectModel::load(
            ObjectInput::parse(&source.input),
            &result.object,
            source.scaling,
            &options,
        )
        .with_context(|| format!("{}: cannot load its object", file.display()))?;
        result.settings.squeeze = design;
        let config = result.variant.map(|v| v.config()).unwrap_or_default();
        let planning = PlanningObject::from_model(&object, &config)?;
        let dir = file
            .parent()
            .expect("a grasps file has a folder")
            .to_path_buf();
        with_closing(result, &planning, Bimanual::new(&hands.0, &hands.1)).write(&dir)?;
        rewritten += 1;
        eprintln!("{}", file.display());
    }
    eprintln!("redesign_closing: {rewritten} grasps files rewritten, {skipped} without closings left alone");
    Ok(())
}
