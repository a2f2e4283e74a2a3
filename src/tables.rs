//! The tables of a run, built from its stored per-grasp results only (so `pipeline report`
//! rebuilds them byte for byte): success per variant × density (the BimanGrasp paper's
//! table), per object, per penetration-depth gate, failure patterns, the simulator's
//! grasp quality (convex force closure) against its outcome, and the energy next to the
//! simulator. Wall-clock figures are left out, so the same seed gives the same tables.
//!
//! `summary.json` is [`Summary`] serialised (schema version [`SCHEMA`]; 2 added `key`,
//! `seen`, `partial` and the views table; 3 added `quality` per variant and density and
//! `quality_settings`, both defaulted so schema-2 files still load); `summary.csv` is
//! the same numbers in long form, one row per figure (see [`Summary::to_csv`]).
use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::energy::{EnergyBreakdown, Variant};
use crate::estimate::{Estimate, EstimateThresholds};
use crate::experiment::{CellState, RunDir, RunSpec, Seen};
use crate::optimize::OptimizeResult;
use crate::validate::{FailurePattern, FcMissing, ObjectValidation, ValidationConfig};

/// Version of the `summary.json` layout.
pub const SCHEMA: u32 = 3;

/// A count out of a total.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub count: usize,
    pub total: usize,
}

impl Rate {
    /// Percent (0 when the total is 0).
    pub fn pct(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            100.0 * self.count as f64 / self.total as f64
        }
    }

    fn cell(&self) -> String {
        if self.total == 0 {
            "–".into()
        } else {
            format!("{:.1} % ({}/{})", self.pct(), self.count, self.total)
        }
    }

    fn short(&self) -> String {
        if self.total == 0 {
            "–".into()
        } else {
            format!("{:.1}", self.pct())
        }
    }
}

/// One object of one variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRow {
    pub object: String,
    /// `ok`, or `failed: <reason>`.
    pub status: String,
    pub grasps: usize,
    /// Simulated success per density (empty without validation).
    pub success: Vec<Rate>,
    /// Energy-estimated success.
    pub estimated: Rate,
}

/// Success among all grasps when a grasp must also have its hand–object penetration at
/// the grasp pose at most `threshold` metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateRow {
    pub threshold: f64,
    /// Per density.
    pub success: Vec<Rate>,
}

/// Mean and median of some grasps' metric values (None when there are none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub count: usize,
    pub mean: Option<f64>,
    pub median: Option<f64>,
}

impl Spread {
    /// Of `values`, sorted in place (the median needs them in order).
    fn of(values: &mut [f64]) -> Self {
        values.sort_by(f64::total_cmp);
        Spread { count: values.len(), mean: mean(values), median: median(values) }
    }

    fn cell(&self) -> String {
        match (self.mean, self.median) {
            (Some(m), Some(q)) => format!("{m:.3} / {q:.3} ({})", self.count),
            _ => "–".into(),
        }
    }
}

fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// The median of sorted `values`: the middle one, or the mean of the two middle ones.
fn median(sorted: &[f64]) -> Option<f64> {
    let n = sorted.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(sorted[n / 2]),
        _ => Some(0.5 * (sorted[n / 2 - 1] + sorted[n / 2])),
    }
}

/// Does the simulator's grasp quality predict its outcome? The convex force-closure metric
/// E_fc of every grasp at one density (from MuJoCo's contacts after the squeeze, see
/// `validate::ConvexFcOutcome`), split by the outcome and by the metric's median.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct QualityRow {
    /// Grasps with a value.
    pub measured: usize,
    /// Grasps whose outcome holds no record of the metric: validated before it existed,
    /// or with `convex_fc.enabled` off.
    pub not_recorded: usize,
    /// Grasps with a record but no value, by reason ([`FcMissing::NAMES`]).
    pub missing: BTreeMap<String, usize>,
    /// E_fc of the measured grasps that held at this density.
    pub held: Spread,
    /// E_fc of the measured grasps that failed.
    pub failed: Spread,
    /// The median E_fc of all measured grasps: the split of `lower` and `upper`.
    pub median: Option<f64>,
    /// Success among the measured grasps with E_fc at most the median. Grasps in force
    /// closure all score 0, so ties at the median all fall here.
    pub lower: Rate,
    /// Success among the measured grasps with E_fc above the median.
    pub upper: Rate,
}

impl QualityRow {
    /// From (E_fc, held) of the measured grasps, in a fixed order.
    fn of(values: &[(f64, bool)], not_recorded: usize, missing: BTreeMap<String, usize>) -> Self {
        let pick = |held: bool| -> Vec<f64> { values.iter().filter(|v| v.1 == held).map(|v| v.0).collect() };
        let mut all: Vec<f64> = values.iter().map(|v| v.0).collect();
        all.sort_by(f64::total_cmp);
        let median = median(&all);
        let (mut lower, mut upper) = (Rate::default(), Rate::default());
        if let Some(m) = median {
            for &(v, held) in values {
                let r = if v <= m { &mut lower } else { &mut upper };
                r.total += 1;
                r.count += held as usize;
            }
        }
        QualityRow {
            measured: values.len(),
            not_recorded,
            missing,
            held: Spread::of(&mut pick(true)),
            failed: Spread::of(&mut pick(false)),
            median,
            lower,
            upper,
        }
    }
}

