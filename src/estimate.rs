//! The energy gate: the share of optimised grasps whose energy terms are below
//! thresholds, as DexGraspNet logs during synthesis. Reported next to the simulated
//! success so users see how well the energy predicts the simulator; and the calibrated
//! prediction ([`HoldModel`]): the chance a grasp holds under a protocol, fitted to
//! simulated outcomes of another run by `pipeline calibrate`.
use serde::{Deserialize, Serialize};

use crate::energy::{EnergyBreakdown, Term};

/// Thresholds on the unweighted terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateThresholds {
    /// E_dis, metres, summed over the active contacts. Default 0.02 (≈ 2.5 mm per contact
    /// for 8): chosen on the embedded objects with the penetration terms on the primitives,
    /// where the half of the baseline grasps below the median E_dis (17.6 mm) held at
    /// ρ = 500 in 80 % of cases against 42 % above it, and 0.01 kept only 5 of 80 grasps.
    pub dis: f64,
    /// E_pen, metres. Default 0.001, the energy penetration gate of the Isaac validators
    /// (REFERENCE section 4).
    pub pen: f64,
    /// E_fc (unweighted). Default 0.5 (our choice; the DexGraspNet form is ‖Σn‖² + ‖Σx×n‖²).
    pub fc: f64,
    /// E_spen, metres. Default 0.002: the validator's self-penetration gate, so that an
    /// estimated success is a physically possible grasp by the energy's own measure.
    pub spen: f64,
    /// E_bimpen, metres. Default 0.002: the validator's inter-hand gate.
    pub bimpen: f64,
}

impl Default for EstimateThresholds {
    fn default() -> Self {
        EstimateThresholds {
            dis: 0.02,
            pen: 0.001,
            fc: 0.5,
            spen: 0.002,
            bimpen: 0.002,
        }
    }
}

impl EstimateThresholds {
    /// Whether one grasp's energy meets every threshold (an estimated success).
    pub fn passes(&self, b: &EnergyBreakdown) -> bool {
        b.dis < self.dis
            && b.pen < self.pen
            && b.fc < self.fc
            && b.spen < self.spen
            && b.bimpen < self.bimpen
    }
}

/// Counts of grasps meeting each threshold and all of them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Grasps counted.
    pub grasps: usize,
    /// E_dis below its threshold.
    pub dis_ok: usize,
    /// E_pen below its threshold.
    pub pen_ok: usize,
    /// E_fc below its threshold.
    pub fc_ok: usize,
    /// Every threshold ([`EstimateThresholds::passes`]).
    pub success: usize,
}

impl Estimate {
    /// Counts `energies` against `t`.
    pub fn of<'a>(
        energies: impl IntoIterator<Item = &'a EnergyBreakdown>,
        t: &EstimateThresholds,
    ) -> Estimate {
        let mut e = Estimate::default();
        for b in energies {
            let (dis, pen, fc) = (b.dis < t.dis, b.pen < t.pen, b.fc < t.fc);
            e.grasps += 1;
            e.dis_ok += dis as usize;
            e.pen_ok += pen as usize;
            e.fc_ok += fc as usize;
            e.success += t.passes(b) as usize;
        }
        e
    }

    /// `success / grasps` in percent (0 for no grasps).
    pub fn rate(&self) -> f64 {
        if self.grasps == 0 {
            0.0
        } else {
            100.0 * self.success as f64 / self.grasps as f64
        }
    }
}

/// Names of the predictor's inputs, in [`features`] order: the logarithms of the energy's
/// unweighted terms (offset so a zero term stays finite; E_div as it is, it can be
/// negative), whether one hand grasps alone (the `left` and `right` variants), and the
/// object: the logarithms of its density (in 1000 kg/m³) and of the volume MuJoCo gives it
/// (its convex pieces', in litres: the recorded mass over the density). Density and volume
/// apart, because a denser object of one shape and a larger one of the same mass do not
/// fail alike: on the YCB runs the larger objects fail more at one density than the density
/// alone explains. Every term is an input, not only the baseline's, so grasps of the
/// variants with more terms are told apart by what those terms measure.
pub const FEATURES: [&str; INPUTS.len()] = {
    let mut names = [""; INPUTS.len()];
    let mut i = 0;
    while i < INPUTS.len() {
        names[i] = INPUTS[i].0;
        i += 1;
    }
    names
};

