//! `summary.md`: the tables for humans (and, through the same Markdown, the report page's).
use std::fmt::Write as _;

use super::compare;
use super::summarise::quality_recorded;
use super::{GateRow, Rate, Spread, Summary, VariantSummary};
use crate::energy::Variant;
use crate::stats::{BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED};
use crate::validate::{FailurePattern, FcMissing};

impl Rate {
    /// `20.0 % (16/80) [12.7, 30.0]` (the 95 % Wilson interval in brackets), or `–` for no
    /// grasps.
    pub(super) fn cell(&self) -> String {
        match self.ci95() {
            None => "–".into(),
            Some(ci) => format!(
                "{:.1} % ({}/{}) {}",
                self.pct(),
                self.count,
                self.total,
                interval(ci)
            ),
        }
    }

    /// `20.0 [12.7, 30.0]`, or `–` for no grasps.
    pub(super) fn short(&self) -> String {
        match self.ci95() {
            None => "–".into(),
            Some(ci) => format!("{:.1} {}", self.pct(), interval(ci)),
        }
    }

    /// `20.0 % [12.7, 30.0]`, or `–` for no grasps.
    fn percent(&self) -> String {
        match self.ci95() {
            None => "–".into(),
            Some(ci) => format!("{:.1} % {}", self.pct(), interval(ci)),
        }
    }
}

/// `[12.7, 30.0]`.
fn interval((lo, hi): (f64, f64)) -> String {
    format!("[{lo:.1}, {hi:.1}]")
}

impl Spread {
    fn cell(&self) -> String {
        match (self.mean, self.median) {
            (Some(m), Some(q)) => format!("{m:.3} / {q:.3} ({})", self.count),
            _ => "–".into(),
        }
    }
}

