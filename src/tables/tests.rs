//! The tables' writers on hand-made summaries.
use super::*;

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
        })
        .collect();
    let all = Rate { count: objects.iter().map(|o| o.1).sum(), total: objects.iter().map(|o| o.2).sum() };
    let variant = VariantSummary {
        variant: "baseline".into(),
        key: "baseline".into(),
        seen: "full mesh".into(),
        label: paper_label(Variant::Baseline).into(),
        grasps: all.total,
        success: vec![all],
        object_success: vec![Rate { count: objects.iter().filter(|o| o.1 > 0).count(), total: objects.len() }],
        objects: rows,
        gates: Vec::new(),
        hand_gates: Vec::new(),
        per_test: Vec::new(),
        epen_filtered: vec![Rate::default()],
        failures: vec![BTreeMap::new()],
        partial: vec![Rate::default()],
        quality: Vec::new(),
        mean_energy: BTreeMap::new(),
        estimated: Rate { count: 0, total: all.total },
    };
    Summary {
        schema: SCHEMA,
        program: "dualgrasp test".into(),
        settings: "hand-made".into(),
        densities: vec![500.0],
        validated: true,
        quality_settings: String::new(),
        hand_gate_note: String::new(),
        protocol: Some("gravity6".into()),
        protocols: Vec::new(),
        variants: vec![variant],
        failed: Vec::new(),
        pending: Vec::new(),
    }
}

#[test]
fn summary_csv_quotes_an_object_name_with_a_comma_or_a_quote_and_reads_back() {
    let plain = summary_of(&[("box", 1, 4)]).to_csv();
    assert!(plain.starts_with("section,variant,object,density,threshold,metric,count,total,value\n"));
    assert!(plain.contains("\nsuccess,baseline,box,500,,success_pct,1,4,25.000000\n"), "ordinary names as before:\n{plain}");
    let odd = ["a,b", "say \"cheese\""];
    let text = summary_of(&[(odd[0], 1, 4), (odd[1], 2, 4)]).to_csv();
    assert!(text.contains("\nsuccess,baseline,\"a,b\",500,"), "{text}");
    assert!(text.contains("\nsuccess,baseline,\"say \"\"cheese\"\"\",500,"), "{text}");
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let mut seen = Vec::new();
    for r in reader.records() {
        let r = r.unwrap();
        assert_eq!(r.len(), CSV_HEADER.len(), "every row has the header's fields: {r:?}");
        if &r[0] == "success" && &r[2] != "*" {
            seen.push((r[2].to_string(), r[6].to_string()));
        }
    }
    assert_eq!(seen, vec![(odd[0].to_string(), "1".to_string()), (odd[1].to_string(), "2".to_string())]);
}
