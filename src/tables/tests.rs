//! The tables' writers on hand-made summaries.
use super::*;
use crate::energy::Variant;

/// A validated summary of one variant over `objects`, each with `(held, grasps)` at one
/// density.
pub(super) fn summary_of(objects: &[(&str, usize, usize)]) -> Summary {
    let rows: Vec<ObjectRow> = objects
        .iter()
        .map(|&(name, count, total)| ObjectRow {
            object: name.into(),
            status: "ok".into(),
            grasps: total,
            success: vec![Rate { count, total }],
            estimated: Rate { count: 0, total },
            predicted: Vec::new(),
            seen_in_training: false,
        })
        .collect();
    let all = Rate {
        count: objects.iter().map(|o| o.1).sum(),
        total: objects.iter().map(|o| o.2).sum(),
    };
    let variant = VariantSummary {
        variant: "baseline".into(),
        key: "baseline".into(),
        seen: "full mesh".into(),
        label: paper_label(Variant::Baseline).into(),
        grasps: all.total,
        success: vec![all],
        object_success: vec![Rate {
            count: objects.iter().filter(|o| o.1 > 0).count(),
            total: objects.len(),
        }],
        objects: rows,
        gates: Vec::new(),
        hand_gates: Vec::new(),
        per_test: Vec::new(),
        epen_filtered: vec![Rate::default()],
        estimate_precision: vec![Rate::default()],
        estimate_recall: vec![Rate::default()],
        failures: vec![BTreeMap::new()],
        partial: vec![Rate::default()],
        quality: Vec::new(),
        mean_energy: BTreeMap::new(),
        estimated: Rate {
            count: 0,
            total: all.total,
        },
        predicted: Vec::new(),
        predicted_auc: Vec::new(),
        versus_baseline: Vec::new(),
    };
    Summary {
        schema: SCHEMA,
        program: "dualgrasp test".into(),
        settings: "hand-made".into(),
        densities: vec![500.0],
        validated: true,
        pass_rule: String::new(),
        quality_settings: String::new(),
        hand_gate_note: String::new(),
        protocol: Some("gravity6".into()),
        prediction: String::new(),
        protocols: Vec::new(),
        variants: vec![variant],
        failed: Vec::new(),
        pending: Vec::new(),
        grasps_needed: Vec::new(),
    }
}

#[test]
fn summary_csv_quotes_an_object_name_with_a_comma_or_a_quote_and_reads_back() {
    let plain = summary_of(&[("box", 1, 4)]).to_csv();
    assert!(
        plain.starts_with("section,variant,object,density,threshold,metric,count,total,value\n")
    );
    assert!(
        plain.contains("\nsuccess,baseline,box,500,,success_pct,1,4,25.000000\n"),
        "ordinary names as before:\n{plain}"
    );
    let odd = ["a,b", "say \"cheese\""];
    let text = summary_of(&[(odd[0], 1, 4), (odd[1], 2, 4)]).to_csv();
    assert!(text.contains("\nsuccess,baseline,\"a,b\",500,"), "{text}");
    assert!(
        text.contains("\nsuccess,baseline,\"say \"\"cheese\"\"\",500,"),
        "{text}"
    );
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let mut seen = Vec::new();
    for r in reader.records() {
        let r = r.unwrap();
        assert_eq!(
            r.len(),
            CSV_HEADER.len(),
            "every row has the header's fields: {r:?}"
        );
        if &r[0] == "success" && &r[2] != "*" {
            seen.push((r[2].to_string(), r[6].to_string()));
        }
    }
    assert_eq!(
        seen,
        vec![
            (odd[0].to_string(), "1".to_string()),
            (odd[1].to_string(), "2".to_string())
        ]
    );
}

/// The committed embedded run (read only), as the tables read it.
fn embedded() -> (crate::run::RunSpec, Vec<VariantData>) {
    let (spec, data, pending) = read_run(&crate::run::RunDir::new("results/embedded"))
        .expect("results/embedded is committed");
    assert!(pending.is_empty());
    (spec, data)
}

#[test]
fn a_variant_compared_with_itself_differs_by_zero_with_p_one() {
    let (spec, data) = embedded();
    let base = data
        .iter()
        .find(|d| d.variant == Variant::Baseline)
        .unwrap();
    // The baseline's own cells under another variant's name (paired, so McNemar applies).
    let same = VariantData {
        variant: Variant::Sep,
        seen: base.seen,
        objects: base.objects.clone(),
        more: Vec::new(),
    };
    let c = compare::compare(&same, base, "baseline", &spec.densities);
    assert_eq!(c.len(), spec.densities.len());
    for c in &c {
        assert_eq!(c.success, c.baseline_success);
        assert_eq!((c.difference_pp, c.ci95_pp), (0.0, [0.0, 0.0]));
        let m = c.mcnemar.expect("two-hand variants are paired");
        assert_eq!((m.only_variant, m.only_baseline, m.p), (0, 0, 1.0));
        assert!(!c.resolved, "no difference is not a resolved one");
    }
}

