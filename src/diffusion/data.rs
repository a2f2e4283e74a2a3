//! The training set: the verified grasps of ordinary run folders (`pipeline run
//! --validate`), those that passed a named protocol at a named density and no penetration
//! gate, with each object's feature under a set of rotations.
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

use super::features::{basis_points, encode};
use super::model::{hex, BasisSpec, DataSpec, TrainedObject, GRASP_DIM};
use super::net::normal;
use crate::energy::Variant;
use crate::files::StoredFileError;
use crate::hand::{HandPose, POSE_DIM};
use crate::object::{ObjectInput, ObjectModel, ObjectOptions, ObjectSource};
use crate::run::record::GraspRecord;
use crate::run::{Cell, PlannedOn, RunDir, RunObject, RunSpec};
use crate::V3;

/// What to read.
#[derive(Clone, Debug)]
pub struct DataOptions {
    pub runs: Vec<PathBuf>,
    pub variants: Vec<Variant>,
    pub protocol: String,
    pub rho: f64,
    /// Rotated copies per object, the identity first.
    pub rotations: usize,
    /// Fraction of the objects held back (chosen by a hash of the name).
    pub held_out_fraction: f64,
    /// The object feature's basis points.
    pub basis: BasisSpec,
    pub cache_dir: Option<PathBuf>,
}

/// One object of the set.
pub struct SetObject {
    pub info: TrainedObject,
    /// The rotations (object frame → training frame), the identity first.
    pub rotations: Vec<Matrix3<f64>>,
    /// The feature under each rotation.
    pub features: Vec<Vec<f32>>,
    /// The verified grasps, in the object frame.
    pub grasps: Vec<[f64; GRASP_DIM]>,
}

/// The whole set.
pub struct TrainingSet {
    pub objects: Vec<SetObject>,
    pub spec: DataSpec,
    /// Objects read but left out, and why (no verified grasp, not validated, …).
    pub skipped: Vec<String>,
}

/// SHA-256 of the object's mesh file (an URDF's visual mesh through the URDF file), or of
/// the numbers of a mesh without a file: what "seen in training" is decided by.
pub fn mesh_sha256(object: &ObjectModel) -> anyhow::Result<String> {
    match &object.source {
        ObjectSource::File(p) | ObjectSource::Urdf(p) => Ok(hex(&Sha256::digest(
            std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?,
        ))),
        ObjectSource::Embedded(_) | ObjectSource::Memory => Ok(hex(&Sha256::digest(
            crate::object::mesh_bytes(&object.mesh),
        ))),
    }
}

/// Whether `name` is among the held-back objects: the first byte of
/// SHA-256("dualgrasp/held-out" ‖ name) below fraction · 256.
pub fn is_held_out(name: &str, fraction: f64) -> bool {
    let d = Sha256::digest([b"dualgrasp/held-out".as_slice(), name.as_bytes()].concat());
    (d[0] as f64) < fraction * 256.0
}

/// `n` rotations for object `name`: the identity, then uniform random ones.
pub fn rotations(name: &str, n: usize) -> Vec<Matrix3<f64>> {
    let mut rng = ChaCha8Rng::from_seed(
        Sha256::digest([b"dualgrasp/rotations".as_slice(), name.as_bytes()].concat()).into(),
    );
    let mut out = vec![Matrix3::identity()];
    while out.len() < n {
        let q = Quaternion::new(
            normal(&mut rng),
            normal(&mut rng),
            normal(&mut rng),
            normal(&mut rng),
        );
        let r: Rotation3<f64> = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
        out.push(*r.matrix());
    }
    out
}

/// A grasp seen in a frame rotated by `r`: both wrists rotated about the object's centre,
/// the joints unchanged.
pub fn rotate_grasp(g: &[f64; GRASP_DIM], r: &Matrix3<f64>) -> [f64; GRASP_DIM] {
    let mut out = [0.0; GRASP_DIM];
    for h in 0..2 {
        let p = HandPose::from_slice(&g[h * POSE_DIM..(h + 1) * POSE_DIM]).expect("31 numbers");
        HandPose::from_rotation(r * p.translation, &(r * p.rotation()), p.joints)
            .write_to(&mut out[h * POSE_DIM..]);
    }
    out
}

