//! Tests of the `pipeline` command line as a user runs it.
use std::process::{Command, Output};

use mujoco_rs::prelude::*;

fn pipeline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .args(args)
        .current_dir(crate::common::repo_root())
        .output()
        .expect("the pipeline binary runs")
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

#[test]
fn scene_writes_a_standalone_mjcf_that_mujoco_loads() {
    let dir = crate::common::temp_dir("cli_scene");
    let file = dir.join("bottle.xml");
    let out = pipeline(&["scene", "--object", "bottle", "--rho", "500", "--out", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("bottle"), "{}", text(&out));
    let model = MjModel::from_xml(&file).expect("the scene loads");
    assert_eq!(model.ffi().nu, 44);
}

#[test]
fn a_missing_mesh_is_named_and_the_exit_code_says_so() {
    let dir = crate::common::temp_dir("cli_missing");
    let out = pipeline(&["scene", "--object", "no/such/mesh.stl", "--out", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(text(&out).contains("no/such/mesh.stl"), "{}", text(&out));
}

#[test]
fn one_bad_object_does_not_stop_the_others() {
    let dir = crate::common::temp_dir("cli_partial");
    let bad = dir.join("broken.obj");
    std::fs::write(&bad, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let out_dir = dir.join("scenes");
    let out = pipeline(&["scene", "--object", bad.to_str().unwrap(), "--object", "ball", "--out", out_dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(out_dir.join("ball.xml").is_file(), "the good object's scene is written");
    assert!(!out_dir.join("broken.xml").exists());
    assert!(text(&out).contains("broken.obj"), "{}", text(&out));
}

#[test]
fn unknown_options_and_bad_values_are_usage_errors() {
    let out = pipeline(&["scene", "--no-such-flag"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--no-such-flag"), "{}", text(&out));
    let out = pipeline(&["scene", "--object", "ball", "--rho=-5"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--rho"), "{}", text(&out));
}
