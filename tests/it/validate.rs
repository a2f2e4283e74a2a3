//! Tests of the MuJoCo validator on hand-built grasps and on optimiser output.
use dualgrasp::energy::Variant;
use dualgrasp::hand::{HandPose, Side, OPEN_POSE};
use dualgrasp::object::{decompose, Mesh, ObjectInput, PreparedMesh, Scaling, Units};
use dualgrasp::optimize::{optimize_variant, OptimizeSettings};
use dualgrasp::scene::FrictionCombine;
use dualgrasp::validate::{
    poses_from_records, tests_csv, validate_batch, validate_batch_recording, ClosureMu,
    FailurePattern, FcMissing, GraspPoses, MotionSample, ObjectValidation, Protocol,
    ValidationConfig, Validator,
};
use nalgebra::Vector3;

const BOTH: [Side; 2] = [Side::Left, Side::Right];

/// The embedded cracker box (0.16 × 0.06 × 0.21 m) as convex pieces.
fn box_pieces() -> Vec<Mesh> {
    let p = PreparedMesh::load(
        ObjectInput::parse("box"),
        "box",
        Scaling::Metric,
        Units::Metres,
    )
    .unwrap();
    decompose(
        &p.mesh,
        "box",
        &Default::default(),
        Some(&crate::common::repo_root().join("target/test-cache")),
    )
    .unwrap()
    .pieces
}

/// Two open hands clamping the box's 6 cm thickness between their palms, `press` metres into
/// each face. The thumb lies in the palm plane (THJ4 = 0) and each hand is turned 0.12 rad
/// about its palm z axis, so that the thumb base, both heels and the little-finger side all
/// lie within 1 mm of the deepest geom (16.4 mm in front of the palm frame; measured with
/// MuJoCo on the hand file): a broad contact that friction can hold. The right hand stands
/// at +y with its palm facing −y; the left one is its mirror at −y.
fn clamp(press: f64, gap: f64) -> GraspPoses {
    let y = 0.03 + 0.0164 - press + gap;
    let mut flat = OPEN_POSE;
    flat[dualgrasp::hand::joint_index("THJ4").unwrap()] = 0.0;
    let rz = |a: f64| *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix();
    let right = HandPose::from_rotation(Vector3::new(0.0, y, -0.04), &rz(0.12), flat);
    let left = HandPose::from_rotation(
        Vector3::new(0.0, -y, -0.04),
        &(rz(std::f64::consts::PI) * rz(-0.12)),
        flat,
    );
    GraspPoses {
        index: 0,
        hands: vec![left, right],
        closing: None,
    }
}

fn validator(densities: &[f64], protocol: Protocol) -> Validator {
    Validator::new(
        "box",
        &box_pieces(),
        &BOTH,
        densities,
        &ValidationConfig::for_protocol(protocol),
    )
    .unwrap()
}

#[test]
fn a_box_clamped_between_two_palms_holds_in_every_direction() {
    // Our palms' geometry (`force6` has the benchmark's, whose heel box reaches further).
    for protocol in [Protocol::Gravity6, Protocol::Force6V2] {
        let v = validator(&[100.0], protocol);
        let out = v.validate(&clamp(0.002, 0.0), &mut v.workspace()).unwrap();
        assert!(!out.gated, "{:?}", out.penetration);
        assert!(
            out.penetration.hand_object > 0.0005 && out.penetration.hand_object < 0.003,
            "{:?}",
            out.penetration
        );
        let d = &out.densities[0];
        assert!(d.success, "{protocol}: {d:#?}");
        assert_eq!(d.tests.len(), v.tests().len());
        assert!(
            d.tests
                .iter()
                .all(|t| t.contacts > 0 && t.displacement < 0.01),
            "{d:#?}"
        );
    }
}

#[test]
fn hands_far_from_the_object_fail_with_no_contact() {
    let v = validator(&[500.0, 5000.0], Protocol::Gravity6);
    let out = v.validate(&clamp(0.0, 0.25), &mut v.workspace()).unwrap();
    assert_eq!(out.penetration.contacts, 0);
    for d in &out.densities {
        assert!(!d.success);
        assert_eq!(d.failure, Some(FailurePattern::NoContact), "{d:#?}");
        // Without a hand the object falls in the −z test: stopped early, far below.
        let down = d.tests.iter().find(|t| t.test == "-z").unwrap();
        assert!(down.stopped_early && down.displacement > 0.05, "{down:?}");
    }
}

