//! `pipeline calibrate` and the predicted success in the tables.
use std::path::Path;

use crate::common::{pipeline, text};

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read(p)).unwrap()
}

/// A short validated run on the embedded ball under two protocols.
fn run(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        "baseline,right",
        "--batch",
        "4",
        "--iters",
        "60",
        "--seed",
        "5",
        "--rho",
        "2000,500",
        "--protocol",
        "bimangrasp,gravity6",
        "--quiet",
        "--out",
    ];
    args.push(out.to_str().unwrap());
    args.extend(extra);
    pipeline(&args)
}

#[test]
fn calibrate_fits_a_model_per_protocol_and_the_tables_predict_with_it() {
    let dir = crate::common::temp_dir("calibrate");
    let train = dir.join("train");
    let o = run(&train, &[]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));

    // The shipped models cover the default protocols: the run's own tables predict.
    let shipped = json(&train.join("summary.json"));
    assert!(
        shipped["prediction"]
            .as_str()
            .unwrap()
            .contains("pipeline calibrate"),
        "{}",
        shipped["prediction"]
    );
    assert_eq!(
        shipped["variants"][0]["predicted"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert_eq!(
        shipped["protocols"][0]["variants"][1]["predicted"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert!(read(&train.join("summary.md")).contains("## Predicted success against the simulator"));

    let cal = dir.join("cal.json");
    let o = pipeline(&[
        "calibrate",
        train.to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let models = json(&cal);
    let models = models["models"].as_array().unwrap();
    let protocols: Vec<&str> = models
        .iter()
        .map(|m| m["validation"]["protocol"].as_str().unwrap())
        .collect();
    assert_eq!(protocols, ["bimangrasp", "gravity6"]);
    for m in models {
        // Two variants × 4 grasps, each at two densities.
        assert_eq!(m["fitted_on"]["grasps"], 8, "{m}");
        assert_eq!(m["fitted_on"]["rows"], 16, "{m}");
        assert_eq!(m["fitted_on"]["seeds"], serde_json::json!([5]));
    }

    // On its own training grasps the fit reproduces the held count (the intercept is not
    // penalised): Σ predicted = Σ held over both variants and densities.
    let o = pipeline(&[
        "report",
        train.to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let s = json(&train.join("summary.json"));
    for summary in [&s, &s["protocols"][0]] {
        let (mut predicted, mut held) = (0.0, 0.0);
        for v in summary["variants"].as_array().unwrap() {
            let grasps = v["grasps"].as_f64().unwrap();
            for (p, r) in v["predicted"]
                .as_array()
                .unwrap()
                .iter()
                .zip(v["success"].as_array().unwrap())
            {
                predicted += p.as_f64().unwrap() / 100.0 * grasps;
                held += r["count"].as_f64().unwrap();
            }
        }
        assert!(
            (predicted - held).abs() < 1e-3,
            "{}: predicted {predicted} held {held}",
            summary["protocol"]
        );
        assert!(summary["prediction"].as_str().unwrap().contains("seed 5"));
    }
    let md = read(&train.join("summary.md"));
    assert!(
        md.contains("predicted − simulated") && md.contains("| energy gate |"),
        "{md}"
    );

    // Another friction: no model matches, and the tables say so instead of predicting.
    let config = dir.join("friction.json");
    let mut friction = dualgrasp::validate::ValidationConfig::for_protocol(
        dualgrasp::validate::Protocol::Gravity6,
    );
    friction.physics.friction[0] = 0.3;
    std::fs::write(
        &config,
        serde_json::json!({ "validation": friction }).to_string(),
    )
    .unwrap();
    let other = dir.join("other");
    let mut args = vec![
        "run",
        "--objects",
        "ball",
        "--validate",
        "--variants",
        "baseline",
        "--batch",
        "2",
        "--iters",
        "30",
        "--quiet",
        "--config",
    ];
    args.extend([config.to_str().unwrap(), "--out", other.to_str().unwrap()]);
    let o = pipeline(&args);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", text(&o));
    let s = json(&other.join("summary.json"));
    assert!(
        s["variants"][0]["predicted"].as_array().unwrap().is_empty(),
        "{}",
        s["variants"][0]
    );
    assert!(read(&other.join("summary.md")).contains("No predicted success"));

    // Bad input names the problem.
    let o = pipeline(&[
        "calibrate",
        dir.join("missing").to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && text(&o).contains("missing"),
        "{}",
        text(&o)
    );
    let unvalidated = dir.join("unvalidated");
    let o = pipeline(&[
        "run",
        "--objects",
        "ball",
        "--variants",
        "baseline",
        "--batch",
        "2",
        "--iters",
        "30",
        "--quiet",
        "--out",
        unvalidated.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = pipeline(&[
        "calibrate",
        unvalidated.to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && text(&o).contains("--validate"),
        "{}",
        text(&o)
    );
    let garbage = dir.join("garbage.json");
    std::fs::write(&garbage, "{\"models\": 3}").unwrap();
    let o = pipeline(&[
        "report",
        train.to_str().unwrap(),
        "--calibration",
        garbage.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success()
            && text(&o).contains("garbage.json")
            && text(&o).contains("pipeline calibrate"),
        "{}",
        text(&o)
    );
}

/// The shipped models judged on the committed runs (seed 0; the models learned from seed
/// 1): the tables rebuilt from the stored grasps by this code predict with them, rank held
/// grasps above failed ones, and come nearer the simulator than the energy gate, pooled
/// over the variants, under every protocol: the mean distance over the densities (the gate
/// is one figure for all densities, so at one density it can be right by chance). The
/// docs/estimate.md's figures for the estimate are these.
#[test]
fn the_shipped_prediction_is_nearer_the_simulator_than_the_energy_gate_on_the_committed_runs() {
    for run in ["results/ycb_dexycb", "results/embedded"] {
        let dir = dualgrasp::run::RunDir::new(crate::common::repo_root().join(run));
        let (spec, data, pending) = dualgrasp::tables::read_run(&dir).unwrap();
        assert!(pending.is_empty(), "{run}: {pending:?}");
        let summary = dualgrasp::tables::summarise(&spec, &data, pending);
        let committed: dualgrasp::tables::Summary =
            serde_json::from_str(&read(&dir.root.join("summary.json"))).unwrap();
        assert_eq!(
            summary, committed,
            "{run}: summary.json is not what this code makes of the run: `pipeline report {run}`"
        );
        for s in std::iter::once(&summary).chain(&summary.protocols) {
            let protocol = s.protocol.clone().unwrap();
            let grasps: f64 = s.variants.iter().map(|v| v.grasps as f64).sum();
            // Per variant and density: the gate's one pass rate per variant cannot follow a
            // protocol's density or a variant's hands, the prediction must. Pooled over the
            // variants the prediction stays within 10 points of the simulator (a pooled rate
            // alone does not tell the two apart: under `force6` 42.6 % of all grasps pass the
            // gate and 41.4 % hold, while the baseline holds 41 % with 77 % passing it and
            // `gravity` 44 % with 10 %).
            let (mut predicted_off, mut gate_off, mut cells) = (0.0, 0.0, 0.0);
            for (k, density) in s.densities.iter().enumerate() {
                let (mut predicted, mut held) = (0.0, 0.0);
                for v in &s.variants {
                    assert_eq!(
                        v.predicted.len(),
                        s.densities.len(),
                        "{run} {protocol} {}: no prediction",
                        v.key
                    );
                    predicted += v.predicted[k] / 100.0 * v.grasps as f64;
                    held += v.success[k].count as f64;
                    let rate = 100.0 * v.success[k].count as f64 / v.success[k].total as f64;
                    predicted_off += (v.predicted[k] - rate).abs();
                    gate_off +=
                        (100.0 * v.estimated.count as f64 / v.estimated.total as f64 - rate).abs();
                    cells += 1.0;
                }
                let (predicted, held) = (100.0 * predicted / grasps, 100.0 * held / grasps);
                assert!((predicted - held).abs() < 10.0, "{run} {protocol} ρ {density}: predicted {predicted:.1} % against {held:.1} % held, pooled");
                let baseline = s.variants.iter().find(|v| v.variant == "baseline").unwrap();
                let auc = baseline.predicted_auc[k].unwrap();
                assert!(
                    auc > 0.7,
                    "{run} {protocol} ρ {density}: the baseline's AUC is {auc:.2}"
                );
            }
            let (predicted_off, gate_off) = (predicted_off / cells, gate_off / cells);
            assert!(predicted_off < gate_off, "{run} {protocol}: the prediction is {predicted_off:.1} points from the simulator per variant and density on average, the energy gate {gate_off:.1}");
        }
    }
}
