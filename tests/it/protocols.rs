//! The validation options that bring our protocols to the published validators: each one
//! serialises only when set (so older configs and runs read back unchanged), is checked, and
//! does in the simulation what it says.
use dualgrasp::energy::Variant;
use dualgrasp::hand::Side;
use dualgrasp::optimize::{optimize_variant, OptimizeSettings};
use dualgrasp::scene::{PhysicsOptions, Scene};
use dualgrasp::validate::{
    poses_from_records, validate_batch, FingerGains, GatePose, GraspPoses, Loads, Protocol,
    ValidationConfig, Validator,
};

const BOTH: [Side; 2] = [Side::Left, Side::Right];

/// Eight optimised can grasps (a small, real batch).
fn can_grasps() -> Vec<GraspPoses> {
    static G: std::sync::OnceLock<Vec<GraspPoses>> = std::sync::OnceLock::new();
    G.get_or_init(|| {
        let settings = OptimizeSettings {
            iters: 2000,
            batch: 8,
            seed: 1,
            threads: 2,
            ..OptimizeSettings::default()
        };
        let r = optimize_variant(
            crate::common::can(),
            crate::common::hands(),
            Variant::Baseline,
            &Variant::Baseline.config(),
            &settings,
            &mut (),
        )
        .unwrap();
        poses_from_records(&r.grasps).unwrap().1
    })
    .clone()
}

fn validate(
    config: &ValidationConfig,
    densities: &[f64],
) -> Vec<dualgrasp::validate::GraspOutcome> {
    let pieces = &crate::common::can().convex().unwrap().pieces;
    let v = Validator::new("can", pieces, &BOTH, densities, config).unwrap();
    validate_batch(&v, &can_grasps(), 2, None).unwrap()
}

fn without_hand_gates(mut c: ValidationConfig) -> ValidationConfig {
    c.penetration.inter_hand_gate = None;
    c.penetration.self_gate = None;
    c
}

#[test]
fn an_option_left_at_its_default_is_not_written_so_older_configs_read_back_the_same() {
    for p in [Protocol::Gravity6, Protocol::Force6, Protocol::Bimangrasp] {
        let mut c = ValidationConfig::for_protocol(p);
        // The options as they were before these existed.
        c.loads = Loads::Protocol;
        c.object_mass = None;
        c.finger_gains = FingerGains::HandFile;
        c.criteria.contact_distance = 0.0;
        c.criteria.check_every = None;
        c.stages.target_levels = None;
        c.penetration.gate_at = GatePose::Grasp;
        c.physics.noslip_iterations = 0;
        c.physics.hand_solref = None;
        c.physics.hand_solimp = None;
        if let Some(f) = c.fingers.as_mut() {
            f.distal_force_limit = None;
        }
        let text = serde_json::to_string(&c).unwrap();
        for key in [
            "loads",
            "object_mass",
            "finger_gains",
            "contact_distance",
            "check_every",
            "target_levels",
            "gate_at",
            "noslip_iterations",
            "hand_solref",
            "hand_solimp",
            "distal_force_limit",
        ] {
            assert!(
                !text.contains(key),
                "{p}: {key} written at its default: {text}"
            );
        }
        let back: ValidationConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, c);
    }
}

#[test]
fn bad_option_values_are_refused_naming_the_option() {
    let base = ValidationConfig::for_protocol(Protocol::Force6);
    let cases: Vec<(Box<dyn Fn(&mut ValidationConfig)>, &str)> = vec![
        (
            Box::new(|c| c.criteria.check_every = Some(0.0)),
            "criteria.check_every",
        ),
        (
            Box::new(|c| c.criteria.contact_distance = -0.01),
            "criteria.contact_distance",
        ),
        (
            Box::new(|c| c.stages.target_levels = Some(0)),
            "stages.target_levels",
        ),
        (Box::new(|c| c.object_mass = Some(f64::NAN)), "object_mass"),
        (
            Box::new(|c| c.loads = Loads::ForceOnly { newtons: -1.0 }),
            "loads.force_only.newtons",
        ),
        (
            Box::new(|c| c.finger_kp_scale = 2.0_f64.max(c.finger_kp_scale)),
            "finger_gains",
        ),
    ];
    for (k, (change, name)) in cases.iter().enumerate() {
        let mut c = base.clone();
        if k == cases.len() - 1 {
            c.finger_gains = FingerGains::DexGraspBench;
        }
        change(&mut c);
        let err = c.check().unwrap_err();
        assert!(err.contains(name), "{name}: {err}");
    }
    let mut bim = ValidationConfig::for_protocol(Protocol::Bimangrasp);
    bim.fingers.as_mut().unwrap().distal_force_limit = Some(0.0);
    assert!(bim
        .check()
        .unwrap_err()
        .contains("fingers.distal_force_limit"));
}

