//! `pipeline scene`: standalone MuJoCo scenes of two hands around an object.
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use dualgrasp::hand;
use dualgrasp::object::EMBEDDED_NAMES;
use dualgrasp::scene::{HandPlacement, Keyframe, PhysicsOptions, Scene, SceneObject};

use super::common::ObjectArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Object mesh (OBJ, STL, PLY) or embedded object name (box, can, ball, bottle, mug).
    /// Repeat for several; without it, every embedded object.
    #[arg(long = "object", value_name = "PATH|NAME")]
    pub objects: Vec<String>,
    /// Output: a .xml file for one object, else a folder (one NAME.xml per object).
    #[arg(long, default_value = "scenes")]
    pub out: PathBuf,
    /// Object density ρ, kg/m³.
    #[arg(long, default_value_t = 1000.0)]
    pub rho: f64,
    /// Physics preset of the scene.
    #[arg(long, value_enum, default_value_t = PhysicsArg::Isaac)]
    pub physics: PhysicsArg,
    #[command(flatten)]
    pub object: ObjectArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PhysicsArg {
    /// Close to the Isaac Gym validator of BimanGrasp (friction 3, stiff hold).
    Isaac,
    /// DexGraspBench's MuJoCo protocol (friction 0.6, elliptic cones, impratio 10).
    Dexgraspbench,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if !(args.rho > 0.0 && args.rho.is_finite()) {
        anyhow::bail!(
            "--rho must be a positive density in kg/m³, got {}",
            args.rho
        );
    }
    let objects: Vec<String> = if args.objects.is_empty() {
        EMBEDDED_NAMES.iter().map(|s| s.to_string()).collect()
    } else {
        args.objects.clone()
    };
    let xml_out = args.out.extension().is_some_and(|e| e == "xml");
    if xml_out && objects.len() > 1 {
        anyhow::bail!(
            "--out {} is one .xml file, but there are {} objects; give one --object for a single file, or a folder as --out (one NAME.xml per object)",
            args.out.display(),
            objects.len()
        );
    }
    let single_file = xml_out;
    if !single_file {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    }
    let physics = match args.physics {
        PhysicsArg::Isaac => PhysicsOptions::isaac_like(),
        PhysicsArg::Dexgraspbench => PhysicsOptions::dexgraspbench(),
    };
    let mut failed = 0;
    for spec in &objects {
        let name = dualgrasp::object::ObjectInput::parse(spec).default_name();
        let out = if single_file {
            args.out.clone()
        } else {
            args.out.join(format!("{name}.xml"))
        };
        match write_scene(spec, &name, &out, &args, &physics) {
            Ok(summary) => println!("scene: {summary} -> {}", out.display()),
            Err(err) => {
                failed += 1;
                eprintln!("scene: {name}: error: {err:#}");
            }
        }
    }
    if failed > 0 {
        eprintln!(
            "scene: {failed} of {} objects failed (see above); the others were written",
            objects.len()
        );
        return Ok(ExitCode::from(1));
    }
    println!(
        "open one with: python -m mujoco.viewer --mjcf {}",
        if single_file {
            args.out.display().to_string()
        } else {
            args.out.join("<name>.xml").display().to_string()
        }
    );
    Ok(ExitCode::SUCCESS)
}

fn write_scene(
    spec: &str,
    name: &str,
    out: &Path,
    args: &Args,
    physics: &PhysicsOptions,
) -> anyhow::Result<String> {
    // A scene needs the convex pieces only, not the optimiser's signed distance grid.
    let prepared = args.object.load_mesh(spec)?;
    let options = args.object.options();
    let convex = prepared
        .convex(name, &options.convex, options.cache_dir.as_deref())
        .with_context(|| format!("cannot decompose `{spec}`"))?;
    let radius = prepared.mesh.bounds().extent().norm() / 2.0;
    let hands = HandPlacement::facing_pair(radius);
    let scene_object = SceneObject {
        name,
        pieces: &convex.pieces,
        density: args.rho,
        position: [0.0, 0.0, 0.0],
    };
    let open = Keyframe {
        name: "open".into(),
        joints: vec![hand::OPEN_POSE; hands.len()],
    };
    let scene = Scene::build(&hands, Some(&scene_object), physics, &[open])?;
    let xml = scene.to_xml()?;
    dualgrasp::files::write_atomically(out, xml.as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    let mass = object_mass(&scene);
    Ok(format!(
        "{name}: {} convex pieces, mass {:.3} kg at ρ = {}",
        convex.pieces.len(),
        mass,
        args.rho
    ))
}

/// Mass of the object body in a compiled scene.
pub fn object_mass(scene: &Scene) -> f64 {
    use mujoco_rs::wrappers::mj_model::MjtObjBase;
    scene
        .model
        .name_to_id(MjtObjBase::mjOBJ_BODY, dualgrasp::scene::OBJECT_BODY)
        .map(|b| scene.model.body_mass()[b])
        .unwrap_or(0.0)
}
