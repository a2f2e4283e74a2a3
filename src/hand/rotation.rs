//! The 6D rotation representation (Zhou et al. 2019) and quaternion helpers.
//!
//! A rot6d value is 6 raw numbers `[a1 (3), a2 (3)]`, the intended first and second
//! *columns* of a rotation matrix. Gram–Schmidt maps them to a rotation:
//! `b1 = a1/‖a1‖`, `u2 = a2 − (b1·a2) b1`, `b2 = u2/‖u2‖`, `b3 = b1 × b2`, `R = [b1 b2 b3]`.
//! The map is defined unless `a1 = 0` or `a2 ∥ a1`; then the result is not finite (NaN),
//! which callers see rather than a made-up rotation.
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Rotation matrix of a raw rot6d value (Gram–Schmidt, see the module doc).
pub fn rot6d_to_matrix(r: &[f64; 6]) -> Matrix3<f64> {
    let gs = GramSchmidt::new(r);
    Matrix3::from_columns(&[gs.b1, gs.b2, gs.b3])
}

/// The rot6d value of a rotation matrix: its first two columns `[R00 R10 R20 R01 R11 R21]`.
pub fn matrix_to_rot6d(m: &Matrix3<f64>) -> [f64; 6] {
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
    ]
}

/// Rotation matrix of a quaternion in MuJoCo order `[w, x, y, z]` (normalised first).
pub fn quat_to_matrix(q: &[f64; 4]) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner()
}

/// Unit quaternion `[w, x, y, z]` (MuJoCo order, w ≥ 0) of a rotation matrix, which must
/// be orthonormal.
pub fn matrix_to_quat(m: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// Intermediate values of the Gram–Schmidt map, kept for its vector–Jacobian product.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GramSchmidt {
    pub b1: Vector3<f64>,
    pub b2: Vector3<f64>,
    pub b3: Vector3<f64>,
    /// ‖a1‖.
    n1: f64,
    /// ‖u2‖.
    n2: f64,
    /// b1 · a2.
    s: f64,
    /// a2.
    a2: Vector3<f64>,
}

impl GramSchmidt {
    pub fn new(r: &[f64; 6]) -> Self {
        let a1 = Vector3::new(r[0], r[1], r[2]);
        let a2 = Vector3::new(r[3], r[4], r[5]);
        let n1 = a1.norm();
        let b1 = a1 / n1;
        let s = b1.dot(&a2);
        let u2 = a2 - b1 * s;
        let n2 = u2.norm();
        let b2 = u2 / n2;
        let b3 = b1.cross(&b2);
        GramSchmidt {
            b1,
            b2,
            b3,
            n1,
            n2,
            s,
            a2,
        }
    }

    /// Chain rule through the map: given `g_k = ∂E/∂b_k` (the gradient of some E with
    /// respect to the three columns), returns `∂E/∂r` for the 6 raw numbers.
    pub fn vjp(&self, g1: Vector3<f64>, g2: Vector3<f64>, g3: Vector3<f64>) -> [f64; 6] {
        // b3 = b1 × b2: dE = g3·(db1 × b2) + g3·(b1 × db2).
        let mut gb1 = g1 + self.b2.cross(&g3);
        let gb2 = g2 + g3.cross(&self.b1);
        // b2 = u2 / ‖u2‖.
        let gu2 = (gb2 - self.b2 * self.b2.dot(&gb2)) / self.n2;
        // u2 = a2 − (b1·a2) b1.
        let ga2 = gu2 - self.b1 * self.b1.dot(&gu2);
        gb1 -= self.a2 * self.b1.dot(&gu2) + gu2 * self.s;
        // b1 = a1 / ‖a1‖.
        let ga1 = (gb1 - self.b1 * self.b1.dot(&gb1)) / self.n1;
        [ga1.x, ga1.y, ga1.z, ga2.x, ga2.y, ga2.z]
    }
}