/// What one input of the hold models reads.
#[derive(Clone, Copy, Debug)]
enum Input {
    /// ln(max(E, 0) + offset) of an energy term.
    LnTerm(Term, f64),
    /// An energy term as it is (0 where it is not finite).
    Term(Term),
    /// 1 when one hand grasps alone.
    OneHand,
    /// ln(density / 1000 kg/m³).
    LnDensity,
    /// ln(volume in litres).
    LnVolume,
}

/// The inputs with their names, in [`features`] order (the order the shipped models'
/// coefficients are in). The offsets are about each term's resolution (0.1 mm; 0.01 for
/// E_fc and the dimensionless terms), so that terms below it count as zero.
const INPUTS: [(&str, Input); 13] = [
    ("ln_dis", Input::LnTerm(Term::Dis, 1e-4)),
    ("ln_fc", Input::LnTerm(Term::Fc, 1e-2)),
    ("ln_pen", Input::LnTerm(Term::Pen, 1e-4)),
    ("ln_spen", Input::LnTerm(Term::Spen, 1e-4)),
    ("ln_bimpen", Input::LnTerm(Term::Bimpen, 1e-4)),
    ("one_hand", Input::OneHand),
    ("ln_rho", Input::LnDensity),
    ("ln_volume", Input::LnVolume),
    ("ln_vew", Input::LnTerm(Term::Vew, 1e-2)),
    ("div", Input::Term(Term::Div)),
    (
        "ln_gravity_support",
        Input::LnTerm(Term::GravitySupport, 1e-2),
    ),
    (
        "ln_vertical_stability",
        Input::LnTerm(Term::VerticalStability, 1e-2),
    ),
    ("ln_sep", Input::LnTerm(Term::Sep, 1e-4)),
];

/// Number of [`FEATURES`].
pub const NF: usize = FEATURES.len();

/// The predictor's inputs for one grasp on an object simulated with `mass` kg at `density`
/// kg/m³ ([`INPUTS`]).
pub fn features(b: &EnergyBreakdown, one_hand: bool, density: f64, mass: f64) -> [f64; NF] {
    let volume_litres = (mass / density * 1000.0).max(1e-9);
    INPUTS.map(|(_, input)| match input {
        Input::LnTerm(term, offset) => (term.value(b).max(0.0) + offset).ln(),
        Input::Term(term) => {
            let v = term.value(b);
            if v.is_finite() {
                v
            } else {
                0.0
            }
        }
        Input::OneHand => one_hand as u8 as f64,
        Input::LnDensity => (density / 1000.0).max(1e-9).ln(),
        Input::LnVolume => volume_litres.ln(),
    })
}

/// Where a model was fitted: counts of its training rows (one a grasp and density).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitInfo {
    /// The run folders the rows came from, as given to `pipeline calibrate`.
    pub runs: Vec<String>,
    /// Their seeds (a run used to judge the model should have another).
    pub seeds: Vec<u64>,
    /// Densities seen, kg/m³.
    pub densities: Vec<f64>,
    /// The lightest and heaviest object mass seen, kg (the model extrapolates outside).
    pub mass_range: [f64; 2],
    /// The smallest and largest object volume seen, litres.
    pub volume_range: [f64; 2],
    pub grasps: usize,
    pub rows: usize,
    /// Rows that held.
    pub held: usize,
    /// Ridge penalty on the standardised coefficients (not on the intercept).
    pub ridge: f64,
}

