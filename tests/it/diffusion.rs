//! The diffusion sampler: training on a tiny set (the loss falls; the same seed gives the
//! same weights file; a resumed training equals an uninterrupted one), deterministic
//! sampling, the errors of a missing or mismatched model, and a run of the `diffusion`
//! variant that marks the objects the model was trained on.
use std::path::Path;

use dualgrasp::diffusion::data::{rotations, SetObject};
use dualgrasp::diffusion::features::{basis_points, encode};
use dualgrasp::diffusion::model::{
    BasisSpec, DataSpec, Keep, TrainSettings, TrainedObject, MANIFEST_FILE, WEIGHTS_FILE,
};
use dualgrasp::diffusion::net::Architecture;
use dualgrasp::diffusion::{
    mesh_sha256, train, train_until, DiffusionError, DiffusionModel, DiffusionSettings,
    TrainingSet, GRASP_DIM,
};
use dualgrasp::energy::Variant;
use dualgrasp::experiment::{self, RunOptions};
use dualgrasp::hand::{Bimanual, HandModel, HandPose, Side};
use dualgrasp::object::{
    ObjectField, ObjectInput, ObjectModel, ObjectOptions, Scaling, SphereField,
};
use dualgrasp::optimize::OptimizeSettings;
use dualgrasp::progress::Silent;
use dualgrasp::run::{RunDir, RunObject, RunSpec};
use nalgebra::{Matrix3, Vector3};

const BASIS: BasisSpec = BasisSpec {
    seed: 0,
    points: 64,
    radius: 0.22,
};

fn tiny_arch() -> Architecture {
    Architecture {
        grasp_dim: GRASP_DIM,
        feature_dim: BASIS.points,
        time_dim: 16,
        cond_dim: 32,
        hidden: 64,
        blocks: 1,
    }
}

fn settings(steps: u64, seed: u64) -> TrainSettings {
    TrainSettings {
        seed,
        steps,
        batch: 64,
        learning_rate: 3e-3,
        warmup_steps: 10,
        eval_every: 50,
        checkpoint_every: 100,
        keep: Keep::Last,
    }
}