/// Everything about one variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantSummary {
    pub variant: String,
    /// `variant` under the condition: `baseline`, or `baseline-3views` when planned on 3
    /// observed views (the run folder's name).
    pub key: String,
    /// What the planner saw: `full mesh`, `1 view`, `2 views`, ...
    pub seen: String,
    /// The row name of the paper's table.
    pub label: String,
    /// Grasps of the objects that finished.
    pub grasps: usize,
    /// Simulated success per density over all grasps (empty without validation).
    pub success: Vec<Rate>,
    /// Objects with at least one successful grasp, per density.
    pub object_success: Vec<Rate>,
    pub objects: Vec<ObjectRow>,
    pub gates: Vec<GateRow>,
    /// Success among all grasps when a grasp must also have the deeper of its self and
    /// inter-hand penetrations at the grasp pose at most `threshold` metres (absent from
    /// files written before the hand–hand gates).
    #[serde(default)]
    pub hand_gates: Vec<GateRow>,
    /// Pass rate of each hold test over the simulated and gated grasps alike (a gated grasp
    /// passes no test), per test name in the protocol's order, per density.
    #[serde(default)]
    pub per_test: Vec<(String, Vec<Rate>)>,
    /// Success among the grasps with E_pen < 0.001 (DexGraspNet's filter), per density.
    #[serde(default)]
    pub epen_filtered: Vec<Rate>,
    /// Failure pattern → count, per density.
    pub failures: Vec<BTreeMap<String, usize>>,
    /// Failed grasps that still passed some of the hold tests, per density.
    pub partial: Vec<Rate>,
    /// The convex force-closure metric against the outcome, per density (empty without
    /// validation; absent from schema-2 files).
    #[serde(default)]
    pub quality: Vec<QualityRow>,
    /// Mean of each energy term over the grasps (names of [`EnergyBreakdown::NAMES`]).
    pub mean_energy: BTreeMap<String, f64>,
    /// Energy-estimated success over the grasps.
    pub estimated: Rate,
}

/// The tables of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub schema: u32,
    pub program: String,
    /// The settings in one line (objects, batch, iterations, seed, protocol).
    pub settings: String,
    pub densities: Vec<f64>,
    pub validated: bool,
    /// How the grasp-quality metric was computed (F_min, μ, contact cap), one line.
    #[serde(default)]
    pub quality_settings: String,
    /// Whether the validation gated self and inter-hand penetration, one line.
    #[serde(default)]
    pub hand_gate_note: String,
    /// The protocol of these tables (absent from files written before several protocols).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<String>,
    /// The same run's tables under each further protocol (`pipeline run --protocol a,b`),
    /// in the order asked for; empty for a run of one protocol.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub protocols: Vec<Summary>,
    pub variants: Vec<VariantSummary>,
    /// Objects that failed, with the reason (`variant/object: reason`).
    pub failed: Vec<String>,
    /// Objects not finished yet (an interrupted run).
    pub pending: Vec<String>,
}

/// The paper's row names for the variants.
pub fn paper_label(v: Variant) -> &'static str {
    match v {
        Variant::Baseline => "Both Hands (optimisation, baseline energy)",
        Variant::Sep => "Both Hands + contact separation",
        Variant::Gravity => "Both Hands + gravity support + vertical stability",
        Variant::All => "Both Hands + all new terms",
        Variant::Left => "Left Hand Only",
        Variant::Right => "Right Hand Only",
        Variant::Uni2bim => "Uni2Bim",
        Variant::Convex => "Both Hands + convex force closure (SpringGrasp)",
        Variant::Spring => "Both Hands + spring equilibrium E_sp (SpringGrasp)",
        Variant::Uncer => "Both Hands + shape uncertainty E_uncer (SpringGrasp)",
    }
}

/// One object's stored results (grasps, validation if any) or why it failed.
pub type CellData = Result<(OptimizeResult, Option<ObjectValidation>), String>;

/// One variant's results under one condition, as read from disk: per object, the results
/// or the failure.
pub struct VariantData {
    pub variant: Variant,
    pub seen: Seen,
    pub objects: Vec<(String, CellData)>,
    /// Per further protocol of the run (`RunSpec::more_validations`), per object of
    /// `objects`: that protocol's validation, if on disk.
    pub more: Vec<Vec<Option<ObjectValidation>>>,
}

