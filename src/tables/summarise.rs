//! Counting: a run folder's stored results read back ([`read_run`]) and summarised into
//! the tables' figures ([`summarise`]), per variant, object, density, gate and test, in
//! object then grasp order so every sum is reproducible.
use std::collections::BTreeMap;

use super::compare::{compare, grasps_needed as needed};
use super::{
    paper_label, ClosureMuRow, GateRow, GraspsNeeded, ObjectRow, QualityRow, Rate, Spread, Summary,
    VariantSummary, SCHEMA,
};
use crate::energy::{EnergyBreakdown, Variant};
use crate::estimate::{features, Calibration, Estimate, EstimateThresholds, HoldModel};
use crate::run::record::OptimizeResult;
use crate::run::{CellState, PlannedOn, RunDir, RunSpec};
use crate::validate::{ObjectValidation, ValidationConfig};

impl Spread {
    /// Of `values`, sorted in place (the median needs them in order).
    pub(super) fn of(values: &mut [f64]) -> Self {
        values.sort_by(f64::total_cmp);
        Spread {
            count: values.len(),
            mean: mean(values),
            median: median(values),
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

impl QualityRow {
    /// From (E_fc, held) of the measured grasps, in a fixed order.
    pub(super) fn of(
        values: &[(f64, bool)],
        not_recorded: usize,
        missing: BTreeMap<String, usize>,
    ) -> Self {
        let pick = |held: bool| -> Vec<f64> {
            values.iter().filter(|v| v.1 == held).map(|v| v.0).collect()
        };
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
        let (held, failed) = (pick(true), pick(false));
        QualityRow {
            auc: roc_auc(&held, &failed),
            closure_mu: None,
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

/// The chance that a `held` score is lower than a `failed` one, ties half (None without
/// both).
fn roc_auc(held: &[f64], failed: &[f64]) -> Option<f64> {
    (!held.is_empty() && !failed.is_empty()).then(|| {
        let mut score = 0.0;
        for h in held {
            for f in failed {
                score += if h < f {
                    1.0
                } else if h == f {
                    0.5
                } else {
                    0.0
                };
            }
        }
        score / (held.len() * failed.len()) as f64
    })
}

/// The least-μ row from (least μ score, held) of the grasps with a record, in a fixed
/// order ([`crate::validate::ClosureMu::score`]: infinite without closure).
pub(super) fn closure_mu_row(values: &[(f64, bool)]) -> ClosureMuRow {
    {
        let finite = |held: bool| -> Vec<f64> {
            values
                .iter()
                .filter(|v| v.1 == held && v.0.is_finite())
                .map(|v| v.0)
                .collect()
        };
        let open = |held: bool| Rate {
            count: values
                .iter()
                .filter(|v| v.1 == held && !v.0.is_finite())
                .count(),
            total: values.iter().filter(|v| v.1 == held).count(),
        };
        let scores = |held: bool| -> Vec<f64> {
            values.iter().filter(|v| v.1 == held).map(|v| v.0).collect()
        };
        ClosureMuRow {
            recorded: values.len(),
            held: Spread::of(&mut finite(true)),
            failed: Spread::of(&mut finite(false)),
            held_open: open(true),
            failed_open: open(false),
            auc: roc_auc(&scores(true), &scores(false)),
        }
    }
}

/// One object's stored results (grasps, validation if any) or why it failed.
pub type CellData = Result<(OptimizeResult, Option<ObjectValidation>), String>;

/// One variant's results under one condition, as read from disk: per object, the results
/// or the failure.
pub struct VariantData {
    pub variant: Variant,
    pub seen: PlannedOn,
    pub objects: Vec<(String, CellData)>,
    /// Per further protocol of the run (`RunSpec::more_validations`), per object of
    /// `objects`: that protocol's validation, if on disk.
    pub more: Vec<Vec<Option<ObjectValidation>>>,
}

impl VariantData {
    /// This variant's data under the run's validation `k` (0 the first, in
    /// `RunSpec::validations` order) in the place of the first, without the others.
    pub fn under(&self, k: usize) -> VariantData {
        let objects = if k == 0 {
            self.objects.clone()
        } else {
            self.objects
                .iter()
                .zip(&self.more[k - 1])
                .map(|((name, cell), v)| {
                    (
                        name.clone(),
                        cell.as_ref()
                            .map(|(opt, _)| (opt.clone(), v.clone()))
                            .map_err(|e| e.clone()),
                    )
                })
                .collect()
        };
        VariantData {
            variant: self.variant,
            seen: self.seen,
            objects,
            more: Vec::new(),
        }
    }
}

/// Reads every finished cell of a run. Unfinished cells are listed as pending.
pub fn read_run(dir: &RunDir) -> anyhow::Result<(RunSpec, Vec<VariantData>, Vec<String>)> {
    let spec = dir.read_spec()?;
    let mut data = Vec::new();
    let mut pending = Vec::new();
    for folder in dir.folders(&spec) {
        let mut objects = Vec::new();
        let mut more = vec![Vec::with_capacity(folder.cells.len()); spec.more_validations.len()];
        for c in &folder.cells {
            let name = c.cell.object.clone();
            // `more` holds a validation (or none) per object in `objects`.
            match c.state() {
                CellState::Failed(msg) => {
                    objects.push((name, Err(msg)));
                    more.iter_mut().for_each(|per_object| per_object.push(None));
                }
                state if state.is_complete(spec.validate) => {
                    objects.push((name, Ok(c.read()?)));
                    for (k, per_object) in more.iter_mut().enumerate() {
                        per_object.push(c.validation(k + 1)?);
                    }
                }
                _ => pending.push(c.cell.name()),
            }
        }
        data.push(VariantData {
            variant: folder.variant,
            seen: folder.seen,
            objects,
            more,
        });
    }
    Ok((spec, data, pending))
}

/// Builds the tables: the run's first protocol, and each further one in `protocols`, with
/// the shipped calibration's predictions.
pub fn summarise(spec: &RunSpec, data: &[VariantData], pending: Vec<String>) -> Summary {
    summarise_with(spec, data, pending, Calibration::shipped())
}

/// [`summarise`] with the predictions of `cal`.
pub fn summarise_with(
    spec: &RunSpec,
    data: &[VariantData],
    pending: Vec<String>,
    cal: &Calibration,
) -> Summary {
    let mut summary = summarise_one(spec, data, pending.clone(), cal);
    for (k, config) in spec.more_validations.iter().enumerate() {
        let other = RunSpec {
            validation: config.clone(),
            more_validations: Vec::new(),
            ..spec.clone()
        };
        let other_data: Vec<VariantData> = data.iter().map(|vd| vd.under(k + 1)).collect();
        summary
            .protocols
            .push(summarise_one(&other, &other_data, pending.clone(), cal));
    }
    summary
}

/// The tables of one protocol.
fn summarise_one(
    spec: &RunSpec,
    data: &[VariantData],
    pending: Vec<String>,
    cal: &Calibration,
) -> Summary {
    let model = cal.model_for(&spec.validation);
    let masses = object_masses(data);
    let mut failed = Vec::new();
    let mut variants = Vec::new();
    // The friction coefficients the metric's values were computed with.
    let mut fc_mu: Vec<f64> = Vec::new();
    for vd in data {
        let mut s = empty_variant(spec, vd, model.is_some());
        let mut tally = Tally::new(spec.densities.len());
        let counting = Counting {
            spec,
            model,
            masses: &masses,
        };
        for (name, cell) in &vd.objects {
            match cell {
                Ok((opt, val)) => {
                    let cell = ObjectCell {
                        variant: vd.variant,
                        name,
                        opt,
                        val: val.as_ref(),
                    };
                    let row = tally.add_object(&counting, &mut s, &cell, &mut fc_mu);
                    s.objects.push(row);
                }
                Err(msg) => {
                    failed.push(format!("{}/{name}: {msg}", vd.seen.folder(vd.variant)));
                    s.objects.push(ObjectRow {
                        object: name.clone(),
                        status: format!("failed: {msg}"),
                        grasps: 0,
                        success: Vec::new(),
                        estimated: Rate::default(),
                        predicted: Vec::new(),
                        seen_in_training: false,
                    });
                }
            }
        }
        tally.finish(spec, &mut s, model.is_some());
        variants.push(s);
    }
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
    let grasps_needed = if spec.validate {
        compare_with_baseline(spec, data, &mut variants)
    } else {
        Vec::new()
    };
    Summary {
        schema: SCHEMA,
        program: spec.program.clone(),
        settings: settings_text(spec),
        densities: spec.densities.clone(),
        validated: spec.validate,
        pass_rule: pass_rule(&spec.validation.criteria),
        quality_settings,
        hand_gate_note: hand_gate_note(spec),
        protocol: spec.validate.then(|| spec.validation.protocol.to_string()),
        prediction: model.map(prediction_text).unwrap_or_default(),
        protocols: Vec::new(),
        variants,
        failed,
        pending,
        grasps_needed,
    }
}

/// A variant's summary before any object is counted: every rate at zero, one per density
/// when the run validates.
fn empty_variant(spec: &RunSpec, vd: &VariantData, predicts: bool) -> VariantSummary {
    let nd = spec.densities.len();
    let thresholds = &spec.validation.penetration.thresholds;
    let hand_thresholds = &spec.validation.penetration.hand_thresholds;
    let label = match vd.seen {
        PlannedOn::Full => paper_label(vd.variant).to_string(),
        seen => format!("{}, planned on {}", paper_label(vd.variant), seen.label()),
    };
    VariantSummary {
        variant: vd.variant.to_string(),
        key: vd.seen.folder(vd.variant),
        seen: vd.seen.label(),
        label,
        grasps: 0,
        success: vec![Rate::default(); if spec.validate { nd } else { 0 }],
        object_success: vec![Rate::default(); if spec.validate { nd } else { 0 }],
        objects: Vec::new(),
        gates: thresholds
            .iter()
            .map(|&t| GateRow {
                threshold: t,
                success: vec![Rate::default(); if spec.validate { nd } else { 0 }],
            })
            .collect(),
        hand_gates: hand_thresholds
            .iter()
            .map(|&t| GateRow {
                threshold: t,
                success: vec![Rate::default(); if spec.validate { nd } else { 0 }],
            })
            .collect(),
        per_test: Vec::new(),
        epen_filtered: vec![Rate::default(); if spec.validate { nd } else { 0 }],
        estimate_precision: vec![Rate::default(); if spec.validate { nd } else { 0 }],
        estimate_recall: vec![Rate::default(); if spec.validate { nd } else { 0 }],
        failures: vec![BTreeMap::new(); if spec.validate { nd } else { 0 }],
        partial: vec![Rate::default(); if spec.validate { nd } else { 0 }],
        quality: Vec::new(),
        mean_energy: BTreeMap::new(),
        estimated: Rate::default(),
        predicted: vec![0.0; if predicts { nd } else { 0 }],
        predicted_auc: Vec::new(),
        versus_baseline: Vec::new(),
    }
}

/// What every object of a protocol's tables is counted against: the run, the hold model
/// (if one matches) and the objects' simulated masses.
struct Counting<'a> {
    spec: &'a RunSpec,
    model: Option<&'a HoldModel>,
    masses: &'a BTreeMap<&'a str, Vec<(f64, f64)>>,
}

/// One object's stored results under one variant.
struct ObjectCell<'a> {
    variant: Variant,
    name: &'a str,
    opt: &'a OptimizeResult,
    val: Option<&'a ObjectValidation>,
}

/// What is summed over a variant's objects before it becomes rates, per density: the
/// predicted chances with the outcomes, the convex force-closure values and the least
/// friction closing the grasps; and the energy terms.
struct Tally {
    nd: usize,
    /// Per density: (predicted chance, held) of the validated grasps, in object then grasp
    /// order.
    predictions: Vec<Vec<(f64, bool)>>,
    /// Grasps predicted per density (those of objects with a recorded mass).
    predicted_grasps: Vec<usize>,
    energy_sum: [f64; EnergyBreakdown::NAMES.len()],
    /// Per density: (E_fc, held) of the measured grasps, the unrecorded count, and the
    /// missing values by reason; in object then grasp order, so the sums are reproducible.
    fc_values: Vec<Vec<(f64, bool)>>,
    fc_unrecorded: Vec<usize>,
    fc_missing: Vec<BTreeMap<String, usize>>,
    /// (least μ reaching closure, held) of the grasps that recorded it, per density.
    closure: Vec<Vec<(f64, bool)>>,
}

impl Tally {
    fn new(nd: usize) -> Self {
        Tally {
            nd,
            predictions: vec![Vec::new(); nd],
            predicted_grasps: vec![0usize; nd],
            energy_sum: [0.0; EnergyBreakdown::NAMES.len()],
            fc_values: vec![Vec::new(); nd],
            fc_unrecorded: vec![0usize; nd],
            fc_missing: vec![BTreeMap::new(); nd],
            closure: vec![Vec::new(); nd],
        }
    }

    /// Counts one object's grasps (and validation, if any) into `s` and the tally; returns
    /// its row of the per-object table.
    fn add_object(
        &mut self,
        c: &Counting,
        s: &mut VariantSummary,
        cell: &ObjectCell,
        fc_mu: &mut Vec<f64>,
    ) -> ObjectRow {
        let ObjectCell { name, opt, val, .. } = *cell;
        let est_t = EstimateThresholds::default();
        let est = Estimate::of(opt.grasps.iter().map(|g| &g.energy), &est_t);
        let estimated = Rate {
            count: est.success,
            total: est.grasps,
        };
        s.estimated.count += estimated.count;
        s.estimated.total += estimated.total;
        s.grasps += opt.grasps.len();
        for g in &opt.grasps {
            for (acc, v) in self.energy_sum.iter_mut().zip(g.energy.values()) {
                *acc += v;
            }
        }
        let predicted = self.predict(c, s, cell);
        let mut success = Vec::new();
        if let Some(v) = val {
            for k in 0..self.nd.min(v.densities.len()) {
                success.push(self.count_density(c.spec, s, k, opt, v, fc_mu));
            }
        }
        let seen_in_training = opt.sampled.as_ref().is_some_and(|d| d.seen_in_training);
        ObjectRow {
            object: name.to_string(),
            status: "ok".into(),
            grasps: opt.grasps.len(),
            success,
            estimated,
            predicted,
            seen_in_training,
        }
    }

    /// The predicted chance of each grasp at each density, summed into expected counts;
    /// returns the object's predicted success per density, percent (none without a model
    /// or a recorded mass).
    fn predict(&mut self, c: &Counting, s: &mut VariantSummary, cell: &ObjectCell) -> Vec<f64> {
        let ObjectCell {
            variant,
            name,
            opt,
            val,
        } = *cell;
        let (spec, masses) = (c.spec, c.masses);
        let one_hand = matches!(variant, Variant::Left | Variant::Right);
        let mut predicted = Vec::new();
        if let Some(m) = c.model.filter(|_| {
            spec.densities
                .iter()
                .all(|&d| mass_at(masses, name, d).is_some())
        }) {
            // Each grasp's simulated outcome, looked up once for all densities.
            let outcomes: Vec<_> = opt
                .grasps
                .iter()
                .map(|g| val.and_then(|v| v.grasps.iter().find(|o| o.index == g.index)))
                .collect();
            for (k, &density) in spec.densities.iter().enumerate() {
                let mass = mass_at(masses, name, density).expect("checked");
                let mut expected = 0.0;
                self.predicted_grasps[k] += opt.grasps.len();
                for (g, out) in opt.grasps.iter().zip(&outcomes) {
                    let p = m.probability(&features(&g.energy, one_hand, density, mass));
                    expected += p;
                    if let Some(d) = out.and_then(|o| o.densities.get(k)) {
                        self.predictions[k].push((p, d.success));
                    }
                }
                s.predicted[k] += expected;
                predicted.push(if opt.grasps.is_empty() {
                    0.0
                } else {
                    100.0 * expected / opt.grasps.len() as f64
                });
            }
        }
        predicted
    }

    /// Counts one object's validation at density `k` into `s` (success, gates, per-test
    /// rates, DexGraspNet's filter, the energy gate's precision and recall, failure
    /// patterns) and the tally's quality values; returns the object's success there.
    fn count_density(
        &mut self,
        spec: &RunSpec,
        s: &mut VariantSummary,
        k: usize,
        opt: &OptimizeResult,
        v: &ObjectValidation,
        fc_mu: &mut Vec<f64>,
    ) -> Rate {
        let nd = self.nd;
        let thresholds = &spec.validation.penetration.thresholds;
        let hand_thresholds = &spec.validation.penetration.hand_thresholds;
        let est_t = EstimateThresholds::default();
        let ok = v.grasps.iter().filter(|g| g.densities[k].success).count();
        let r = Rate {
            count: ok,
            total: v.grasps.len(),
        };
        s.success[k].count += ok;
        s.success[k].total += r.total;
        s.object_success[k].total += 1;
        s.object_success[k].count += (ok > 0) as usize;
        for (gate, &t) in s.gates.iter_mut().zip(thresholds) {
            gate.success[k].total += v.grasps.len();
            gate.success[k].count += v
                .grasps
                .iter()
                .filter(|g| g.densities[k].success && g.penetration.hand_object <= t)
                .count();
        }
        for (gate, &t) in s.hand_gates.iter_mut().zip(hand_thresholds) {
            gate.success[k].total += v.grasps.len();
            gate.success[k].count += v
                .grasps
                .iter()
                .filter(|g| {
                    g.densities[k].success
                        && g.penetration.self_collision.max(g.penetration.inter_hand) <= t
                })
                .count();
        }
        for (i, name) in v.tests.iter().enumerate() {
            if s.per_test.len() <= i {
                s.per_test.push((name.clone(), vec![Rate::default(); nd]));
            }
            let r = &mut s.per_test[i].1[k];
            r.total += v.grasps.len();
            r.count += v
                .grasps
                .iter()
                .filter(|g| {
                    g.densities[k]
                        .tests
                        .iter()
                        .any(|t| t.test == *name && t.passed)
                })
                .count();
        }
        for g in &v.grasps {
            if let Some(rec) = opt.grasps.iter().find(|r| r.index == g.index) {
                let held = g.densities[k].success;
                if rec.energy.pen < 0.001 {
                    s.epen_filtered[k].total += 1;
                    s.epen_filtered[k].count += held as usize;
                }
                let passed = est_t.passes(&rec.energy);
                if passed {
                    s.estimate_precision[k].total += 1;
                    s.estimate_precision[k].count += held as usize;
                }
                if held {
                    s.estimate_recall[k].total += 1;
                    s.estimate_recall[k].count += passed as usize;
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
                None => self.fc_unrecorded[k] += 1,
                Some(fc) => match (fc.value, &fc.missing) {
                    (Some(v), _) if fc.closure_mu.is_some() => {
                        self.fc_values[k].push((v, d.success));
                        fc_mu.push(fc.mu);
                        self.closure[k].push((fc.closure_mu.expect("checked").score(), d.success));
                    }
                    (Some(v), _) => {
                        self.fc_values[k].push((v, d.success));
                        fc_mu.push(fc.mu);
                    }
                    (None, Some(m)) => {
                        *self.fc_missing[k].entry(m.name().to_string()).or_default() += 1
                    }
                    (None, None) => self.fc_unrecorded[k] += 1,
                },
            }
        }
        r
    }

    /// Turns the tally into `s`'s quality rows, predicted success (percent), its AUC and
    /// the mean energy terms.
    fn finish(mut self, spec: &RunSpec, s: &mut VariantSummary, predicts: bool) {
        let nd = self.nd;
        if spec.validate {
            s.quality = (0..nd)
                .map(|k| QualityRow {
                    closure_mu: (!self.closure[k].is_empty())
                        .then(|| closure_mu_row(&self.closure[k])),
                    ..QualityRow::of(
                        &self.fc_values[k],
                        self.fc_unrecorded[k],
                        std::mem::take(&mut self.fc_missing[k]),
                    )
                })
                .collect();
        }
        // Expected counts to percent of the grasps.
        if self.predicted_grasps.iter().all(|&n| n == 0) {
            s.predicted.clear();
        }
        for (p, n) in s.predicted.iter_mut().zip(&self.predicted_grasps) {
            *p = if *n > 0 { 100.0 * *p / *n as f64 } else { 0.0 };
        }
        if predicts && spec.validate {
            // Higher chance should mean held: scored as −p against a lower-is-held AUC.
            s.predicted_auc = self
                .predictions
                .iter()
                .map(|rows| {
                    let pick = |held: bool| -> Vec<f64> {
                        rows.iter().filter(|r| r.1 == held).map(|r| -r.0).collect()
                    };
                    roc_auc(&pick(true), &pick(false))
                })
                .collect();
        }
        for (name, sum) in EnergyBreakdown::NAMES.iter().zip(self.energy_sum) {
            s.mean_energy.insert(
                name.to_string(),
                if s.grasps > 0 {
                    sum / s.grasps as f64
                } else {
                    0.0
                },
            );
        }
    }
}

/// The run's settings line.
fn settings_text(spec: &RunSpec) -> String {
    let o = &spec.optimize;
    format!(
        "objects {} ({}), {} grasps × {} iterations per object and variant{}, seed {}{}",
        spec.objects_arg,
        spec.objects.len(),
        o.batch,
        o.iters,
        match &spec.diffusion {
            Some(d) if spec.variants.contains(&Variant::Diffusion) => format!(
                " (diffusion: sampled by {} (weights {}) in {} DDIM steps, then {} polish iterations)",
                d.model,
                d.weights_sha256.get(..12).unwrap_or("none"),
                d.steps,
                d.polish_iters
            ),
            _ => String::new(),
        },
        o.seed,
        if spec.validate {
            format!(
                ", validated with protocol {} (dt {} s, friction {}, {} s holds) at ρ = {} kg/m³{}",
                spec.validation.protocol,
                short_number(spec.validation.physics.timestep),
                spec.validation.physics.friction[0],
                spec.validation.stages.hold_seconds,
                spec.densities.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "),
                if spec.validation.criteria.stop_at_first_failure {
                    "; each grasp's hold tests stopped at its first failure (`--fail-fast`): a test after it was not run and counts as not passed, so the per-test pass rates are lower bounds"
                } else {
                    ""
                }
            )
        } else {
            ", not validated".into()
        }
    )
}

/// Each variant against the baseline planned on the same view (into `variants`), and the
/// grasps needed to resolve a difference at the full-mesh baseline's rates.
fn compare_with_baseline(
    spec: &RunSpec,
    data: &[VariantData],
    variants: &mut [VariantSummary],
) -> Vec<GraspsNeeded> {
    // Each variant against the baseline planned on the same view.
    for (vd, s) in data.iter().zip(variants.iter_mut()) {
        let base = data
            .iter()
            .position(|b| b.variant == Variant::Baseline && b.seen == vd.seen);
        if let Some(b) = base.filter(|_| vd.variant != Variant::Baseline) {
            s.versus_baseline = compare(
                vd,
                &data[b],
                &data[b].seen.folder(Variant::Baseline),
                &spec.densities,
            );
        }
    }
    if let Some(b) = data
        .iter()
        .position(|b| b.variant == Variant::Baseline && b.seen == PlannedOn::Full)
    {
        let objects = variants[b].object_success.first().map_or(0, |r| r.total);
        return needed(&spec.densities, &variants[b].success, objects);
    }
    Vec::new()
}

/// What the run's hand–hand gates did.
fn hand_gate_note(spec: &RunSpec) -> String {
    let pen = &spec.validation.penetration;
    let mm = |t: Option<f64>| t.map_or("none".to_string(), |t| format!("{} mm", t * 1000.0));
    match (pen.inter_hand_gate, pen.self_gate) {
        (None, None) => "This run's validation had no hand–hand gate: such grasps were simulated and could count as held.".to_string(),
        (i, s) => format!("This run's validation rejected grasps deeper than {} inter-hand or {} self-penetration without simulating them.", mm(i), mm(s)),
    }
}

/// Where the prediction's model came from.
fn prediction_text(m: &HoldModel) -> String {
    format!(
        "the `{}` model, fitted by `pipeline calibrate` on {} ({} grasps × {} densities, {} held; seed {})",
        m.validation.protocol,
        m.fitted_on.runs.join(", "),
        m.fitted_on.grasps,
        m.fitted_on.densities.len(),
        m.fitted_on.held,
        m.fitted_on.seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")
    )
}

/// Each object's simulated mass per density, (density, kg), from the first validation of
/// it in `data` that recorded masses: the same for every variant and protocol (the
/// density times the volume of the convex pieces MuJoCo simulates).
pub(super) fn object_masses(data: &[VariantData]) -> BTreeMap<&str, Vec<(f64, f64)>> {
    let mut out: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for vd in data {
        let firsts = vd
            .objects
            .iter()
            .map(|(name, cell)| (name.as_str(), cell.as_ref().ok().and_then(|c| c.1.as_ref())));
        let others = vd.more.iter().flat_map(|per| {
            vd.objects
                .iter()
                .zip(per)
                .map(|((name, _), v)| (name.as_str(), v.as_ref()))
        });
        for (name, v) in firsts.chain(others) {
            let Some(v) = v.filter(|v| !v.masses.is_empty() && v.masses.len() == v.densities.len())
            else {
                continue;
            };
            out.entry(name).or_insert_with(|| {
                v.densities
                    .iter()
                    .copied()
                    .zip(v.masses.iter().copied())
                    .collect()
            });
        }
    }
    out
}

/// `object`'s simulated mass at `density` in `masses` ([`object_masses`]), if recorded.
pub(super) fn mass_at(
    masses: &BTreeMap<&str, Vec<(f64, f64)>>,
    object: &str,
    density: f64,
) -> Option<f64> {
    masses
        .get(object)
        .and_then(|m| m.iter().find(|(d, _)| *d == density))
        .map(|(_, m)| *m)
}

/// Whether any grasp of `variants` has a record of the grasp-quality metric (a value or a
/// reason for none).
pub(super) fn quality_recorded(variants: &[VariantSummary]) -> bool {
    variants
        .iter()
        .flat_map(|v| &v.quality)
        .any(|q| q.measured > 0 || !q.missing.is_empty())
}

/// The metric's settings in words, for the tables: F_min and the contact cap from the
/// run's config, μ as the outcomes recorded it (`mus`, sorted, distinct).
fn quality_settings(v: &ValidationConfig, mus: &[f64]) -> String {
    let c = &v.convex_fc;
    let list = mus
        .iter()
        .map(|m| m.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let why = match c.mu {
        Some(_) => "set by convex_fc.mu in the validation config; the simulation keeps its own friction".to_string(),
        None if v.physics.friction_everywhere => format!("the sliding friction MuJoCo applies at the contacts: {} on every geom", v.physics.friction[0]),
        None => format!("the sliding friction MuJoCo applies at the contacts: the larger of the hand geoms' 1 and the object's {}", v.physics.friction[0]),
    };
    format!(
        "F_min = {} N, μ = {list} ({why}), one contact per hand geom, at most {} contacts",
        c.f_min, c.max_contacts
    )
}

/// When a hold test passes, as the tables say it.
fn pass_rule(c: &crate::validate::Criteria) -> String {
    let contact = if c.require_contact {
        " and still touches a hand"
    } else {
        ""
    };
    let near = if c.contact_distance > 0.0 {
        format!(
            " (or one is within {} cm of it)",
            c.contact_distance * 100.0
        )
    } else {
        String::new()
    };
    if c.pose_limits {
        match c.check_every {
            None => format!("the object ends within {} cm and {}° of its planned pose{contact}{near}", c.max_displacement * 100.0, c.max_rotation_deg),
            Some(t) => format!(
                "the object stays within {} cm and {}° of its planned pose at every check ({} s apart) and at its end{contact}{near}",
                c.max_displacement * 100.0,
                c.max_rotation_deg,
                short_number(t)
            ),
        }
    } else if c.require_contact {
        format!(
            "a hand still touches the object at its end{near} (no displacement or rotation limit)"
        )
    } else {
        "the simulation stays stable".into()
    }
}

/// `x` with at most six decimals and no trailing zeros (`0.004`, `0.008333` for 1/120).
fn short_number(x: f64) -> String {
    let t = format!("{x:.6}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    t.to_string()
}
