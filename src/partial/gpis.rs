//! A Gaussian-process implicit surface (GPIS) fitted to a partial point cloud, as the
//! SpringGrasp appendix (F) describes, so grasps can be planned on an object seen from one
//! to three views, with a variance that says where the shape is a guess.
//!
//! Training set (appendix F), values in metres:
//! - **surface points**: the cloud, farthest-point subsampled to at most
//!   [`GpisParams::max_surface_points`] (default 300, so that the fit stays a few ms),
//!   value 0, noise 0.005 m;
//! - **exterior points**: the axis-aligned bounding box of the surface points, scaled by
//!   120 % about its centre; value half its longest edge, noise 0.2 m. The appendix says
//!   "14 exterior points … at each corner … as well as the midpoint of each bounding box
//!   edge": 8 corners + 12 edge midpoints would be 20, and 14 = 8 corners + 6 face centres,
//!   which is also what SpringGrasp's public GPIS example places. Default
//!   [`ExteriorLayout::CornersAndFaceCentres`] (14 points, the stated count);
//!   [`ExteriorLayout::CornersAndEdgeMidpoints`] (20) follows the wording instead;
//! - **interior points**: 50 convex combinations of the (subsampled) surface points with
//!   weights softmax(τ·u), u ~ U[0, 1) per surface point, τ =
//!   [`GpisParams::interior_temperature`] (default 10: the appendix names the softmax but
//!   not its temperature; 10 is the public example's, and at τ = 1 all 50 points would sit
//!   at the centroid); value minus a quarter of the longest edge of the scaled box, noise
//!   0.05 m.
//!
//! "Noise level" is a standard deviation: σ² is added to the kernel matrix diagonal.
//!
//! Kernel: Williams & Fitzgibbon's thin-plate covariance
//! k(r) = 2r³ − 3R r² + R³ for r ≤ R, 0 beyond (m³), with R the largest distance between
//! two training points, which is the diagonal of the scaled box (its corners are training
//! points), so every query inside the box is within R of every training point. Zero prior
//! mean. Posterior, with K = k(X, X) + diag σ², α = K⁻¹ y (Cholesky, nalgebra):
//! mean m(p) = k(p, X) α, variance v(p) = R³ − k(p, X) K⁻¹ k(X, p) (of the latent surface
//! function, noise not added; clamped at 0), both with analytic gradients.
//!
//! Sign: the mean is **negative inside, positive outside** like the repo's signed
//! distance, but it is not a metric distance (its slope is set by the training values, a
//! few times 1). [`Gpis::query`] gives the raw posterior; the [`ObjectField`] impl (what
//! the energy reads) scales it by [`Gpis::distance_scale`] and extends it past the scaled
//! box, see there.
//!
//! Known limit of the method: interior points are convex combinations of the *seen*
//! points, so for a non-convex object (a mug's cavity) some can fall outside the object.
use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Point3};

pub use super::gpis_grid::{GpisGrid, GridAccuracy};

mod training;

use training::{check_cloud, check_params, scaled_box, training_points};

use crate::object::{extend_past_box, unit_or_zero, FieldSample, ObjectField};

use crate::V3;

/// Where the exterior points sit on the scaled bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExteriorLayout {
    /// 8 corners + 6 face centres = 14 points (the appendix's count; default).
    CornersAndFaceCentres,
    /// 8 corners + 12 edge midpoints = 20 points (the appendix's wording).
    CornersAndEdgeMidpoints,
}

/// Fit settings (serde; unknown keys rejected; missing keys default to appendix F).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpisParams {
    /// At most this many cloud points are kept, by farthest-point sampling (default 300).
    pub max_surface_points: usize,
    /// Surface noise (standard deviation), metres (default 0.005).
    pub surface_noise: f64,
    /// Bounding-box scale for the exterior points (default 1.2).
    pub box_scale: f64,
    /// Exterior point layout (default 14 points).
    pub exterior: ExteriorLayout,
    /// Exterior noise, metres (default 0.2).
    pub exterior_noise: f64,
    /// Number of interior points (default 50).
    pub interior_points: usize,
    /// Softmax temperature of the interior weights (default 10).
    pub interior_temperature: f64,
    /// Interior noise, metres (default 0.05).
    pub interior_noise: f64,
    /// Seed of the interior weights (ChaCha8).
    pub seed: u64,
}

impl Default for GpisParams {
    fn default() -> Self {
        GpisParams {
            max_surface_points: 300,
            surface_noise: 0.005,
            box_scale: 1.2,
            exterior: ExteriorLayout::CornersAndFaceCentres,
            exterior_noise: 0.2,
            interior_points: 50,
            interior_temperature: 10.0,
            interior_noise: 0.05,
            seed: 0,
        }
    }
}

