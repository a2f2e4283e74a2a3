//! Tests of the hand module.
use dualgrasp::hand::*;
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common;

/// The mirror through the palm's x = 0 plane.
fn mirror() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0))
}

fn random_joints(hand: &HandModel, rng: &mut ChaCha8Rng) -> [f64; NUM_JOINTS] {
    let mut q = [0.0; NUM_JOINTS];
    for (j, joint) in hand.joints().iter().enumerate() {
        q[j] = rng.random_range(joint.range[0]..=joint.range[1]);
    }
    q
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    loop {
        let v: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.1 && n <= 1.0 {
            return quat_to_matrix(&[v[0] / n, v[1] / n, v[2] / n, v[3] / n]);
        }
    }
}

/// A random pose whose rot6d is *not* orthonormal (scaled columns, a1 component mixed
/// into a2): Gram–Schmidt must still give the rotation.
fn random_pose(hand: &HandModel, rng: &mut ChaCha8Rng) -> HandPose {
    let r = random_rotation(rng);
    let t = Vector3::new(
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.5..0.5),
    );
    let (s1, s2, k) = (
        rng.random_range(0.5..2.0),
        rng.random_range(0.5..2.0),
        rng.random_range(-1.0..1.0),
    );
    let a1 = r.column(0) * s1;
    let a2 = r.column(1) * s2 + r.column(0) * k;
    HandPose {
        translation: t,
        rot6d: [a1.x, a1.y, a1.z, a2.x, a2.y, a2.z],
        joints: random_joints(hand, rng),
    }
}

/// Rotation angle between two rotation matrices (accurate near 0).
fn rotation_error(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let d = a.transpose() * b;
    let s = Vector3::new(
        d[(2, 1)] - d[(1, 2)],
        d[(0, 2)] - d[(2, 0)],
        d[(1, 0)] - d[(0, 1)],
    )
    .norm()
        / 2.0;
    if d.trace() < 1.0 {
        std::f64::consts::PI // far off: do not trust the sine
    } else {
        s.asin()
    }
}

fn mat9(m: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8])
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn id(model: &MjModel, kind: MjtObjBase, name: &str) -> usize {
    model
        .name_to_id(kind, name)
        .unwrap_or_else(|| panic!("no {kind:?} named {name}"))
}

/// Writes `pose` into MuJoCo's qpos (free joint by name, finger joints by name).
fn set_qpos(model: &MjModel, data: &mut MjData<&MjModel>, side: Side, pose: &HandPose) {
    let p = side.prefix();
    let root = id(model, MjtObjBase::mjOBJ_JOINT, &format!("{p}{ROOT_JOINT}"));
    let adr = model.jnt_qposadr()[root] as usize;
    let q = matrix_to_quat(&pose.rotation());
    let qpos = data.qpos_mut();
    qpos[adr..adr + 3].copy_from_slice(pose.translation.as_slice());
    qpos[adr + 3..adr + 7].copy_from_slice(&q);
    for (j, name) in JOINT_NAMES.iter().enumerate() {
        let jid = id(model, MjtObjBase::mjOBJ_JOINT, &format!("{p}{name}"));
        data.qpos_mut()[model.jnt_qposadr()[jid] as usize] = pose.joints[j];
    }
}

#[test]
fn left_file_is_the_generated_mirror_of_the_right_file() {
    let generated =
        mirror_mjcf(mjcf(Side::Right)).expect("right file uses only mirrorable attributes");
    if std::env::var_os("DUALGRASP_WRITE_MODELS").is_some() {
        let path = common::repo_root().join("models").join("left_hand.xml");
        std::fs::write(&path, &generated).unwrap();
        eprintln!("wrote {} (rebuild to embed it)", path.display());
        return;
    }
    assert!(
        generated == mjcf(Side::Left),
        "models/left_hand.xml is stale: run `DUALGRASP_WRITE_MODELS=1 cargo test --release --test it hand::left_file` and rebuild"
    );
    assert!(!generated.contains("rh_"));
    assert!(generated.contains("LEFT hand"));
}