/// Reads every finished cell of a run. Unfinished cells are listed as pending.
pub fn read_run(dir: &RunDir) -> anyhow::Result<(RunSpec, Vec<VariantData>, Vec<String>)> {
    let spec = dir.read_spec()?;
    let mut data = Vec::new();
    let mut pending = Vec::new();
    for seen in spec.conditions() {
        for &variant in &spec.variants {
            let key = seen.key(variant);
            let mut objects = Vec::new();
            for o in &spec.objects {
                match dir.state_of(&spec, &key, &o.name) {
                    CellState::Pending => pending.push(format!("{key}/{}", o.name)),
                    CellState::Optimized if spec.validate => pending.push(format!("{key}/{}", o.name)),
                    CellState::Failed(msg) => objects.push((o.name.clone(), Err(msg))),
                    CellState::Optimized | CellState::Validated => objects.push((o.name.clone(), Ok(dir.read_cell(&key, &o.name)?))),
                }
            }
            let mut more = Vec::with_capacity(spec.more_validations.len());
            for (k, config) in spec.more_validations.iter().enumerate() {
                let mut per_object = Vec::with_capacity(objects.len());
                for (name, cell) in &objects {
                    per_object.push(if cell.is_ok() { dir.read_validation(&key, name, k + 1, config)? } else { None });
                }
                more.push(per_object);
            }
            data.push(VariantData { variant, seen, objects, more });
        }
    }
    Ok((spec, data, pending))
}

/// Builds the tables: the run's first protocol, and each further one in `protocols`.
pub fn summarise(spec: &RunSpec, data: &[VariantData], pending: Vec<String>) -> Summary {
    let mut summary = summarise_one(spec, data, pending.clone());
    for (k, config) in spec.more_validations.iter().enumerate() {
        let other = RunSpec { validation: config.clone(), more_validations: Vec::new(), ..spec.clone() };
        let other_data: Vec<VariantData> = data
            .iter()
            .map(|vd| VariantData {
                variant: vd.variant,
                seen: vd.seen,
                objects: vd
                    .objects
                    .iter()
                    .zip(&vd.more[k])
                    .map(|((name, cell), v)| (name.clone(), cell.as_ref().map(|(opt, _)| (opt.clone(), v.clone())).map_err(|e| e.clone())))
                    .collect(),
                more: Vec::new(),
            })
            .collect();
        summary.protocols.push(summarise_one(&other, &other_data, pending.clone()));
    }
    summary
}

