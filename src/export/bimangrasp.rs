//! BimanGrasp-Dataset's grasp files: `<object>.npy`, a list (1-d object array) of dicts, one
//! per grasp, as its `visualize_dataset.py` reads them (`np.load(path, allow_pickle=True)[i]`):
//! - `qpos_left`, `qpos_right`: dicts of `WRJTx`, `WRJTy`, `WRJTz` (the palm's position in the
//!   object frame, metres), `WRJRx`, `WRJRy`, `WRJRz` (its rotation as transforms3d's default
//!   Euler angles, static axes x-y-z: R = Rz(WRJRz)·Ry(WRJRy)·Rx(WRJRx)) and the 22 joints
//!   `robot0:FFJ3` … `robot0:THJ0`;
//! - `scale`: the factor the object's `coacd/decomposed.obj` is multiplied by;
//! - `pregrasp_qpos_left`, `pregrasp_qpos_right`, `squeeze_qpos_left`, `squeeze_qpos_right`:
//!   the same dicts at the grasp's own pregrasp and squeeze finger angles
//!   ([`crate::optimize::closing`]; 0.9 × and 1.1 × the grasp's for a record written before
//!   grasps carried them), for validators that close the hand;
//! - beside them (ignored by their loader): `energy` (our final total energy), `hands`
//!   (`both`, `left`, `right`) and `index` (the grasp's index in our batch).
//!
//! Their hand's root body is the palm, in the Shadow palm frame as ours, so WRJT/WRJR are our
//! palm pose moved into their object frame ([`super::ExportedObject`]). Their joints are the
//! older Shadow model's: named one lower (their FFJ3 is the E3M5 FFJ4, …, their THJ0 our
//! THJ1) and, where their MJCF's axis is the opposite of ours, of opposite sign
//! ([`JOINTS`]). Their left hand file has the right hand's kinematics and their hand model
//! negates its joint ranges: their left hand is the right one with every joint negated,
//! which mirrors the fingers' flexion through the palm's y = 0 plane (palm towards +y, thumb
//! still towards +x), where ours is the mirror through x = 0. So the left hand's joints are
//! exported negated ([`joint_sign`]) and its palm frame turned half a turn about z
//! ([`palm_frame`]): the same palm, fingers at the same places for the flexion joints. For
//! the joints about the palm's y axis (the abductions, their THJ1 and THJ0) a negation is
//! not a mirror through y = 0, so their left hand spreads those the other way from a true
//! mirror image; that is their convention, kept as it is.
use std::path::Path;

use anyhow::Context as _;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_pickle::Value;

use super::npy;
use super::ExportedObject;
use crate::hand::{HandPose, Side, NUM_JOINTS};
use crate::run::record::OptimizeResult;

/// Their name and sign for each of our joints, in [`crate::hand::JOINT_NAMES`] order:
/// their value = sign × ours. The signs compare the joint axes of BimanGrasp's
/// `right_shadow_hand_wrist_free.xml` with ours at the zero pose: the first and middle
/// finger's abduction (their axis +y, ours −y) and the thumb's two distal joints (their +y,
/// ours −y) are flipped.
pub const JOINTS: [(&str, f64); NUM_JOINTS] = [
    ("robot0:FFJ3", -1.0),
    ("robot0:FFJ2", 1.0),
    ("robot0:FFJ1", 1.0),
    ("robot0:FFJ0", 1.0),
    ("robot0:MFJ3", -1.0),
    ("robot0:MFJ2", 1.0),
    ("robot0:MFJ1", 1.0),
    ("robot0:MFJ0", 1.0),
    ("robot0:RFJ3", 1.0),
    ("robot0:RFJ2", 1.0),
    ("robot0:RFJ1", 1.0),
    ("robot0:RFJ0", 1.0),
    ("robot0:LFJ4", 1.0),
    ("robot0:LFJ3", 1.0),
    ("robot0:LFJ2", 1.0),
    ("robot0:LFJ1", 1.0),
    ("robot0:LFJ0", 1.0),
    ("robot0:THJ4", 1.0),
    ("robot0:THJ3", 1.0),
    ("robot0:THJ2", 1.0),
    ("robot0:THJ1", -1.0),
    ("robot0:THJ0", -1.0),
];

