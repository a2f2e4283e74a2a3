//! BimanGrasp-Dataset's grasp files: `<object>.npy`, a list (1-d object array) of dicts, one
//! per grasp, as its `visualize_dataset.py` reads them (`np.load(path, allow_pickle=True)[i]`):
//! - `qpos_left`, `qpos_right`: dicts of `WRJTx`, `WRJTy`, `WRJTz` (the palm's position in the
//!   object frame, metres), `WRJRx`, `WRJRy`, `WRJRz` (its rotation as transforms3d's default
//!   Euler angles, static axes x-y-z: R = Rz(WRJRz)·Ry(WRJRy)·Rx(WRJRx)) and the 22 joints
//!   `robot0:FFJ3` … `robot0:THJ0`;
//! - `scale`: the factor the object's `coacd/decomposed.obj` is multiplied by;
//! - beside them (ignored by their loader): `energy` (our final total energy), `hands`
//!   (`both`, `left`, `right`) and `index` (the grasp's index in our batch).
//!
//! Their hand's root body is the palm, in the Shadow palm frame as ours, so WRJT/WRJR are our
//! palm pose moved into their object frame ([`super::ExportedObject`]). Their joints are the
//! older Shadow model's: named one lower (their FFJ3 is the E3M5 FFJ4, …, their THJ0 our
//! THJ1) and, where their MJCF's axis is the opposite of ours, of opposite sign
//! ([`JOINTS`]). Both of their hand files share the right hand's axes, so the same signs
//! hold for the left hand (ours is the mirror image of the right, joint for joint).
use std::path::Path;

use anyhow::Context as _;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_pickle::Value;

use super::npy;
use super::ExportedObject;
use crate::hand::{HandPose, NUM_JOINTS};
use crate::optimize::OptimizeResult;

/// Their name and sign for each of our joints, in [`crate::hand::JOINT_NAMES`] order:
/// their value = sign × ours. The signs compare the joint axes of BimanGrasp's
/// `right_shadow_hand_wrist_free.xml` with ours at the zero pose: the first and middle
/// finger's abduction (their axis +y, ours −y) and the thumb's two distal joints (their +y,
/// ours −y) are flipped.
pub const JOINTS: [(&str, f64); NUM_JOINTS] = [
    ("robot0:FFJ3", -1.0), ("robot0:FFJ2", 1.0), ("robot0:FFJ1", 1.0), ("robot0:FFJ0", 1.0),
    ("robot0:MFJ3", -1.0), ("robot0:MFJ2", 1.0), ("robot0:MFJ1", 1.0), ("robot0:MFJ0", 1.0),
    ("robot0:RFJ3", 1.0), ("robot0:RFJ2", 1.0), ("robot0:RFJ1", 1.0), ("robot0:RFJ0", 1.0),
    ("robot0:LFJ4", 1.0), ("robot0:LFJ3", 1.0), ("robot0:LFJ2", 1.0), ("robot0:LFJ1", 1.0), ("robot0:LFJ0", 1.0),
    ("robot0:THJ4", 1.0), ("robot0:THJ3", 1.0), ("robot0:THJ2", 1.0), ("robot0:THJ1", -1.0), ("robot0:THJ0", -1.0),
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

/// One hand's `qpos` dict.
pub fn qpos(pose: &HandPose, frame: &ExportedObject) -> Value {
    let (r, t) = frame.to_theirs(pose);
    let e = euler_sxyz(&r);
    let mut entries: Vec<(String, Value)> = Vec::new();
    entries.extend(TRANSLATION.iter().zip(t.iter()).map(|(k, v)| (k.to_string(), Value::F64(*v))));
    entries.extend(ROTATION.iter().zip(e).map(|(k, v)| (k.to_string(), Value::F64(v))));
    entries.extend(JOINTS.iter().zip(pose.joints).map(|((k, sign), q)| (k.to_string(), Value::F64(sign * q))));
    npy::dict(entries)
}

/// Our pose of a `qpos` dict read back.
pub fn pose_of(qpos: &Value, frame: &ExportedObject) -> anyhow::Result<HandPose> {
    let f = |k: &str| npy::get(qpos, k).and_then(npy::as_f64);
    let t = Vector3::new(f(TRANSLATION[0])?, f(TRANSLATION[1])?, f(TRANSLATION[2])?);
    let r = from_euler_sxyz(&[f(ROTATION[0])?, f(ROTATION[1])?, f(ROTATION[2])?]);
    let mut joints = [0.0; NUM_JOINTS];
    for (j, (k, sign)) in JOINTS.iter().enumerate() {
        joints[j] = sign * f(k)?;
    }
    Ok(frame.to_ours(&r, &t, joints))
}

/// Writes the grasps of `result` to `path`; returns the number of grasps.
pub fn write(path: &Path, result: &OptimizeResult, frame: &ExportedObject) -> anyhow::Result<usize> {
    let entries: Vec<Value> = result
        .grasps
        .iter()
        .map(|g| {
            let poses = g.poses();
            npy::dict([
                ("qpos_left".to_string(), qpos(&poses.left, frame)),
                ("qpos_right".to_string(), qpos(&poses.right, frame)),
                ("scale".to_string(), Value::F64(frame.scale)),
                ("energy".to_string(), Value::F64(g.energy.total)),
                ("hands".to_string(), Value::String(super::hands_name(g.hands).into())),
                ("index".to_string(), Value::I64(g.index as i64)),
            ])
        })
        .collect();
    let n = entries.len();
    npy::write(path, &[n as u64], &Value::List(entries))?;
    Ok(n)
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
                    left: pose_of(npy::get(e, "qpos_left")?, frame)?,
                    right: pose_of(npy::get(e, "qpos_right")?, frame)?,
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
pub fn write_object(folder: &Path, name: &str, mesh: &crate::object::Mesh, pieces: &[crate::object::Mesh]) -> anyhow::Result<()> {
    let coacd = folder.join("coacd");
    npy::write_obj(&coacd.join("decomposed.obj"), mesh)?;
    let files: Vec<String> = (0..pieces.len()).map(|k| format!("coacd_convex_piece_{k}.obj")).collect();
    for (p, f) in pieces.iter().zip(&files) {
        npy::write_obj(&coacd.join(f), p)?;
    }
    crate::files::write_atomically(&coacd.join(crate::object::urdf::URDF_FILE), super::object_urdf(name, "decomposed.obj", &files).as_bytes())?;
    Ok(())
}
