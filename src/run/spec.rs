//! The run spec, `run.json`: everything that decides a run's results ([`RunSpec`]), its
//! objects ([`RunObject`]), what the planner saw ([`PlannedOn`]), and the rules a spec
//! must keep ([`RunSpec::check`], errors [`SpecError`]).
use serde::{Deserialize, Serialize};

use crate::energy::{EnergyConfig, Variant};
use crate::object::{Scaling, Units};
use crate::optimize::OptimizeSettings;
use crate::partial::PartialSettings;
use crate::validate::ValidationConfig;

/// One object of a run: its name in tables and how to load it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunObject {
    pub name: String,
    /// A mesh path or `embedded:<name>`.
    pub input: String,
}

/// Everything that decides a run's results (not the thread count: results do not depend on it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// `dualgrasp <version>`.
    pub program: String,
    /// `--objects` as given (`embedded` for the default objects).
    pub objects_arg: String,
    pub objects: Vec<RunObject>,
    pub scaling: Scaling,
    pub units: Units,
    pub variants: Vec<Variant>,
    /// Optimiser settings (batch, iterations, seed, schedule); `threads` is stored as 0.
    pub optimize: OptimizeSettings,
    /// The energy config per variant, in `variants` order.
    pub energy: Vec<EnergyConfig>,
    /// Whether grasps are validated in MuJoCo.
    pub validate: bool,
    /// Object densities of the validation, kg/m³.
    pub densities: Vec<f64>,
    /// The validation under the first protocol asked for.
    pub validation: ValidationConfig,
    /// The validations under the further protocols, in the order asked for (each a
    /// different protocol; absent from single-protocol runs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub more_validations: Vec<ValidationConfig>,
    /// Numbers of views to plan from besides the full mesh (`--observe 1,2,3`): the
    /// planner sees a GPIS fitted to a partial point cloud; validation uses the true mesh.
    #[serde(default)]
    pub observe: Vec<usize>,
    /// Sensor and GPIS settings of those observations.
    #[serde(default)]
    pub partial: PartialSettings,
    /// How the `diffusion` variant samples (absent when it is not run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diffusion: Option<DiffusionSettings>,
}

/// How a run samples the `diffusion` variant (`run.json`; the sampler is
/// `crate::diffusion`, which re-exports this).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiffusionSettings {
    /// The model folder.
    pub model: String,
    /// SHA-256 of its weights: a resumed run refuses another model.
    pub weights_sha256: String,
    /// DDIM steps per sample.
    pub steps: usize,
    /// Annealer iterations of the polish.
    pub polish_iters: u32,
}

/// What the planner saw of the object: the grasps of a cell were planned on this.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannedOn {
    /// The full mesh (signed-distance grid).
    Full,
    /// A GPIS fitted to this many observed views.
    Views(usize),
}

impl PlannedOn {
    /// The folder name of a variant's cells under this condition: `baseline`,
    /// `baseline-3views`.
    pub fn folder(self, variant: Variant) -> String {
        match self {
            PlannedOn::Full => variant.to_string(),
            PlannedOn::Views(k) => format!("{variant}-{k}views"),
        }
    }

    /// `full mesh`, `1 view`, `3 views`.
    pub fn label(self) -> String {
        match self {
            PlannedOn::Full => "full mesh".into(),
            PlannedOn::Views(1) => "1 view".into(),
            PlannedOn::Views(k) => format!("{k} views"),
        }
    }
}

impl RunSpec {
    /// Every validation of the run: `validation`, then `more_validations`.
    pub fn validations(&self) -> Vec<&ValidationConfig> {
        std::iter::once(&self.validation)
            .chain(&self.more_validations)
            .collect()
    }

    /// The full mesh, then each number of views asked for.
    pub fn conditions(&self) -> Vec<PlannedOn> {
        std::iter::once(PlannedOn::Full)
            .chain(self.observe.iter().map(|&k| PlannedOn::Views(k)))
            .collect()
    }
}

/// The first field in which two specs differ (for a clear resume error), if any.
pub fn spec_difference(a: &RunSpec, b: &RunSpec) -> Option<String> {
    let (va, vb) = (serde_json::to_value(a).ok()?, serde_json::to_value(b).ok()?);
    first_difference("", &va, &vb)
}

fn first_difference(path: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(&p, v, w) {
                            return Some(d);
                        }
                    }
                    None => return Some(p),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).map(|k| {
                if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                }
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(&format!("{path}[{i}]"), v, w)),
        _ if a == b => None,
        _ => Some(if path.is_empty() {
            "(root)".into()
        } else {
            path.to_string()
        }),
    }
}