/// A logistic model of the chance that a grasp holds under one validation config, from
/// its energy terms: p = σ(c₀ + Σ cᵢ (xᵢ − meanᵢ) / scaleᵢ), x = [`features`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldModel {
    /// The protocol and every setting the outcomes were simulated with: the model applies
    /// only to runs validated with an identical config.
    pub validation: crate::validate::ValidationConfig,
    pub features: Vec<String>,
    pub mean: Vec<f64>,
    pub scale: Vec<f64>,
    /// Intercept first, then one per feature.
    pub coef: Vec<f64>,
    pub fitted_on: FitInfo,
}

impl HoldModel {
    /// The predicted chance that a grasp with inputs `x` holds.
    pub fn probability(&self, x: &[f64; NF]) -> f64 {
        let mut z = self.coef[0];
        for i in 0..NF {
            z += self.coef[i + 1] * (x[i] - self.mean[i]) / self.scale[i];
        }
        sigmoid(z)
    }

    /// Fits the model to `rows` (inputs, held) by Newton's method on the ridge-penalised
    /// log-likelihood. Deterministic: the same rows in the same order give the same bits.
    pub fn fit(
        validation: crate::validate::ValidationConfig,
        rows: &[([f64; NF], bool)],
        ridge: f64,
        fitted_on: FitInfo,
    ) -> anyhow::Result<HoldModel> {
        anyhow::ensure!(
            !rows.is_empty(),
            "calibrate: no validated grasps under {} to fit",
            validation.protocol
        );
        let n = rows.len() as f64;
        let mut mean = [0.0; NF];
        for (x, _) in rows {
            for i in 0..NF {
                mean[i] += x[i] / n;
            }
        }
        let mut scale = [0.0; NF];
        for (x, _) in rows {
            for i in 0..NF {
                scale[i] += (x[i] - mean[i]).powi(2) / n;
            }
        }
        // A constant input (every grasp bimanual, say) is left unscaled; the ridge keeps
        // its coefficient at zero.
        let scale = scale.map(|v| if v > 1e-24 { v.sqrt() } else { 1.0 });
        let z: Vec<[f64; NF + 1]> = rows
            .iter()
            .map(|(x, _)| {
                let mut r = [1.0; NF + 1];
                for i in 0..NF {
                    r[i + 1] = (x[i] - mean[i]) / scale[i];
                }
                r
            })
            .collect();
        let mut beta = nalgebra::SVector::<f64, { NF + 1 }>::zeros();
        for _ in 0..100 {
            let mut grad = nalgebra::SVector::<f64, { NF + 1 }>::zeros();
            let mut hess = nalgebra::SMatrix::<f64, { NF + 1 }, { NF + 1 }>::zeros();
            for (r, (_, held)) in z.iter().zip(rows) {
                let zr = nalgebra::SVector::<f64, { NF + 1 }>::from_row_slice(r);
                let p = sigmoid(beta.dot(&zr));
                grad += zr * (p - *held as u8 as f64);
                hess += zr * zr.transpose() * (p * (1.0 - p)).max(1e-12);
            }
            for i in 1..=NF {
                grad[i] += ridge * beta[i];
                hess[(i, i)] += ridge;
            }
            let step = hess
                .cholesky()
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "calibrate: the fit under {} is singular (every grasp the same?)",
                        validation.protocol
                    )
                })?
                .solve(&grad);
            beta -= step;
            if step.amax() < 1e-10 {
                break;
            }
        }
        anyhow::ensure!(
            beta.iter().all(|b| b.is_finite()),
            "calibrate: the fit under {} diverged",
            validation.protocol
        );
        Ok(HoldModel {
            validation,
            features: FEATURES.iter().map(|s| s.to_string()).collect(),
            mean: mean.to_vec(),
            scale: scale.to_vec(),
            coef: beta.iter().copied().collect(),
            fitted_on,
        })
    }
}

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// The hold models of a calibration, one per validation config: what `pipeline calibrate`
/// writes and the tables read to predict success from the energy.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub models: Vec<HoldModel>,
}

