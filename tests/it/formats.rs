//! The field's files: objects in the DexGraspNet/BimanGrasp layout (`coacd/coacd.urdf`)
//! read as the objects of a run, and (below) grasps exported to BimanGrasp's and
//! DexGraspBench's files and read back.
use std::path::{Path, PathBuf};

use dualgrasp::object::{
    urdf, Mesh, ObjectError, ObjectInput, ObjectModel, ObjectOptions, PieceSource, PreparedMesh,
    Scaling, SdfParams, Units,
};
use nalgebra::Point3;

use crate::common::{pipeline, temp_dir, text, write_obj};

/// An axis-aligned box as a closed outward mesh.
fn cuboid(min: [f64; 3], max: [f64; 3]) -> Mesh {
    let v: Vec<Point3<f64>> = (0..8)
        .map(|i| {
            Point3::new(
                if i & 1 == 0 { min[0] } else { max[0] },
                if i & 2 == 0 { min[1] } else { max[1] },
                if i & 4 == 0 { min[2] } else { max[2] },
            )
        })
        .collect();
    let faces = vec![
        [0, 2, 1],
        [1, 2, 3], // z min
        [4, 5, 6],
        [5, 7, 6], // z max
        [0, 1, 4],
        [1, 5, 4], // y min
        [2, 6, 3],
        [3, 6, 7], // y max
        [0, 4, 2],
        [2, 4, 6], // x min
        [1, 3, 5],
        [3, 7, 5], // x max
    ];
    Mesh::new(v, faces)
}

/// Two boxes side by side in one file, one taller: as one piece, not convex (the taller box's
/// vertices lie outside the other's top and side planes).
fn l_shape() -> Mesh {
    let mut m = cuboid([-1.0, -0.5, -0.5], [0.0, 0.5, 0.5]);
    m.append(&cuboid([0.0, -0.5, -0.5], [1.0, 0.5, 2.0]));
    m
}

const URDF: &str = r#"<?xml version="1.0"?>
<robot name="root">
  <link name="base_link">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="decomposed.obj" scale="1 1 1"/></geometry></visual>
    PIECES
  </link>
</robot>
"#;

/// Writes a DexGraspNet/BimanGrasp-layout object `dir/name/coacd/`: a normalised box mesh
/// (half extents 1, 0.5, 0.5) split into two convex pieces at x = 0, and the URDF listing
/// `pieces` (file names in `coacd/`).
fn layout_object(dir: &Path, name: &str, pieces: &[&str]) -> PathBuf {
    let coacd = dir.join(name).join("coacd");
    std::fs::create_dir_all(&coacd).unwrap();
    write_obj(
        &coacd.join("decomposed.obj"),
        &cuboid([-1.0, -0.5, -0.5], [1.0, 0.5, 0.5]),
    );
    write_obj(
        &coacd.join("coacd_convex_piece_0.obj"),
        &cuboid([-1.0, -0.5, -0.5], [0.0, 0.5, 0.5]),
    );
    write_obj(
        &coacd.join("coacd_convex_piece_1.obj"),
        &cuboid([0.0, -0.5, -0.5], [1.0, 0.5, 0.5]),
    );
    let collisions: String = pieces
        .iter()
        .map(|p| format!(r#"<collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="{p}" scale="1 1 1"/></geometry></collision>"#))
        .collect::<Vec<_>>()
        .join("\n    ");
    std::fs::write(
        coacd.join("coacd.urdf"),
        URDF.replace("PIECES", &collisions),
    )
    .unwrap();
    coacd.join("coacd.urdf")
}

const PIECES: [&str; 2] = ["coacd_convex_piece_0.obj", "coacd_convex_piece_1.obj"];

fn options() -> ObjectOptions {
    ObjectOptions {
        sdf: SdfParams {
            voxel: 0.004,
            ..Default::default()
        },
        n_surface: 200,
        ..Default::default()
    }
}

#[test]
fn formats_a_layout_object_uses_its_urdf_pieces_scaled_like_its_mesh() {
    let dir = temp_dir("formats-layout-object");
    let u = layout_object(&dir, "boxy", &PIECES);
    let found = dualgrasp::object::discover(&dir).unwrap();
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].name, "boxy");
    assert_eq!(found[0].path, u);
    // The object folder itself names the same object.
    let one = dualgrasp::object::discover(&dir.join("boxy")).unwrap();
    assert_eq!((one[0].name.as_str(), &one[0].path), ("boxy", &u));

    let input = ObjectInput::parse(u.to_str().unwrap());
    assert!(matches!(input, ObjectInput::Urdf(_)));
    assert_eq!(input.default_name(), "boxy");
    let model =
        ObjectModel::load(input, "boxy", Scaling::Factor { scale: 0.06 }, &options()).unwrap();
    // The mesh: 2 × 1 × 1 file units times 0.06, centred.
    let e = model.bounds.extent();
    assert!(
        (e.x - 0.12).abs() < 1e-12 && (e.y - 0.06).abs() < 1e-12 && (e.z - 0.06).abs() < 1e-12,
        "{e:?}"
    );
    let convex = model.convex().unwrap();
    assert_eq!(
        convex.pieces.len(),
        2,
        "the URDF's two pieces, not a decomposition"
    );
    assert_eq!(
        convex.source,
        PieceSource::Urdf {
            urdf: u.display().to_string(),
            files: PIECES.map(String::from).to_vec()
        }
    );
    // Each piece is its half of the scaled box: x in [-0.06, 0] and [0, 0.06].
    let mut xs: Vec<(f64, f64)> = convex
        .pieces
        .iter()
        .map(|p| (p.bounds().min.x, p.bounds().max.x))
        .collect();
    xs.sort_by(|a, b| a.0.total_cmp(&b.0));
    for ((lo, hi), (elo, ehi)) in xs.iter().zip([(-0.06, 0.0), (0.0, 0.06)]) {
        assert!(
            (lo - elo).abs() < 1e-12 && (hi - ehi).abs() < 1e-12,
            "{xs:?}"
        );
    }
    // The grasp record's loader gives the same pieces.
    let p = PreparedMesh::load(
        ObjectInput::parse(u.to_str().unwrap()),
        "boxy",
        Scaling::Factor { scale: 0.06 },
        Units::Metres,
    )
    .unwrap();
    assert_eq!(
        p.convex("boxy", &Default::default(), None).unwrap().pieces,
        convex.pieces
    );
}

