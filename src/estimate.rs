//! Energy-estimated success: the share of optimised grasps whose energy terms are below
//! thresholds, as DexGraspNet logs during synthesis. Reported next to the simulated
//! success so users see how well the energy predicts the simulator.
use serde::{Deserialize, Serialize};

use crate::energy::EnergyBreakdown;

/// Thresholds on the unweighted terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateThresholds {
    /// E_dis, metres, summed over the active contacts. Default 0.01 (≈ 1.25 mm per
    /// contact for 8 contacts).
    pub dis: f64,
    /// E_pen, metres. Default 0.001, the energy penetration gate of the Isaac validators
    /// (REFERENCE section 4).
    pub pen: f64,
    /// E_fc (unweighted). Default 0.5 (our choice; the DexGraspNet form is ‖Σn‖² + ‖Σx×n‖²).
    pub fc: f64,
}

impl Default for EstimateThresholds {
    fn default() -> Self {
        EstimateThresholds { dis: 0.01, pen: 0.001, fc: 0.5 }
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
    /// All three.
    pub success: usize,
}

impl Estimate {
    /// Counts `energies` against `t`.
    pub fn of<'a>(energies: impl IntoIterator<Item = &'a EnergyBreakdown>, t: &EstimateThresholds) -> Estimate {
        let mut e = Estimate::default();
        for b in energies {
            let (dis, pen, fc) = (b.dis < t.dis, b.pen < t.pen, b.fc < t.fc);
            e.grasps += 1;
            e.dis_ok += dis as usize;
            e.pen_ok += pen as usize;
            e.fc_ok += fc as usize;
            e.success += (dis && pen && fc) as usize;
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