#[test]
fn the_force_closure_metric_is_zero_for_the_clamped_box_and_missing_or_large_when_one_palm_or_no_hand_touches(
) {
    let v = validator(&[100.0], Protocol::Gravity6);
    let mut ws = v.workspace();
    let clamped = clamp(0.002, 0.0);
    let out = v.validate(&clamped, &mut ws).unwrap();
    let fc = out.densities[0]
        .convex_fc
        .clone()
        .expect("the metric is recorded");
    eprintln!("clamped box: {fc:?}");
    assert!(fc.used >= 2 && fc.used <= fc.contacts, "{fc:?}");
    assert_eq!(
        fc.mu, 3.0,
        "the friction MuJoCo applies: the larger of the hand's 1 and the object's 3"
    );
    assert_eq!(
        fc.value,
        Some(0.0),
        "two palms pressing opposite faces are in force closure: {fc:?}"
    );

    // The contact set: one per hand geom, on both ±y faces, normals the box's outward ones
    // (a convex body around its centre of mass: p · n > 0 at every surface point).
    let (p, n) = v
        .convex_fc_contacts(&clamped, 0, &mut ws)
        .unwrap()
        .expect("no divergence");
    assert_eq!(p.len(), fc.used);
    for (p, n) in p.iter().zip(&n) {
        assert!(
            (n.norm() - 1.0).abs() < 1e-9 && p.dot(n) > 0.0,
            "inward normal {n:?} at {p:?}"
        );
    }
    assert!(
        n.iter().any(|n| n.y > 0.9) && n.iter().any(|n| n.y < -0.9),
        "both palms' faces: {n:?}"
    );
    // The +y face alone cannot balance its pushes: at least F_min of net force per contact.
    let one_side: Vec<usize> = (0..n.len()).filter(|&i| n[i].y > 0.9).collect();
    let params = dualgrasp::energy::terms::convex_fc::ConvexFcParams {
        mu: 3.0,
        f_min: 1.0,
    };
    let sub = |v: &[Vector3<f64>]| one_side.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let e = dualgrasp::energy::terms::convex_fc::convex_force_closure(&sub(&p), &sub(&n), &params)
        .unwrap();
    assert!(
        e.value > 0.9 * one_side.len() as f64,
        "one face: E_fc {} for {} contacts",
        e.value,
        one_side.len()
    );

    // The least friction that closes it: the same contacts are closed at it and, unless it
    // is the first bisection point above 0, open one bisection step (3/256) below.
    let Some(ClosureMu::At(m)) = fc.closure_mu else {
        panic!("closed at μ 3, so a least μ: {fc:?}")
    };
    assert!(m > 0.0 && m <= 3.0, "{m}");
    let at = |mu: f64| {
        dualgrasp::energy::terms::convex_fc::convex_force_closure(
            &p,
            &n,
            &dualgrasp::energy::terms::convex_fc::ConvexFcParams { mu, f_min: 1.0 },
        )
        .unwrap()
        .value
    };
    assert!(at(m) < 1e-6, "E_fc {} at the least μ {m}", at(m));
    let step = 3.0 / 256.0;
    assert!(
        m <= step * 1.000001 || at(m - step) >= 1e-6,
        "E_fc {} below the least μ {m}",
        at(m - step)
    );
    // The +y face's contacts alone never close, whatever the friction.
    let open = dualgrasp::energy::terms::convex_fc::convex_force_closure(
        &sub(&p),
        &sub(&n),
        &dualgrasp::energy::terms::convex_fc::ConvexFcParams {
            mu: 100.0,
            f_min: 1.0,
        },
    )
    .unwrap();
    assert!(open.value > 0.5, "one face at μ 100: {}", open.value);

    // One palm pressing, the other hand far off: one-sided, so large, or no contact left.
    let mut one_palm = clamped.clone();
    one_palm.hands[0] = clamp(0.0, 0.25).hands[0];
    let fc = v.validate(&one_palm, &mut ws).unwrap().densities[0]
        .convex_fc
        .clone()
        .unwrap();
    eprintln!("one palm: {fc:?}");
    match fc.value {
        Some(e) => {
            assert!(e >= 0.5, "one-sided contacts scored {e}: {fc:?}");
            assert_eq!(fc.closure_mu, Some(ClosureMu::Above(3.0)), "{fc:?}");
        }
        None => assert_eq!(
            (fc.missing.clone(), fc.closure_mu),
            (Some(FcMissing::FewContacts), None),
            "{fc:?}"
        ),
    }

    // No hand near the object: no contact, no value, and the reason says so.
    let far = v.validate(&clamp(0.0, 0.25), &mut ws).unwrap();
    let fc = far.densities[0].convex_fc.clone().unwrap();
    assert_eq!(
        (fc.value, fc.missing.clone(), fc.contacts),
        (None, Some(FcMissing::FewContacts), 0),
        "{fc:?}"
    );

    // Gated grasps were never simulated, and say so.
    let gated = v.validate(&clamp(0.02, 0.0), &mut ws).unwrap();
    assert_eq!(
        gated.densities[0].convex_fc.as_ref().unwrap().missing,
        Some(FcMissing::Gated)
    );
}

#[test]
fn a_validation_file_written_before_the_metric_still_loads_and_says_it_is_not_recorded() {
    let v = validator(&[100.0], Protocol::Gravity6);
    let grasps = vec![v.validate(&clamp(0.002, 0.0), &mut v.workspace()).unwrap()];
    let file = ObjectValidation {
        object: "box".into(),
        densities: v.densities(),
        masses: v.masses(),
        tests: vec![],
        grasps,
        seconds: 1.0,
    };
    let mut json = serde_json::to_value(&file).unwrap();
    assert!(
        json["grasps"][0]["densities"][0]["convex_fc"]["value"].is_number(),
        "{json}"
    );
    // An older file: no `convex_fc` anywhere, and no such key in its validation config.
    for d in json["grasps"][0]["densities"].as_array_mut().unwrap() {
        d.as_object_mut().unwrap().remove("convex_fc");
    }
    let old: ObjectValidation =
        serde_json::from_value(json).expect("an old validation.json still parses");
    assert!(old.grasps[0].densities[0].convex_fc.is_none());
    let csv = tests_csv("box", &old.grasps, true);
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .ends_with(",convex_fc,convex_fc_missing"),
        "{csv}"
    );
    assert!(
        csv.lines().skip(1).all(|l| l.ends_with(",,not_recorded")),
        "{csv}"
    );
    let new_csv = tests_csv("box", &file.grasps, false);
    assert!(
        new_csv.lines().all(|l| l.ends_with(",0.000000,")),
        "{new_csv}"
    );

    let mut cfg = serde_json::to_value(ValidationConfig::default()).unwrap();
    cfg.as_object_mut().unwrap().remove("convex_fc");
    let cfg: ValidationConfig =
        serde_json::from_value(cfg).expect("an old validation config still parses");
    assert_eq!(cfg, ValidationConfig::default());
}

