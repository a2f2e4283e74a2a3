//! The tables of a run, built from its stored per-grasp results only (so `pipeline report`
//! rebuilds them byte for byte): success per variant × density (the BimanGrasp paper's
//! table), per object, per penetration-depth gate, failure patterns, the simulator's
//! grasp quality (convex force closure) against its outcome, and the energy next to the
//! simulator. Wall-clock figures are left out, so the same seed gives the same tables.
//!
//! One file per thing produced: this one holds the [`Summary`] types (what `summary.json`
//! serialises) and the schema; [`summarise`](mod@summarise) reads a run folder and
//! counts; `markdown` writes `summary.md` (and the tables the terminal and the report page
//! show); `csv_json` writes `summary.csv` and `summary.json`.
//!
//! Every rate carries its 95 % Wilson interval, and every variant its comparison with the
//! baseline ([`Comparison`]: bootstrap over objects, McNemar on paired grasps), from
//! [`crate::stats`].
//!
//! `summary.json` is [`Summary`] serialised (schema version [`SCHEMA`]; 2 added `key`,
//! `seen`, `partial` and the views table; 3 added `quality` per variant and density and
//! `quality_settings`; 4 added `ci95_pct` to every rate, `versus_baseline` per variant and
//! `grasps_needed`; 5 added `predicted` per variant and object, `predicted_auc` and
//! `prediction`; the added fields are defaulted, so older files still load);
//! `summary.csv` is the same numbers in long form, one row per figure (see
//! [`Summary::to_csv`]).
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::energy::Variant;

pub mod calibrate;
pub mod compare;
mod csv_json;
mod markdown;
pub mod summarise;
pub mod sweep;

pub use csv_json::CSV_HEADER;
pub use summarise::{read_run, summarise, summarise_with, CellData, VariantData};

/// Version of the `summary.json` layout.
pub const SCHEMA: u32 = 5;

/// A count out of a total. In JSON `{count, total, ci95_pct}`, the last its 95 % Wilson
/// interval in percent (absent for no trials; computed on writing, ignored on reading).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
pub struct Rate {
    pub count: usize,
    pub total: usize,
}

impl Serialize for Rate {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Written {
            count: usize,
            total: usize,
            #[serde(skip_serializing_if = "Option::is_none")]
            ci95_pct: Option<[f64; 2]>,
        }
        Written {
            count: self.count,
            total: self.total,
            ci95_pct: self.ci95().map(|(lo, hi)| [lo, hi]),
        }
        .serialize(serializer)
    }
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

    /// The 95 % Wilson score interval in percent (None for no trials).
    pub fn ci95(&self) -> Option<(f64, f64)> {
        crate::stats::wilson95_pct(self.count, self.total)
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
    /// The energy gate's pass rate (every term below its threshold).
    pub estimated: Rate,
    /// Predicted success per density, percent (the mean of the calibrated chances; empty
    /// without a model for the run's validation).
    #[serde(default)]
    pub predicted: Vec<f64>,
    /// Sampled by a diffusion model that was trained on this object.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub seen_in_training: bool,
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
    /// Grasps with a record but no value, by reason ([`FcMissing::NAMES`](crate::validate::FcMissing::NAMES)).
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
    /// ROC AUC of E_fc as a predictor of holding: the chance that a held grasp scores
    /// below a failed one, ties counted half (0.5: it separates nothing; `None` without
    /// both held and failed grasps). Missing in older files.
    #[serde(default)]
    pub auc: Option<f64>,
    /// The least friction at which the contacts reach closure, where the outcomes recorded
    /// it (absent from older files and runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closure_mu: Option<ClosureMuRow>,
}

