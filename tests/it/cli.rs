//! Tests of the `pipeline` command line as a user runs it.
use mujoco_rs::prelude::*;

use crate::common::{pipeline, text, write_obj};

#[test]
fn scene_writes_a_standalone_mjcf_that_mujoco_loads() {
    let dir = crate::common::temp_dir("cli_scene");
    let file = dir.join("bottle.xml");
    let out = pipeline(&[
        "scene",
        "--object",
        "bottle",
        "--rho",
        "500",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("bottle"), "{}", text(&out));
    let model = MjModel::from_xml(&file).expect("the scene loads");
    assert_eq!(model.ffi().nu, 44);
}

/// `scene --out X.xml` with several objects is refused (exit 2) naming the way out, rather
/// than making a folder named `X.xml`.
#[test]
fn scene_refuses_one_xml_file_for_several_objects_and_names_the_way_out() {
    let dir = crate::common::temp_dir("cli_scene_xml_many");
    let out = dir.join("two.xml");
    let o = pipeline(&[
        "scene",
        "--object",
        "ball",
        "--object",
        "box",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("one --object") && text(&o).contains("folder"),
        "{}",
        text(&o)
    );
    assert!(!out.exists(), "nothing written");
}

#[test]
fn a_missing_mesh_is_named_and_the_exit_code_says_so() {
    let dir = crate::common::temp_dir("cli_missing");
    let out = pipeline(&[
        "scene",
        "--object",
        "no/such/mesh.stl",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(text(&out).contains("no/such/mesh.stl"), "{}", text(&out));
}

#[test]
fn one_bad_object_does_not_stop_the_others() {
    let dir = crate::common::temp_dir("cli_partial");
    let bad = dir.join("broken.obj");
    std::fs::write(&bad, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let out_dir = dir.join("scenes");
    let out = pipeline(&[
        "scene",
        "--object",
        bad.to_str().unwrap(),
        "--object",
        "ball",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        out_dir.join("ball.xml").is_file(),
        "the good object's scene is written"
    );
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

#[test]
fn objects_take_a_comma_separated_list_and_refuse_two_of_one_name() {
    let dir = crate::common::temp_dir("cli_object_list");
    let out = dir.join("opt");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "box,mug",
        "--batch",
        "1",
        "--iters",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    for name in ["box", "mug"] {
        assert!(
            grasps_of(&out, name)
                .as_array()
                .is_some_and(|g| g.len() == 1),
            "{name}: {}",
            text(&o)
        );
    }
    assert!(!out.join("can").exists(), "only the listed objects");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "box,box",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "a usage error: {}", text(&o));
    assert!(
        text(&o).contains("two objects are named `box`"),
        "{}",
        text(&o)
    );
    let o = pipeline(&[
        "optimize",
        "--objects",
        "box,,mug",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text(&o).contains("an empty item"), "{}", text(&o));
    let o = pipeline(&[
        "optimize",
        "--objects",
        "box,no/such/mesh.stl",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("no/such/mesh.stl") && text(&o).contains("comma-separated list"),
        "{}",
        text(&o)
    );
}

fn grasps_of(dir: &std::path::Path, object: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join(object).join("grasps.json")).unwrap();
    serde_json::from_str::<serde_json::Value>(&text).unwrap()["grasps"].clone()
}

#[test]
fn optimize_writes_grasps_history_config_and_summary() {
    let dir = crate::common::temp_dir("cli_optimize");
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    write_obj(
        &objects.join("ball.obj"),
        &dualgrasp::object::embedded("ball").unwrap(),
    );
    let out = dir.join("run");
    let o = pipeline(&[
        "optimize",
        "--objects",
        objects.to_str().unwrap(),
        "--batch",
        "4",
        "--iters",
        "60",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let grasps = grasps_of(&out, "ball");
    assert_eq!(grasps.as_array().unwrap().len(), 4);
    assert_eq!(grasps[0]["left"].as_array().unwrap().len(), 31);
    assert_eq!(grasps[0]["right"].as_array().unwrap().len(), 31);
    for term in dualgrasp::energy::EnergyBreakdown::NAMES {
        assert!(
            grasps[0]["energy"][term].is_number(),
            "energy term {term} missing"
        );
    }
    let history = std::fs::read_to_string(out.join("ball/history.csv")).unwrap();
    assert!(
        history.starts_with("iteration,") && history.lines().count() > 2,
        "{history}"
    );
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["variant"], "baseline");
    assert_eq!(config["optimize"]["iters"], 60);
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(
        summary.lines().nth(1).unwrap().starts_with("ball,ok,4,"),
        "{summary}"
    );
}

#[test]
fn optimize_gives_the_same_grasps_with_one_or_two_threads() {
    let dir = crate::common::temp_dir("cli_optimize_threads");
    let run = |threads: &str| {
        let out = dir.join(format!("t{threads}"));
        let o = pipeline(&[
            "optimize",
            "--objects",
            "embedded",
            "--batch",
            "3",
            "--iters",
            "40",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        grasps_of(&out, "mug")
    };
    assert_eq!(run("1"), run("2"));
}

/// `optimize` writes no wall-clock timings or thread count into grasps.json (the record's
/// one writer zeroes them), so two runs with the same seed give the same bytes.
#[test]
fn optimize_files_are_the_same_bytes_with_one_or_two_threads() {
    let dir = crate::common::temp_dir("cli_optimize_bytes");
    let run = |threads: &str| {
        let out = dir.join(format!("t{threads}"));
        let o = pipeline(&[
            "optimize",
            "--objects",
            "ball",
            "--batch",
            "2",
            "--iters",
            "20",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        ["config.json", "ball/grasps.json", "ball/history.csv"]
            .map(|f| std::fs::read(out.join(f)).unwrap())
    };
    let (one, two) = (run("1"), run("2"));
    assert!(one == two, "files differ between --threads 1 and 2");
    let grasps: serde_json::Value = serde_json::from_slice(&one[1]).unwrap();
    assert_eq!(grasps["timings"]["anneal_seconds"], 0.0);
    assert_eq!(grasps["settings"]["threads"], 0);
}

#[test]
fn optimize_reports_a_broken_mesh_and_goes_on() {
    let dir = crate::common::temp_dir("cli_optimize_broken");
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    write_obj(
        &objects.join("can.obj"),
        &dualgrasp::object::embedded("can").unwrap(),
    );
    std::fs::write(
        objects.join("broken.stl"),
        b"solid x\nfacet normal 0 0 1\nendsolid\n",
    )
    .unwrap();
    let out = dir.join("run");
    let o = pipeline(&[
        "optimize",
        "--objects",
        objects.to_str().unwrap(),
        "--batch",
        "2",
        "--iters",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("broken"), "{}", text(&o));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(summary.contains("broken,failed"), "{summary}");
    assert!(summary.contains("can,ok,2,"), "{summary}");
    assert!(out.join("can/grasps.json").is_file());
}

#[test]
fn optimize_refuses_an_unknown_variant_naming_the_known_ones() {
    let o = pipeline(&["optimize", "--variant", "both"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("baseline"), "{}", text(&o));
}

#[test]
fn optimize_left_only_records_which_hand_is_active() {
    let dir = crate::common::temp_dir("cli_optimize_left");
    let out = dir.join("run");
    let o = pipeline(&[
        "optimize",
        "--variant",
        "left",
        "--batch",
        "2",
        "--iters",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let grasps = grasps_of(&out, "can");
    assert!(
        grasps
            .as_array()
            .unwrap()
            .iter()
            .all(|g| g["hands"] == "left"),
        "{grasps}"
    );
}

/// SpringGrasp's variants from the command line: `spring` records its optimised gains,
/// `convex` its convex E_fc, and a bad spring setting is refused naming the field.
#[test]
fn optimize_runs_the_springgrasp_variants() {
    let dir = crate::common::temp_dir("cli_optimize_springgrasp");
    let out = dir.join("spring");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "can",
        "--variant",
        "spring",
        "--batch",
        "2",
        "--iters",
        "40",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let grasps = grasps_of(&out, "can");
    for g in grasps.as_array().unwrap() {
        assert_eq!(g["log_gains"].as_array().map(|a| a.len()), Some(8), "{g}");
        assert!(g["energy"]["spring"].as_f64().unwrap() != 0.0, "{g}");
    }
    let out = dir.join("convex");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "can",
        "--variant",
        "convex",
        "--batch",
        "1",
        "--iters",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["energy"]["fc_form"], "convex", "{config}");
    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"weights": {"w_spring": 1}, "spring": {"squeeze_depth": -0.01}}"#,
    )
    .unwrap();
    let o = pipeline(&[
        "optimize",
        "--config",
        bad.to_str().unwrap(),
        "--out",
        dir.join("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("spring.squeeze_depth"), "{}", text(&o));
}

#[test]
fn optimize_takes_an_energy_config_and_refuses_unknown_keys() {
    let dir = crate::common::temp_dir("cli_optimize_config");
    let good = dir.join("energy.json");
    std::fs::write(&good, r#"{"weights": {"w_contact_sep": 7.5}}"#).unwrap();
    let out = dir.join("run");
    let o = pipeline(&[
        "optimize",
        "--config",
        good.to_str().unwrap(),
        "--batch",
        "1",
        "--iters",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["energy"]["weights"]["w_contact_sep"], 7.5);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"weights": {"w_sepp": 1}}"#).unwrap();
    let o = pipeline(&[
        "optimize",
        "--config",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("w_sepp") && text(&o).contains("bad.json"),
        "{}",
        text(&o)
    );
}

/// `optimize --config` takes `run --config`'s format (`{"energy": {"<variant>": ...}}`) as
/// well as a bare energy config.
#[test]
fn optimize_takes_the_run_config_format_too() {
    let dir = crate::common::temp_dir("cli_optimize_run_config");
    let config = dir.join("run_config.json");
    std::fs::write(
        &config,
        r#"{"energy": {"sep": {"weights": {"w_contact_sep": 7.5}}}}"#,
    )
    .unwrap();
    let out = dir.join("run");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "ball",
        "--variant",
        "sep",
        "--config",
        config.to_str().unwrap(),
        "--batch",
        "1",
        "--iters",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(written["energy"]["weights"]["w_contact_sep"], 7.5);
    // An energy for another variant than the one run is refused, naming it.
    let o = pipeline(&[
        "optimize",
        "--objects",
        "ball",
        "--variant",
        "baseline",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("`sep`"), "{}", text(&o));
    // A bad value is a usage error naming its key.
    std::fs::write(&config, r#"{"energy": {"sep": {"uncertain_margin": -1}}}"#).unwrap();
    let o = pipeline(&[
        "optimize",
        "--objects",
        "ball",
        "--variant",
        "sep",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("energy.sep") && text(&o).contains("uncertain_margin"),
        "{}",
        text(&o)
    );
}

/// The CSV files stay well-formed for an object named like `a,b.stl` or with a quote (they
/// are written with the csv crate: such a name is one quoted field).
#[test]
fn optimize_and_validate_csv_files_survive_commas_and_quotes_in_object_names() {
    let dir = crate::common::temp_dir("cli_csv_names");
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    let names = ["a,b", "say \"hi\""];
    for n in names {
        write_obj(
            &objects.join(format!("{n}.obj")),
            &dualgrasp::object::embedded("ball").unwrap(),
        );
    }
    let opt = dir.join("opt");
    let o = pipeline(&[
        "optimize",
        "--objects",
        objects.to_str().unwrap(),
        "--batch",
        "1",
        "--iters",
        "10",
        "--out",
        opt.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let val = dir.join("val");
    let o = pipeline(&[
        "validate",
        "--grasps",
        opt.to_str().unwrap(),
        "--rho",
        "500",
        "--out",
        val.to_str().unwrap(),
    ]);
    assert!(o.status.code() == Some(0), "{}", text(&o));
    assert!(
        !val.join("a,b").join("motion.csv").exists(),
        "motion.csv only with --motion"
    );
    let read = |p: std::path::PathBuf| -> Vec<csv::StringRecord> {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        r.records().map(|x| x.unwrap()).collect()
    };
    for file in [opt.join("summary.csv"), val.join("summary.csv")] {
        let rows = read(file.clone());
        assert_eq!(rows.len(), 3, "{}", file.display());
        assert!(
            rows.iter().all(|r| r.len() == rows[0].len()),
            "{}: ragged rows",
            file.display()
        );
        let mut got: Vec<&str> = rows[1..].iter().map(|r| &r[0]).collect();
        got.sort();
        assert_eq!(got, names, "{}", file.display());
        assert!(
            rows[1..].iter().all(|r| &r[1] == "ok"),
            "{}",
            file.display()
        );
    }
    let history = read(opt.join("a,b").join("history.csv"));
    assert!(history.len() > 2 && history.iter().all(|r| r.len() == history[0].len()));
}

/// A grasps file that cannot be read is reported, and its summary.csv row has as many
/// fields as the header (the reason in `status`).
#[test]
fn validate_reports_an_unreadable_grasps_file_in_a_well_formed_row() {
    let dir = crate::common::temp_dir("cli_validate_broken");
    let opt = dir.join("opt");
    std::fs::create_dir_all(opt.join("broken")).unwrap();
    std::fs::write(opt.join("broken/grasps.json"), "{not json").unwrap();
    let val = dir.join("val");
    let o = pipeline(&[
        "validate",
        "--grasps",
        opt.to_str().unwrap(),
        "--out",
        val.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let summary = std::fs::read_to_string(val.join("summary.csv")).unwrap();
    let mut lines = summary.lines();
    let header = lines.next().unwrap();
    let row = lines.next().unwrap();
    assert!(row.starts_with("broken,failed: "), "{summary}");
    assert_eq!(
        row.split(',').count(),
        header.split(',').count(),
        "{summary}"
    );
}

#[test]
fn validate_and_replay_work_on_optimiser_output() {
    let dir = crate::common::temp_dir("cli_validate");
    let opt = dir.join("opt");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "ball",
        "--batch",
        "3",
        "--iters",
        "300",
        "--out",
        opt.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let val = dir.join("val");
    let o = pipeline(&[
        "validate",
        "--grasps",
        opt.to_str().unwrap(),
        "--rho",
        "5000,500",
        "--motion",
        "--out",
        val.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("ρ=5000") && text(&o).contains("ball"),
        "{}",
        text(&o)
    );
    let summary = std::fs::read_to_string(val.join("summary.csv")).unwrap();
    assert!(summary.starts_with("object,status,density,"), "{summary}");
    assert!(
        summary.contains("ball,ok,5000,") && summary.contains("ball,ok,500,"),
        "{summary}"
    );
    let header = summary.lines().next().unwrap();
    assert!(
        header.ends_with(",convex_fc_measured,convex_fc_held_mean,convex_fc_failed_mean"),
        "{header}"
    );
    assert!(
        summary
            .lines()
            .all(|l| l.split(',').count() == header.split(',').count()),
        "{summary}"
    );
    let tests = std::fs::read_to_string(val.join("ball/tests.csv")).unwrap();
    assert!(tests.starts_with(dualgrasp::validate::TESTS_CSV_HEADER));
    // --motion: every simulated test has its samples, the last one at the test's end.
    let motion = std::fs::read_to_string(val.join("ball/motion.csv")).unwrap();
    assert!(
        motion.starts_with(dualgrasp::validate::MOTION_CSV_HEADER),
        "{}",
        &motion[..200.min(motion.len())]
    );
    let mut tests_csv = csv::Reader::from_reader(tests.as_bytes());
    for t in tests_csv
        .records()
        .map(Result::unwrap)
        .filter(|t| &t[3] != "-")
    {
        let prefix = format!("ball,{},{},{},{},", &t[1], &t[2], &t[3], &t[8]);
        assert!(
            motion.lines().any(|l| l.starts_with(&prefix)),
            "no sample {prefix}"
        );
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(val.join("ball/validation.json")).unwrap())
            .unwrap();
    assert_eq!(v["grasps"].as_array().unwrap().len(), 3);
    for g in v["grasps"].as_array().unwrap() {
        for d in g["densities"].as_array().unwrap() {
            let fc = &d["convex_fc"];
            assert!(
                fc["value"].is_number() != fc["missing"].is_object(),
                "a value or a reason: {fc}"
            );
        }
    }
    assert_eq!(v["tests"].as_array().unwrap().len(), 6);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(val.join("validation.json")).unwrap())
            .unwrap();
    assert_eq!(cfg["protocol"], "gravity6");

    let xml = dir.join("replay.xml");
    let grasps = opt.join("ball/grasps.json");
    let o = pipeline(&[
        "replay",
        "--grasps",
        grasps.to_str().unwrap(),
        "--index",
        "1",
        "--rho",
        "800",
        "--out",
        xml.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let model = MjModel::from_xml(&xml).expect("the replay scene loads");
    assert_eq!(model.ffi().nkey, 3);
    for key in ["pregrasp", "grasp", "squeeze"] {
        assert!(
            model
                .name_to_id(mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_KEY, key)
                .is_some(),
            "keyframe {key}"
        );
    }
    // Under `force6` the replay has the validator's fingers, arms and 0.1 kg object.
    let xml6 = dir.join("replay_force6.xml");
    let o = pipeline(&[
        "replay",
        "--grasps",
        grasps.to_str().unwrap(),
        "--protocol",
        "force6",
        "--out",
        xml6.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let m6 = MjModel::from_xml(&xml6).expect("the force6 replay scene loads");
    use mujoco_rs::wrappers::mj_model::MjtObjBase;
    let thj5 = m6
        .name_to_id(MjtObjBase::mjOBJ_ACTUATOR, "rh_A_THJ5")
        .unwrap();
    assert!(
        (m6.actuator_gainprm()[thj5][0] - 0.4).abs() < 1e-12,
        "THJ5's kp"
    );
    assert!(m6
        .name_to_id(MjtObjBase::mjOBJ_JOINT, "rh_arm_RotZJ")
        .is_some());
    let body = m6
        .name_to_id(MjtObjBase::mjOBJ_BODY, dualgrasp::scene::OBJECT_BODY)
        .unwrap();
    // 0.1 kg to the precision the XML prints the density with (at ρ = 500 it would be kilograms).
    assert!(
        (m6.body_mass()[body] - 0.1).abs() < 1e-6,
        "{}",
        m6.body_mass()[body]
    );
    let o = pipeline(&[
        "replay",
        "--grasps",
        grasps.to_str().unwrap(),
        "--index",
        "9",
        "--out",
        xml.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("index 9"), "{}", text(&o));
}

#[test]
fn validate_names_a_missing_grasps_path_and_the_way_out() {
    let o = pipeline(&["validate", "--grasps", "no/such/run"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("no/such/run") && text(&o).contains("pipeline optimize"),
        "{}",
        text(&o)
    );
    let o = pipeline(&["validate", "--grasps", "x", "--protocol", "isaac"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("gravity6"), "{}", text(&o));
}

/// `scripts/hold_motion.py` reads a `validate --motion` folder: judged at the full hold it
/// counts the validator's own successes, and it refuses a `--fail-fast` folder (whose
/// tests stop early). Skipped, saying so, without python3.
#[test]
fn hold_motion_script_reads_the_motion_and_counts_the_validators_successes() {
    if !crate::common::python3() {
        return;
    }
    let dir = crate::common::temp_dir("cli_hold_motion");
    let opt = dir.join("opt");
    let o = pipeline(&[
        "optimize",
        "--objects",
        "can",
        "--batch",
        "4",
        "--iters",
        "2000",
        "--out",
        opt.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let script = crate::common::repo_root().join("scripts/hold_motion.py");
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "validate",
            "--grasps",
            opt.to_str().unwrap(),
            "--rho",
            "5000,500",
            "--motion",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = pipeline(&args);
        assert!(o.status.success(), "{}", text(&o));
        std::process::Command::new("python3")
            .arg(&script)
            .arg(out)
            .output()
            .unwrap()
    };
    let full = dir.join("full");
    let o = run(&full, &[]);
    let printed = text(&o);
    assert!(o.status.success(), "{printed}");
    let tests = std::fs::read_to_string(full.join("can/tests.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(tests.as_bytes());
    let (mut held, mut passed) = (std::collections::BTreeSet::new(), 0);
    for r in reader.records().map(Result::unwrap) {
        if &r[3] != "-" && &r[11] == "true" {
            held.insert((r[1].to_string(), r[2].to_string()));
        }
        passed += (&r[4] == "true") as usize;
    }
    assert!(
        !held.is_empty(),
        "a grasp held, so the count means something: {printed}"
    );
    for t in ["0.5", "1.0", "1.5"] {
        let line = printed
            .lines()
            .find(|l| l.starts_with(&format!("hold judged at {t} s")))
            .unwrap_or_else(|| panic!("{printed}"));
        assert!(
            line.contains(&format!("held {} -> ", held.len())),
            "{line}: the validator held {}",
            held.len()
        );
    }
    assert!(
        printed.contains("creep at 1 s")
            && printed.contains("early pass by extrapolated creep, k = 5"),
        "{printed}"
    );
    let svg = dir.join("motion.svg");
    let o = std::process::Command::new("python3")
        .arg(&script)
        .arg(&full)
        .arg("--svg")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let drawn = std::fs::read_to_string(&svg).unwrap();
    assert!(
        drawn.starts_with("<svg")
            && drawn.trim_end().ends_with("</svg>")
            && drawn.contains(&format!("gravity6: {passed} holds pass")),
        "{}",
        &drawn[..300.min(drawn.len())]
    );
    let o = run(&dir.join("fast"), &["--fail-fast"]);
    assert!(
        !o.status.success() && text(&o).contains("--fail-fast"),
        "{}",
        text(&o)
    );
}

/// `bench validate --config` takes a run config's validation; a bad one is refused before
/// any work, naming the key.
#[test]
fn bench_validate_refuses_a_bad_validation_config_naming_the_key() {
    let dir = crate::common::temp_dir("cli_bench_config");
    let mut validation =
        serde_json::to_value(dualgrasp::validate::ValidationConfig::default()).unwrap();
    validation["physics"]["timestep"] = serde_json::json!(-1.0);
    let file = dir.join("run.json");
    std::fs::write(
        &file,
        serde_json::json!({ "validation": validation }).to_string(),
    )
    .unwrap();
    let o = pipeline(&["bench", "validate", "--config", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("physics.timestep must be a positive number"),
        "{}",
        text(&o)
    );
}

#[test]
fn one_hand_script_counts_what_the_run_held() {
    if !crate::common::python3() {
        return;
    }
    let dir = crate::common::temp_dir("cli_one_hand");
    let run = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        "left",
        "--batch",
        "4",
        "--iters",
        "2000",
        "--rho",
        "2000,500",
        "--protocol",
        "bimangrasp",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    let script = crate::common::repo_root().join("scripts/one_hand.py");
    let o = std::process::Command::new("python3")
        .arg(&script)
        .arg(&run)
        .arg("--variants")
        .arg("left")
        .output()
        .unwrap();
    let printed = text(&o);
    assert!(o.status.success(), "{printed}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let left = summary["variants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["key"] == "left")
        .unwrap();
    let held: Vec<String> = left["success"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["count"].to_string())
        .collect();
    let line = format!("held at ρ = 2000 / 500: {} of 4", held.join(" / "));
    assert!(printed.contains(&line), "want {line:?} in {printed}");
    assert!(
        printed.contains("| E_fc at the grasp | grasps |") && printed.contains("| ball | – |"),
        "{printed}"
    );
    let o = std::process::Command::new("python3")
        .arg(&script)
        .arg(&run)
        .arg("--variants")
        .arg("right")
        .output()
        .unwrap();
    assert!(
        !o.status.success() && text(&o).contains("has no variant right"),
        "{}",
        text(&o)
    );
}

/// `scripts/bench_agreement.py` joins a run's `force6` outcomes with the benchmark's verdicts
/// grasp by grasp: here the verdicts are ours but for grasp 0 (flipped) and grasp 1 (gated
/// by the benchmark at its pregrasp), so the table must count exactly those.
#[test]
fn bench_agreement_script_counts_the_grasps_each_verdict_holds() {
    if !crate::common::python3() {
        return;
    }
    let dir = crate::common::temp_dir("cli_bench_agreement");
    let run = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        "baseline",
        "--batch",
        "4",
        "--iters",
        "2000",
        "--protocol",
        "force6",
        "--rho",
        "500",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    let tests = std::fs::read_to_string(run.join("baseline/ball/tests.csv")).unwrap();
    let mut ours = [false; 4];
    for line in tests.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        ours[f[1].parse::<usize>().unwrap()] = f[11] == "true";
    }
    std::fs::create_dir_all(run.join("benchmark")).unwrap();
    let mut csv = String::from("object,grasp,bench,bench_delta_pos_m,bench_delta_angle_deg,bench_ho_pene_m,bench_contact_num\n");
    for (g, &held) in ours.iter().enumerate() {
        let (bench, motion) = match g {
            0 => (!held, if held { 0.2 } else { 0.001 }),
            1 => (false, 100.0),
            _ => (held, if held { 0.001 } else { 0.2 }),
        };
        csv.push_str(&format!(
            "ball,{g},{},{motion},{motion},0.002,8\n",
            if bench { "True" } else { "False" }
        ));
    }
    std::fs::write(run.join("benchmark/baseline.csv"), csv).unwrap();
    let o = std::process::Command::new("python3")
        .arg(crate::common::repo_root().join("scripts/bench_agreement.py"))
        .arg(&run)
        .output()
        .unwrap();
    let printed = text(&o);
    assert!(o.status.success(), "{printed}");
    let agree = 2 + usize::from(!ours[1]);
    let row = printed
        .lines()
        .find(|l| l.starts_with("| `baseline` |"))
        .unwrap_or_else(|| panic!("{printed}"));
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    let held = ours.iter().filter(|h| **h).count();
    assert_eq!(cells[2], "4");
    assert_eq!(cells[4], format!("{held} ({:.1} %)", 25.0 * held as f64));
    assert_eq!(
        cells[9],
        format!("{agree} ({:.1} %)", 25.0 * agree as f64),
        "{printed}"
    );
    assert_eq!(cells[10], "2.00 mm");
    assert_eq!(cells[11], "1 (25.0 %)");
}