#[test]
fn both_models_load_with_expected_structure() {
    for side in Side::BOTH {
        let hand = HandModel::load(side).unwrap();
        assert_eq!(hand.side(), side);
        assert_eq!(hand.links().len(), NUM_LINKS);
        assert_eq!(hand.joints().len(), NUM_JOINTS);
        assert!(hand.geoms().len() >= 23, "{} geoms", hand.geoms().len());
        for geom in hand.geoms() {
            assert!(
                geom.name.starts_with(side.prefix()),
                "geom `{}` lacks the prefix",
                geom.name
            );
        }
        // Palm first, parents before children, one joint per non-root link.
        assert!(hand.links()[0].parent.is_none());
        for (i, link) in hand.links().iter().enumerate().skip(1) {
            assert!(link.parent.unwrap() < i);
            assert_eq!(hand.joints()[link.joint.unwrap()].link, i);
        }
        // E3M5 limits (spot checks; published values, not fractions of π) and the
        // thumb's five-joint chain.
        let r = hand.joint_ranges();
        #[allow(clippy::approx_constant)]
        let (ffj3_hi, thj5_lo, lfj5_hi) = (1.5708, -1.0472, 0.785398);
        assert!((r[joint_index("FFJ3").unwrap()][1] - ffj3_hi).abs() < 1e-9);
        assert!((r[joint_index("THJ5").unwrap()][0] - thj5_lo).abs() < 1e-9);
        assert!((r[joint_index("LFJ5").unwrap()][1] - lfj5_hi).abs() < 1e-9);
        assert_eq!(hand.chain(link_index("thdistal").unwrap()).len(), 5);
        assert_eq!(hand.chain(link_index("lfdistal").unwrap()).len(), 5);
        assert_eq!(hand.chain(link_index("ffdistal").unwrap()).len(), 4);
        // Named poses within limits.
        for pose in [OPEN_POSE, flexed_pose()] {
            for j in 0..NUM_JOINTS {
                assert!(
                    pose[j] >= r[j][0] && pose[j] <= r[j][1],
                    "{} out of range",
                    JOINT_NAMES[j]
                );
            }
        }
    }
}

#[test]
fn pose_vector_round_trip() {
    let hand = HandModel::load(Side::Right).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pose = random_pose(&hand, &mut rng);
    let v = pose.to_vec();
    assert_eq!(v.len(), POSE_DIM);
    assert_eq!(HandPose::from_slice(&v).unwrap(), pose);
    assert!(HandPose::from_slice(&v[..30]).is_err());
    let r = random_rotation(&mut rng);
    let p = HandPose::from_rotation(Vector3::new(0.1, 0.2, 0.3), &r, OPEN_POSE);
    assert!((p.rotation() - r).norm() < 1e-12);
    assert!(rotation_error(&quat_to_matrix(&matrix_to_quat(&r)), &r) < 1e-12);
}

#[test]
fn forward_kinematics_matches_mujoco() {
    for side in Side::BOTH {
        let hand = HandModel::load(side).unwrap();
        let model = MjModel::from_xml_string(mjcf(side)).unwrap();
        let mut data = MjData::new(&model);
        let bodies: Vec<usize> = LINK_NAMES
            .iter()
            .map(|n| {
                id(
                    &model,
                    MjtObjBase::mjOBJ_BODY,
                    &format!("{}{n}", side.prefix()),
                )
            })
            .collect();
        let mut frames = LinkFrames::new(&hand);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut max_pos, mut max_rot, mut max_axis) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..1000 {
            let pose = random_pose(&hand, &mut rng);
            hand.forward(&pose, &mut frames);
            set_qpos(&model, &mut data, side, &pose);
            data.kinematics();
            for (l, &b) in bodies.iter().enumerate() {
                max_pos = max_pos.max((frames.translation(l) - v3(&data.xpos()[b])).norm());
                max_rot = max_rot.max(rotation_error(frames.rotation(l), &mat9(&data.xmat()[b])));
            }
            for (j, name) in JOINT_NAMES.iter().enumerate() {
                let jid = id(
                    &model,
                    MjtObjBase::mjOBJ_JOINT,
                    &format!("{}{name}", side.prefix()),
                );
                let view = data
                    .joint(model.id_to_name(MjtObjBase::mjOBJ_JOINT, jid).unwrap())
                    .unwrap();
                let v = view.view(&data);
                let axis = Vector3::new(v.xaxis[0], v.xaxis[1], v.xaxis[2]);
                let anchor = Vector3::new(v.xanchor[0], v.xanchor[1], v.xanchor[2]);
                max_axis = max_axis
                    .max((frames.joint_axis(j) - axis).norm())
                    .max((frames.joint_anchor(j) - anchor).norm());
            }
        }
        eprintln!("{side}: FK vs mj_kinematics over 1000 poses: pos {max_pos:.1e} m, rot {max_rot:.1e} rad, axes/anchors {max_axis:.1e}");
        assert!(max_pos < 1e-9, "{side}: position error {max_pos}");
        assert!(max_rot < 1e-9, "{side}: rotation error {max_rot}");
        assert!(
            max_axis < 1e-9,
            "{side}: joint axis/anchor error {max_axis}"
        );
    }
}