/// What went wrong in a fit; each message names the problem and the way out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpisError {
    /// The cloud has no points.
    #[error("the point cloud is empty: observe the object from at least one view that sees it (check the camera distance and direction)")]
    EmptyCloud,
    /// A cloud point is NaN or infinite.
    #[error("point {index} of the cloud is not finite ({x}, {y}, {z}); drop invalid depth pixels before fitting")]
    NonFinitePoint {
        index: usize,
        x: f64,
        y: f64,
        z: f64,
    },
    /// The cloud spans no volume to speak of.
    #[error("the cloud's bounding box is degenerate (longest edge {longest:.2e} m): a GPIS needs points spread over an object, not a single spot")]
    Degenerate { longest: f64 },
    /// A parameter is out of range.
    #[error("invalid GPIS setting: {reason}")]
    BadParams { reason: String },
    /// The kernel matrix is not positive definite (numerically).
    #[error("the GPIS kernel matrix of {points} points is not positive definite; raise the noise levels or reduce max_surface_points (duplicate points with tiny noise cause this)")]
    Singular { points: usize },
}

/// One training point of the fit: position, target value, noise (all metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingPoint {
    /// Position, object frame.
    pub position: Point3<f64>,
    /// Target value (0 surface, + exterior, − interior).
    pub value: f64,
    /// Noise standard deviation.
    pub noise: f64,
}

/// Posterior at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpisQuery {
    /// Posterior mean (≈ 0 on the surface, negative inside, positive outside; metres-like).
    pub mean: f64,
    /// ∇ mean (points outward at the surface).
    pub gradient: V3,
    /// Posterior variance of the latent function, m³ (the kernel's unit), ≥ 0.
    pub variance: f64,
}

/// A fitted GPIS.
#[derive(Debug, Clone)]
pub struct Gpis {
    training: Vec<TrainingPoint>,
    /// Training positions as vectors (hot loop).
    xs: Vec<V3>,
    alpha: DVector<f64>,
    /// Lower Cholesky factor of K.
    l: DMatrix<f64>,
    r: f64,
    r3: f64,
    n_surface: usize,
    box_min: Point3<f64>,
    box_max: Point3<f64>,
    distance_scale: f64,
    /// Median σ (distance scale) at the surface training points: the seen surface's level.
    /// Computed on first use (only the uncertain margin reads it; it costs ~300 variance
    /// solves, more than the fit itself).
    observed_std: std::sync::OnceLock<f64>,
}

/// Thin-plate covariance and dk/dr divided by r (so ∇_p k = that · (p − x)).
#[inline]
fn kernel(r: f64, big_r: f64, r3: f64) -> (f64, f64) {
    if r >= big_r {
        (0.0, 0.0)
    } else {
        (
            2.0 * r * r * r - 3.0 * big_r * r * r + r3,
            6.0 * (r - big_r),
        )
    }
}

