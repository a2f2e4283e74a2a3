//! `pipeline replay`: one grasp as a standalone MuJoCo scene to watch it hold or fall.
//!
//! The hands are held at the grasp's wrist poses, the object is free at its planned pose
//! with density ρ, physics and finger gains are the validator's, gravity is −z; keyframes
//! `pregrasp`, `grasp` and `squeeze` hold the stage's joint angles and targets.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use dualgrasp::files::write_atomically;
use dualgrasp::run::record::OptimizeResult;
use dualgrasp::scene::{HandPlacement, Keyframe, PhysicsOptions, Scene, SceneObject};
use dualgrasp::validate::{
    build_at_object_mass, drive_fingers, poses_from_records, Protocol, ValidationConfig, Validator,
};

use super::common::ObjectArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A grasps.json file written by `pipeline optimize`.
    #[arg(long)]
    pub grasps: PathBuf,
    /// The grasp's index in the file.
    #[arg(long, default_value_t = 0)]
    pub index: usize,
    /// Object density ρ, kg/m³.
    #[arg(long, default_value_t = 500.0)]
    pub rho: f64,
    /// Physics and finger gains of this protocol (or of --config).
    #[arg(long, value_enum, default_value_t = Protocol::Gravity6)]
    pub protocol: Protocol,
    /// A validation config (JSON) to take physics and gains from.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output MJCF file.
    #[arg(long, default_value = "replay.xml")]
    pub out: PathBuf,
    #[command(flatten)]
    pub object: ObjectArgs,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if !(args.rho > 0.0 && args.rho.is_finite()) {
        anyhow::bail!(
            "--rho must be a positive density in kg/m³, got {}",
            args.rho
        );
    }
    let config = match &args.config {
        Some(path) => ValidationConfig::load(path)?,
        None => ValidationConfig::for_protocol(args.protocol),
    };
    let result = OptimizeResult::read(&args.grasps)?;
    let Some(k) = result.grasps.iter().position(|g| g.index == args.index) else {
        anyhow::bail!(
            "{} has no grasp with index {} (it holds indices 0..{})",
            args.grasps.display(),
            args.index,
            result.grasps.len()
        );
    };
    let (sides, poses) = poses_from_records(&result.grasps[k..=k])?;
    let (_, convex) = args.object.load_recorded(&result)?;
    let grasp = &poses[0];
    let placements: Vec<HandPlacement> = sides
        .iter()
        .zip(&grasp.hands)
        .map(|(&side, pose)| HandPlacement::from_pose(side, pose))
        .collect();
    // The validator's own pregrasp and squeeze for this grasp.
    let v = Validator::new(&result.object, &convex.pieces, &sides, &[args.rho], &config)?;
    let (pregrasp, squeeze) = v.closing_targets(grasp, &mut v.workspace())?;
    let keys = [
        Keyframe {
            name: "pregrasp".into(),
            joints: pregrasp,
        },
        Keyframe {
            name: "grasp".into(),
            joints: grasp.hands.iter().map(|h| h.joints).collect(),
        },
        Keyframe {
            name: "squeeze".into(),
            joints: squeeze,
        },
    ];
    let g = config.physics.gravity;
    let physics = PhysicsOptions {
        gravity: [0.0, 0.0, -(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()],
        ..config.physics.clone()
    };
    let so = SceneObject {
        name: &result.object,
        pieces: &convex.pieces,
        density: args.rho,
        position: [0.0; 3],
    };
    // The fingers, and the object's mass, as the validator has them.
    let build = |density: f64| -> anyhow::Result<Scene> {
        let so = SceneObject { density, ..so };
        let mut scene = Scene::build(&placements, Some(&so), &physics, &keys)?;
        drive_fingers(&mut scene, &config)?;
        Ok(scene)
    };
    let scene = build_at_object_mass(&config, args.rho, &build)?;
    let xml = scene.to_xml()?;
    write_atomically(&args.out, xml.as_bytes())
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!(
        "replay: {} grasp {} at ρ = {} kg/m³ -> {} (keyframes pregrasp, grasp, squeeze)",
        result.object,
        args.index,
        args.rho,
        args.out.display()
    );
    println!(
        "watch it: python -m mujoco.viewer --mjcf {}  (load keyframe 'squeeze', then run)",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