/// The calibration that ships with the program: fitted by `pipeline calibrate` on a run
/// with a seed other than the committed runs' (docs/estimate.md).
const SHIPPED: &str = include_str!("../models/estimate_calibration.json");

impl Calibration {
    /// The shipped calibration.
    pub fn shipped() -> &'static Calibration {
        static CAL: std::sync::OnceLock<Calibration> = std::sync::OnceLock::new();
        CAL.get_or_init(|| {
            serde_json::from_str(SHIPPED)
                .expect("models/estimate_calibration.json is valid (tested)")
        })
    }

    /// Reads a calibration written by `pipeline calibrate`.
    pub fn read(path: &std::path::Path) -> anyhow::Result<Calibration> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read the calibration {}: {e}", path.display()))?;
        let cal: Calibration = serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{} is not a calibration written by `pipeline calibrate`: {e}",
                path.display()
            )
        })?;
        for m in &cal.models {
            anyhow::ensure!(
                m.features.iter().map(String::as_str).eq(FEATURES) && m.mean.len() == NF && m.scale.len() == NF && m.coef.len() == NF + 1,
                "{}: a model with other inputs than this program's ({}); fit it again with `pipeline calibrate`",
                path.display(),
                FEATURES.join(", ")
            );
        }
        Ok(cal)
    }

    /// The model for runs validated with `validation`, if one was fitted under it.
    /// Settings that change no outcome (`--fail-fast`, the grasp-quality metric) are not
    /// compared.
    pub fn model_for(&self, validation: &crate::validate::ValidationConfig) -> Option<&HoldModel> {
        let v = outcome_settings(validation);
        self.models
            .iter()
            .find(|m| outcome_settings(&m.validation) == v)
    }
}

