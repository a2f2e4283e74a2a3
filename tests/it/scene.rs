//! Tests of the scene builder: two hands plus an object in one MuJoCo model.
use dualgrasp::hand::{Side, OPEN_POSE};
use dualgrasp::object::{ObjectModel, ObjectOptions, Scaling};
use dualgrasp::scene::{
    HandPlacement, Keyframe, PhysicsOptions, Scene, SceneError, SceneObject, OBJECT_BODY,
};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

fn object(name: &str) -> ObjectModel {
    let options = ObjectOptions {
        cache_dir: Some(crate::common::repo_root().join("target/test-cache")),
        ..ObjectOptions::default()
    };
    ObjectModel::load(
        dualgrasp::object::ObjectInput::parse(name),
        name,
        Scaling::Metric,
        &options,
    )
    .unwrap()
}

fn scene(obj: &ObjectModel, rho: f64) -> Scene {
    let pieces = &obj.convex().unwrap().pieces;
    let hands = HandPlacement::facing_pair(obj.bounds.extent().norm() / 2.0);
    let open = Keyframe {
        name: "open".into(),
        joints: vec![OPEN_POSE; 2],
    };
    let so = SceneObject {
        name: &obj.name,
        pieces,
        density: rho,
        position: [0.0; 3],
    };
    Scene::build(&hands, Some(&so), &PhysicsOptions::default(), &[open]).unwrap()
}

fn object_mass(model: &MjModel) -> f64 {
    model.body_mass()[model
        .name_to_id(MjtObjBase::mjOBJ_BODY, OBJECT_BODY)
        .unwrap()]
}

#[test]
fn two_hands_and_an_object_compile_with_every_finger_joint_actuated() {
    let obj = object("can");
    let s = scene(&obj, 1000.0);
    let m = &s.model;
    // Object free joint + 22 finger hinges per hand (hand root joints removed: hands held).
    assert_eq!(m.ffi().njnt, 1 + 44);
    assert_eq!(m.ffi().nq, 7 + 44);
    assert_eq!(m.ffi().nu, 44);
    assert_eq!(m.ffi().nkey, 1);
}

#[test]
fn object_mass_is_density_times_volume() {
    let obj = object("box");
    let volume = obj.mesh.signed_volume();
    for rho in [500.0, 2500.0, 5000.0] {
        let mass = object_mass(&scene(&obj, rho).model);
        let expected = rho * volume;
        assert!(
            (mass - expected).abs() < 0.03 * expected,
            "ρ {rho}: mass {mass} vs ρ·V {expected}"
        );
    }
}

#[test]
fn saved_scene_reloads_to_the_same_model() {
    let obj = object("mug");
    let s = scene(&obj, 1000.0);
    let xml = s.to_xml().unwrap();
    let back = MjModel::from_xml_string(&xml).expect("the saved scene must load in MuJoCo");
    let (a, b) = (s.model.ffi(), back.ffi());
    assert_eq!(
        (a.nbody, a.njnt, a.ngeom, a.nu, a.nkey, a.nmesh),
        (b.nbody, b.njnt, b.ngeom, b.nu, b.nkey, b.nmesh)
    );
    let close = |x: &[[f64; 3]], y: &[[f64; 3]], what: &str| {
        for (i, (p, q)) in x.iter().zip(y).enumerate() {
            for k in 0..3 {
                assert!(
                    (p[k] - q[k]).abs() < 1e-6,
                    "{what}[{i}] differs: {p:?} vs {q:?}"
                );
            }
        }
    };
    close(s.model.body_pos(), back.body_pos(), "body_pos");
    close(s.model.geom_size(), back.geom_size(), "geom_size");
    close(s.model.jnt_axis(), back.jnt_axis(), "jnt_axis");
    assert!((object_mass(&s.model) - object_mass(&back)).abs() < 1e-6);
    let (ka, kb) = (s.model.key_qpos(), back.key_qpos());
    assert_eq!(ka.len(), kb.len());
    for (p, q) in ka.iter().zip(kb.iter()) {
        assert!((p - q).abs() < 1e-9);
    }
}

