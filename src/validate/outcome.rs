//! What validation finds: per grasp × density × test, and why a grasp failed.
use serde::{Deserialize, Serialize};

/// Why a grasp failed at a density. Patterns A–D are the proposal's; the first that applies in
/// this order is reported: unstable, penetration (the gate), inter-hand penetration,
/// self-penetration, no contact, slipped.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "pattern", content = "detail")]
pub enum FailurePattern {
    /// (A) Hand–object penetration deeper than the gate at the grasp pose: not simulated.
    Penetration,
    /// (B) Penetration between links of one hand deeper than `self_gate` (not simulated),
    /// or, for a simulated grasp that failed, deeper than `pattern_depth`.
    SelfPenetration,
    /// (C) Penetration between the two hands deeper than `inter_hand_gate` (not
    /// simulated), or, for a simulated grasp that failed, deeper than `pattern_depth`.
    InterHandPenetration,
    /// (D) No hand touches the object after the squeeze stage.
    NoContact,
    /// The object moved or turned too far, or lost contact, in the named test(s).
    Slipped(String),
    /// The simulation diverged (NaN, huge accelerations); the reason says where.
    Unstable(String),
}

impl FailurePattern {
    /// Every pattern's name, in report order.
    pub const NAMES: [&'static str; 6] = [
        "penetration",
        "self_penetration",
        "inter_hand_penetration",
        "no_contact",
        "slipped",
        "unstable",
    ];

    /// The pattern's name (one of [`FailurePattern::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            FailurePattern::Penetration => "penetration",
            FailurePattern::SelfPenetration => "self_penetration",
            FailurePattern::InterHandPenetration => "inter_hand_penetration",
            FailurePattern::NoContact => "no_contact",
            FailurePattern::Slipped(_) => "slipped",
            FailurePattern::Unstable(_) => "unstable",
        }
    }

    /// Name plus detail, e.g. `slipped:-z`, for one CSV cell.
    pub fn label(&self) -> String {
        match self {
            FailurePattern::Slipped(d) | FailurePattern::Unstable(d) => {
                format!("{}:{d}", self.name())
            }
            _ => self.name().to_string(),
        }
    }
}

/// Deepest penetrations at the grasp pose, m (0 when nothing overlaps).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PenetrationDepths {
    /// Hand geoms into the object's convex pieces.
    pub hand_object: f64,
    /// Between links of the same hand.
    pub self_collision: f64,
    /// Between the two hands.
    pub inter_hand: f64,
    /// Hand–object contacts at the grasp pose.
    pub contacts: usize,
}

/// One hold test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TestOutcome {
    /// Test name (`-z`, `+x`, ..., `gravity`).
    pub test: String,
    pub passed: bool,
    /// Object displacement from its planned position at the end, m.
    pub displacement: f64,
    /// Object rotation from its planned orientation at the end, degrees.
    pub rotation_deg: f64,
    /// Hand–object contacts at the end.
    pub contacts: usize,
    /// Simulated hold time, s (shorter than the hold when stopped early).
    pub seconds: f64,
    /// Stopped because the object was clearly lost.
    pub stopped_early: bool,
    /// Set when the simulation diverged.
    pub unstable: Option<String>,
}

/// Why a density outcome has no force-closure value.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "reason", content = "detail")]
pub enum FcMissing {
    /// Rejected by the penetration gate: never simulated, so there is no post-squeeze state.
    Gated,
    /// The simulation diverged while the hand closed: no post-squeeze state to measure.
    Diverged,
    /// Fewer than two hand–object contacts after the squeeze: no force closure is possible
    /// and the value (at least F_min) would say nothing more.
    FewContacts,
    /// The conic solver stopped without a solution; its message.
    Solver(String),
}