#[test]
fn a_deeply_penetrating_grasp_fails_the_gate_without_simulation() {
    let v = validator(&[500.0], Protocol::Gravity6);
    let out = v.validate(&clamp(0.02, 0.0), &mut v.workspace()).unwrap();
    assert!(out.gated, "{:?}", out.penetration);
    assert!(out.penetration.hand_object > 0.015, "{:?}", out.penetration);
    assert_eq!(out.densities[0].failure, Some(FailurePattern::Penetration));
    assert!(out.densities[0].tests.is_empty());
}

#[test]
fn a_grasp_with_nan_is_an_error_naming_the_grasp() {
    let v = validator(&[500.0], Protocol::Gravity6);
    let mut g = clamp(0.001, 0.0);
    g.index = 7;
    g.hands[1].joints[3] = f64::NAN;
    let err = v.validate(&g, &mut v.workspace()).unwrap_err().to_string();
    assert!(err.contains("grasp 7") && err.contains("NaN"), "{err}");
}

#[test]
fn bad_densities_and_configs_are_refused_with_the_reason() {
    let pieces = box_pieces();
    let cfg = ValidationConfig::default();
    let err = Validator::new("box", &pieces, &BOTH, &[], &cfg)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("--rho"), "{err}");
    let err = Validator::new("box", &pieces, &BOTH, &[-3.0], &cfg)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("-3"), "{err}");
    let mut bad = cfg.clone();
    bad.physics.timestep = 0.0;
    let err = Validator::new("box", &pieces, &BOTH, &[500.0], &bad)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("physics.timestep"), "{err}");

    let dir = crate::common::temp_dir("validate_config");
    let file = dir.join("v.json");
    let mut json: serde_json::Value = serde_json::to_value(&cfg).unwrap();
    json["criteria"]["max_displacment"] = serde_json::json!(0.1);
    std::fs::write(&file, json.to_string()).unwrap();
    let err = ValidationConfig::load(&file).unwrap_err().to_string();
    assert!(
        err.contains("max_displacment") && err.contains("v.json"),
        "{err}"
    );
}

/// Optimiser output for the can: a small, real batch.
fn can_grasps(batch: usize) -> Vec<GraspPoses> {
    static G: std::sync::OnceLock<Vec<dualgrasp::run::record::GraspRecord>> =
        std::sync::OnceLock::new();
    let records = G.get_or_init(|| {
        let settings = OptimizeSettings {
            iters: 2000,
            batch: 8,
            seed: 1,
            threads: 2,
            ..OptimizeSettings::default()
        };
        let variant = Variant::Baseline;
        optimize_variant(
            crate::common::can(),
            crate::common::hands(),
            variant,
            &variant.config(),
            &settings,
            &mut |_: &dualgrasp::optimize::Progress| {},
        )
        .unwrap()
        .grasps
    });
    let (sides, poses) = poses_from_records(&records[..batch]).unwrap();
    assert_eq!(sides, BOTH);
    poses
}

/// `config` without the self and inter-hand gates: for tests of the simulation itself on
/// optimised grasps, most of which these gates reject.
fn without_hand_gates(mut config: ValidationConfig) -> ValidationConfig {
    config.penetration.inter_hand_gate = None;
    config.penetration.self_gate = None;
    config
}

fn can_validator(densities: &[f64], config: &ValidationConfig) -> Validator {
    let pieces = &crate::common::can().convex().unwrap().pieces;
    Validator::new("can", pieces, &BOTH, densities, config).unwrap()
}

#[test]
fn success_does_not_rise_with_density_and_outcomes_do_not_depend_on_threads() {
    let grasps = can_grasps(8);
    let densities = [200.0, 1000.0, 5000.0, 40000.0];
    let v = can_validator(&densities, &without_hand_gates(ValidationConfig::default()));
    let two = validate_batch(&v, &grasps, 2, None).unwrap();
    let one = validate_batch(&v, &grasps, 1, None).unwrap();
    assert_eq!(one, two, "1 and 2 threads give identical outcomes");
    let again = validate_batch(&v, &grasps, 2, None).unwrap();
    assert_eq!(two, again, "a repeated run gives identical outcomes");
    // The comparisons above include the force-closure metric: make sure there is one.
    let measured = two
        .iter()
        .flat_map(|g| &g.densities)
        .filter(|d| d.convex_fc.as_ref().is_some_and(|f| f.value.is_some()))
        .count();
    assert!(measured > 0, "no grasp got a force-closure value: {two:#?}");
    let counts: Vec<usize> = (0..densities.len())
        .map(|k| two.iter().filter(|g| g.densities[k].success).count())
        .collect();
    eprintln!("successes per density {densities:?}: {counts:?}");
    assert!(
        counts.windows(2).all(|w| w[0] >= w[1]),
        "success count rose with density: {counts:?}"
    );
    // Every failure has a pattern and every success none.
    for g in &two {
        for d in &g.densities {
            assert_eq!(d.success, d.failure.is_none(), "{d:#?}");
        }
    }
}

