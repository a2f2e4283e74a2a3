//! The energy terms, each a small unit returning its value and adding `w · ∂E` with
//! respect to the points and normals it reads.
//!
//! - [`contact`]: terms over the 8 active contacts (E_dis, E_fc, E_vew, E_sep, E_div,
//!   E_gravity_support, E_vertical_stability), as functions of contact positions and
//!   normals ([`Contacts`] → [`ContactGrad`]).
//! - [`joints`]: E_joint (limit violation).
//! - SpringGrasp's terms, part of [`crate::energy::BimanualEnergy`] (the `uncer`, `convex`
//!   and `spring` variants): [`uncertainty`] (E_uncer, variance at the contacts, when
//!   `w_uncer` > 0), [`convex_fc`] (the convex force-closure metric, a conic program, as
//!   E_fc with `fc_form: convex`), [`spring`] (E_sp, spring equilibrium, when `w_spring` > 0).
//! - The hand-geometry terms (E_pen, E_spen, E_bimpen) need the hands' distance
//!   queries and are in `evaluate.rs`, chained directly to the pose.
pub mod contact;
pub mod convex_fc;
pub mod joints;
pub mod spring;
pub mod uncertainty;
pub mod wrench_qp;

pub use contact::{ContactGrad, Contacts, Span, NUM_CONTACTS};