/// Sentences of the tables' prose, one piece a line; [`prose`] joins them with spaces.
mod text {
    pub const SUCCESS: &[&str] = &[
        "A grasp succeeds at ρ when, in every hold test, {rule}.",
        "Percent of all grasps (successes/grasps) [95 % Wilson score interval];",
        "every rate below carries its interval in brackets.",
    ];
    /// The pass rule of files written before it was recorded (every protocol then had it).
    pub const OLD_RULE: &str =
        "the object stays within the displacement and rotation limits and still touches a hand";
    pub const VERSUS: &[&str] = &[
        "Each variant against `baseline` planned on the same view, on the objects both finished.",
        "The difference is in percentage points, with a 95 % percentile bootstrap interval over objects",
        "({resamples} resamples of the objects with replacement, each keeping all its grasps under both",
        "variants, seed {seed}).",
        "McNemar's exact test (two-sided binomial on the discordant pairs) compares grasps paired by",
        "seed, object and index, which start from the same initial grasp in every two-hand variant;",
        "`left`, `right` and `uni2bim` draw their hands from the single-hand streams, so their grasps are",
        "not paired with the baseline's and the test is skipped (–).",
    ];
    /// After [`VERSUS`] when a variant in the table samples its grasps.
    pub const VERSUS_SAMPLED: &[&str] = &[
        "{variants} samples its grasps from the diffusion model, each from its own noise stream of seed,",
        "object and index, and polishes them: they are not paired with the baseline's either, and the",
        "test is skipped (–).",
    ];
    pub const VERSUS_RESOLVED: &str =
        "A difference is resolved when its interval excludes 0 and, where McNemar applies, p < 0.05.";
    pub const NO_BASELINE: &str = "No `baseline` in this run: nothing to compare with.";
    pub const ONLY_BASELINE: &str =
        "No variant besides `baseline` on the same view and objects: nothing to compare.";
    pub const NEEDED: &[&str] = &[
        "Grasps per variant to resolve a difference of {points} percentage points from this run's baseline",
        "rate (two-sided test at 5 %, power 80 %), by the normal approximation for two independent",
        "proportions (Fleiss, no continuity correction; rough for rates near 0 or 100 %), and per object",
        "over this run's objects.",
        "It ignores the pairing of grasps (paired grasps whose outcomes agree need fewer) and the",
        "clustering of grasps in objects (objects that differ need more).",
    ];
    pub const VIEWS: &[&str] = &[
        "Grasps planned on the full mesh or on a GPIS fitted to a partial point cloud from 1–3 views,",
        "all validated on the true mesh; cells `ρ = {densities}` in percent.",
    ];
    pub const QUALITY: &[&str] = &[
        "SpringGrasp's convex force-closure metric E_fc = min ‖Σ f‖ + ‖Σ p × f‖ over contact forces",
        "in the friction cones that each push at least F_min, from MuJoCo's hand–object contacts",
        "after the squeeze (the state the hold tests start from), independent of the optimiser's energy.",
        "0: the contacts can balance their own pushes; larger is further from force closure.",
        "Cells: mean / median E_fc (grasps); success of the grasps at or below the median E_fc of that",
        "row against those above it; the ROC AUC of E_fc for held against failed grasps (the chance",
        "that a held grasp scores lower than a failed one, ties half: 0.5 separates nothing);",
        "grasps without a value (gated by penetration / diverged / fewer than 2 contacts / solver failed).",
    ];
    pub const CLOSURE_MU: &[&str] = &[
        "**The least friction that closes the grasp**: the smallest μ at which the same contacts",
        "reach force closure (E_fc = 0), by bisection to 1/256 of the cones' μ; where E_fc is 0 at",
        "the protocol's μ for almost every grasp, this still orders them. Cells: mean / median μ",
        "(grasps reaching closure within the cones' μ); the grasps that do not even there",
        "(of the held, of the failed); the ROC AUC of the least μ for held against failed grasps",
        "(those without closure ranked last): above 0.5, grasps that need less friction hold more often.",
    ];
    pub const QUALITY_NOT_RECORDED: &[&str] = &[
        "**Not recorded**: this run's grasps were validated before the metric existed (or with it off);",
        "validate them again (`pipeline validate`, or a new `pipeline run`) to get it.",
    ];
    pub const PROTOCOLS: &[&str] = &[
        "The same grasps validated under each protocol; percent of all grasps held, cells `ρ = {densities}`.",
        "Each protocol's full tables follow at the end (`# Protocol …`).",
    ];
    pub const GATE: &[&str] = &[
        "Success counted only for grasps whose deepest hand–object penetration at the grasp pose",
        "is at most the threshold; percent of all grasps, cells `ρ = {densities}`.",
    ];
    pub const HAND_GATE: &[&str] = &[
        "Success counted only for grasps whose deeper self or inter-hand penetration at the grasp pose",
        "(before any step) is at most the threshold; percent of all grasps, cells `ρ = {densities}`.",
    ];
    pub const PER_TEST: &[&str] = &[
        "Percent of all grasps that passed each hold test (gated grasps pass none); the last column is",
        "the success rate among the grasps with E_pen < 0.001 (the optimiser's penetration energy,",
        "DexGraspNet's filter), with their count; cells `ρ = {densities}`.",
    ];
    pub const FAILURES: &[&str] = &[
        "Failed grasps by the first pattern that applies (A hand–object penetration gate, C inter-hand,",
        "B self (gated, or deeper than the pattern depth), D no contact, slipped, unstable);",
        "cells `ρ = {densities}`.",
    ];
    pub const ENERGY: &[&str] = &[
        "Mean energy terms of the optimised grasps (unweighted), the share that passes the",
        "energy gate (E_dis < 0.02, E_pen < 0.001, E_fc < 0.5, E_spen < 0.002, E_bimpen <",
        "0.002: DexGraspNet's kind of estimate, one figure for every protocol and density),",
        "the predicted success (below) and the simulated success.",
    ];
    pub const PREDICTED: &[&str] = &[
        "The predicted success is the mean, over the grasps, of the chance a logistic model",
        "gives each from its energy terms, its hand count, the density and the object's volume",
        "as MuJoCo simulates it (its convex pieces'); the model was fitted to the",
        "simulated outcomes of other grasps under this protocol's settings: {source}. AUC: the",
        "chance that a held grasp gets a higher predicted chance than a failed one (0.5 is",
        "no better than a coin). Cells `ρ = {densities}`.",
    ];
    pub const NOT_PREDICTED: &[&str] = &[
        "No predicted success: no calibrated model matches this protocol's settings (the",
        "shipped models cover the default gravity6, force6 and bimangrasp; `pipeline",
        "calibrate` fits one to validated runs, `pipeline report --calibration` uses it).",
    ];
    pub const NEEDS_MASSES: &[&str] = &[
        "No predicted success: the model needs each object's simulated volume, which the",
        "validation records with its mass (run with --validate).",
    ];
    pub const ESTIMATE: &[&str] = &[
        "The energy gate against the simulator: of the grasps it passes, the share that held",
        "(precision), and of the grasps that held, the share it passed (recall); cells",
        "`ρ = {densities}`.",
    ];
}