#[test]
fn the_stiffest_settings_do_not_blow_up() {
    // Both protocols' presets and the stiffest gains this project uses (gravity6: kp ×5,
    // force ×2), on real optimised grasps closing on the object: no divergence anywhere.
    // `force6` has DexGraspBench's own gains, set per joint (no scales).
    let grasps = can_grasps(4);
    for protocol in [
        Protocol::Gravity6,
        Protocol::Force6V1,
        Protocol::Force6V2,
        Protocol::Force6,
        Protocol::Bimangrasp,
    ] {
        let mut cfg = without_hand_gates(ValidationConfig::for_protocol(protocol));
        if matches!(protocol, Protocol::Gravity6 | Protocol::Force6V1) {
            cfg.finger_kp_scale = cfg.finger_kp_scale.max(5.0);
            cfg.finger_force_scale = cfg.finger_force_scale.max(2.0);
        }
        let v = can_validator(&[500.0, 5000.0], &cfg);
        for g in validate_batch(&v, &grasps, 2, None).unwrap() {
            for d in &g.densities {
                assert!(
                    !matches!(d.failure, Some(FailurePattern::Unstable(_))),
                    "{protocol}: {d:#?}"
                );
                assert!(d
                    .tests
                    .iter()
                    .all(|t| t.displacement.is_finite() && t.rotation_deg.is_finite()));
            }
        }
    }
}

#[test]
fn single_hand_grasps_are_validated_with_that_hand_only() {
    let settings = OptimizeSettings {
        iters: 300,
        batch: 2,
        seed: 3,
        threads: 2,
        ..OptimizeSettings::default()
    };
    let r = optimize_variant(
        crate::common::can(),
        crate::common::hands(),
        Variant::Left,
        &Variant::Left.config(),
        &settings,
        &mut |_: &dualgrasp::optimize::Progress| {},
    )
    .unwrap();
    let (sides, poses) = poses_from_records(&r.grasps).unwrap();
    assert_eq!(sides, vec![Side::Left]);
    assert_eq!(poses[0].hands.len(), 1);
    let v = Validator::new(
        "can",
        &crate::common::can().convex().unwrap().pieces,
        &sides,
        &[500.0],
        &ValidationConfig::default(),
    )
    .unwrap();
    let out = v.validate(&poses[0], &mut v.workspace()).unwrap();
    assert_eq!(out.penetration.inter_hand, 0.0);
}

/// An independent path to the same physics: the scene `pipeline replay` saves (hands welded
/// at frames instead of mocap palms, gravity in the model instead of forces on the bodies,
/// the keyframes' stage poses) driven through the stages and the −z hold by hand must move
/// the object as the validator reported.
#[test]
fn a_replayed_grasp_moves_as_the_validator_reported() {
    use dualgrasp::scene::{
        HandPlacement, Keyframe, PhysicsOptions, Scene, SceneObject, OBJECT_JOINT,
    };
    use mujoco_rs::prelude::*;
    use mujoco_rs::wrappers::mj_data::MjtState;
    use mujoco_rs::wrappers::mj_model::MjtObjBase;

    let grasps = can_grasps(8);
    let cfg = without_hand_gates(ValidationConfig::default());
    let v = can_validator(&[1000.0], &cfg);
    let outs = validate_batch(&v, &grasps, 2, None).unwrap();
    let (g, out) = grasps
        .iter()
        .zip(&outs)
        .find(|(_, o)| {
            o.densities[0]
                .tests
                .first()
                .is_some_and(|t| !t.stopped_early && t.unstable.is_none())
        })
        .expect("a grasp held through the −z test");
    let expected = &out.densities[0].tests[0];
    assert_eq!(expected.test, "-z");

    let placements: Vec<HandPlacement> = BOTH
        .iter()
        .zip(&g.hands)
        .map(|(&side, p)| HandPlacement::from_pose(side, p))
        .collect();
    // The stages' targets as the validator makes them (each grasp's own, under this protocol).
    let (pregrasp, squeeze) = v.closing_targets(g, &mut v.workspace()).unwrap();
    assert!(
        g.closing.is_some() && pregrasp != squeeze,
        "the grasp carries its own closing and the validator uses it"
    );
    let keys = [
        Keyframe {
            name: "pregrasp".into(),
            joints: pregrasp,
        },
        Keyframe {
            name: "grasp".into(),
            joints: g.hands.iter().map(|h| h.joints).collect(),
        },
        Keyframe {
            name: "squeeze".into(),
            joints: squeeze,
        },
    ];
    let pieces = &crate::common::can().convex().unwrap().pieces;
    let so = SceneObject {
        name: "can",
        pieces,
        density: 1000.0,
        position: [0.0; 3],
    };
    let scene = |gravity: [f64; 3]| {
        let physics = PhysicsOptions {
            gravity,
            ..cfg.physics.clone()
        };
        let mut s = Scene::build(&placements, Some(&so), &physics, &keys).unwrap();
        s.scale_actuators(cfg.finger_kp_scale, cfg.finger_force_scale)
            .unwrap();
        s
    };
    let (calm, heavy) = (scene([0.0; 3]), scene(cfg.physics.gravity));
    let nu = calm.model.ffi().nu as usize;
    let ctrl = |k: usize| calm.model.key_ctrl()[k * nu..(k + 1) * nu].to_vec();
    let dt = cfg.physics.timestep;
    let mut d = MjData::new(&calm.model);
    d.reset_keyframe(0).unwrap();
    for (from, to, seconds) in [
        (0, 1, cfg.stages.grasp_seconds),
        (1, 2, cfg.stages.squeeze_seconds),
    ] {
        let (a, b) = (ctrl(from), ctrl(to));
        let steps = (seconds / dt).round() as usize;
        for i in 1..=steps {
            let t = i as f64 / steps as f64;
            for u in 0..nu {
                d.ctrl_mut()[u] = a[u] + t * (b[u] - a[u]);
            }
            d.step();
        }
    }
    let spec = MjtState::mjSTATE_INTEGRATION as u32;
    let state = d.state(spec);
    let mut h = MjData::new(&heavy.model);
    h.set_state(&state, spec).unwrap();
    for _ in 0..(cfg.stages.hold_seconds / dt).round() as usize {
        h.step();
    }
    let j = heavy
        .model
        .name_to_id(MjtObjBase::mjOBJ_JOINT, OBJECT_JOINT)
        .unwrap();
    let a = heavy.model.jnt_qposadr()[j] as usize;
    let q = &h.qpos()[a..a + 7];
    let displacement = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
    let rotation = (2.0 * q[3].abs().min(1.0).acos()).to_degrees();
    eprintln!(
        "grasp {}: replay {displacement:.6} m {rotation:.4}°, validator {:.6} m {:.4}°",
        g.index, expected.displacement, expected.rotation_deg
    );
    assert!(
        (displacement - expected.displacement).abs() < 1e-4,
        "replay {displacement} m vs validator {} m",
        expected.displacement
    );
    assert!(
        (rotation - expected.rotation_deg).abs() < 0.05,
        "replay {rotation}° vs validator {}°",
        expected.rotation_deg
    );
}

