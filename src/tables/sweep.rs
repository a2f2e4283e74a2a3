//! `pipeline sweep`: energy settings, each optimised and validated as a run of its own,
//! set against the baseline of one base run. The runs must share the base run's objects,
//! optimiser settings (seed included), densities and validation configs, so that every
//! grasp of a setting starts from the same initial grasp as the base baseline's grasp of
//! the same object and index and the paired comparison ([`compare`]) applies.
//!
//! Rows are the base run's own two-hand variants, then each run's variants, in the order
//! given; each shows what its energy changes from the baseline's (read from the configs,
//! not from names), the mean of the changed terms at the grasps (a term that is 0 there
//! cannot have changed anything), and per protocol and density its success with the
//! difference from the baseline (bootstrap interval over objects, McNemar on the pairs).
use std::collections::BTreeMap;
use std::fmt::Write as _;

use anyhow::Context as _;
use serde::{Deserialize, Serialize};

use super::compare::{compare, held, paired_with_baseline, validated};
use super::markdown::p_text;
use super::{read_run, Comparison, Rate, VariantData};
use crate::energy::{EnergyConfig, Variant};
use crate::run::{CellState, PlannedOn, RunDir, RunSpec};
use crate::validate::{DensityOutcome, GraspOutcome, ObjectValidation};

/// Version of the `sweep.json` layout.
pub const SWEEP_SCHEMA: u32 = 1;

/// One setting: a variant of a run, against the base run's baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// The run folder's name (the base run's for its own variants) and the variant:
    /// `sep_w50_d05` or `ycb_dexycb/sep`.
    pub setting: String,
    pub variant: String,
    /// The energy config's values that differ from the base baseline's, as
    /// `key: baseline → setting` (keys of `EnergyConfig`, `weights.` left out).
    pub changes: Vec<String>,
    /// The mean over the grasps of each energy term whose weight the setting changes
    /// (E_sep for `w_contact_sep`, ...), at the optimised grasps.
    pub term_means: BTreeMap<String, f64>,
    /// Per protocol of the sweep (in `Sweep::protocols` order), per density.
    pub versus: Vec<Vec<Comparison>>,
    /// McNemar's p of each of `versus`, Holm-adjusted over every comparison of the sweep
    /// (all rows, protocols and densities): with dozens of settings some unadjusted p fall
    /// below 0.05 by chance alone.
    pub holm_p: Vec<Vec<Option<f64>>>,
    /// The difference is resolved across the sweep: its interval excludes 0 and its
    /// Holm-adjusted p is below 0.05.
    pub resolved: Vec<Vec<bool>>,
}

/// The sweep table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    pub schema: u32,
    pub program: String,
    /// The base run's folder as given.
    pub base: String,
    /// Objects, grasps, iterations and seed, one line.
    pub settings: String,
    pub densities: Vec<f64>,
    /// Protocols compared: those of the base run every setting run was validated under too.
    pub protocols: Vec<String>,
    /// The base baseline's success per protocol and density, over its validated objects.
    pub baseline: Vec<Vec<Rate>>,
    pub rows: Vec<SweepRow>,
}

