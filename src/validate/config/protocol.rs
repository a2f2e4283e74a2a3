//! The protocols: which load tests follow the grasp stages, in which directions, with
//! which physics preset.
use serde::{Deserialize, Serialize};

use crate::scene::PhysicsOptions;

/// Which load tests follow the grasp stages, with which physics and pass criteria. Each
/// protocol's settings are in [`ValidationConfig::for_protocol`]; docs/validation.md maps
/// them, setting by setting, to the validator they follow.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum,
)]
pub enum Protocol {
    /// Strict six-direction gravity test: gravity along −z, +z, +x, −x, +y, −y of the
    /// object (grasp) frame in turn (the directions of the Isaac Gym validators), with
    /// DexGraspBench's pass limits (5 cm, 15°, contact) and stages. Not the Isaac validator:
    /// that one is `bimangrasp`.
    #[serde(rename = "gravity6")]
    #[value(name = "gravity6")]
    Gravity6,
    /// BimanDexGraspBench's `fc` test, setting by setting where MuJoCo allows: its finger
    /// gains, no gravity, 1 N along −x, +x, −y, +y, −z, +z on a 0.1 kg object, 1 s stages
    /// of 25 targets, the pose checked every 0.2 s (5 cm, 15°, no contact needed), gated at
    /// the pregrasp (1 cm), its contact softness and noslip, the hands on its PD-held dummy
    /// arms and with its collision geometry (Menagerie's primitives, the distal links'
    /// hulls).
    #[serde(rename = "force6")]
    #[value(name = "force6")]
    Force6,
    /// BimanGrasp's (DexGraspNet's) Isaac Gym validator mapped onto MuJoCo: friction 3,
    /// finger kp 1000 with the authors' hand files' force limits (±0.9 N·m, ±0.7245 on J1),
    /// elliptic friction cones with impratio 10 (stiff against slip, as PhysX's rigid
    /// friction), the contact-normal squeeze, gravity along the six axes for 2 s each from the grasp
    /// pose, success = a hand still touches the object (within PhysX's 1 cm contact offset).
    #[serde(rename = "bimangrasp")]
    #[value(name = "bimangrasp")]
    Bimangrasp,
    /// `force6` as it was until 2026-12-20: gravity −z and m·g side forces, the hand files'
    /// finger gains, 0.4 s stages once, the pose checked at the end with contact required,
    /// gated at the grasp pose (1 cm, hand–hand 2 mm).
    #[serde(rename = "force6-v1")]
    #[value(name = "force6-v1")]
    Force6V1,
    /// `bimangrasp` as it was until 2026-12-20: fingers without a force limit, pyramidal
    /// cones at impratio 1, MuJoCo's own contacts only.
    #[serde(rename = "bimangrasp-v1")]
    #[value(name = "bimangrasp-v1")]
    BimangraspV1,
    /// `force6` as it was until 2026-12-24: mocap wrists, held exactly, and the hands'
    /// collision geometry our own primitives (the optimiser's).
    #[serde(rename = "force6-v2")]
    #[value(name = "force6-v2")]
    Force6V2,
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Protocol::Gravity6 => "gravity6",
            Protocol::Force6 => "force6",
            Protocol::Bimangrasp => "bimangrasp",
            Protocol::Force6V1 => "force6-v1",
            Protocol::BimangraspV1 => "bimangrasp-v1",
            Protocol::Force6V2 => "force6-v2",
        })
    }
}

/// One hold test: the direction of gravity and of the extra force on the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadTest {
    /// Short name used in tables: `-z`, `+x`, ..., or `gravity`.
    pub name: &'static str,
    /// Unit direction of gravity.
    pub gravity_dir: [f64; 3],
    /// Unit direction of the extra force on the object (zero: none).
    pub force_dir: [f64; 3],
}

const AXES: [(&str, [f64; 3]); 6] = [
    ("-z", [0.0, 0.0, -1.0]),
    ("+z", [0.0, 0.0, 1.0]),
    ("+x", [1.0, 0.0, 0.0]),
    ("-x", [-1.0, 0.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
];

impl Protocol {
    /// The hold tests in the order they are run and reported.
    pub fn tests(self) -> Vec<LoadTest> {
        match self {
            Protocol::Gravity6 | Protocol::Bimangrasp | Protocol::BimangraspV1 => AXES
                .iter()
                .map(|&(name, d)| LoadTest {
                    name,
                    gravity_dir: d,
                    force_dir: [0.0; 3],
                })
                .collect(),
            Protocol::Force6 | Protocol::Force6V1 | Protocol::Force6V2 => {
                let down = [0.0, 0.0, -1.0];
                let mut v = vec![LoadTest {
                    name: "gravity",
                    gravity_dir: down,
                    force_dir: [0.0; 3],
                }];
                v.extend(AXES.iter().map(|&(name, d)| LoadTest {
                    name,
                    gravity_dir: down,
                    force_dir: d,
                }));
                v
            }
        }
    }

    /// The physics each protocol is defined with.
    pub fn physics(self) -> PhysicsOptions {
        match self {
            Protocol::Gravity6 => PhysicsOptions {
                friction_everywhere: true,
                ..PhysicsOptions::isaac_like()
            },
            Protocol::Force6V1 => PhysicsOptions {
                friction_everywhere: true,
                ..PhysicsOptions::dexgraspbench()
            },
            // DexGraspBench's hand geoms' contact softness and its two noslip iterations, its
            // dummy arms and its hand geometry.
            Protocol::Force6 => PhysicsOptions {
                wrists: crate::scene::Wrists::Arms,
                hand_geometry: crate::scene::HandGeometry::Dexgraspbench,
                ..Protocol::Force6V2.physics()
            },
            Protocol::Force6V2 => PhysicsOptions {
                friction_everywhere: true,
                noslip_iterations: 2,
                hand_solref: Some([0.005, 1.0]),
                hand_solimp: Some([0.5, 0.99, 0.0001]),
                ..PhysicsOptions::dexgraspbench()
            },
            // PhysX's friction is rigid, MuJoCo's soft: elliptic cones with impratio 10 make
            // friction stiff against slip, as MuJoCo recommends for grasping (and
            // DexGraspBench uses); docs/validation.md has the measurements.
            Protocol::Bimangrasp => PhysicsOptions {
                cone: crate::scene::Cone::Elliptic,
                impratio: 10.0,
                ..PhysicsOptions::bimangrasp()
            },
            Protocol::BimangraspV1 => PhysicsOptions::bimangrasp(),
        }
    }
}

/// The loads of the hold tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loads {
    /// The protocol's own (see [`Protocol::tests`]).
    #[default]
    Protocol,
    /// DexGraspBench's: no gravity in any phase, and a force of `newtons` on the object
    /// along −x, +x, −y, +y, −z, +z in turn (its `10 · obj_mass` with its 0.1 kg: 1 N).
    ForceOnly { newtons: f64 },
}

impl Loads {
    pub(super) fn is_protocol(&self) -> bool {
        *self == Loads::Protocol
    }
}

/// DexGraspBench's six force directions, in its order.
pub(super) const FORCE_ONLY: [(&str, [f64; 3]); 6] = [
    ("-x", [-1.0, 0.0, 0.0]),
    ("+x", [1.0, 0.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-z", [0.0, 0.0, -1.0]),
    ("+z", [0.0, 0.0, 1.0]),
];
