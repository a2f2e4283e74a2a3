//! A friction sweep on a run's grasps: the same grasps validated again at each friction
//! coefficient μ, at one density (the BimanGrasp paper's sweep: both hands, ρ = 2500,
//! μ = 0.5 … 3), under one of the run's protocols. Two readings of "friction μ"
//! ([`FrictionVary`]): the object's friction, the hands keeping the protocol's, combined as
//! PhysX does (the default, `<run>/friction/`), or every contact at μ
//! (`<run>/friction_contacts/`). Written as each cell and μ finishes (an interrupted sweep continues where it stopped; each μ's
//! config in `friction/validation.mu<μ>.json`), then its table, `friction.md` / `.csv` /
//! `.json`, with the paper's column beside ours.
use std::path::PathBuf;

use anyhow::Context as _;
use serde::{Deserialize, Serialize};

use crate::energy::Variant;
use crate::files::{csv_text, write_atomically};
use crate::object::ObjectOptions;
use crate::progress::{Progress, Stage, Update};
use crate::run::{Cell, RunDir, RunSpec};
use crate::tables::{paper_label, Rate};
use crate::validate::{tests_csv, validate_result, ObjectValidation, Protocol, ValidationConfig};

/// The paper's sweep (BimanGrasp, both hands, ρ = 2500): (μ, success %).
pub const PAPER_SWEEP: [(f64, f64); 6] = [
    (0.5, 45.40),
    (1.0, 47.04),
    (1.5, 49.32),
    (2.0, 51.14),
    (2.5, 52.44),
    (3.0, 54.03),
];
/// The density of the paper's sweep, kg/m³.
pub const PAPER_SWEEP_DENSITY: f64 = 2500.0;

/// What μ is the friction of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FrictionVary {
    /// The object's friction is μ; the hands keep the protocol's (3 under `bimangrasp`), and
    /// a hand–object contact runs at their mean, (3 + μ) / 2, PhysX's default combine rule
    /// (`PxCombineMode::eAVERAGE`). DexGraspNet's Isaac validator, which BimanGrasp's
    /// derives from, sets the hand's and the object's friction apart
    /// (`IsaacValidator(hand_friction=3., obj_friction=3.)`).
    #[default]
    Object,
    /// Every contact at μ: hands and object alike.
    Contacts,
}

impl FrictionVary {
    /// The option's value on the command line (and in `friction.json`).
    fn name(&self) -> &'static str {
        match self {
            FrictionVary::Object => "object",
            FrictionVary::Contacts => "contacts",
        }
    }

    /// Older `friction.json` files swept every contact.
    fn older() -> Self {
        FrictionVary::Contacts
    }

    /// What the table's text says μ is.
    fn describe(&self, hand: Option<f64>) -> String {
        match self {
            FrictionVary::Object => format!(
                "the object's sliding friction set to μ, the hands' kept at {}, and each hand–object contact at their mean (PhysX's default combine rule, as in the Isaac validator)",
                hand.map_or("the protocol's".to_string(), mu_text)
            ),
            FrictionVary::Contacts => "every contact's sliding friction set to μ".to_string(),
        }
    }
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct FrictionSettings {
    /// What μ is the friction of.
    pub vary: FrictionVary,
    /// Sliding friction coefficients, in order.
    pub mus: Vec<f64>,
    /// The density of every validation, kg/m³.
    pub density: f64,
    /// The run's variants to sweep.
    pub variants: Vec<Variant>,
    /// The run's protocol whose config is swept (None: its first).
    pub protocol: Option<Protocol>,
}

/// One variant's success at each μ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrictionRow {
    pub variant: String,
    pub label: String,
    /// Per μ of [`FrictionSweep::mus`]: successes over the grasps of the objects that ran.
    pub success: Vec<Rate>,
    /// Cells that could not be swept (not optimised, or failed), `<variant>/<object>: why`.
    pub missing: Vec<String>,
}

/// A sweep's table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrictionSweep {
    pub protocol: String,
    /// What μ was the friction of.
    #[serde(default = "FrictionVary::older")]
    pub vary: FrictionVary,
    /// The hands' friction while the object's was swept ([`FrictionVary::Object`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_friction: Option<f64>,
    pub density: f64,
    pub mus: Vec<f64>,
    pub rows: Vec<FrictionRow>,
    /// The paper's (μ, success %) at ρ = 2500, both hands.
    pub paper: Vec<(f64, f64)>,
}

