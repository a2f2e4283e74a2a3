//! Energy weights and parameters (serde, unknown keys rejected), the default table of the
//! proposal (BimanGrasp's improvement proposal; "the proposal" below), and the named variants.
//!
//! Defaults are the proposal's "Default Parameter" table (w_dis 150, w_joints 40, w_vew 1,
//! w_contact_sep 0, w_gravity_support 0, w_vertical_stability 0, separation_threshold
//! 0.02) but for the penetration weights, re-tuned for the penetration terms on the
//! collision primitives (the proposal's w_pen 160, w_spen 10, w_bimpen 10 were set for the
//! released point-based forms; `results/bimangrasp_released.json` restores them with
//! that form). Parameters
//! the proposal names without a value (E_div's α and β, the gravity-support threshold) get
//! documented choices of this crate.
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::term::Term;

pub use super::terms::convex_fc::ConvexFcParams;
pub use super::terms::wrench_qp::WrenchQpParams;

/// Weights of the energy terms: the total is `Σ w_term · E_term`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnergyWeights {
    /// E_dis, hand–object distance of the 8 active contacts. Default 150 (the proposal).
    pub w_dis: f64,
    /// E_fc, force closure (form chosen by [`EnergyConfig::fc_form`]). Default 1: the seed
    /// table gives no w_fc; DexGraspNet and BimanGrasp add E_fc unweighted.
    pub w_fc: f64,
    /// E_vew, wrench ellipse volume (form chosen by [`EnergyConfig::vew_form`]).
    /// Default 1 (the proposal's "w_view"; the key `w_view` is accepted as an alias).
    #[serde(alias = "w_view")]
    pub w_vew: f64,
    /// E_pen, hand–object penetration. Default 1000 (the proposal's 160 was set for the
    /// released form, a sum over many object points inside a hand; on the primitives a
    /// penetrating geom counts once, and at 160 the grasps kept 1.1 mm of mean depth on the
    /// embedded objects, at 1000 0.3 mm).
    pub w_pen: f64,
    /// E_spen, self-penetration of each hand. Default 300 (seed 10: 1.4 mm of mean
    /// self-penetration on the embedded objects with the primitives, 0 at 300).
    pub w_spen: f64,
    /// E_bimpen, inter-hand penetration (both ways). Default 1000 (seed 10, "weak": 6.7 mm
    /// of mean inter-hand penetration on the embedded objects with the primitives, 0 at
    /// 1000).
    pub w_bimpen: f64,
    /// E_joint, joint-limit violation over the 44 joints. Default 40 (the proposal's "w_joints").
    pub w_joints: f64,
    /// E_sep, contact separation between the two hands ((δ − d_min)² below δ). Default 0
    /// (the proposal's "w_contact_sep").
    pub w_contact_sep: f64,
    /// E_div, contact diversity (exp(−α d_min) + β (mean d_LL + mean d_RR)). Default 0:
    /// the proposal defines the term but gives it no weight of its own.
    pub w_div: f64,
    /// E_gravity_support, ReLU(threshold − Σ n_z). Default 0 (the proposal).
    pub w_gravity_support: f64,
    /// E_vertical_stability, ‖Σ r_i × f_i‖. Default 0 (the proposal).
    pub w_vertical_stability: f64,
    /// E_uncer, SpringGrasp's Σ shape variance at the contacts (GPIS objects only; m³ of
    /// the GPIS latent function, so weights are large, e.g. 1000). Default 0.
    pub w_uncer: f64,
    /// E_sp, SpringGrasp's spring-equilibrium energy (dimensionless; see
    /// [`SpringSettings`]); it also makes the per-contact controller gains optimised
    /// variables. Default 0.
    #[serde(default)]
    pub w_spring: f64,
}