impl FcMissing {
    /// Every reason's name, in report order.
    pub const NAMES: [&'static str; 4] = ["gated", "diverged", "few_contacts", "solver"];

    /// The reason's name (one of [`FcMissing::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            FcMissing::Gated => "gated",
            FcMissing::Diverged => "diverged",
            FcMissing::FewContacts => "few_contacts",
            FcMissing::Solver(_) => "solver",
        }
    }
}

/// SpringGrasp's convex force-closure metric of one grasp at one density, from MuJoCo's
/// hand–object contacts at the post-squeeze state (the state every hold test starts from):
/// E_fc = min ‖Σ f_i‖ + ‖Σ p_i × f_i‖ over forces in the friction cones that push at least
/// F_min (`energy::terms::convex_fc`). 0 means the contacts can hold the object in
/// equilibrium with every contact pressing; larger is further from force closure.
/// Independent of the optimiser's energy: it sees only where MuJoCo's contacts are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvexFcOutcome {
    /// E_fc in N (+ N·m) at the config's F_min; values below 1e-6·F_min (the solver's
    /// noise) are stored as 0. None when it could not be computed: `missing` says why.
    pub value: Option<f64>,
    /// Why `value` is None.
    pub missing: Option<FcMissing>,
    /// Hand–object contacts MuJoCo reported at that state.
    pub contacts: usize,
    /// Contacts the metric used: one per touching hand geom, capped at `max_contacts`.
    pub used: usize,
    /// The friction coefficient of the cones: `convex_fc.mu` of the config, or by default
    /// the sliding friction MuJoCo applies at these contacts (the larger of the hand's and
    /// the object's; 0 when there is no contact to read it from).
    pub mu: f64,
    /// The least friction at which the same contacts reach force closure (see
    /// [`ClosureMu`]): a score that still orders grasps where `value` is 0 for almost all
    /// of them (at μ = 3). None where `value` is None, and in files written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closure_mu: Option<ClosureMu>,
}

/// The smallest friction coefficient in [0, μ] (μ of the cones, [`ConvexFcOutcome::mu`])
/// at which a grasp's contacts reach force closure, found by bisection on the metric's
/// value to μ/2⁸ (the metric can only fall as the cones widen).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClosureMu {
    /// Closure from this μ on (the upper end of the last bisection interval).
    At(f64),
    /// No closure even at this μ, the cones' own (`value` > 0).
    Above(f64),
}

impl ClosureMu {
    /// A score for ranking, lower is better: the μ, or (for `Above`) infinity, so that
    /// every grasp that reaches closure ranks before every grasp that does not.
    pub fn score(&self) -> f64 {
        match *self {
            ClosureMu::At(mu) => mu,
            ClosureMu::Above(_) => f64::INFINITY,
        }
    }
}

impl ConvexFcOutcome {
    /// No value, for `reason`.
    pub fn missing(reason: FcMissing) -> Self {
        ConvexFcOutcome {
            value: None,
            missing: Some(reason),
            contacts: 0,
            used: 0,
            mu: 0.0,
            closure_mu: None,
        }
    }
}

/// One grasp at one density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DensityOutcome {
    /// kg/m³.
    pub density: f64,
    /// Object mass at this density, kg.
    pub mass: f64,
    /// Every test passed.
    pub success: bool,
    /// Why it failed (None on success).
    pub failure: Option<FailurePattern>,
    /// Object displacement after the grasp and squeeze stages (before any load), m.
    pub stage_displacement: f64,
    /// Hand–object contacts after the squeeze stage.
    pub stage_contacts: usize,
    /// The hold tests (empty when the grasp was rejected by the gate or diverged in the stages).
    pub tests: Vec<TestOutcome>,
    /// The convex force-closure metric at the post-squeeze state. None: not recorded (a
    /// file written before the metric existed, or the metric switched off in the config).
    #[serde(default)]
    pub convex_fc: Option<ConvexFcOutcome>,
}

