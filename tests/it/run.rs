//! Tests of `pipeline run` and `pipeline report` end to end, as a user runs them.
use std::path::Path;
use std::process::{Command, Output};

use crate::common::{pipeline, text};

/// A small validated run: two embedded objects given as files, two variants, 2 grasps.
const SMALL: [&str; 10] = [
    "--validate",
    "--variants",
    "baseline,right",
    "--batch",
    "2",
    "--iters",
    "150",
    "--rho",
    "4000,400",
    "--quiet",
];

fn objects_dir(dir: &Path, names: &[&str]) -> std::path::PathBuf {
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    for n in names {
        crate::common::write_obj(
            &objects.join(format!("{n}.obj")),
            &dualgrasp::object::embedded(n).unwrap(),
        );
    }
    objects
}

fn run_small(objects: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        "--objects",
        objects.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(&SMALL);
    args.extend_from_slice(extra);
    pipeline(&args)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const TABLES: [&str; 3] = ["summary.md", "summary.csv", "summary.json"];

#[test]
fn a_small_run_writes_tables_report_and_every_cell_and_report_rebuilds_them_byte_for_byte() {
    let dir = crate::common::temp_dir("run_small");
    let objects = objects_dir(&dir, &["ball", "can"]);
    let out = dir.join("run");
    // Without the self and inter-hand gates, which would reject every grasp of so short an
    // optimisation and leave the simulation's tables below empty, and with the hand files'
    // friction on the hand geoms, and the schedule per iteration (the seed's, cut short at
    // these few iterations): with these seeds it leaves one grasp touching with two links
    // after the squeeze, so that the force-closure metric gets a value to tabulate.
    let mut validation = dualgrasp::validate::ValidationConfig::default();
    validation.penetration.inter_hand_gate = None;
    validation.penetration.self_gate = None;
    validation.physics.friction_everywhere = false;
    let config = dir.join("config.json");
    std::fs::write(
        &config,
        serde_json::json!({ "validation": validation, "schedule": { "length": 0 } }).to_string(),
    )
    .unwrap();
    let cfg = config.to_str().unwrap().to_string();
    let run_small = |objects: &Path, out: &Path, extra: &[&str]| {
        let mut args = vec!["--config", cfg.as_str()];
        args.extend_from_slice(extra);
        run_small(objects, out, &args)
    };
    let o = run_small(&objects, &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("| method | ρ = 4000 | ρ = 400 |"),
        "{}",
        text(&o)
    );
    for v in ["baseline", "right"] {
        for obj in ["ball", "can"] {
            for f in ["grasps.json", "history.csv", "validation.json", "tests.csv"] {
                assert!(out.join(v).join(obj).join(f).is_file(), "{v}/{obj}/{f}");
            }
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["schema"], dualgrasp::tables::SCHEMA);
    assert_eq!(summary["variants"].as_array().unwrap().len(), 2);
    assert_eq!(
        summary["variants"][0]["success"][0]["total"], 4,
        "2 objects × 2 grasps"
    );
    assert!(
        summary["variants"][0]["success"][0]["ci95_pct"].is_array(),
        "every rate carries its interval"
    );
    // `right` against the baseline at both densities, without McNemar (not paired).
    let versus = summary["variants"][1]["versus_baseline"]
        .as_array()
        .unwrap();
    assert_eq!(versus.len(), 2);
    assert!(
        versus
            .iter()
            .all(|c| c["mcnemar"].is_null() && c["objects"] == 2),
        "{versus:?}"
    );
    assert_eq!(
        summary["grasps_needed"].as_array().unwrap().len(),
        2,
        "one per density"
    );
    // The estimate against the simulator: both shares count the grasps it passed that held,
    // the precision's total is the grasps it passed, the recall's the grasps that held.
    for v in summary["variants"].as_array().unwrap() {
        for k in 0..2 {
            let (p, r, held) = (
                &v["estimate_precision"][k],
                &v["estimate_recall"][k],
                &v["success"][k],
            );
            assert_eq!(p["count"], r["count"], "{v}");
            assert_eq!(
                r["total"], held["count"],
                "recall over the held grasps: {v}"
            );
            assert!(p["total"].as_u64().unwrap() <= v["estimated"]["total"].as_u64().unwrap());
        }
    }
    let md = read(&out.join("summary.md"));
    for heading in [
        "per object density",
        "Against the baseline",
        "| right vs baseline | 4000 | 2 |",
        "Object success rate",
        "penetration-depth gate",
        "Failure patterns",
        "Grasp quality",
        "Energy and the simulator",
        "Per object",
    ] {
        assert!(md.contains(heading), "summary.md lacks `{heading}`:\n{md}");
    }
    // The grasp-quality table has a row per variant × ρ, and every grasp is accounted for:
    // a value, or a reason for none.
    assert!(!md.contains("Not recorded"), "{md}");
    assert!(
        md.contains("| baseline | 4000 |") && md.contains("| right | 400 |"),
        "{md}"
    );
    let mut measured = 0;
    for v in summary["variants"].as_array().unwrap() {
        for q in v["quality"].as_array().unwrap() {
            let missing: u64 = q["missing"]
                .as_object()
                .unwrap()
                .values()
                .map(|n| n.as_u64().unwrap())
                .sum();
            assert_eq!(q["measured"].as_u64().unwrap() + missing, 4, "{q}");
            assert_eq!(q["not_recorded"], 0, "{q}");
            measured += q["measured"].as_u64().unwrap();
        }
    }
    assert!(
        measured > 0,
        "no grasp of the run got a force-closure value:\n{md}"
    );
    let html = read(&out.join("report.html"));
    assert!(html.contains("<canvas") && html.contains("<svg") && html.contains("<table"));
    for fetch in ["src=\"http", "href=\"http", "url(http", "import "] {
        assert!(
            !html.contains(fetch),
            "the report must work offline, found `{fetch}`"
        );
    }

    let before: Vec<String> = TABLES.iter().map(|f| read(&out.join(f))).collect();
    for f in TABLES {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let o = pipeline(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let after: Vec<String> = TABLES.iter().map(|f| read(&out.join(f))).collect();
    assert_eq!(
        before, after,
        "pipeline report rebuilds the tables byte for byte"
    );

    // Same seed, a fresh folder and one thread: the same summary.json.
    let again = dir.join("again");
    let o = run_small(&objects, &again, &["--threads", "1"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        read(&out.join("summary.json")),
        read(&again.join("summary.json"))
    );

    // The existing run is not overwritten, and a resume must use the same settings.
    let o = run_small(&objects, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--resume"), "{}", text(&o));
    let o = run_small(&objects, &out, &["--resume", "--seed", "5"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("optimize.seed"), "{}", text(&o));
    let o = run_small(&objects, &out, &["--resume"]);
    assert!(
        o.status.success(),
        "a finished run resumes to the same tables: {}",
        text(&o)
    );
    assert_eq!(read(&out.join("summary.json")), before[2]);

    // A run validated before the metric existed: its validation.json files have no
    // `convex_fc`; the report still builds and says the metric was not recorded.
    let old = dir.join("old");
    copy_dir(&out, &old);
    for v in ["baseline", "right"] {
        for obj in ["ball", "can"] {
            let path = old.join(v).join(obj).join("validation.json");
            let mut json: serde_json::Value = serde_json::from_str(&read(&path)).unwrap();
            for g in json["grasps"].as_array_mut().unwrap() {
                for d in g["densities"].as_array_mut().unwrap() {
                    assert!(d.as_object_mut().unwrap().remove("convex_fc").is_some());
                }
            }
            std::fs::write(&path, json.to_string()).unwrap();
        }
    }
    let o = pipeline(&["report", old.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let md = read(&old.join("summary.md"));
    assert!(
        md.contains("Grasp quality") && md.contains("Not recorded"),
        "{md}"
    );
    let others = |md: &str| {
        let (head, rest) = md.split_once("## Grasp quality").unwrap();
        (
            head.to_string(),
            rest.split_once("## Energy and the simulator")
                .unwrap()
                .1
                .to_string(),
        )
    };
    assert_eq!(
        others(&md),
        others(&before[0]),
        "the other tables do not change"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&read(&old.join("summary.json"))).unwrap();
    assert_eq!(summary["variants"][0]["quality"][0]["not_recorded"], 4);
    // And a schema-2 summary.json (no quality fields) still loads as a Summary.
    let mut v2: serde_json::Value = serde_json::from_str(&before[2]).unwrap();
    v2["schema"] = 2.into();
    v2.as_object_mut().unwrap().remove("quality_settings");
    for v in v2["variants"].as_array_mut().unwrap() {
        v.as_object_mut().unwrap().remove("quality");
    }
    let parsed: dualgrasp::tables::Summary =
        serde_json::from_value(v2).expect("a schema-2 summary.json still loads");
    assert!(parsed.variants.iter().all(|v| v.quality.is_empty()));
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

#[test]
fn a_run_killed_midway_and_resumed_gives_the_same_tables_as_an_uninterrupted_one() {
    let dir = crate::common::temp_dir("run_resume");
    let objects = objects_dir(&dir, &["ball", "box", "can"]);
    let whole = dir.join("whole");
    let o = run_small(&objects, &whole, &[]);
    assert!(o.status.success(), "{}", text(&o));

    let cut = dir.join("cut");
    let mut args = vec![
        "run".to_string(),
        "--objects".into(),
        objects.display().to_string(),
        "--out".into(),
        cut.display().to_string(),
    ];
    args.extend(SMALL.iter().map(|s| s.to_string()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .args(&args)
        .current_dir(crate::common::repo_root())
        .spawn()
        .unwrap();
    // Kill it once the first object is finished and before the last one is.
    let first = cut.join("right/ball/validation.json");
    let t0 = std::time::Instant::now();
    while !first.is_file() {
        assert!(
            t0.elapsed().as_secs() < 300,
            "the first object never finished"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !cut.join("right/can/validation.json").is_file(),
        "killed before the end"
    );
    let o = pipeline(&["report", cut.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        read(&cut.join("summary.md")).contains("Not finished"),
        "an interrupted run says what is missing"
    );

    let mut resume = args.clone();
    resume.push("--resume".into());
    let o = Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .args(&resume)
        .current_dir(crate::common::repo_root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    for f in TABLES {
        assert_eq!(
            read(&whole.join(f)),
            read(&cut.join(f)),
            "{f} differs after the resume"
        );
    }
}

#[test]
fn a_broken_mesh_among_good_ones_is_reported_and_the_run_goes_on() {
    let dir = crate::common::temp_dir("run_broken");
    let objects = objects_dir(&dir, &["ball"]);
    std::fs::write(
        objects.join("broken.obj"),
        "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let out = dir.join("run");
    let o = run_small(&objects, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("broken"), "{}", text(&o));
    let md = read(&out.join("summary.md"));
    assert!(
        md.contains("Failed objects") && md.contains("baseline/broken"),
        "{md}"
    );
    assert!(
        out.join("baseline/ball/validation.json").is_file(),
        "the good object is done"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(
        summary["variants"][0]["success"][0]["total"], 2,
        "only the good object's grasps count"
    );
}

#[test]
fn the_report_shows_the_tables_and_a_grasp_in_chromium() {
    let Some(chromium) = crate::report::chromium() else {
        return;
    };
    let dir = crate::common::temp_dir("run_chromium");
    let objects = objects_dir(&dir, &["mug"]);
    let out = dir.join("run");
    let o = run_small(&objects, &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    // The first screen (1200 × 900) holds the headline table and, right below it, the run's
    // best grasp in 3D: the object and the hands show in their colours.
    let png = dir.join("report.png");
    crate::report::screenshot(
        &chromium,
        &format!("file://{}", out.join("report.html").display()),
        &png,
        &dir.join("profile"),
    );
    let o = dualgrasp::report::ViewOptions::default();
    let (counts, distinct) = crate::report::hue_counts(
        &png,
        &[o.object_color, o.hand_colors.left, o.hand_colors.right],
    );
    eprintln!(
        "report screenshot {}: object/left/right pixels {counts:?}, {distinct} colours",
        png.display()
    );
    assert!(counts[0] > 1000, "the object shows: {counts:?}");
    assert!(counts[1] + counts[2] > 1000, "a hand shows: {counts:?}");
    let html = read(&out.join("report.html"));
    let table = html.find("<table").expect("a table");
    let viewer = html.find("<canvas").expect("a viewer");
    assert!(
        table < viewer,
        "the headline table comes before the first viewer, so it is on the first screen"
    );
}

#[test]
fn a_run_can_also_plan_from_partial_views_and_tabulates_them_against_the_full_mesh() {
    let dir = crate::common::temp_dir("run_observe");
    let out = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        "baseline",
        "--batch",
        "2",
        "--iters",
        "150",
        "--rho",
        "500",
        "--observe",
        "1,3",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for key in ["baseline", "baseline-1views", "baseline-3views"] {
        assert!(
            out.join(key).join("ball/validation.json").is_file(),
            "{key}"
        );
    }
    let md = read(&out.join("summary.md"));
    assert!(
        md.contains("Success by what the planner saw")
            && md.contains("| object | full mesh | 1 view | 3 views |"),
        "{md}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let keys: Vec<&str> = summary["variants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["key"].as_str().unwrap())
        .collect();
    assert_eq!(keys, ["baseline", "baseline-1views", "baseline-3views"]);
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--observe",
        "4",
        "--out",
        dir.join("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--observe"), "{}", text(&o));
}

/// A bad energy value in `run --config` is a usage error (exit 2) naming the key, found
/// before any work (not inside each cell, which would fail every cell with exit 1).
#[test]
fn a_bad_energy_value_in_the_run_config_is_a_usage_error_before_any_work() {
    let dir = crate::common::temp_dir("run_bad_energy_config");
    let config = dir.join("run_config.json");
    std::fs::write(
        &config,
        r#"{"energy": {"baseline": {"uncertain_margin": -1}}}"#,
    )
    .unwrap();
    let out = dir.join("run");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--variants",
        "baseline",
        "--batch",
        "1",
        "--iters",
        "5",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("energy.baseline") && text(&o).contains("uncertain_margin"),
        "{}",
        text(&o)
    );
    assert!(!out.join("run.json").exists(), "no work was started");
}

#[test]
fn a_run_validates_the_same_grasps_under_several_protocols_side_by_side_and_resumes_only_with_the_same_ones(
) {
    let dir = crate::common::temp_dir("run_protocols");
    let objects = objects_dir(&dir, &["ball"]);
    let out = dir.join("run");
    let o = run_small(&objects, &out, &["--protocol", "force6,bimangrasp"]);
    assert!(o.status.success(), "{}", text(&o));
    for v in ["baseline", "right"] {
        let cell = out.join(v).join("ball");
        for f in [
            "validation.json",
            "tests.csv",
            "validation.bimangrasp.json",
            "tests.bimangrasp.csv",
        ] {
            assert!(cell.join(f).is_file(), "{v}/ball/{f}");
        }
        let first: dualgrasp::validate::ObjectValidation =
            serde_json::from_str(&read(&cell.join("validation.json"))).unwrap();
        let second: dualgrasp::validate::ObjectValidation =
            serde_json::from_str(&read(&cell.join("validation.bimangrasp.json"))).unwrap();
        assert_eq!(first.tests.len(), 6, "force6: DexGraspBench's six forces");
        assert_eq!(second.tests, ["-z", "+z", "+x", "-x", "+y", "-y"]);
        assert_eq!(first.grasps.len(), second.grasps.len());
    }
    let spec: serde_json::Value = serde_json::from_str(&read(&out.join("run.json"))).unwrap();
    assert_eq!(spec["validation"]["protocol"], "force6");
    assert_eq!(spec["more_validations"][0]["protocol"], "bimangrasp");
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["protocol"], "force6");
    assert_eq!(summary["protocols"][0]["protocol"], "bimangrasp");
    assert_eq!(
        summary["protocols"][0]["variants"][0]["success"][0]["total"],
        2
    );
    let md = read(&out.join("summary.md"));
    assert!(
        md.contains("## Protocols side by side")
            && md.contains("| method | `force6` | `bimangrasp` |")
            && md.contains("# Protocol `bimangrasp`"),
        "{md}"
    );
    assert!(read(&out.join("summary.csv")).contains("\nbimangrasp:success,baseline,*,4000,"));

    // Other protocols on resume: refused, naming the field; the same ones: nothing to do,
    // the same tables.
    let before: Vec<String> = TABLES.iter().map(|f| read(&out.join(f))).collect();
    let o = run_small(&objects, &out, &["--protocol", "force6", "--resume"]);
    assert!(
        !o.status.success() && text(&o).contains("more_validations"),
        "{}",
        text(&o)
    );
    let o = run_small(
        &objects,
        &out,
        &["--protocol", "force6,bimangrasp", "--resume"],
    );
    assert!(o.status.success(), "{}", text(&o));
    for (f, b) in TABLES.iter().zip(&before) {
        assert_eq!(
            &read(&out.join(f)),
            b,
            "{f} changed on a resume with nothing to do"
        );
    }
    // A missing validation of the second protocol is redone on resume, the first kept.
    std::fs::remove_file(out.join("right/ball/validation.bimangrasp.json")).unwrap();
    let kept = read(&out.join("right/ball/validation.json"));
    let o = run_small(
        &objects,
        &out,
        &["--protocol", "force6,bimangrasp", "--resume"],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("right/ball/validation.bimangrasp.json").is_file());
    assert_eq!(read(&out.join("right/ball/validation.json")), kept);
    for (f, b) in TABLES.iter().zip(&before) {
        assert_eq!(
            &read(&out.join(f)),
            b,
            "{f} differs after redoing one validation"
        );
    }
    let o = run_small(
        &objects,
        &dir.join("twice"),
        &["--protocol", "force6,force6"],
    );
    assert!(
        !o.status.success() && text(&o).contains("twice"),
        "{}",
        text(&o)
    );
}

/// The annealing schedule comes from the run config's `schedule` key (keys left out keep
/// their defaults), is written to run.json, changes the grasps, and a bad value is a usage
/// error naming the key.
#[test]
fn the_run_config_sets_the_annealing_schedule() {
    let dir = crate::common::temp_dir("run_schedule_config");
    let config = dir.join("run_config.json");
    std::fs::write(
        &config,
        r#"{"schedule": {"annealing_period": 120, "step_size_period": 200}}"#,
    )
    .unwrap();
    let run = |out: &std::path::Path, config: Option<&std::path::Path>| {
        let mut a = vec![
            "run",
            "--objects",
            "ball",
            "--variants",
            "baseline",
            "--batch",
            "2",
            "--iters",
            "60",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        if let Some(c) = config {
            a.extend(["--config", c.to_str().unwrap()]);
        }
        pipeline(&a)
    };
    let (plain, stretched) = (dir.join("plain"), dir.join("stretched"));
    let o = run(&plain, None);
    assert!(o.status.success(), "{}", text(&o));
    let o = run(&stretched, Some(&config));
    assert!(o.status.success(), "{}", text(&o));
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stretched.join("run.json")).unwrap())
            .unwrap();
    let schedule = &spec["optimize"]["schedule"];
    assert_eq!(schedule["annealing_period"], 120, "{spec}");
    assert_eq!(schedule["step_size_period"], 200, "{spec}");
    assert_eq!(schedule["starting_temperature"], 18.0, "{spec}");
    let grasps =
        |d: &std::path::Path| std::fs::read_to_string(d.join("baseline/ball/grasps.json")).unwrap();
    assert_ne!(
        grasps(&plain),
        grasps(&stretched),
        "a slower schedule changes the chains"
    );
    std::fs::write(&config, r#"{"schedule": {"temperature_decay": 1.5}}"#).unwrap();
    let o = run(&dir.join("bad"), Some(&config));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("schedule.temperature_decay"),
        "{}",
        text(&o)
    );
    std::fs::write(&config, r#"{"schedule": {"annealing_periodd": 1}}"#).unwrap();
    let o = run(&dir.join("bad2"), Some(&config));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("annealing_periodd"), "{}", text(&o));
}

/// When standard error is not a terminal (a Slurm log, `nohup`), `run` reports its progress
/// as plain lines (every `DUALGRASP_PROGRESS_SECONDS`, 30 by default): the cells done with
/// the time left, and the stage at work; `--quiet` prints none.
#[test]
fn a_run_logged_to_a_file_prints_plain_progress_lines() {
    let dir = crate::common::temp_dir("run_progress_lines");
    let objects = objects_dir(&dir, &["ball"]);
    let run = |out: &str, quiet: bool| {
        let mut args = vec![
            "run",
            "--objects",
            objects.to_str().unwrap(),
            "--variants",
            "baseline",
            "--batch",
            "1",
            "--iters",
            "40",
        ];
        let out = dir.join(out);
        args.extend(["--out", out.to_str().unwrap()]);
        if quiet {
            args.push("--quiet");
        }
        Command::new(env!("CARGO_BIN_EXE_pipeline"))
            .args(&args)
            .env("DUALGRASP_PROGRESS_SECONDS", "0")
            .current_dir(crate::common::repo_root())
            .output()
            .unwrap()
    };
    let o = run("logged", false);
    assert!(o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("progress: run 0/1 (0 %)")),
        "{err}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("; optimize ") && l.contains("(ball / baseline)")),
        "{err}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("progress: run 1/1 (100 %)")),
        "{err}"
    );
    let q = run("quiet", true);
    assert!(q.status.success(), "{}", text(&q));
    assert!(
        !String::from_utf8_lossy(&q.stderr).contains("progress: "),
        "{}",
        text(&q)
    );
}
