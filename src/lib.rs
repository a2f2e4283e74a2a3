//! dualgrasp: bimanual dexterous grasp synthesis for two Shadow hands, validated in MuJoCo.
//!
//! One module a concern (see docs/ARCHITECTURE.md): [`hand`] (models, kinematics),
//! [`object`] (meshes, signed distance, convex pieces), [`scene`] (MuJoCo scenes),
//! [`ycb`] (installing the YCB scans), [`files`] (atomic writes), [`observe`] (partial
//! point clouds by ray casting), [`gpis`] (the GPIS shape model fitted to them).
/// A 3-vector in f64 (positions, directions, gradients: the crate's geometry is f64).
pub type V3 = nalgebra::Vector3<f64>;

pub mod energy;
pub mod estimate;
pub mod experiment;
pub mod files;
pub mod hand;
pub mod mujoco_log;
pub mod object;
pub mod optimize;
pub mod partial;
pub mod report;
pub mod run_config;
pub mod scene;
pub mod tables;
pub mod validate;
pub mod ycb;

/// The partial-view modules under their old paths.
pub use partial::{gpis, observe};
