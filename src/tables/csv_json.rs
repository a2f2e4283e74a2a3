//! `summary.csv` (the figures in long form) and `summary.json` (the [`Summary`] itself).
use super::{Rate, Summary};
use crate::files::csv_text;

/// The columns of `summary.csv`.
pub const CSV_HEADER: [&str; 9] = [
    "section",
    "variant",
    "object",
    "density",
    "threshold",
    "metric",
    "count",
    "total",
    "value",
];
use crate::validate::{FailurePattern, FcMissing};

impl Summary {
    /// `summary.csv`: `section,variant,object,density,threshold,metric,count,total,value`,
    /// one row per figure; `variant` is the run folder's key (`baseline`, or
    /// `baseline-3views` when planned on 3 observed views). Sections: `success` (object
    /// `*` = all), `object_success`, `gate`, `hand_gate` (self/inter-hand threshold),
    /// `test` (metric = `pass_pct_<test>`), `epen_filtered` (success among E_pen < 0.001),
    /// `failure` (metric = pattern), `partial`
    /// (failed grasps that held in some tests), `quality` (the convex force-closure metric:
    /// `measured`, `not_recorded` and `missing_<reason>` counts, `held_mean`,
    /// `held_median`, `failed_mean`, `failed_median`, `median` values, only where they
    /// exist, and `lower_success_pct` / `upper_success_pct` with their counts), `energy`
    /// (metric = term, value = mean), `estimated` (the energy gate's pass rate), `estimate`
    /// (its precision and recall against the simulator), `predicted` (the calibrated
    /// model's `predicted_pct` per object and density, and its `auc` per density), `versus_baseline` (the comparison with
    /// the baseline: `difference_pp`, `ci95_low_pp`, `ci95_high_pp`, and where grasps are
    /// paired `mcnemar_only_variant`, `mcnemar_only_baseline`, `mcnemar_p`; `resolved` 1 or
    /// 0), `grasps_needed` (`per_variant`, `per_object`, with the baseline's count and
    /// total). The Wilson intervals are not repeated here: they follow from count and total.
    ///
    /// The further protocols of a run follow, their sections prefixed `<protocol>:`.
    pub fn to_csv(&self) -> String {
        let mut records = vec![CSV_HEADER.map(String::from).to_vec()];
        self.csv_records("", &mut records);
        for p in &self.protocols {
            let prefix = format!("{}:", p.protocol.as_deref().unwrap_or("?"));
            p.csv_records(&prefix, &mut records);
        }
        csv_text(records)
    }