/// Which penetration gate rejected a grasp at its grasp pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gate {
    /// Hand–object penetration deeper than `penetration.gate`.
    HandObject,
    /// The two hands overlap deeper than `penetration.inter_hand_gate`.
    InterHand,
    /// Links of one hand overlap deeper than `penetration.self_gate`.
    SelfCollision,
}

impl Gate {
    /// The failure pattern a grasp rejected by this gate gets.
    pub fn pattern(self) -> FailurePattern {
        match self {
            Gate::HandObject => FailurePattern::Penetration,
            Gate::InterHand => FailurePattern::InterHandPenetration,
            Gate::SelfCollision => FailurePattern::SelfPenetration,
        }
    }
}

/// One grasp at every density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspOutcome {
    /// The grasp's index in its file.
    pub index: usize,
    pub penetration: PenetrationDepths,
    /// Rejected by a penetration gate (not simulated).
    pub gated: bool,
    /// The gate that rejected it, checked in this order: hand–object, inter-hand, self.
    /// None when not gated, or in files written before the hand–hand gates (whose gated
    /// grasps were all hand–object).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate: Option<Gate>,
    /// One entry per density, in the order asked for.
    pub densities: Vec<DensityOutcome>,
}

impl GraspOutcome {
    /// The outcome at `density`, if it was validated at it.
    pub fn at(&self, density: f64) -> Option<&DensityOutcome> {
        self.densities.iter().find(|d| d.density == density)
    }
}

/// Every grasp of one object validated: what `<object>/validation.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectValidation {
    pub object: String,
    /// kg/m³, in the order of each grasp's `densities`.
    pub densities: Vec<f64>,
    /// Object mass at each density, kg.
    pub masses: Vec<f64>,
    /// Names of the hold tests.
    pub tests: Vec<String>,
    pub grasps: Vec<GraspOutcome>,
    /// Wall-clock seconds of the validation.
    pub seconds: f64,
}

/// Header of [`tests_csv`].
pub const TESTS_CSV_HEADER: &str = "object,grasp,density,test,passed,displacement_m,rotation_deg,contacts,seconds,stopped_early,unstable,grasp_success,failure,pen_hand_object_m,pen_self_m,pen_inter_hand_m,convex_fc,convex_fc_missing";

/// One row per grasp × density × test (a gated or diverged grasp has one row with test `-`).
/// The columns after `grasp_success` are per grasp × density (or per grasp), repeated on
/// each of its tests' rows: the failure pattern, the penetration depths and the convex
/// force-closure metric (`convex_fc`, empty when missing; `convex_fc_missing` then names
/// the reason, or `not_recorded` when the metric was off). Written with the csv crate, so
/// an object named `a,b` or with a quote is one quoted field.
pub fn tests_csv(object: &str, outcomes: &[GraspOutcome], with_header: bool) -> String {
    let mut records: Vec<Vec<String>> = Vec::new();
    if with_header {
        records.push(TESTS_CSV_HEADER.split(',').map(String::from).collect());
    }
    for g in outcomes {
        let p = &g.penetration;
        for d in &g.densities {
            // Failure labels and instability notes stay one plain field (`;` for `,`), as before.
            let failure = d
                .failure
                .as_ref()
                .map(|f| f.label())
                .unwrap_or_default()
                .replace(',', ";");
            let (fc, fc_missing) = match &d.convex_fc {
                Some(ConvexFcOutcome { value: Some(v), .. }) => (format!("{v:.6}"), ""),
                Some(ConvexFcOutcome {
                    missing: Some(m), ..
                }) => (String::new(), m.name()),
                Some(_) => (String::new(), ""),
                None => (String::new(), "not_recorded"),
            };
            let tail = [
                d.success.to_string(),
                failure,
                format!("{:.6}", p.hand_object),
                format!("{:.6}", p.self_collision),
                format!("{:.6}", p.inter_hand),
                fc,
                fc_missing.to_string(),
            ];
            let head = [
                object.to_string(),
                g.index.to_string(),
                d.density.to_string(),
            ];
            if d.tests.is_empty() {
                let untested = ["-", "false", "", "", "", "", "", ""].map(String::from);
                records.push(
                    head.iter()
                        .cloned()
                        .chain(untested)
                        .chain(tail.iter().cloned())
                        .collect(),
                );
            }
            for t in &d.tests {
                let test = [
                    t.test.clone(),
                    t.passed.to_string(),
                    format!("{:.6}", t.displacement),
                    format!("{:.3}", t.rotation_deg),
                    t.contacts.to_string(),
                    format!("{:.3}", t.seconds),
                    t.stopped_early.to_string(),
                    t.unstable.as_deref().unwrap_or("").replace(',', ";"),
                ];
                records.push(
                    head.iter()
                        .cloned()
                        .chain(test)
                        .chain(tail.iter().cloned())
                        .collect(),
                );
            }
        }
    }
    crate::files::csv_text(records)
}

