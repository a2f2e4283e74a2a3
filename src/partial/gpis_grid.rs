//! A GPIS precomputed onto a regular grid, so that the energy can read it at the cost of a
//! mesh's SDF grid (tens of ns) instead of the exact posterior's (1.4 µs for the mean,
//! 17 µs with the variance): the planner then affords the variance at every hand point,
//! which the uncertain margin of E_pen needs
//! ([`crate::energy::EnergyConfig::uncertain_margin`]).
//!
//! Two channels on the same nodes, read by [`SdfGrid`]'s trilinear interpolation (exact
//! gradient of the interpolant):
//! - **distance**: the exact GPIS's [`ObjectField`] distance (distance_scale · mean,
//!   continued past the scaled box); past the grid box it is continued like a mesh grid's
//!   (value at the clamped point + distance to the box: positive, growing);
//! - **standard deviation** σ = distance_scale · sqrt(variance), metres, the spread of that
//!   distance ([`Gpis::distance_std_gradient`]); past the grid box it stays at the clamped
//!   point's value (it must not grow with the distance, or d − kσ would shrink away from
//!   the object). The variance the trait reports is derived from it,
//!   v = (σ / distance_scale)², ∇v = 2σ∇σ / distance_scale², so E_uncer reads the same
//!   m³ as on the exact GPIS.
//!
//! The grid covers the GPIS's scaled box plus [`GRID_PADDING`] (at least 3 voxels): hand
//! points within a few cm of the box read interpolated values, farther ones the
//! continuation. Nodes are pure functions of their position, filled in parallel a row at a
//! time ([`Gpis::variances`]), so the grid is the same for any thread count.
use nalgebra::Point3;
use rayon::prelude::*;

use super::gpis::{Gpis, GpisError};
use crate::object::{unit_or_zero, FieldSample, ObjectField, SdfGrid, SignStats};

use crate::V3;

/// Margin around the GPIS's scaled box covered by the grid, metres (at least 3 voxels).
pub const GRID_PADDING: f64 = 0.02;
/// Most nodes a grid may have (as for mesh grids, 2^24; 4 mm over a 30 cm box is 0.6 M).
pub const MAX_GRID_NODES: usize = 1 << 24;

/// The GPIS sampled on a grid: see the module notes.
#[derive(Debug, Clone)]
pub struct GpisGrid {
    distance: SdfGrid,
    std: SdfGrid,
    distance_scale: f64,
    max_std: f64,
    margin: f64,
    observed_std: f64,
}

/// |grid − exact| over a set of points (see [`GpisGrid::accuracy`]), metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct GridAccuracy {
    pub points: usize,
    pub distance_max: f64,
    pub distance_mean: f64,
    pub std_max: f64,
    pub std_mean: f64,
}

impl GpisGrid {
    /// Samples `gpis` on nodes `voxel` metres apart over its scaled box plus
    /// [`GRID_PADDING`]. Uses all rayon threads; the result does not depend on their number.
    pub fn build(gpis: &Gpis, voxel: f64) -> Result<GpisGrid, GpisError> {
        if !(voxel > 0.0 && voxel.is_finite()) {
            return Err(GpisError::BadParams { reason: format!("grid_voxel must be a positive node spacing in metres (2–4 mm suits hand-sized objects), got {voxel}") });
        }
        let (lo, hi) = gpis.bounds();
        let pad = GRID_PADDING.max(3.0 * voxel);
        let extent = hi - lo;
        let dims = [0, 1, 2].map(|a| ((extent[a] + 2.0 * pad) / voxel).ceil() as usize + 1);
        let total = dims
            .iter()
            .try_fold(1usize, |acc, &n| acc.checked_mul(n))
            .unwrap_or(usize::MAX);
        if total > MAX_GRID_NODES {
            return Err(GpisError::BadParams {
                reason: format!("grid_voxel {voxel} m over a {:.3} × {:.3} × {:.3} m box needs {total} nodes, more than {MAX_GRID_NODES}; use a coarser voxel", extent.x, extent.y, extent.z),
            });
        }
        let origin =
            nalgebra::center(&lo, &hi) - V3::from(dims.map(|n| (n - 1) as f64)) * (0.5 * voxel);
        let rows = dims[1] * dims[2];
        let filled: Vec<(Vec<f32>, Vec<f32>)> = (0..rows)
            .into_par_iter()
            .map(|row| {
                let (y, z) = (row % dims[1], row / dims[1]);
                let points: Vec<V3> = (0..dims[0])
                    .map(|x| origin.coords + V3::new(x as f64, y as f64, z as f64) * voxel)
                    .collect();
                let distance = points
                    .iter()
                    .map(|p| ObjectField::distance(gpis, p) as f32)
                    .collect();
                let std = gpis
                    .variances(&points)
                    .into_iter()
                    .map(|v| (gpis.distance_scale() * v.sqrt()) as f32)
                    .collect();
                (distance, std)
            })
            .collect();
        let (mut distance, mut std) = (Vec::with_capacity(total), Vec::with_capacity(total));
        for (d, s) in filled {
            distance.extend(d);
            std.extend(s);
        }
        let max_std = std.iter().cloned().fold(0.0f32, f32::max) as f64;
        let grid = |values| {
            SdfGrid::from_parts(origin, voxel, dims, values, SignStats::default())
                .expect("dims ≥ 2 and one value per node")
        };
        Ok(GpisGrid {
            distance: grid(distance),
            std: grid(std),
            distance_scale: gpis.distance_scale(),
            max_std,
            observed_std: ObjectField::observed_std(gpis),
            // The GPIS's own margin plus the interpolation error, bounded as for a mesh grid
            // by two voxels (the distance is about 1-Lipschitz; measured errors near the
            // surface are far smaller, see docs/performance.md / `bench gpis`).
            margin: gpis.cull_margin() + 2.0 * voxel,
        })
    }

