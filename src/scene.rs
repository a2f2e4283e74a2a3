//! MuJoCo scenes: two Shadow hands plus an object, built with MjSpec.
//!
//! The object is a free body made of its convex pieces (inline mesh vertices, so a saved
//! scene is one standalone file), with density ρ in kg/m³. Each hand is its own MJCF
//! (`models/`), attached through MjSpec into a frame at the wrist pose; its free root joint
//! is removed, so the palm is held rigidly at that pose (the "hands fixed" of the Isaac Gym
//! validators). Finger joints are position-controlled by the hand files' actuators.
use std::fmt::Write as _;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{UnitQuaternion, Vector3};

use crate::hand::{self, Side};
use crate::object::Mesh;

/// Name of the object body and of its free joint in every scene.
pub const OBJECT_BODY: &str = "object";
/// Name of the object's free joint.
pub const OBJECT_JOINT: &str = "object_root";
/// Prefix of the names of the object's geoms (`object_geom0`, one per convex piece).
const OBJECT_GEOM: &str = "object_geom";

mod layout;
mod physics;

pub use layout::{Arm, ArmLayout, JointLayout};
pub use physics::{Cone, FrictionCombine, HandGeometry, Integrator, PhysicsOptions, Wrists};

/// Where a hand is held: the palm frame in world coordinates and its 22 finger joints
/// (order of [`JOINT_NAMES`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HandPlacement {
    pub side: Side,
    pub position: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
    pub joints: [f64; 22],
}

impl HandPlacement {
    /// A hand held at `pose` (palm frame and finger joints, as the optimiser writes them).
    pub fn from_pose(side: Side, pose: &crate::hand::HandPose) -> Self {
        HandPlacement {
            side,
            position: pose.translation,
            rotation: UnitQuaternion::from_matrix(&pose.rotation()),
            joints: pose.joints,
        }
    }

    /// The two hands on either side of an object of bounding radius `radius` centred at the
    /// origin: palms facing the object along ±x, fingers up, in the open pose. The right
    /// hand stands at +x, the left one at −x (its mirror image).
    pub fn facing_pair(radius: f64) -> [HandPlacement; 2] {
        // Palm −y faces the object, palm z points up; x completes the right-handed frame.
        let standoff = radius + 0.04;
        let frame = |y_world: Vector3<f64>| {
            let z = Vector3::z();
            let x = y_world.cross(&z);
            let m = nalgebra::Matrix3::from_columns(&[x, y_world, z]);
            UnitQuaternion::from_matrix(&m)
        };
        [
            HandPlacement {
                side: Side::Left,
                position: Vector3::new(-standoff, 0.0, -0.06),
                rotation: frame(-Vector3::x()),
                joints: hand::OPEN_POSE,
            },
            HandPlacement {
                side: Side::Right,
                position: Vector3::new(standoff, 0.0, -0.06),
                rotation: frame(Vector3::x()),
                joints: hand::OPEN_POSE,
            },
        ]
    }
}

/// The object of a scene: its convex pieces (in the object frame) and density.
#[derive(Debug, Clone, Copy)]
pub struct SceneObject<'a> {
    pub name: &'a str,
    pub pieces: &'a [Mesh],
    /// kg/m³.
    pub density: f64,
    /// Initial object position in the world, m.
    pub position: [f64; 3],
}

/// A named pose of the scene written as a MuJoCo keyframe: finger joints for each hand
/// (in the order of the scene's hands), used as qpos and as position-actuator targets.
#[derive(Debug, Clone)]
pub struct Keyframe {
    pub name: String,
    pub joints: Vec<[f64; 22]>,
}

/// Errors building a scene; each names the part that failed.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("MuJoCo rejected the {what}: {message}")]
    Mujoco { what: String, message: String },
    #[error("the object `{0}` has no convex pieces to collide with")]
    NoPieces(String),
    #[error("a scene holds at most one hand of each side (got two {0:?} hands)")]
    DuplicateSide(Side),
    #[error("keyframe `{name}` has {got} joint vectors for {want} hands")]
    KeyframeHands {
        name: String,
        got: usize,
        want: usize,
    },
}

fn mujoco_err(what: &str) -> impl Fn(MjEditError) -> SceneError + '_ {
    move |e| SceneError::Mujoco {
        what: what.to_string(),
        message: e.to_string(),
    }
}

/// A built scene: the MjSpec (for saving) and its compiled model.
pub struct Scene {
    pub spec: MjSpec,
    pub model: MjModel,
    /// The sides of the hands, in the order given.
    pub sides: Vec<Side>,
}