impl Default for EnergyWeights {
    fn default() -> Self {
        EnergyWeights {
            w_dis: 150.0,
            w_fc: 1.0,
            w_vew: 1.0,
            w_pen: 1000.0,
            w_spen: 300.0,
            w_bimpen: 1000.0,
            w_joints: 40.0,
            w_contact_sep: 0.0,
            w_div: 0.0,
            w_gravity_support: 0.0,
            w_vertical_stability: 0.0,
            w_uncer: 0.0,
            w_spring: 0.0,
        }
    }
}

/// Which force-closure energy (REFERENCE §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FcForm {
    /// DexGraspNet / paper era: ‖Σ n_i‖² + ‖Σ x_i × n_i‖² over the 8 contacts. Default.
    #[default]
    DexGraspNet,
    /// BimanGrasp release: log(σ_max/σ_min + 1)/10, σ the singular values of the 6×8
    /// grasp matrix G (columns [n_i; x_i × n_i]).
    LogCondition,
    /// SpringGrasp's convex metric min ‖Σ f_i‖ + ‖Σ x_i × f_i‖ over forces in the friction
    /// cones pushing at least F_min ([`crate::energy::terms::convex_fc`], settings in
    /// [`EnergyConfig::convex_fc`]), gradient from the conic program's dual variables.
    /// A second-order cone program per evaluation, several times the cost of the rest of
    /// the energy (docs/performance.md).
    Convex,
    /// BODex's force-closure QP: the mean over six unit pure forces of how well contact
    /// forces in μ = 0.1 cones, with bounded and summed normal pushes, resist 0.2 of each
    /// ([`crate::energy::terms::wrench_qp`], settings in [`EnergyConfig::wrench_qp`]).
    WrenchQp,
}

/// E_sp's model (SpringGrasp appendix E, [`crate::energy::terms::spring`]), fitted to this
/// optimiser: each active contact x_i is driven by an impedance controller of gain
/// k_i = `base_gain` · exp(s_i) toward the target o_i = x_i − `squeeze_depth` · n_i (just
/// inside the object along the inward normal, the way the validator's squeeze closes the
/// fingers past the surface), and the log-gains s_i are optimised with the poses. Only the
/// gains' ratios matter (the equilibrium has no external load), so `base_gain` only sets the
/// unit of the reported gains.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpringSettings {
    /// Friction coefficient μ of the contact margins (default 0.6, as the convex metric).
    pub mu: f64,
    /// Depth of the controller targets below the contacts, metres (default 0.02).
    pub squeeze_depth: f64,
    /// Gain at s_i = 0, N/m (default 100, a fingertip impedance of SpringGrasp's order).
    pub base_gain: f64,
    /// The log-gains are clamped to ±this (default 3: gains within e³ ≈ 20× of each other
    /// and of `base_gain`).
    pub max_log_gain: f64,
}

impl Default for SpringSettings {
    fn default() -> Self {
        SpringSettings {
            mu: 0.6,
            squeeze_depth: 0.02,
            base_gain: 100.0,
            max_log_gain: 3.0,
        }
    }
}

/// Which wrench-ellipse-volume energy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VewForm {
    /// The proposal's slide formula (det GGᵀ)^(−1/2) = 1/Π σ_i. Far from the object it
    /// reaches 10⁴–10⁷ and, at w_vew 1, the annealer rejects almost every step.
    InverseSqrtDet,
    /// The BimanGrasp release's (Π σ_i)^(−1/10) = (det GGᵀ)^(−1/20). Default: the
    /// seed's weight table (w_view 1) was run with the release code, i.e. this form.
    #[default]
    ProductPow,
}

/// How the penetration terms E_pen, E_spen and E_bimpen see the hands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PenetrationModel {
    /// On the collision primitives MuJoCo simulates (default): E_pen = Σ over hand geoms of
    /// the depth of the geom in the object (its deepest core point, r − d), E_spen = Σ over
    /// the geom pairs MuJoCo collides within a hand of their overlap, E_bimpen = Σ over all
    /// left × right geom pairs of max(0, margin − distance). Closer to the proposal's Table I
    /// (E_objpen as a sum over the hand against the object's distance) than the release.
    #[default]
    Primitives,
    /// BimanGrasp's released code: object surface points inside the hands (E_pen), 19
    /// keypoint spheres per hand (E_spen), hand surface points inside the other hand
    /// (E_bimpen, here both ways). Fingers can sink between the object points unseen.
    Bimangrasp,
}