#[test]
fn forward_batch_equals_single_forward() {
    let hand = HandModel::load(Side::Left).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let poses: Vec<HandPose> = (0..64).map(|_| random_pose(&hand, &mut rng)).collect();
    let mut batch = vec![LinkFrames::new(&hand); poses.len()];
    hand.forward_batch(&poses, &mut batch);
    let mut one = LinkFrames::new(&hand);
    for (pose, f) in poses.iter().zip(&batch) {
        hand.forward(pose, &mut one);
        for l in 0..NUM_LINKS {
            assert_eq!(one.translation(l), f.translation(l));
            assert_eq!(one.rotation(l), f.rotation(l));
        }
    }
}

fn finite_difference(
    hand: &HandModel,
    pose: &HandPose,
    f: impl Fn(&LinkFrames) -> Vector3<f64>,
) -> [Vector3<f64>; POSE_DIM] {
    let h = 1e-6;
    let x = pose.to_array();
    let mut frames = LinkFrames::new(hand);
    std::array::from_fn(|k| {
        let mut xp = x;
        xp[k] += h;
        hand.forward(&HandPose::from_slice(&xp).unwrap(), &mut frames);
        let fp = f(&frames);
        let mut xm = x;
        xm[k] -= h;
        hand.forward(&HandPose::from_slice(&xm).unwrap(), &mut frames);
        (fp - f(&frames)) / (2.0 * h)
    })
}

#[test]
fn point_and_direction_jacobians_match_finite_differences() {
    for side in Side::BOTH {
        let hand = HandModel::load(side).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut frames = LinkFrames::new(&hand);
        let mut max_err = 0.0f64;
        for _ in 0..20 {
            let pose = random_pose(&hand, &mut rng);
            let link = rng.random_range(0..NUM_LINKS);
            let local = Vector3::new(
                rng.random_range(-0.02..0.02),
                rng.random_range(-0.02..0.02),
                rng.random_range(0.0..0.04),
            );
            let dir = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            hand.forward(&pose, &mut frames);
            let jp = hand.point_jacobian(&frames, link, &local);
            let jn = hand.direction_jacobian(&frames, link, &dir);
            let fdp = finite_difference(&hand, &pose, |f| f.point(link, &local));
            let fdn = finite_difference(&hand, &pose, |f| f.direction(link, &dir));
            for k in 0..POSE_DIM {
                max_err = max_err
                    .max((jp.column(k) - fdp[k]).norm())
                    .max((jn.column(k) - fdn[k]).norm());
            }
            // Columns of joints off the link's chain are exactly zero.
            for j in 0..NUM_JOINTS {
                if !hand.chain(link).contains(&j) {
                    assert_eq!(jp.column(JOINT_OFFSET + j).norm(), 0.0);
                }
            }
        }
        eprintln!("{side}: Jacobian vs central differences: max error {max_err:.1e}");
        assert!(max_err < 1e-7, "{side}: Jacobian error {max_err}");
    }
}

