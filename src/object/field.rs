//! The object as the energy sees it: a signed distance field with outward normals, and,
//! for shapes that have one, its uncertainty ([`ObjectField::variance_gradient`],
//! [`ObjectField::distance_std_gradient`]). Implemented by [`SdfGrid`], the GPIS of a
//! partial cloud ([`crate::gpis::Gpis`], [`crate::gpis::GpisGrid`]) and the analytic
//! [`SphereField`] of the tests.
use nalgebra::{Matrix3, Point3, Vector3};

use super::SdfGrid;

/// Signed distance, its gradient and the outward normal at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldSample {
    /// Signed distance, metres (positive outside).
    pub distance: f64,
    /// ∇d (world, ≈ unit length for a grid).
    pub gradient: Vector3<f64>,
    /// The outward unit normal used as the contact normal: ∇d/‖∇d‖ (zero where ∇d = 0,
    /// so that such a contact adds nothing rather than a made-up direction).
    pub normal: Vector3<f64>,
    /// ∂normal/∂p (3×3), if the field provides it; `None` means the normal is treated
    /// as locally constant for gradients.
    pub normal_jacobian: Option<Matrix3<f64>>,
}

/// An object shape for the energy, in the world (= object) frame.
pub trait ObjectField: Sync {
    /// Signed distance and its gradient at `p`.
    fn distance_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>);

    /// Signed distance only (used for culling).
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        self.distance_gradient(p).0
    }

    /// A lower bound on [`ObjectField::distance`] at `p`, cheaper than it, for culling
    /// what is far from the object; −∞ (no bound) unless the field has one.
    fn distance_lower_bound(&self, _p: &Vector3<f64>) -> f64 {
        f64::NEG_INFINITY
    }

    /// Distance, gradient, normal and (optionally) the normal's Jacobian at `p`.
    fn sample(&self, p: &Vector3<f64>) -> FieldSample;

    /// An upper bound on how far a surface sample can be from the zero level set of
    /// [`ObjectField::distance`], metres (grid interpolation error); culling adds it.
    fn cull_margin(&self) -> f64;

    /// The shape's uncertainty at `p` and its gradient, for fields that have one (a GPIS:
    /// the posterior variance, what E_uncer sums); `None` for exact shapes, where E_uncer
    /// is 0.
    fn variance_gradient(&self, _p: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        None
    }

    /// The standard deviation σ of [`ObjectField::distance`] at `p`, metres, and ∇σ, for
    /// fields that have one; `None` for exact shapes. It is in the distance's own scale
    /// (for a GPIS, `distance_scale · sqrt(variance)`), so that d − k·σ is a distance
    /// k standard deviations on the safe side ([`crate::energy::EnergyConfig::uncertain_margin`]).
    fn distance_std_gradient(&self, _p: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        None
    }

    /// The σ of a surface the sensor saw (for a GPIS: the median σ at its surface training
    /// points), metres; 0 for exact shapes. The uncertain margin acts on σ above this
    /// level, so a seen surface keeps no margin at all and contacts can touch it.
    fn observed_std(&self) -> f64 {
        0.0
    }

    /// An upper bound on [`ObjectField::distance_std_gradient`]'s σ over all space, metres
    /// (0 for exact shapes): culling with the uncertain margin k widens by k times it.
    fn distance_std_bound(&self) -> f64 {
        0.0
    }

    /// Whether [`ObjectField::distance`] is a distance inside the object too (true for
    /// grids of a shape). A shape fitted to a partial cloud (a GPIS) is a distance only
    /// near its data: deep inside it the value is a blend of the seen points, so the
    /// energy's primitive depths would read it as millimetres what may be centimetres and
    /// E_pen falls back to the object-points form there.
    fn metric_inside(&self) -> bool {
        true
    }
}

/// g/‖g‖, or zero where g vanishes (so such a contact adds nothing rather than a made-up
/// direction).
pub(crate) fn unit_or_zero(g: &Vector3<f64>) -> Vector3<f64> {
    let n = g.norm();
    if n > 1e-12 {
        g / n
    } else {
        Vector3::zeros()
    }
}

/// The grid: the normal is ∇d/‖∇d‖ of the trilinear interpolant and is treated as
/// **locally constant** for gradients (`normal_jacobian = None`), as DexGraspNet and
/// BimanGrasp effectively do (their normals come from the closest mesh face, whose
/// derivative is zero). Consequence: terms that read only normals (E_gravity_support)
/// get no pose gradient on grid objects; they act through contact re-draws and the
/// Metropolis test.
impl ObjectField for SdfGrid {
    #[inline]
    fn distance_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        self.query(&Point3::from(*p))
    }

    #[inline]
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        SdfGrid::distance(self, &Point3::from(*p))
    }

    #[inline]
    fn distance_lower_bound(&self, p: &Vector3<f64>) -> f64 {
        SdfGrid::distance_lower_bound(self, &Point3::from(*p))
    }

    #[inline]
    fn sample(&self, p: &Vector3<f64>) -> FieldSample {
        let (distance, gradient) = self.query(&Point3::from(*p));
        FieldSample {
            distance,
            gradient,
            normal: unit_or_zero(&gradient),
            normal_jacobian: None,
        }
    }

    fn cull_margin(&self) -> f64 {
        2.0 * self.voxel()
    }
}

/// An analytic sphere: exact distance, normal and normal Jacobian
/// (`(I − n nᵀ)/‖p − c‖`). Used by the gradient tests, where the full chain rule
/// through the normals can be checked against finite differences.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereField {
    /// Centre, metres.
    pub centre: Vector3<f64>,
    /// Radius, metres.
    pub radius: f64,
}

impl ObjectField for SphereField {
    fn distance_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let v = p - self.centre;
        let r = v.norm();
        (r - self.radius, unit_or_zero(&v))
    }

    fn sample(&self, p: &Vector3<f64>) -> FieldSample {
        let v = p - self.centre;
        let r = v.norm();
        let n = unit_or_zero(&v);
        let jac = if r > 1e-12 {
            Some((Matrix3::identity() - n * n.transpose()) / r)
        } else {
            None
        };
        FieldSample {
            distance: r - self.radius,
            gradient: n,
            normal: n,
            normal_jacobian: jac,
        }
    }

    fn cull_margin(&self) -> f64 {
        1e-9
    }
}
