//! DexGraspBench / BimanDexGraspBench grasp files: one `.npy` per grasp holding a dict, as
//! its evaluator reads them (`np.load(path, allow_pickle=True).item()`):
//! - `obj_path`: the object folder (`urdf/coacd.urdf` with its pieces in `urdf/meshes/*.obj`,
//!   `mesh/simplified.obj`, `info/simplified.json` with `mass`, `density`, `scale`);
//! - `obj_scale`: the factor its meshes are multiplied by; `obj_pose`: `[x, y, z, qw, qx, qy,
//!   qz]`, the identity (the object frame is the world);
//! - `joint_names` and `pregrasp_qpos`, `grasp_qpos`, `squeeze_qpos` in that order, for the
//!   `dual_dummy_arm_shadow` hand ([`JOINT_NAMES`]): per arm three slides and three hinges,
//!   then per hand the 22 E3M5 finger joints `rh_FFJ4` … `lh_THJ1`.
//!
//! ## The arms
//! In `dual_dummy_arm_shadow.xml` the right arm's base is at (0, −0.1, 0) and the left's at
//! (0, 0.1, 0); each carries slides along x, y, z (`*_TransXJ`…) and then hinges about x, y,
//! z (`*_RotXJ`…), each body inside the last, so the arm's last frame is at
//! `base + (tx, ty, tz)` with rotation `Rx(rx)·Ry(ry)·Rz(rz)`, and the hand's `rh_palm`
//! (`lh_palm`) sits 0.034 m along that frame's z, unrotated. That palm is Menagerie's, the
//! frame of ours (our `models/*_hand.xml` are the E3M5 kinematics with the palm as root:
//! Menagerie's forearm and two wrist joints are left out, its `rh_palm` is 0.034 m past
//! `rh_wrist`). So for our palm rotation R and position p (in the exported object frame):
//! `(rx, ry, rz)` = the x-y-z intrinsic Euler angles of R and
//! `(tx, ty, tz) = p − base − R·(0, 0, 0.034)`; the finger joints are ours as they are (same
//! names, axes and signs; the left hands of both are the right's mirror image).
//!
//! `pregrasp_qpos` and `squeeze_qpos` hold the grasp's own pregrasp and squeeze finger angles
//! ([`crate::optimize::closing`]), whatever protocols the run validated with, the arms as in
//! the grasp; a record written before grasps carried them gets DexGraspBench's 0.9 × and
//! 1.1 × the finger angles, and the export counts it.
use std::path::Path;

use anyhow::Context as _;
use nalgebra::{Matrix3, Vector3};
use serde_pickle::Value;

use super::npy;
use super::ExportedObject;
use crate::hand::{Bimanual, HandPose, Side, JOINT_NAMES, NUM_JOINTS};
use crate::run::record::OptimizeResult;

pub use crate::dummy_arm::{
    euler_intrinsic_xyz, from_euler_intrinsic_xyz, ARM_JOINTS, PALM_OFFSET,
};

/// The base of an arm in the benchmark's world: right (0, −0.1, 0), left (0, 0.1, 0).
pub fn arm_base(side: Side) -> Vector3<f64> {
    match side {
        Side::Right => Vector3::new(0.0, -0.1, 0.0),
        Side::Left => Vector3::new(0.0, 0.1, 0.0),
    }
}

fn arm_prefix(side: Side) -> &'static str {
    match side {
        Side::Right => "ra_",
        Side::Left => "la_",
    }
}

fn hand_prefix(side: Side) -> &'static str {
    match side {
        Side::Right => "rh_",
        Side::Left => "lh_",
    }
}

/// The qpos layout: right arm (6), left arm (6), right hand (22), left hand (22).
pub fn joint_names() -> Vec<String> {
    let mut names = Vec::new();
    for side in [Side::Right, Side::Left] {
        names.extend(
            ARM_JOINTS
                .iter()
                .map(|j| format!("{}{j}", arm_prefix(side))),
        );
    }
    for side in [Side::Right, Side::Left] {
        names.extend(
            JOINT_NAMES
                .iter()
                .map(|j| format!("{}{j}", hand_prefix(side))),
        );
    }
    names
}