/// Two hands on either side of the object along x, palms facing it, fingers a little bent.
fn grasp_around(half_width: f64, bend: f64) -> [f64; GRASP_DIM] {
    let mut g = [0.0; GRASP_DIM];
    // Palm y along ±x so that −y faces the object, fingers (z) up, x = y × z.
    let face = |s: f64| {
        Matrix3::from_columns(&[
            Vector3::new(0.0, -s, 0.0),
            Vector3::new(s, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
        ])
    };
    HandPose::from_rotation(
        Vector3::new(-half_width - 0.08, 0.0, 0.0),
        &face(-1.0),
        [bend; 22],
    )
    .write_to(&mut g[..31]);
    HandPose::from_rotation(
        Vector3::new(half_width + 0.08, 0.0, 0.0),
        &face(1.0),
        [bend; 22],
    )
    .write_to(&mut g[31..]);
    g
}

/// Spheres of three sizes, eight grasps each; the last one held out. `ball_hash`, when
/// given, is the first object's mesh hash (so a run on that mesh counts as seen).
fn tiny_set(ball_hash: Option<String>) -> TrainingSet {
    let basis = basis_points(BASIS.seed, BASIS.points, BASIS.radius);
    let objects = [0.05, 0.08, 0.11]
        .iter()
        .enumerate()
        .map(|(i, &r)| {
            let name = format!("sphere{i}");
            let field = SphereField {
                centre: Vector3::zeros(),
                radius: r,
            };
            let rots = rotations(&name, 4);
            let features = rots
                .iter()
                .map(|m| encode(&field as &dyn ObjectField, &basis, BASIS.radius, m))
                .collect();
            let grasps: Vec<[f64; GRASP_DIM]> = (0..8)
                .map(|k| grasp_around(r, 0.1 + 0.05 * k as f64))
                .collect();
            let hash = if i == 0 {
                ball_hash.clone().unwrap_or_else(|| format!("hash{i}"))
            } else {
                format!("hash{i}")
            };
            SetObject {
                info: TrainedObject {
                    name,
                    mesh_sha256: hash,
                    grasps: grasps.len(),
                    held_out: i == 2,
                },
                rotations: rots,
                features,
                grasps,
            }
        })
        .collect();
    TrainingSet {
        objects,
        spec: DataSpec {
            runs: vec!["synthetic".into()],
            variants: vec!["baseline".into()],
            protocol: "bimangrasp".into(),
            rho: 2500.0,
            rotations: 4,
            grasps: 24,
            candidates: 24,
        },
        skipped: Vec::new(),
    }
}

fn hands() -> (HandModel, HandModel) {
    (
        HandModel::load(Side::Left).unwrap(),
        HandModel::load(Side::Right).unwrap(),
    )
}

#[test]
fn training_on_a_tiny_set_lowers_the_loss_and_the_same_seed_gives_the_same_file() {
    let dir = tempfile_dir("diffusion_train");
    let set = tiny_set(None);
    let t0 = std::time::Instant::now();
    let manifest = train(
        &set,
        tiny_arch(),
        BASIS,
        &settings(300, 7),
        &dir.join("a"),
        false,
        &Silent,
    )
    .unwrap();
    assert!(
        t0.elapsed().as_secs_f64() < 60.0,
        "a tiny training takes seconds"
    );
    let (first, last) = (
        manifest.losses.first().unwrap(),
        manifest.losses.last().unwrap(),
    );
    assert!(
        last.train < 0.8 * first.train,
        "the loss falls: {} then {}",
        first.train,
        last.train
    );
    assert!(
        last.validation.is_some(),
        "the held-out object gives a validation loss"
    );
    assert_eq!(manifest.objects.iter().filter(|o| o.held_out).count(), 1);
    train(
        &set,
        tiny_arch(),
        BASIS,
        &settings(300, 7),
        &dir.join("b"),
        false,
        &Silent,
    )
    .unwrap();
    let bytes = |d: &str| std::fs::read(dir.join(d).join(WEIGHTS_FILE)).unwrap();
    assert_eq!(
        bytes("a"),
        bytes("b"),
        "the same seed gives the same weights file"
    );
    assert_eq!(
        std::fs::read(dir.join("a").join(MANIFEST_FILE)).unwrap(),
        std::fs::read(dir.join("b").join(MANIFEST_FILE)).unwrap()
    );
    train(
        &set,
        tiny_arch(),
        BASIS,
        &settings(300, 8),
        &dir.join("c"),
        false,
        &Silent,
    )
    .unwrap();
    assert_ne!(bytes("a"), bytes("c"), "another seed gives other weights");
}

#[test]
fn a_resumed_training_equals_an_uninterrupted_one_and_keeps_the_best_held_out_weights() {
    let dir = tempfile_dir("diffusion_resume");
    let mut set = tiny_set(None);
    // The held-out sphere's grasps unlike any training grasp (the hands above and below,
    // the fingers clenched): the closer the denoiser fits the training grasps, the worse
    // it does on these, so the held-out loss is lowest before the end.
    let held = set.objects.iter_mut().find(|o| o.info.held_out).unwrap();
    for (k, g) in held.grasps.iter_mut().enumerate() {
        for (j, v) in g.iter_mut().enumerate() {
            *v = if j % 31 < 3 {
                0.3 * (((j + k) % 3) as f64 - 1.0)
            } else {
                1.4 - 0.1 * (j % 7) as f64
            };
        }
    }
    let s = TrainSettings {
        eval_every: 10,
        learning_rate: 1e-2,
        keep: Keep::Best,
        ..settings(240, 3)
    };
    let whole = train(
        &set,
        tiny_arch(),
        BASIS,
        &s,
        &dir.join("whole"),
        false,
        &Silent,
    )
    .unwrap();
    let best = whole
        .losses
        .iter()
        .min_by(|a, b| a.validation.unwrap().total_cmp(&b.validation.unwrap()))
        .unwrap();
    // Before the stop at 130 below, so the resumed training reads the best weights back.
    assert!(
        best.step < 130,
        "the test needs a best step before the stop: {:?}",
        whole.losses
    );
    assert_eq!(
        whole.kept_step,
        Some(best.step),
        "the model keeps the weights of the lowest held-out loss"
    );
    let last = train(
        &set,
        tiny_arch(),
        BASIS,
        &TrainSettings {
            keep: Keep::Last,
            ..s.clone()
        },
        &dir.join("last"),
        false,
        &Silent,
    )
    .unwrap();
    assert_eq!(last.kept_step, None);
    assert_ne!(
        std::fs::read(dir.join("whole").join(WEIGHTS_FILE)).unwrap(),
        std::fs::read(dir.join("last").join(WEIGHTS_FILE)).unwrap(),
        "the best weights are not the last"
    );
    let stopped = train_until(
        &set,
        tiny_arch(),
        BASIS,
        &s,
        &dir.join("parts"),
        false,
        Some(130),
        &Silent,
    )
    .unwrap();
    assert!(stopped.is_none(), "stopped before the end");
    assert!(
        !dir.join("parts").join(WEIGHTS_FILE).exists(),
        "an interrupted training writes no model"
    );
    let err = train(
        &set,
        tiny_arch(),
        BASIS,
        &s,
        &dir.join("parts"),
        false,
        &Silent,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("--resume"), "{err}");
    let other = train(
        &set,
        tiny_arch(),
        BASIS,
        &TrainSettings {
            seed: 4,
            ..s.clone()
        },
        &dir.join("parts"),
        true,
        &Silent,
    )
    .unwrap_err()
    .to_string();
    assert!(other.contains("other data or settings"), "{other}");
    // A checkpoint whose tensors are not this network's is refused with the way out.
    let broken = dir.join("broken").join(".checkpoint");
    copy_dir(&dir.join("parts").join(".checkpoint"), &broken);
    let mut one = std::collections::BTreeMap::new();
    one.insert(
        "w/cond.bias".to_string(),
        dualgrasp::diffusion::net::Tensor::zeros(vec![3]),
    );
    std::fs::write(
        broken.join("checkpoint.safetensors"),
        dualgrasp::diffusion::safetensors::write(&one),
    )
    .unwrap();
    let err = train(
        &set,
        tiny_arch(),
        BASIS,
        &s,
        &dir.join("broken"),
        true,
        &Silent,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("does not hold this network's layers") && err.contains("delete"),
        "{err}"
    );
    train(
        &set,
        tiny_arch(),
        BASIS,
        &s,
        &dir.join("parts"),
        true,
        &Silent,
    )
    .unwrap();
    assert_eq!(
        std::fs::read(dir.join("whole").join(WEIGHTS_FILE)).unwrap(),
        std::fs::read(dir.join("parts").join(WEIGHTS_FILE)).unwrap()
    );
    assert!(
        !dir.join("parts").join(".checkpoint").exists(),
        "the checkpoint is removed at the end"
    );
}

#[test]
fn sampling_is_deterministic_and_a_bad_model_says_how_to_make_one() {
    let dir = tempfile_dir("diffusion_sample");
    train(
        &tiny_set(None),
        tiny_arch(),
        BASIS,
        &settings(100, 1),
        &dir.join("m"),
        false,
        &Silent,
    )
    .unwrap();
    let model = DiffusionModel::load(&dir.join("m")).unwrap();
    let (l, r) = hands();
    let h = Bimanual::new(&l, &r);
    let field = SphereField {
        centre: Vector3::zeros(),
        radius: 0.07,
    };
    let feature = model.feature(&field, &Matrix3::identity());
    let a = model.sample(&feature, "ball", 5, 4, 10, h).unwrap();
    let b = model.sample(&feature, "ball", 5, 4, 10, h).unwrap();
    assert_eq!(a, b, "the same seed gives the same grasps");
    let c = model.sample(&feature, "ball", 6, 4, 10, h).unwrap();
    assert_ne!(a, c);
    let one = model.sample(&feature, "ball", 5, 1, 10, h).unwrap();
    assert_eq!(
        one[0], a[0],
        "grasp 0 does not depend on the batch: equal, not just close"
    );
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| model.sample(&feature, "ball", 5, 4, 10, h).unwrap())
    };
    assert_eq!(on(1), a, "one thread gives the same grasps");
    assert_eq!(on(3), a, "three threads give the same grasps");
    for g in &a {
        for (q, rg) in g.right.joints.iter().zip(r.joint_ranges()) {
            assert!(*q >= rg[0] && *q <= rg[1], "joints in range");
        }
    }

    let missing = DiffusionModel::load(&dir.join("nothing"))
        .err()
        .unwrap()
        .to_string();
    assert!(
        missing.contains("no diffusion model") && missing.contains("pipeline train"),
        "{missing}"
    );
    // Another hand fingerprint: the model does not fit.
    let bad = dir.join("bad");
    copy_dir(&dir.join("m"), &bad);
    let text = std::fs::read_to_string(bad.join(MANIFEST_FILE)).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["hands_sha256"] = "0".repeat(64).into();
    std::fs::write(bad.join(MANIFEST_FILE), m.to_string()).unwrap();
    let e = DiffusionModel::load(&bad).err().unwrap();
    assert!(matches!(e, DiffusionError::Mismatch { .. }), "{e}");
    assert!(
        e.to_string().contains("other hand models") && e.to_string().contains("pipeline train"),
        "{e}"
    );
    // Weights that are not the manifest's.
    let damaged = dir.join("damaged");
    copy_dir(&dir.join("m"), &damaged);
    std::fs::write(damaged.join(WEIGHTS_FILE), b"not a model").unwrap();
    assert!(matches!(
        DiffusionModel::load(&damaged),
        Err(DiffusionError::Damaged { .. })
    ));
}