/// The committed optimised grasps of the embedded objects (`results/embedded`: 16 grasps
/// × 5 objects × 7 variants) with each object's convex pieces.
fn committed_grasps(variants: &[&str]) -> Vec<(String, Vec<dualgrasp::run::record::GraspRecord>)> {
    let root = crate::common::repo_root().join("results/embedded");
    let mut out = Vec::new();
    for v in variants {
        for o in ["ball", "bottle", "box", "can", "mug"] {
            let text = std::fs::read_to_string(root.join(v).join(o).join("grasps.json")).unwrap();
            let r: dualgrasp::run::record::OptimizeResult = serde_json::from_str(&text).unwrap();
            out.push((o.to_string(), r.grasps));
        }
    }
    out
}

fn embedded_pieces(name: &str) -> Vec<Mesh> {
    let p = PreparedMesh::load(
        ObjectInput::parse(name),
        name,
        Scaling::Metric,
        Units::Metres,
    )
    .unwrap();
    decompose(
        &p.mesh,
        name,
        &Default::default(),
        Some(&crate::common::repo_root().join("target/test-cache")),
    )
    .unwrap()
    .pieces
}

#[test]
fn hands_inside_each_other_are_gated_and_never_count_as_held() {
    // The box clamped as in the holding test, then the left hand moved onto the right one
    // (same orientation, 1.5 cm further from the box): the right palm still presses the box, the hands overlap by
    // centimetres.
    let mut g = clamp(0.002, 0.0);
    let right = g.hands[1];
    g.hands[0] = HandPose {
        translation: right.translation + Vector3::new(0.0, 0.015, 0.0),
        ..right
    };
    for protocol in [Protocol::Gravity6, Protocol::Force6, Protocol::Bimangrasp] {
        let v = validator(&[100.0], protocol);
        let out = v.validate(&g, &mut v.workspace()).unwrap();
        assert!(out.penetration.inter_hand > 0.01, "{:?}", out.penetration);
        assert!(
            out.penetration.hand_object < 0.01,
            "not the hand–object gate: {:?}",
            out.penetration
        );
        assert!(
            out.gated && out.gate == Some(dualgrasp::validate::Gate::InterHand),
            "{protocol}: {out:?}"
        );
        let d = &out.densities[0];
        assert!(
            !d.success && d.tests.is_empty(),
            "{protocol}: simulated or held: {d:#?}"
        );
        assert_eq!(d.failure, Some(FailurePattern::InterHandPenetration));
    }
    // Without the gate the same grasp is simulated (so the gate, not the simulation, refused it).
    let mut cfg = ValidationConfig::for_protocol(Protocol::Gravity6);
    cfg.penetration.inter_hand_gate = None;
    let v = Validator::new("box", &box_pieces(), &BOTH, &[100.0], &cfg).unwrap();
    let out = v.validate(&g, &mut v.workspace()).unwrap();
    assert!(!out.gated && !out.densities[0].tests.is_empty(), "{out:?}");
    // The clamped box itself passes the hand–hand gates: the two hands are 6 cm apart.
    let v = validator(&[100.0], Protocol::Gravity6);
    let ok = v.validate(&clamp(0.002, 0.0), &mut v.workspace()).unwrap();
    assert!(!ok.gated && ok.gate.is_none(), "{:?}", ok.penetration);
}

