//! The kinematic tree and collision geoms of one hand, read from the compiled MJCF.
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Vector3};

use super::points::{self, HandPoint, Keypoint};
use super::rotation::quat_to_matrix;
use super::{mjcf, HandError, Side, JOINT_NAMES, LINK_NAMES, NUM_JOINTS, ROOT_JOINT};

/// One rigid link (an MJCF body) of the hand.
#[derive(Clone, Debug)]
pub struct Link {
    /// Unprefixed name (see [`super::LINK_NAMES`]).
    pub name: &'static str,
    /// Parent link index; `None` for the palm (the root).
    pub parent: Option<usize>,
    /// Body position in the parent frame (MuJoCo `body_pos`), metres. Unused for the palm.
    pub pos: Vector3<f64>,
    /// Body orientation relative to the parent (MuJoCo `body_quat` as a matrix).
    pub rot: Matrix3<f64>,
    /// The hinge joint that moves this link relative to its parent (index in
    /// [`super::JOINT_NAMES`]); `None` for the palm.
    pub joint: Option<usize>,
    // Forward-kinematics precomputation: rot · Rot(axis, θ) = k2 + cos θ · k0 + sin θ · k1.
    pub(crate) k0: Matrix3<f64>,
    pub(crate) k1: Matrix3<f64>,
    pub(crate) k2: Matrix3<f64>,
    /// Joint anchor expressed in the parent frame (pos + rot · anchor).
    pub(crate) anchor_in_parent: Vector3<f64>,
    /// Ancestor joints of this link (including its own), root first.
    pub(crate) chain: Vec<usize>,
    /// Fast path of forward kinematics: the body rotation is the identity and the joint
    /// axis is a coordinate axis (index, sign); `None` uses the general k0/k1/k2 form.
    pub(crate) fast_axis: Option<(usize, f64)>,
    /// The joint anchor is the link origin (then the link origin is the anchor).
    pub(crate) anchor_at_origin: bool,
}

/// One finger hinge joint.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Unprefixed name (see [`super::JOINT_NAMES`]).
    pub name: &'static str,
    /// The link it moves.
    pub link: usize,
    /// Unit axis in the link's frame (MuJoCo `jnt_axis`); positive angles rotate the link
    /// about it by the right-hand rule.
    pub axis: Vector3<f64>,
    /// Anchor point in the link's frame (MuJoCo `jnt_pos`), metres.
    pub anchor: Vector3<f64>,
    /// Lower and upper limit, radians.
    pub range: [f64; 2],
    /// MuJoCo's reference angle `qpos0` (the angle at which the link sits at its body
    /// pose); rotations use `q − qpos0`.
    pub qpos0: f64,
}

/// Shape of a collision primitive, in its own frame (centre at the origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GeomShape {
    /// A sphere of this radius.
    Sphere {
        /// Metres.
        radius: f64,
    },
    /// A capsule around the segment z ∈ [−half_length, half_length].
    Capsule {
        /// Metres.
        radius: f64,
        /// Half length of the core segment, metres.
        half_length: f64,
    },
    /// A box with these half extents along its x, y, z axes.
    Box {
        /// Metres.
        half: Vector3<f64>,
    },
}

impl GeomShape {
    /// Radius of the smallest sphere around the origin that contains the shape.
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            GeomShape::Sphere { radius } => radius,
            GeomShape::Capsule {
                radius,
                half_length,
            } => radius + half_length,
            GeomShape::Box { half } => half.norm(),
        }
    }

    /// Surface area, m².
    pub fn area(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            GeomShape::Sphere { radius } => 4.0 * PI * radius * radius,
            GeomShape::Capsule {
                radius,
                half_length,
            } => 4.0 * PI * radius * radius + 4.0 * PI * radius * half_length,
            GeomShape::Box { half } => 8.0 * (half.x * half.y + half.y * half.z + half.z * half.x),
        }
    }
}

/// One collision geom of the hand (every geom of the MJCF that can collide).
#[derive(Clone, Debug)]
pub struct Geom {
    /// Full MJCF name (prefixed), or `""` if unnamed.
    pub name: String,
    /// The link it is fixed to.
    pub link: usize,
    /// Shape in the geom frame.
    pub shape: GeomShape,
    /// Geom frame origin in the link frame (MuJoCo `geom_pos`), metres.
    pub pos: Vector3<f64>,
    /// Geom frame orientation in the link frame (MuJoCo `geom_quat` as a matrix).
    pub rot: Matrix3<f64>,
}