/// The least friction reaching force closure ([`crate::validate::ClosureMu`]) against the
/// outcome, at one density.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClosureMuRow {
    /// Grasps with a record.
    pub recorded: usize,
    /// μ of the held grasps that reach closure within the cones' μ.
    pub held: Spread,
    /// μ of the failed grasps that reach closure within the cones' μ.
    pub failed: Spread,
    /// Held grasps whose contacts do not reach closure even at the cones' μ, of all held
    /// grasps with a record.
    pub held_open: Rate,
    /// The same of the failed grasps.
    pub failed_open: Rate,
    /// ROC AUC of the least μ (grasps without closure ranked last, tied) for held against
    /// failed grasps: the chance that a held grasp needs less friction, ties half.
    pub auc: Option<f64>,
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
    /// How the energy estimate predicts the simulator, per density: of the grasps the
    /// estimate passes, how many held (`count` of `total`: its precision), and of the held
    /// grasps, how many it passed (`recall`).
    #[serde(default)]
    pub estimate_precision: Vec<Rate>,
    /// See [`VariantSummary::estimate_precision`].
    #[serde(default)]
    pub estimate_recall: Vec<Rate>,
    /// Failure pattern → count, per density.
    pub failures: Vec<BTreeMap<String, usize>>,
    /// Failed grasps that still passed some of the hold tests, per density.
    pub partial: Vec<Rate>,
    /// The convex force-closure metric against the outcome, per density (empty without
    /// validation; absent from schema-2 files).
    #[serde(default)]
    pub quality: Vec<QualityRow>,
    /// Mean of each energy term over the grasps (names of [`EnergyBreakdown::NAMES`](crate::energy::EnergyBreakdown::NAMES)).
    pub mean_energy: BTreeMap<String, f64>,
    /// The energy gate's pass rate over the grasps (every term below its threshold).
    pub estimated: Rate,
    /// Predicted success per density, percent: the mean over the grasps of the chance the
    /// calibrated model gives each (empty without a model for the run's validation).
    #[serde(default)]
    pub predicted: Vec<f64>,
    /// Per density, the chance that a held grasp has a higher predicted chance than a
    /// failed one (ties half; None without both; empty unless validated and predicted).
    #[serde(default)]
    pub predicted_auc: Vec<Option<f64>>,
    /// This variant against the baseline planned on the same view, per density (empty for
    /// the baseline itself, without validation or without a baseline; absent before
    /// schema 4).
    #[serde(default)]
    pub versus_baseline: Vec<Comparison>,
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
    /// When a hold test passes under the run's protocol, as a clause ("the object stays
    /// within …", or contact only); empty in files written before it was recorded.
    #[serde(default)]
    pub pass_rule: String,
    /// How the grasp-quality metric was computed (F_min, μ, contact cap), one line.
    #[serde(default)]
    pub quality_settings: String,
    /// Whether the validation gated self and inter-hand penetration, one line.
    #[serde(default)]
    pub hand_gate_note: String,
    /// The protocol of these tables (absent from files written before several protocols).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<String>,
    /// Where the predicted success's model came from, one line; empty when no shipped or
    /// given model matches the protocol's settings.
    #[serde(default)]
    pub prediction: String,
    /// The same run's tables under each further protocol (`pipeline run --protocol a,b`),
    /// in the order asked for; empty for a run of one protocol.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub protocols: Vec<Summary>,
    pub variants: Vec<VariantSummary>,
    /// Objects that failed, with the reason (`variant/object: reason`).
    pub failed: Vec<String>,
    /// Objects not finished yet (an interrupted run).
    pub pending: Vec<String>,
    /// Grasps needed to resolve a 5-point difference at the baseline's rates, per density
    /// (empty without validation or a baseline; absent before schema 4).
    #[serde(default)]
    pub grasps_needed: Vec<GraspsNeeded>,
}

/// One variant against the baseline at one density, on the objects both finished.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub density: f64,
    /// The baseline's folder key (`baseline`, `baseline-3views`).
    pub baseline: String,
    /// Objects compared.
    pub objects: usize,
    /// This variant's and the baseline's success on those objects.
    pub success: Rate,
    pub baseline_success: Rate,
    /// Success minus the baseline's, percentage points.
    pub difference_pp: f64,
    /// Its 95 % percentile bootstrap interval over objects, percentage points.
    pub ci95_pp: [f64; 2],
    /// McNemar's exact test on the grasps paired with the baseline's (same seed, object,
    /// index and initialisation); None where grasps are not paired (`left`, `right`,
    /// `uni2bim` start from their own streams).
    pub mcnemar: Option<McNemar>,
    /// The interval excludes 0 and, where McNemar applies, p < 0.05.
    pub resolved: bool,
}

/// McNemar's exact test: the discordant pairs and the two-sided p.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct McNemar {
    /// Pairs where only this variant's grasp held.
    pub only_variant: usize,
    /// Pairs where only the baseline's grasp held.
    pub only_baseline: usize,
    pub p: f64,
}

/// How many grasps resolve a difference of `difference_pp` from the baseline's rate at one
/// density (two-sided 5 %, power 80 %, normal approximation for two independent
/// proportions, see [`crate::stats::two_proportion_sample_size`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspsNeeded {
    pub density: f64,
    /// The baseline's success in this run.
    pub baseline: Rate,
    /// The difference to resolve, percentage points.
    pub difference_pp: f64,
    /// Grasps per variant.
    pub per_variant: usize,
    /// Objects of the run the grasps are spread over.
    pub objects: usize,
    /// Grasps per object and variant: `per_variant / objects`, rounded up.
    pub per_object: usize,
}

/// The paper's row names for the variants.
pub fn paper_label(v: Variant) -> &'static str {
    match v {
        Variant::Baseline => "Both Hands (optimisation, baseline energy)",
        Variant::Sep => "Both Hands + contact separation",
        Variant::Gravity => "Both Hands + gravity support + vertical stability",
        Variant::All => "Both Hands + all new terms",
        Variant::Stability => "Both Hands + vertical stability",
        Variant::Left => "Left Hand Only",
        Variant::Right => "Right Hand Only",
        Variant::Uni2bim => "Uni2Bim",
        Variant::Convex => "Both Hands + convex force closure (SpringGrasp)",
        Variant::Spring => "Both Hands + spring equilibrium E_sp (SpringGrasp)",
        Variant::Uncer => "Both Hands + shape uncertainty E_uncer (SpringGrasp)",
        Variant::Diffusion => "Both Hands (Diffusion)",
        Variant::WrenchQp => "Both Hands + force-closure QP (BODex)",
    }
}

#[cfg(test)]
mod tests;