#[test]
fn every_contact_runs_at_the_protocols_friction() {
    // μ of the cones is read from MuJoCo's own hand–object contacts (`friction[0]` of each).
    for (protocol, mu) in [
        (Protocol::Gravity6, 3.0),
        (Protocol::Force6, 0.6),
        (Protocol::Bimangrasp, 3.0),
    ] {
        let v = validator(&[100.0], protocol);
        let out = v.validate(&clamp(0.002, 0.0), &mut v.workspace()).unwrap();
        let fc = out.densities[0].convex_fc.clone().unwrap();
        assert!(fc.contacts > 0, "{protocol}: {fc:?}");
        assert_eq!(fc.mu, mu, "{protocol}: contacts run at μ {}", fc.mu);
    }
    // The scene option itself: off, the hand geoms' 1.0 wins over the object's 0.6.
    let mut cfg = ValidationConfig::for_protocol(Protocol::Force6);
    cfg.physics.friction_everywhere = false;
    let v = Validator::new("box", &box_pieces(), &BOTH, &[100.0], &cfg).unwrap();
    let fc = v
        .validate(&clamp(0.002, 0.0), &mut v.workspace())
        .unwrap()
        .densities[0]
        .convex_fc
        .clone()
        .unwrap();
    assert_eq!(fc.mu, 1.0, "{fc:?}");
    // Hands and object apart: PhysX's mean for a hand–object contact, and MuJoCo's larger
    // one, whichever geom holds it.
    for (combine, object, want) in [
        (FrictionCombine::Average, 0.5, 1.75),
        (FrictionCombine::Max, 0.5, 3.0),
        (FrictionCombine::Average, 5.0, 4.0),
    ] {
        let mut cfg = ValidationConfig::for_protocol(Protocol::Bimangrasp);
        cfg.physics.hand_friction = Some(3.0);
        cfg.physics.friction_combine = combine;
        cfg.physics.friction[0] = object;
        cfg.check().unwrap();
        let v = Validator::new("box", &box_pieces(), &BOTH, &[100.0], &cfg).unwrap();
        let fc = v
            .validate(&clamp(0.002, 0.0), &mut v.workspace())
            .unwrap()
            .densities[0]
            .convex_fc
            .clone()
            .unwrap();
        assert!(fc.contacts > 0, "{fc:?}");
        assert!(
            (fc.mu - want).abs() < 1e-12,
            "{combine:?}, object {object}: contacts at μ {}, want {want}",
            fc.mu
        );
    }
    let mut cfg = ValidationConfig::for_protocol(Protocol::Force6);
    cfg.physics.hand_friction = Some(3.0);
    assert!(
        cfg.check().unwrap_err().contains("hand_solref"),
        "force6's hand softness and a separate hand friction do not go together"
    );
}

#[test]
fn bimangrasp_holds_the_clamped_box_and_drops_it_with_the_hands_25_cm_away() {
    let v = validator(&[1000.0, 5000.0], Protocol::Bimangrasp);
    assert_eq!(v.tests().len(), 6);
    let mut ws = v.workspace();
    let out = v.validate(&clamp(0.002, 0.0), &mut ws).unwrap();
    assert!(!out.gated, "{:?}", out.penetration);
    for d in &out.densities {
        assert!(d.success, "{d:#?}");
        assert!(
            d.tests
                .iter()
                .all(|t| t.contacts > 0 && t.unstable.is_none() && (t.seconds - 2.0).abs() < 1e-9),
            "{d:#?}"
        );
    }
    let far = v.validate(&clamp(0.0, 0.25), &mut ws).unwrap();
    for d in &far.densities {
        assert!(!d.success, "{d:#?}");
        assert_eq!(d.failure, Some(FailurePattern::NoContact), "{d:#?}");
        // Across the gap the object falls freely; along ±y (towards a palm 25 cm away) it
        // lands on that palm and touches it at the end, which the Isaac validator's test
        // counts as a pass: the grasp still fails, it needs all six.
        for t in &d.tests {
            if t.test.ends_with('y') {
                assert!(t.displacement > 0.2, "{t:?}");
            } else {
                assert!(!t.passed && t.contacts == 0 && t.stopped_early, "{t:?}");
            }
        }
    }
}