    /// The rows of one protocol's tables, `prefix` before each section name.
    fn csv_records(&self, prefix: &str, records: &mut Vec<Vec<String>>) {
        let mut row = |sec: &str,
                       v: &str,
                       o: &str,
                       d: Option<f64>,
                       t: Option<f64>,
                       m: &str,
                       r: Option<Rate>,
                       value: f64| {
            let d = d.map(|x| x.to_string()).unwrap_or_default();
            let t = t.map(|x| x.to_string()).unwrap_or_default();
            let (c, n) = r
                .map(|r| (r.count.to_string(), r.total.to_string()))
                .unwrap_or_default();
            records.push(vec![
                format!("{prefix}{sec}"),
                v.into(),
                o.into(),
                d,
                t,
                m.into(),
                c,
                n,
                format!("{value:.6}"),
            ]);
        };
        for v in &self.variants {
            for (k, r) in v.partial.iter().enumerate() {
                row(
                    "partial",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    None,
                    "partial_count",
                    Some(*r),
                    r.count as f64,
                );
            }
            for (k, r) in v.success.iter().enumerate() {
                row(
                    "success",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    None,
                    "success_pct",
                    Some(*r),
                    r.pct(),
                );
            }
            for (k, r) in v.object_success.iter().enumerate() {
                row(
                    "object_success",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    None,
                    "objects_pct",
                    Some(*r),
                    r.pct(),
                );
            }
            for o in &v.objects {
                for (k, r) in o.success.iter().enumerate() {
                    row(
                        "success",
                        &v.key,
                        &o.object,
                        Some(self.densities[k]),
                        None,
                        "success_pct",
                        Some(*r),
                        r.pct(),
                    );
                }
                row(
                    "estimated",
                    &v.key,
                    &o.object,
                    None,
                    None,
                    "estimated_pct",
                    Some(o.estimated),
                    o.estimated.pct(),
                );
                for (k, p) in o.predicted.iter().enumerate() {
                    row(
                        "predicted",
                        &v.key,
                        &o.object,
                        Some(self.densities[k]),
                        None,
                        "predicted_pct",
                        None,
                        *p,
                    );
                }
            }
            for g in &v.gates {
                for (k, r) in g.success.iter().enumerate() {
                    row(
                        "gate",
                        &v.key,
                        "*",
                        Some(self.densities[k]),
                        Some(g.threshold),
                        "success_pct",
                        Some(*r),
                        r.pct(),
                    );
                }
            }
            for g in &v.hand_gates {
                for (k, r) in g.success.iter().enumerate() {
                    row(
                        "hand_gate",
                        &v.key,
                        "*",
                        Some(self.densities[k]),
                        Some(g.threshold),
                        "success_pct",
                        Some(*r),
                        r.pct(),
                    );
                }
            }
            for (name, rates) in &v.per_test {
                for (k, r) in rates.iter().enumerate() {
                    row(
                        "test",
                        &v.key,
                        "*",
                        Some(self.densities[k]),
                        None,
                        &format!("pass_pct_{name}"),
                        Some(*r),
                        r.pct(),
                    );
                }
            }
            for (k, r) in v.epen_filtered.iter().enumerate() {
                row(
                    "epen_filtered",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    Some(0.001),
                    "success_pct",
                    Some(*r),
                    r.pct(),
                );
            }
            for (k, r) in v.estimate_precision.iter().enumerate() {
                row(
                    "estimate",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    None,
                    "precision_pct",
                    Some(*r),
                    r.pct(),
                );
            }
            for (k, r) in v.estimate_recall.iter().enumerate() {
                row(
                    "estimate",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    None,
                    "recall_pct",
                    Some(*r),
                    r.pct(),
                );
            }
            for (k, f) in v.failures.iter().enumerate() {
                for p in FailurePattern::NAMES {
                    let n = f.get(p).copied().unwrap_or(0);
                    row(
                        "failure",
                        &v.key,
                        "*",
                        Some(self.densities[k]),
                        None,
                        p,
                        None,
                        n as f64,
                    );
                }
            }
            for (k, q) in v.quality.iter().enumerate() {
                let d = Some(self.densities[k]);
                row(
                    "quality",
                    &v.key,
                    "*",
                    d,
                    None,
                    "measured",
                    None,
                    q.measured as f64,
                );
                row(
                    "quality",
                    &v.key,
                    "*",
                    d,
                    None,
                    "not_recorded",
                    None,
                    q.not_recorded as f64,
                );
                for name in FcMissing::NAMES {
                    row(
                        "quality",
                        &v.key,
                        "*",
                        d,
                        None,
                        &format!("missing_{name}"),
                        None,
                        q.missing.get(name).copied().unwrap_or(0) as f64,
                    );
                }
                let values = [
                    ("held_mean", q.held.mean),
                    ("held_median", q.held.median),
                    ("failed_mean", q.failed.mean),
                    ("failed_median", q.failed.median),
                    ("median", q.median),
                ];
                for (name, value) in values {
                    if let Some(x) = value {
                        row("quality", &v.key, "*", d, None, name, None, x);
                    }
                }
                row(
                    "quality",
                    &v.key,
                    "*",
                    d,
                    None,
                    "lower_success_pct",
                    Some(q.lower),
                    q.lower.pct(),
                );
                row(
                    "quality",
                    &v.key,
                    "*",
                    d,
                    None,
                    "upper_success_pct",
                    Some(q.upper),
                    q.upper.pct(),
                );
                if let Some(c) = &q.closure_mu {
                    row(
                        "closure_mu",
                        &v.key,
                        "*",
                        d,
                        None,
                        "recorded",
                        None,
                        c.recorded as f64,
                    );
                    for (name, value) in [
                        ("held_mean", c.held.mean),
                        ("held_median", c.held.median),
                        ("failed_mean", c.failed.mean),
                        ("failed_median", c.failed.median),
                        ("auc", c.auc),
                    ] {
                        if let Some(x) = value {
                            row("closure_mu", &v.key, "*", d, None, name, None, x);
                        }
                    }
                    row(
                        "closure_mu",
                        &v.key,
                        "*",
                        d,
                        None,
                        "held_open_pct",
                        Some(c.held_open),
                        c.held_open.pct(),
                    );
                    row(
                        "closure_mu",
                        &v.key,
                        "*",
                        d,
                        None,
                        "failed_open_pct",
                        Some(c.failed_open),
                        c.failed_open.pct(),
                    );
                }
            }
            for (t, m) in &v.mean_energy {
                row("energy", &v.key, "*", None, None, t, None, *m);
            }
            row(
                "estimated",
                &v.key,
                "*",
                None,
                None,
                "estimated_pct",
                Some(v.estimated),
                v.estimated.pct(),
            );
            for (k, p) in v.predicted.iter().enumerate() {
                row(
                    "predicted",
                    &v.key,
                    "*",
                    Some(self.densities[k]),
                    None,
                    "predicted_pct",
                    None,
                    *p,
                );
            }
            for (k, a) in v.predicted_auc.iter().enumerate() {
                if let Some(a) = a {
                    row(
                        "predicted",
                        &v.key,
                        "*",
                        Some(self.densities[k]),
                        None,
                        "auc",
                        None,
                        *a,
                    );
                }
            }
            for c in &v.versus_baseline {
                let d = Some(c.density);
                row(
                    "versus_baseline",
                    &v.key,
                    "*",
                    d,
                    None,
                    "difference_pp",
                    None,
                    c.difference_pp,
                );
                row(
                    "versus_baseline",
                    &v.key,
                    "*",
                    d,
                    None,
                    "ci95_low_pp",
                    None,
                    c.ci95_pp[0],
                );
                row(
                    "versus_baseline",
                    &v.key,
                    "*",
                    d,
                    None,
                    "ci95_high_pp",
                    None,
                    c.ci95_pp[1],
                );
                if let Some(m) = c.mcnemar {
                    row(
                        "versus_baseline",
                        &v.key,
                        "*",
                        d,
                        None,
                        "mcnemar_only_variant",
                        None,
                        m.only_variant as f64,
                    );
                    row(
                        "versus_baseline",
                        &v.key,
                        "*",
                        d,
                        None,
                        "mcnemar_only_baseline",
                        None,
                        m.only_baseline as f64,
                    );
                    row(
                        "versus_baseline",
                        &v.key,
                        "*",
                        d,
                        None,
                        "mcnemar_p",
                        None,
                        m.p,
                    );
                }
                row(
                    "versus_baseline",
                    &v.key,
                    "*",
                    d,
                    None,
                    "resolved",
                    None,
                    c.resolved as u8 as f64,
                );
            }
        }
        for n in &self.grasps_needed {
            let d = Some(n.density);
            row(
                "grasps_needed",
                "baseline",
                "*",
                d,
                None,
                "per_variant",
                Some(n.baseline),
                n.per_variant as f64,
            );
            row(
                "grasps_needed",
                "baseline",
                "*",
                d,
                None,
                "per_object",
                Some(n.baseline),
                n.per_object as f64,
            );
        }
    }

    /// `summary.json`: the summary itself, pretty-printed, with a final line break.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a Summary serialises") + "\n"
    }
}
