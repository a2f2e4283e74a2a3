//! The energy terms, each a small unit returning its value and adding `w · ∂E` with
//! respect to the points and normals it reads.
//!
//! - [`contact`]: terms over the 8 active contacts (E_dis, E_fc, E_vew, E_sep, E_div,
//!   E_gravity_support, E_vertical_stability), as functions of contact positions and
//!   normals ([`Contacts`] → [`ContactGrad`]).
//! - [`joints`]: E_joint (limit violation).
//! - The hand-geometry terms (E_pen, E_spen, E_bimpen) need the hands' distance
//!   queries and are in `evaluate.rs`, chained directly to the pose.
pub mod contact;
pub mod joints;

pub use contact::{ContactGrad, Contacts, Span, NUM_CONTACTS};