/// The translation keys.
pub const TRANSLATION: [&str; 3] = ["WRJTx", "WRJTy", "WRJTz"];
/// The rotation keys (static x-y-z Euler angles).
pub const ROTATION: [&str; 3] = ["WRJRx", "WRJRy", "WRJRz"];

/// Static x-y-z Euler angles of `r` (transforms3d's `mat2euler(r, 'sxyz')`).
pub fn euler_sxyz(r: &Matrix3<f64>) -> [f64; 3] {
    let (x, y, z) = Rotation3::from_matrix_unchecked(*r).euler_angles();
    [x, y, z]
}

/// The rotation of static x-y-z Euler angles (transforms3d's `euler2mat(x, y, z)`).
pub fn from_euler_sxyz(a: &[f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(a[0], a[1], a[2]).into_inner()
}

/// Their palm frame of our `side` hand's palm rotation `r`: the right hand's is ours; their
/// left hand is the right hand's file with every joint negated, i.e. mirrored through the
/// palm's y = 0 plane where ours is mirrored through x = 0, so their left palm frame is ours
/// turned half a turn about z: `r·Rz(π)`.
pub fn palm_frame(side: Side, r: &Matrix3<f64>) -> Matrix3<f64> {
    match side {
        Side::Right => *r,
        Side::Left => r * Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0)),
    }
}

/// Their value of our joint `j` of the `side` hand: sign × ours for the right hand, the
/// opposite for the left (their loader negates the left hand's joint ranges).
pub fn joint_sign(side: Side, j: usize) -> f64 {
    match side {
        Side::Right => JOINTS[j].1,
        Side::Left => -JOINTS[j].1,
    }
}

/// One hand's `qpos` dict.
pub fn qpos(side: Side, pose: &HandPose, frame: &ExportedObject) -> Value {
    let (r, t) = frame.to_theirs(pose);
    let e = euler_sxyz(&palm_frame(side, &r));
    let mut entries: Vec<(String, Value)> = Vec::new();
    entries.extend(
        TRANSLATION
            .iter()
            .zip(t.iter())
            .map(|(k, v)| (k.to_string(), Value::F64(*v))),
    );
    entries.extend(
        ROTATION
            .iter()
            .zip(e)
            .map(|(k, v)| (k.to_string(), Value::F64(v))),
    );
    entries.extend(
        JOINTS
            .iter()
            .zip(pose.joints)
            .enumerate()
            .map(|(j, ((k, _), q))| (k.to_string(), Value::F64(joint_sign(side, j) * q))),
    );
    npy::dict(entries)
}

/// Our pose of a `qpos` dict read back.
pub fn pose_of(side: Side, qpos: &Value, frame: &ExportedObject) -> anyhow::Result<HandPose> {
    let f = |k: &str| npy::get(qpos, k).and_then(npy::as_f64);
    let t = Vector3::new(f(TRANSLATION[0])?, f(TRANSLATION[1])?, f(TRANSLATION[2])?);
    // The half turn about z is its own inverse.
    let r = palm_frame(
        side,
        &from_euler_sxyz(&[f(ROTATION[0])?, f(ROTATION[1])?, f(ROTATION[2])?]),
    );
    let mut joints = [0.0; NUM_JOINTS];
    for (j, (k, _)) in JOINTS.iter().enumerate() {
        joints[j] = joint_sign(side, j) * f(k)?;
    }
    Ok(frame.to_ours(&r, &t, joints))
}

