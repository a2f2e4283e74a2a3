//! The readers of stored files (a run's `run.json`, `grasps.json`, validation files, and
//! the diffusion training set read from them), fed a truncated and a garbled file: each
//! returns a named error about that file, none panics. And the rules of a valid run spec.
use std::path::{Path, PathBuf};

use dualgrasp::diffusion::model::BasisSpec;
use dualgrasp::diffusion::{build_training_set, DataOptions};
use dualgrasp::energy::Variant;
use dualgrasp::experiment::{self, RunOptions};
use dualgrasp::files::StoredFileError;
use dualgrasp::progress::Silent;
use dualgrasp::run::record::OptimizeResult;
use dualgrasp::run::{RunDir, RunSpec, SpecError};

use crate::common::{repo_root, temp_dir};

/// A run folder under target/ with the committed embedded run's `run.json` and the
/// `baseline/box` cell's grasps and validation.
fn small_run(name: &str) -> RunDir {
    let from = repo_root().join("results/embedded");
    let root = temp_dir(name);
    std::fs::copy(from.join("run.json"), root.join("run.json")).unwrap();
    let cell = root.join("baseline/box");
    std::fs::create_dir_all(&cell).unwrap();
    for f in ["grasps.json", "validation.json"] {
        std::fs::copy(from.join("baseline/box").join(f), cell.join(f)).unwrap();
    }
    RunDir::new(root)
}

/// The first half of the file: a write cut off.
fn truncate(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    std::fs::write(path, &bytes[..bytes.len() / 2]).unwrap();
}

/// Rewrites the JSON file at `path` through `edit`.
fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string(&v).unwrap()).unwrap();
}

fn assert_truncated(err: &StoredFileError, path: &Path) {
    assert!(
        matches!(err, StoredFileError::Truncated { .. }),
        "{err}: not Truncated"
    );
    assert_eq!(err.path(), path);
    assert!(
        err.to_string().contains(&path.display().to_string()),
        "{err}"
    );
}

fn assert_garbled(err: &StoredFileError, path: &Path, detail: &str) {
    assert!(
        matches!(err, StoredFileError::Garbled { .. }),
        "{err}: not Garbled"
    );
    assert_eq!(err.path(), path);
    let text = err.to_string();
    assert!(text.contains(&path.display().to_string()), "{text}");
    assert!(text.contains(detail), "{text} does not say `{detail}`");
}

#[test]
fn a_truncated_or_garbled_grasps_file_is_a_named_error() {
    let dir = small_run("stored-grasps");
    let path = dir.grasps_path("baseline", "box");
    assert!(OptimizeResult::read(&path).is_ok());
    truncate(&path);
    assert_truncated(&OptimizeResult::read(&path).unwrap_err(), &path);
    std::fs::write(&path, b"grasps, but not JSON").unwrap();
    assert_garbled(
        &OptimizeResult::read(&path).unwrap_err(),
        &path,
        "grasps file",
    );
    // Whole JSON, but a pose of 12 numbers: refused on reading, not panicking later.
    let dir = small_run("stored-grasps");
    edit_json(&path, |v| {
        v["grasps"][3]["left"] = serde_json::json!(vec![0.0; 12]);
    });
    assert_garbled(&OptimizeResult::read(&path).unwrap_err(), &path, "grasp 3");
    let spec = dir.read_spec().unwrap();
    assert_garbled(
        &dir.read_cell(&spec, "baseline", "box").unwrap_err(),
        &path,
        "grasp 3",
    );
}

#[test]
fn a_truncated_or_garbled_validation_file_is_a_named_error() {
    let dir = small_run("stored-validation");
    let spec = dir.read_spec().unwrap();
    let path = dir.validation_path("baseline", "box");
    assert!(dir
        .read_validation(&spec, "baseline", "box", 0)
        .unwrap()
        .is_some());
    truncate(&path);
    let err = dir
        .read_validation(&spec, "baseline", "box", 0)
        .unwrap_err();
    assert_truncated(&err, &path);
    assert_truncated(&dir.read_cell(&spec, "baseline", "box").unwrap_err(), &path);
    std::fs::write(&path, b"{\"object\": \"box\", \"grasps\": 7}").unwrap();
    let err = dir
        .read_validation(&spec, "baseline", "box", 0)
        .unwrap_err();
    assert_garbled(&err, &path, "validation file");
    // Whole JSON, but one grasp lacks a density: the tables index by density.
    let dir = small_run("stored-validation");
    edit_json(&path, |v| {
        v["grasps"][2]["densities"].as_array_mut().unwrap().pop();
    });
    let err = dir
        .read_validation(&spec, "baseline", "box", 0)
        .unwrap_err();
    assert_garbled(&err, &path, "grasp 2 has results at 2 densities, not 3");
    // And the run's tables say so instead of panicking.
    let err = dualgrasp::tables::read_run(&dir).err().unwrap();
    assert!(
        format!("{err:#}").contains(&path.display().to_string()),
        "{err:#}"
    );
}