#[test]
fn point_jacobian_matches_mj_jac() {
    for side in Side::BOTH {
        let hand = HandModel::load(side).unwrap();
        let model = MjModel::from_xml_string(mjcf(side)).unwrap();
        let mut data = MjData::new(&model);
        let nv = model.ffi().nv as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut frames = LinkFrames::new(&hand);
        let mut max_err = 0.0f64;
        for _ in 0..50 {
            let pose = random_pose(&hand, &mut rng);
            hand.forward(&pose, &mut frames);
            set_qpos(&model, &mut data, side, &pose);
            data.kinematics();
            data.com_pos(); // mj_jac needs subtree_com, computed by mj_comPos
            for link in [
                link_index("ffdistal").unwrap(),
                link_index("thdistal").unwrap(),
                link_index("lfmiddle").unwrap(),
            ] {
                let local = Vector3::new(0.003, -0.008, 0.02);
                let p = frames.point(link, &local);
                let body = id(
                    &model,
                    MjtObjBase::mjOBJ_BODY,
                    &format!("{}{}", side.prefix(), LINK_NAMES[link]),
                );
                let (jacp, _) = data.jac(true, false, &[p.x, p.y, p.z], body);
                let ours = hand.point_jacobian(&frames, link, &local);
                let root = id(
                    &model,
                    MjtObjBase::mjOBJ_JOINT,
                    &format!("{}{ROOT_JOINT}", side.prefix()),
                );
                let root_dof = model.jnt_dofadr()[root] as usize;
                for row in 0..3 {
                    for c in 0..3 {
                        max_err =
                            max_err.max((jacp[row * nv + root_dof + c] - ours[(row, c)]).abs());
                    }
                    for (j, name) in JOINT_NAMES.iter().enumerate() {
                        let jid = id(
                            &model,
                            MjtObjBase::mjOBJ_JOINT,
                            &format!("{}{name}", side.prefix()),
                        );
                        let dof = model.jnt_dofadr()[jid] as usize;
                        max_err = max_err
                            .max((jacp[row * nv + dof] - ours[(row, JOINT_OFFSET + j)]).abs());
                    }
                }
            }
        }
        eprintln!(
            "{side}: Jacobian vs mj_jac (translation + joint columns): max error {max_err:.1e}"
        );
        assert!(max_err < 1e-9, "{side}: mj_jac mismatch {max_err}");
    }
}

#[test]
fn left_hand_is_the_mirrored_right_hand() {
    let right = HandModel::load(Side::Right).unwrap();
    let left = HandModel::load(Side::Left).unwrap();
    let m = mirror();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut fl, mut fr) = (LinkFrames::new(&left), LinkFrames::new(&right));
    for _ in 0..200 {
        let q = random_joints(&right, &mut rng);
        let pose = HandPose::from_rotation(Vector3::zeros(), &Matrix3::identity(), q);
        left.forward_with_geoms(&pose, &mut fl);
        right.forward_with_geoms(&pose, &mut fr);
        for (l, name) in LINK_NAMES.iter().enumerate() {
            assert!(
                (fl.translation(l) - m * fr.translation(l)).norm() < 1e-12,
                "{name} position"
            );
            assert!(
                (fl.rotation(l) - m * fr.rotation(l) * m).norm() < 1e-12,
                "{name} rotation"
            );
        }
        for (j, name) in JOINT_NAMES.iter().enumerate() {
            assert!(
                (fl.joint_axis(j) + m * fr.joint_axis(j)).norm() < 1e-12,
                "{name} axis"
            );
        }
        // Hand points: candidate k / keypoint k of the left hand mirrors that of the right.
        for (a, b) in left
            .contact_candidates()
            .iter()
            .zip(right.contact_candidates())
        {
            assert_eq!(a.link, b.link);
            assert!(
                (fl.point(a.link, &a.position) - m * fr.point(b.link, &b.position)).norm() < 1e-12
            );
            assert!(
                (fl.direction(a.link, &a.normal) - m * fr.direction(b.link, &b.normal)).norm()
                    < 1e-12
            );
        }
        for (a, b) in left
            .penetration_keypoints()
            .iter()
            .zip(right.penetration_keypoints())
        {
            assert!(
                (fl.point(a.link, &a.position) - m * fr.point(b.link, &b.position)).norm() < 1e-12
            );
        }
        // The collision volumes are mirror images: distances at mirrored points agree.
        for _ in 0..20 {
            let p = Vector3::new(
                rng.random_range(-0.06..0.06),
                rng.random_range(-0.06..0.04),
                rng.random_range(-0.02..0.2),
            );
            let dl = left.signed_distance(&fl, &(m * p)).distance;
            let dr = right.signed_distance(&fr, &p).distance;
            assert!((dl - dr).abs() < 1e-12, "{dl} vs {dr}");
        }
    }
}

/// A link of a Menagerie hand in its palm frame: position, rotation, joint axes.
type MenagerieLink = (Vector3<f64>, Matrix3<f64>, Vec<Vector3<f64>>);