#[test]
fn the_comparisons_of_a_run_agree_with_its_rates_and_pairing() {
    let (spec, data) = embedded();
    let summary = summarise(&spec, &data, Vec::new());
    let base = summary
        .variants
        .iter()
        .find(|v| v.key == "baseline")
        .unwrap();
    assert!(
        base.versus_baseline.is_empty(),
        "the baseline is not compared with itself"
    );
    for v in summary.variants.iter().filter(|v| v.key != "baseline") {
        assert_eq!(v.versus_baseline.len(), spec.densities.len(), "{}", v.key);
        for (k, c) in v.versus_baseline.iter().enumerate() {
            assert_eq!(
                (c.success, c.baseline_success),
                (v.success[k], base.success[k]),
                "every object finished under both"
            );
            let d = v.success[k].pct() - base.success[k].pct();
            assert!(
                (c.difference_pp - d).abs() < 1e-9 && c.ci95_pp[0] <= d && d <= c.ci95_pp[1],
                "{}: {c:?}",
                v.key
            );
            let contains_zero = c.ci95_pp[0] <= 0.0 && 0.0 <= c.ci95_pp[1];
            match (v.variant.as_str(), c.mcnemar) {
                ("left" | "right" | "uni2bim" | "diffusion", m) => {
                    assert_eq!(m, None, "{} is not paired with the baseline", v.key);
                    assert_eq!(c.resolved, !contains_zero);
                }
                (_, Some(m)) => {
                    // Every grasp paired: the discordant pairs differ by the difference in successes.
                    assert_eq!(
                        m.only_variant as i64 - m.only_baseline as i64,
                        v.success[k].count as i64 - base.success[k].count as i64
                    );
                    assert_eq!(
                        m.p,
                        crate::stats::mcnemar_exact(m.only_variant, m.only_baseline)
                    );
                    assert_eq!(c.resolved, !contains_zero && m.p < 0.05);
                }
                (_, None) => panic!("{} should be paired", v.key),
            }
        }
    }
    // One hand holds nothing at ρ = 5000 where both hands hold 16 of 80: resolved.
    let left = summary.variants.iter().find(|v| v.key == "left").unwrap();
    assert!(left.versus_baseline[0].resolved && left.versus_baseline[0].ci95_pp[1] < 0.0);
    // Grasps needed: from the baseline's rate at each density.
    assert_eq!(summary.grasps_needed.len(), spec.densities.len());
    for (n, r) in summary.grasps_needed.iter().zip(&base.success) {
        let p = r.count as f64 / r.total as f64;
        assert_eq!(
            Some(n.per_variant),
            crate::stats::two_proportion_sample_size(p, p + 0.05)
        );
        assert_eq!((n.objects, n.per_object), (5, n.per_variant.div_ceil(5)));
    }
    // Rebuilt twice, the same bytes (the bootstrap is seeded).
    assert_eq!(
        summary.to_markdown(),
        summarise(&spec, &data, Vec::new()).to_markdown()
    );
}

#[test]
fn every_rate_in_summary_json_carries_its_wilson_interval_and_old_files_still_load() {
    let s = summary_of(&[("box", 5, 10), ("can", 0, 10)]);
    let json: serde_json::Value = serde_json::from_str(&s.to_json()).unwrap();
    let ci = json["variants"][0]["objects"][0]["success"][0]["ci95_pct"]
        .as_array()
        .unwrap()
        .clone();
    let (lo, hi) = crate::stats::wilson95_pct(5, 10).unwrap();
    assert_eq!((ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap()), (lo, hi));
    assert!(json["variants"][0]["objects"][1]["success"][0]["ci95_pct"][0].as_f64() == Some(0.0));
    assert!(json["variants"][0]["estimated"]["ci95_pct"].is_array());
    // Read back: the interval is recomputed, not stored in Rate.
    let back: Summary = serde_json::from_str(&s.to_json()).unwrap();
    assert_eq!(back, s);
    // A schema-3 file (no ci95_pct, versus_baseline, grasps_needed) still loads.
    let mut old = json.clone();
    old["schema"] = 3.into();
    old.as_object_mut().unwrap().remove("grasps_needed");
    old["variants"][0]
        .as_object_mut()
        .unwrap()
        .remove("versus_baseline");
    old["variants"][0]["success"][0]
        .as_object_mut()
        .unwrap()
        .remove("ci95_pct");
    let parsed: Summary = serde_json::from_value(old).expect("a schema-3 summary.json still loads");
    assert_eq!(parsed.variants[0].success, s.variants[0].success);
}

