//! `pipeline calibrate`: the estimate's hold models fitted to the simulated outcomes of
//! validated runs, one model per validation config ([`crate::estimate::HoldModel`]).
use crate::energy::Variant;
use crate::estimate::{features, outcome_settings, Calibration, FitInfo, HoldModel, NF};
use crate::run::RunDir;
use crate::validate::ValidationConfig;

/// Ridge penalty of the shipped fits: small beside the thousands of rows a run gives, it
/// only keeps coefficients finite where the rows separate (or a feature is constant).
pub const RIDGE: f64 = 1.0;

/// One validation config's training rows and where they came from.
struct Pool {
    validation: ValidationConfig,
    rows: Vec<([f64; NF], bool)>,
    runs: Vec<String>,
    seeds: Vec<u64>,
    densities: Vec<f64>,
    masses: [f64; 2],
    volumes: [f64; 2],
    grasps: usize,
}

/// Fits a model per validation config found in `runs` (each a validated run folder, kept
/// whole or as lean as `results/` keeps runs: `grasps.json` and `tests*.csv`), from every
/// variant's grasps, at every density. Runs validated with the same config pool their rows.
pub fn calibrate(runs: &[RunDir], ridge: f64) -> anyhow::Result<Calibration> {
    let mut pools: Vec<Pool> = Vec::new();
    for dir in runs {
        let name = dir.root.display().to_string();
        let spec = dir
            .read_spec()
            .map_err(|e| anyhow::anyhow!("calibrate: cannot read the run {name}: {e}"))?;
        anyhow::ensure!(spec.validate, "calibrate: {name} was not validated; the models learn from simulated outcomes (run it with --validate)");
        let (spec, data) = super::sweep::read_lean_run(dir, &name, "calibrate")?;
        let masses = super::summarise::object_masses(&data);
        for (k, config) in spec.validations().iter().enumerate() {
            let settings = outcome_settings(config);
            let at = match pools.iter().position(|p| p.validation == settings) {
                Some(i) => i,
                None => {
                    pools.push(Pool {
                        validation: settings,
                        rows: Vec::new(),
                        runs: Vec::new(),
                        seeds: Vec::new(),
                        densities: Vec::new(),
                        masses: [f64::INFINITY, 0.0],
                        volumes: [f64::INFINITY, 0.0],
                        grasps: 0,
                    });
                    pools.len() - 1
                }
            };
            let pool = &mut pools[at];
            pool.runs.push(name.clone());
            if !pool.seeds.contains(&spec.optimize.seed) {
                pool.seeds.push(spec.optimize.seed);
            }
            for d in &spec.densities {
                if !pool.densities.contains(d) {
                    pool.densities.push(*d);
                }
            }
            for vd in &data {
                let one_hand = matches!(vd.variant, Variant::Left | Variant::Right);
                for (i, (object, cell)) in vd.objects.iter().enumerate() {
                    let Ok((opt, first)) = cell else { continue };
                    let outcome = if k == 0 {
                        first.as_ref()
                    } else {
                        vd.more[k - 1][i].as_ref()
                    };
                    let Some(outcome) = outcome else { continue };
                    for g in &outcome.grasps {
                        let Some(rec) = opt.grasps.iter().find(|r| r.index == g.index) else {
                            continue;
                        };
                        pool.grasps += 1;
                        for d in &g.densities {
                            let mass = super::summarise::mass_at(&masses, object, d.density).ok_or_else(|| {
                                anyhow::anyhow!("calibrate: {name} records no mass for {object} (no validation*.json of it is kept, only tests*.csv); keep one, e.g. its baseline's validation.json, or rerun the run with --resume")
                            })?;
                            let litres = mass / d.density * 1000.0;
                            pool.masses = [pool.masses[0].min(mass), pool.masses[1].max(mass)];
                            pool.volumes =
                                [pool.volumes[0].min(litres), pool.volumes[1].max(litres)];
                            pool.rows.push((
                                features(&rec.energy, one_hand, d.density, mass),
                                d.success,
                            ));
                        }
                    }
                }
            }
        }
    }
    anyhow::ensure!(!pools.is_empty(), "calibrate: no runs given");
    let mut models = Vec::with_capacity(pools.len());
    for p in pools {
        let mut densities = p.densities.clone();
        densities.sort_by(f64::total_cmp);
        let info = FitInfo {
            runs: p.runs,
            seeds: p.seeds,
            densities,
            mass_range: p.masses,
            volume_range: p.volumes,
            grasps: p.grasps,
            rows: p.rows.len(),
            held: p.rows.iter().filter(|r| r.1).count(),
            ridge,
        };
        models.push(HoldModel::fit(p.validation, &p.rows, ridge, info)?);
    }
    Ok(Calibration { models })
}