impl Gpis {
    /// Fits the GPIS to `cloud` (object frame, metres) as appendix F describes.
    pub fn fit(cloud: &[Point3<f64>], params: &GpisParams) -> Result<Gpis, GpisError> {
        params.check()?;
        check_cloud(cloud)?;
        let surface: Vec<Point3<f64>> =
            crate::object::farthest_point_indices(cloud, params.max_surface_points)
                .into_iter()
                .map(|i| cloud[i])
                .collect();

        let (centre, half, longest) = scaled_box(&surface, params.box_scale)?;
        let (box_min, box_max) = (centre - half, centre + half);

        let training = training_points(&surface, (centre, half, longest), params);

        let xs: Vec<V3> = training.iter().map(|t| t.position.coords).collect();
        let n = xs.len();
        let r = 2.0 * half.norm();
        let r3 = r * r * r;
        let mut k = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            for i in j..n {
                let v = kernel((xs[i] - xs[j]).norm(), r, r3).0;
                k[(i, j)] = v;
                k[(j, i)] = v;
            }
            k[(j, j)] += training[j].noise * training[j].noise;
        }
        let chol: Cholesky<f64, Dyn> = Cholesky::new(k).ok_or(GpisError::Singular { points: n })?;
        let y = DVector::from_iterator(n, training.iter().map(|t| t.value));
        let alpha = chol.solve(&y);
        if !alpha.iter().all(|a| a.is_finite()) {
            return Err(GpisError::Singular { points: n });
        }
        let l = chol.unpack();
        let mut g = Gpis {
            training,
            xs,
            alpha,
            l,
            r,
            r3,
            n_surface: surface.len(),
            box_min,
            box_max,
            distance_scale: 1.0,
            observed_std: std::sync::OnceLock::new(),
        };
        g.distance_scale = g.lipschitz_estimate().recip();
        Ok(g)
    }

    /// Posterior mean, its gradient and the variance at `p` (O(n²): one triangular solve).
    pub fn query(&self, p: &Point3<f64>) -> GpisQuery {
        let (mean, gradient) = self.mean_gradient(p);
        let variance = self.variance_gradient_impl(p, false).0;
        GpisQuery {
            mean,
            gradient,
            variance,
        }
    }

    /// Posterior mean and its gradient at `p` (O(n), no allocation).
    pub fn mean_gradient(&self, p: &Point3<f64>) -> (f64, V3) {
        let (mut m, mut g) = (0.0, V3::zeros());
        for (x, a) in self.xs.iter().zip(self.alpha.iter()) {
            let d = p.coords - x;
            let (k, dk) = kernel(d.norm(), self.r, self.r3);
            m += a * k;
            g += d * (a * dk);
        }
        (m, g)
    }

    /// Posterior variance (m³) and its gradient at `p` (two triangular solves).
    pub fn variance_gradient(&self, p: &Point3<f64>) -> (f64, V3) {
        self.variance_gradient_impl(p, true)
    }

    fn variance_gradient_impl(&self, p: &Point3<f64>, want_grad: bool) -> (f64, V3) {
        let n = self.xs.len();
        let mut kp = DVector::<f64>::zeros(n);
        for (i, x) in self.xs.iter().enumerate() {
            kp[i] = kernel((p.coords - x).norm(), self.r, self.r3).0;
        }
        let mut v = kp;
        self.l.solve_lower_triangular_mut(&mut v);
        let var = self.r3 - v.norm_squared();
        if !want_grad {
            return (var.max(0.0), V3::zeros());
        }
        // β = K⁻¹ k_p; ∇v = −2 Σ β_j ∇k_j.
        self.l.tr_solve_lower_triangular_mut(&mut v);
        let mut g = V3::zeros();
        for (x, b) in self.xs.iter().zip(v.iter()) {
            let d = p.coords - x;
            g += d * (b * kernel(d.norm(), self.r, self.r3).1);
        }
        if var <= 0.0 {
            return (0.0, V3::zeros());
        }
        (var, g * -2.0)
    }

    /// Posterior variances (m³) at many points at once, equal to [`Gpis::query`]'s up to
    /// rounding. One blocked forward substitution L V = K(X, P) for all of them: each column
    /// of L is read once per block instead of once per point, and the inner loop is an axpy
    /// over the points (vectorised), several times faster than one solve per point. Used to
    /// fill [`GpisGrid`] a row of nodes at a time.
    pub fn variances(&self, points: &[V3]) -> Vec<f64> {
        let (n, b) = (self.xs.len(), points.len());
        if b == 0 {
            return Vec::new();
        }
        // v[i·b + k] = k(p_k, x_i): training points down, query points across.
        let mut v = vec![0.0; n * b];
        for (row, x) in v.chunks_exact_mut(b).zip(&self.xs) {
            for (e, p) in row.iter_mut().zip(points) {
                *e = kernel((p - x).norm(), self.r, self.r3).0;
            }
        }
        let l = self.l.as_slice();
        for j in 0..n {
            let col = &l[j * n..(j + 1) * n];
            let (head, tail) = v.split_at_mut((j + 1) * b);
            let vj = &mut head[j * b..];
            let inv = 1.0 / col[j];
            for e in vj.iter_mut() {
                *e *= inv;
            }
            for (i, vi) in (j + 1..n).zip(tail.chunks_exact_mut(b)) {
                let lij = col[i];
                if lij != 0.0 {
                    for (a, c) in vi.iter_mut().zip(vj.iter()) {
                        *a -= lij * c;
                    }
                }
            }
        }
        let mut sq = vec![0.0; b];
        for row in v.chunks_exact(b) {
            for (s, e) in sq.iter_mut().zip(row) {
                *s += e * e;
            }
        }
        sq.into_iter().map(|s| (self.r3 - s).max(0.0)).collect()
    }

    /// The standard deviation of the [`ObjectField`] distance at `p`, metres:
    /// σ = distance_scale · sqrt(variance) (the variance is that of the latent function,
    /// whose values the mean is in, so scaling the mean into a distance scales its standard
    /// deviation alike), and ∇σ = distance_scale · ∇v / (2 sqrt v), 0 where v ≤ 1e-18 m³
    /// (σ ≈ 0: sqrt's slope is unbounded there; the noise floor keeps v well above it on
    /// every training point).
    pub fn distance_std_gradient(&self, p: &Point3<f64>) -> (f64, V3) {
        let (v, g) = self.variance_gradient(p);
        let root = v.sqrt();
        let grad = if v > 1e-18 {
            g * (self.distance_scale / (2.0 * root))
        } else {
            V3::zeros()
        };
        (self.distance_scale * root, grad)
    }

    /// Largest ‖∇m‖ found at the surface training points and on a 9³ lattice of the
    /// scaled box (×1.05): a Lipschitz estimate of the mean.
    fn lipschitz_estimate(&self) -> f64 {
        let mut best: f64 = 0.0;
        let steps = 9;
        for i in 0..steps {
            for j in 0..steps {
                for k in 0..steps {
                    let t = V3::new(i as f64, j as f64, k as f64) / (steps - 1) as f64;
                    let p = self.box_min + (self.box_max - self.box_min).component_mul(&t);
                    best = best.max(self.mean_gradient(&p).1.norm());
                }
            }
        }
        for t in &self.training[..self.n_surface] {
            best = best.max(self.mean_gradient(&t.position).1.norm());
        }
        if best > 1e-9 && best.is_finite() {
            best * 1.05
        } else {
            1.0
        }
    }

    /// The training set (surface, then exterior, then interior points).
    pub fn training_points(&self) -> &[TrainingPoint] {
        &self.training
    }

    /// How many of the training points are surface points.
    pub fn surface_count(&self) -> usize {
        self.n_surface
    }

    /// The scaled bounding box (min, max corners) the exterior points sit on.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        (self.box_min, self.box_max)
    }

    /// The kernel's support radius R, metres.
    pub fn kernel_radius(&self) -> f64 {
        self.r
    }

    /// 1 / (a Lipschitz estimate of the mean inside the scaled box): the factor that turns
    /// the mean into the distance-like value the energy reads, which then underestimates
    /// the distance to the zero level set rather than overestimating it (culling in E_pen
    /// relies on |d| ≤ true distance).
    pub fn distance_scale(&self) -> f64 {
        self.distance_scale
    }
}