#[test]
fn formats_bad_layout_objects_get_errors_naming_the_file_and_the_fix() {
    let dir = temp_dir("formats-bad-objects");
    let load = |u: &Path, scaling| {
        PreparedMesh::load(ObjectInput::Urdf(u.into()), "x", scaling, Units::Metres)
            .map(|_| ())
            .unwrap_err()
    };
    let factor = Scaling::Factor { scale: 0.06 };

    // A URDF that does not parse.
    let u = layout_object(&dir, "unparsable", &PIECES);
    std::fs::write(&u, "<robot name=\"r\"><link name=\"a\"><collision>").unwrap();
    let e = load(&u, factor);
    assert!(matches!(e, ObjectError::Urdf { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&u.display().to_string())
            && msg.contains("does not parse")
            && msg.contains("fix the XML"),
        "{msg}"
    );

    // A piece that is not there.
    let u = layout_object(
        &dir,
        "missing",
        &["coacd_convex_piece_0.obj", "coacd_convex_piece_7.obj"],
    );
    let msg = load(&u, factor).to_string();
    assert!(
        msg.contains("coacd_convex_piece_7.obj")
            && msg.contains("is missing")
            && msg.contains("restore the file"),
        "{msg}"
    );

    // A piece that is not convex.
    let u = layout_object(&dir, "concave", &PIECES);
    let bad = u.parent().unwrap().join("coacd_convex_piece_1.obj");
    write_obj(&bad, &l_shape());
    let e = load(&u, factor);
    assert!(matches!(e, ObjectError::NonConvexPiece { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&bad.display().to_string())
            && msg.contains("not convex")
            && msg.contains("CoACD"),
        "{msg}"
    );
    assert!(urdf::check_convex(&cuboid([0.0; 3], [1.0, 2.0, 3.0])).is_ok());
    assert!(urdf::check_convex(&l_shape()).is_err());

    // A normalised mesh taken for metres: say which scaling to give.
    let u = layout_object(&dir, "unscaled", &PIECES);
    let msg = load(&u, Scaling::Metric).to_string();
    assert!(msg.contains("--scaling factor --scale"), "{msg}");
}

#[test]
fn formats_a_folder_of_layout_objects_runs_end_to_end_and_goes_on_past_a_bad_one() {
    let dir = temp_dir("formats-run-layout");
    let objects = dir.join("objects");
    let u = layout_object(&objects, "boxy", &PIECES);
    layout_object(
        &objects,
        "broken",
        &["coacd_convex_piece_0.obj", "coacd_convex_piece_9.obj"],
    );
    let out = dir.join("run");
    let args = [
        "run",
        "--objects",
        objects.to_str().unwrap(),
        "--batch",
        "2",
        "--iters",
        "200",
        "--variants",
        "baseline",
        "--validate",
        "--scaling",
        "factor",
        "--scale",
        "0.06",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    let o = pipeline(&args);
    let all = text(&o);
    // Exit 1: outputs written, one object failed.
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(
        all.contains("coacd_convex_piece_9.obj"),
        "the broken object's error names its missing piece: {all}"
    );
    let cell = out.join("baseline").join("boxy");
    assert!(
        cell.join("validation.json").is_file(),
        "the good object was validated: {all}"
    );
    let grasps: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cell.join("grasps.json")).unwrap()).unwrap();
    assert_eq!(grasps["source"]["input"], u.display().to_string());
    assert_eq!(
        grasps["source"]["scaling"],
        serde_json::json!({"Factor": {"scale": 0.06}})
    );
    assert_eq!(grasps["grasps"].as_array().unwrap().len(), 2);
    let failed =
        std::fs::read_to_string(out.join("baseline").join("broken").join("error.txt")).unwrap();
    assert!(
        failed.contains("coacd_convex_piece_9.obj") && failed.contains("is missing"),
        "{failed}"
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## Collision geometry"), "{summary}");
    assert!(
        summary.contains("`boxy`: the 2 pieces of")
            && summary.contains("`coacd_convex_piece_0.obj`, `coacd_convex_piece_1.obj`"),
        "{summary}"
    );
    // `pipeline report` rebuilds the same tables.
    let o = pipeline(&["report", out.to_str().unwrap()]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("summary.md")).unwrap(),
        summary
    );
}

/// The committed fixtures in the field's two layouts: one L-shaped object (a 2 × 1 × 1 bar and
/// a unit block on its right end, normalised units) as BimanGrasp/DexGraspNet's CoACD export
/// writes it (`coacd/`: pieces beside the URDF, one link a piece, no joints, `<inertial>` with an
/// `<inertia>` only, `<visual>` with `<material name="">`, scales as `1.0000E+00`) and as
/// DexGraspBench's (`urdf/coacd.urdf`, pieces in `urdf/meshes/`, `<inertial>` with an `<origin>`
/// only, the block's file centred on its own origin and put in place by a fixed joint).
fn field_fixture(layout: &str) -> PathBuf {
    crate::common::repo_root()
        .join("tests")
        .join("fixtures")
        .join("field_objects")
        .join(layout)
}

#[test]
fn formats_the_fields_object_urdfs_load_as_they_are_with_their_pieces_in_place() {
    let bg = field_fixture("bimangrasp_layout")
        .join("lshape")
        .join("coacd")
        .join("coacd.urdf");
    let dgb = field_fixture("dexgraspbench_layout")
        .join("lshape_dgb")
        .join("urdf")
        .join("coacd.urdf");
    let pieces = |u: &Path| {
        let model = ObjectModel::load(
            ObjectInput::parse(u.to_str().unwrap()),
            "l",
            Scaling::Factor { scale: 0.1 },
            &options(),
        )
        .unwrap();
        let mut b: Vec<([f64; 3], [f64; 3])> = model
            .convex()
            .unwrap()
            .pieces
            .iter()
            .map(|p| (p.bounds().min.into(), p.bounds().max.into()))
            .collect();
        b.sort_by(|x, y| x.0[0].total_cmp(&y.0[0]));
        (model.bounds.extent(), b)
    };
    let (extent, bg_pieces) = pieces(&bg);
    assert!(
        (extent.x - 0.2).abs() < 1e-12
            && (extent.y - 0.1).abs() < 1e-12
            && (extent.z - 0.2).abs() < 1e-12,
        "{extent:?}"
    );
    let (_, dgb_pieces) = pieces(&dgb);
    assert_eq!(bg_pieces.len(), 2);
    // The same L in both layouts: the fixed joint's origin put the block where the other layout's file has it.
    for (a, b) in bg_pieces.iter().zip(&dgb_pieces) {
        for k in 0..3 {
            assert!(
                (a.0[k] - b.0[k]).abs() < 1e-12 && (a.1[k] - b.1[k]).abs() < 1e-12,
                "{bg_pieces:?} against {dgb_pieces:?}"
            );
        }
    }
    // The block stands on the bar's top, flush with its right end.
    let (bar, block) = (bg_pieces[0], bg_pieces[1]);
    assert!(
        (block.0[2] - bar.1[2]).abs() < 1e-12 && (block.1[0] - bar.1[0]).abs() < 1e-12,
        "{bg_pieces:?}"
    );
    assert_eq!(
        urdf::piece_files(&dgb).unwrap(),
        ["meshes/convex_piece_000.obj", "meshes/convex_piece_001.obj"]
    );
}

#[test]
fn formats_urdf_elements_other_than_collision_meshes_are_ignored_and_real_faults_are_named() {
    let dir = temp_dir("formats-urdf-reader");
    write_obj(&dir.join("p.obj"), &cuboid([-0.5; 3], [0.5; 3]));
    let read = |body: &str| {
        let u = dir.join("o.urdf");
        std::fs::write(
            &u,
            format!("<?xml version=\"1.0\"?>\n<robot name=\"r\">{body}</robot>"),
        )
        .unwrap();
        urdf::collision_meshes(&u)
    };
    let piece = |extra: &str| {
        format!(
            r#"<collision>{extra}<geometry><mesh filename="p.obj" scale="2.0000E+00 1.0000E+00 5e-1"/></geometry></collision>"#
        )
    };
    // Partial inertials, visuals with empty materials, unknown elements: read past.
    let ok = read(&format!(
        r#"<link name="a"><inertial><origin xyz="0 0 0"/></inertial><visual><geometry><mesh filename="p.obj"/></geometry><material name=""/></visual>{}</link>
           <link name="b"><inertial><inertia ixx="1"/></inertial><gazebo reference="b"/><collision><origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><geometry><mesh filename="p.obj" scale="3"/></geometry></collision></link>
           <joint name="j" type="fixed"><origin xyz="0 2 0"/><parent link="a"/><child link="b"/></joint>"#,
        piece("")
    ))
    .unwrap();
    assert_eq!(ok.len(), 2);
    assert_eq!(ok[0].scale, [2.0, 1.0, 0.5]);
    assert_eq!(ok[1].scale, [3.0; 3]);
    // Link b: the joint's offset, then the collision's own origin and turn.
    let p = ok[1].pose * Point3::new(1.0, 0.0, 0.0);
    assert!((p - Point3::new(1.0, 3.0, 0.0)).norm() < 1e-12, "{p}");
    // What the program cannot do without, named.
    let err = |body: &str| read(body).unwrap_err().to_string();
    assert!(err(r#"<link name="a"><inertial><mass value="1"/></inertial><visual><geometry><mesh filename="p.obj"/></geometry></visual></link>"#).contains("lists no collision mesh"));
    assert!(err(
        r#"<link name="a"><collision><geometry><box size="1 1 1"/></geometry></collision></link>"#
    )
    .contains("collision primitive (<box>)"));
    assert!(err(r#"<link name="a">PIECE</link><link name="b"/><joint name="hinge" type="revolute"><parent link="a"/><child link="b"/></joint>"#.replace("PIECE", &piece("")).as_str()).contains("joint `hinge` is `revolute`"));
    assert!(err(&piece(r#"<origin xyz="0 0"/>"#)
        .replace("<collision>", r#"<link name="a"><collision>"#)
        .replace("</collision>", "</collision></link>"))
    .contains(r#"<origin xyz="0 0"> is not three numbers"#));
    let looped = format!(
        r#"<link name="a">{}</link><link name="b"/><joint name="x" type="fixed"><parent link="a"/><child link="b"/></joint><joint name="y" type="fixed"><parent link="b"/><child link="a"/></joint>"#,
        piece("")
    );
    assert!(err(&looped).contains("form a loop"), "{}", err(&looped));
}

#[test]
fn formats_the_fields_two_layouts_run_end_to_end_from_one_comma_separated_list() {
    let dir = temp_dir("formats-run-field-layouts");
    let list = format!(
        "{},{}",
        field_fixture("bimangrasp_layout").display(),
        field_fixture("dexgraspbench_layout")
            .join("lshape_dgb")
            .display()
    );
    let out = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        &list,
        "--batch",
        "2",
        "--iters",
        "200",
        "--variants",
        "baseline",
        "--validate",
        "--scaling",
        "factor",
        "--scale",
        "0.08",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    for name in ["lshape", "lshape_dgb"] {
        assert!(
            out.join("baseline")
                .join(name)
                .join("validation.json")
                .is_file(),
            "{name} was validated: {}",
            text(&o)
        );
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("- `lshape`: the 2 pieces of")
            && summary.contains("`coacd_convex_piece_0.obj`, `coacd_convex_piece_1.obj`"),
        "{summary}"
    );
    assert!(
        summary.contains("- `lshape_dgb`: the 2 pieces of")
            && summary.contains("`meshes/convex_piece_000.obj`, `meshes/convex_piece_001.obj`"),
        "{summary}"
    );
}

// ---- Grasps out: export a committed run, read it back ----

use dualgrasp::export::{bimangrasp, dexgraspbench, npy, ExportedObject};
use dualgrasp::hand::{HandPose, Side};
use dualgrasp::run::record::OptimizeResult;

/// The committed run the export tests read (5 embedded objects, 9 variants, 16 grasps each).
fn committed_run() -> PathBuf {
    crate::common::repo_root().join("results").join("embedded")
}

/// The grasps of the committed run: every cell's, as its files hold them.
fn committed_grasps() -> usize {
    committed_cells()
        .iter()
        .map(|(_, _, r)| r.grasps.len())
        .sum()
}

/// Exports the committed run in `format` into a fresh folder (once per format and test binary).
fn exported(format: &str) -> PathBuf {
    static DONE: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let out = crate::common::repo_root()
        .join("target")
        .join("test-tmp")
        .join(format!("formats-export-{format}"));
    let mut done = DONE.lock().unwrap();
    if !done.iter().any(|f| f == format) {
        let _ = std::fs::remove_dir_all(&out);
        let o = pipeline(&[
            "export",
            committed_run().to_str().unwrap(),
            "--format",
            format,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(
            text(&o).contains(&format!("{} grasps", committed_grasps())),
            "{}",
            text(&o)
        );
        done.push(format.into());
    }
    out
}

/// The frame of an exported object, from its folder alone; checked against the object's
/// files: the exported URDF object loaded with `--scaling factor` at the file's scale lands
/// where the frame says, within tobj's f32 reading of OBJ coordinates.
fn frame_of_exported(out: &Path, object: &str, scale: f64) -> ExportedObject {
    let folder = out.join("objects").join(object);
    let frame = ExportedObject::read(&folder).unwrap();
    assert_eq!(frame.scale, scale);
    let urdf =
        urdf::find_urdf(&folder).unwrap_or_else(|| panic!("no URDF in {}", folder.display()));
    let p = PreparedMesh::load(
        ObjectInput::Urdf(urdf),
        object,
        Scaling::Factor { scale },
        Units::Metres,
    )
    .unwrap();
    let moved = (p.placement.offset - frame.offset).abs().max();
    assert!(
        moved < 1e-6 * scale,
        "{object}: the exported object loads {moved} m from its recorded frame"
    );
    frame
}

/// The committed run's cells: (cell folder, object, grasps).
fn committed_cells() -> Vec<(String, String, OptimizeResult)> {
    let run = dualgrasp::run::RunDir::new(committed_run());
    let spec = run.read_spec().unwrap();
    let mut cells = Vec::new();
    for v in &spec.variants {
        for o in &spec.objects {
            let key = v.to_string();
            cells.push((
                key.clone(),
                o.name.clone(),
                OptimizeResult::read(&run.grasps_path(&key, &o.name)).unwrap(),
            ));
        }
    }
    cells
}

/// Largest difference between two poses as the hand is placed: palm rotation matrix, palm
/// position, joint angles.
fn pose_error(a: &HandPose, b: &HandPose) -> f64 {
    let r = (a.rotation() - b.rotation()).abs().max();
    let t = (a.translation - b.translation).abs().max();
    let j = a
        .joints
        .iter()
        .zip(&b.joints)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    r.max(t).max(j)
}

#[test]
fn formats_bimangrasp_export_then_import_gives_back_every_pose() {
    let out = exported("bimangrasp");
    let (mut worst, mut n) = (0.0f64, 0);
    for (key, object, result) in committed_cells() {
        let file = out.join(&key).join(format!("{object}.npy"));
        let (_, raw) = npy::read(&file).unwrap();
        let scale = npy::as_f64(
            npy::get(
                match &raw {
                    serde_pickle::Value::List(l) => &l[0],
                    _ => panic!("a list"),
                },
                "scale",
            )
            .unwrap(),
        )
        .unwrap();
        let frame = frame_of_exported(&out, &object, scale);
        let back = bimangrasp::read(&file, &frame).unwrap();
        assert_eq!(back.len(), result.grasps.len(), "{key}/{object}");
        // Their convention: the left hand's joint ranges are the right's negated, so a flexion
        // (their FFJ1, our FFJ2, range 0..1.571) is written as it is for the right hand and
        // negated for the left (positive on the right, negative on the left within the range).
        if let serde_pickle::Value::List(entries) = &raw {
            assert_eq!(entries.len(), result.grasps.len(), "{key}/{object}");
            for (e, g) in entries.iter().zip(&result.grasps) {
                let flex = |hand: &str| {
                    npy::as_f64(npy::get(npy::get(e, hand).unwrap(), "robot0:FFJ1").unwrap())
                        .unwrap()
                };
                let ours = g.poses().unwrap();
                let (right, left) = (ours.right.joints[2], ours.left.joints[2]);
                assert!(
                    (flex("qpos_right") - right).abs() < 1e-12
                        && (flex("qpos_left") + left).abs() < 1e-12,
                    "{key}/{object}: theirs {} {}, ours {right} {left}",
                    flex("qpos_right"),
                    flex("qpos_left")
                );
            }
        }
        for (g, b) in result.grasps.iter().zip(&back) {
            let p = g.poses().unwrap();
            worst = worst
                .max(pose_error(&p.left, &b.left))
                .max(pose_error(&p.right, &b.right));
            n += 1;
        }
    }
    eprintln!("bimangrasp: {n} grasps exported and read back, largest difference {worst:.1e}");
    assert_eq!(n, committed_grasps());
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn formats_dexgraspbench_export_then_import_gives_back_every_pose() {
    let out = exported("dexgraspbench");
    let (mut worst, mut n) = (0.0f64, 0);
    for (key, object, result) in committed_cells() {
        for g in &result.grasps {
            let file = out
                .join(&key)
                .join(&object)
                .join(format!("{}.npy", g.index));
            let (_, raw) = npy::read(&file).unwrap();
            let scale = npy::as_f64(npy::get(&raw, "obj_scale").unwrap()).unwrap();
            let frame = frame_of_exported(&out, &object, scale);
            let back = dexgraspbench::read(&file, &frame).unwrap();
            assert_eq!(back.joint_names, dexgraspbench::joint_names());
            assert!(
                Path::new(&back.obj_path)
                    .join("info")
                    .join("simplified.json")
                    .is_file(),
                "{}",
                back.obj_path
            );
            let p = g.poses().unwrap();
            worst = worst
                .max(pose_error(&p.left, &back.poses.left))
                .max(pose_error(&p.right, &back.poses.right));
            n += 1;
        }
    }
    eprintln!("dexgraspbench: {n} grasps exported and read back, largest difference {worst:.1e}");
    assert_eq!(n, committed_grasps());
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn formats_euler_conventions_invert_and_differ() {
    let a = [0.3, -1.1, 2.5];
    let r = bimangrasp::from_euler_sxyz(&a);
    let b = bimangrasp::euler_sxyz(&r);
    assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12));
    // Static x-y-z: R = Rz·Ry·Rx; intrinsic x-y-z: R = Rx·Ry·Rz (the dummy arm's nesting).
    let (rx, ry, rz) = (
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), a[0]),
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), a[1]),
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), a[2]),
    );
    assert!((r - (rz * ry * rx).into_inner()).norm() < 1e-12);
    let i = dexgraspbench::from_euler_intrinsic_xyz(&a);
    assert!((i - (rx * ry * rz).into_inner()).norm() < 1e-12);
    assert!(
        (i - r).norm() > 0.1,
        "the two conventions are different rotations"
    );
    let c = dexgraspbench::euler_intrinsic_xyz(&i);
    assert!(a.iter().zip(c).all(|(x, y)| (x - y).abs() < 1e-12));
    // The arm: joints → palm → joints.
    for side in [Side::Left, Side::Right] {
        let q = dexgraspbench::arm_qpos(side, &i, &nalgebra::Vector3::new(0.05, -0.02, 0.2));
        let (r2, p2) = dexgraspbench::palm_of_arm(side, &q);
        assert!(
            (r2 - i).norm() < 1e-12
                && (p2 - nalgebra::Vector3::new(0.05, -0.02, 0.2)).norm() < 1e-12
        );
    }
}

/// Two Menagerie Shadow E3M5 hands on 6-DoF dummy arms as in BimanDexGraspBench's
/// `dual_dummy_arm_shadow.xml`: per arm a base at (0, ∓0.1, 0), slides along x, y, z and
/// hinges about x, y, z, each body inside the last, and the Menagerie hand's palm (with its
/// fingers) attached to the last body, where the Menagerie file has it (0.034 m along z);
/// the attached names get `mr_` / `ml_` in front (the two files share mesh names).
fn menagerie_dual_arm_mjcf(menagerie: &Path) -> String {
    // The benchmark's dummy links' inertia (MuJoCo wants a mass on every moving body).
    const INERTIAL: &str =
        "<inertial pos=\"0 0 0\" mass=\"0.001\" diaginertia=\"0.0001 0.0001 0.0001\"/>";
    let arm = |p: &str, y: f64, model: &str, palm: &str, prefix: &str| {
        let slides = ["X", "Y", "Z"].iter().zip(["1 0 0", "0 1 0", "0 0 1"]);
        let mut open = format!("<body name=\"{p}base\" pos=\"0 {y} 0\">");
        for (axis, dir) in slides.clone() {
            open.push_str(&format!("<body name=\"{p}Trans{axis}B\"><joint name=\"{p}Trans{axis}J\" type=\"slide\" axis=\"{dir}\"/>{INERTIAL}"));
        }
        for (axis, dir) in slides {
            open.push_str(&format!("<body name=\"{p}Rot{axis}B\"><joint name=\"{p}Rot{axis}J\" type=\"hinge\" axis=\"{dir}\"/>{INERTIAL}"));
        }
        open.push_str(&format!(
            "<attach model=\"{model}\" body=\"{palm}\" prefix=\"{prefix}\"/>"
        ));
        open + &"</body>".repeat(7)
    };
    format!(
        "<mujoco model=\"dual_dummy_arm_menagerie\"><compiler angle=\"radian\"/><option impratio=\"10\" cone=\"elliptic\"/><asset><model name=\"right\" file=\"{}\"/><model name=\"left\" file=\"{}\"/></asset><worldbody>{}{}</worldbody></mujoco>",
        menagerie.join("right_hand.xml").display(),
        menagerie.join("left_hand.xml").display(),
        arm("ra_", -0.1, "right", "rh_palm", "mr_"),
        arm("la_", 0.1, "left", "lh_palm", "ml_"),
    )
}

#[test]
fn formats_dexgraspbench_qpos_puts_every_menagerie_link_where_ours_is() {
    use dualgrasp::hand::{LinkFrames, LINK_NAMES};
    use mujoco_rs::prelude::*;
    let Some(assets) = crate::common::shared_assets() else {
        return;
    };
    let menagerie = assets.join("shadow_hand_menagerie");
    if !menagerie.join("right_hand.xml").is_file() {
        eprintln!(
            "skipped: {} has no Menagerie Shadow hand",
            menagerie.display()
        );
        return;
    }
    let dir = temp_dir("formats-menagerie-fk");
    let xml = dir.join("dual_dummy_arm_menagerie.xml");
    std::fs::write(&xml, menagerie_dual_arm_mjcf(&menagerie)).unwrap();
    let model = MjModel::from_xml(&xml).unwrap_or_else(|e| panic!("{}: {e}", xml.display()));
    let mut data = MjData::new(&model);
    let out = exported("dexgraspbench");
    let hands = crate::common::hands();
    let (mut worst, mut links) = (0.0f64, 0);
    for (key, object, result) in committed_cells()
        .into_iter()
        .filter(|(k, _, _)| k == "baseline" || k == "sep")
    {
        let frame = ExportedObject::read(&out.join("objects").join(&object)).unwrap();
        for g in result.grasps.iter().take(4) {
            // The file as the benchmark reads it: its qpos by its joint names.
            let (_, raw) = npy::read(
                &out.join(&key)
                    .join(&object)
                    .join(format!("{}.npy", g.index)),
            )
            .unwrap();
            let names: Vec<String> = match npy::get(&raw, "joint_names").unwrap() {
                serde_pickle::Value::List(l) => l
                    .iter()
                    .map(|v| match v {
                        serde_pickle::Value::String(s) => s.clone(),
                        _ => panic!(),
                    })
                    .collect(),
                _ => panic!("a list"),
            };
            let q = npy::as_floats(npy::get(&raw, "grasp_qpos").unwrap()).unwrap();
            for (name, value) in names.iter().zip(&q) {
                // Arm joints as named; finger joints carry the attached hand's prefix.
                let mj = if name.starts_with("ra_") || name.starts_with("la_") {
                    name.clone()
                } else if name.starts_with("rh_") {
                    format!("mr_{name}")
                } else {
                    format!("ml_{name}")
                };
                let id = model
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, &mj)
                    .unwrap_or_else(|| panic!("no joint {mj}"));
                data.qpos_mut()[model.jnt_qposadr()[id] as usize] = *value;
            }
            data.kinematics();
            let poses = g.poses().unwrap();
            for side in [Side::Left, Side::Right] {
                let hand = *hands.get(side);
                let mut frames = LinkFrames::new(hand);
                hand.forward(poses.get(side), &mut frames);
                for (l, link) in LINK_NAMES.iter().enumerate() {
                    let b = model
                        .name_to_id(
                            MjtObjBase::mjOBJ_BODY,
                            &format!(
                                "{}{}{link}",
                                if side == Side::Right { "mr_" } else { "ml_" },
                                side.prefix()
                            ),
                        )
                        .unwrap();
                    let x = data.xpos()[b];
                    let theirs = nalgebra::Vector3::new(x[0], x[1], x[2]);
                    // Ours, moved into the exported object frame (the benchmark's world).
                    let ours = frames.translation(l) - frame.offset;
                    worst = worst.max((theirs - ours).norm());
                    links += 1;
                }
            }
        }
    }
    eprintln!("dexgraspbench: {links} links of Menagerie hands on dummy arms vs ours, largest distance {worst:.1e} m");
    assert!(links >= 2 * 5 * 4 * 2 * 23);
    assert!(worst < 1e-9, "{worst} m");
}

#[test]
fn formats_a_python_reader_with_numpy_loads_both_formats_and_finds_our_palms() {
    let python = std::process::Command::new("python3")
        .args(["-c", "import numpy"])
        .output();
    if !python.as_ref().is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: python3 with numpy not found (pip install numpy)");
        return;
    }
    let (b, d) = (exported("bimangrasp"), exported("dexgraspbench"));
    let script = crate::common::repo_root()
        .join("tests")
        .join("python")
        .join("read_exports.py");
    let cells = committed_cells();
    let mut checked = 0;
    for (key, object, result) in cells
        .iter()
        .filter(|(k, o, _)| k == "baseline" && (o == "can" || o == "mug"))
    {
        let o = std::process::Command::new("python3")
            .arg(&script)
            .args([b.to_str().unwrap(), d.to_str().unwrap(), key, object])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for format in ["bimangrasp", "dexgraspbench"] {
            let grasps = v[format].as_array().unwrap();
            assert_eq!(grasps.len(), result.grasps.len());
            for (g, theirs) in result.grasps.iter().zip(grasps) {
                let poses = g.poses().unwrap();
                for side in [Side::Left, Side::Right] {
                    let p = poses.get(side);
                    let t = &theirs[if side == Side::Left { "left" } else { "right" }];
                    let r = p.rotation();
                    for i in 0..3 {
                        assert!(
                            (t["translation"][i].as_f64().unwrap() - p.translation[i]).abs() < 1e-9,
                            "{format} {key}/{object} #{} {side:?} translation",
                            g.index
                        );
                        for j in 0..3 {
                            assert!(
                                (t["rotation"][i][j].as_f64().unwrap() - r[(i, j)]).abs() < 1e-9,
                                "{format} {key}/{object} #{} {side:?} rotation",
                                g.index
                            );
                        }
                    }
                }
                assert_eq!(
                    theirs["scale"].as_f64().unwrap(),
                    1.0,
                    "embedded objects are metric"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 2 * 2 * 16);
}

#[test]
fn formats_bimangrasp_joint_signs_turn_their_axes_into_ours() {
    use dualgrasp::hand::{LinkFrames, JOINT_NAMES};
    // The joint axes of BimanGrasp's right_shadow_hand_wrist_free.xml at the zero pose, in
    // its palm frame (the frame of ours): their bodies are unrotated but for the thumb base,
    // a 45° turn about y, which carries the thumb's axes.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let y = [0.0, 1.0, 0.0];
    let x = [1.0, 0.0, 0.0];
    let theirs: [[f64; 3]; 22] = [
        y,
        x,
        x,
        x, // FFJ3..FFJ0
        y,
        x,
        x,
        x, // MFJ3..MFJ0
        y,
        x,
        x,
        x, // RFJ3..RFJ0
        [0.570977, 0.0, 0.820966],
        y,
        x,
        x,
        x, // LFJ4..LFJ0
        [-s, 0.0, -s],
        [s, 0.0, -s],
        [s, 0.0, -s],
        y,
        y, // THJ4..THJ0
    ];
    let hand = *crate::common::hands().get(Side::Right);
    let mut frames = LinkFrames::new(hand);
    hand.forward(&HandPose::default(), &mut frames);
    for (j, (name, sign)) in bimangrasp::JOINTS.iter().enumerate() {
        let b = nalgebra::Vector3::from(theirs[j]) * *sign;
        let ours = frames.joint_axis(j);
        assert!(
            b.normalize().dot(ours) > 0.999,
            "{name} × {sign} vs our {}: {b:?} vs {ours:?}",
            JOINT_NAMES[j]
        );
    }
}

/// pybullet's procedural object 000 as its wheel (pybullet 3.2.7) ships it: a URDF whose one
/// collision mesh is an OBJ of five convex parts (`o convex_0` …), scaled by 0.015, and no
/// separate object mesh.
#[test]
fn formats_a_pybullet_object_loads_its_parts_as_pieces_and_its_surface_from_them() {
    let dir = field_fixture("pybullet_layout").join("000");
    let found = dualgrasp::object::discover(&field_fixture("pybullet_layout")).unwrap();
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].name, "000");
    assert_eq!(found[0].path, dir.join("000.urdf"));
    let model = ObjectModel::load(
        ObjectInput::parse(dir.to_str().unwrap()),
        "000",
        Scaling::Metric,
        &ObjectOptions {
            sdf: SdfParams {
                voxel: 0.002,
                ..Default::default()
            },
            n_surface: 400,
            ..Default::default()
        },
    )
    .unwrap();
    let files = urdf::piece_files(&dir.join("000.urdf")).unwrap();
    assert_eq!(
        files,
        (0..5)
            .map(|k| format!("000.obj#convex_{k}"))
            .collect::<Vec<_>>()
    );
    let pieces = model.convex().unwrap();
    assert_eq!(pieces.pieces.len(), 5);
    assert!(matches!(pieces.source, PieceSource::Urdf { .. }));
    // The URDF's 0.015 applies: the file spans several units, the object centimetres.
    let size = model.bounds.extent().max();
    assert!((0.04..0.2).contains(&size), "{size} m across");
    // The surface is the pieces' skin: no sample lies inside the union (on a face two
    // parts share), every one is on the collided surface.
    let union = model.collision_sdf().unwrap();
    let worst = model
        .surface
        .iter()
        .map(|s| union.distance(&s.position).abs())
        .fold(0.0f64, f64::max);
    assert!(
        worst < 0.0015,
        "a surface sample lies {worst} m off the pieces' union"
    );
    // The optimiser's grid agrees in sign with the union's away from the surface.
    let b = model.bounds;
    let mut disagree = 0;
    let mut counted = 0;
    for i in 0..12 {
        for j in 0..12 {
            for k in 0..12 {
                let f = |a: f64, lo: f64, hi: f64| lo + (hi - lo) * (a + 0.5) / 12.0;
                let p = Point3::new(
                    f(i as f64, b.min.x, b.max.x),
                    f(j as f64, b.min.y, b.max.y),
                    f(k as f64, b.min.z, b.max.z),
                );
                let d = union.distance(&p);
                if d.abs() > 0.004 {
                    counted += 1;
                    if (model.sdf.distance(&p) > 0.0) != (d > 0.0) {
                        disagree += 1;
                    }
                }
            }
        }
    }
    assert!(
        counted > 500 && disagree == 0,
        "{disagree} of {counted} points disagree in sign"
    );
}

/// A multi-part OBJ whose one part is concave is refused, naming the part.
#[test]
fn formats_a_concave_part_of_a_multi_part_collision_obj_is_named() {
    let dir = temp_dir("multipart_concave");
    let mut obj = String::new();
    // Part one: a unit cube (convex).
    obj.push_str("o good\n");
    for v in [
        [0., 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [1., 0., 1.],
        [1., 1., 1.],
        [0., 1., 1.],
    ] {
        obj.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
    }
    for f in [
        [1, 3, 2],
        [1, 4, 3],
        [5, 6, 7],
        [5, 7, 8],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 4, 8],
        [3, 8, 7],
        [4, 1, 5],
        [4, 5, 8],
    ] {
        obj.push_str(&format!("f {} {} {}\n", f[0], f[1], f[2]));
    }
    // Part two: an L-shaped prism (concave), beside it.
    obj.push_str("o bent\n");
    let l = [[2., 0.], [4., 0.], [4., 1.], [3., 1.], [3., 2.], [2., 2.]];
    for z in [0., 1.] {
        for p in l {
            obj.push_str(&format!("v {} {} {z}\n", p[0], p[1]));
        }
    }
    // Bottom and top by a fan, and the six sides (the notch's sides have vertices on both
    // sides of their planes).
    for k in 1..5 {
        obj.push_str(&format!("f 9 {} {}\n", 10 + k, 9 + k));
        obj.push_str(&format!("f 15 {} {}\n", 15 + k, 16 + k));
    }
    for k in 0..6 {
        let (a, b) = (9 + k, 9 + (k + 1) % 6);
        obj.push_str(&format!("f {a} {b} {}\n", b + 6));
        obj.push_str(&format!("f {a} {} {}\n", b + 6, a + 6));
    }
    std::fs::write(dir.join("parts.obj"), obj).unwrap();
    std::fs::write(
        dir.join("thing.urdf"),
        r#"<robot name="thing"><link name="l"><collision><geometry><mesh filename="parts.obj"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let err = urdf::read(&dir.join("thing.urdf")).unwrap_err().to_string();
    assert!(
        err.contains("part `bent`") && err.contains("not convex"),
        "{err}"
    );
}