/// `<run>/friction/` (the object's μ) or `<run>/friction_contacts/` (every contact's).
pub fn friction_dir(dir: &RunDir, vary: FrictionVary) -> PathBuf {
    dir.root.join(match vary {
        FrictionVary::Object => "friction",
        FrictionVary::Contacts => "friction_contacts",
    })
}

/// `1`, `0.5`, `2.5`: μ as written in file names.
fn mu_text(mu: f64) -> String {
    let s = format!("{mu}");
    s.trim_end_matches(".0").to_string()
}

/// The run's validation config of `protocol` (its first without one), with the friction
/// `vary` names at `mu`.
pub fn config_at(
    spec: &RunSpec,
    protocol: Option<Protocol>,
    vary: FrictionVary,
    mu: f64,
) -> anyhow::Result<ValidationConfig> {
    let base = match protocol {
        None => spec.validation.clone(),
        Some(p) => spec.validations().into_iter().find(|v| v.protocol == p).cloned().ok_or_else(|| {
            let known: Vec<String> = spec.validations().iter().map(|v| v.protocol.to_string()).collect();
            anyhow::anyhow!("the run was not validated under {p} (its protocols: {}); give one of those with --protocol", known.join(", "))
        })?,
    };
    let mut config = base;
    if vary == FrictionVary::Object {
        config.physics.hand_friction = Some(
            config
                .physics
                .hand_friction
                .unwrap_or(config.physics.friction[0]),
        );
        config.physics.friction_combine = crate::scene::FrictionCombine::Average;
    } else {
        config.physics.hand_friction = None;
    }
    config.physics.friction[0] = mu;
    // Every geom at the protocol's friction (the hand files' own 1.0 would win over a lower
    // μ otherwise).
    config.physics.friction_everywhere = true;
    config
        .check()
        .map_err(|e| anyhow::anyhow!("friction {mu}: {e}"))?;
    Ok(config)
}

