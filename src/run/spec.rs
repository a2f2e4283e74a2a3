//! The run spec, `run.json`: everything that decides a run's results ([`RunSpec`]), its
//! objects ([`RunObject`]), what the planner saw ([`PlannedOn`]), and the rules a spec
//! must keep ([`RunSpec::check`], errors [`SpecError`], which name no command-line flag).
use serde::{Deserialize, Serialize};

use crate::energy::{EnergyConfig, Variant};
use crate::object::{Scaling, Units};
use crate::optimize::OptimizeSettings;
use crate::partial::PartialSettings;
use crate::validate::{Protocol, ValidationConfig};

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

    /// The rules of a valid spec, checked before any work: at least one variant, an energy
    /// config for each, 1 to 3 views to plan from, positive finite densities, each protocol
    /// validated once, and optimiser and validation settings in range.
    pub fn check(&self) -> Result<(), SpecError> {
        if self.variants.is_empty() {
            return Err(SpecError::NoVariants);
        }
        if self.energy.len() != self.variants.len() {
            return Err(SpecError::EnergyCount {
                variants: self.variants.len(),
                energies: self.energy.len(),
            });
        }
        if let Some(&bad) = self.observe.iter().find(|k| !(1..=3).contains(*k)) {
            return Err(SpecError::Views(bad));
        }
        if let Some(&bad) = self
            .densities
            .iter()
            .find(|r| !(**r > 0.0 && r.is_finite()))
        {
            return Err(SpecError::Density(bad));
        }
        let validations = self.validations();
        for (i, v) in validations.iter().enumerate() {
            if validations[..i].iter().any(|w| w.protocol == v.protocol) {
                return Err(SpecError::ProtocolTwice(v.protocol));
            }
            v.check().map_err(|message| SpecError::Validation {
                protocol: v.protocol,
                message,
            })?;
        }
        self.optimize.schedule.check().map_err(SpecError::Schedule)
    }
}

/// Why a [`RunSpec`] is not a valid one ([`RunSpec::check`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    /// No variant to run.
    #[error("the run names no variant")]
    NoVariants,
    /// The energy configs do not go one to a variant.
    #[error("the run has {energies} energy configs for {variants} variants")]
    EnergyCount { variants: usize, energies: usize },
    /// A number of views outside 1 to 3.
    #[error("a run plans from 1 to 3 observed views, not {0}")]
    Views(usize),
    /// A density that is not a positive number.
    #[error("object densities are positive numbers of kg/m³, not {0}")]
    Density(f64),
    /// One protocol asked for twice.
    #[error("the run validates under {0} twice")]
    ProtocolTwice(Protocol),
    /// A validation setting out of range.
    #[error("validation under {protocol}: {message}")]
    Validation { protocol: Protocol, message: String },
    /// An annealing schedule setting out of range.
    #[error("optimiser: {0}")]
    Schedule(String),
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
