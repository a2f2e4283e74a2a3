//! E_uncer, SpringGrasp's uncertainty energy (appendix C): E_uncer = Σ_i d_σ(p_i), the
//! shape model's posterior variance at the contact points, so that the optimiser prefers
//! contacts where the surface was seen. Unit: the variance's (m³ for the thin-plate GPIS).
use super::contact::{ContactGrad, Contacts, Span};
use crate::object::ObjectField;
use crate::V3;

/// The variance of `field` at `p` (world = object frame) and its gradient; 0 for a field
/// without one ([`ObjectField::variance_gradient`]: exact shapes).
fn variance(field: &impl ObjectField, p: &V3) -> (f64, V3) {
    field.variance_gradient(p).unwrap_or((0.0, V3::zeros()))
}

/// E_uncer over world positions `points`; with `grad` (one entry per point), adds
/// `w · ∂E/∂p_i`.
pub fn uncertainty(
    points: &[V3],
    field: &impl ObjectField,
    w: f64,
    grad: Option<&mut [V3]>,
) -> f64 {
    let mut e = 0.0;
    let mut grad = grad;
    for (i, p) in points.iter().enumerate() {
        let (v, g) = variance(field, p);
        e += v;
        if let Some(gr) = grad.as_deref_mut() {
            gr[i] += g * w;
        }
    }
    e
}

/// E_uncer over the contacts in `span` (positions are relative to `centre`, as in
/// [`Contacts`]); adds `w · ∂E/∂x_i` to `grad.x`.
pub fn uncertainty_over(
    c: &Contacts,
    span: Span,
    centre: &V3,
    field: &impl ObjectField,
    w: f64,
    grad: Option<&mut ContactGrad>,
) -> f64 {
    let mut e = 0.0;
    let mut grad = grad;
    for i in span {
        let (v, g) = variance(field, &(c.x[i] + centre));
        e += v;
        if let Some(gr) = grad.as_deref_mut() {
            gr.x[i] += g * w;
        }
    }
    e
}
