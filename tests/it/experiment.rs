//! An experiment run through the library alone (`dualgrasp::experiment::run`), without the
//! CLI: its tables, and the resume, retry and shard rules on its folder.
use std::path::Path;

use dualgrasp::energy::Variant;
use dualgrasp::experiment::{self, RunOptions, RunOutcome};
use dualgrasp::object::{Scaling, Units};
use dualgrasp::optimize::OptimizeSettings;
use dualgrasp::progress::{Progress, Stage, Update};
use dualgrasp::run::{RunDir, RunObject, RunSpec};
use dualgrasp::shard::Shard;
use dualgrasp::validate::{Protocol, ValidationConfig};

/// Two embedded objects, two variants, 2 grasps × 60 iterations, validated at one density
/// under `gravity6` with the hand–hand gates off (so that grasps this short are simulated).
fn small_spec() -> RunSpec {
    let mut validation = ValidationConfig::for_protocol(Protocol::Gravity6);
    validation.penetration.inter_hand_gate = None;
    validation.penetration.self_gate = None;
    let variants = vec![Variant::Baseline, Variant::Right];
    RunSpec {
        program: "dualgrasp test".into(),
        objects_arg: "box,ball".into(),
        objects: ["box", "ball"]
            .iter()
            .map(|n| RunObject {
                name: n.to_string(),
                input: format!("embedded:{n}"),
            })
            .collect(),
        scaling: Scaling::Metric,
        units: Units::Metres,
        energy: variants.iter().map(|v| v.config()).collect(),
        variants,
        optimize: OptimizeSettings {
            iters: 60,
            batch: 2,
            seed: 3,
            threads: 0,
            record_every: 30,
            ..OptimizeSettings::default()
        },
        validate: true,
        densities: vec![500.0],
        validation,
        more_validations: Vec::new(),
        observe: Vec::new(),
        partial: Default::default(),
        diffusion: None,
    }
}

/// Counts the cells the run loop reports as it goes, and the stages it reports at all.
#[derive(Default)]
struct Recorder {
    outer: std::sync::Mutex<Vec<(u64, u64)>>,
    inner: std::sync::Mutex<std::collections::BTreeSet<&'static str>>,
}

impl Progress for Recorder {
    fn update(&self, u: &Update<'_>) {
        if u.stage == Stage::Run {
            self.outer.lock().unwrap().push((u.done, u.total));
        } else {
            self.inner.lock().unwrap().insert(u.stage.name());
        }
    }
}

fn tables(dir: &Path) -> String {
    ["summary.md", "summary.csv", "summary.json"]
        .iter()
        .map(|f| std::fs::read_to_string(dir.join(f)).unwrap())
        .collect()
}

fn complete(outcome: RunOutcome) -> dualgrasp::tables::Summary {
    match outcome {
        RunOutcome::Complete(s) => *s,
        other => panic!("expected a complete run, got {other:?}"),
    }
}

#[test]
fn an_experiment_runs_through_the_library_and_resumes_retries_and_shards_by_its_rules() {
    let root = crate::common::temp_dir("experiment_library");
    let spec = small_spec();
    let dir = RunDir::new(root.join("one"));
    let progress = Recorder::default();
    let summary =
        complete(experiment::run(&dir, &spec, &RunOptions::default(), &progress).unwrap());
    assert_eq!(summary.variants.len(), 2);
    for v in &summary.variants {
        assert_eq!(v.success[0].total, 4, "{}: 2 objects × 2 grasps", v.variant);
    }
    assert!(summary.failed.is_empty() && summary.pending.is_empty());
    // Progress: the outer stage ends at every cell done; both inner stages were reported.
    assert_eq!(progress.outer.lock().unwrap().last(), Some(&(4, 4)));
    assert_eq!(
        *progress.inner.lock().unwrap(),
        ["optimize", "validate"].into_iter().collect()
    );
    let first = tables(&dir.root);

    // A second run into the same folder is refused without `resume`, and a resume with
    // another spec names the field that differs.
    let again =
        experiment::run(&dir, &spec, &RunOptions::default(), &Recorder::default()).unwrap_err();
    assert!(
        format!("{again:#}").contains("already holds a run"),
        "{again:#}"
    );
    let other = RunSpec {
        densities: vec![400.0],
        ..spec.clone()
    };
    let err = experiment::run(
        &dir,
        &other,
        &RunOptions {
            resume: true,
            ..Default::default()
        },
        &Recorder::default(),
    )
    .unwrap_err();
    assert!(
        format!("{err:#}").contains("`densities[0]` differs"),
        "{err:#}"
    );

    // Resume: a finished run does no work and ends with the same tables; a cell whose
    // validation is gone is validated again from its stored grasps (not re-optimised); a
    // failed cell is retried.
    let grasps = dir.grasps_path("baseline", "box");
    let grasps_before = std::fs::read(&grasps).unwrap();
    std::fs::remove_file(dir.validation_path("baseline", "box")).unwrap();
    let ball = dir.cell("right", "ball");
    std::fs::remove_dir_all(&ball).unwrap();
    dualgrasp::files::record_failure(&ball, "a failure recorded by an earlier run").unwrap();
    let quiet = Recorder::default();
    let resumed = complete(
        experiment::run(
            &dir,
            &spec,
            &RunOptions {
                resume: true,
                ..Default::default()
            },
            &quiet,
        )
        .unwrap(),
    );
    assert!(
        resumed.failed.is_empty(),
        "the failed cell was retried: {:?}",
        resumed.failed
    );
    assert!(!ball.join(dualgrasp::files::ERROR_FILE).exists());
    assert_eq!(
        std::fs::read(&grasps).unwrap(),
        grasps_before,
        "the stored grasps were validated, not optimised again"
    );
    assert_eq!(
        tables(&dir.root),
        first,
        "resumed tables equal the uninterrupted run's"
    );

    // Shards: two shares of the same spec in one folder, one after the other; the first
    // leaves the tables to the second, whose tables equal the single process's.
    let shared = RunDir::new(root.join("shared"));
    let one = experiment::run(
        &shared,
        &spec,
        &RunOptions {
            shard: Some(Shard { index: 1, count: 2 }),
            ..Default::default()
        },
        &Recorder::default(),
    )
    .unwrap();
    match one {
        RunOutcome::ShardDone {
            cells,
            failed,
            left,
            ..
        } => {
            assert_eq!(
                (failed, cells + left),
                (0, 4),
                "its cells and the other shard's make the run"
            );
            assert!(cells > 0 && left > 0);
        }
        other => panic!("the first shard should leave cells to the second: {other:?}"),
    }
    complete(
        experiment::run(
            &shared,
            &spec,
            &RunOptions {
                shard: Some(Shard { index: 2, count: 2 }),
                ..Default::default()
            },
            &Recorder::default(),
        )
        .unwrap(),
    );
    assert_eq!(tables(&shared.root), first);
}
