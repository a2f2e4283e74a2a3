//! The config file that `--config` takes in `pipeline run` and `pipeline optimize`:
//! `{"energy": {"<variant>": <energy config>, ...}, "validation": <validation config>,
//! "partial": <partial settings>, "schedule": <annealing schedule>}`, every part optional,
//! unknown keys refused. Read and
//! checked whole before any work ([`RunConfig::load`], [`RunConfig::energies`]), so a bad
//! value is a usage error naming its key, not a failure of every object.
use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;
use serde::Deserialize;

use crate::energy::{EnergyConfig, Variant};
use crate::optimize::Schedule;
use crate::partial::PartialSettings;
use crate::validate::ValidationConfig;

/// A `--config` file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Energy configs by variant name; a variant not named keeps its own weights.
    #[serde(default)]
    pub energy: BTreeMap<String, EnergyConfig>,
    /// Replaces the protocol's validation defaults.
    pub validation: Option<ValidationConfig>,
    /// Partial-view settings (sensor, GPIS, `grid_voxel`).
    pub partial: Option<PartialSettings>,
    /// The annealing schedule (temperature, step size, RMSProp constants) of every
    /// variant; keys left out keep their defaults.
    pub schedule: Option<Schedule>,
}

impl RunConfig {
    /// Reads a config file (the parts are checked by [`RunConfig::energies`] and the callers).
    pub fn load(path: &Path) -> anyhow::Result<RunConfig> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("run config {}", path.display()))
    }

    /// Whether `path` holds this format (a JSON object with an `energy`, `validation`,
    /// `partial` or `schedule` key) rather than a bare energy config, which `pipeline optimize` also reads.
    pub fn is_run_config(path: &Path) -> anyhow::Result<bool> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let value: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        Ok(value
            .as_object()
            .is_some_and(|o| Self::KEYS.iter().any(|k| o.contains_key(*k))))
    }

    /// The top-level keys of the format, the fields of [`RunConfig`] (a test checks the two
    /// agree).
    pub const KEYS: [&'static str; 4] = ["energy", "validation", "partial", "schedule"];

    /// The energy config of each of `variants`, in order: the file's, else the variant's
    /// own; each checked. Refuses a key that names none of `variants`, and a bad value,
    /// naming the key (`energy.<variant>`).
    pub fn energies(&self, variants: &[Variant]) -> anyhow::Result<Vec<EnergyConfig>> {
        for key in self.energy.keys() {
            if !variants.iter().any(|v| v.name() == key) {
                anyhow::bail!(
                    "run config: energy for `{key}`, which is not a variant of this run ({})",
                    variants
                        .iter()
                        .map(|v| v.name())
                        .collect::<Vec<_>>()
                        .join(",")
                );
            }
        }
        variants
            .iter()
            .map(|v| {
                let config = self
                    .energy
                    .get(v.name())
                    .cloned()
                    .unwrap_or_else(|| v.config());
                config
                    .validate()
                    .map_err(|e| anyhow::anyhow!("run config: energy.{}: {e}", v.name()))?;
                Ok(config)
            })
            .collect()
    }

    /// Puts the file's schedule, if any, into `settings`, checked (a bad value is a usage
    /// error naming its key).
    pub fn apply_schedule(
        &self,
        settings: &mut crate::optimize::OptimizeSettings,
    ) -> anyhow::Result<()> {
        if let Some(schedule) = self.schedule {
            schedule
                .check()
                .map_err(|e| anyhow::anyhow!("run config: {e}"))?;
            settings.schedule = schedule;
        }
        Ok(())
    }

    /// Checks the partial-view part, if any (sensor, GPIS, grid spacing), naming the key.
    pub fn check_partial(&self) -> anyhow::Result<()> {
        let Some(p) = &self.partial else {
            return Ok(());
        };
        p.sensor
            .check()
            .map_err(|e| anyhow::anyhow!("run config: partial.sensor: {e}"))?;
        p.gpis
            .check()
            .map_err(|e| anyhow::anyhow!("run config: partial.gpis: {e}"))?;
        if let Some(v) = p.grid_voxel {
            if !(v > 0.0 && v.is_finite()) {
                anyhow::bail!("run config: partial.grid_voxel must be a positive node spacing in metres (2–4 mm suits hand-sized objects), got {v}");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::RunConfig;

    /// `KEYS` (what `is_run_config` looks for) names exactly the struct's fields: serde's
    /// refusal of an unknown key lists the fields it expected.
    #[test]
    fn the_listed_keys_are_the_fields() {
        let err = serde_json::from_str::<RunConfig>(r#"{"no_such_key": 1}"#)
            .unwrap_err()
            .to_string();
        let listed: Vec<&str> = err.split('`').skip(3).step_by(2).collect();
        assert_eq!(listed, RunConfig::KEYS, "{err}");
    }
}