/// Which object shape the energy reads (distance, normals, penetration).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectGeometry {
    /// The union of the convex pieces the simulator collides (default), so the energy and
    /// MuJoCo see the same object, concavities the pieces fill included.
    #[default]
    ConvexPieces,
    /// The mesh itself (its signed-distance grid).
    Mesh,
}

/// Everything the energy needs besides the hands and the object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnergyConfig {
    /// Term weights.
    pub weights: EnergyWeights,
    /// δ of E_sep, metres: left–right contact pairs closer than this are penalised.
    /// Default 0.02 (the proposal's "separation_threshold").
    pub separation_threshold: f64,
    /// α of E_div, 1/metre: the decay rate of exp(−α d_min). Default 50 = 1/δ (the seed
    /// gives no value), so the penalty falls to 1/e at d_min = δ.
    pub div_alpha: f64,
    /// β of E_div, 1/metre: multiplies (mean d_LL + mean d_RR). The seed writes the term
    /// as "+ β (…)" and calls it a *coverage bonus*; a bonus lowers the energy as the
    /// contacts spread, so this crate reads β as signed and defaults it to −1 (spread
    /// rewarded). A positive β is the literal "+" reading (spread penalised).
    pub div_beta: f64,
    /// Threshold of E_gravity_support = ReLU(threshold − Σ_i n_i,z), where n_i is the
    /// direction in which contact i pushes the object (the inward normal −∇d). Default 1:
    /// the contacts together must push up at least as much as one contact directly under
    /// the object pushing straight up (the proposal gives no value).
    pub gravity_threshold: f64,
    /// How E_pen, E_spen and E_bimpen see the hands. Default [`PenetrationModel::Primitives`].
    pub penetration: PenetrationModel,
    /// Which object shape the energy reads. Default [`ObjectGeometry::ConvexPieces`].
    pub object_geometry: ObjectGeometry,
    /// Force-closure form. Default [`FcForm::DexGraspNet`].
    pub fc_form: FcForm,
    /// Wrench-ellipse-volume form. Default [`VewForm::ProductPow`] (see there why).
    pub vew_form: VewForm,
    /// ε added to the diagonal of GGᵀ before the determinant / eigenvalues (E_vew, the
    /// log-condition E_fc), so that a rank-deficient grasp matrix gives a large finite
    /// energy instead of infinity. Default 1e-9 (GGᵀ's entries are O(1e-2..10)).
    pub gram_regularization: f64,
    /// E_bimpen margin, metres: points of one hand closer than this to the other hand
    /// count, Σ max(0, margin − d). Default 0 (only actual overlap).
    pub bimpen_margin: f64,
    /// Number of surface points sampled on each hand for E_bimpen (checked against the
    /// other hand, both ways) and for the optional hand-in-object part of E_pen.
    /// Default 256.
    pub hand_points: usize,
    /// Add hand surface points inside the object, Σ max(0, −d_obj(p)), to E_pen (besides
    /// BimanGrasp's object surface points inside the hands). Default false (BimanGrasp
    /// does not have it); it catches thin objects passing between sparse object samples.
    pub hand_in_object: bool,
    /// k of the uncertain margin, in standard deviations (default 0: off). When > 0, the
    /// hand-in-object part of E_pen reads the conservative distance d(p) − k·max(0, σ(p) − σ₀),
    /// with σ the field's standard deviation of d at p ([`crate::object::ObjectField::distance_std_gradient`],
    /// metres; 0 on exact shapes, where nothing changes) and σ₀ its level on the seen
    /// surface ([`crate::object::ObjectField::observed_std`]): a hand point must stay k σ
    /// clear of a *fitted* surface where the shape is a guess (a GPIS's unseen back) and
    /// may touch it where it was seen. (With σ₀ = 0 the margin also pushed the fingertip
    /// contacts off the seen surface, since the GPIS's σ is a few mm there too, and on the
    /// 1-view can no grasp then passed the energy filter.) It acts on the hand's surface points, so it
    /// needs `hand_in_object` = true (refused otherwise rather than switched on silently).
    /// It reads σ at every hand point near the object: practical on a
    /// [`crate::gpis::GpisGrid`] (an interpolation), slow on the exact GPIS (two triangular
    /// solves a point; docs/performance.md).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub uncertain_margin: f64,
    /// μ and F_min of the convex force-closure form ([`FcForm::Convex`]).
    #[serde(default)]
    pub convex_fc: ConvexFcParams,
    /// The wrench QP's settings ([`FcForm::WrenchQp`]); written only when not BODex's.
    #[serde(default, skip_serializing_if = "is_default_wrench_qp")]
    pub wrench_qp: WrenchQpParams,
    /// E_sp's controller model (read when `w_spring` > 0).
    #[serde(default)]
    pub spring: SpringSettings,
}