impl Scene {
    /// Builds the scene: hands (at most one per side), an optional object, physics
    /// options, and keyframes. The first keyframe (if any) is also the scene's initial
    /// state in the viewer.
    pub fn build(
        hands: &[HandPlacement],
        object: Option<&SceneObject>,
        physics: &PhysicsOptions,
        keyframes: &[Keyframe],
    ) -> Result<Scene, SceneError> {
        Self::build_with(hands, object, physics, keyframes, false)
    }

    /// A scene for the validator: the palms are mocap bodies, so one compiled model serves
    /// every grasp of an object and each simulation sets the wrist poses in its own MjData
    /// (`mocap_pos` / `mocap_quat`, in the order of `sides`). The hands start at the world
    /// origin in the open pose.
    pub fn build_mocap(
        sides: &[Side],
        object: Option<&SceneObject>,
        physics: &PhysicsOptions,
    ) -> Result<Scene, SceneError> {
        let hands: Vec<HandPlacement> = sides
            .iter()
            .map(|&side| HandPlacement {
                side,
                position: Vector3::zeros(),
                rotation: UnitQuaternion::identity(),
                joints: hand::OPEN_POSE,
            })
            .collect();
        Self::build_with(&hands, object, physics, &[], true)
    }

    fn build_with(
        hands: &[HandPlacement],
        object: Option<&SceneObject>,
        physics: &PhysicsOptions,
        keyframes: &[Keyframe],
        mocap_palms: bool,
    ) -> Result<Scene, SceneError> {
        for (i, h) in hands.iter().enumerate() {
            if hands[..i].iter().any(|o| o.side == h.side) {
                return Err(SceneError::DuplicateSide(h.side));
            }
        }
        let arms: Vec<Side> = match physics.wrists {
            Wrists::Mocap => Vec::new(),
            Wrists::Arms => hands.iter().map(|h| h.side).collect(),
        };
        let root = root_xml(object, physics, &arms)?;
        let mut spec = MjSpec::from_xml_string(&root).map_err(mujoco_err("scene root"))?;
        for h in hands {
            attach_hand(&mut spec, h, physics, !arms.is_empty(), mocap_palms)?;
        }
        set_contact_properties(&mut spec, physics);
        let model = spec.compile().map_err(mujoco_err("scene"))?;
        let sides: Vec<Side> = hands.iter().map(|h| h.side).collect();
        if keyframes.is_empty() {
            return Ok(Scene { spec, model, sides });
        }
        add_keyframes(&mut spec, &model, (hands, &sides, &arms), keyframes)?;
        let model = spec.compile().map_err(mujoco_err("scene with keyframes"))?;
        Ok(Scene { spec, model, sides })
    }

    /// Multiplies every actuator's position gain kp (gain and bias terms) by `kp_scale` and
    /// its force limits by `force_scale`, then recompiles: the validator's stiffer fingers,
    /// kept in saved scenes too so a replay shows what was validated.
    pub fn scale_actuators(&mut self, kp_scale: f64, force_scale: f64) -> Result<(), SceneError> {
        if kp_scale == 1.0 && force_scale == 1.0 {
            return Ok(());
        }
        for a in self.spec.actuator_iter_mut() {
            if crate::dummy_arm::is_arm_element(a.name()) {
                continue;
            }
            a.gainprm_mut()[0] *= kp_scale;
            a.biasprm_mut()[1] *= kp_scale;
            let f = a.forcerange_mut();
            f[0] *= force_scale;
            f[1] *= force_scale;
        }
        self.model = self
            .spec
            .compile()
            .map_err(mujoco_err("scene with scaled actuators"))?;
        Ok(())
    }

