//! Argument groups shared by several subcommands.
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use dualgrasp::object::{
    ConvexDecomposition, ObjectInput, ObjectModel, ObjectOptions, ObjectRef, PreparedMesh, Scaling,
    Units,
};
use dualgrasp::optimize::{OptimizeSettings, SqueezeDesign};
use dualgrasp::run::record::OptimizeResult;
use dualgrasp::tables::Summary;

/// How objects are read and sized.
#[derive(Debug, Clone, clap::Args)]
pub struct ObjectArgs {
    /// Object sizing: `metric` keeps the file's size (YCB scans are in metres);
    /// `normalized` scales the largest radius to SCALE/1.03 m, as BimanGrasp; `factor`
    /// multiplies the file's coordinates by SCALE, as BimanGrasp and DexGraspNet load their
    /// processed (already normalised) objects (`coacd/coacd.urdf` folders).
    #[arg(long, value_enum, default_value_t = ScalingArg::Metric)]
    pub scaling: ScalingArg,
    /// Scale factor for `--scaling normalized` and `--scaling factor` (BimanGrasp's large
    /// objects: 0.15–0.17; DexGraspNet 0.06–0.15).
    #[arg(long, default_value_t = 0.16)]
    pub scale: f64,
    /// Unit of the mesh files' coordinates.
    #[arg(long, value_enum, default_value_t = UnitsArg::M)]
    pub units: UnitsArg,
    /// Where signed distance grids and convex decompositions are cached.
    #[arg(long, default_value = ".cache/dualgrasp")]
    pub cache_dir: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ScalingArg {
    Metric,
    Normalized,
    Factor,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitsArg {
    M,
    Cm,
    Mm,
}

impl ObjectArgs {
    pub fn scaling(&self) -> Scaling {
        match self.scaling {
            ScalingArg::Metric => Scaling::Metric,
            ScalingArg::Normalized => Scaling::Normalized { scale: self.scale },
            ScalingArg::Factor => Scaling::Factor { scale: self.scale },
        }
    }

    pub fn options(&self) -> ObjectOptions {
        ObjectOptions {
            cache_dir: Some(self.cache_dir.clone()),
            units: match self.units {
                UnitsArg::M => Units::Metres,
                UnitsArg::Cm => Units::Centimetres,
                UnitsArg::Mm => Units::Millimetres,
            },
            ..ObjectOptions::default()
        }
    }

    /// How `spec` is recorded in result files so it can be loaded again.
    pub fn object_ref(&self, spec: &str) -> ObjectRef {
        ObjectRef::of(spec, self.scaling(), self.options().units)
    }

    /// Loads one object given as a path or an embedded name, with its signed distance
    /// grid and surface samples.
    pub fn load(&self, spec: &str) -> anyhow::Result<ObjectModel> {
        let input = ObjectInput::parse(spec);
        let name = input.default_name();
        ObjectModel::load(input, &name, self.scaling(), &self.options())
            .with_context(|| format!("cannot prepare object `{spec}`"))
    }

    /// The object of a grasps file and its convex pieces ([`OptimizeResult::load_object`]),
    /// these options' sizing for an older file that does not record its own.
    pub fn load_recorded(
        &self,
        result: &OptimizeResult,
    ) -> anyhow::Result<(PreparedMesh, ConvexDecomposition)> {
        let options = self.options();
        result.load_object(self.scaling(), options.units, &options)
    }

    /// Reads, validates, centres and scales one object's mesh only (no grid).
    pub fn load_mesh(&self, spec: &str) -> anyhow::Result<PreparedMesh> {
        let input = ObjectInput::parse(spec);
        let name = input.default_name();
        PreparedMesh::load(input, &name, self.scaling(), self.options().units)
            .with_context(|| format!("cannot read object `{spec}`"))
    }
}

/// The optimiser's flags (`optimize`, `run`). A command with another default batch than
/// 64 says so with `#[command(mut_arg("batch", ...))]` (clap cannot take it as a parameter).
#[derive(Debug, Clone, clap::Args)]
pub struct OptimizerArgs {
    /// Grasps per object.
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Annealing iterations. The schedule cools over the whole run (its periods are written
    /// for 5000 iterations and stretched by iters/5000): 5000 is the proposal's per-iteration
    /// schedule exactly, the default 40000 the same cooling eight times slower, which holds more
    /// grasps in simulation and keeps the contacts on the surface (docs/results.md).
    #[arg(long, default_value_t = dualgrasp::optimize::DEFAULT_ITERS)]
    pub iters: u32,
    /// Random seed (with the object name and grasp index it fixes every random draw).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// How each grasp's squeeze (the finger targets past the grasp that the validator's
    /// `force6` and both exports close with) is designed: `bodex` (BODex's: every contact
    /// commanded as far in as the pregrasp opened it) or `balanced` (forces that balance
    /// on the object, against BimanDexGraspBench's finger drives; docs/validation.md).
    #[arg(long, value_enum, default_value_t = SqueezeDesign::Bodex)]
    pub squeeze: SqueezeDesign,
}

impl OptimizerArgs {
    /// The optimiser settings of these flags (history every iters/100 iterations, the
    /// rest default), or a usage error.
    pub fn settings(&self) -> anyhow::Result<OptimizeSettings> {
        if self.batch == 0 || self.iters == 0 {
            anyhow::bail!("--batch and --iters must be at least 1");
        }
        Ok(OptimizeSettings {
            iters: self.iters,
            batch: self.batch,
            seed: self.seed,
            threads: self.threads,
            record_every: (self.iters / 100).max(1),
            squeeze: self.squeeze,
            ..OptimizeSettings::default()
        })
    }
}

/// The objects of `--objects`: `embedded`, an embedded name, a mesh or object file, a folder
/// of them, or a comma-separated list of any of these (`box,can`, `a.stl,objs/`). A path that
/// exists is taken whole even when its name holds a comma. Two objects of one name are refused.
pub fn object_list(objects: &str) -> anyhow::Result<Vec<(String, String)>> {
    let items: Vec<&str> = if Path::new(objects).exists() {
        vec![objects]
    } else {
        objects.split(',').map(str::trim).collect()
    };
    if items.iter().any(|i| i.is_empty()) {
        anyhow::bail!("--objects {objects}: an empty item in the list; separate objects by single commas (`box,can`)");
    }
    let mut list: Vec<(String, String)> = Vec::new();
    for item in items {
        for (name, input) in object_item(item)? {
            if let Some((_, first)) = list.iter().find(|(n, _)| *n == name) {
                anyhow::bail!("--objects {objects}: two objects are named `{name}` ({first} and {input}); a run names its folders by object, so rename one");
            }
            list.push((name, input));
        }
    }
    Ok(list)
}

/// The objects one `--objects` item names.
fn object_item(item: &str) -> anyhow::Result<Vec<(String, String)>> {
    if item == "embedded" {
        return Ok(dualgrasp::object::EMBEDDED_NAMES
            .iter()
            .map(|n| (n.to_string(), format!("embedded:{n}")))
            .collect());
    }
    if let ObjectInput::Embedded(n) = ObjectInput::parse(item) {
        return Ok(vec![(n.clone(), format!("embedded:{n}"))]);
    }
    let found = dualgrasp::object::discover(Path::new(item)).with_context(|| {
        format!(
            "--objects {item}: give a mesh file, a folder of meshes, `embedded`, one of {}, or a comma-separated list of these",
            dualgrasp::object::EMBEDDED_NAMES.join(", ")
        )
    })?;
    Ok(found
        .into_iter()
        .map(|o| (o.name, o.path.display().to_string()))
        .collect())
}

/// The project's bar style with `template`.
pub fn bar_style(template: &str) -> indicatif::ProgressStyle {
    indicatif::ProgressStyle::with_template(template)
        .expect("a valid template")
        .progress_chars("=> ")
}

/// The one-screen summary at the end of a run.
pub fn print_summary(summary: &Summary, dir: &Path) {
    println!("{}", summary.settings);
    if summary.validated {
        print!("{}", summary.paper_table());
    } else {
        let densities = summary
            .densities
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(" / ");
        for v in &summary.variants {
            let predicted = if v.predicted.is_empty() {
                String::new()
            } else {
                format!(
                    "; predicted success at ρ = {densities}: {} %",
                    v.predicted
                        .iter()
                        .map(|p| format!("{p:.1}"))
                        .collect::<Vec<_>>()
                        .join(" / ")
                )
            };
            println!(
                "{:<10} {:>6} grasps, energy gate passed {:.1} %{predicted}",
                v.variant,
                v.grasps,
                v.estimated.pct()
            );
        }
    }
    for f in &summary.failed {
        println!("failed: {f}");
    }
    if !summary.pending.is_empty() {
        println!(
            "not finished: {} (continue with --resume)",
            summary.pending.join(", ")
        );
    }
    println!(
        "tables: {0}/summary.md (also .csv, .json); pictures: {0}/report.html",
        dir.display()
    );
}

/// This process's peak resident memory so far, MiB (Linux's `VmHWM`; None elsewhere).
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line
        .trim_start_matches("VmHWM:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib / 1024.0)
}