#[test]
fn a_run_of_the_diffusion_variant_marks_the_objects_seen_in_training() {
    let dir = tempfile_dir("diffusion_run");
    let options = ObjectOptions::default();
    let ball = ObjectModel::load(
        ObjectInput::parse("embedded:ball"),
        "ball",
        Scaling::Metric,
        &options,
    )
    .unwrap();
    let model_dir = dir.join("model");
    let manifest = train(
        &tiny_set(Some(mesh_sha256(&ball).unwrap())),
        tiny_arch(),
        BASIS,
        &settings(60, 2),
        &model_dir,
        false,
        &Silent,
    )
    .unwrap();
    let spec = RunSpec {
        program: "dualgrasp test".into(),
        objects_arg: "ball,box".into(),
        objects: ["ball", "box"]
            .iter()
            .map(|n| RunObject {
                name: n.to_string(),
                input: format!("embedded:{n}"),
            })
            .collect(),
        scaling: Scaling::Metric,
        units: dualgrasp::object::Units::Metres,
        energy: vec![Variant::Diffusion.config()],
        variants: vec![Variant::Diffusion],
        optimize: OptimizeSettings {
            iters: 60,
            batch: 3,
            seed: 1,
            threads: 0,
            record_every: 0,
            ..OptimizeSettings::default()
        },
        validate: false,
        densities: vec![500.0],
        validation: dualgrasp::validate::ValidationConfig::default(),
        more_validations: Vec::new(),
        observe: Vec::new(),
        partial: Default::default(),
        diffusion: Some(DiffusionSettings {
            model: model_dir.display().to_string(),
            weights_sha256: manifest.weights_sha256.clone(),
            steps: 5,
            polish_iters: 20,
        }),
    };
    let run_dir = RunDir::new(dir.join("run"));
    experiment::run(&run_dir, &spec, &RunOptions::default(), &Silent).unwrap();
    for (name, seen) in [("ball", true), ("box", false)] {
        let (result, _) = run_dir.read_cell(&spec, "diffusion", name).unwrap();
        assert_eq!(result.grasps.len(), 3);
        assert_eq!(
            result.settings.iters, 20,
            "the polish's iterations are recorded"
        );
        let s = result.sampled.expect("the sampling model is recorded");
        assert_eq!(s.seen_in_training, seen, "{name}");
        assert_eq!(s.weights_sha256, manifest.weights_sha256);
    }
    let md = std::fs::read_to_string(dir.join("run").join("summary.md")).unwrap();
    assert!(
        md.contains("ball (seen in training)") && !md.contains("box (seen in training)"),
        "{md}"
    );
    // The same spec and seed give the same grasps.
    let again = RunDir::new(dir.join("again"));
    experiment::run(
        &again,
        &spec,
        &RunOptions {
            threads: 1,
            ..RunOptions::default()
        },
        &Silent,
    )
    .unwrap();
    assert_eq!(
        std::fs::read(run_dir.grasps_path("diffusion", "ball")).unwrap(),
        std::fs::read(again.grasps_path("diffusion", "ball")).unwrap()
    );

    // Another model than the one the run was started with: its cells fail with the way out.
    let other = RunSpec {
        diffusion: Some(DiffusionSettings {
            weights_sha256: "f".repeat(64),
            ..spec.diffusion.clone().unwrap()
        }),
        ..spec.clone()
    };
    let bad = RunDir::new(dir.join("bad"));
    let _ = experiment::run(&bad, &other, &RunOptions::default(), &Silent);
    let error = std::fs::read_to_string(bad.cell("diffusion", "ball").join("error.txt")).unwrap();
    assert!(
        error.contains("not the one this run was started with"),
        "{error}"
    );
}

