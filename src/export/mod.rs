//! Grasps out to the field's files, and back: `pipeline export RUN_DIR --format F --out DIR`.
//!
//! - [`bimangrasp`]: BimanGrasp-Dataset's per-object files, a list of dicts with `qpos_left`,
//!   `qpos_right` (WRJTx/y/z, WRJRx/y/z, the 22 `robot0:` joints) and `scale`;
//! - [`dexgraspbench`]: one file per grasp as DexGraspBench / BimanDexGraspBench read them,
//!   for its `dual_dummy_arm_shadow` hand (Menagerie's E3M5 hands on 6-DoF dummy arms).
//!
//! Both are `.npy` files of pickled objects ([`npy`]). Each exported object is written once,
//! to `DIR/objects/<object>/`, in the layouts those loaders read (`coacd/` for BimanGrasp and
//! DexGraspNet, `urdf/`, `mesh/` and `info/` for DexGraspBench), so the grasps and the
//! object they were planned on travel together.
//!
//! ## Frames
//! Our object frame is the mesh's bounding-box centre, `p = s·p_file + offset`
//! ([`crate::object::Placement`]). Theirs is the file's own origin times the scale their
//! loaders multiply by: `p' = s·p_file`. So an exported object is the mesh (and its pieces)
//! in file coordinates with scale `s`, and every pose moves by `−offset`: `p' = p − offset`,
//! rotations unchanged. For an object read from their layout (`--scaling factor`), the file
//! coordinates are exactly theirs; for any other mesh the exported file is our mesh divided
//! by `s`, so `s·p_file` is still where our hands were planned. `s` and `offset` are also
//! written to `objects/<object>/dualgrasp_frame.json` ([`ExportedObject::read`]), which the
//! readers ([`bimangrasp::read`], [`dexgraspbench::read`]) take to give back our poses
//! exactly (loading the exported mesh again would do within the OBJ reader's precision:
//! tobj reads coordinates as f32).
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use nalgebra::{Matrix3, Vector3};

use crate::hand::HandPose;
use crate::object::{ConvexDecomposition, ObjectOptions, PreparedMesh};
use crate::run::RunDir;

pub mod bimangrasp;
pub mod dexgraspbench;
pub mod npy;
pub use npy::write_obj;

/// An export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// BimanGrasp-Dataset's per-object files ([`bimangrasp`]).
    Bimangrasp,
    /// DexGraspBench / BimanDexGraspBench's per-grasp files ([`dexgraspbench`]).
    Dexgraspbench,
}

/// The file beside an exported object that records its frame ([`ExportedObject::read`]).
pub const FRAME_FILE: &str = "dualgrasp_frame.json";

/// An object as exported: its folder and the transform from our object frame to theirs.
#[derive(Debug, Clone)]
pub struct ExportedObject {
    /// `DIR/objects/<object>`.
    pub folder: PathBuf,
    /// The scale their loaders multiply the exported files by (our placement's scale).
    pub scale: f64,
    /// Our placement's offset: a point of ours is at `p − offset` in their frame.
    pub offset: Vector3<f64>,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameRecord {
    scale: f64,
    offset: [f64; 3],
}

impl ExportedObject {
    /// Writes [`FRAME_FILE`] into the folder: the scale and offset, exactly (the meshes are
    /// text, and an OBJ reader may keep fewer digits than were written).
    pub fn write(&self) -> anyhow::Result<()> {
        let record = FrameRecord {
            scale: self.scale,
            offset: [self.offset.x, self.offset.y, self.offset.z],
        };
        std::fs::create_dir_all(&self.folder)
            .with_context(|| format!("cannot create {}", self.folder.display()))?;
        let path = self.folder.join(FRAME_FILE);
        crate::files::write_atomically(&path, serde_json::to_string_pretty(&record)?.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// Reads the frame of an object exported to `folder`.
    pub fn read(folder: &Path) -> anyhow::Result<ExportedObject> {
        let path = folder.join(FRAME_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "cannot read {} (is {} an object written by `pipeline export`?)",
                path.display(),
                folder.display()
            )
        })?;
        let r: FrameRecord = serde_json::from_str(&text).with_context(|| {
            format!(
                "{}: not a frame record written by `pipeline export`",
                path.display()
            )
        })?;
        Ok(ExportedObject {
            folder: folder.to_path_buf(),
            scale: r.scale,
            offset: Vector3::from(r.offset),
        })
    }

    /// A hand pose of ours as (palm rotation, palm position) in their object frame.
    pub fn to_theirs(&self, pose: &HandPose) -> (Matrix3<f64>, Vector3<f64>) {
        (pose.rotation(), pose.translation - self.offset)
    }