#[test]
fn the_contact_normal_squeeze_moves_the_contacts_about_1_mm_into_the_object() {
    use dualgrasp::scene::{HandPlacement, PhysicsOptions, Scene, SceneObject};
    use mujoco_rs::prelude::*;
    use mujoco_rs::wrappers::mj_model::MjtObjBase;
    let pieces = box_pieces();
    let cfg = ValidationConfig::for_protocol(Protocol::Bimangrasp);
    let v = Validator::new("box", &pieces, &BOTH, &[500.0], &cfg).unwrap();
    // The palms 0.5 mm off the faces, so only links within reach take part.
    let g = clamp(-0.0005, 0.0);
    let (targets, contacts) = v.contact_normal_squeeze(&g, &mut v.workspace()).unwrap();
    assert!(
        contacts.len() >= 4
            && contacts.iter().any(|c| c.hand == 0)
            && contacts.iter().any(|c| c.hand == 1),
        "{contacts:#?}"
    );
    assert!(
        contacts.iter().all(|c| c.distance <= 0.001 + 1e-9),
        "{contacts:#?}"
    );
    assert_ne!(
        targets[0], g.hands[0].joints,
        "the left hand's joints moved"
    );
    // Forward kinematics in an independent scene (hands welded at frames, not mocap):
    // each link's point before and after, along the object's outward normal.
    let fk = |joints: &[[f64; 22]]| -> Vec<[f64; 3]> {
        let placements: Vec<HandPlacement> = BOTH
            .iter()
            .zip(&g.hands)
            .zip(joints)
            .map(|((&side, p), j)| HandPlacement {
                joints: *j,
                ..HandPlacement::from_pose(side, p)
            })
            .collect();
        let so = SceneObject {
            name: "box",
            pieces: &pieces,
            density: 500.0,
            position: [0.0; 3],
        };
        let scene =
            Scene::build(&placements, Some(&so), &PhysicsOptions::bimangrasp(), &[]).unwrap();
        let mut d = MjData::new(&scene.model);
        let layout = dualgrasp::scene::JointLayout::new(&scene.model, &BOTH).unwrap();
        layout.write_positions(joints, d.qpos_mut());
        d.forward();
        contacts
            .iter()
            .map(|c| {
                let b = scene
                    .model
                    .name_to_id(MjtObjBase::mjOBJ_BODY, &c.body)
                    .unwrap();
                let (x, r) = (d.xpos()[b], d.xmat()[b]);
                std::array::from_fn(|i| {
                    x[i] + (0..3).map(|k| r[3 * i + k] * c.local[k]).sum::<f64>()
                })
            })
            .collect()
    };
    let before = fk(&g.hands.iter().map(|h| h.joints).collect::<Vec<_>>());
    let after = fk(&targets);
    let mut inward = Vec::new();
    for ((c, b), a) in contacts.iter().zip(&before).zip(&after) {
        for i in 0..3 {
            assert!(
                (b[i] - c.point[i]).abs() < 1e-6,
                "FK reproduces the contact point: {b:?} vs {:?}",
                c.point
            );
        }
        let moved = -(0..3).map(|i| (a[i] - b[i]) * c.normal[i]).sum::<f64>();
        if c.body.ends_with("palm") {
            // Held by the wrist: no finger joint moves it.
            assert!(moved.abs() < 1e-9, "{}: {moved}", c.body);
        } else {
            inward.push(moved);
        }
    }
    assert!(inward.len() >= 2, "finger links took part: {contacts:#?}");
    let mean = inward.iter().sum::<f64>() / inward.len() as f64;
    eprintln!(
        "inward motion of {} contacts: mean {:.3} mm, {:?}",
        inward.len(),
        mean * 1e3,
        inward
            .iter()
            .map(|x| (x * 1e4).round() / 10.0)
            .collect::<Vec<_>>()
    );
    assert!((mean - 0.001).abs() < 0.0003, "mean inward motion {mean} m");
    assert!(
        inward.iter().all(|x| *x > -0.0002),
        "no contact moves out of the object: {inward:?}"
    );
}

#[test]
fn kp_1000_does_not_diverge_on_200_optimised_grasps_and_threads_do_not_change_outcomes() {
    // Every committed bimanual grasp of three variants (240), gates off so that all are
    // simulated, at the heaviest density; the bimangrasp preset otherwise.
    let mut cfg = ValidationConfig::for_protocol(Protocol::Bimangrasp);
    cfg.penetration.gate = 1.0;
    cfg.penetration.inter_hand_gate = None;
    cfg.penetration.self_gate = None;
    cfg.convex_fc.enabled = false;
    let mut simulated = 0;
    let mut held = 0;
    for (object, records) in committed_grasps(&["baseline", "sep", "uni2bim"]) {
        let (sides, poses) = poses_from_records(&records).unwrap();
        let v =
            Validator::new(&object, &embedded_pieces(&object), &sides, &[5000.0], &cfg).unwrap();
        let out = validate_batch(&v, &poses, 2, None).unwrap();
        for g in &out {
            let d = &g.densities[0];
            assert!(
                !matches!(d.failure, Some(FailurePattern::Unstable(_))),
                "{object} grasp {}: {d:#?}",
                g.index
            );
            assert!(
                d.tests.len() == 6
                    && d.tests
                        .iter()
                        .all(|t| t.unstable.is_none() && t.displacement.is_finite()),
                "{object} grasp {}: {d:#?}",
                g.index
            );
            simulated += 1;
            held += d.success as usize;
        }
        if object == "mug" || object == "ball" {
            let one = validate_batch(&v, &poses, 1, None).unwrap();
            assert_eq!(
                one, out,
                "{object}: 1 and 2 threads give identical outcomes"
            );
        }
    }
    eprintln!("bimangrasp at kp 1000: {simulated} grasps simulated, {held} held, none diverged");
    assert!(simulated >= 200);
    assert!(held > 0 && held < simulated, "{held} of {simulated}");
}

#[test]
fn a_bare_replay_of_a_validation_ends_every_test_where_the_validator_did() {
    // The held box and a box the palms no longer reach (3 cm further out: it falls, and the
    // tests stop early): the bare mj_step replay `bench validate` divides by must reproduce both.
    let v = validator(&[100.0, 2000.0], Protocol::Gravity6);
    let mut ws = v.workspace();
    for grasp in [clamp(0.002, 0.0), clamp(0.002, 0.03)] {
        let out = v.validate(&grasp, &mut ws).unwrap();
        let r = v.replay_bare(&grasp, &out, &mut ws).unwrap();
        let (steps, seconds) = (r.steps, r.seconds);
        assert!(r.same, "{out:#?}");
        let dt = v.config().physics.timestep;
        let expected: usize = out
            .densities
            .iter()
            .map(|d| {
                d.tests
                    .iter()
                    .map(|t| (t.seconds / dt).round() as usize)
                    .sum::<usize>()
            })
            .sum();
        assert!(
            steps > expected,
            "{steps} steps replayed, {expected} in the hold tests alone"
        );
        assert!(seconds > 0.0);
    }
}