/// The object as the energy sees it: `distance = distance_scale · mean`, gradient scaled
/// alike, normal = ∇m/‖∇m‖ (treated as locally constant, like the grid's). Past the
/// scaled box (where the exterior points sit and beyond which the thin-plate kernel has no
/// support, so the mean would fall back to the prior 0, "on the surface") it is the value
/// at the clamped point plus the distance to the box, like [`crate::object::SdfGrid`]
/// outside its grid: positive and growing away from the object.
impl ObjectField for Gpis {
    /// A fitted shape: a distance only near its data ([`ObjectField::metric_inside`]).
    fn metric_inside(&self) -> bool {
        false
    }

    fn distance_gradient(&self, p: &V3) -> (f64, V3) {
        let mut q = *p;
        let mut outside = V3::zeros();
        let mut clamped = [false; 3];
        for a in 0..3 {
            let c = p[a].clamp(self.box_min[a], self.box_max[a]);
            if c != p[a] {
                clamped[a] = true;
                outside[a] = p[a] - c;
                q[a] = c;
            }
        }
        let (m, g) = self.mean_gradient(&Point3::from(q));
        extend_past_box(
            m * self.distance_scale,
            g * self.distance_scale,
            clamped,
            &outside,
        )
    }

    fn sample(&self, p: &V3) -> FieldSample {
        let (distance, gradient) = self.distance_gradient(p);
        FieldSample {
            distance,
            gradient,
            normal: unit_or_zero(&gradient),
            normal_jacobian: None,
        }
    }

    /// The surface points are fitted with 5 mm noise: the zero level set can sit that far
    /// from them (twice, to be safe).
    fn cull_margin(&self) -> f64 {
        2.0 * 0.005
    }

    fn variance_gradient(&self, p: &V3) -> Option<(f64, V3)> {
        Some(Gpis::variance_gradient(self, &Point3::from(*p)))
    }

    /// Two triangular solves per point (docs/performance.md): affordable at 8 contacts, not at every
    /// hand point; plan on a [`GpisGrid`] for the uncertain margin.
    fn distance_std_gradient(&self, p: &V3) -> Option<(f64, V3)> {
        Some(Gpis::distance_std_gradient(self, &Point3::from(*p)))
    }

    /// The prior's: v ≤ k(0) = R³.
    fn distance_std_bound(&self) -> f64 {
        self.distance_scale * self.r3.sqrt()
    }

    fn observed_std(&self) -> f64 {
        *self.observed_std.get_or_init(|| {
            let mut seen: Vec<f64> = self.training[..self.n_surface]
                .iter()
                .map(|t| self.distance_std_gradient(&t.position).0)
                .collect();
            seen.sort_by(f64::total_cmp);
            seen[seen.len() / 2]
        })
    }
}

impl GpisParams {
    /// Checks the settings ([`Gpis::fit`] does too), so that a command can refuse bad ones
    /// before any work.
    pub fn check(&self) -> Result<(), GpisError> {
        check_params(self)
    }
}