/// Writes the grasps of `result` to `path`; returns the number of grasps.
pub fn write(
    path: &Path,
    result: &OptimizeResult,
    frame: &ExportedObject,
) -> anyhow::Result<(usize, usize)> {
    let mut scaled = 0;
    let mut entries = Vec::with_capacity(result.grasps.len());
    for g in &result.grasps {
        let poses = g.poses().with_context(|| format!("grasp {}", g.index))?;
        let (closing, own) = g
            .closing_or_scaled()
            .with_context(|| format!("grasp {}", g.index))?;
        scaled += usize::from(!own);
        let at = |side: Side, joints: &[f64; NUM_JOINTS]| {
            let mut p = poses[side];
            p.joints = *joints;
            qpos(side, &p, frame)
        };
        entries.push(npy::dict([
            (
                "qpos_left".to_string(),
                qpos(Side::Left, &poses.left, frame),
            ),
            (
                "qpos_right".to_string(),
                qpos(Side::Right, &poses.right, frame),
            ),
            (
                "pregrasp_qpos_left".to_string(),
                at(Side::Left, &closing.pregrasp.left),
            ),
            (
                "pregrasp_qpos_right".to_string(),
                at(Side::Right, &closing.pregrasp.right),
            ),
            (
                "squeeze_qpos_left".to_string(),
                at(Side::Left, &closing.squeeze.left),
            ),
            (
                "squeeze_qpos_right".to_string(),
                at(Side::Right, &closing.squeeze.right),
            ),
            ("scale".to_string(), Value::F64(frame.scale)),
            ("energy".to_string(), Value::F64(g.energy.total)),
            (
                "hands".to_string(),
                Value::String(super::hands_name(g.hands).into()),
            ),
            ("index".to_string(), Value::I64(g.index as i64)),
        ]));
    }
    let n = entries.len();
    npy::write(path, &[n as u64], &Value::List(entries))?;
    Ok((n, scaled))
}

/// One grasp read back: our left and right poses and the scale.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedGrasp {
    pub left: HandPose,
    pub right: HandPose,
    pub scale: f64,
}

/// Reads a BimanGrasp grasp file into our poses, in the object frame of `frame`.
pub fn read(path: &Path, frame: &ExportedObject) -> anyhow::Result<Vec<ImportedGrasp>> {
    let (_, value) = npy::read(path)?;
    let Value::List(entries) = value else {
        anyhow::bail!("{}: expected a list of grasp dicts", path.display());
    };
    entries
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let grasp = || -> anyhow::Result<ImportedGrasp> {
                Ok(ImportedGrasp {
                    left: pose_of(Side::Left, npy::get(e, "qpos_left")?, frame)?,
                    right: pose_of(Side::Right, npy::get(e, "qpos_right")?, frame)?,
                    scale: npy::as_f64(npy::get(e, "scale")?)?,
                })
            };
            grasp().with_context(|| format!("{}: grasp {i}", path.display()))
        })
        .collect()
}

/// Writes the object in BimanGrasp's and DexGraspNet's layout: `coacd/decomposed.obj`, its
/// pieces `coacd/coacd_convex_piece_K.obj` and `coacd/coacd.urdf` listing them, all in file
/// coordinates (the grasp files' `scale` multiplies them).
pub fn write_object(
    folder: &Path,
    name: &str,
    mesh: &crate::object::Mesh,
    pieces: &[crate::object::Mesh],
) -> anyhow::Result<()> {
    let coacd = folder.join("coacd");
    npy::write_obj(&coacd.join("decomposed.obj"), mesh)?;
    let files: Vec<String> = (0..pieces.len())
        .map(|k| format!("coacd_convex_piece_{k}.obj"))
        .collect();
    for (p, f) in pieces.iter().zip(&files) {
        npy::write_obj(&coacd.join(f), p)?;
    }
    crate::files::write_atomically(
        &coacd.join(crate::object::urdf::URDF_FILE),
        super::object_urdf(name, "decomposed.obj", &files).as_bytes(),
    )?;
    Ok(())
}