    /// Sets every actuator's position gain to `kp` (gain and bias terms, no velocity
    /// term), its force limit to ±`force_limit` (None: unlimited; the distal J1 actuators
    /// ±`distal_force_limit` where given), and every hinge joint's armature and damping; then
    /// recompiles. The validator's `fingers` drive (`bimangrasp`).
    pub fn set_finger_drive(
        &mut self,
        kp: f64,
        force_limit: Option<f64>,
        distal_force_limit: Option<f64>,
        armature: f64,
        damping: f64,
    ) -> Result<(), SceneError> {
        for a in self.spec.actuator_iter_mut() {
            if crate::dummy_arm::is_arm_element(a.name()) {
                continue;
            }
            a.gainprm_mut()[0] = kp;
            a.biasprm_mut()[1] = -kp;
            a.biasprm_mut()[2] = 0.0;
            let distal = a.name().ends_with("J1");
            match if distal {
                distal_force_limit.or(force_limit)
            } else {
                force_limit
            } {
                Some(l) => {
                    a.set_forcelimited(mujoco_rs::wrappers::mj_editing::MjtLimited::mjLIMITED_TRUE);
                    *a.forcerange_mut() = [-l, l];
                }
                None => {
                    a.set_forcelimited(mujoco_rs::wrappers::mj_editing::MjtLimited::mjLIMITED_FALSE)
                }
            }
        }
        for j in self.spec.joint_iter_mut() {
            if j.type_() == MjtJoint::mjJNT_HINGE && !crate::dummy_arm::is_arm_element(j.name()) {
                j.set_armature(armature);
                j.damping_mut()[0] = damping;
            }
        }
        self.model = self
            .spec
            .compile()
            .map_err(mujoco_err("scene with set finger drives"))?;
        Ok(())
    }

    /// BimanDexGraspBench's finger drives, per joint ([`crate::hand::dexgraspbench_drive`]:
    /// position gain and force limit by joint, no velocity term) and its finger joints'
    /// damping 0.05, armature 0.0002 and frictionloss 0.01; then recompiles.
    pub fn set_dexgraspbench_fingers(&mut self) -> Result<(), SceneError> {
        for a in self.spec.actuator_iter_mut() {
            if crate::dummy_arm::is_arm_element(a.name()) {
                continue;
            }
            let (kp, limit) = crate::hand::dexgraspbench_drive(a.name());
            a.gainprm_mut()[0] = kp;
            a.biasprm_mut()[1] = -kp;
            a.biasprm_mut()[2] = 0.0;
            a.set_forcelimited(mujoco_rs::wrappers::mj_editing::MjtLimited::mjLIMITED_TRUE);
            *a.forcerange_mut() = [-limit, limit];
        }
        for j in self.spec.joint_iter_mut() {
            if j.type_() == MjtJoint::mjJNT_HINGE && !crate::dummy_arm::is_arm_element(j.name()) {
                j.set_armature(0.0002);
                j.damping_mut()[0] = 0.05;
                j.set_frictionloss(0.01);
            }
        }
        self.model = self
            .spec
            .compile()
            .map_err(mujoco_err("scene with DexGraspBench's finger drives"))?;
        Ok(())
    }

    /// The scene as one standalone MJCF document (opens in `python -m mujoco.viewer`).
    pub fn to_xml(&self) -> Result<String, SceneError> {
        let xml = self
            .spec
            .save_xml_string(1 << 24)
            .map_err(mujoco_err("scene export"))?;
        Ok(name_attached_defaults(&xml))
    }
}

/// Attaches the hand of `h` to `spec`: its geometry (ours or the benchmark's), its root
/// joint removed, its palm's contacts with its child links excluded; at the wrist pose in
/// the world (a mocap palm with `mocap_palms`) or, `on_arms`, on its dummy arm's flange.
fn attach_hand(
    spec: &mut MjSpec,
    h: &HandPlacement,
    physics: &PhysicsOptions,
    on_arms: bool,
    mocap_palms: bool,
) -> Result<(), SceneError> {
    let text = match physics.hand_geometry {
        HandGeometry::Ours => hand::mjcf(h.side).to_string(),
        HandGeometry::Dexgraspbench => {
            crate::dexgraspbench_geometry::apply(hand::mjcf(h.side), h.side.prefix())
        }
    };
    // On the benchmark's arms every hand body compensates gravity, as there.
    let text = if !on_arms {
        text
    } else {
        text.replace("<body name=", "<body gravcomp=\"1\" name=")
    };
    let mut hand_spec = MjSpec::from_xml_string(&text).map_err(mujoco_err("hand model"))?;
    let root_joint = format!("{}root", h.side.prefix());
    if let Some(joint) = hand_spec.joint_mut(&root_joint) {
        // SAFETY: the handle is not used after the deletion, and nothing else refers
        // to the joint.
        unsafe { joint.delete() }.map_err(mujoco_err("hand root joint"))?;
    }
    // With its root joint gone the palm is welded to the world, and MuJoCo's
    // parent–child contact filter does not apply to the world: exclude the palm's
    // contacts with its child links explicitly, as the filter did before.
    let palm = format!("{}palm", h.side.prefix());
    let children = palm_children(&mut hand_spec, &palm)?;
    for child in &children {
        hand_spec
            .add_exclude()
            .with_bodyname1(&palm)
            .with_bodyname2(child);
    }
    if mocap_palms && !on_arms {
        let body = hand_spec
            .body_mut(&palm)
            .ok_or_else(|| SceneError::Mujoco {
                what: "hand model".into(),
                message: format!("no body named {palm}"),
            })?;
        body.set_mocap(true);
    }
    let frame = if !on_arms {
        let q = h.rotation.quaternion();
        spec.world_body_mut()
            .add_frame()
            .with_pos([h.position.x, h.position.y, h.position.z])
            .with_quat([q.w, q.i, q.j, q.k])
    } else {
        // On its arm: the palm at the last link's offset, placed by the arm's joints.
        let flange = crate::dummy_arm::flange_body(h.side.prefix());
        spec.body_mut(&flange)
            .ok_or_else(|| SceneError::Mujoco {
                what: "dummy arm".into(),
                message: format!("no body named {flange}"),
            })?
            .add_frame()
            .with_pos([0.0, 0.0, crate::dummy_arm::PALM_OFFSET])
    };
    frame
        .attach_by_deep_copy(&mut hand_spec, "", "")
        .map_err(mujoco_err("hand attachment"))?;
    Ok(())
}