#[test]
fn hands_in_the_open_pose_touch_neither_the_object_nor_themselves() {
    for name in ["box", "mug"] {
        let obj = object(name);
        let s = scene(&obj, 1000.0);
        let mut data = MjData::new(&s.model);
        data.reset_keyframe(0).unwrap();
        data.forward();
        let contacts: Vec<String> = (0..data.ffi().ncon as usize)
            .map(|i| {
                let c = &data.contact()[i];
                let name = |g: i32| {
                    s.model
                        .id_to_name(MjtObjBase::mjOBJ_GEOM, g as usize)
                        .unwrap_or("?")
                        .to_string()
                };
                format!("{}–{}", name(c.geom[0]), name(c.geom[1]))
            })
            .collect();
        assert!(
            contacts.is_empty(),
            "{name}: contacts at the open pose: {contacts:?}"
        );
    }
}

#[test]
fn stepping_the_scene_under_gravity_stays_finite() {
    let obj = object("ball");
    let s = scene(&obj, 1000.0);
    let mut data = MjData::new(&s.model);
    data.reset_keyframe(0).unwrap();
    for _ in 0..500 {
        data.step();
    }
    assert!(
        data.qpos().iter().all(|v| v.is_finite()),
        "NaN in qpos after 1 s"
    );
    // The hands are held, the ball is free: it has fallen, the fingers hold their targets.
    let (ka, q) = (s.model.key_qpos(), data.qpos());
    assert!(
        q[2] < -0.5 * 9.81 * 0.9 * 0.9,
        "the free ball should fall (z = {})",
        q[2]
    );
    let worst = (7..q.len())
        .map(|i| (q[i] - ka[i]).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.05,
        "finger joints drifted {worst} rad from their targets"
    );
}

#[test]
fn two_hands_of_one_side_are_refused() {
    let mut hands = HandPlacement::facing_pair(0.1);
    hands[0].side = Side::Right;
    let err = Scene::build(&hands, None, &PhysicsOptions::default(), &[])
        .err()
        .unwrap();
    assert!(
        matches!(err, SceneError::DuplicateSide(Side::Right)),
        "{err}"
    );
}

#[test]
fn hands_on_the_benchmarks_dummy_arms_sit_at_their_placements() {
    use dualgrasp::scene::{HandGeometry, Wrists};
    let obj = object("can");
    let pieces = &obj.convex().unwrap().pieces;
    let mut hands = HandPlacement::facing_pair(obj.bounds.extent().norm() / 2.0);
    // A turn about every axis, so that the arm's three hinges all take part.
    hands[0].rotation =
        nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.7, 1.9) * hands[0].rotation;
    let so = SceneObject {
        name: &obj.name,
        pieces,
        density: 1000.0,
        position: [0.0; 3],
    };
    let key = Keyframe {
        name: "open".into(),
        joints: vec![OPEN_POSE; 2],
    };
    let physics = PhysicsOptions {
        wrists: Wrists::Arms,
        hand_geometry: HandGeometry::Dexgraspbench,
        ..PhysicsOptions::dexgraspbench()
    };
    let s = Scene::build(&hands, Some(&so), &physics, &[key]).unwrap();
    let m = &s.model;
    // Six arm joints and six arm actuators per hand on top of the fingers'.
    assert_eq!(m.ffi().njnt, 1 + 2 * (22 + 6));
    assert_eq!(m.ffi().nu, 2 * (22 + 6));
    let mut d = MjData::new(m);
    d.reset_keyframe(0).unwrap();
    d.forward();
    for h in &hands {
        let palm = m
            .name_to_id(MjtObjBase::mjOBJ_BODY, &format!("{}palm", h.side.prefix()))
            .unwrap();
        let p = d.xpos()[palm];
        let q = d.xquat()[palm];
        let got = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        assert!(
            (nalgebra::Vector3::from(p) - h.position).norm() < 1e-9,
            "{:?}: palm at {p:?}, placed at {:?}",
            h.side,
            h.position
        );
        assert!(got.angle_to(&h.rotation) < 1e-9, "{:?}", h.side);
    }
    // Held by their drives at rest: a second of simulation leaves the palms within a
    // millimetre (nothing touches; the arms compensate gravity as the benchmark's).
    for _ in 0..250 {
        d.step();
    }
    for h in &hands {
        let palm = m
            .name_to_id(MjtObjBase::mjOBJ_BODY, &format!("{}palm", h.side.prefix()))
            .unwrap();
        let p = nalgebra::Vector3::from(d.xpos()[palm]);
        assert!(
            (p - h.position).norm() < 1e-3,
            "{:?} drifted to {p:?}",
            h.side
        );
    }
}