/// Positions (and rotations) of the finger links in the palm frame of a Menagerie hand,
/// its wrist joints at 0.
fn menagerie_links_in_palm(
    path: &std::path::Path,
    side: Side,
    q: &[f64; NUM_JOINTS],
) -> Vec<MenagerieLink> {
    let model = MjModel::from_xml(path).unwrap();
    let mut data = MjData::new(&model);
    let p = side.prefix();
    for (j, name) in JOINT_NAMES.iter().enumerate() {
        let jid = id(&model, MjtObjBase::mjOBJ_JOINT, &format!("{p}{name}"));
        data.qpos_mut()[model.jnt_qposadr()[jid] as usize] = q[j];
    }
    data.kinematics();
    let palm = id(&model, MjtObjBase::mjOBJ_BODY, &format!("{p}palm"));
    let (xp, rp) = (v3(&data.xpos()[palm]), mat9(&data.xmat()[palm]));
    LINK_NAMES
        .iter()
        .map(|n| {
            let b = id(&model, MjtObjBase::mjOBJ_BODY, &format!("{p}{n}"));
            let axes = (0..model.body_jntnum()[b] as usize)
                .map(|k| {
                    let jid = model.body_jntadr()[b] as usize + k;
                    rp.transpose() * mat9(&data.xmat()[b]) * v3(&model.jnt_axis()[jid])
                })
                .collect();
            (
                rp.transpose() * (v3(&data.xpos()[b]) - xp),
                rp.transpose() * mat9(&data.xmat()[b]),
                axes,
            )
        })
        .collect()
}

#[test]
fn kinematics_agree_with_menagerie_shadow_hand() {
    let Some(assets) = common::shared_assets() else {
        return;
    };
    for side in Side::BOTH {
        let path = assets
            .join("shadow_hand_menagerie")
            .join(format!("{}_hand.xml", side.name()));
        if !path.is_file() {
            eprintln!("skipped: {} not found", path.display());
            return;
        }
        let hand = HandModel::load(side).unwrap();
        let mut frames = LinkFrames::new(&hand);
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let mut differing_rot = std::collections::BTreeSet::new();
        let mut differing_local_axis = std::collections::BTreeSet::new();
        for trial in 0..30 {
            let q = if trial == 0 {
                [0.0; NUM_JOINTS]
            } else {
                random_joints(&hand, &mut rng)
            };
            hand.forward(
                &HandPose::from_rotation(Vector3::zeros(), &Matrix3::identity(), q),
                &mut frames,
            );
            let theirs = menagerie_links_in_palm(&path, side, &q);
            for (l, (pos, rot, axes)) in theirs.iter().enumerate() {
                let err = (frames.translation(l) - pos).norm();
                assert!(
                    err < 1e-6,
                    "{side} {}: position differs from the Menagerie by {err} m",
                    LINK_NAMES[l]
                );
                if rotation_error(frames.rotation(l), rot) > 1e-6 {
                    differing_rot.insert(LINK_NAMES[l]);
                }
                if let Some(j) = hand.links()[l].joint {
                    // The joint's axis line in the palm frame must agree (same motion for
                    // the same angle); its expression in the local frame may differ.
                    let ours = frames.joint_axis(j);
                    assert_eq!(axes.len(), 1);
                    assert!(
                        (ours - axes[0]).norm() < 1e-6,
                        "{side} {}: axis {ours:?} vs {:?}",
                        JOINT_NAMES[j],
                        axes[0]
                    );
                    if (hand.joints()[j].axis - rot.transpose() * axes[0]).norm() > 1e-6 {
                        differing_local_axis.insert(JOINT_NAMES[j]);
                    }
                }
            }
        }
        eprintln!(
            "{side}: link positions and joint axes agree with the Menagerie; link frames rotated differently: {differing_rot:?}; \
             joints whose local axis is written differently: {differing_local_axis:?}"
        );
        match side {
            Side::Right => assert!(
                differing_rot.is_empty(),
                "right hand frames differ: {differing_rot:?}"
            ),
            // The Menagerie's left thumb frames are turned 180° about z (same motion).
            Side::Left => assert!(
                differing_rot.iter().all(|n| n.starts_with("th")),
                "left frames differ: {differing_rot:?}"
            ),
        }
    }
}