    /// A palm rotation and position in their frame, with our joint angles, as our pose.
    pub fn to_ours(
        &self,
        rotation: &Matrix3<f64>,
        position: &Vector3<f64>,
        joints: [f64; crate::hand::NUM_JOINTS],
    ) -> HandPose {
        HandPose::from_rotation(position + self.offset, rotation, joints)
    }
}

/// The object frame of a prepared object as exported to `folder`.
pub fn object_frame(prepared: &PreparedMesh, folder: PathBuf) -> ExportedObject {
    ExportedObject {
        folder,
        scale: prepared.placement.scale,
        offset: prepared.placement.offset,
    }
}

/// The mesh in the exported file's coordinates: `(p − offset) / scale`.
pub(crate) fn file_coordinates(
    mesh: &crate::object::Mesh,
    frame: &ExportedObject,
) -> crate::object::Mesh {
    let mut m = mesh.clone();
    for v in &mut m.vertices {
        v.coords = (v.coords - frame.offset) / frame.scale;
    }
    m
}

/// What one export wrote.
#[derive(Debug, Clone, Default)]
pub struct ExportSummary {
    /// Grasp files written.
    pub files: usize,
    /// Grasps written.
    pub grasps: usize,
    /// Objects written.
    pub objects: usize,
    /// Grasps whose records carry no pregrasp and squeeze of their own (written before grasps
    /// had them): exported with the 0.9 / 1.1 scaling of the finger angles.
    pub scaled: usize,
    /// Cells that could not be exported, with the reason.
    pub failed: Vec<String>,
}

/// Exports every optimised cell of the run at `run` in `format` into `out`: grasp files under
/// `out/<cell folder>/`, objects under `out/objects/`. A cell whose object cannot be loaded
/// is reported in [`ExportSummary::failed`] and the export goes on.
pub fn export_run(
    run: &Path,
    format: Format,
    out: &Path,
    options: &ObjectOptions,
) -> anyhow::Result<ExportSummary> {
    let dir = RunDir::new(run);
    let spec = dir.read_spec()?;
    let mut summary = ExportSummary::default();
    let mut objects: Vec<(
        String,
        Option<(PreparedMesh, ConvexDecomposition, ExportedObject)>,
    )> = Vec::new();
    for folder in dir.folders(&spec) {
        let key = folder.name();
        for c in folder.cells.iter().filter(|c| c.is_optimized()) {
            let object = &c.cell.object;
            let result = c.grasps()?;
            if !objects.iter().any(|(n, _)| n == object) {
                let loaded = result
                    .load_object(spec.scaling, spec.units, options)
                    .and_then(|(prepared, convex)| {
                        let frame = object_frame(&prepared, out.join("objects").join(object));
                        write_object(&prepared, &convex, &frame, format, object)?;
                        frame.write()?;
                        Ok((prepared, convex, frame))
                    });
                match loaded {
                    Ok(l) => {
                        summary.objects += 1;
                        objects.push((object.clone(), Some(l)));
                    }
                    Err(e) => {
                        summary.failed.push(format!("{object}: {e:#}"));
                        objects.push((object.clone(), None));
                    }
                }
            }
            let Some((_, _, frame)) = &objects
                .iter()
                .find(|(n, _)| n == object)
                .expect("just added")
                .1
            else {
                continue;
            };
            let written = match format {
                Format::Bimangrasp => bimangrasp::write(
                    &out.join(&key).join(format!("{object}.npy")),
                    &result,
                    frame,
                )
                .map(|(n, scaled)| (1, n, scaled)),
                Format::Dexgraspbench => {
                    dexgraspbench::write_all(&out.join(&key).join(object), &result, frame)
                }
            };
            match written {
                Ok((files, grasps, scaled)) => {
                    summary.files += files;
                    summary.grasps += grasps;
                    summary.scaled += scaled;
                }
                Err(e) => summary.failed.push(format!("{key}/{object}: {e:#}")),
            }
        }
    }
    if summary.files == 0 && summary.failed.is_empty() {
        anyhow::bail!(
            "{}: no optimised cells (no <variant>/<object>/grasps.json) to export",
            run.display()
        );
    }
    Ok(summary)
}

/// Writes the object's files for `format` into `frame.folder`.
fn write_object(
    prepared: &PreparedMesh,
    convex: &ConvexDecomposition,
    frame: &ExportedObject,
    format: Format,
    name: &str,
) -> anyhow::Result<()> {
    let mesh = file_coordinates(&prepared.mesh, frame);
    // Each piece as the convex hull of its vertices: what MuJoCo collides, and what the
    // layouts promise (a convex mesh per piece).
    let pieces: Vec<crate::object::Mesh> = convex
        .pieces
        .iter()
        .map(|p| {
            let m = file_coordinates(p, frame);
            crate::object::urdf::convex_hull_mesh(&m.vertices).unwrap_or(m)
        })
        .collect();
    match format {
        Format::Bimangrasp => bimangrasp::write_object(&frame.folder, name, &mesh, &pieces),
        Format::Dexgraspbench => dexgraspbench::write_object(&frame.folder, name, &mesh, &pieces),
    }
    .with_context(|| format!("cannot write the object {}", frame.folder.display()))
}

/// A URDF listing `pieces` (file names relative to it) as the collision meshes of one link,
/// and `visual` as its visual mesh.
pub(crate) fn object_urdf(name: &str, visual: &str, pieces: &[String]) -> String {
    let mut s =
        format!("<?xml version=\"1.0\"?>\n<robot name=\"{name}\">\n  <link name=\"base_link\">\n");
    s.push_str(&format!("    <visual>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <geometry><mesh filename=\"{visual}\" scale=\"1 1 1\"/></geometry>\n    </visual>\n"));
    for p in pieces {
        s.push_str(&format!("    <collision>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <geometry><mesh filename=\"{p}\" scale=\"1 1 1\"/></geometry>\n    </collision>\n"));
    }
    s.push_str("  </link>\n</robot>\n");
    s
}

/// `both`, `left` or `right`, as the grasp record names the hands of a grasp.
pub(crate) fn hands_name(a: crate::hand::Active) -> &'static str {
    match a {
        crate::hand::Active::Both => "both",
        crate::hand::Active::Left => "left",
        crate::hand::Active::Right => "right",
    }
}