/// Header of [`motion_csv`].
pub const MOTION_CSV_HEADER: &str = "object,grasp,density,test,seconds,displacement_m,rotation_deg,speed_m_s,angular_speed_deg_s,contacts";

/// One row per motion sample (`pipeline validate --motion`): the object's displacement,
/// rotation, speeds and hand contacts every 10 steps of every hold test and at its end.
pub fn motion_csv(object: &str, samples: &[super::MotionSample]) -> String {
    let mut records: Vec<Vec<String>> =
        vec![MOTION_CSV_HEADER.split(',').map(String::from).collect()];
    for m in samples {
        records.push(vec![
            object.to_string(),
            m.grasp.to_string(),
            m.density.to_string(),
            m.test.to_string(),
            format!("{:.3}", m.seconds),
            format!("{:.6}", m.displacement),
            format!("{:.3}", m.rotation_deg),
            format!("{:.6}", m.speed),
            format!("{:.3}", m.angular_speed_deg),
            m.contacts.to_string(),
        ]);
    }
    crate::files::csv_text(records)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome() -> GraspOutcome {
        let test = TestOutcome {
            test: "+x".into(),
            passed: false,
            displacement: 0.07,
            rotation_deg: 3.0,
            contacts: 2,
            seconds: 2.0,
            stopped_early: true,
            unstable: Some("nan, qacc".into()),
        };
        let density = DensityOutcome {
            density: 500.0,
            mass: 0.5,
            success: false,
            failure: Some(FailurePattern::Slipped("+x, -z".into())),
            stage_displacement: 0.0,
            stage_contacts: 3,
            tests: vec![test],
            convex_fc: None,
        };
        GraspOutcome {
            index: 4,
            penetration: PenetrationDepths::default(),
            gated: false,
            gate: None,
            densities: vec![density],
        }
    }

    #[test]
    fn tests_csv_quotes_an_object_name_with_a_comma_or_a_quote_and_reads_back() {
        let plain = tests_csv("box", &[outcome()], true);
        let expected_row = "box,4,500,+x,false,0.070000,3.000,2,2.000,true,nan; qacc,false,slipped:+x; -z,0.000000,0.000000,0.000000,,not_recorded";
        assert_eq!(
            plain,
            format!("{TESTS_CSV_HEADER}\n{expected_row}\n"),
            "an ordinary name is written as before"
        );
        for name in ["a,b", "say \"cheese\"", "two\nlines"] {
            let text = tests_csv(name, &[outcome()], true);
            assert!(
                text.contains(&format!("\"{}\",4,", name.replace('"', "\"\""))),
                "{name} is one quoted field:\n{text}"
            );
            let mut reader = csv::Reader::from_reader(text.as_bytes());
            let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
            assert_eq!(rows.len(), 1);
            assert_eq!(
                rows[0].len(),
                TESTS_CSV_HEADER.split(',').count(),
                "as many fields as the header"
            );
            assert_eq!(&rows[0][0], name);
            assert_eq!(&rows[0][12], "slipped:+x; -z");
        }
    }
}