fn contacts_at(side: Side, joints: &[f64; NUM_JOINTS]) -> Vec<String> {
    let model = MjModel::from_xml_string(mjcf(side)).unwrap();
    let mut data = MjData::new(&model);
    set_qpos(
        &model,
        &mut data,
        side,
        &HandPose::from_rotation(Vector3::new(0.0, 0.0, 0.5), &Matrix3::identity(), *joints),
    );
    data.forward();
    data.contact()
        .iter()
        .map(|c| {
            let name = |g: i32| {
                model
                    .id_to_name(MjtObjBase::mjOBJ_GEOM, g as usize)
                    .unwrap_or("?")
                    .to_string()
            };
            format!("{} - {} ({:.4})", name(c.geom[0]), name(c.geom[1]), c.dist)
        })
        .collect()
}

#[test]
fn no_self_contact_at_named_poses() {
    for side in Side::BOTH {
        let hand = HandModel::load(side).unwrap();
        let mut frames = LinkFrames::new(&hand);
        for (name, q) in [
            ("zero", [0.0; NUM_JOINTS]),
            ("open", OPEN_POSE),
            ("flexed", flexed_pose()),
        ] {
            let contacts = contacts_at(side, &q);
            assert!(
                contacts.is_empty(),
                "{side} {name} pose has self-contacts: {contacts:?}"
            );
            hand.forward(
                &HandPose::from_rotation(Vector3::zeros(), &Matrix3::identity(), q),
                &mut frames,
            );
            let e = hand.self_penetration(&frames, None);
            assert_eq!(e, 0.0, "{side} {name} pose: keypoint self-penetration {e}");
        }
    }
}

#[test]
fn actuators_drive_the_22_joints_and_hold_a_pose_stably() {
    for side in Side::BOTH {
        let p = side.prefix();
        let xml = mjcf(side).replacen(
            "<compiler angle=\"radian\" autolimits=\"true\"/>",
            "<compiler angle=\"radian\" autolimits=\"true\"/>\n  <option timestep=\"0.004\" gravity=\"0 0 0\" integrator=\"implicitfast\"/>",
            1,
        );
        let model = MjModel::from_xml_string(&xml).unwrap();
        assert_eq!(model.ffi().nu, 22);
        let mut data = MjData::new(&model);
        for (j, name) in JOINT_NAMES.iter().enumerate() {
            let a = id(&model, MjtObjBase::mjOBJ_ACTUATOR, &format!("{p}A_{name}"));
            let jid = id(&model, MjtObjBase::mjOBJ_JOINT, &format!("{p}{name}"));
            assert_eq!(
                model.actuator_trnid()[a][0] as usize,
                jid,
                "{p}A_{name} drives the wrong joint"
            );
            assert_eq!(
                model.actuator_ctrlrange()[a],
                model.jnt_range()[jid],
                "{p}A_{name} ctrlrange"
            );
            assert!(model.actuator_gainprm()[a][0] > 0.0);
            data.ctrl_mut()[a] = flexed_pose()[j];
            let _ = j;
        }
        for _ in 0..500 {
            data.step();
        }
        for (j, name) in JOINT_NAMES.iter().enumerate() {
            let jid = id(&model, MjtObjBase::mjOBJ_JOINT, &format!("{p}{name}"));
            let q = data.qpos()[model.jnt_qposadr()[jid] as usize];
            assert!(q.is_finite());
            assert!(
                (q - flexed_pose()[j]).abs() < 0.02,
                "{side} {name}: {q} vs target {}",
                flexed_pose()[j]
            );
        }
        // Finger joints at rest (the free palm may keep turning slowly: joint armature is
        // an inertia without reaction on the palm, so angular momentum is not conserved).
        for name in JOINT_NAMES {
            let jid = id(&model, MjtObjBase::mjOBJ_JOINT, &format!("{p}{name}"));
            let v = data.qvel()[model.jnt_dofadr()[jid] as usize];
            assert!(
                v.abs() < 1e-3,
                "{side} {name}: still moving at {v} rad/s after 2 s"
            );
        }
    }
}

