//! The physics options of a scene: integrator, friction cone and combination, solver,
//! the hands' geometry and how the wrists are held, with the protocols' presets.
use serde::{Deserialize, Serialize};

/// MuJoCo's integrator choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    Euler,
    Implicitfast,
    Implicit,
    Rk4,
}

impl Integrator {
    pub(super) fn mjcf(self) -> &'static str {
        match self {
            Integrator::Euler => "Euler",
            Integrator::Implicitfast => "implicitfast",
            Integrator::Implicit => "implicit",
            Integrator::Rk4 => "RK4",
        }
    }
}

/// Friction cone model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cone {
    Pyramidal,
    Elliptic,
}

/// How a hand–object contact's sliding friction comes from the hand's and the object's
/// values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCombine {
    /// The larger of the two (MuJoCo's rule for geoms of equal priority).
    #[default]
    Max,
    /// Their mean, (a + b) / 2: PhysX's default (`PxCombineMode::eAVERAGE`), which Isaac Gym
    /// leaves in place, so an Isaac validator with hand friction 3 and object friction μ
    /// runs its hand–object contacts at (3 + μ) / 2.
    Average,
}

impl FrictionCombine {
    fn is_max(&self) -> bool {
        *self == FrictionCombine::Max
    }

    /// The sliding friction of a contact between a hand geom at `hand` and an object geom
    /// at `object`.
    pub fn combine(&self, hand: f64, object: f64) -> f64 {
        match self {
            FrictionCombine::Max => hand.max(object),
            FrictionCombine::Average => 0.5 * (hand + object),
        }
    }
}

/// Physics settings of a scene. Three documented presets: [`PhysicsOptions::gravity6`]
/// (friction 3 of the Isaac Gym validators on DexGraspBench's MuJoCo step, for the strict
/// `gravity6` protocol), [`PhysicsOptions::dexgraspbench`] (the stricter MuJoCo protocol)
/// and [`PhysicsOptions::bimangrasp`] (the Isaac Gym validator whose numbers the BimanGrasp
/// table reports, mapped onto MuJoCo).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsOptions {
    /// Simulation step, seconds.
    pub timestep: f64,
    pub integrator: Integrator,
    pub cone: Cone,
    /// Ratio of frictional to normal constraint impedance (MuJoCo `impratio`).
    pub impratio: f64,
    /// Sliding, torsional, rolling friction of the object's geoms (MuJoCo takes the
    /// larger of the two geoms' values for a contact).
    pub friction: [f64; 3],
    /// Contact dimensionality of the object's geoms (3: sliding only, 4: + torsion).
    pub condim: u32,
    /// Gravity vector, m/s².
    pub gravity: [f64; 3],
    /// Constraint solver iterations.
    pub iterations: u32,
    /// Give every geom, the hands' included, the object's `friction` (and keep their
    /// condim), so every contact runs at it: MuJoCo takes the larger of two geoms' friction
    /// and the hand files' geoms have 1.0, so without this a lower object friction (0.6 of
    /// DexGraspBench) is overridden. Default false: files written before the option ran
    /// with the hand files' friction.
    #[serde(default)]
    pub friction_everywhere: bool,
    /// Iterations of MuJoCo's noslip solver after the main one (`noslip_iterations`): it
    /// removes the slip MuJoCo's soft friction allows under a sustained load, as a rigid
    /// contact solver's friction (PhysX's) has none. 0 (default): off.
    #[serde(default, skip_serializing_if = "is_zero_u32")]
    pub noslip_iterations: u32,
    /// The hand geoms' contact `solref` and `solimp` (MuJoCo mixes them with the object's
    /// per contact); None (default): MuJoCo's defaults (0.02 1 and 0.9 0.95 0.001).
    /// DexGraspBench's hands: 0.005 1 and 0.5 0.99 0.0001, stiffer contacts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_solref: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_solimp: Option<[f64; 3]>,
    /// With `friction_everywhere`: the hand geoms' own sliding friction, when it is not the
    /// object's (`friction[0]`). Isaac Gym's validators set the hand's and the object's
    /// apart (DexGraspNet's `IsaacValidator(hand_friction, obj_friction)`). None (default):
    /// the object's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_friction: Option<f64>,
    /// With `hand_friction`: how a hand–object contact's sliding friction comes from the
    /// two (`max`, MuJoCo's, the default; `average`, PhysX's). The object's geoms are given
    /// the combined value and a higher contact priority, so hand–object contacts run at it
    /// and hand–hand contacts at the hands' own.
    #[serde(default, skip_serializing_if = "FrictionCombine::is_max")]
    pub friction_combine: FrictionCombine,
    /// How the wrists are held: `mocap` (the default: exactly at the grasp's poses, the
    /// "hands fixed" of the Isaac validators) or `arms` (BimanDexGraspBench's dummy arms,
    /// [`crate::dummy_arm`]: six PD-held joints from a fixed base, which give under load).
    #[serde(default, skip_serializing_if = "Wrists::is_mocap")]
    pub wrists: Wrists,
    /// The hands' collision geometry: `ours` (the default: the optimiser's primitives,
    /// `models/*_hand.xml`) or `dexgraspbench` (BimanDexGraspBench's,
    /// [`crate::dexgraspbench_geometry`]).
    #[serde(default, skip_serializing_if = "HandGeometry::is_ours")]
    pub hand_geometry: HandGeometry,
}

