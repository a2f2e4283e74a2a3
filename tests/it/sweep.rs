//! `pipeline sweep`: settings run on their own against a base run's baseline.
use std::path::Path;

use crate::common::{pipeline, text};

/// A short validated run on the embedded ball with the base run's options.
fn run(out: &Path, variants: &str, config: Option<&Path>, seed: &str) {
    let mut args = vec![
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        variants,
        "--batch",
        "3",
        "--iters",
        "60",
        "--seed",
        seed,
        "--rho",
        "2000,500",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(c) = config {
        args.extend(["--config", c.to_str().unwrap()]);
    }
    let o = pipeline(&args);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    assert!(out.join("summary.json").is_file(), "{}", text(&o));
}

#[test]
fn a_sweep_sets_each_setting_against_the_base_baseline_and_refuses_runs_that_do_not_pair() {
    let dir = crate::common::temp_dir("sweep");
    let base = dir.join("base");
    run(&base, "baseline,sep", None, "3");
    // The baseline again, in a run of its own: it must pair with itself exactly.
    let same = dir.join("same");
    run(&same, "baseline", None, "3");
    let config = dir.join("sep50.json");
    std::fs::write(
        &config,
        r#"{"energy": {"sep": {"weights": {"w_contact_sep": 50}, "separation_threshold": 0.3}}}"#,
    )
    .unwrap();
    let sep50 = dir.join("sep50");
    run(&sep50, "sep", Some(&config), "3");
    let out = dir.join("sweep");
    let args = |runs: &[&Path]| {
        let mut a = vec![
            "sweep".to_string(),
            "--base".into(),
            base.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        a.extend(runs.iter().map(|r| r.display().to_string()));
        a
    };
    let call = |runs: &[&Path]| {
        let a = args(runs);
        pipeline(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = call(&[&same, &sep50]);
    assert!(o.status.success(), "{}", text(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["setting"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["base/sep", "same", "sep50"]);
    // The baseline against itself: no change, zero difference, no discordant pair.
    let same_row = &rows[1];
    assert!(
        same_row["changes"].as_array().unwrap().is_empty(),
        "{same_row}"
    );
    for c in same_row["versus"][0].as_array().unwrap() {
        assert_eq!(c["difference_pp"].as_f64(), Some(0.0), "{c}");
        assert_eq!(c["ci95_pp"], serde_json::json!([0.0, 0.0]), "{c}");
        assert_eq!(c["mcnemar"]["only_variant"], 0);
        assert_eq!(c["mcnemar"]["only_baseline"], 0);
        assert_eq!(c["resolved"], false);
        assert_eq!(c["success"], c["baseline_success"]);
    }
    // The setting's changes are read from its config, and its term reported at the grasps.
    let changes: Vec<&str> = rows[2]["changes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(
        changes,
        [
            "separation_threshold: 0.02 → 0.3",
            "w_contact_sep: 0.0 → 50.0"
        ]
    );
    assert!(
        rows[2]["term_means"]["sep"]
            .as_f64()
            .is_some_and(|v| v >= 0.0),
        "{}",
        rows[2]
    );
    for f in ["sweep.md", "sweep.csv", "sweep.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("| `same` | none |"), "{md}");
    // Rebuilt, the tables are the same bytes.
    let before: Vec<Vec<u8>> = ["sweep.md", "sweep.csv", "sweep.json", "sweep.svg"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    assert!(call(&[&same, &sep50]).status.success());
    let after: Vec<Vec<u8>> = ["sweep.md", "sweep.csv", "sweep.json", "sweep.svg"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    assert!(before == after, "sweep tables differ between two builds");

    // A setting kept without its validation.json (results/ keeps tests.csv only) gives the
    // same table, read back from tests.csv.
    for v in ["sep"] {
        for entry in std::fs::read_dir(sep50.join(v)).unwrap() {
            std::fs::remove_file(entry.unwrap().path().join("validation.json")).unwrap();
        }
    }
    assert!(call(&[&same, &sep50]).status.success());
    let from_csv: Vec<Vec<u8>> = ["sweep.md", "sweep.csv", "sweep.json", "sweep.svg"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    assert!(
        before == from_csv,
        "the sweep read from tests.csv differs from the one read from validation.json"
    );
    // So does a base run kept as lean (results/sweeps/dexycb64/base).
    for v in ["baseline", "sep"] {
        for entry in std::fs::read_dir(base.join(v)).unwrap() {
            std::fs::remove_file(entry.unwrap().path().join("validation.json")).unwrap();
        }
    }
    let o = call(&[&same, &sep50]);
    assert!(o.status.success(), "{}", text(&o));
    let lean_base: Vec<Vec<u8>> = ["sweep.md", "sweep.csv", "sweep.json", "sweep.svg"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    assert!(
        before == lean_base,
        "the sweep against a base without validation.json differs"
    );
    // Without either, the setting is unfinished, and the sweep says how to go on.
    for entry in std::fs::read_dir(sep50.join("sep")).unwrap() {
        std::fs::remove_file(entry.unwrap().path().join("tests.csv")).unwrap();
    }
    let o = call(&[&same, &sep50]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("sep50 is not finished") && text(&o).contains("--resume"),
        "{}",
        text(&o)
    );

    // Another seed: its grasps do not pair with the base's, so the sweep refuses it.
    let other = dir.join("seed4");
    run(&other, "baseline", None, "4");
    let o = call(&[&other]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("seed4 differs from the base run in the optimiser settings"),
        "{}",
        text(&o)
    );
}