/// A p-value with its relation, for "p {}": `= 0.021` (three decimals), `< 0.001` below.
pub(super) fn p_text(p: f64) -> String {
    if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("= {p:.3}")
    }
}

/// `pieces` joined with spaces.
fn prose(pieces: &[&str]) -> String {
    pieces.join(" ")
}

/// A paragraph: the text, then a blank line.
fn paragraph(s: &mut String, text: &str) {
    let _ = writeln!(s, "{text}\n");
}

/// A section heading after a blank line, then a blank line.
fn heading(s: &mut String, title: &str) {
    let _ = writeln!(s, "\n## {title}\n");
}

/// One table row: `| a | b |`.
fn row(s: &mut String, cells: &[&str]) {
    let _ = writeln!(s, "| {} |", cells.join(" | "));
}

/// The rule under a table's header: `|---|` and `n` more `---|`.
fn rule(s: &mut String, n: usize) {
    let _ = writeln!(s, "|---|{}", "---|".repeat(n));
}

/// Per-density figures of one cell, `a / b / c`.
fn per_density(rates: &[Rate], f: impl Fn(&Rate) -> String) -> String {
    rates.iter().map(f).collect::<Vec<_>>().join(" / ")
}

impl Summary {
    fn density_headers(&self) -> Vec<String> {
        self.densities.iter().map(|d| format!("ρ = {d}")).collect()
    }

    /// The densities as a table cell's key, `5000 / 2500 / 500`.
    fn density_list(&self) -> String {
        self.densities
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(" / ")
    }

    /// `pieces` joined, with `{densities}` replaced by [`Summary::density_list`].
    fn prose_with_densities(&self, pieces: &[&str]) -> String {
        prose(pieces).replace("{densities}", &self.density_list())
    }

    /// The paper's table alone (for the terminal and the README).
    pub fn paper_table(&self) -> String {
        let mut s = String::new();
        row(&mut s, &["method", &self.density_headers().join(" | ")]);
        rule(&mut s, self.densities.len());
        for v in &self.variants {
            let cells: Vec<String> = v.success.iter().map(Rate::cell).collect();
            row(
                &mut s,
                &[&format!("{} ({})", v.label, v.key), &cells.join(" | ")],
            );
        }
        s
    }

    /// Success per object and per number of views (the full mesh as the reference), for
    /// each variant planned on partial views; empty when the run observed nothing.
    pub fn views_table(&self) -> String {
        let mut s = String::new();
        let mut variants: Vec<&str> = Vec::new();
        for v in &self.variants {
            if v.key != v.variant && !variants.contains(&v.variant.as_str()) {
                variants.push(&v.variant);
            }
        }
        if variants.is_empty() {
            return s;
        }
        heading(&mut s, "Success by what the planner saw");
        paragraph(&mut s, &self.prose_with_densities(text::VIEWS));
        for name in variants {
            let rows: Vec<&VariantSummary> =
                self.variants.iter().filter(|v| v.variant == name).collect();
            let _ = writeln!(s, "### {name}\n");
            row(
                &mut s,
                &[
                    "object",
                    &rows
                        .iter()
                        .map(|r| r.seen.clone())
                        .collect::<Vec<_>>()
                        .join(" | "),
                ],
            );
            rule(&mut s, rows.len());
            let objects: Vec<&str> = rows[0].objects.iter().map(|o| o.object.as_str()).collect();
            for o in objects {
                let cells: Vec<String> = rows
                    .iter()
                    .map(|r| match r.objects.iter().find(|x| x.object == o) {
                        Some(x) if x.status == "ok" => per_density(&x.success, Rate::short),
                        Some(_) => "failed".into(),
                        None => "–".into(),
                    })
                    .collect();
                row(&mut s, &[o, &cells.join(" | ")]);
            }
            let all: Vec<String> = rows
                .iter()
                .map(|r| per_density(&r.success, Rate::short))
                .collect();
            row(&mut s, &["**all objects**", &all.join(" | ")]);
            let partial: Vec<String> = rows
                .iter()
                .map(|r| per_density(&r.partial, |p| p.count.to_string()))
                .collect();
            row(
                &mut s,
                &["partial successes (grasps)", &partial.join(" | ")],
            );
            s.push('\n');
        }
        s
    }