#[test]
fn contact_candidates_are_140_on_the_palmar_side() {
    for side in Side::BOTH {
        let hand = HandModel::load(side).unwrap();
        let cands = hand.contact_candidates();
        assert_eq!(cands.len(), 140);
        let mut per_link = [0usize; NUM_LINKS];
        let mut frames = LinkFrames::new(&hand);
        hand.forward_with_geoms(&HandPose::default(), &mut frames);
        for c in cands {
            per_link[c.link] += 1;
            let j = hand.links()[c.link].joint.unwrap();
            let axis = hand.joints()[j].axis;
            let palmar = axis.cross(&Vector3::z()).normalize();
            assert!(
                c.normal.dot(&palmar) > 0.5,
                "{side} {}: normal {:?} not palmar",
                LINK_NAMES[c.link],
                c.normal
            );
            // Flexing the link's own joint moves the point along its normal.
            let motion = axis.cross(&(c.position - hand.joints()[j].anchor));
            assert!(
                motion.dot(&c.normal) > 0.0,
                "{side} {}: flexion moves the point away",
                LINK_NAMES[c.link]
            );
            // On the surface of the hand.
            let hit = hand.signed_distance(&frames, &frames.point(c.link, &c.position));
            let d = hit.distance;
            assert!(
                d.abs() < 1e-9,
                "{side} {}: candidate {:?} off the surface by {d} (in {})",
                LINK_NAMES[c.link],
                c.position,
                hand.geoms()[hit.geom].name
            );
            assert!((c.normal.norm() - 1.0).abs() < 1e-12);
        }
        let used: Vec<_> = per_link
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .collect();
        assert_eq!(used.len(), 14);
        assert!(used.iter().all(|(_, n)| **n == 10));
        // Finger phalanges face −y of the palm at the zero pose.
        for c in cands
            .iter()
            .filter(|c| !LINK_NAMES[c.link].starts_with("th"))
        {
            assert!(frames.direction(c.link, &c.normal).y < -0.5);
        }
    }
}

#[test]
fn keypoints_and_self_penetration_gradient() {
    let hand = HandModel::load(Side::Right).unwrap();
    assert_eq!(hand.penetration_keypoints().len(), 19);
    assert!(hand
        .penetration_keypoints()
        .iter()
        .all(|k| k.radius == SELF_PENETRATION_RADIUS));
    // First and middle finger pressed together, fingers curled into the palm.
    let mut q = OPEN_POSE;
    q[joint_index("FFJ4").unwrap()] = 0.349;
    q[joint_index("MFJ4").unwrap()] = -0.349;
    q[joint_index("RFJ3").unwrap()] = 1.5;
    q[joint_index("RFJ2").unwrap()] = 1.5;
    let pose = HandPose::from_rotation(
        Vector3::new(0.1, 0.0, 0.0),
        &random_rotation(&mut ChaCha8Rng::seed_from_u64(2)),
        q,
    );
    let mut frames = LinkFrames::new(&hand);
    hand.forward(&pose, &mut frames);
    let mut grad = [0.0; POSE_DIM];
    let e = hand.self_penetration(&frames, Some(&mut grad));
    assert!(e > 0.0, "the pose should self-penetrate");
    let h = 1e-7;
    let x = pose.to_array();
    for k in 0..POSE_DIM {
        let (mut xp, mut xm) = (x, x);
        xp[k] += h;
        xm[k] -= h;
        hand.forward(&HandPose::from_slice(&xp).unwrap(), &mut frames);
        let ep = hand.self_penetration(&frames, None);
        hand.forward(&HandPose::from_slice(&xm).unwrap(), &mut frames);
        let em = hand.self_penetration(&frames, None);
        let fd = (ep - em) / (2.0 * h);
        assert!(
            (fd - grad[k]).abs() < 1e-5,
            "component {k}: {} vs fd {fd}",
            grad[k]
        );
    }
}

#[test]
fn surface_points_are_deterministic_and_on_the_surface() {
    let hand = HandModel::load(Side::Left).unwrap();
    let a = hand.surface_points(500);
    assert_eq!(a, hand.surface_points(500));
    assert_eq!(a.len(), 500);
    let mut frames = LinkFrames::new(&hand);
    hand.forward_with_geoms(&HandPose::default(), &mut frames);
    let mut links = std::collections::BTreeSet::new();
    for p in &a {
        links.insert(p.link);
        let w = frames.point(p.link, &p.position);
        // On its own geom's surface, and not inside another geom of its link.
        let on = hand
            .geoms()
            .iter()
            .enumerate()
            .filter(|(_, g)| g.link == p.link)
            .map(|(g, _)| hand.geom_signed_distance(&frames, g, &w).0);
        let min = on.fold(f64::INFINITY, f64::min);
        assert!(
            min.abs() < 1e-9,
            "surface point off its link's surface by {min}"
        );
        assert!((p.normal.norm() - 1.0).abs() < 1e-12);
    }
    assert!(
        links.len() >= 20,
        "samples cover only {} links",
        links.len()
    );
}