/// Sweeps `settings` over the run in `dir`: for each variant, object and μ, validates the
/// cell's stored grasps (skipping a μ whose file is there), then writes the table. A cell
/// without grasps, or whose object cannot be loaded, is listed as missing and the sweep
/// goes on.
pub fn sweep(
    dir: &RunDir,
    settings: &FrictionSettings,
    threads: usize,
    cache_dir: Option<PathBuf>,
    progress: &dyn Progress,
) -> anyhow::Result<FrictionSweep> {
    let spec = dir.read_spec()?;
    if !spec.validate {
        anyhow::bail!("{} was not validated: a friction sweep validates a validated run's grasps again (run it with --validate)", dir.root.display());
    }
    if settings.mus.is_empty() {
        anyhow::bail!("no friction coefficient to sweep: give --mu with at least one value");
    }
    if let Some(bad) = settings.mus.iter().find(|m| !(**m >= 0.0 && m.is_finite())) {
        anyhow::bail!("--mu takes friction coefficients of zero or more, got {bad}");
    }
    if !(settings.density > 0.0 && settings.density.is_finite()) {
        anyhow::bail!(
            "--rho must be a positive density in kg/m³, got {}",
            settings.density
        );
    }
    if let Some(v) = settings
        .variants
        .iter()
        .find(|v| !spec.variants.contains(v))
    {
        anyhow::bail!(
            "the run has no variant {v} (its variants: {})",
            spec.variants
                .iter()
                .map(|v| v.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let configs: Vec<ValidationConfig> = settings
        .mus
        .iter()
        .map(|&mu| config_at(&spec, settings.protocol, settings.vary, mu))
        .collect::<anyhow::Result<_>>()?;
    let root = friction_dir(dir, settings.vary);
    std::fs::create_dir_all(&root).with_context(|| format!("cannot create {}", root.display()))?;
    // Each μ's validation config beside the results, so the folder says what it holds.
    for (mu, config) in settings.mus.iter().zip(&configs) {
        write_atomically(
            &root.join(format!("validation.mu{}.json", mu_text(*mu))),
            (serde_json::to_string_pretty(config)? + "\n").as_bytes(),
        )?;
    }
    let options = ObjectOptions {
        cache_dir,
        units: spec.units,
        ..ObjectOptions::default()
    };
    let cells: Vec<Cell> = crate::run::cells(&spec)
        .into_iter()
        .filter(|c| c.seen == crate::run::PlannedOn::Full && settings.variants.contains(&c.variant))
        .collect();
    let total = (cells.len() * configs.len()) as u64;
    let mut rows: Vec<FrictionRow> = settings
        .variants
        .iter()
        .map(|v| FrictionRow {
            variant: v.to_string(),
            label: paper_label(*v).to_string(),
            success: vec![Rate::default(); configs.len()],
            missing: Vec::new(),
        })
        .collect();
    for (n, cell) in cells.iter().enumerate() {
        let row = rows
            .iter_mut()
            .find(|r| r.variant == cell.variant.to_string())
            .expect("a row per variant");
        let folder = root.join(cell.folder()).join(&cell.object);
        progress.update(&Update {
            stage: Stage::Run,
            done: (n * configs.len()) as u64,
            total,
            message: &cell.name(),
        });
        match sweep_cell(
            dir, &spec, cell, &folder, settings, &configs, threads, &options, progress,
        ) {
            Ok(outcomes) => {
                for (k, v) in outcomes.iter().enumerate() {
                    row.success[k].count +=
                        v.grasps.iter().filter(|g| g.densities[0].success).count();
                    row.success[k].total += v.grasps.len();
                }
            }
            Err(err) => {
                progress.println(&format!("friction: {}: {err:#}", cell.name()));
                row.missing.push(format!("{}: {err:#}", cell.name()));
            }
        }
    }
    progress.update(&Update {
        stage: Stage::Run,
        done: total,
        total,
        message: "",
    });
    let table = FrictionSweep {
        protocol: configs[0].protocol.to_string(),
        vary: settings.vary,
        hand_friction: configs[0].physics.hand_friction,
        density: settings.density,
        mus: settings.mus.clone(),
        rows,
        paper: PAPER_SWEEP.to_vec(),
    };
    write_atomically(
        &root.join("friction.json"),
        (serde_json::to_string_pretty(&table)? + "\n").as_bytes(),
    )?;
    write_atomically(&root.join("friction.csv"), table.to_csv().as_bytes())?;
    write_atomically(&root.join("friction.md"), table.to_markdown().as_bytes())?;
    Ok(table)
}

/// One cell at every μ: each μ's `validation.mu<μ>.json` read back if there, else
/// validated and written (with its `tests.mu<μ>.csv`).
#[allow(clippy::too_many_arguments)]
fn sweep_cell(
    dir: &RunDir,
    spec: &RunSpec,
    cell: &Cell,
    folder: &std::path::Path,
    settings: &FrictionSettings,
    configs: &[ValidationConfig],
    threads: usize,
    options: &ObjectOptions,
    progress: &dyn Progress,
) -> anyhow::Result<Vec<ObjectValidation>> {
    let state = dir.cell_state(spec, cell);
    if let crate::run::CellState::Failed(msg) = state {
        anyhow::bail!("the run's cell failed: {msg}");
    }
    if !dir.grasps_path(&cell.folder(), &cell.object).is_file() {
        anyhow::bail!("not optimised yet: finish the run first (`pipeline run --resume`)");
    }
    let (result, _) = dir.read_cell(spec, &cell.folder(), &cell.object)?;
    let mut pieces = None;
    let mut out = Vec::with_capacity(configs.len());
    for (mu, config) in settings.mus.iter().zip(configs) {
        let path = folder.join(format!("validation.mu{}.json", mu_text(*mu)));
        if path.is_file() {
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            out.push(serde_json::from_str(&text).with_context(|| {
                format!(
                    "{} is damaged; delete it and run the sweep again",
                    path.display()
                )
            })?);
            continue;
        }
        if pieces.is_none() {
            pieces = Some(result.load_object(spec.scaling, spec.units, options)?.1);
        }
        let message = format!("{} / μ {}", cell.name(), mu_text(*mu));
        let (mut v, _) = validate_result(
            &result,
            &pieces.as_ref().expect("loaded").pieces,
            &[settings.density],
            config,
            threads,
            Some((progress, &message)),
            false,
        )?;
        v.seconds = 0.0;
        std::fs::create_dir_all(folder)
            .with_context(|| format!("cannot create {}", folder.display()))?;
        write_atomically(
            &folder.join(format!("tests.mu{}.csv", mu_text(*mu))),
            tests_csv(&cell.object, &v.grasps, true).as_bytes(),
        )?;
        write_atomically(&path, serde_json::to_string(&v)?.as_bytes())?;
        out.push(v);
    }
    Ok(out)
}

impl FrictionSweep {
    /// The paper's figure at `mu`, if it has one.
    fn paper_at(&self, mu: f64) -> Option<f64> {
        self.paper
            .iter()
            .find(|(m, _)| (m - mu).abs() < 1e-9)
            .map(|p| p.1)
    }

    /// `friction.md`: success per μ, the paper's column first.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "# Friction sweep\n\nThe same grasps validated under `{}` at ρ = {} kg/m³ with {} (`pipeline friction --vary {}`). Success % (successes/grasps) [95 % Wilson interval]. The paper's column: BimanGrasp, Both Hands, ρ = {} (its objects, Isaac Gym).\n\n",
            self.protocol,
            self.density,
            self.vary.describe(self.hand_friction),
            self.vary.name(),
            PAPER_SWEEP_DENSITY
        );
        s += "| μ | paper, Both Hands |";
        for r in &self.rows {
            s += &format!(" {} ({}) |", r.label, r.variant);
        }
        s += "\n|---|---|";
        s += &"---|".repeat(self.rows.len());
        s += "\n";
        for (k, mu) in self.mus.iter().enumerate() {
            s += &format!(
                "| {} | {} |",
                mu_text(*mu),
                self.paper_at(*mu)
                    .map_or("–".to_string(), |p| format!("{p:.2}"))
            );
            for r in &self.rows {
                let rate = r.success[k];
                s += &match rate.ci95() {
                    None => " – |".to_string(),
                    Some((lo, hi)) => format!(
                        " {:.1} % ({}/{}) [{lo:.1}, {hi:.1}] |",
                        rate.pct(),
                        rate.count,
                        rate.total
                    ),
                };
            }
            s += "\n";
        }
        if let (Some(first), Some(last)) = (self.mus.first(), self.mus.last()) {
            let rise: Vec<String> = self
                .rows
                .iter()
                .map(|r| {
                    format!(
                        "{} {:+.1}",
                        r.variant,
                        r.success.last().map_or(0.0, Rate::pct)
                            - r.success.first().map_or(0.0, Rate::pct)
                    )
                })
                .collect();
            let paper = match (self.paper_at(*first), self.paper_at(*last)) {
                (Some(a), Some(b)) => format!("; the paper's {:+.2}", b - a),
                _ => String::new(),
            };
            s += &format!(
                "\nRise from μ = {} to {}: {}{paper} points.\n",
                mu_text(*first),
                mu_text(*last),
                rise.join(", ")
            );
        }
        for r in &self.rows {
            if !r.missing.is_empty() {
                s += &format!("\nNot swept ({}): {}.\n", r.variant, r.missing.join("; "));
            }
        }
        s
    }

    /// `friction.csv`: `variant,mu,count,total,value` (value in percent), then the paper's
    /// rows as variant `paper`.
    pub fn to_csv(&self) -> String {
        let mut rows = vec![vec![
            "variant".to_string(),
            "mu".into(),
            "count".into(),
            "total".into(),
            "value".into(),
        ]];
        for r in &self.rows {
            for (k, mu) in self.mus.iter().enumerate() {
                let rate = r.success[k];
                rows.push(vec![
                    r.variant.clone(),
                    mu_text(*mu),
                    rate.count.to_string(),
                    rate.total.to_string(),
                    format!("{:.4}", rate.pct()),
                ]);
            }
        }
        for (mu, p) in &self.paper {
            rows.push(vec![
                "paper".into(),
                mu_text(*mu),
                String::new(),
                String::new(),
                format!("{p:.2}"),
            ]);
        }
        csv_text(rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mu_is_written_short_in_file_names() {
        assert_eq!(mu_text(1.0), "1");
        assert_eq!(mu_text(0.5), "0.5");
        assert_eq!(mu_text(2.5), "2.5");
        assert_eq!(mu_text(3.0), "3");
    }

    #[test]
    fn the_table_puts_the_papers_column_beside_ours_and_says_the_rise() {
        let t = FrictionSweep {
            protocol: "bimangrasp".into(),
            vary: FrictionVary::Contacts,
            hand_friction: None,
            density: 2500.0,
            mus: vec![0.5, 3.0],
            rows: vec![FrictionRow {
                variant: "baseline".into(),
                label: "Both Hands".into(),
                success: vec![
                    Rate {
                        count: 10,
                        total: 40,
                    },
                    Rate {
                        count: 20,
                        total: 40,
                    },
                ],
                missing: Vec::new(),
            }],
            paper: PAPER_SWEEP.to_vec(),
        };
        let md = t.to_markdown();
        assert!(md.contains("| 0.5 | 45.40 | 25.0 % (10/40) ["), "{md}");
        assert!(md.contains("| 3 | 54.03 | 50.0 % (20/40) ["), "{md}");
        assert!(
            md.contains("baseline +25.0; the paper's +8.63 points"),
            "{md}"
        );
        let csv = t.to_csv();
        assert!(
            csv.starts_with("variant,mu,count,total,value\nbaseline,0.5,10,40,25.0000\n"),
            "{csv}"
        );
        assert!(csv.contains("paper,3,,,54.03"), "{csv}");
    }
}