/// The six arm joint values that put the palm at rotation `r`, position `p` (benchmark world).
pub fn arm_qpos(side: Side, r: &Matrix3<f64>, p: &Vector3<f64>) -> [f64; 6] {
    crate::dummy_arm::joint_values(r, &(p - arm_base(side)))
}

/// The palm rotation and position of six arm joint values.
pub fn palm_of_arm(side: Side, q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let (r, p) = crate::dummy_arm::palm_of(q);
    (r, arm_base(side) + p)
}

/// The qpos of both hands' wrist poses with the finger angles `fingers`, [`joint_names`] order.
pub fn qpos(
    poses: &Bimanual<HandPose>,
    frame: &ExportedObject,
    fingers: &Bimanual<[f64; NUM_JOINTS]>,
) -> Vec<f64> {
    let mut q = Vec::with_capacity(56);
    for side in [Side::Right, Side::Left] {
        let (r, p) = frame.to_theirs(poses.get(side));
        q.extend(arm_qpos(side, &r, &p));
    }
    for side in [Side::Right, Side::Left] {
        q.extend(fingers.get(side));
    }
    q
}

/// Our poses of a `grasp_qpos` in [`joint_names`] order.
pub fn poses_of(q: &[f64], frame: &ExportedObject) -> anyhow::Result<Bimanual<HandPose>> {
    if q.len() != 12 + 2 * NUM_JOINTS {
        anyhow::bail!(
            "a dual_dummy_arm_shadow qpos has {} numbers, got {}",
            12 + 2 * NUM_JOINTS,
            q.len()
        );
    }
    let pose = |side: Side, arm: &[f64], fingers: &[f64]| {
        let (r, p) = palm_of_arm(side, arm);
        frame.to_ours(&r, &p, fingers.try_into().expect("22 joints"))
    };
    Ok(Bimanual::new(
        pose(Side::Left, &q[6..12], &q[12 + NUM_JOINTS..]),
        pose(Side::Right, &q[0..6], &q[12..12 + NUM_JOINTS]),
    ))
}

/// Writes one file per grasp of `result` into `dir` (`<index>.npy`); returns (files, grasps,
/// grasps closed by the 0.9 / 1.1 scaling for want of their own).
pub fn write_all(
    dir: &Path,
    result: &OptimizeResult,
    frame: &ExportedObject,
) -> anyhow::Result<(usize, usize, usize)> {
    let obj_path = std::path::absolute(&frame.folder).unwrap_or_else(|_| frame.folder.clone());
    let names = Value::List(joint_names().into_iter().map(Value::String).collect());
    let mut scaled = 0;
    for g in &result.grasps {
        let poses = g.poses().with_context(|| format!("grasp {}", g.index))?;
        let (closing, own) = g
            .closing_or_scaled()
            .with_context(|| format!("grasp {}", g.index))?;
        scaled += usize::from(!own);
        let value = npy::dict([
            (
                "obj_path".to_string(),
                Value::String(obj_path.display().to_string()),
            ),
            ("obj_scale".to_string(), Value::F64(frame.scale)),
            (
                "obj_pose".to_string(),
                npy::floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            ),
            ("joint_names".to_string(), names.clone()),
            (
                "pregrasp_qpos".to_string(),
                npy::floats(&qpos(&poses, frame, &closing.pregrasp)),
            ),
            (
                "grasp_qpos".to_string(),
                npy::floats(&qpos(&poses, frame, &poses.map(|p| p.joints))),
            ),
            (
                "squeeze_qpos".to_string(),
                npy::floats(&qpos(&poses, frame, &closing.squeeze)),
            ),
            (
                "hands".to_string(),
                Value::String(super::hands_name(g.hands).into()),
            ),
            ("energy".to_string(), Value::F64(g.energy.total)),
        ]);
        npy::write(&dir.join(format!("{}.npy", g.index)), &[], &value)?;
    }
    Ok((result.grasps.len(), result.grasps.len(), scaled))
}