/// One Shadow hand: kinematic tree, collision geoms and hand points, all read from the
/// MuJoCo-compiled MJCF of [`super::mjcf`] by name. Immutable after loading; `Send +
/// Sync`, so one model can be shared by all worker threads.
#[derive(Clone, Debug)]
pub struct HandModel {
    pub(crate) side: Side,
    pub(crate) links: Vec<Link>,
    pub(crate) joints: Vec<Joint>,
    pub(crate) geoms: Vec<Geom>,
    pub(crate) contact_candidates: Vec<HandPoint>,
    pub(crate) keypoints: Vec<Keypoint>,
    pub(crate) self_pairs: Vec<[usize; 2]>,
}

fn vec3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The pairs of `geoms` (MuJoCo geom ids; returned as indices into that list) that
/// MuJoCo's collision detection considers: different bodies, not parent and child (unless
/// the model disables that filter), not excluded by `<contact><exclude>`, and
/// contype/conaffinity compatible.
fn colliding_pairs(model: &MjModel, geoms: &[usize]) -> Vec<[usize; 2]> {
    let ffi = model.ffi();
    let excludes: Vec<i32> = if ffi.nexclude > 0 {
        // SAFETY: MuJoCo allocates `nexclude` signatures in the compiled model.
        unsafe { std::slice::from_raw_parts(ffi.exclude_signature, ffi.nexclude as usize) }.to_vec()
    } else {
        Vec::new()
    };
    let filter_parent = ffi.opt.disableflags & (MjtDisableBit::mjDSBL_FILTERPARENT as i32) == 0;
    let (body, parent) = (model.geom_bodyid(), model.body_parentid());
    let (contype, conaff) = (model.geom_contype(), model.geom_conaffinity());
    let mut out = Vec::new();
    for (i, &g1) in geoms.iter().enumerate() {
        for (j, &g2) in geoms.iter().enumerate().skip(i + 1) {
            let (b1, b2) = (body[g1], body[g2]);
            if b1 == b2 {
                continue;
            }
            if filter_parent && (parent[b1 as usize] == b2 || parent[b2 as usize] == b1) {
                continue;
            }
            let (lo, hi) = (b1.min(b2), b1.max(b2));
            if excludes.contains(&((lo << 16) + hi)) {
                continue;
            }
            if contype[g1] & conaff[g2] == 0 && contype[g2] & conaff[g1] == 0 {
                continue;
            }
            out.push([i, j]);
        }
    }
    out
}

impl HandModel {
    /// Compiles the embedded MJCF of `side` with MuJoCo and reads the kinematic tree,
    /// joints and collision geoms from the compiled model, resolved by name.
    ///
    /// Errors if MuJoCo rejects the file, a body/joint of [`super::LINK_NAMES`] /
    /// [`super::JOINT_NAMES`] is missing, the palm has no free joint, a non-root link is
    /// not moved by exactly one hinge, or a collision geom is not a sphere, capsule or box.
    pub fn load(side: Side) -> Result<HandModel, HandError> {
        let model = MjModel::from_xml_string(mjcf(side)).map_err(|e| HandError::Compile {
            side,
            message: e.to_string(),
        })?;
        Self::from_mujoco(side, &model)
    }

    /// Reads a hand from an already compiled MuJoCo model holding exactly this hand (its
    /// bodies named `prefix + LINK_NAMES[i]`, joints `prefix + JOINT_NAMES[j]`).
    pub fn from_mujoco(side: Side, model: &MjModel) -> Result<HandModel, HandError> {
        let invalid = |message: String| HandError::Invalid { side, message };
        let (body_of_link, link_of_body) = link_bodies(side, model)?;
        check_root(side, model, body_of_link[0])?;
        let (joints, joint_of_link) = read_joints(side, model, &link_of_body)?;
        let links = read_links(
            side,
            model,
            &body_of_link,
            &link_of_body,
            &joints,
            &joint_of_link,
        )?;
        let nbody = model.ffi().nbody as usize;
        if nbody != LINK_NAMES.len() + 1 {
            return Err(invalid(format!(
                "expected {} bodies besides the world, found {}",
                LINK_NAMES.len(),
                nbody - 1
            )));
        }

        let (geoms, mj_geom) = read_collision_geoms(side, model, &link_of_body)?;
        let self_pairs = colliding_pairs(model, &mj_geom);
        let mut hand = HandModel {
            side,
            links,
            joints,
            geoms,
            contact_candidates: Vec::new(),
            keypoints: Vec::new(),
            self_pairs,
        };
        hand.contact_candidates = points::build_contact_candidates(&hand).map_err(invalid)?;
        hand.keypoints = points::build_keypoints(&hand).map_err(invalid)?;
        Ok(hand)
    }

    /// Which hand this is.
    pub fn side(&self) -> Side {
        self.side
    }