#[test]
fn signed_distance_matches_brute_force_and_finite_differences() {
    let hand = HandModel::load(Side::Right).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let pose = HandPose {
        translation: Vector3::new(0.05, -0.02, 0.1),
        ..random_pose(&hand, &mut rng)
    };
    let mut frames = LinkFrames::new(&hand);
    hand.forward_with_geoms(&pose, &mut frames);
    // Dense samples of every geom's surface (not filtered), in the world.
    let samples: Vec<Vector3<f64>> = {
        let mut out = Vec::new();
        for p in hand.surface_points(150_000) {
            out.push(frames.point(p.link, &p.position));
        }
        out
    };
    let centre = frames.translation(0) + frames.rotation(0) * Vector3::new(0.0, -0.01, 0.08);
    let (mut n_in, mut n_out) = (0, 0);
    for _ in 0..400 {
        let off = Vector3::new(
            rng.random_range(-0.09..0.09),
            rng.random_range(-0.09..0.09),
            rng.random_range(-0.12..0.12),
        );
        let p = centre + frames.rotation(0) * off;
        let hit = hand.signed_distance(&frames, &p);
        // Culling changes nothing: equal to the minimum over all geoms.
        let brute = (0..hand.geoms().len())
            .map(|g| hand.geom_signed_distance(&frames, g, &p).0)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (hit.distance - brute).abs() < 1e-15,
            "culled {} vs brute {brute}",
            hit.distance
        );
        assert_eq!(
            hand.geom_signed_distance(&frames, hit.geom, &p).0,
            hit.distance
        );
        assert_eq!(hand.geoms()[hit.geom].link, hit.link);
        // Below-cutoff query agrees.
        match hand.signed_distance_below(&frames, &p, 0.0) {
            Some(h) => assert!(hit.distance < 0.0 && h.distance == hit.distance),
            None => assert!(hit.distance >= 0.0),
        }
        if hit.distance > 0.0 {
            n_out += 1;
            // Outside: the nearest surface sample is at the distance (within sampling).
            let nearest = samples
                .iter()
                .map(|s| (s - p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest >= hit.distance - 1e-12 && nearest <= hit.distance + 1.5e-3,
                "sdf {} vs nearest sample {nearest}",
                hit.distance
            );
        } else {
            n_in += 1;
        }
        // Gradient with respect to the point.
        let h = 1e-7;
        let mut fd = Vector3::zeros();
        let mut smooth = true;
        for k in 0..3 {
            let (mut pp, mut pm) = (p, p);
            pp[k] += h;
            pm[k] -= h;
            let (a, b) = (
                hand.signed_distance(&frames, &pp),
                hand.signed_distance(&frames, &pm),
            );
            smooth &= a.geom == hit.geom && b.geom == hit.geom;
            fd[k] = (a.distance - b.distance) / (2.0 * h);
        }
        if smooth {
            assert!(
                (fd - hit.gradient).norm() < 1e-5,
                "point gradient {:?} vs fd {fd:?}",
                hit.gradient
            );
        }
        assert!((hit.gradient.norm() - 1.0).abs() < 1e-9);
        // Gradient with respect to the pose, the point fixed in the world.
        let mut grad = [0.0; POSE_DIM];
        hand.accumulate_distance_gradient(&frames, &hit, &p, 1.0, &mut grad);
        let x = pose.to_array();
        let mut f2 = LinkFrames::new(&hand);
        for k in 0..POSE_DIM {
            let hq = 1e-7;
            let (mut xp, mut xm) = (x, x);
            xp[k] += hq;
            xm[k] -= hq;
            hand.forward_with_geoms(&HandPose::from_slice(&xp).unwrap(), &mut f2);
            let a = hand.signed_distance(&f2, &p);
            hand.forward_with_geoms(&HandPose::from_slice(&xm).unwrap(), &mut f2);
            let b = hand.signed_distance(&f2, &p);
            if a.geom != hit.geom || b.geom != hit.geom {
                continue;
            }
            let fdq = (a.distance - b.distance) / (2.0 * hq);
            assert!(
                (fdq - grad[k]).abs() < 1e-5,
                "pose component {k}: {} vs fd {fdq}",
                grad[k]
            );
        }
    }
    eprintln!("signed distance: {n_in} points inside, {n_out} outside");
    assert!(n_in >= 5 && n_out >= 100, "{n_in} inside, {n_out} outside");
}