/// The tables of one protocol.
fn summarise_one(spec: &RunSpec, data: &[VariantData], pending: Vec<String>) -> Summary {
    let nd = spec.densities.len();
    let thresholds = &spec.validation.penetration.thresholds;
    let hand_thresholds = &spec.validation.penetration.hand_thresholds;
    let est_t = EstimateThresholds::default();
    let mut failed = Vec::new();
    let mut variants = Vec::new();
    // The friction coefficients the metric's values were computed with.
    let mut fc_mu: Vec<f64> = Vec::new();
    for vd in data {
        let label = match vd.seen {
            Seen::Full => paper_label(vd.variant).to_string(),
            seen => format!("{}, planned on {}", paper_label(vd.variant), seen.label()),
        };
        let mut s = VariantSummary {
            variant: vd.variant.to_string(),
            key: vd.seen.key(vd.variant),
            seen: vd.seen.label(),
            label,
            grasps: 0,
            success: vec![Rate::default(); if spec.validate { nd } else { 0 }],
            object_success: vec![Rate::default(); if spec.validate { nd } else { 0 }],
            objects: Vec::new(),
            gates: thresholds.iter().map(|&t| GateRow { threshold: t, success: vec![Rate::default(); if spec.validate { nd } else { 0 }] }).collect(),
            hand_gates: hand_thresholds.iter().map(|&t| GateRow { threshold: t, success: vec![Rate::default(); if spec.validate { nd } else { 0 }] }).collect(),
            per_test: Vec::new(),
            epen_filtered: vec![Rate::default(); if spec.validate { nd } else { 0 }],
            failures: vec![BTreeMap::new(); if spec.validate { nd } else { 0 }],
            partial: vec![Rate::default(); if spec.validate { nd } else { 0 }],
            quality: Vec::new(),
            mean_energy: BTreeMap::new(),
            estimated: Rate::default(),
        };
        let mut energy_sum = [0.0; EnergyBreakdown::NAMES.len()];
        // Per density: (E_fc, held) of the measured grasps, the unrecorded count, and the
        // missing values by reason; in object then grasp order, so the sums are reproducible.
        let mut fc_values: Vec<Vec<(f64, bool)>> = vec![Vec::new(); nd];
        let mut fc_unrecorded = vec![0usize; nd];
        let mut fc_missing: Vec<BTreeMap<String, usize>> = vec![BTreeMap::new(); nd];
        for (name, cell) in &vd.objects {
            let (opt, val) = match cell {
                Ok(c) => c,
                Err(msg) => {
                    failed.push(format!("{}/{name}: {msg}", vd.seen.key(vd.variant)));
                    s.objects.push(ObjectRow { object: name.clone(), status: format!("failed: {msg}"), grasps: 0, success: Vec::new(), estimated: Rate::default() });
                    continue;
                }
            };
            let est = Estimate::of(opt.grasps.iter().map(|g| &g.energy), &est_t);
            let estimated = Rate { count: est.success, total: est.grasps };
            s.estimated.count += estimated.count;
            s.estimated.total += estimated.total;
            s.grasps += opt.grasps.len();
            for g in &opt.grasps {
                for (acc, v) in energy_sum.iter_mut().zip(g.energy.values()) {
                    *acc += v;
                }
            }
            let mut success = Vec::new();
            if let Some(v) = val {
                for k in 0..nd.min(v.densities.len()) {
                    let ok = v.grasps.iter().filter(|g| g.densities[k].success).count();
                    let r = Rate { count: ok, total: v.grasps.len() };
                    success.push(r);
                    s.success[k].count += ok;
                    s.success[k].total += r.total;
                    s.object_success[k].total += 1;
                    s.object_success[k].count += (ok > 0) as usize;
                    for (gate, &t) in s.gates.iter_mut().zip(thresholds) {
                        gate.success[k].total += v.grasps.len();
                        gate.success[k].count +=
                            v.grasps.iter().filter(|g| g.densities[k].success && g.penetration.hand_object <= t).count();
                    }
                    for (gate, &t) in s.hand_gates.iter_mut().zip(hand_thresholds) {
                        gate.success[k].total += v.grasps.len();
                        gate.success[k].count += v
                            .grasps
                            .iter()
                            .filter(|g| g.densities[k].success && g.penetration.self_collision.max(g.penetration.inter_hand) <= t)
                            .count();
                    }
                    for (i, name) in v.tests.iter().enumerate() {
                        if s.per_test.len() <= i {
                            s.per_test.push((name.clone(), vec![Rate::default(); nd]));
                        }
                        let r = &mut s.per_test[i].1[k];
                        r.total += v.grasps.len();
                        r.count += v.grasps.iter().filter(|g| g.densities[k].tests.iter().any(|t| t.test == *name && t.passed)).count();
                    }
                    for g in &v.grasps {
                        if let Some(rec) = opt.grasps.iter().find(|r| r.index == g.index) {
                            if rec.energy.pen < 0.001 {
                                s.epen_filtered[k].total += 1;
                                s.epen_filtered[k].count += g.densities[k].success as usize;
                            }
                        }
                    }
                    for g in &v.grasps {
                        let d = &g.densities[k];
                        if let Some(f) = &d.failure {
                            *s.failures[k].entry(f.name().to_string()).or_default() += 1;
                        }
                        s.partial[k].total += 1;
                        s.partial[k].count += (!d.success && d.tests.iter().any(|t| t.passed)) as usize;
                        match &d.convex_fc {
                            None => fc_unrecorded[k] += 1,
                            Some(fc) => match (fc.value, &fc.missing) {
                                (Some(v), _) => {
                                    fc_values[k].push((v, d.success));
                                    fc_mu.push(fc.mu);
                                }
                                (None, Some(m)) => *fc_missing[k].entry(m.name().to_string()).or_default() += 1,
                                (None, None) => fc_unrecorded[k] += 1,
                            },
                        }
                    }
                }
            }
            s.objects.push(ObjectRow { object: name.clone(), status: "ok".into(), grasps: opt.grasps.len(), success, estimated });
        }
        if spec.validate {
            s.quality = (0..nd).map(|k| QualityRow::of(&fc_values[k], fc_unrecorded[k], std::mem::take(&mut fc_missing[k]))).collect();
        }
        for (name, sum) in EnergyBreakdown::NAMES.iter().zip(energy_sum) {
            s.mean_energy.insert(name.to_string(), if s.grasps > 0 { sum / s.grasps as f64 } else { 0.0 });
        }
        variants.push(s);
    }
    let o = &spec.optimize;
    let settings = format!(
        "objects {} ({}), {} grasps × {} iterations per object and variant, seed {}{}",
        spec.objects_arg,
        spec.objects.len(),
        o.batch,
        o.iters,
        o.seed,
        if spec.validate {
            format!(
                ", validated with protocol {} (dt {} s, friction {}, {} s holds) at ρ = {} kg/m³",
                spec.validation.protocol,
                spec.validation.physics.timestep,
                spec.validation.physics.friction[0],
                spec.validation.stages.hold_seconds,
                spec.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")
            )
        } else {
            ", not validated".into()
        }
    );
    let recorded = quality_recorded(&variants);
    let quality_settings = match (spec.validate, recorded) {
        (false, _) => String::new(),
        (true, false) => "not recorded".into(),
        (true, true) => {
            fc_mu.sort_by(f64::total_cmp);
            fc_mu.dedup();
            quality_settings(&spec.validation, &fc_mu)
        }
    };
    let pen = &spec.validation.penetration;
    let mm = |t: Option<f64>| t.map_or("none".to_string(), |t| format!("{} mm", t * 1000.0));
    let hand_gate_note = match (pen.inter_hand_gate, pen.self_gate) {
        (None, None) => "This run's validation had no hand–hand gate: such grasps were simulated and could count as held.".to_string(),
        (i, s) => format!("This run's validation rejected grasps deeper than {} inter-hand or {} self-penetration without simulating them.", mm(i), mm(s)),
    };
    Summary {
        schema: SCHEMA,
        program: spec.program.clone(),
        settings,
        densities: spec.densities.clone(),
        validated: spec.validate,
        quality_settings,
        hand_gate_note,
        protocol: spec.validate.then(|| spec.validation.protocol.to_string()),
        protocols: Vec::new(),
        variants,
        failed,
        pending,
    }
}