    /// The links, in [`super::LINK_NAMES`] order.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// The finger joints, in [`super::JOINT_NAMES`] order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The collision geoms (MuJoCo geom order).
    pub fn geoms(&self) -> &[Geom] {
        &self.geoms
    }

    /// Joint limits `[lower, upper]`, radians, in [`super::JOINT_NAMES`] order.
    pub fn joint_ranges(&self) -> [[f64; 2]; NUM_JOINTS] {
        let mut r = [[0.0; 2]; NUM_JOINTS];
        for (j, joint) in self.joints.iter().enumerate() {
            r[j] = joint.range;
        }
        r
    }

    /// Ancestor joints of `link` (including its own), from the palm outward: the joints
    /// whose motion moves a point fixed on the link.
    pub fn chain(&self, link: usize) -> &[usize] {
        &self.links[link].chain
    }
}

/// Each link's body id (in [`LINK_NAMES`] order) and each body's link, by name.
fn link_bodies(side: Side, model: &MjModel) -> Result<(Vec<usize>, Vec<Option<usize>>), HandError> {
    let prefix = side.prefix();
    let nbody = model.ffi().nbody as usize;
    let mut body_of_link = Vec::with_capacity(LINK_NAMES.len());
    let mut link_of_body = vec![None; nbody];
    for (i, name) in LINK_NAMES.iter().enumerate() {
        let full = format!("{prefix}{name}");
        let id = model
            .name_to_id(MjtObjBase::mjOBJ_BODY, &full)
            .ok_or(HandError::Missing {
                side,
                kind: "body",
                name: full,
            })?;
        body_of_link.push(id);
        link_of_body[id] = Some(i);
    }

    Ok((body_of_link, link_of_body))
}

/// Checks the root: a child of the world with one free joint.
fn check_root(side: Side, model: &MjModel, root_body: usize) -> Result<(), HandError> {
    let prefix = side.prefix();
    let invalid = |message: String| HandError::Invalid { side, message };
    if model.body_parentid()[root_body] != 0 {
        return Err(invalid(format!(
            "{prefix}palm must be a child of the world body"
        )));
    }
    let root_name = format!("{prefix}{ROOT_JOINT}");
    let root_joint = model
        .name_to_id(MjtObjBase::mjOBJ_JOINT, &root_name)
        .ok_or(HandError::Missing {
            side,
            kind: "joint",
            name: root_name.clone(),
        })?;
    if model.jnt_type()[root_joint] != MjtJoint::mjJNT_FREE
        || model.jnt_bodyid()[root_joint] as usize != root_body
        || model.body_jntnum()[root_body] != 1
    {
        return Err(invalid(format!(
            "{root_name} must be the only joint of {prefix}palm, a free joint"
        )));
    }

    Ok(())
}

/// The finger joints in [`JOINT_NAMES`] order, each a hinge alone on a hand link, and each
/// link's joint.
fn read_joints(
    side: Side,
    model: &MjModel,
    link_of_body: &[Option<usize>],
) -> Result<(Vec<Joint>, Vec<Option<usize>>), HandError> {
    let prefix = side.prefix();
    let invalid = |message: String| HandError::Invalid { side, message };
    let mut joints = Vec::with_capacity(NUM_JOINTS);
    let mut joint_of_link = vec![None; LINK_NAMES.len()];
    for (j, name) in JOINT_NAMES.iter().enumerate() {
        let full = format!("{prefix}{name}");
        let id = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, &full)
            .ok_or(HandError::Missing {
                side,
                kind: "joint",
                name: full.clone(),
            })?;
        if model.jnt_type()[id] != MjtJoint::mjJNT_HINGE {
            return Err(invalid(format!("{full} must be a hinge")));
        }
        let body = model.jnt_bodyid()[id] as usize;
        let link = link_of_body[body]
            .ok_or_else(|| invalid(format!("{full} is on a body that is not a hand link")))?;
        if model.body_jntnum()[body] != 1 {
            return Err(invalid(format!(
                "{prefix}{} must have exactly one joint",
                LINK_NAMES[link]
            )));
        }
        if joint_of_link[link].is_some() {
            return Err(invalid(format!(
                "two joints on {prefix}{}",
                LINK_NAMES[link]
            )));
        }
        joint_of_link[link] = Some(j);
        let axis = vec3(&model.jnt_axis()[id]).normalize();
        let range = model.jnt_range()[id];
        let qpos0 = model.qpos0()[model.jnt_qposadr()[id] as usize];
        joints.push(Joint {
            name,
            link,
            axis,
            anchor: vec3(&model.jnt_pos()[id]),
            range,
            qpos0,
        });
    }

    Ok((joints, joint_of_link))
}