/// The physics options' contact settings on the geoms: friction everywhere (the hands'
/// own, the object's combined with it) and the hands' contact softness.
fn set_contact_properties(spec: &mut MjSpec, physics: &PhysicsOptions) {
    if physics.friction_everywhere {
        let hand = physics.hand_friction.unwrap_or(physics.friction[0]);
        let contact = physics.friction_combine.combine(hand, physics.friction[0]);
        for g in spec.geom_iter_mut() {
            let is_object = g.name().starts_with(OBJECT_GEOM);
            let mut friction = physics.friction;
            friction[0] = if is_object { contact } else { hand };
            *g.friction_mut() = friction;
            if physics.condim == 3 {
                g.set_condim(3);
            }
            // The object's value must decide its contacts with a hand, whichever is
            // larger: MuJoCo takes a higher-priority geom's friction as it is.
            if physics.hand_friction.is_some() && is_object {
                g.set_priority(1);
            }
        }
    }
    if physics.hand_solref.is_some() || physics.hand_solimp.is_some() {
        for g in spec.geom_iter_mut() {
            if !(g.name().starts_with("rh_") || g.name().starts_with("lh_")) {
                continue;
            }
            if let Some(r) = physics.hand_solref {
                let sr = g.solref_mut();
                sr[0] = r[0];
                sr[1] = r[1];
            }
            if let Some(i) = physics.hand_solimp {
                let si = g.solimp_mut();
                si[0] = i[0];
                si[1] = i[1];
                si[2] = i[2];
            }
        }
    }
}

/// Adds `keyframes` to `spec` (compiled as `model`): each key's finger joints and targets
/// for the `hands` (on `sides`), and on the dummy arms (`arms`) the arm joints placing each
/// wrist.
fn add_keyframes(
    spec: &mut MjSpec,
    model: &MjModel,
    (hands, sides, arms): (&[HandPlacement], &[Side], &[Side]),
    keyframes: &[Keyframe],
) -> Result<(), SceneError> {
    let layout = JointLayout::new(model, sides)?;
    let arm_layout = ArmLayout::new(model, arms)?;
    for key in keyframes {
        if key.joints.len() != hands.len() {
            return Err(SceneError::KeyframeHands {
                name: key.name.clone(),
                got: key.joints.len(),
                want: hands.len(),
            });
        }
        let mut qpos = model.qpos0().to_vec();
        let mut ctrl = vec![0.0; model.ffi().nu as usize];
        layout.write(&key.joints, &mut qpos, &mut ctrl);
        for (arm, h) in arm_layout.arms.iter().zip(hands) {
            arm.place(
                &h.rotation.to_rotation_matrix().into_inner(),
                &h.position,
                &mut qpos,
                &mut ctrl,
            );
        }
        let k = spec.add_key().with_name(&key.name);
        k.set_qpos(&qpos);
        k.set_ctrl(&ctrl);
    }
    Ok(())
}