#[test]
fn summary_md_gives_intervals_and_says_when_a_difference_is_not_resolved() {
    let (spec, data) = embedded();
    let summary = summarise(&spec, &data, Vec::new());
    let md = summary.to_markdown();
    // The committed baseline at ρ = 5000, with its Wilson interval computed here.
    let r = &summary
        .variants
        .iter()
        .find(|v| v.variant == "baseline")
        .unwrap()
        .success[0];
    let (k, n, z) = (r.count as f64, r.total as f64, 1.959_963_984_540_054);
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    let cell = format!(
        "| {:.1} % ({}/{}) [{:.1}, {:.1}] |",
        100.0 * p,
        r.count,
        r.total,
        100.0 * (centre - half),
        100.0 * (centre + half)
    );
    assert!(md.contains(&cell), "no {cell} in\n{md}");
    assert!(md.contains("## Against the baseline"));
    assert!(md.contains("| sep vs baseline | 5000 | 5 |"));
    assert!(md.contains("no: interval contains 0"));
    assert!(md.contains("## Grasps needed to resolve a difference"));
    assert!(md.contains("two independent proportions"));
    // The diffusion grasps are sampled, paired with none of the baseline's: no McNemar on
    // their rows, and the note says why.
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| diffusion vs baseline |"))
        .collect();
    assert_eq!(rows.len(), spec.densities.len());
    for line in rows {
        assert_eq!(line.split(" | ").nth(6), Some("–"), "{line}");
    }
    assert!(md.contains("`diffusion` samples its grasps from the diffusion model"));
    // A run without a sampled variant has no such note.
    let optimised: Vec<VariantData> = data
        .into_iter()
        .filter(|d| d.variant != Variant::Diffusion)
        .collect();
    let md = summarise(&spec, &optimised, Vec::new()).to_markdown();
    assert!(md.contains("## Against the baseline") && !md.contains("samples its grasps"));
}

#[test]
fn only_the_two_hand_optimised_variants_pair_with_the_baseline() {
    for v in Variant::ALL {
        let unpaired = matches!(v.name(), "left" | "right" | "uni2bim" | "diffusion");
        assert_eq!(compare::paired_with_baseline(v), !unpaired, "{v}");
    }
}

/// The grasp-quality AUC: 1 when every held grasp scores below every failed one, 0 the
/// other way round, 0.5 when all tie (the metric separates nothing), none without both.
#[test]
fn quality_auc_against_hand_computed_values() {
    use std::collections::BTreeMap;
    let auc = |v: &[(f64, bool)]| QualityRow::of(v, 0, BTreeMap::new()).auc;
    assert_eq!(
        auc(&[(0.0, true), (0.1, true), (0.5, false), (0.7, false)]),
        Some(1.0)
    );
    assert_eq!(auc(&[(0.9, true), (0.1, false)]), Some(0.0));
    assert_eq!(auc(&[(0.0, true), (0.0, false), (0.0, false)]), Some(0.5));
    // 2 held × 2 failed: (0.2 < 0.3) (0.2 < 0.6) (0.4 > 0.3) (0.4 < 0.6) = 3 of 4.
    assert_eq!(
        auc(&[(0.2, true), (0.4, true), (0.3, false), (0.6, false)]),
        Some(0.75)
    );
    assert_eq!(auc(&[(0.2, true)]), None);
}

/// The least-μ table: grasps without closure rank last and tie with each other; the spreads
/// hold only the grasps that close.
#[test]
fn closure_mu_rows_against_hand_computed_values() {
    let inf = f64::INFINITY;
    // held 0.3, 0.6, open; failed 0.9, open, open.
    let r = super::summarise::closure_mu_row(&[
        (0.3, true),
        (0.9, false),
        (inf, false),
        (0.6, true),
        (inf, true),
        (inf, false),
    ]);
    assert_eq!(r.recorded, 6);
    assert_eq!(r.held.count, 2);
    assert!(
        (r.held.median.unwrap() - 0.45).abs() < 1e-12,
        "{:?}",
        r.held
    );
    assert_eq!((r.failed.count, r.failed.median), (1, Some(0.9)));
    assert_eq!((r.held_open.count, r.held_open.total), (1, 3));
    assert_eq!((r.failed_open.count, r.failed_open.total), (2, 3));
    // Held × failed: 0.3 and 0.6 beat all three (6); open held ties two opens (1) and loses
    // to 0.9 (0): 7 of 9.
    assert_eq!(r.auc, Some(7.0 / 9.0));
}

/// A p-value reads "p = 0.193" or "p < 0.001", never "p = < 0.001".
#[test]
fn p_values_carry_their_relation() {
    assert_eq!(format!("p {}", markdown::p_text(0.1934)), "p = 0.193");
    assert_eq!(format!("p {}", markdown::p_text(0.001)), "p = 0.001");
    assert_eq!(format!("p {}", markdown::p_text(0.0004)), "p < 0.001");
}