/// The links in [`LINK_NAMES`] order (each after its parent), with their kinematic
/// constants: the rotation split along the joint axis, the chain of joints from the root.
fn read_links(
    side: Side,
    model: &MjModel,
    body_of_link: &[usize],
    link_of_body: &[Option<usize>],
    joints: &[Joint],
    joint_of_link: &[Option<usize>],
) -> Result<Vec<Link>, HandError> {
    let prefix = side.prefix();
    let invalid = |message: String| HandError::Invalid { side, message };
    let mut links: Vec<Link> = Vec::with_capacity(LINK_NAMES.len());
    for (i, name) in LINK_NAMES.iter().enumerate() {
        let body = body_of_link[i];
        let pos = vec3(&model.body_pos()[body]);
        let rot = quat_to_matrix(&model.body_quat()[body]);
        let (parent, joint) = if i == 0 {
            (None, None)
        } else {
            let parent_body = model.body_parentid()[body] as usize;
            let parent = link_of_body[parent_body].ok_or_else(|| {
                invalid(format!(
                    "{prefix}{name} hangs from a body that is not a hand link"
                ))
            })?;
            if parent >= i {
                return Err(invalid(format!(
                    "{prefix}{name} comes before its parent in LINK_NAMES"
                )));
            }
            let joint = joint_of_link[i]
                .ok_or_else(|| invalid(format!("{prefix}{name} has no finger joint")))?;
            (Some(parent), Some(joint))
        };
        let (k0, k1, k2, anchor_in_parent, chain) = match joint {
            None => (
                rot,
                Matrix3::zeros(),
                Matrix3::zeros(),
                Vector3::zeros(),
                Vec::new(),
            ),
            Some(j) => {
                let a = joints[j].axis;
                let aat = a * a.transpose();
                let k2 = rot * aat;
                let k0 = rot - k2;
                let k1 = rot * skew(&a);
                let mut chain = links[parent.unwrap()].chain.clone();
                chain.push(j);
                (k0, k1, k2, pos + rot * joints[j].anchor, chain)
            }
        };
        let fast_axis = joint.and_then(|j| {
            let a = joints[j].axis;
            let k = a.iamax();
            let exact = (a[k].abs() - 1.0).abs() < 1e-15 && (a.norm_squared() - 1.0).abs() < 1e-15;
            (exact && rot == Matrix3::identity()).then(|| (k, a[k].signum()))
        });
        let anchor_at_origin = joint.is_none_or(|j| joints[j].anchor == Vector3::zeros());
        links.push(Link {
            name,
            parent,
            pos,
            rot,
            joint,
            k0,
            k1,
            k2,
            anchor_in_parent,
            chain,
            fast_axis,
            anchor_at_origin,
        });
    }
    Ok(links)
}

/// Every geom that can collide, with its MuJoCo geom id.
fn read_collision_geoms(
    side: Side,
    model: &MjModel,
    link_of_body: &[Option<usize>],
) -> Result<(Vec<Geom>, Vec<usize>), HandError> {
    let invalid = |message: String| HandError::Invalid { side, message };
    let ngeom = model.ffi().ngeom as usize;
    let mut geoms = Vec::new();
    let mut mj_geom = Vec::new();
    for g in 0..ngeom {
        if model.geom_contype()[g] == 0 && model.geom_conaffinity()[g] == 0 {
            continue;
        }
        let name = model
            .id_to_name(MjtObjBase::mjOBJ_GEOM, g)
            .unwrap_or("")
            .to_string();
        let body = model.geom_bodyid()[g] as usize;
        let link = link_of_body
            .get(body)
            .copied()
            .flatten()
            .ok_or_else(|| invalid(format!("collision geom `{name}` is not on a hand link")))?;
        let size = model.geom_size()[g];
        let shape = match model.geom_type()[g] {
            MjtGeomBase::mjGEOM_SPHERE => GeomShape::Sphere { radius: size[0] },
            MjtGeomBase::mjGEOM_CAPSULE => GeomShape::Capsule { radius: size[0], half_length: size[1] },
            MjtGeomBase::mjGEOM_BOX => GeomShape::Box { half: vec3(&size) },
            other => return Err(invalid(format!("collision geom `{name}` has type {other:?}; only sphere, capsule, box are supported"))),
        };
        mj_geom.push(g);
        geoms.push(Geom {
            name,
            link,
            shape,
            pos: vec3(&model.geom_pos()[g]),
            rot: quat_to_matrix(&model.geom_quat()[g]),
        });
    }
    if geoms.is_empty() {
        return Err(invalid("no collision geoms".into()));
    }

    Ok((geoms, mj_geom))
}