/// One grasp file read back: our poses from `grasp_qpos`, and the file's object path and scale.
#[derive(Debug, Clone)]
pub struct ImportedGrasp {
    pub poses: Bimanual<HandPose>,
    pub obj_path: String,
    pub obj_scale: f64,
    pub joint_names: Vec<String>,
}

/// Reads one grasp file into our poses, in the object frame of `frame`. The qpos is taken in
/// the order of the file's `joint_names`.
pub fn read(path: &Path, frame: &ExportedObject) -> anyhow::Result<ImportedGrasp> {
    let read = || -> anyhow::Result<ImportedGrasp> {
        let (_, value) = npy::read(path)?;
        let names: Vec<String> = match npy::get(&value, "joint_names")? {
            Value::List(items) => items
                .iter()
                .map(|v| match v {
                    Value::String(s) => Ok(s.clone()),
                    other => anyhow::bail!("joint name {other:?} is not a string"),
                })
                .collect::<anyhow::Result<_>>()?,
            other => anyhow::bail!("joint_names is not a list: {other:?}"),
        };
        let q = npy::as_floats(npy::get(&value, "grasp_qpos")?)?;
        // Into our layout, by name.
        let ours = joint_names();
        let q: Vec<f64> = ours
            .iter()
            .map(|n| {
                names
                    .iter()
                    .position(|m| m == n)
                    .and_then(|i| q.get(i).copied())
                    .with_context(|| format!("no joint {n} in the file"))
            })
            .collect::<anyhow::Result<_>>()?;
        let obj_path = match npy::get(&value, "obj_path")? {
            Value::String(s) => s.clone(),
            other => anyhow::bail!("obj_path is not a string: {other:?}"),
        };
        Ok(ImportedGrasp {
            poses: poses_of(&q, frame)?,
            obj_path,
            obj_scale: npy::as_f64(npy::get(&value, "obj_scale")?)?,
            joint_names: names,
        })
    };
    read().with_context(|| {
        format!(
            "{}: not a dexgraspbench grasp file as dualgrasp writes them",
            path.display()
        )
    })
}

/// Writes the object in DexGraspBench's layout: `urdf/meshes/<k>.obj` (the convex pieces),
/// `urdf/coacd.urdf` listing them, `mesh/simplified.obj` (the mesh) and
/// `info/simplified.json` (`density` 1000 kg/m³, `scale` 1 and the `mass` of the file-unit
/// mesh at that density, so `mass / (density · scale³)` is its volume, as the benchmark reads it).
pub fn write_object(
    folder: &Path,
    name: &str,
    mesh: &crate::object::Mesh,
    pieces: &[crate::object::Mesh],
) -> anyhow::Result<()> {
    let files: Vec<String> = (0..pieces.len())
        .map(|k| format!("meshes/{k}.obj"))
        .collect();
    for (p, f) in pieces.iter().zip(&files) {
        npy::write_obj(&folder.join("urdf").join(f), p)?;
    }
    crate::files::write_atomically(
        &folder.join("urdf").join(crate::object::urdf::URDF_FILE),
        super::object_urdf(name, "../mesh/simplified.obj", &files).as_bytes(),
    )?;
    npy::write_obj(&folder.join("mesh").join("simplified.obj"), mesh)?;
    // An open scan has no volume of its own: the pieces' then.
    let volume = match mesh.signed_volume() {
        v if v > 0.0 => v,
        _ => pieces.iter().map(|p| p.signed_volume().abs()).sum(),
    };
    let density = 1000.0;
    let info = serde_json::json!({ "mass": density * volume, "density": density, "scale": 1.0 });
    std::fs::create_dir_all(folder.join("info"))?;
    crate::files::write_atomically(
        &folder.join("info").join("simplified.json"),
        serde_json::to_string_pretty(&info)?.as_bytes(),
    )?;
    Ok(())
}
