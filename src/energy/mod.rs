//! The grasp energy: BimanGrasp's terms (E_dis, E_fc, E_vew, E_pen, E_spen, E_bimpen,
//! E_joint), the new ones of BimanGrasp's improvement proposal (E_sep,
//! E_div, E_gravity_support, E_vertical_stability), and SpringGrasp's (E_uncer, E_sp, the
//! convex force-closure metric), with analytic gradients chained once through both
//! hands' Jacobians to the 62 pose parameters (31 left, then 31 right).
//!
//! - [`EnergyConfig`] / [`EnergyWeights`]: weights and parameters (serde, unknown keys
//!   rejected), defaults from the proposal's table; [`Variant`]: the named presets.
//! - [`ObjectField`] (it lives in [`crate::object`]): what the energy reads of the object,
//!   its signed distance and normals, and a variance for E_uncer where the shape has one
//!   ([`crate::object::SdfGrid`], the GPIS of a partial cloud [`crate::gpis::Gpis`], or the
//!   analytic [`SphereField`] of the tests).
//! - [`Term`]: each term declared once (name, weight, where its value and gradient are
//!   computed); the breakdown's lists, the config's weight list and the sums derive from it.
//! - [`terms`]: each term as a small unit over contact points / normals.
//! - [`BimanualEnergy::evaluate`]: all terms for one [`GraspState`], an
//!   [`EnergyBreakdown`] (always), the 62-gradient (optionally), no allocation
//!   ([`EnergyScratch`] is preallocated per thread).
//! - [`BimanualEnergy::with_active`]: the single-hand energy of the paper's Left/Right
//!   Hand Only rows ([`Active`]): one hand's 4 contacts (G is 6×4), its E_pen, E_spen,
//!   E_joint, no cross-hand terms; the other hand's pose is ignored and its 31 gradient
//!   entries are 0. With 4 contacts GGᵀ has rank ≤ 4, so E_vew's value carries a
//!   constant set by `gram_regularization` (≈ 8 at ε = 1e-9 with the default form) and
//!   its gradient only spreads the 4 non-zero singular values; the single-hand variants
//!   therefore run at w_vew 0 ([`Variant::config`]).
//!
//! Conventions: world = object frame, metres, z up (gravity −z). Contact normals are the
//! object's *outward* normals; a contact pushes the object along −n. Contact positions
//! in E_fc, E_vew and E_vertical_stability are relative to the object centre.
//!
//! Normals and gradients: the contact normal is ∇d/‖∇d‖ of the object field. On the
//! grid it is treated as locally constant (no ∂n/∂x), as DexGraspNet effectively does;
//! on [`SphereField`] its exact Jacobian is chained, which is how the tests check every
//! normal-reading term against finite differences.
//!
//! E_pen is BimanGrasp's: object surface samples inside each hand, Σ max(0, −d_hand(p)),
//! both hands (the released code gave the left hand none); with
//! [`EnergyConfig::hand_in_object`] it also counts hand surface points inside the object.
mod config;
mod evaluate;
mod point_grid;
mod term;
pub mod terms;

/// The pair type and the active hands, re-exported from [`crate::hand`] where they live.
pub use crate::hand::{Active, Bimanual};
/// The object field, re-exported from [`crate::object`] where it lives.
pub use crate::object::{FieldSample, ObjectField, SphereField};
pub use config::{
    ConfigError, ConvexFcParams, EnergyConfig, EnergyWeights, FcForm, ObjectGeometry,
    PenetrationModel, SpringSettings, Variant, VewForm, SPRING_WEIGHT, UNCER_WEIGHT,
};
pub use evaluate::{
    BimanualEnergy, Depths, EnergyBreakdown, EnergyProfile, EnergyScratch, GraspState,
    CONTACTS_PER_HAND, GRASP_DIM, STATE_DIM,
};
pub use point_grid::PointGrid;
pub use term::{Group, Term};
