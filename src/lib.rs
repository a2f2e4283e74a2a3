//! dualgrasp: bimanual dexterous grasp synthesis for two Shadow hands, validated in MuJoCo.
//!
//! One module a concern (see docs/ARCHITECTURE.md): [`object`] (meshes, signed distance,
//! convex pieces, the field the energy reads, the object as planned on), [`hand`] (models,
//! kinematics, collision primitives, the pair of hands), [`energy`] (the grasp energy),
//! [`optimize`] (initialisation, the annealer), [`estimate`] (the energy gate and the calibrated hold models), [`partial`] (point clouds,
//! the GPIS fitted to them, planning on it), [`scene`] (MuJoCo scenes), [`validate`]
//! (MuJoCo validation), [`run`] (the run layer: the spec, the run folder, the cells, and [`run::record`], the
//! grasp record and its files), [`experiment`] (running a spec, the friction sweep), [`run_config`] (the `--config`
//! file), [`stats`] (intervals and tests for the tables), [`tables`] (the run's tables),
//! [`report`] (pictures and the report page), [`files`] (atomic writes, CSV, error
//! records), [`export`] (grasps out to BimanGrasp's and DexGraspBench's files), [`mujoco_log`] (MuJoCo's messages), [`progress`] (how long work reports how far it is), [`ycb`] (installing the YCB scans), [`bench`] (the measurements of `pipeline bench`).
// Lints left off on purpose: `!(x > 0.0)` is how the code rejects NaN with the bound (the
// `partial_cmp` form hides that); pipeline stages take their settings as arguments, and
// index loops walk parallel arrays; tuples of loaded parts stay unnamed where they are used once.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    clippy::too_many_arguments,
    clippy::needless_range_loop,
    clippy::type_complexity
)]
/// A 3-vector in f64 (positions, directions, gradients: the crate's geometry is f64).
pub type V3 = nalgebra::Vector3<f64>;

pub mod bench;
pub mod dexgraspbench_geometry;
pub mod diffusion;
pub mod dummy_arm;
pub mod energy;
pub mod estimate;
pub mod experiment;
pub mod export;
pub mod files;
pub mod hand;
pub mod mujoco_log;
pub mod object;
pub mod optimize;
pub mod partial;
pub mod progress;
pub mod pybullet_objects;
pub mod pypi;
pub mod report;
pub mod run;
pub mod run_config;
pub mod scene;
pub mod shard;
pub mod stats;
pub mod tables;
pub mod validate;
pub mod ycb;

/// The partial-view modules under their old paths.
pub use partial::{gpis, observe};