#[test]
fn a_truncated_or_garbled_run_spec_is_a_named_error() {
    let dir = small_run("stored-spec");
    let path = dir.spec_path();
    assert!(dir.read_spec().is_ok());
    truncate(&path);
    assert_truncated(&dir.read_spec().unwrap_err(), &path);
    std::fs::write(&path, b"[1, 2, 3]").unwrap();
    assert_garbled(&dir.read_spec().unwrap_err(), &path, "run spec");
    let err = dualgrasp::tables::read_run(&dir).err().unwrap();
    assert!(err.downcast_ref::<StoredFileError>().is_some(), "{err:#}");
}

fn training_options(run: PathBuf) -> DataOptions {
    DataOptions {
        runs: vec![run],
        variants: vec![Variant::Baseline],
        protocol: "gravity6".into(),
        rho: 500.0,
        rotations: 1,
        held_out_fraction: 0.0,
        basis: BasisSpec {
            seed: 0,
            points: 16,
            radius: 0.2,
        },
        cache_dir: None,
    }
}

/// The training set's reader (`pipeline train`) on a run whose files are damaged.
#[test]
fn training_data_from_a_truncated_or_garbled_file_is_a_named_error() {
    let stored = |err: anyhow::Error| -> StoredFileError {
        match err.downcast::<StoredFileError>() {
            Ok(e) => e,
            Err(other) => panic!("{other:#}: not a StoredFileError"),
        }
    };
    let dir = small_run("stored-training");
    let validation = dir.validation_path("baseline", "box");
    truncate(&validation);
    let options = training_options(dir.root.clone());
    let err = stored(build_training_set(&options, &Silent).err().unwrap());
    assert_truncated(&err, &validation);
    let dir = small_run("stored-training");
    let grasps = dir.grasps_path("baseline", "box");
    edit_json(&grasps, |v| {
        v["grasps"][0]["right"] = serde_json::json!([1.0, 2.0]);
    });
    let err = stored(build_training_set(&options, &Silent).err().unwrap());
    assert_garbled(&err, &grasps, "grasp 0");
    std::fs::write(&grasps, b"\xff\xfe not text").unwrap();
    let err = stored(build_training_set(&options, &Silent).err().unwrap());
    assert_garbled(&err, &grasps, "grasps file");
}

#[test]
fn a_run_spec_breaking_a_rule_is_refused_with_a_typed_error_naming_no_flag() {
    let spec = small_run("stored-check").read_spec().unwrap();
    assert_eq!(spec.check(), Ok(()));
    let broken = |edit: fn(&mut RunSpec)| {
        let mut s = spec.clone();
        edit(&mut s);
        s.check().unwrap_err()
    };
    assert_eq!(broken(|s| s.densities[1] = 0.0), SpecError::Density(0.0));
    assert_eq!(broken(|s| s.densities[0] = -5.0), SpecError::Density(-5.0));
    assert_eq!(broken(|s| s.observe = vec![1, 4]), SpecError::Views(4));
    assert_eq!(broken(|s| s.variants.clear()), SpecError::NoVariants);
    assert!(matches!(
        broken(|s| {
            s.energy.pop();
        }),
        SpecError::EnergyCount { .. }
    ));
    let twice = broken(|s| s.more_validations = vec![s.validation.clone()]);
    assert_eq!(twice, SpecError::ProtocolTwice(spec.validation.protocol));
    for e in [SpecError::Density(0.0), SpecError::Views(4), twice] {
        assert!(!e.to_string().contains("--"), "{e} names a flag");
    }
    // The library refuses to run it, before writing anything.
    let root = temp_dir("stored-check-run");
    let dir = RunDir::new(root.join("run"));
    let mut bad = spec.clone();
    bad.densities = vec![0.0];
    let err = experiment::run(&dir, &bad, &RunOptions::default(), &Silent).unwrap_err();
    assert_eq!(
        err.downcast_ref::<SpecError>(),
        Some(&SpecError::Density(0.0))
    );
    assert!(!dir.spec_path().exists());
}