    /// Does the simulator's grasp quality predict its outcome: E_fc of held against failed
    /// grasps, and success below and above the median E_fc, per variant × density.
    pub fn quality_table(&self) -> String {
        let mut s = String::new();
        heading(
            &mut s,
            "Grasp quality: convex force closure in the simulator",
        );
        paragraph(&mut s, &prose(text::QUALITY));
        if !quality_recorded(&self.variants) {
            let _ = writeln!(s, "{}", prose(text::QUALITY_NOT_RECORDED));
            return s;
        }
        paragraph(&mut s, &format!("Settings: {}.", self.quality_settings));
        let heads = [
            "method",
            "ρ",
            "E_fc held",
            "E_fc failed",
            "median E_fc",
            "success, E_fc ≤ median",
            "success, E_fc > median",
            "ROC AUC",
            "no value",
            "not recorded",
        ];
        row(&mut s, &heads);
        rule(&mut s, heads.len() - 1);
        for v in &self.variants {
            for (q, d) in v.quality.iter().zip(&self.densities) {
                let median = q
                    .median
                    .map(|m| format!("{m:.3}"))
                    .unwrap_or_else(|| "–".into());
                let missing: Vec<String> = FcMissing::NAMES
                    .iter()
                    .map(|n| q.missing.get(*n).copied().unwrap_or(0).to_string())
                    .collect();
                let cells = [
                    v.key.clone(),
                    d.to_string(),
                    q.held.cell(),
                    q.failed.cell(),
                    median,
                    q.lower.cell(),
                    q.upper.cell(),
                    q.auc
                        .map(|a| format!("{a:.2}"))
                        .unwrap_or_else(|| "–".into()),
                    missing.join(" / "),
                    q.not_recorded.to_string(),
                ];
                row(
                    &mut s,
                    &cells.iter().map(String::as_str).collect::<Vec<_>>(),
                );
            }
        }
        if self
            .variants
            .iter()
            .flat_map(|v| &v.quality)
            .any(|q| q.closure_mu.is_some())
        {
            s.push('\n');
            paragraph(&mut s, &prose(text::CLOSURE_MU));
            let heads = [
                "method",
                "ρ",
                "μ held",
                "μ failed",
                "no closure at μ: held",
                "no closure at μ: failed",
                "ROC AUC",
                "recorded",
            ];
            row(&mut s, &heads);
            rule(&mut s, heads.len() - 1);
            for v in &self.variants {
                for (q, d) in v.quality.iter().zip(&self.densities) {
                    let Some(c) = &q.closure_mu else { continue };
                    let cells = [
                        v.key.clone(),
                        d.to_string(),
                        c.held.cell(),
                        c.failed.cell(),
                        c.held_open.cell(),
                        c.failed_open.cell(),
                        c.auc
                            .map(|a| format!("{a:.2}"))
                            .unwrap_or_else(|| "–".into()),
                        c.recorded.to_string(),
                    ];
                    row(
                        &mut s,
                        &cells.iter().map(String::as_str).collect::<Vec<_>>(),
                    );
                }
            }
        }
        s
    }

