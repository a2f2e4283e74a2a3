//! Energy-estimated success: the share of optimised grasps whose energy terms are below
//! thresholds, as DexGraspNet logs during synthesis. Reported next to the simulated
//! success so users see how well the energy predicts the simulator.
use serde::{Deserialize, Serialize};

use crate::energy::EnergyBreakdown;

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
        EstimateThresholds { dis: 0.02, pen: 0.001, fc: 0.5, spen: 0.002, bimpen: 0.002 }
    }
}

impl EstimateThresholds {
    /// Whether one grasp's energy meets every threshold (an estimated success).
    pub fn passes(&self, b: &EnergyBreakdown) -> bool {
        b.dis < self.dis && b.pen < self.pen && b.fc < self.fc && b.spen < self.spen && b.bimpen < self.bimpen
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
    pub fn of<'a>(energies: impl IntoIterator<Item = &'a EnergyBreakdown>, t: &EstimateThresholds) -> Estimate {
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