/// Reads the set from `options.runs`.
pub fn build(
    options: &DataOptions,
    progress: &dyn crate::progress::Progress,
) -> anyhow::Result<TrainingSet> {
    let basis = basis_points(
        options.basis.seed,
        options.basis.points,
        options.basis.radius,
    );
    let mut objects: Vec<SetObject> = Vec::new();
    let mut skipped = Vec::new();
    let (mut candidates, mut total) = (0usize, 0usize);
    let mut names = std::collections::BTreeSet::new();
    for run in &options.runs {
        let dir = RunDir::new(run);
        let spec = dir.read_spec()?;
        let validations = spec.validations();
        let Some(k) = validations
            .iter()
            .position(|v| v.protocol.to_string() == options.protocol)
        else {
            anyhow::bail!("{}: no validation under `{}` (it has {}). Fix: validate it with --protocol {} or train with --protocol {}", run.display(), options.protocol, validations.iter().map(|v| v.protocol.to_string()).collect::<Vec<_>>().join(", "), options.protocol, validations[0].protocol);
        };
        if !spec.densities.contains(&options.rho) {
            anyhow::bail!(
                "{}: validated at ρ = {:?}, not at {}. Fix: pass --rho with one of those",
                run.display(),
                spec.densities,
                options.rho
            );
        }
        for (n, o) in spec.objects.iter().enumerate() {
            progress.update(&crate::progress::Update {
                stage: crate::progress::Stage::Train,
                done: n as u64,
                total: spec.objects.len() as u64,
                message: &format!("reading {}", o.name),
            });
            let (grasps, read, read_any) =
                verified_grasps(&dir, &spec, &o.name, k, options, &mut skipped)?;
            candidates += read;
            if grasps.is_empty() {
                if read_any {
                    skipped.push(format!("{}: no verified grasp", o.name));
                }
                continue;
            }
            if !names.insert(o.name.clone()) {
                anyhow::bail!(
                    "object `{}` is in two of the runs; train on runs of different objects",
                    o.name
                );
            }
            total += grasps.len();
            objects.push(set_object(o, &spec, run, grasps, &basis, options)?);
        }
    }
    objects.sort_by(|a, b| a.info.name.cmp(&b.info.name));
    if objects.iter().filter(|o| !o.info.held_out).count() == 0 {
        anyhow::bail!("no verified grasp to train on in {} (protocol {}, ρ = {}). Fix: validate the runs (`pipeline run --validate`) or lower --rho", options.runs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "), options.protocol, options.rho);
    }
    let spec = DataSpec {
        runs: options
            .runs
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        variants: options.variants.iter().map(|v| v.to_string()).collect(),
        protocol: options.protocol.clone(),
        rho: options.rho,
        rotations: options.rotations,
        grasps: total,
        candidates,
    };
    Ok(TrainingSet {
        objects,
        spec,
        skipped,
    })
}

/// The verified grasps of `object` in one run: those of its cells under `options.variants`
/// (in that order) that passed the run's `k`-th validation at `options.rho` and no gate.
/// Cells not optimised or not validated there are listed in `skipped`. Also the number of
/// grasps read and whether any cell was.
fn verified_grasps(
    dir: &RunDir,
    spec: &RunSpec,
    object: &str,
    k: usize,
    options: &DataOptions,
    skipped: &mut Vec<String>,
) -> Result<(Vec<[f64; GRASP_DIM]>, usize, bool), StoredFileError> {
    let (mut grasps, mut read, mut read_any) = (Vec::new(), 0, false);
    for (variant_index, &variant) in options.variants.iter().filter_map(|v| {
        let index = spec.variants.iter().position(|w| w == v)?;
        Some((index, v))
    }) {
        let cell = dir.stored_cell(
            spec,
            Cell {
                seen: PlannedOn::Full,
                variant_index,
                variant,
                object: object.to_string(),
            },
        );
        let folder = cell.cell.folder();
        if !cell.is_optimized() {
            skipped.push(format!("{object} / {folder}: not optimised"));
            continue;
        }
        let Some(validation) = cell.validation(k)? else {
            skipped.push(format!(
                "{object} / {folder}: not validated under {}",
                options.protocol
            ));
            continue;
        };
        read_any = true;
        let result = cell.grasps()?;
        read += result.grasps.len();
        for outcome in &validation.grasps {
            let ok = !outcome.gated && outcome.at(options.rho).is_some_and(|d| d.success);
            if let (true, Some(g)) = (ok, result.grasps.get(outcome.index)) {
                grasps.push(grasp_vector(g));
            }
        }
    }
    Ok((grasps, read, read_any))
}

/// Object `o` of the run at `run` with its verified `grasps`: loaded, its feature under
/// each of its rotations.
fn set_object(
    o: &RunObject,
    spec: &RunSpec,
    run: &Path,
    grasps: Vec<[f64; GRASP_DIM]>,
    basis: &[V3],
    options: &DataOptions,
) -> anyhow::Result<SetObject> {
    let input = ObjectInput::parse(&o.input);
    let object_options = ObjectOptions {
        cache_dir: options.cache_dir.clone(),
        units: spec.units,
        ..ObjectOptions::default()
    };
    let model = ObjectModel::load(input, &o.name, spec.scaling, &object_options)
        .with_context(|| format!("cannot load object `{}` of {}", o.input, run.display()))?;
    let rots = rotations(&o.name, options.rotations);
    let features = rots
        .iter()
        .map(|r| encode(&model.sdf, basis, options.basis.radius, r))
        .collect();
    Ok(SetObject {
        info: TrainedObject {
            name: o.name.clone(),
            mesh_sha256: mesh_sha256(&model)?,
            grasps: grasps.len(),
            held_out: is_held_out(&o.name, options.held_out_fraction),
        },
        rotations: rots,
        features,
        grasps,
    })
}

/// A grasp as the model's vector, left pose then right. The record comes from
/// [`OptimizeResult::read`](crate::run::record::OptimizeResult::read), which refuses poses that are not 31 numbers each; a pose of
/// another length fills what it has.
fn grasp_vector(g: &GraspRecord) -> [f64; GRASP_DIM] {
    let mut x = [0.0; GRASP_DIM];
    for (to, from) in x[..POSE_DIM].iter_mut().zip(&g.left) {
        *to = *from;
    }
    for (to, from) in x[POSE_DIM..].iter_mut().zip(&g.right) {
        *to = *from;
    }
    x
}

impl TrainingSet {
    /// (object, grasp) pairs of the training objects, or of the held-out ones.
    pub fn pairs(&self, held_out: bool) -> Vec<(usize, usize)> {
        self.objects
            .iter()
            .enumerate()
            .filter(|(_, o)| o.info.held_out == held_out)
            .flat_map(|(i, o)| (0..o.grasps.len()).map(move |g| (i, g)))
            .collect()
    }
}