    /// The success of every protocol of the run side by side (empty for one protocol):
    /// one column per protocol, cells `ρ = …` in percent.
    pub fn protocols_table(&self) -> String {
        let mut s = String::new();
        if self.protocols.is_empty() {
            return s;
        }
        let all: Vec<&Summary> = std::iter::once(self).chain(&self.protocols).collect();
        let name = |x: &Summary| x.protocol.clone().unwrap_or_else(|| "?".into());
        heading(&mut s, "Protocols side by side");
        paragraph(&mut s, &self.prose_with_densities(text::PROTOCOLS));
        row(
            &mut s,
            &[
                "method",
                &all.iter()
                    .map(|x| format!("`{}`", name(x)))
                    .collect::<Vec<_>>()
                    .join(" | "),
            ],
        );
        rule(&mut s, all.len());
        for (i, v) in self.variants.iter().enumerate() {
            let cells: Vec<String> = all
                .iter()
                .map(|x| {
                    x.variants
                        .get(i)
                        .map(|w| per_density(&w.success, Rate::short))
                        .unwrap_or_else(|| "–".into())
                })
                .collect();
            row(&mut s, &[&v.key, &cells.join(" | ")]);
        }
        s
    }

    /// `summary.md`.
    pub fn to_markdown(&self) -> String {
        let mut s = self.to_markdown_one();
        for p in &self.protocols {
            let _ = writeln!(
                s,
                "\n# Protocol `{}`\n",
                p.protocol.as_deref().unwrap_or("?")
            );
            // Its own tables one heading level down, without the title line.
            for line in p.to_markdown_one().lines().skip(1) {
                if line.starts_with('#') {
                    s.push('#');
                }
                s.push_str(line);
                s.push('\n');
            }
        }
        s
    }

    fn to_markdown_one(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Run summary\n");
        paragraph(&mut s, &format!("{}; {}.", self.program, self.settings));
        if !self.failed.is_empty() {
            paragraph(&mut s, "**Failed objects** (left out of the tables below):");
            for f in &self.failed {
                let _ = writeln!(s, "- {f}");
            }
            s.push('\n');
        }
        if !self.pending.is_empty() {
            paragraph(
                &mut s,
                &format!(
                    "**Not finished** (resume with `pipeline run --resume`): {}",
                    self.pending.join(", ")
                ),
            );
        }
        if self.validated {
            paragraph(
                &mut s,
                "## Simulated success rate per object density ρ (kg/m³)",
            );
            let rule = if self.pass_rule.is_empty() {
                text::OLD_RULE
            } else {
                &self.pass_rule
            };
            paragraph(&mut s, &prose(text::SUCCESS).replace("{rule}", rule));
            s.push_str(&self.paper_table());
            self.versus_table(&mut s);
            self.needed_table(&mut s);
            s.push_str(&self.protocols_table());
            self.object_success_table(&mut s);
            self.gate_tables(&mut s);
            self.per_test_table(&mut s);
            self.failure_table(&mut s);
            s.push_str(&self.views_table());
            s.push_str(&self.quality_table());
        }
        self.energy_table(&mut s);
        self.prediction_table(&mut s);
        self.estimate_table(&mut s);
        self.per_object_tables(&mut s);
        s
    }

