//! The object's encoding: a basis point set (BPS) of signed distances. A fixed set of
//! points, drawn once from a seeded stream uniformly in a ball a little larger than the
//! normalised objects, is looked up in the object's signed-distance grid (the one the
//! optimiser already loads); each distance, divided by the ball's radius and clipped to
//! [−1, 1], is one feature. DexDiffuser conditions on the same kind of encoding: it costs
//! 1024 grid look-ups, needs no learned encoder, and rotating the object is rotating the
//! basis, which is how the training set is augmented.
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::object::ObjectField;

/// Basis points (the length of the object feature).
pub const BASIS_POINTS: usize = 1024;

/// Radius of the ball the basis fills, metres: the normalised objects' vertices lie within
/// 0.155 m of their centre (`--scaling normalized --scale 0.16`), the wrists within 0.25 m.
pub const BASIS_RADIUS: f64 = 0.22;

/// The basis: `n` points uniform in the ball of radius `radius`, from a ChaCha8 stream
/// seeded with `seed` (rejection sampling from the cube).
pub fn basis_points(seed: u64, n: usize, radius: f64) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(n);
    while points.len() < n {
        let p = Vector3::new(
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
        );
        if p.norm_squared() <= 1.0 {
            points.push(p * radius);
        }
    }
    points
}

/// The feature of `field` seen rotated by `rotation` (object frame → the frame the grasp
/// is expressed in): the distance at Rᵀ·b for every basis point b, over `radius`, clipped.
pub fn encode(
    field: &dyn ObjectField,
    basis: &[Vector3<f64>],
    radius: f64,
    rotation: &Matrix3<f64>,
) -> Vec<f32> {
    let back = rotation.transpose();
    basis
        .iter()
        .map(|b| (field.distance(&(back * b)) / radius).clamp(-1.0, 1.0) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::SphereField;

    #[test]
    fn sphere_features_are_the_exact_distances() {
        let basis = basis_points(1, 64, 0.2);
        assert!(basis.iter().all(|b| b.norm() <= 0.2));
        let sphere = SphereField {
            centre: Vector3::zeros(),
            radius: 0.1,
        };
        let f = encode(&sphere, &basis, 0.2, &Matrix3::identity());
        for (b, v) in basis.iter().zip(&f) {
            assert!((*v as f64 - (b.norm() - 0.1) / 0.2).abs() < 1e-6);
        }
        assert_eq!(basis, basis_points(1, 64, 0.2));
    }
}