#[test]
fn dexgraspbench_finger_gains_and_the_hand_files_force_limits_reach_the_compiled_model() {
    let physics = PhysicsOptions::dexgraspbench();
    let mut scene = Scene::build_mocap(&BOTH, None, &physics).unwrap();
    scene.set_dexgraspbench_fingers().unwrap();
    let m = &scene.model;
    let id = |name: &str| {
        m.name_to_id(
            mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_ACTUATOR,
            name,
        )
        .unwrap()
    };
    let gain = |name: &str| m.actuator_gainprm()[id(name)][0];
    let range = |name: &str| m.actuator_forcerange()[id(name)];
    assert_eq!((gain("rh_A_THJ5"), range("rh_A_THJ5")), (0.4, [-3.0, 3.0]));
    assert_eq!((gain("lh_A_THJ4"), range("lh_A_THJ4")), (1.0, [-2.0, 2.0]));
    assert_eq!((gain("rh_A_THJ2"), range("rh_A_THJ2")), (1.5, [-1.0, 1.0]));
    assert_eq!(
        (gain("rh_A_FFJ2"), gain("lh_A_LFJ1"), gain("rh_A_MFJ3")),
        (0.5, 0.5, 1.0)
    );
    let mut scene = Scene::build_mocap(&BOTH, None, &PhysicsOptions::bimangrasp()).unwrap();
    scene
        .set_finger_drive(1000.0, Some(0.9), Some(0.7245), 0.1, 0.0)
        .unwrap();
    let m = &scene.model;
    let id = |name: &str| {
        m.name_to_id(
            mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_ACTUATOR,
            name,
        )
        .unwrap()
    };
    assert_eq!(m.actuator_forcerange()[id("rh_A_FFJ1")], [-0.7245, 0.7245]);
    assert_eq!(m.actuator_forcerange()[id("rh_A_FFJ2")], [-0.9, 0.9]);
    assert_eq!(m.actuator_forcerange()[id("lh_A_THJ1")], [-0.7245, 0.7245]);
}

#[test]
fn a_fixed_object_mass_makes_every_density_the_same_and_force_only_loads_run_dexgraspbenchs_six_tests(
) {
    let mut c = without_hand_gates(ValidationConfig::for_protocol(Protocol::Force6));
    c.object_mass = Some(0.1);
    c.loads = Loads::ForceOnly { newtons: 1.0 };
    let out = validate(&c, &[5000.0, 500.0]);
    let names: Vec<&str> = out[0].densities[0]
        .tests
        .iter()
        .map(|t| t.test.as_str())
        .collect();
    if !out[0].gated {
        assert_eq!(names, ["-x", "+x", "-y", "+y", "-z", "+z"]);
    }
    for g in &out {
        let (a, b) = (&g.densities[0], &g.densities[1]);
        assert!(
            (a.mass - 0.1).abs() < 1e-9 && (b.mass - 0.1).abs() < 1e-9,
            "{} {}",
            a.mass,
            b.mass
        );
        assert_eq!(
            (a.success, &a.tests),
            (b.success, &b.tests),
            "the same mass gives the same outcome"
        );
        assert_eq!(
            (a.density, b.density),
            (5000.0, 500.0),
            "the columns keep their labels"
        );
    }
}

#[test]
fn checks_during_the_hold_and_a_contact_distance_move_success_the_way_they_should() {
    let base = without_hand_gates(ValidationConfig::for_protocol(Protocol::Gravity6));
    let mut checked = base.clone();
    checked.criteria.check_every = Some(0.2);
    let (plain, strict) = (validate(&base, &[500.0]), validate(&checked, &[500.0]));
    // A check during the hold can only fail a test that would have passed at its end.
    for (p, s) in plain.iter().zip(&strict) {
        assert!(
            !s.densities[0].success || p.densities[0].success,
            "grasp {}: held only with checks",
            p.index
        );
    }
    let bim = without_hand_gates(ValidationConfig::for_protocol(Protocol::Bimangrasp));
    let mut near = bim.clone();
    near.criteria.contact_distance = 0.05;
    let (touching, within) = (validate(&bim, &[500.0]), validate(&near, &[500.0]));
    let held = |o: &[dualgrasp::validate::GraspOutcome]| {
        o.iter().filter(|g| g.densities[0].success).count()
    };
    for (t, w) in touching.iter().zip(&within) {
        assert!(
            !t.densities[0].success || w.densities[0].success,
            "grasp {}: counting near hands as touching lost it",
            t.index
        );
    }
    assert!(held(&within) >= held(&touching));
}

#[test]
fn gating_at_the_pregrasp_measures_the_pregrasp_and_reports_the_grasps_depths() {
    let mut c = ValidationConfig::for_protocol(Protocol::Force6);
    c.penetration.gate_at = GatePose::Pregrasp;
    c.penetration.inter_hand_gate = Some(0.01);
    c.penetration.self_gate = Some(0.01);
    let at_pregrasp = validate(&c, &[500.0]);
    let mut g = c.clone();
    g.penetration.gate_at = GatePose::Grasp;
    let at_grasp = validate(&g, &[500.0]);
    for (a, b) in at_pregrasp.iter().zip(&at_grasp) {
        // The recorded depths are the grasp pose's either way.
        assert_eq!(a.penetration, b.penetration);
    }
}
