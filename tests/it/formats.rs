//! The field's files: objects in the DexGraspNet/BimanGrasp layout (`coacd/coacd.urdf`)
//! read as the objects of a run, and (below) grasps exported to BimanGrasp's and
//! DexGraspBench's files and read back.
use std::path::{Path, PathBuf};

use dualgrasp::object::{urdf, Mesh, ObjectError, ObjectInput, ObjectModel, ObjectOptions, PieceSource, PreparedMesh, Scaling, SdfParams, Units};
use nalgebra::Point3;

use crate::common::{pipeline, temp_dir, text, write_obj};

/// An axis-aligned box as a closed outward mesh.
fn cuboid(min: [f64; 3], max: [f64; 3]) -> Mesh {
    let v: Vec<Point3<f64>> = (0..8)
        .map(|i| Point3::new(if i & 1 == 0 { min[0] } else { max[0] }, if i & 2 == 0 { min[1] } else { max[1] }, if i & 4 == 0 { min[2] } else { max[2] }))
        .collect();
    let faces = vec![
        [0, 2, 1], [1, 2, 3], // z min
        [4, 5, 6], [5, 7, 6], // z max
        [0, 1, 4], [1, 5, 4], // y min
        [2, 6, 3], [3, 6, 7], // y max
        [0, 4, 2], [2, 4, 6], // x min
        [1, 3, 5], [3, 7, 5], // x max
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
    write_obj(&coacd.join("decomposed.obj"), &cuboid([-1.0, -0.5, -0.5], [1.0, 0.5, 0.5]));
    write_obj(&coacd.join("coacd_convex_piece_0.obj"), &cuboid([-1.0, -0.5, -0.5], [0.0, 0.5, 0.5]));
    write_obj(&coacd.join("coacd_convex_piece_1.obj"), &cuboid([0.0, -0.5, -0.5], [1.0, 0.5, 0.5]));
    let collisions: String = pieces
        .iter()
        .map(|p| format!(r#"<collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="{p}" scale="1 1 1"/></geometry></collision>"#))
        .collect::<Vec<_>>()
        .join("\n    ");
    std::fs::write(coacd.join("coacd.urdf"), URDF.replace("PIECES", &collisions)).unwrap();
    coacd.join("coacd.urdf")
}

const PIECES: [&str; 2] = ["coacd_convex_piece_0.obj", "coacd_convex_piece_1.obj"];

fn options() -> ObjectOptions {
    ObjectOptions { sdf: SdfParams { voxel: 0.004, ..Default::default() }, n_surface: 200, ..Default::default() }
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
    let model = ObjectModel::load(input, "boxy", Scaling::Factor { scale: 0.06 }, &options()).unwrap();
    // The mesh: 2 × 1 × 1 file units times 0.06, centred.
    let e = model.bounds.extent();
    assert!((e.x - 0.12).abs() < 1e-12 && (e.y - 0.06).abs() < 1e-12 && (e.z - 0.06).abs() < 1e-12, "{e:?}");
    let convex = model.convex().unwrap();
    assert_eq!(convex.pieces.len(), 2, "the URDF's two pieces, not a decomposition");
    assert_eq!(convex.source, PieceSource::Urdf { urdf: u.display().to_string(), files: PIECES.map(String::from).to_vec() });
    // Each piece is its half of the scaled box: x in [-0.06, 0] and [0, 0.06].
    let mut xs: Vec<(f64, f64)> = convex.pieces.iter().map(|p| (p.bounds().min.x, p.bounds().max.x)).collect();
    xs.sort_by(|a, b| a.0.total_cmp(&b.0));
    for ((lo, hi), (elo, ehi)) in xs.iter().zip([(-0.06, 0.0), (0.0, 0.06)]) {
        assert!((lo - elo).abs() < 1e-12 && (hi - ehi).abs() < 1e-12, "{xs:?}");
    }
    // The grasp record's loader gives the same pieces.
    let p = PreparedMesh::load(ObjectInput::parse(u.to_str().unwrap()), "boxy", Scaling::Factor { scale: 0.06 }, Units::Metres).unwrap();
    assert_eq!(p.convex("boxy", &Default::default(), None).unwrap().pieces, convex.pieces);
}

#[test]
fn formats_bad_layout_objects_get_errors_naming_the_file_and_the_fix() {
    let dir = temp_dir("formats-bad-objects");
    let load = |u: &Path, scaling| PreparedMesh::load(ObjectInput::Urdf(u.into()), "x", scaling, Units::Metres).map(|_| ()).unwrap_err();
    let factor = Scaling::Factor { scale: 0.06 };

    // A URDF that does not parse.
    let u = layout_object(&dir, "unparsable", &PIECES);
    std::fs::write(&u, "<robot name=\"r\"><link name=\"a\"><collision>").unwrap();
    let e = load(&u, factor);
    assert!(matches!(e, ObjectError::Urdf { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains(&u.display().to_string()) && msg.contains("does not parse") && msg.contains("fix the XML"), "{msg}");

    // A piece that is not there.
    let u = layout_object(&dir, "missing", &["coacd_convex_piece_0.obj", "coacd_convex_piece_7.obj"]);
    let msg = load(&u, factor).to_string();
    assert!(msg.contains("coacd_convex_piece_7.obj") && msg.contains("is missing") && msg.contains("restore the file"), "{msg}");

    // A piece that is not convex.
    let u = layout_object(&dir, "concave", &PIECES);
    let bad = u.parent().unwrap().join("coacd_convex_piece_1.obj");
    write_obj(&bad, &l_shape());
    let e = load(&u, factor);
    assert!(matches!(e, ObjectError::NonConvexPiece { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains(&bad.display().to_string()) && msg.contains("not convex") && msg.contains("CoACD"), "{msg}");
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
    layout_object(&objects, "broken", &["coacd_convex_piece_0.obj", "coacd_convex_piece_9.obj"]);
    let out = dir.join("run");
    let args = [
        "run", "--objects", objects.to_str().unwrap(), "--batch", "2", "--iters", "200", "--variants", "baseline", "--validate", "--scaling", "factor", "--scale", "0.06",
        "--out", out.to_str().unwrap(), "--quiet",
    ];
    let o = pipeline(&args);
    let all = text(&o);
    // Exit 1: outputs written, one object failed.
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("coacd_convex_piece_9.obj"), "the broken object's error names its missing piece: {all}");
    let cell = out.join("baseline").join("boxy");
    assert!(cell.join("validation.json").is_file(), "the good object was validated: {all}");
    let grasps: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(cell.join("grasps.json")).unwrap()).unwrap();
    assert_eq!(grasps["source"]["input"], u.display().to_string());
    assert_eq!(grasps["source"]["scaling"], serde_json::json!({"Factor": {"scale": 0.06}}));
    assert_eq!(grasps["grasps"].as_array().unwrap().len(), 2);
    let failed = std::fs::read_to_string(out.join("baseline").join("broken").join("error.txt")).unwrap();
    assert!(failed.contains("coacd_convex_piece_9.obj") && failed.contains("is missing"), "{failed}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## Collision geometry"), "{summary}");
    assert!(summary.contains("`boxy`: the 2 pieces of") && summary.contains("`coacd_convex_piece_0.obj`, `coacd_convex_piece_1.obj`"), "{summary}");
    // `pipeline report` rebuilds the same tables.
    let o = pipeline(&["report", out.to_str().unwrap()]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(out.join("summary.md")).unwrap(), summary);
}