impl Default for EnergyConfig {
    fn default() -> Self {
        EnergyConfig {
            weights: EnergyWeights::default(),
            separation_threshold: 0.02,
            div_alpha: 50.0,
            div_beta: -1.0,
            gravity_threshold: 1.0,
            penetration: PenetrationModel::default(),
            object_geometry: ObjectGeometry::default(),
            fc_form: FcForm::default(),
            vew_form: VewForm::default(),
            gram_regularization: 1e-9,
            bimpen_margin: 0.0,
            hand_points: 256,
            hand_in_object: false,
            uncertain_margin: 0.0,
            convex_fc: ConvexFcParams::default(),
            wrench_qp: WrenchQpParams::default(),
            spring: SpringSettings::default(),
        }
    }
}

/// Errors of reading or checking a configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not a valid configuration (syntax, unknown key, wrong type).
    #[error("{file}: {message}")]
    Parse {
        /// The file (or `<string>`).
        file: String,
        /// serde_json's message, naming the key and position.
        message: String,
    },
    /// A value is out of its domain.
    #[error("{file}: {message}")]
    Invalid {
        /// The file (or `<string>`).
        file: String,
        /// What is wrong.
        message: String,
    },
}

impl EnergyConfig {
    /// Parses a JSON configuration; missing keys take their defaults, unknown keys are
    /// an error naming the key. `file` is only used in messages.
    pub fn from_json_str(text: &str, file: &str) -> Result<EnergyConfig, ConfigError> {
        let c: EnergyConfig = serde_json::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.into(),
            message: e.to_string(),
        })?;
        c.validate().map_err(|message| ConfigError::Invalid {
            file: file.into(),
            message,
        })?;
        Ok(c)
    }

    /// Reads a JSON configuration file (see [`EnergyConfig::from_json_str`]).
    pub fn load(path: &Path) -> Result<EnergyConfig, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: file.clone(),
            source,
        })?;
        EnergyConfig::from_json_str(&text, &file)
    }

    /// Pretty JSON of every field (what is written next to results).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("the config serialises")
    }

    /// Checks domains: finite weights and parameters, non-negative thresholds.
    pub fn validate(&self) -> Result<(), String> {
        let w = &self.weights;
        let weights = Term::ALL.map(|t| (t.weight_key(), t.weight(w)));
        let named = weights.into_iter().chain([
            ("div_alpha", self.div_alpha),
            ("div_beta", self.div_beta),
            ("gravity_threshold", self.gravity_threshold),
        ]);
        for (name, v) in named {
            if !v.is_finite() {
                return Err(format!("{name} must be finite, got {v}"));
            }
        }
        for (name, v) in [
            ("separation_threshold", self.separation_threshold),
            ("gram_regularization", self.gram_regularization),
            ("bimpen_margin", self.bimpen_margin),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be finite and non-negative, got {v}"));
            }
        }
        if !(self.uncertain_margin.is_finite() && self.uncertain_margin >= 0.0) {
            return Err(format!(
                "uncertain_margin must be a finite number of standard deviations ≥ 0, got {}",
                self.uncertain_margin
            ));
        }
        if self.uncertain_margin > 0.0 && !self.hand_in_object {
            return Err(format!(
                "uncertain_margin {} acts on the hand's surface points against the object, which only hand_in_object checks: set \"hand_in_object\": true as well (or uncertain_margin 0)",
                self.uncertain_margin
            ));
        }
        self.wrench_qp.check()?;
        let (fc, sp) = (&self.convex_fc, &self.spring);
        if !(fc.mu.is_finite() && fc.mu >= 0.0) {
            return Err(format!(
                "convex_fc.mu must be a finite friction coefficient ≥ 0, got {}",
                fc.mu
            ));
        }
        if !(fc.f_min.is_finite() && fc.f_min > 0.0) {
            return Err(format!(
                "convex_fc.f_min must be a positive force in newtons, got {}",
                fc.f_min
            ));
        }
        if !(sp.mu.is_finite() && sp.mu >= 0.0) {
            return Err(format!(
                "spring.mu must be a finite friction coefficient ≥ 0, got {}",
                sp.mu
            ));
        }
        for (name, v) in [
            ("spring.squeeze_depth", sp.squeeze_depth),
            ("spring.base_gain", sp.base_gain),
            ("spring.max_log_gain", sp.max_log_gain),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be finite and positive, got {v}"));
            }
        }
        Ok(())
    }
}