/// Whether any grasp of `variants` has a record of the grasp-quality metric (a value or a
/// reason for none).
fn quality_recorded(variants: &[VariantSummary]) -> bool {
    variants.iter().flat_map(|v| &v.quality).any(|q| q.measured > 0 || !q.missing.is_empty())
}

/// The metric's settings in words, for the tables: F_min and the contact cap from the
/// run's config, μ as the outcomes recorded it (`mus`, sorted, distinct).
fn quality_settings(v: &ValidationConfig, mus: &[f64]) -> String {
    let c = &v.convex_fc;
    let list = mus.iter().map(|m| m.to_string()).collect::<Vec<_>>().join(", ");
    let why = match c.mu {
        Some(_) => "set by convex_fc.mu in the validation config; the simulation keeps its own friction".to_string(),
        None if v.physics.friction_everywhere => format!("the sliding friction MuJoCo applies at the contacts: {} on every geom", v.physics.friction[0]),
        None => format!("the sliding friction MuJoCo applies at the contacts: the larger of the hand geoms' 1 and the object's {}", v.physics.friction[0]),
    };
    format!("F_min = {} N, μ = {list} ({why}), one contact per hand geom, at most {} contacts", c.f_min, c.max_contacts)
}

impl Summary {
    fn density_headers(&self) -> Vec<String> {
        self.densities.iter().map(|d| format!("ρ = {d}")).collect()
    }

