//! Building a validator: one compiled scene per density, the fingers driven as the config
//! says, and where the hands, the object and their geoms and joints are in it.
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use super::{body_id, missing, DensityModel, Owner, ValidateError, Validator, Wrist};
use crate::hand::{Side, NUM_JOINTS};
use crate::object::Mesh;
use crate::scene::{
    ArmLayout, JointLayout, PhysicsOptions, Scene, SceneError, SceneObject, Wrists, OBJECT_BODY,
    OBJECT_JOINT,
};
use crate::validate::ValidationConfig;

impl Validator {
    /// Compiles one scene per density with the object's convex `pieces` and the hands of
    /// `sides`; checks the config.
    pub fn new(
        object_name: &str,
        pieces: &[Mesh],
        sides: &[Side],
        densities: &[f64],
        config: &ValidationConfig,
    ) -> Result<Self, ValidateError> {
        config.check().map_err(ValidateError::Config)?;
        if densities.is_empty() {
            return Err(ValidateError::NoDensities);
        }
        if let Some(&bad) = densities.iter().find(|r| !(**r > 0.0 && r.is_finite())) {
            return Err(ValidateError::BadDensity(bad));
        }
        let models = density_models((object_name, pieces), sides, densities, config)?;
        let model = &models[0].model;
        let layout = JointLayout::new(model, sides)?;
        let object_body = body_id(model, OBJECT_BODY)?;
        let joint = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, OBJECT_JOINT)
            .ok_or_else(|| missing("joint", OBJECT_JOINT))?;
        let object_qpos = model.jnt_qposadr()[joint] as usize;
        let object_dof = model.jnt_dofadr()[joint] as usize;
        let palms: Vec<usize> = sides
            .iter()
            .map(|s| body_id(model, &format!("{}palm", s.prefix())))
            .collect::<Result<_, _>>()?;
        let wrists: Vec<Wrist> = match config.physics.wrists {
            Wrists::Mocap => palms
                .iter()
                .map(|&p| Wrist::Mocap(model.body_mocapid()[p] as usize))
                .collect(),
            Wrists::Arms => ArmLayout::new(model, sides)?
                .arms
                .into_iter()
                .map(Wrist::Arm)
                .collect(),
        };
        let owner = geom_owners(model, object_body, &palms);
        let hand_geoms = (0..sides.len())
            .map(|h| {
                (0..owner.len())
                    .filter(|&g| owner[g] == Owner::Hand(h))
                    .collect()
            })
            .collect();
        let object_geoms = (0..owner.len())
            .filter(|&g| owner[g] == Owner::Object)
            .collect();
        let dofs = finger_dofs(model, sides)?;
        let g = config.physics.gravity;
        let gravity = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        Ok(Validator {
            config: config.clone(),
            sides: sides.to_vec(),
            tests: config.tests(),
            models,
            layout,
            object_body,
            wrists,
            object_qpos,
            object_dof,
            owner,
            hand_geoms,
            object_geoms,
            dofs,
            gravity,
        })
    }
}

/// One compiled scene per density: the object `(name, pieces)` and the hands of `sides`,
/// no gravity (it is applied per test), the fingers driven as `config` says.
fn density_models(
    (object_name, pieces): (&str, &[Mesh]),
    sides: &[Side],
    densities: &[f64],
    config: &ValidationConfig,
) -> Result<Vec<DensityModel>, ValidateError> {
    // Gravity is applied per test; the compiled model has none.
    let physics = PhysicsOptions {
        gravity: [0.0; 3],
        ..config.physics.clone()
    };
    let mut models = Vec::with_capacity(densities.len());
    let build = |density: f64| -> Result<Scene, ValidateError> {
        let so = SceneObject {
            name: object_name,
            pieces,
            density,
            position: [0.0; 3],
        };
        let mut scene = Scene::build_mocap(sides, Some(&so), &physics)?;
        drive_fingers(&mut scene, config)?;
        Ok(scene)
    };
    for &density in densities {
        let scene = build_at_object_mass(config, density, &build)?;
        let model = scene.model;
        let body_mass = model.body_mass().to_vec();
        models.push(DensityModel {
            density,
            model,
            body_mass,
        });
    }
    Ok(models)
}

/// Whose each geom of `model` is: the object's (under `object_body`), a hand's (under the
/// root body of its palm in `palms`: the palm when mocap, its arm's base on an arm) or the
/// world's.
fn geom_owners(model: &MjModel, object_body: usize, palms: &[usize]) -> Vec<Owner> {
    let rootid = model.body_rootid();
    // A hand's root body: its palm when mocap, its arm's base when on an arm.
    let hand_roots: Vec<usize> = palms.iter().map(|&p| rootid[p] as usize).collect();
    let owner: Vec<Owner> = model
        .geom_bodyid()
        .iter()
        .map(|&b| {
            let root = rootid[b as usize] as usize;
            if root == object_body {
                Owner::Object
            } else if let Some(h) = hand_roots.iter().position(|&p| p == root) {
                Owner::Hand(h)
            } else {
                Owner::World
            }
        })
        .collect();
    owner
}

/// Each hand's finger joints' dof addresses, in [`crate::hand::JOINT_NAMES`] order.
fn finger_dofs(model: &MjModel, sides: &[Side]) -> Result<Vec<[usize; NUM_JOINTS]>, ValidateError> {
    let mut dofs = Vec::with_capacity(sides.len());
    for side in sides {
        let mut d = [0usize; NUM_JOINTS];
        for (k, name) in crate::hand::JOINT_NAMES.iter().enumerate() {
            let full = format!("{}{}", side.prefix(), name);
            let id = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &full)
                .ok_or_else(|| missing("joint", &full))?;
            d[k] = model.jnt_dofadr()[id] as usize;
        }
        dofs.push(d);
    }
    Ok(dofs)
}

/// The finger drives of `config` on a built scene: its gain and force scales, its fixed
/// drive (`fingers`) and BimanDexGraspBench's per-joint gains (`finger_gains`). The
/// validator's scenes and `pipeline replay`'s share it.
pub fn drive_fingers(scene: &mut Scene, config: &ValidationConfig) -> Result<(), SceneError> {
    scene.scale_actuators(config.finger_kp_scale, config.finger_force_scale)?;
    if let Some(f) = &config.fingers {
        scene.set_finger_drive(
            f.kp,
            f.force_limit,
            f.distal_force_limit,
            f.armature,
            f.damping,
        )?;
    }
    if config.finger_gains == crate::validate::FingerGains::DexGraspBench {
        scene.set_dexgraspbench_fingers()?;
    }
    Ok(())
}

/// `build`'s scene at `density`, or, when `config` fixes the object's mass, at the density
/// that gives it with these pieces (MuJoCo's mass is density × volume; the column's density
/// stays its label).
pub fn build_at_object_mass<E: From<ValidateError>>(
    config: &ValidationConfig,
    density: f64,
    build: &dyn Fn(f64) -> Result<Scene, E>,
) -> Result<Scene, E> {
    let scene = build(density)?;
    if let Some(mass) = config.object_mass {
        let body = body_id(&scene.model, OBJECT_BODY)?;
        let at = scene.model.body_mass()[body];
        if at > 0.0 {
            return build(density * mass / at);
        }
    }
    Ok(scene)
}