    /// Each variant against the baseline, per density.
    fn versus_table(&self, s: &mut String) {
        heading(s, "Against the baseline");
        if !self.variants.iter().any(|v| v.variant == "baseline") {
            paragraph(s, text::NO_BASELINE);
            return;
        }
        if self.variants.iter().all(|v| v.versus_baseline.is_empty()) {
            paragraph(s, text::ONLY_BASELINE);
            return;
        }
        let mut intro = prose(text::VERSUS)
            .replace("{resamples}", &BOOTSTRAP_RESAMPLES.to_string())
            .replace("{seed}", &BOOTSTRAP_SEED.to_string());
        // Decided by where each compared variant's grasps start, not by its name.
        let mut sampled: Vec<&str> = self
            .variants
            .iter()
            .filter(|v| !v.versus_baseline.is_empty())
            .filter_map(|v| v.variant.parse::<Variant>().ok())
            .filter(|v| compare::start(*v) == compare::Start::Sampled)
            .map(|v| v.name())
            .collect();
        sampled.dedup();
        if !sampled.is_empty() {
            let names: Vec<String> = sampled.iter().map(|n| format!("`{n}`")).collect();
            intro.push(' ');
            intro.push_str(&prose(text::VERSUS_SAMPLED).replace("{variants}", &names.join(", ")));
        }
        intro.push(' ');
        intro.push_str(text::VERSUS_RESOLVED);
        paragraph(s, &intro);
        let heads = [
            "method",
            "ρ",
            "objects",
            "success",
            "baseline",
            "difference, pp [95 % bootstrap]",
            "McNemar: only this / only baseline, p",
            "resolved?",
        ];
        row(s, &heads);
        rule(s, heads.len() - 1);
        for v in &self.variants {
            for c in &v.versus_baseline {
                let [lo, hi] = c.ci95_pp;
                let difference = format!("{:+.1} [{lo:+.1}, {hi:+.1}]", c.difference_pp);
                let mcnemar = c.mcnemar.map_or("–".to_string(), |m| {
                    format!(
                        "{} / {}, p {}",
                        m.only_variant,
                        m.only_baseline,
                        p_text(m.p)
                    )
                });
                let verdict = if c.resolved {
                    "yes"
                } else if lo <= 0.0 && hi >= 0.0 {
                    "no: interval contains 0"
                } else {
                    "no: p ≥ 0.05"
                };
                let cells = [
                    format!("{} vs {}", v.key, c.baseline),
                    c.density.to_string(),
                    c.objects.to_string(),
                    c.success.cell(),
                    c.baseline_success.cell(),
                    difference,
                    mcnemar,
                    verdict.to_string(),
                ];
                row(s, &cells.iter().map(String::as_str).collect::<Vec<_>>());
            }
        }
    }

    /// Grasps needed to resolve a 5-point difference.
    fn needed_table(&self, s: &mut String) {
        let Some(first) = self.grasps_needed.first() else {
            return;
        };
        heading(s, "Grasps needed to resolve a difference");
        paragraph(
            s,
            &prose(text::NEEDED).replace("{points}", &first.difference_pp.to_string()),
        );
        let per_object = format!("grasps per object ({} objects)", first.objects);
        row(
            s,
            &[
                "ρ",
                "baseline",
                "grasps per variant",
                &per_object,
                "this run, per object",
            ],
        );
        rule(s, 4);
        for n in &self.grasps_needed {
            let this_run = format!("{:.0}", n.baseline.total as f64 / n.objects as f64);
            row(
                s,
                &[
                    &n.density.to_string(),
                    &n.baseline.cell(),
                    &n.per_variant.to_string(),
                    &n.per_object.to_string(),
                    &this_run,
                ],
            );
        }
    }

    fn object_success_table(&self, s: &mut String) {
        heading(
            s,
            "Object success rate (objects with at least one successful grasp)",
        );
        row(s, &["method", &self.density_headers().join(" | ")]);
        rule(s, self.densities.len());
        for v in &self.variants {
            let cells: Vec<String> = v.object_success.iter().map(Rate::cell).collect();
            row(s, &[&v.key, &cells.join(" | ")]);
        }
    }

    /// The hand–object and the hand–hand penetration gates.
    fn gate_tables(&self, s: &mut String) {
        heading(s, "Success with a penetration-depth gate");
        paragraph(s, &self.prose_with_densities(text::GATE));
        self.gate_table(s, |v| &v.gates);
        heading(s, "Success with a hand–hand penetration gate");
        paragraph(
            s,
            &format!(
                "{} {}",
                self.prose_with_densities(text::HAND_GATE),
                self.hand_gate_note
            ),
        );
        self.gate_table(s, |v| &v.hand_gates);
    }

    fn gate_table(&self, s: &mut String, gates: impl Fn(&VariantSummary) -> &[GateRow]) {
        let Some(first) = self.variants.first() else {
            return;
        };
        let heads: Vec<String> = gates(first)
            .iter()
            .map(|g| format!("≤ {} mm", g.threshold * 1000.0))
            .collect();
        row(s, &["method", &heads.join(" | ")]);
        rule(s, heads.len());
        for v in &self.variants {
            let cells: Vec<String> = gates(v)
                .iter()
                .map(|g| per_density(&g.success, Rate::short))
                .collect();
            row(s, &[&v.key, &cells.join(" | ")]);
        }
    }