/// Named presets any run can select.
///
/// The four energy variants differ only in weights. `Left`, `Right` and `Uni2bim` are
/// optimiser modes (the paper's single-hand rows) with the baseline weights but E_vew
/// (w_vew 0: it is not defined for one hand's four contacts); what they
/// optimise is `crate::optimize::optimize_variant`'s (one hand under
/// [`crate::energy::BimanualEnergy::with_active`], or two single-hand runs joined).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// The proposal's default table.
    Baseline,
    /// Baseline + w_contact_sep 5.
    Sep,
    /// Baseline + w_gravity_support 10, w_vertical_stability 20.
    Gravity,
    /// `sep` and `gravity` together.
    All,
    /// Baseline + w_vertical_stability 20 alone (no gravity support): the term the seed
    /// team's sweeps found to help under the paper's protocol (results/sweeps/).
    Stability,
    /// Only the left hand is optimised and validated (baseline weights, w_vew 0).
    Left,
    /// Only the right hand is optimised and validated (baseline weights, w_vew 0).
    Right,
    /// Two independently optimised single-hand grasps put together, then
    /// checked as one bimanual grasp (baseline weights, w_vew 0).
    Uni2bim,
    /// SpringGrasp's convex force-closure metric in place of the DexGraspNet E_fc
    /// ([`FcForm::Convex`], w_fc 1).
    Convex,
    /// Baseline + E_sp (w_spring [`SPRING_WEIGHT`]) with the controller gains optimised.
    Spring,
    /// Baseline + E_uncer (w_uncer [`UNCER_WEIGHT`]): prefer contacts where the shape was
    /// seen. Only differs from `baseline` on shapes with a variance (`run --observe`).
    Uncer,
    /// Both hands sampled by the diffusion model (`crate::diffusion`) and polished by a
    /// few iterations of the annealer under the baseline energy.
    Diffusion,
    /// BODex's force-closure QP in place of the DexGraspNet E_fc ([`FcForm::WrenchQp`],
    /// w_fc [`WRENCH_QP_WEIGHT`]): contacts whose forces, in cones of μ 0.1, resist a push
    /// along each of the six axes.
    #[serde(rename = "wrench_qp")]
    WrenchQp,
}

/// w_fc of the `wrench_qp` variant (BODex weighs its QP energy by 100).
pub const WRENCH_QP_WEIGHT: f64 = 100.0;