/// Per-grasp success read back from a `tests.csv` (one row or more per grasp × density,
/// each with `grasp_success`), as an [`ObjectValidation`] that holds only what the sweep
/// compares: the grasp indices and their success per density of `densities`. For setting
/// runs committed without their `validation*.json` (results/ keeps `tests*.csv`).
fn outcomes_from_tests_csv(
    path: &std::path::Path,
    object: &str,
    densities: &[f64],
) -> anyhow::Result<ObjectValidation> {
    let damaged = |what: &str| {
        anyhow::anyhow!(
            "{} is damaged ({what}); rerun its setting's command with --resume to rebuild it",
            path.display()
        )
    };
    let mut reader = csv::Reader::from_path(path)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let headers = reader
        .headers()
        .map_err(|e| damaged(&e.to_string()))?
        .clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| damaged(&format!("no `{name}` column")))
    };
    let (gc, dc, sc) = (col("grasp")?, col("density")?, col("grasp_success")?);
    // grasp index → success per density (None until a row says).
    let mut grasps: BTreeMap<usize, Vec<Option<bool>>> = BTreeMap::new();
    for record in reader.records() {
        let r = record.map_err(|e| damaged(&e.to_string()))?;
        let field = |i: usize| r.get(i).ok_or_else(|| damaged("a short row"));
        let index: usize = field(gc)?
            .parse()
            .map_err(|_| damaged("a grasp index that is not a number"))?;
        let density: f64 = field(dc)?
            .parse()
            .map_err(|_| damaged("a density that is not a number"))?;
        let success = match field(sc)? {
            "true" => true,
            "false" => false,
            _ => return Err(damaged("a grasp_success that is neither true nor false")),
        };
        let k = densities
            .iter()
            .position(|d| *d == density)
            .ok_or_else(|| damaged(&format!("density {density}, not one of the run's")))?;
        grasps
            .entry(index)
            .or_insert_with(|| vec![None; densities.len()])[k] = Some(success);
    }
    let grasps = grasps
        .into_iter()
        .map(|(index, per)| {
            let densities = per
                .iter()
                .zip(densities)
                .map(|(ok, &density)| {
                    let success = ok.ok_or_else(|| {
                        damaged(&format!("no row for grasp {index} at ρ = {density}"))
                    })?;
                    Ok(DensityOutcome {
                        density,
                        mass: 0.0,
                        success,
                        failure: None,
                        stage_displacement: 0.0,
                        stage_contacts: 0,
                        tests: Vec::new(),
                        convex_fc: None,
                    })
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok(GraspOutcome {
                index,
                penetration: Default::default(),
                gated: false,
                gate: None,
                densities,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(ObjectValidation {
        object: object.to_string(),
        densities: densities.to_vec(),
        masses: Vec::new(),
        tests: Vec::new(),
        grasps,
        seconds: 0.0,
    })
}

/// A setting run read for the sweep: per variant, its grasps and per validation of the
/// spec the outcomes, from `validation*.json` or, where those were left out, `tests*.csv`.
/// A cell with neither is unfinished, and the sweep refuses the run (`who` names the
/// command in the error).
pub(crate) fn read_lean_run(
    dir: &RunDir,
    name: &str,
    who: &str,
) -> anyhow::Result<(RunSpec, Vec<VariantData>)> {
    let spec = dir.read_spec()?;
    let validations = spec.validations();
    let mut data = Vec::new();
    for folder in dir.folders(&spec).filter(|f| f.seen == PlannedOn::Full) {
        let key = folder.name();
        let mut objects = Vec::new();
        let mut more: Vec<Vec<Option<ObjectValidation>>> =
            vec![Vec::new(); validations.len().saturating_sub(1)];
        for c in &folder.cells {
            let object = &c.cell.object;
            if let CellState::Failed(msg) = c.state() {
                objects.push((object.clone(), Err(msg)));
                more.iter_mut().for_each(|m| m.push(None));
                continue;
            }
            if !c.is_optimized() {
                anyhow::bail!("{who}: {name} is not finished ({key}/{object} has no grasps.json); resume it with its `pipeline run … --resume` first");
            }
            let (opt, _) = c.read()?;
            let mut per = Vec::with_capacity(validations.len());
            for (k, config) in validations.iter().enumerate() {
                let v = match c.validation(k)? {
                    Some(v) => v,
                    None => {
                        let tests = dir.tests_path_of(&key, object, k, config);
                        if !tests.is_file() {
                            anyhow::bail!("{who}: {name} is not finished ({key}/{object} has no {} validation); resume it with its `pipeline run … --resume` first", config.protocol);
                        }
                        outcomes_from_tests_csv(&tests, object, &spec.densities)?
                    }
                };
                per.push(v);
            }
            let mut per = per.into_iter();
            let first = per.next();
            for (m, v) in more.iter_mut().zip(per) {
                m.push(Some(v));
            }
            objects.push((object.clone(), Ok((opt, first))));
        }
        data.push(VariantData {
            variant: folder.variant,
            seen: PlannedOn::Full,
            objects,
            more,
        });
    }
    Ok((spec, data))
}

/// Why `run` cannot be set against `base`, naming the first setting that differs.
fn check_comparable(base: &RunSpec, run: &RunSpec, name: &str) -> anyhow::Result<()> {
    let differs = |what: &str| {
        anyhow::anyhow!("sweep: {name} differs from the base run in {what}; rerun it with the base run's options (only the energy config may differ)")
    };
    if base.objects != run.objects {
        return Err(differs("its objects (--objects)"));
    }
    if base.scaling != run.scaling || base.units != run.units {
        return Err(differs(
            "the object scaling or units (--scaling, --scale, --units)",
        ));
    }
    if base.optimize != run.optimize {
        return Err(differs(
            "the optimiser settings (--batch, --iters, --seed, schedule)",
        ));
    }
    if base.densities != run.densities {
        return Err(differs("its densities (--rho)"));
    }
    if !run.validate {
        return Err(differs("validation: it was not validated (--validate)"));
    }
    if !run.observe.is_empty() {
        return Err(differs(
            "its views (--observe): a sweep compares grasps planned on the full mesh",
        ));
    }
    Ok(())
}

/// Leaf values of two JSON documents that differ: (dotted path, base value, other value).
fn changes(
    base: &serde_json::Value,
    other: &serde_json::Value,
    path: &str,
    out: &mut Vec<(String, serde_json::Value, serde_json::Value)>,
) {
    match (base, other) {
        (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                let null = serde_json::Value::Null;
                changes(
                    a.get(k).unwrap_or(&null),
                    b.get(k).unwrap_or(&null),
                    &p,
                    out,
                );
            }
        }
        (a, b) if a != b => out.push((path.to_string(), a.clone(), b.clone())),
        _ => {}
    }
}

/// The energy term a weight multiplies (the names of `EnergyBreakdown`).
fn term_of_weight(key: &str) -> Option<&'static str> {
    crate::energy::Term::of_weight(key).map(|t| t.name())
}

fn row(
    setting: String,
    vd: &VariantData,
    energy: &EnergyConfig,
    base_energy: &EnergyConfig,
    runs: &[(usize, usize)],
    base_vd: &[VariantData],
    spec: &RunSpec,
) -> anyhow::Result<SweepRow> {
    let mut diff = Vec::new();
    changes(
        &serde_json::to_value(base_energy)?,
        &serde_json::to_value(energy)?,
        "",
        &mut diff,
    );
    let mut term_means = BTreeMap::new();
    for key in diff
        .iter()
        .filter_map(|(path, _, _)| path.strip_prefix("weights."))
    {
        let Some(term) = term_of_weight(key) else {
            continue;
        };
        let Some(t) = crate::energy::EnergyBreakdown::NAMES
            .iter()
            .position(|n| *n == term)
        else {
            continue;
        };
        let values: Vec<f64> = vd
            .objects
            .iter()
            .filter_map(|(_, cell)| cell.as_ref().ok())
            .flat_map(|(opt, _)| opt.grasps.iter().map(move |g| g.energy.values()[t]))
            .collect();
        if !values.is_empty() {
            term_means.insert(
                term.to_string(),
                values.iter().sum::<f64>() / values.len() as f64,
            );
        }
    }
    let versus = runs
        .iter()
        .map(|&(k_run, k_base)| {
            compare(
                &vd.under(k_run),
                &base_vd[k_base],
                "baseline",
                &spec.densities,
            )
        })
        .collect();
    let changes = diff
        .iter()
        .map(|(path, a, b)| {
            format!(
                "{}: {a} → {b}",
                path.strip_prefix("weights.").unwrap_or(path)
            )
        })
        .collect();
    Ok(SweepRow {
        setting,
        variant: vd.variant.to_string(),
        changes,
        term_means,
        versus,
        holm_p: Vec::new(),
        resolved: Vec::new(),
    })
}

/// The sweep of `runs` against the baseline of `base`.
pub fn sweep(base: &RunDir, base_label: &str, runs: &[RunDir]) -> anyhow::Result<Sweep> {
    let (spec, data, pending) = read_run(base)
        .with_context(|| format!("sweep: cannot read the base run {}", base.root.display()))?;
    let (spec, data) = if pending.is_empty() {
        (spec, data)
    } else {
        // A base kept lean like the committed settings (tests*.csv without validation*.json)
        // reads as a setting does; one with cells really missing is refused there.
        let name = base.root.display().to_string();
        read_lean_run(base, &name, "sweep").map_err(|e| anyhow::anyhow!("sweep: the base run {name} is not finished ({} cells pending; {e}); resume it first", pending.len()))?
    };
    if !spec.validate {
        anyhow::bail!(
            "sweep: the base run {} was not validated; a sweep compares simulated success",
            base.root.display()
        );
    }
    let Some(bk) = spec.variants.iter().position(|v| *v == Variant::Baseline) else {
        anyhow::bail!(
            "sweep: the base run {} has no `baseline` variant to compare with",
            base.root.display()
        );
    };
    let base_validations = spec.validations();
    let base_full: Vec<&VariantData> = data
        .iter()
        .filter(|vd| vd.seen == PlannedOn::Full)
        .collect();
    let baseline_vd = base_full
        .iter()
        .find(|vd| vd.variant == Variant::Baseline)
        .expect("the baseline's data");
    let baseline_by_protocol: Vec<VariantData> = (0..base_validations.len())
        .map(|k| baseline_vd.under(k))
        .collect();

    // The setting runs, read and checked first: one mismatch stops the sweep before any table.
    let mut read = Vec::new();
    for dir in runs {
        let name = dir
            .root
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| dir.root.display().to_string());
        let rspec = dir
            .read_spec()
            .with_context(|| format!("sweep: cannot read {}", dir.root.display()))?;
        check_comparable(&spec, &rspec, &name)?;
        let (rspec, rdata) = read_lean_run(dir, &name, "sweep")?;
        read.push((name, rspec, rdata));
    }
    // The protocols every run shares with the base, each with the base's exact config.
    let mut protocols: Vec<(usize, String)> = Vec::new();
    for (j, config) in base_validations.iter().enumerate() {
        if read
            .iter()
            .all(|(_, rspec, _)| rspec.validations().iter().any(|c| c == config))
        {
            protocols.push((j, config.protocol.to_string()));
        }
    }
    if protocols.is_empty() {
        anyhow::bail!(
            "sweep: no protocol was validated with the same settings in the base run and in every setting run (base: {}); validate the settings with one of the base's --protocol and no validation config of their own",
            base_validations.iter().map(|c| c.protocol.to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    let base_energy = &spec.energy[bk];
    let mut rows = Vec::new();
    let base_pairs: Vec<(usize, usize)> = protocols.iter().map(|&(j, _)| (j, j)).collect();
    for vd in &base_full {
        if vd.variant == Variant::Baseline || !paired_with_baseline(vd.variant) {
            continue;
        }
        let k = spec
            .variants
            .iter()
            .position(|v| *v == vd.variant)
            .expect("a variant of the run");
        rows.push(row(
            format!("{base_label}/{}", vd.variant),
            vd,
            &spec.energy[k],
            base_energy,
            &base_pairs,
            &baseline_by_protocol,
            &spec,
        )?);
    }
    for (name, rspec, rdata) in &read {
        let validations = rspec.validations();
        let pairs: Vec<(usize, usize)> = protocols
            .iter()
            .map(|&(j, _)| {
                (
                    validations
                        .iter()
                        .position(|c| *c == base_validations[j])
                        .expect("checked above"),
                    j,
                )
            })
            .collect();
        for vd in rdata {
            if !paired_with_baseline(vd.variant) {
                anyhow::bail!(
                    "sweep: {name}/{}: only two-hand variants pair with the baseline's grasps",
                    vd.variant
                );
            }
            let k = rspec
                .variants
                .iter()
                .position(|v| *v == vd.variant)
                .expect("a variant of the run");
            let setting = if rdata.len() == 1 {
                name.clone()
            } else {
                format!("{name}/{}", vd.variant)
            };
            rows.push(row(
                setting,
                vd,
                &rspec.energy[k],
                base_energy,
                &pairs,
                &baseline_by_protocol,
                &spec,
            )?);
        }
    }
    holm_adjust(&mut rows);
    let baseline = protocols
        .iter()
        .map(|&(j, _)| {
            let objects = validated(&baseline_by_protocol[j]);
            (0..spec.densities.len())
                .map(|d| Rate {
                    count: objects.iter().map(|(_, v)| held(v, d)).sum(),
                    total: objects.iter().map(|(_, v)| v.grasps.len()).sum(),
                })
                .collect()
        })
        .collect();
    let settings = format!(
        "{} objects ({}), {} grasps each, {} iterations, seed {}",
        spec.objects.len(),
        spec.objects_arg,
        spec.optimize.batch,
        spec.optimize.iters,
        spec.optimize.seed
    );
    Ok(Sweep {
        schema: SWEEP_SCHEMA,
        program: format!("dualgrasp {}", env!("CARGO_PKG_VERSION")),
        base: base_label.to_string(),
        settings,
        densities: spec.densities.clone(),
        protocols: protocols.into_iter().map(|(_, p)| p).collect(),
        baseline,
        rows,
    })
}

/// Fills every row's `holm_p` and `resolved`: Holm's step-down adjustment of the McNemar p
/// of all the sweep's comparisons, in a fixed order (rows, protocols, densities; ties keep
/// it), so the table stays deterministic.
fn holm_adjust(rows: &mut [SweepRow]) {
    let mut ps: Vec<(f64, usize, usize, usize)> = Vec::new();
    for (r, row) in rows.iter().enumerate() {
        for (p, cs) in row.versus.iter().enumerate() {
            for (d, c) in cs.iter().enumerate() {
                if let Some(m) = c.mcnemar {
                    ps.push((m.p, r, p, d));
                }
            }
        }
    }
    ps.sort_by(|a, b| a.0.total_cmp(&b.0));
    let m = ps.len();
    let mut adjusted = vec![(0.0, 0, 0, 0); m];
    let mut running = 0.0f64;
    for (i, &(p, r, q, d)) in ps.iter().enumerate() {
        running = running.max(((m - i) as f64 * p).min(1.0));
        adjusted[i] = (running, r, q, d);
    }
    for row in rows.iter_mut() {
        row.holm_p = row.versus.iter().map(|cs| vec![None; cs.len()]).collect();
        row.resolved = row.versus.iter().map(|cs| vec![false; cs.len()]).collect();
    }
    for (p, r, q, d) in adjusted {
        rows[r].holm_p[q][d] = Some(p);
    }
    for row in rows.iter_mut() {
        for (q, cs) in row.versus.iter().enumerate() {
            for (d, c) in cs.iter().enumerate() {
                let excludes_zero = c.ci95_pp[0] > 0.0 || c.ci95_pp[1] < 0.0;
                row.resolved[q][d] = excludes_zero && row.holm_p[q][d].is_none_or(|p| p < 0.05);
            }
        }
    }
}

/// A term's mean at the grasps: four decimals, or three significant digits when small, so
/// that a term that still acts a little does not read as 0.
fn term_value(v: f64) -> String {
    if v == 0.0 || v.abs() >= 0.01 {
        format!("{v:.4}")
    } else {
        format!("{v:.2e}")
    }
}

/// `+1.2 [−0.3, +2.9]`.
fn difference(c: &Comparison) -> String {
    format!(
        "{:+.1} [{:+.1}, {:+.1}]",
        c.difference_pp, c.ci95_pp[0], c.ci95_pp[1]
    )
}

impl Sweep {
    /// `sweep.md`.
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Energy settings against the baseline of `{}`\n",
            self.base
        );
        let _ = writeln!(s, "{}; {}.\n", self.program, self.settings);
        let _ = writeln!(
            s,
            "Each row is one energy setting, optimised from the same initial grasps as the baseline (same seed, objects and indices) and validated under the same protocols. \
             *Changes* lists the energy config values that differ from the baseline's (`baseline → setting`); *term at the grasps* the mean of each term whose weight changed, at the optimised grasps (a term that is 0 there no longer acted at the end of the optimisation). \
             Each density's cell: the setting's success [95 % Wilson interval], its difference from the baseline in percentage points [95 % bootstrap interval over objects], the discordant pairs (grasps only the setting held / only the baseline held) with McNemar's exact p, and that p Holm-adjusted over every comparison of this table; **bold** where the difference is resolved across the sweep (the interval excludes 0 and the adjusted p < 0.05). With this many comparisons a few unadjusted p fall below 0.05 by chance.\n"
        );
        let _ = writeln!(
            s,
            "![difference from the baseline per setting](sweep.svg)\n"
        );
        for (p, protocol) in self.protocols.iter().enumerate() {
            let _ = writeln!(s, "\n## Protocol `{protocol}`\n");
            let base_cells: Vec<String> = self.baseline[p].iter().map(|r| r.cell()).collect();
            let _ = writeln!(
                s,
                "Baseline: {}.\n",
                self.densities
                    .iter()
                    .zip(&base_cells)
                    .map(|(d, c)| format!("ρ = {d} {c}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            );
            let mut header = vec![
                "setting".to_string(),
                "changes".into(),
                "term at the grasps".into(),
            ];
            header.extend(self.densities.iter().map(|d| format!("ρ = {d}")));
            let _ = writeln!(s, "| {} |", header.join(" | "));
            let _ = writeln!(s, "|{}", "---|".repeat(header.len()));
            for r in &self.rows {
                let changes = if r.changes.is_empty() {
                    "none".to_string()
                } else {
                    r.changes.join("; ")
                };
                let terms = if r.term_means.is_empty() {
                    "–".to_string()
                } else {
                    r.term_means
                        .iter()
                        .map(|(k, v)| format!("E_{k} {}", term_value(*v)))
                        .collect::<Vec<_>>()
                        .join("; ")
                };
                let mut cells = vec![format!("`{}`", r.setting), changes, terms];
                for (d, c) in r.versus[p].iter().enumerate() {
                    let tests = match (c.mcnemar, r.holm_p[p][d]) {
                        (Some(m), Some(h)) => format!(
                            ", {} / {}, p {} (Holm {})",
                            m.only_variant,
                            m.only_baseline,
                            p_text(m.p),
                            p_text(h)
                        ),
                        _ => String::new(),
                    };
                    let text = format!("{} {}{}", c.success.short(), difference(c), tests);
                    cells.push(if r.resolved[p][d] {
                        format!("**{text}**")
                    } else {
                        text
                    });
                }
                let _ = writeln!(s, "| {} |", cells.join(" | "));
            }
        }
        s
    }

    /// `sweep.json`.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a sweep serialises") + "\n"
    }

    /// `sweep.csv`: one row per setting, protocol and density.
    pub fn to_csv(&self) -> String {
        let mut records: Vec<Vec<String>> = vec![[
            "setting",
            "variant",
            "changes",
            "protocol",
            "density",
            "held",
            "grasps",
            "success_pct",
            "ci95_lo",
            "ci95_hi",
            "baseline_held",
            "baseline_grasps",
            "difference_pp",
            "difference_lo",
            "difference_hi",
            "only_setting_held",
            "only_baseline_held",
            "mcnemar_p",
            "holm_p",
            "resolved",
        ]
        .map(String::from)
        .to_vec()];
        for r in &self.rows {
            for (p, protocol) in self.protocols.iter().enumerate() {
                for (d, c) in r.versus[p].iter().enumerate() {
                    let (lo, hi) = c.success.ci95().unwrap_or((f64::NAN, f64::NAN));
                    records.push(vec![
                        r.setting.clone(),
                        r.variant.clone(),
                        r.changes.join("; "),
                        protocol.clone(),
                        c.density.to_string(),
                        c.success.count.to_string(),
                        c.success.total.to_string(),
                        format!("{:.3}", c.success.pct()),
                        format!("{lo:.3}"),
                        format!("{hi:.3}"),
                        c.baseline_success.count.to_string(),
                        c.baseline_success.total.to_string(),
                        format!("{:.3}", c.difference_pp),
                        format!("{:.3}", c.ci95_pp[0]),
                        format!("{:.3}", c.ci95_pp[1]),
                        c.mcnemar
                            .map(|m| m.only_variant.to_string())
                            .unwrap_or_default(),
                        c.mcnemar
                            .map(|m| m.only_baseline.to_string())
                            .unwrap_or_default(),
                        c.mcnemar.map(|m| format!("{:.4}", m.p)).unwrap_or_default(),
                        r.holm_p[p][d]
                            .map(|h| format!("{h:.4}"))
                            .unwrap_or_default(),
                        r.resolved[p][d].to_string(),
                    ]);
                }
            }
        }
        crate::files::csv_text(records)
    }

    /// `sweep.svg`: per protocol a panel, per setting the difference from the baseline at
    /// each density with its bootstrap interval.
    pub fn to_svg(&self) -> String {
        const ROW: f64 = 18.0;
        const LABEL: f64 = 170.0;
        const PANEL: f64 = 300.0;
        const GAP: f64 = 30.0;
        const TOP: f64 = 46.0;
        let colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
        let n = self.rows.len().max(1) as f64;
        let width = LABEL + self.protocols.len() as f64 * (PANEL + GAP);
        let height = TOP + n * ROW + 40.0;
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {width} {height}\" width=\"{width}\" height=\"{height}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
        );
        for (i, r) in self.rows.iter().enumerate() {
            let y = TOP + (i as f64 + 0.5) * ROW;
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                LABEL - 6.0,
                y + 4.0,
                xml(&r.setting)
            );
        }
        for (p, protocol) in self.protocols.iter().enumerate() {
            let x0 = LABEL + p as f64 * (PANEL + GAP);
            // A symmetric axis in round steps (1, 2, 5, 10, … points) that holds every interval.
            let reach = self
                .rows
                .iter()
                .flat_map(|r| {
                    r.versus[p]
                        .iter()
                        .flat_map(|c| [c.ci95_pp[0].abs(), c.ci95_pp[1].abs()])
                })
                .fold(1.0_f64, f64::max);
            let step = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
                .into_iter()
                .find(|s| reach / s <= 3.0)
                .unwrap_or(50.0);
            let half = (reach / step).ceil() * step;
            let x = |v: f64| x0 + PANEL * (v + half) / (2.0 * half);
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"16\" text-anchor=\"middle\" font-weight=\"bold\">{}</text>",
                x0 + PANEL / 2.0,
                xml(protocol)
            );
            let _ = writeln!(s, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">success − baseline, percentage points</text>", x0 + PANEL / 2.0, height - 8.0);
            let bottom = TOP + n * ROW;
            let mut tick = -half;
            while tick <= half + 1e-9 {
                let _ = writeln!(
                    s,
                    "<line x1=\"{0:.1}\" x2=\"{0:.1}\" y1=\"{TOP}\" y2=\"{bottom:.1}\" stroke=\"{1}\"/><text x=\"{0:.1}\" y=\"{2:.1}\" text-anchor=\"middle\">{3:+}</text>",
                    x(tick),
                    if tick.abs() < 1e-9 { "#444" } else { "#e4e4e4" },
                    bottom + 14.0,
                    tick
                );
                tick += step;
            }
            for (i, r) in self.rows.iter().enumerate() {
                for (d, c) in r.versus[p].iter().enumerate() {
                    let resolved = r.resolved[p][d];
                    let y = TOP
                        + i as f64 * ROW
                        + ROW * (d as f64 + 1.0) / (r.versus[p].len() as f64 + 1.0);
                    let colour = colours[d % colours.len()];
                    let _ = writeln!(
                        s,
                        "<line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"{colour}\"/><circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"{}\" fill=\"{}\" stroke=\"{colour}\"/>",
                        x(c.ci95_pp[0]),
                        x(c.ci95_pp[1]),
                        x(c.difference_pp),
                        if resolved { 3.5 } else { 2.5 },
                        if resolved { colour } else { "white" }
                    );
                }
            }
        }
        for (d, density) in self.densities.iter().enumerate() {
            let colour = colours[d % colours.len()];
            let _ = writeln!(s, "<circle cx=\"{:.1}\" cy=\"32\" r=\"3\" fill=\"{colour}\"/><text x=\"{:.1}\" y=\"36\">ρ = {density}</text>", 12.0 + 80.0 * d as f64, 18.0 + 80.0 * d as f64);
        }
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"36\">filled: resolved across the sweep (Holm)</text>",
            12.0 + 80.0 * self.densities.len() as f64
        );
        s.push_str("</svg>\n");
        s
    }
}

fn xml(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::McNemar;

    fn comparison(p: f64, ci: [f64; 2]) -> Comparison {
        Comparison {
            density: 500.0,
            baseline: "baseline".into(),
            objects: 1,
            success: Rate { count: 1, total: 2 },
            baseline_success: Rate { count: 1, total: 2 },
            difference_pp: 0.5 * (ci[0] + ci[1]),
            ci95_pp: ci,
            mcnemar: Some(McNemar {
                only_variant: 1,
                only_baseline: 0,
                p,
            }),
            resolved: false,
        }
    }

    fn row(cs: Vec<Comparison>) -> SweepRow {
        SweepRow {
            setting: "s".into(),
            variant: "sep".into(),
            changes: Vec::new(),
            term_means: BTreeMap::new(),
            versus: vec![cs],
            holm_p: Vec::new(),
            resolved: Vec::new(),
        }
    }

    /// Holm on p = 0.01, 0.04, 0.03 (m = 3): sorted 0.01, 0.03, 0.04 → 0.03, 0.06, 0.06
    /// (the running maximum keeps the order); only the first stays below 0.05, and only
    /// where its interval also excludes 0.
    #[test]
    fn holm_adjustment_against_hand_computed_values() {
        let mut rows = vec![
            row(vec![
                comparison(0.01, [1.0, 3.0]),
                comparison(0.04, [0.5, 2.0]),
            ]),
            row(vec![comparison(0.03, [-1.0, 2.0])]),
        ];
        holm_adjust(&mut rows);
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-12;
        assert!(close(rows[0].holm_p[0][0], 0.03), "{:?}", rows[0].holm_p);
        assert!(close(rows[0].holm_p[0][1], 0.06), "{:?}", rows[0].holm_p);
        assert!(close(rows[1].holm_p[0][0], 0.06), "{:?}", rows[1].holm_p);
        assert_eq!(rows[0].resolved, vec![vec![true, false]]);
        assert_eq!(rows[1].resolved, vec![vec![false]]);
    }
}