/// `--fail-fast` stops a grasp's tests at its first failure and changes nothing else: the
/// same successes and failure classes, each test it ran identical to the full run's, and a
/// grasp × density that failed ends at its first failed test. Off, the key is not written.
#[test]
fn fail_fast_keeps_every_success_and_runs_a_prefix_of_the_tests() {
    let grasps = can_grasps(8);
    let densities = [500.0, 5000.0, 40000.0];
    let full_config = without_hand_gates(ValidationConfig::default());
    let mut fast_config = full_config.clone();
    fast_config.criteria.stop_at_first_failure = true;
    let full = validate_batch(&can_validator(&densities, &full_config), &grasps, 2, None).unwrap();
    let fast = validate_batch(&can_validator(&densities, &fast_config), &grasps, 2, None).unwrap();
    let (mut skipped, mut held) = (0, 0);
    for (a, b) in full.iter().zip(&fast) {
        for (x, y) in a.densities.iter().zip(&b.densities) {
            assert_eq!(x.success, y.success);
            assert_eq!(
                x.failure.as_ref().map(|f| f.name()),
                y.failure.as_ref().map(|f| f.name())
            );
            assert_eq!(
                x.tests[..y.tests.len()],
                y.tests[..],
                "the tests run are the full run's"
            );
            match y.tests.iter().position(|t| !t.passed) {
                Some(i) => assert_eq!(i + 1, y.tests.len(), "stopped at the first failure"),
                None => assert_eq!(y.tests.len(), x.tests.len()),
            }
            skipped += x.tests.len() - y.tests.len();
            held += x.success as usize;
        }
    }
    assert!(
        skipped > 0 && held > 0,
        "both paths exercised: {skipped} tests skipped, {held} held"
    );
    let written = serde_json::to_string(&full_config).unwrap();
    assert!(!written.contains("stop_at_first_failure"));
    let back: ValidationConfig =
        serde_json::from_str(&serde_json::to_string(&fast_config).unwrap()).unwrap();
    assert!(back.criteria.stop_at_first_failure);
}

/// Recording the object's motion (`pipeline validate --motion`) changes no outcome, and
/// every hold's last sample is its outcome's end: the same time, displacement, rotation and
/// contacts; samples come every 10 steps, in time order, for every test run.
#[test]
fn recording_the_motion_changes_no_outcome_and_ends_where_each_test_did() {
    let v = validator(&[100.0, 2000.0], Protocol::Gravity6);
    let grasps = [clamp(0.002, 0.0), clamp(0.002, 0.03)];
    let plain = validate_batch(&v, &grasps, 2, None).unwrap();
    let recorded = validate_batch_recording(&v, &grasps, 2, None).unwrap();
    let dt = v.config().physics.timestep;
    let mut early = 0;
    for (a, (b, samples)) in plain.iter().zip(&recorded) {
        assert_eq!(a, b, "recording changed an outcome");
        for d in &b.densities {
            for t in &d.tests {
                let own: Vec<&MotionSample> = samples
                    .iter()
                    .filter(|s| s.density == d.density && s.test == t.test)
                    .collect();
                assert!(own.iter().all(|s| s.grasp == b.index));
                assert!(
                    own.windows(2)
                        .all(|w| ((w[1].seconds - w[0].seconds) / dt - 10.0).abs() < 1e-6),
                    "every 10 steps"
                );
                let last = own.last().expect("a sample per test");
                assert!(
                    (last.seconds - t.seconds).abs() < 1e-9,
                    "{} s against {} s",
                    last.seconds,
                    t.seconds
                );
                assert_eq!(
                    (last.displacement, last.rotation_deg, last.contacts),
                    (t.displacement, t.rotation_deg, t.contacts)
                );
                early += t.stopped_early as usize;
            }
        }
    }
    assert!(early > 0, "a test that stopped early is among them");
    assert!(validate_batch(&v, &grasps, 1, None).unwrap() == plain);
}

#[test]
fn an_average_combine_gives_the_object_the_mean_and_the_priority_and_the_hands_their_own() {
    use dualgrasp::scene::{HandPlacement, PhysicsOptions, Scene, SceneObject, OBJECT_BODY};
    use mujoco_rs::prelude::*;
    let pieces = box_pieces();
    let so = SceneObject {
        name: "box",
        pieces: &pieces,
        density: 500.0,
        position: [0.0; 3],
    };
    let physics = PhysicsOptions {
        friction: [0.5, 0.0, 0.0],
        hand_friction: Some(3.0),
        friction_combine: FrictionCombine::Average,
        ..PhysicsOptions::bimangrasp()
    };
    let scene = Scene::build(&HandPlacement::facing_pair(0.1), Some(&so), &physics, &[]).unwrap();
    let m = &scene.model;
    let object = m.name_to_id(MjtObjBase::mjOBJ_BODY, OBJECT_BODY).unwrap() as i32;
    let (friction, priority, body) = (m.geom_friction(), m.geom_priority(), m.geom_bodyid());
    let (mut objects, mut hands) = (0, 0);
    for g in 0..friction.len() {
        if body[g] == object {
            objects += 1;
            assert_eq!(
                (friction[g][0], priority[g]),
                (1.75, 1),
                "object geom {g}: (3 + 0.5) / 2, deciding its contacts"
            );
        } else if body[g] != 0 {
            hands += 1;
            assert_eq!(
                (friction[g][0], priority[g]),
                (3.0, 0),
                "hand geom {g}: its own 3, so hand–hand contacts run at it"
            );
        }
    }
    assert!(
        objects > 0 && hands > 40,
        "{objects} object geoms, {hands} hand geoms"
    );
}