    /// Node spacing, metres.
    pub fn voxel(&self) -> f64 {
        self.distance.voxel()
    }

    /// Nodes along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.distance.dims()
    }

    /// The grid box (min, max corners).
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        (self.distance.origin(), self.distance.max_corner())
    }

    /// Largest σ on the nodes, metres: a bound on σ everywhere (trilinear interpolation
    /// stays within the node values; past the box σ is the clamped point's).
    pub fn max_std(&self) -> f64 {
        self.max_std
    }

    /// σ at `p` (metres) and ∇σ: the interpolated standard-deviation channel, constant past
    /// the grid box.
    #[inline]
    pub fn std_gradient(&self, p: &V3) -> (f64, V3) {
        let (value, mut grad, clamped, _) = self.std.interpolate(&Point3::from(*p));
        for a in 0..3 {
            if clamped[a] {
                grad[a] = 0.0;
            }
        }
        (value, grad)
    }

    /// How far the grid is from `gpis` (the one it was built from) at `points`: distance
    /// against the exact [`ObjectField`] distance, σ against
    /// [`Gpis::distance_std_gradient`].
    pub fn accuracy(&self, gpis: &Gpis, points: &[V3]) -> GridAccuracy {
        let errors: Vec<(f64, f64)> = points
            .par_iter()
            .map(|p| {
                let d = (self.distance.distance(&Point3::from(*p))
                    - ObjectField::distance(gpis, p))
                .abs();
                let s = (self.std_gradient(p).0 - gpis.distance_std_gradient(&Point3::from(*p)).0)
                    .abs();
                (d, s)
            })
            .collect();
        let n = errors.len().max(1) as f64;
        GridAccuracy {
            points: errors.len(),
            distance_max: errors.iter().map(|e| e.0).fold(0.0, f64::max),
            distance_mean: errors.iter().map(|e| e.0).sum::<f64>() / n,
            std_max: errors.iter().map(|e| e.1).fold(0.0, f64::max),
            std_mean: errors.iter().map(|e| e.1).sum::<f64>() / n,
        }
    }

    fn variance_from_std(&self, p: &V3) -> (f64, V3) {
        let (s, g) = self.std_gradient(p);
        let inv = 1.0 / self.distance_scale;
        let s = s.max(0.0);
        (s * s * inv * inv, g * (2.0 * s * inv * inv))
    }
}

/// As [`SdfGrid`]'s: the normal is ∇d/‖∇d‖ of the interpolant, treated as locally constant.
impl ObjectField for GpisGrid {
    /// A fitted shape: a distance only near its data ([`ObjectField::metric_inside`]).
    fn metric_inside(&self) -> bool {
        false
    }

    #[inline]
    fn distance_gradient(&self, p: &V3) -> (f64, V3) {
        self.distance.query(&Point3::from(*p))
    }

    #[inline]
    fn distance(&self, p: &V3) -> f64 {
        self.distance.distance(&Point3::from(*p))
    }

    #[inline]
    fn sample(&self, p: &V3) -> FieldSample {
        let (distance, gradient) = self.distance_gradient(p);
        FieldSample {
            distance,
            gradient,
            normal: unit_or_zero(&gradient),
            normal_jacobian: None,
        }
    }

    /// The GPIS's margin (its fit noise) plus two voxels of interpolation error.
    fn cull_margin(&self) -> f64 {
        self.margin
    }

    fn variance_gradient(&self, p: &V3) -> Option<(f64, V3)> {
        Some(self.variance_from_std(p))
    }

    #[inline]
    fn distance_std_gradient(&self, p: &V3) -> Option<(f64, V3)> {
        Some(self.std_gradient(p))
    }

    fn distance_std_bound(&self) -> f64 {
        self.max_std
    }

    fn observed_std(&self) -> f64 {
        self.observed_std
    }
}