/// `v` with the settings that change no grasp's success set to their defaults: stopping a
/// grasp's tests at its first failure decides the same success, and the grasp-quality
/// metric is only reported.
pub fn outcome_settings(
    v: &crate::validate::ValidationConfig,
) -> crate::validate::ValidationConfig {
    let mut v = v.clone();
    v.criteria.stop_at_first_failure = false;
    v.convex_fc = Default::default();
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validate::{Protocol, ValidationConfig};

    /// A deterministic stream in [0, 1).
    fn uniform(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Rows drawn from a known logistic model over the standardised inputs.
    fn synthetic(n: usize, truth: &[f64; NF + 1]) -> Vec<([f64; NF], bool)> {
        let mut s = 7;
        (0..n)
            .map(|_| {
                let mut x = [0.0; NF];
                for v in x.iter_mut() {
                    *v = 2.0 * uniform(&mut s) - 1.0;
                }
                x[5] = (uniform(&mut s) < 0.3) as u8 as f64;
                let z = truth[0] + (0..NF).map(|i| truth[i + 1] * x[i]).sum::<f64>();
                (x, uniform(&mut s) < sigmoid(z))
            })
            .collect()
    }

    fn info() -> FitInfo {
        FitInfo {
            runs: vec!["synthetic".into()],
            seeds: vec![1],
            densities: vec![500.0],
            mass_range: [1.0, 1.0],
            volume_range: [1.0, 1.0],
            grasps: 0,
            rows: 0,
            held: 0,
            ridge: 0.0,
        }
    }

    #[test]
    fn the_fit_recovers_a_known_model_and_matches_the_base_rate_on_its_rows() {
        let truth = [
            -0.5, 1.5, -2.0, 0.0, 0.7, -1.0, 0.8, 0.3, -0.4, 0.0, 0.6, -0.9, 0.2, 0.5,
        ];
        let rows = synthetic(40_000, &truth);
        let m = HoldModel::fit(
            ValidationConfig::for_protocol(Protocol::Gravity6),
            &rows,
            1.0,
            info(),
        )
        .unwrap();
        // Back from standardised to raw coefficients: c_i / scale_i.
        for i in 0..NF {
            let raw = m.coef[i + 1] / m.scale[i];
            assert!(
                (raw - truth[i + 1]).abs() < 0.12,
                "feature {} ({}): fitted {raw}, true {}",
                i,
                FEATURES[i],
                truth[i + 1]
            );
        }
        // The intercept is not penalised, so the mean chance on the rows is their held rate.
        let held = rows.iter().filter(|r| r.1).count() as f64 / rows.len() as f64;
        let mean = rows.iter().map(|r| m.probability(&r.0)).sum::<f64>() / rows.len() as f64;
        assert!(
            (mean - held).abs() < 1e-9,
            "mean chance {mean}, held rate {held}"
        );
        // The same rows give the same bits.
        let again = HoldModel::fit(
            ValidationConfig::for_protocol(Protocol::Gravity6),
            &rows,
            1.0,
            info(),
        )
        .unwrap();
        assert_eq!(m, again);
    }

    #[test]
    fn rows_that_all_fail_give_a_finite_model_that_predicts_failure() {
        let rows: Vec<([f64; NF], bool)> = synthetic(500, &[0.0; NF + 1])
            .into_iter()
            .map(|(x, _)| (x, false))
            .collect();
        let m = HoldModel::fit(
            ValidationConfig::for_protocol(Protocol::Force6),
            &rows,
            1.0,
            info(),
        )
        .unwrap();
        assert!(m.coef.iter().all(|c| c.is_finite()));
        assert!(rows.iter().all(|r| m.probability(&r.0) < 1e-6));
        assert!(HoldModel::fit(
            ValidationConfig::for_protocol(Protocol::Force6),
            &[],
            1.0,
            info()
        )
        .is_err());
    }

    #[test]
    fn a_model_applies_to_the_same_outcome_settings_only() {
        let mut truth = [0.0; NF + 1];
        truth[1] = 1.0;
        let rows = synthetic(2000, &truth);
        let base = ValidationConfig::for_protocol(Protocol::Bimangrasp);
        let cal = Calibration {
            models: vec![HoldModel::fit(base.clone(), &rows, 1.0, info()).unwrap()],
        };
        assert!(cal.model_for(&base).is_some());
        let mut fail_fast = base.clone();
        fail_fast.criteria.stop_at_first_failure = !fail_fast.criteria.stop_at_first_failure;
        assert!(
            cal.model_for(&fail_fast).is_some(),
            "--fail-fast decides the same successes"
        );
        let mut friction = base.clone();
        friction.physics.friction[0] *= 0.5;
        assert!(
            cal.model_for(&friction).is_none(),
            "other friction, other outcomes"
        );
        assert!(cal
            .model_for(&ValidationConfig::for_protocol(Protocol::Gravity6))
            .is_none());
    }

    /// Fails when a protocol's defaults change without the shipped models being fitted again
    /// (docs/estimate.md has the commands).
    #[test]
    fn the_shipped_calibration_covers_every_protocols_defaults() {
        let cal = Calibration::shipped();
        for p in [Protocol::Gravity6, Protocol::Force6, Protocol::Bimangrasp] {
            let m = cal
                .model_for(&ValidationConfig::for_protocol(p))
                .unwrap_or_else(|| {
                    panic!("no shipped model for the defaults of {p}: run `pipeline calibrate`")
                });
            assert!(m.features.iter().map(String::as_str).eq(FEATURES));
            assert_eq!(
                (m.mean.len(), m.scale.len(), m.coef.len()),
                (NF, NF, NF + 1)
            );
            assert!(
                !m.fitted_on.seeds.contains(&0),
                "the committed runs use seed 0: the shipped models must learn from another"
            );
            assert!(m.fitted_on.held > 0 && m.fitted_on.held < m.fitted_on.rows);
        }
    }
}