/// Which collision geometry the hands of a scene have ([`PhysicsOptions::hand_geometry`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandGeometry {
    #[default]
    Ours,
    Dexgraspbench,
}

impl HandGeometry {
    fn is_ours(&self) -> bool {
        *self == HandGeometry::Ours
    }
}

/// How a scene holds its wrists ([`PhysicsOptions::wrists`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wrists {
    #[default]
    Mocap,
    Arms,
}

impl Wrists {
    fn is_mocap(&self) -> bool {
        *self == Wrists::Mocap
    }
}

fn is_zero_u32(x: &u32) -> bool {
    *x == 0
}

impl PhysicsOptions {
    /// The physics of the strict `gravity6` protocol: the Isaac Gym validators' friction 3.0
    /// on DexGraspBench's MuJoCo step (dt 4 ms, implicitfast); it is not the Isaac
    /// validator (that is [`PhysicsOptions::bimangrasp`]). 2 ms gave the same outcomes on 16
    /// optimised can grasps at twice the cost, and `tests/it/validate.rs` checks the
    /// stiffest gains stay stable at 4 ms. Hand geoms keep their own friction (1.0, below
    /// the object's 3.0, so contacts run at 3.0 anyway); the `gravity6` protocol also sets
    /// `friction_everywhere`.
    pub fn gravity6() -> Self {
        Self::isaac_like()
    }

    /// The same as [`PhysicsOptions::gravity6`] (its older name, kept for `pipeline scene
    /// --physics isaac`).
    pub fn isaac_like() -> Self {
        PhysicsOptions {
            timestep: 0.004,
            integrator: Integrator::Implicitfast,
            cone: Cone::Pyramidal,
            impratio: 1.0,
            friction: [3.0, 0.02, 0.0001],
            condim: 4,
            gravity: [0.0, 0.0, -9.81],
            iterations: 100,
            friction_everywhere: false,
            noslip_iterations: 0,
            hand_solref: None,
            hand_solimp: None,
            hand_friction: None,
            friction_combine: FrictionCombine::Max,
            wrists: Wrists::Mocap,
            hand_geometry: HandGeometry::Ours,
        }
    }

    /// BimanGrasp's / DexGraspNet's Isaac Gym validator (PhysX, dt 1/60 s with 2 substeps)
    /// mapped onto MuJoCo: dt 1/120 s, the substep PhysX integrates with (MuJoCo has no
    /// substeps; stepping 1/120 s twice is the same as 1/60 s with 2 substeps, and the hold's
    /// 2 s are 240 steps); friction 3 on every geom (Isaac: 3 on hand and object); sliding
    /// friction only (condim 3: PhysX's default contacts have no torsional or rolling
    /// friction); pyramidal cones, implicitfast, 100 solver iterations (PhysX's 8 position
    /// iterations have no MuJoCo counterpart).
    pub fn bimangrasp() -> Self {
        PhysicsOptions {
            timestep: 1.0 / 120.0,
            integrator: Integrator::Implicitfast,
            cone: Cone::Pyramidal,
            impratio: 1.0,
            friction: [3.0, 0.0, 0.0],
            condim: 3,
            gravity: [0.0, 0.0, -9.81],
            iterations: 100,
            friction_everywhere: true,
            noslip_iterations: 0,
            hand_solref: None,
            hand_solimp: None,
            hand_friction: None,
            friction_combine: FrictionCombine::Max,
            wrists: Wrists::Mocap,
            hand_geometry: HandGeometry::Ours,
        }
    }

    /// DexGraspBench / BimanDexGraspBench: dt 0.004, implicitfast, elliptic cones,
    /// impratio 10, friction [0.6, 0.02], condim 4.
    pub fn dexgraspbench() -> Self {
        PhysicsOptions {
            timestep: 0.004,
            integrator: Integrator::Implicitfast,
            cone: Cone::Elliptic,
            impratio: 10.0,
            friction: [0.6, 0.02, 0.0001],
            condim: 4,
            gravity: [0.0, 0.0, -9.81],
            iterations: 100,
            friction_everywhere: false,
            noslip_iterations: 0,
            hand_solref: None,
            hand_solimp: None,
            hand_friction: None,
            friction_combine: FrictionCombine::Max,
            wrists: Wrists::Mocap,
            hand_geometry: HandGeometry::Ours,
        }
    }
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        Self::isaac_like()
    }
}