/// Names of the bodies whose parent is `palm` in a hand spec.
fn palm_children(hand_spec: &mut MjSpec, palm: &str) -> Result<Vec<String>, SceneError> {
    let model = hand_spec.compile().map_err(mujoco_err("hand model"))?;
    let palm_id = model
        .name_to_id(MjtObjBase::mjOBJ_BODY, palm)
        .ok_or_else(|| SceneError::Mujoco {
            what: "hand model".into(),
            message: format!("no body named {palm}"),
        })?;
    Ok((0..model.ffi().nbody as usize)
        .filter(|&b| b != palm_id && model.body_parentid()[b] as usize == palm_id)
        .filter_map(|b| {
            model
                .id_to_name(MjtObjBase::mjOBJ_BODY, b)
                .map(str::to_string)
        })
        .collect())
}

/// MuJoCo 3.17 saves the top-level default class of each spec attached with an empty
/// prefix as a nested `<default>` without a name, which its own parser then refuses
/// ("empty class name"). Our hand files keep every setting in named classes, so naming
/// those wrappers changes nothing but makes the file load; `tests/it/scene.rs` checks that
/// the saved scene compiles to the same model.
fn name_attached_defaults(xml: &str) -> String {
    const UNNAMED: &str = "\n    <default>\n";
    let mut out = String::with_capacity(xml.len() + 64);
    let mut rest = xml;
    let mut k = 0;
    while let Some(i) = rest.find(UNNAMED) {
        out.push_str(&rest[..i]);
        let _ = write!(out, "\n    <default class=\"attached_main{k}\">\n");
        rest = &rest[i + UNNAMED.len()..];
        k += 1;
    }
    out.push_str(rest);
    out
}

/// The scene's own MJCF: options, light, and the object body with its convex pieces.
/// `arms`: the sides whose dummy arms ([`crate::dummy_arm`]) the world holds.
fn root_xml(
    object: Option<&SceneObject>,
    physics: &PhysicsOptions,
    arms: &[Side],
) -> Result<String, SceneError> {
    let p = physics;
    let cone = match p.cone {
        Cone::Pyramidal => "pyramidal",
        Cone::Elliptic => "elliptic",
    };
    let mut xml = String::new();
    let _ = write!(
        xml,
        r#"<mujoco model="dualgrasp_scene">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{}" integrator="{}" cone="{cone}" impratio="{}" iterations="{}" noslip_iterations="{}" gravity="{} {} {}"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <statistic center="0 0 0" extent="0.4"/>
"#,
        p.timestep,
        p.integrator.mjcf(),
        p.impratio,
        p.iterations,
        p.noslip_iterations,
        p.gravity[0],
        p.gravity[1],
        p.gravity[2],
    );
    if let Some(obj) = object {
        if obj.pieces.is_empty() {
            return Err(SceneError::NoPieces(obj.name.to_string()));
        }
        xml.push_str("  <asset>\n");
        for (i, piece) in obj.pieces.iter().enumerate() {
            let _ = write!(xml, r#"    <mesh name="object_piece{i}" vertex=""#);
            for (j, v) in piece.vertices.iter().enumerate() {
                if j > 0 {
                    xml.push(' ');
                }
                let _ = write!(xml, "{} {} {}", v.x, v.y, v.z);
            }
            xml.push_str("\"/>\n");
        }
        xml.push_str("  </asset>\n");
    }
    xml.push_str(
        "  <worldbody>\n    <light name=\"top\" pos=\"0 0 1.5\" dir=\"0 0 -1\" directional=\"true\"/>\n",
    );
    if let Some(obj) = object {
        let [x, y, z] = obj.position;
        let _ = writeln!(xml, r#"    <body name="{OBJECT_BODY}" pos="{x} {y} {z}">"#);
        let _ = writeln!(xml, r#"      <freejoint name="{OBJECT_JOINT}"/>"#);
        for i in 0..obj.pieces.len() {
            let _ = writeln!(
                xml,
                r#"      <geom name="{OBJECT_GEOM}{i}" type="mesh" mesh="object_piece{i}" density="{}" friction="{} {} {}" condim="{}" rgba="0.85 0.55 0.2 1"/>"#,
                obj.density, p.friction[0], p.friction[1], p.friction[2], p.condim
            );
        }
        xml.push_str("    </body>\n");
    }
    let chains: Vec<(String, String)> = arms
        .iter()
        .map(|s| crate::dummy_arm::mjcf(s.prefix()))
        .collect();
    for (bodies, _) in &chains {
        xml.push_str(bodies);
    }
    xml.push_str("  </worldbody>\n");
    if !chains.is_empty() {
        xml.push_str("  <actuator>\n");
        for (_, actuators) in &chains {
            xml.push_str(actuators);
        }
        xml.push_str("  </actuator>\n");
    }
    xml.push_str("</mujoco>\n");
    Ok(xml)
}