/// w_spring of the `spring` variant: E_sp's 16 contact-state terms span about −2 (every
/// force inside its cone at both states) to +10 (forces far outside), against a baseline
/// total of 5–40 at the end of a run, so weight 1 lets it matter without swamping E_dis.
pub const SPRING_WEIGHT: f64 = 1.0;

/// w_uncer of the `uncer` variant. Of the weights swept on the DexYCB views runs (100, 500,
/// 5000; docs/partial_views.md, results/) none raised success; 500 is the largest at which E_uncer does not
/// dominate the energy (at 5000 it pulls the contacts off the fitted surface).
pub const UNCER_WEIGHT: f64 = 500.0;

impl Variant {
    /// Every variant, in declaration order.
    pub const ALL: [Variant; 13] = [
        Variant::Baseline,
        Variant::Sep,
        Variant::Gravity,
        Variant::All,
        Variant::Stability,
        Variant::Left,
        Variant::Right,
        Variant::Uni2bim,
        Variant::Convex,
        Variant::Spring,
        Variant::Uncer,
        Variant::Diffusion,
        Variant::WrenchQp,
    ];

    /// The rows of the BimanGrasp tables and ours, and BODex's QP (what `pipeline run` runs
    /// by default).
    pub const PAPER: [Variant; 10] = [
        Variant::Baseline,
        Variant::Sep,
        Variant::Gravity,
        Variant::All,
        Variant::Stability,
        Variant::Left,
        Variant::Right,
        Variant::Uni2bim,
        Variant::Diffusion,
        Variant::WrenchQp,
    ];

    /// The lowercase name (`baseline`, `sep`, …).
    pub fn name(self) -> &'static str {
        match self {
            Variant::Baseline => "baseline",
            Variant::Sep => "sep",
            Variant::Gravity => "gravity",
            Variant::All => "all",
            Variant::Stability => "stability",
            Variant::Left => "left",
            Variant::Right => "right",
            Variant::Uni2bim => "uni2bim",
            Variant::Convex => "convex",
            Variant::Spring => "spring",
            Variant::Uncer => "uncer",
            Variant::Diffusion => "diffusion",
            Variant::WrenchQp => "wrench_qp",
        }
    }

    /// The energy configuration of this variant (defaults plus its weight changes).
    pub fn config(self) -> EnergyConfig {
        let mut c = EnergyConfig::default();
        let w = &mut c.weights;
        if matches!(self, Variant::Sep | Variant::All) {
            w.w_contact_sep = 5.0;
        }
        if matches!(self, Variant::Gravity | Variant::All) {
            w.w_gravity_support = 10.0;
            w.w_vertical_stability = 20.0;
        }
        if self == Variant::Stability {
            w.w_vertical_stability = 20.0;
        }
        if matches!(self, Variant::Left | Variant::Right | Variant::Uni2bim) {
            // One hand's 4 contacts give a 6×4 grasp matrix: det GGᵀ is 0, so E_vew is only
            // its regularisation constant, and its gradient pulled the annealer away from
            // force closure (left at ρ = 500 under bimangrasp: 15.8 → 23.2 %, median E_fc
            // 2.26 → 1.10; docs/results.md). DexGraspNet's one-hand energy has no E_vew.
            w.w_vew = 0.0;
        }
        match self {
            Variant::Convex => c.fc_form = FcForm::Convex,
            Variant::WrenchQp => {
                c.fc_form = FcForm::WrenchQp;
                c.weights.w_fc = WRENCH_QP_WEIGHT;
            }
            Variant::Spring => c.weights.w_spring = SPRING_WEIGHT,
            Variant::Uncer => c.weights.w_uncer = UNCER_WEIGHT,
            _ => {}
        }
        c
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Variant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown variant {s:?} (expected one of {})",
                    Variant::ALL.map(|v| v.name()).join(", ")
                )
            })
    }
}

/// Whether a setting is at its "off" value 0 (so that configs written before it existed,
/// and results made with it off, serialise unchanged).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_default_wrench_qp(p: &WrenchQpParams) -> bool {
    *p == WrenchQpParams::default()
}