    /// The paper's table alone (for the terminal and the README).
    pub fn paper_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "| method | {} |", self.density_headers().join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(self.densities.len()));
        for v in &self.variants {
            let cells: Vec<String> = v.success.iter().map(Rate::cell).collect();
            let _ = writeln!(s, "| {} ({}) | {} |", v.label, v.key, cells.join(" | "));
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
        let _ = writeln!(s, "\n## Success by what the planner saw\n");
        let _ = writeln!(s, "Grasps planned on the full mesh or on a GPIS fitted to a partial point cloud from 1–3 views, all validated on the true mesh; cells `ρ = {}` in percent.\n", self.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" / "));
        for name in variants {
            let rows: Vec<&VariantSummary> = self.variants.iter().filter(|v| v.variant == name).collect();
            let _ = writeln!(s, "### {name}\n");
            let _ = writeln!(s, "| object | {} |", rows.iter().map(|r| r.seen.clone()).collect::<Vec<_>>().join(" | "));
            let _ = writeln!(s, "|---|{}", "---|".repeat(rows.len()));
            let objects: Vec<&str> = rows[0].objects.iter().map(|o| o.object.as_str()).collect();
            for o in objects {
                let cells: Vec<String> = rows
                    .iter()
                    .map(|r| match r.objects.iter().find(|x| x.object == o) {
                        Some(x) if x.status == "ok" => x.success.iter().map(Rate::short).collect::<Vec<_>>().join(" / "),
                        Some(_) => "failed".into(),
                        None => "–".into(),
                    })
                    .collect();
                let _ = writeln!(s, "| {o} | {} |", cells.join(" | "));
            }
            let all: Vec<String> = rows.iter().map(|r| r.success.iter().map(Rate::short).collect::<Vec<_>>().join(" / ")).collect();
            let _ = writeln!(s, "| **all objects** | {} |", all.join(" | "));
            let partial: Vec<String> = rows.iter().map(|r| r.partial.iter().map(|p| p.count.to_string()).collect::<Vec<_>>().join(" / ")).collect();
            let _ = writeln!(s, "| partial successes (grasps) | {} |\n", partial.join(" | "));
        }
        s
    }

    /// Does the simulator's grasp quality predict its outcome: E_fc of held against failed
    /// grasps, and success below and above the median E_fc, per variant × density.
    pub fn quality_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "\n## Grasp quality: convex force closure in the simulator\n");
        let _ = writeln!(
            s,
            "SpringGrasp's convex force-closure metric E_fc = min ‖Σ f‖ + ‖Σ p × f‖ over contact forces in the friction cones that each push at least F_min, from MuJoCo's hand–object contacts after the squeeze (the state the hold tests start from), independent of the optimiser's energy. 0: the contacts can balance their own pushes; larger is further from force closure. Cells: mean / median E_fc (grasps); success of the grasps at or below the median E_fc of that row against those above it; grasps without a value (gated by penetration / diverged / fewer than 2 contacts / solver failed).\n"
        );
        if !quality_recorded(&self.variants) {
            let _ = writeln!(s, "**Not recorded**: this run's grasps were validated before the metric existed (or with it off); validate them again (`pipeline validate`, or a new `pipeline run`) to get it.");
            return s;
        }
        let _ = writeln!(s, "Settings: {}.\n", self.quality_settings);
        let _ = writeln!(s, "| method | ρ | E_fc held | E_fc failed | median E_fc | success, E_fc ≤ median | success, E_fc > median | no value | not recorded |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for v in &self.variants {
            for (q, d) in v.quality.iter().zip(&self.densities) {
                let median = q.median.map(|m| format!("{m:.3}")).unwrap_or_else(|| "–".into());
                let missing: Vec<String> = FcMissing::NAMES.iter().map(|n| q.missing.get(*n).copied().unwrap_or(0).to_string()).collect();
                let _ = writeln!(
                    s,
                    "| {} | {d} | {} | {} | {median} | {} | {} | {} | {} |",
                    v.key,
                    q.held.cell(),
                    q.failed.cell(),
                    q.lower.cell(),
                    q.upper.cell(),
                    missing.join(" / "),
                    q.not_recorded
                );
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
        let _ = writeln!(s, "\n## Protocols side by side\n");
        let _ = writeln!(
            s,
            "The same grasps validated under each protocol; percent of all grasps held, cells `ρ = {}`. Each protocol's full tables follow at the end (`# Protocol …`).\n",
            self.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" / ")
        );
        let _ = writeln!(s, "| method | {} |", all.iter().map(|x| format!("`{}`", name(x))).collect::<Vec<_>>().join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(all.len()));
        for (i, v) in self.variants.iter().enumerate() {
            let cells: Vec<String> = all
                .iter()
                .map(|x| x.variants.get(i).map(|w| w.success.iter().map(Rate::short).collect::<Vec<_>>().join(" / ")).unwrap_or_else(|| "–".into()))
                .collect();
            let _ = writeln!(s, "| {} | {} |", v.key, cells.join(" | "));
        }
        s
    }

    /// `summary.md`.
    pub fn to_markdown(&self) -> String {
        let mut s = self.to_markdown_one();
        for p in &self.protocols {
            let _ = writeln!(s, "\n# Protocol `{}`\n", p.protocol.as_deref().unwrap_or("?"));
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
        let _ = writeln!(s, "{}; {}.\n", self.program, self.settings);
        if !self.failed.is_empty() {
            let _ = writeln!(s, "**Failed objects** (left out of the tables below):\n");
            for f in &self.failed {
                let _ = writeln!(s, "- {f}");
            }
            s.push('\n');
        }
        if !self.pending.is_empty() {
            let _ = writeln!(s, "**Not finished** (resume with `pipeline run --resume`): {}\n", self.pending.join(", "));
        }
        if self.validated {
            let _ = writeln!(s, "## Simulated success rate per object density ρ (kg/m³)\n");
            let _ = writeln!(s, "A grasp succeeds at ρ when, in every hold test, the object stays within the displacement and rotation limits and still touches a hand. Percent of all grasps (successes/grasps).\n");
            s.push_str(&self.paper_table());
            s.push_str(&self.protocols_table());
            let _ = writeln!(s, "\n## Object success rate (objects with at least one successful grasp)\n");
            let _ = writeln!(s, "| method | {} |", self.density_headers().join(" | "));
            let _ = writeln!(s, "|---|{}", "---|".repeat(self.densities.len()));
            for v in &self.variants {
                let cells: Vec<String> = v.object_success.iter().map(Rate::cell).collect();
                let _ = writeln!(s, "| {} | {} |", v.key, cells.join(" | "));
            }
            let _ = writeln!(s, "\n## Success with a penetration-depth gate\n");
            let _ = writeln!(s, "Success counted only for grasps whose deepest hand–object penetration at the grasp pose is at most the threshold; percent of all grasps, cells `ρ = {}`.\n", self.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" / "));
            if let Some(first) = self.variants.first() {
                let heads: Vec<String> = first.gates.iter().map(|g| format!("≤ {} mm", g.threshold * 1000.0)).collect();
                let _ = writeln!(s, "| method | {} |", heads.join(" | "));
                let _ = writeln!(s, "|---|{}", "---|".repeat(heads.len()));
                for v in &self.variants {
                    let cells: Vec<String> = v.gates.iter().map(|g| g.success.iter().map(Rate::short).collect::<Vec<_>>().join(" / ")).collect();
                    let _ = writeln!(s, "| {} | {} |", v.key, cells.join(" | "));
                }
            }
            let _ = writeln!(s, "\n## Success with a hand–hand penetration gate\n");
            let _ = writeln!(s, "Success counted only for grasps whose deeper self or inter-hand penetration at the grasp pose (before any step) is at most the threshold; percent of all grasps, cells `ρ = {}`. {}\n", self.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" / "), self.hand_gate_note);
            if let Some(first) = self.variants.first() {
                let heads: Vec<String> = first.hand_gates.iter().map(|g| format!("≤ {} mm", g.threshold * 1000.0)).collect();
                let _ = writeln!(s, "| method | {} |", heads.join(" | "));
                let _ = writeln!(s, "|---|{}", "---|".repeat(heads.len()));
                for v in &self.variants {
                    let cells: Vec<String> = v.hand_gates.iter().map(|g| g.success.iter().map(Rate::short).collect::<Vec<_>>().join(" / ")).collect();
                    let _ = writeln!(s, "| {} | {} |", v.key, cells.join(" | "));
                }
            }
            let _ = writeln!(s, "\n## Pass rate per hold test, and DexGraspNet's E_pen filter\n");
            let _ = writeln!(s, "Percent of all grasps that passed each hold test (gated grasps pass none); the last column is the success rate among the grasps with E_pen < 0.001 (the optimiser's penetration energy, DexGraspNet's filter), with their count; cells `ρ = {}`.\n", self.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" / "));
            if let Some(first) = self.variants.iter().find(|v| !v.per_test.is_empty()) {
                let heads: Vec<String> = first.per_test.iter().map(|t| format!("`{}`", t.0)).collect();
                let _ = writeln!(s, "| method | {} | success, E_pen < 0.001 |", heads.join(" | "));
                let _ = writeln!(s, "|---|{}---|", "---|".repeat(heads.len()));
                for v in &self.variants {
                    let cells: Vec<String> = v.per_test.iter().map(|t| t.1.iter().map(Rate::short).collect::<Vec<_>>().join(" / ")).collect();
                    let filt: Vec<String> = v.epen_filtered.iter().map(|r| if r.total == 0 { "–".into() } else { format!("{:.1} ({}/{})", r.pct(), r.count, r.total) }).collect();
                    let _ = writeln!(s, "| {} | {} | {} |", v.key, cells.join(" | "), filt.join(" / "));
                }
            }
            let _ = writeln!(s, "\n## Failure patterns\n");
            let _ = writeln!(s, "Failed grasps by the first pattern that applies (A hand–object penetration gate, C inter-hand, B self (gated, or deeper than the pattern depth), D no contact, slipped, unstable); cells `ρ = {}`.\n", self.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" / "));
            let _ = writeln!(s, "| method | {} | partial (failed, some tests held) |", FailurePattern::NAMES.join(" | "));
            let _ = writeln!(s, "|---|{}---|", "---|".repeat(FailurePattern::NAMES.len()));
            for v in &self.variants {
                let cells: Vec<String> = FailurePattern::NAMES
                    .iter()
                    .map(|p| v.failures.iter().map(|f| f.get(*p).copied().unwrap_or(0).to_string()).collect::<Vec<_>>().join(" / "))
                    .collect();
                let partial: Vec<String> = v.partial.iter().map(|r| r.count.to_string()).collect();
                let _ = writeln!(s, "| {} | {} | {} |", v.key, cells.join(" | "), partial.join(" / "));
            }
            s.push_str(&self.views_table());
            s.push_str(&self.quality_table());
        }
        let _ = writeln!(s, "\n## Energy and the simulator\n");
        let _ = writeln!(s, "Mean energy terms of the optimised grasps (unweighted), the energy-estimated success (E_dis < 0.01, E_pen < 0.001, E_fc < 0.5) and the simulated success.\n");
        // SpringGrasp's terms only where some variant used them (0 otherwise).
        let used = |t: &str| self.variants.iter().any(|v| v.mean_energy.get(t).is_some_and(|m| *m != 0.0));
        let terms: Vec<&str> =
            ["dis", "fc", "pen", "spen", "bimpen", "sep", "uncer", "spring", "total"].into_iter().filter(|t| !matches!(*t, "uncer" | "spring") || used(t)).collect();
        let _ = writeln!(
            s,
            "| method | {} | estimated | {} |",
            terms.iter().map(|t| format!("E_{t}")).collect::<Vec<_>>().join(" | "),
            self.density_headers().iter().map(|h| format!("simulated {h}")).collect::<Vec<_>>().join(" | ")
        );
        let _ = writeln!(s, "|---|{}", "---|".repeat(terms.len() + 1 + self.densities.len()));
        for v in &self.variants {
            let e: Vec<String> = terms.iter().map(|t| format!("{:.4}", v.mean_energy.get(*t).copied().unwrap_or(0.0))).collect();
            let sim: Vec<String> = v.success.iter().map(|r| format!("{:.1} %", r.pct())).collect();
            let _ = writeln!(s, "| {} | {} | {:.1} % | {} |", v.key, e.join(" | "), v.estimated.pct(), sim.join(" | "));
        }
        let _ = writeln!(s, "\n## Per object\n");
        for v in &self.variants {
            let _ = writeln!(s, "### {} ({})\n", v.label, v.key);
            let _ = writeln!(s, "| object | grasps | estimated | {} |", self.density_headers().join(" | "));
            let _ = writeln!(s, "|---|---|---|{}", "---|".repeat(self.densities.len()));
            for o in &v.objects {
                if o.status != "ok" {
                    let _ = writeln!(s, "| {} | {} | | |", o.object, o.status.replace('|', "/"));
                    continue;
                }
                let cells: Vec<String> = o.success.iter().map(Rate::cell).collect();
                let _ = writeln!(s, "| {} | {} | {:.1} % | {} |", o.object, o.grasps, o.estimated.pct(), cells.join(" | "));
            }
            s.push('\n');
        }
        s
    }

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
    /// (metric = term, value = mean), `estimated`.
    ///
    /// The further protocols of a run follow, their sections prefixed `<protocol>:`.
    pub fn to_csv(&self) -> String {
        let mut s = self.to_csv_one("");
        for p in &self.protocols {
            let prefix = format!("{}:", p.protocol.as_deref().unwrap_or("?"));
            s.push_str(p.to_csv_one(&prefix).split_once('\n').map(|x| x.1).unwrap_or(""));
        }
        s
    }

    fn to_csv_one(&self, prefix: &str) -> String {
        let mut s = String::from("section,variant,object,density,threshold,metric,count,total,value\n");
        let mut row = |sec: &str, v: &str, o: &str, d: Option<f64>, t: Option<f64>, m: &str, r: Option<Rate>, value: f64| {
            let d = d.map(|x| x.to_string()).unwrap_or_default();
            let t = t.map(|x| x.to_string()).unwrap_or_default();
            let (c, n) = r.map(|r| (r.count.to_string(), r.total.to_string())).unwrap_or_default();
            let _ = writeln!(s, "{prefix}{sec},{v},{o},{d},{t},{m},{c},{n},{value:.6}");
        };
        for v in &self.variants {
            for (k, r) in v.partial.iter().enumerate() {
                row("partial", &v.key, "*", Some(self.densities[k]), None, "partial_count", Some(*r), r.count as f64);
            }
            for (k, r) in v.success.iter().enumerate() {
                row("success", &v.key, "*", Some(self.densities[k]), None, "success_pct", Some(*r), r.pct());
            }
            for (k, r) in v.object_success.iter().enumerate() {
                row("object_success", &v.key, "*", Some(self.densities[k]), None, "objects_pct", Some(*r), r.pct());
            }
            for o in &v.objects {
                for (k, r) in o.success.iter().enumerate() {
                    row("success", &v.key, &o.object, Some(self.densities[k]), None, "success_pct", Some(*r), r.pct());
                }
                row("estimated", &v.key, &o.object, None, None, "estimated_pct", Some(o.estimated), o.estimated.pct());
            }
            for g in &v.gates {
                for (k, r) in g.success.iter().enumerate() {
                    row("gate", &v.key, "*", Some(self.densities[k]), Some(g.threshold), "success_pct", Some(*r), r.pct());
                }
            }
            for g in &v.hand_gates {
                for (k, r) in g.success.iter().enumerate() {
                    row("hand_gate", &v.key, "*", Some(self.densities[k]), Some(g.threshold), "success_pct", Some(*r), r.pct());
                }
            }
            for (name, rates) in &v.per_test {
                for (k, r) in rates.iter().enumerate() {
                    row("test", &v.key, "*", Some(self.densities[k]), None, &format!("pass_pct_{name}"), Some(*r), r.pct());
                }
            }
            for (k, r) in v.epen_filtered.iter().enumerate() {
                row("epen_filtered", &v.key, "*", Some(self.densities[k]), Some(0.001), "success_pct", Some(*r), r.pct());
            }
            for (k, f) in v.failures.iter().enumerate() {
                for p in FailurePattern::NAMES {
                    let n = f.get(p).copied().unwrap_or(0);
                    row("failure", &v.key, "*", Some(self.densities[k]), None, p, None, n as f64);
                }
            }
            for (k, q) in v.quality.iter().enumerate() {
                let d = Some(self.densities[k]);
                row("quality", &v.key, "*", d, None, "measured", None, q.measured as f64);
                row("quality", &v.key, "*", d, None, "not_recorded", None, q.not_recorded as f64);
                for name in FcMissing::NAMES {
                    row("quality", &v.key, "*", d, None, &format!("missing_{name}"), None, q.missing.get(name).copied().unwrap_or(0) as f64);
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
                row("quality", &v.key, "*", d, None, "lower_success_pct", Some(q.lower), q.lower.pct());
                row("quality", &v.key, "*", d, None, "upper_success_pct", Some(q.upper), q.upper.pct());
            }
            for (t, m) in &v.mean_energy {
                row("energy", &v.key, "*", None, None, t, None, *m);
            }
            row("estimated", &v.key, "*", None, None, "estimated_pct", Some(v.estimated), v.estimated.pct());
        }
        s
    }
}