/// The shipped model's samples of a fixed sphere, to the bit: the network's arithmetic is
/// fixed in the source, so a CPU (with or without AVX-512, AVX2 or FMA), build or thread
/// count that computed one number differently fails here. Retraining the shipped model
/// changes the weights, and with them these constants.
#[test]
fn the_shipped_model_samples_the_committed_bits() {
    use sha2::{Digest, Sha256};
    let model = DiffusionModel::load(&dualgrasp::diffusion::resolve_model_path(
        dualgrasp::diffusion::DEFAULT_MODEL,
    ))
    .unwrap();
    // The weights file reads and writes back to its own bytes.
    let path = model.path.join(WEIGHTS_FILE);
    let bytes = std::fs::read(&path).unwrap();
    let tensors = dualgrasp::diffusion::safetensors::read(&bytes).unwrap();
    assert_eq!(dualgrasp::diffusion::safetensors::write(&tensors), bytes);
    let (l, r) = hands();
    let field = SphereField {
        centre: Vector3::zeros(),
        radius: 0.09,
    };
    let feature = model.feature(&field, &Matrix3::identity());
    let grasps = model
        .sample(&feature, "sphere", 0, 3, 25, Bimanual::new(&l, &r))
        .unwrap();
    let mut h = Sha256::new();
    for g in &grasps {
        for side in [g.left, g.right] {
            for v in side.to_array() {
                h.update(v.to_le_bytes());
            }
        }
    }
    let digest: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(
        (model.manifest.weights_sha256.as_str(), digest.as_str()),
        (
            "7687012ffd92903ee092cc137842505ac7cd09880faa67fd774c54d040ba759d",
            "86df925a5b49d1b79056438fee40c3c9cab050271c072f088e41b0510b36aae0"
        ),
        "the first grasp: {:?}",
        grasps[0]
    );
}