    fn per_test_table(&self, s: &mut String) {
        heading(s, "Pass rate per hold test, and DexGraspNet's E_pen filter");
        paragraph(s, &self.prose_with_densities(text::PER_TEST));
        let Some(first) = self.variants.iter().find(|v| !v.per_test.is_empty()) else {
            return;
        };
        let heads: Vec<String> = first
            .per_test
            .iter()
            .map(|t| format!("`{}`", t.0))
            .collect();
        row(s, &["method", &heads.join(" | "), "success, E_pen < 0.001"]);
        rule(s, heads.len() + 1);
        for v in &self.variants {
            let cells: Vec<String> = v
                .per_test
                .iter()
                .map(|t| per_density(&t.1, Rate::short))
                .collect();
            let filtered = per_density(&v.epen_filtered, |r| match r.ci95() {
                None => "–".into(),
                Some(ci) => format!("{:.1} ({}/{}) {}", r.pct(), r.count, r.total, interval(ci)),
            });
            row(s, &[&v.key, &cells.join(" | "), &filtered]);
        }
    }

    fn failure_table(&self, s: &mut String) {
        heading(s, "Failure patterns");
        paragraph(s, &self.prose_with_densities(text::FAILURES));
        row(
            s,
            &[
                "method",
                &FailurePattern::NAMES.join(" | "),
                "partial (failed, some tests held)",
            ],
        );
        rule(s, FailurePattern::NAMES.len() + 1);
        for v in &self.variants {
            let cells: Vec<String> = FailurePattern::NAMES
                .iter()
                .map(|p| {
                    v.failures
                        .iter()
                        .map(|f| f.get(*p).copied().unwrap_or(0).to_string())
                        .collect::<Vec<_>>()
                        .join(" / ")
                })
                .collect();
            let partial = per_density(&v.partial, |r| r.count.to_string());
            row(s, &[&v.key, &cells.join(" | "), &partial]);
        }
    }

    fn energy_table(&self, s: &mut String) {
        heading(s, "Energy and the simulator");
        paragraph(s, &prose(text::ENERGY));
        // SpringGrasp's terms only where some variant used them (0 otherwise).
        let used = |t: &str| {
            self.variants
                .iter()
                .any(|v| v.mean_energy.get(t).is_some_and(|m| *m != 0.0))
        };
        let all_terms = [
            "dis", "fc", "pen", "spen", "bimpen", "sep", "uncer", "spring", "total",
        ];
        let terms: Vec<&str> = all_terms
            .into_iter()
            .filter(|t| !matches!(*t, "uncer" | "spring") || used(t))
            .collect();
        let energy_heads = terms
            .iter()
            .map(|t| format!("E_{t}"))
            .collect::<Vec<_>>()
            .join(" | ");
        let predicted = self.variants.iter().any(|v| !v.predicted.is_empty());
        let mut heads = vec![
            "method".to_string(),
            energy_heads,
            "energy gate".to_string(),
        ];
        if predicted {
            heads.extend(
                self.density_headers()
                    .iter()
                    .map(|h| format!("predicted {h}")),
            );
        }
        if self.validated {
            heads.extend(
                self.density_headers()
                    .iter()
                    .map(|h| format!("simulated {h}")),
            );
        }
        let heads: Vec<&str> = heads.iter().map(String::as_str).collect();
        row(s, &heads);
        let nd = self.densities.len();
        rule(
            s,
            terms.len() + 1 + if predicted { nd } else { 0 } + if self.validated { nd } else { 0 },
        );
        for v in &self.variants {
            let mut cells = vec![v.key.clone()];
            cells.extend(
                terms
                    .iter()
                    .map(|t| format!("{:.4}", v.mean_energy.get(*t).copied().unwrap_or(0.0))),
            );
            cells.push(v.estimated.percent());
            if predicted {
                cells.extend((0..self.densities.len()).map(|k| {
                    v.predicted
                        .get(k)
                        .map_or("–".to_string(), |p| format!("{p:.1} %"))
                }));
            }
            cells.extend(v.success.iter().map(Rate::percent));
            let cells: Vec<&str> = cells.iter().map(String::as_str).collect();
            row(s, &cells);
        }
    }

