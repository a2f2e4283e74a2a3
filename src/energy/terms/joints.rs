//! E_joint: joint-limit violation.

/// Σ_j max(0, q_j − hi_j) + max(0, lo_j − q_j) over the joints of one hand (radians);
/// adds `w · ∂E/∂q` to `grad` (one entry per joint). Zero inside the limits.
pub fn joint_limits(q: &[f64], ranges: &[[f64; 2]], w: f64, grad: Option<&mut [f64]>) -> f64 {
    let mut e = 0.0;
    let mut grad = grad;
    for (j, (&q, r)) in q.iter().zip(ranges).enumerate() {
        let s = if q > r[1] {
            e += q - r[1];
            1.0
        } else if q < r[0] {
            e += r[0] - q;
            -1.0
        } else {
            continue;
        };
        if let Some(g) = grad.as_deref_mut() {
            g[j] += w * s;
        }
    }
    e
}