fn tempfile_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dualgrasp_it_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// From the command line: a run whose diffusion model is missing fails only that variant's
/// cells, says which command makes a model, and still writes the other variants' tables.
#[test]
fn a_missing_model_fails_the_diffusion_cells_with_the_way_out() {
    use crate::common::{pipeline, temp_dir, text};
    let dir = temp_dir("diffusion_missing");
    let out = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--variants",
        "baseline,diffusion",
        "--batch",
        "1",
        "--iters",
        "20",
        "--quiet",
        "--diffusion-model",
        dir.join("no_model").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let error =
        std::fs::read_to_string(out.join("diffusion").join("ball").join("error.txt")).unwrap();
    assert!(
        error.contains("no diffusion model") && error.contains("pipeline train"),
        "{error}"
    );
    assert!(out
        .join("baseline")
        .join("ball")
        .join("grasps.json")
        .is_file());
    assert!(std::fs::read_to_string(out.join("summary.md"))
        .unwrap()
        .contains("failed"));
}

#[test]
fn retreat_takes_a_sunken_hand_out_of_the_object_and_leaves_a_clear_one_alone() {
    use dualgrasp::energy::{BimanualEnergy, GraspState};
    use dualgrasp::optimize::{retreat, PlanningObject, RETREAT_ABOVE, RETREAT_MAX};
    let (l, r) = hands();
    let hands = Bimanual::new(&l, &r);
    let ball = ObjectModel::load(
        ObjectInput::parse("embedded:ball"),
        "ball",
        Scaling::Metric,
        &ObjectOptions::default(),
    )
    .unwrap();
    let config = Variant::Diffusion.config();
    let planning = PlanningObject::from_model(&ball, &config).unwrap();
    // The left palm at the ball's centre; the right one 0.5 m away.
    let g = grasp_around(0.0, 0.2);
    let mut start = Bimanual::new(
        HandPose::from_slice(&g[..31]).unwrap(),
        HandPose::from_slice(&g[31..]).unwrap(),
    );
    start.left.translation = Vector3::zeros();
    start.right.translation.x += 0.5;
    let energy = BimanualEnergy::new(
        hands,
        planning.field,
        &planning.surface,
        nalgebra::Point3::origin(),
        config.clone(),
    )
    .with_pieces(&planning.pieces);
    let mut s = energy.scratch();
    let depth = |poses: Bimanual<HandPose>, s: &mut _| {
        energy
            .deepest_penetrations(&GraspState::new(poses, Bimanual::new([0; 4], [0; 4])), s)
            .hand_object
    };
    assert!(
        depth(start, &mut s) > RETREAT_ABOVE,
        "the test's left hand starts deep inside the ball"
    );
    let out = retreat(&planning, hands, &config, &[start]);
    assert_eq!(out.len(), 1);
    assert_eq!(depth(out[0], &mut s), 0.0, "no geom is left inside");
    assert_eq!(
        out[0].right, start.right,
        "a hand that was clear is not moved"
    );
    assert_eq!(out[0].left.joints, start.left.joints, "the joints are kept");
    assert_eq!(
        out[0].left.rot6d, start.left.rot6d,
        "the orientation is kept"
    );
    let moved = (out[0].left.translation - start.left.translation).norm();
    assert!(moved > 0.0 && moved <= RETREAT_MAX, "moved {moved} m");
    assert_eq!(
        retreat(&planning, hands, &config, &[start]),
        out,
        "deterministic"
    );
    // A hand only a little inside is left for the polish to bring out.
    let mut shallow = out[0];
    let way = (out[0].left.translation - start.left.translation).normalize();
    while depth(shallow, &mut s) <= 0.0 {
        shallow.left.translation -= way * 0.001;
    }
    let d = depth(shallow, &mut s);
    assert!(d > 0.0 && d <= RETREAT_ABOVE, "{d}");
    assert_eq!(retreat(&planning, hands, &config, &[shallow])[0], shallow);
}