    /// Predicted against simulated success, per variant and density, and the AUC.
    fn prediction_table(&self, s: &mut String) {
        if !self.variants.iter().any(|v| !v.predicted.is_empty()) {
            heading(s, "Predicted success against the simulator");
            paragraph(
                s,
                &prose(if self.validated {
                    text::NOT_PREDICTED
                } else {
                    text::NEEDS_MASSES
                }),
            );
            return;
        }
        heading(s, "Predicted success against the simulator");
        paragraph(
            s,
            &self
                .prose_with_densities(text::PREDICTED)
                .replace("{source}", &self.prediction),
        );
        let pct = |p: &f64| format!("{p:.1} %");
        if self.validated {
            row(
                s,
                &[
                    "method",
                    "predicted",
                    "simulated",
                    "predicted − simulated (points)",
                    "AUC",
                ],
            );
            rule(s, 4);
        } else {
            row(s, &["method", "predicted"]);
            rule(s, 1);
        }
        for v in &self.variants {
            let predicted = v.predicted.iter().map(pct).collect::<Vec<_>>().join(" / ");
            if !self.validated {
                row(s, &[&v.key, &predicted]);
                continue;
            }
            let simulated = v
                .success
                .iter()
                .map(|r| format!("{:.1} %", r.pct()))
                .collect::<Vec<_>>()
                .join(" / ");
            let gap = v
                .predicted
                .iter()
                .zip(&v.success)
                .map(|(p, r)| format!("{:+.1}", p - r.pct()))
                .collect::<Vec<_>>()
                .join(" / ");
            let auc = v
                .predicted_auc
                .iter()
                .map(|a| a.map_or("–".to_string(), |a| format!("{a:.2}")))
                .collect::<Vec<_>>()
                .join(" / ");
            row(s, &[&v.key, &predicted, &simulated, &gap, &auc]);
        }
    }

    fn estimate_table(&self, s: &mut String) {
        if self
            .variants
            .iter()
            .all(|v| v.estimate_precision.is_empty())
        {
            return;
        }
        heading(s, "Energy gate against the simulator");
        paragraph(s, &self.prose_with_densities(text::ESTIMATE));
        row(s, &["method", "precision", "recall"]);
        rule(s, 2);
        let cell = |r: &Rate| {
            if r.total == 0 {
                "–".to_string()
            } else {
                format!("{:.0} % ({}/{})", r.pct(), r.count, r.total)
            }
        };
        for v in &self.variants {
            row(
                s,
                &[
                    &v.key,
                    &per_density(&v.estimate_precision, cell),
                    &per_density(&v.estimate_recall, cell),
                ],
            );
        }
    }

    fn per_object_tables(&self, s: &mut String) {
        heading(s, "Per object");
        for v in &self.variants {
            let _ = writeln!(s, "### {} ({})\n", v.label, v.key);
            row(
                s,
                &[
                    "object",
                    "grasps",
                    "energy gate",
                    "predicted",
                    &self.density_headers().join(" | "),
                ],
            );
            rule(s, 3 + self.densities.len());
            for o in &v.objects {
                if o.status != "ok" {
                    let _ = writeln!(s, "| {} | {} | | | |", o.object, o.status.replace('|', "/"));
                    continue;
                }
                let cells: Vec<String> = o.success.iter().map(Rate::cell).collect();
                let predicted = if o.predicted.is_empty() {
                    "–".to_string()
                } else {
                    o.predicted
                        .iter()
                        .map(|p| format!("{p:.0}"))
                        .collect::<Vec<_>>()
                        .join(" / ")
                        + " %"
                };
                let name = if o.seen_in_training {
                    format!("{} (seen in training)", o.object)
                } else {
                    o.object.clone()
                };
                row(
                    s,
                    &[
                        &name,
                        &o.grasps.to_string(),
                        &o.estimated.percent(),
                        &predicted,
                        &cells.join(" | "),
                    ],
                );
            }
            s.push('\n');
        }
    }
}
