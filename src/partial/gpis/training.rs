//! The GPIS's training set: the cloud checked, the scaled box around it, the surface,
//! exterior and interior points with their values and noise; and the settings' checks.
use nalgebra::Point3;
use rand::{Rng, SeedableRng};

use super::{ExteriorLayout, GpisError, GpisParams, TrainingPoint};
use crate::V3;

/// Checks the cloud: not empty, every point finite.
pub(super) fn check_cloud(cloud: &[Point3<f64>]) -> Result<(), GpisError> {
    if cloud.is_empty() {
        return Err(GpisError::EmptyCloud);
    }
    if let Some(index) = cloud
        .iter()
        .position(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        let p = cloud[index];
        return Err(GpisError::NonFinitePoint {
            index,
            x: p.x,
            y: p.y,
            z: p.z,
        });
    }
    Ok(())
}

/// The bounding box of the surface points scaled by `box_scale` about its centre: centre,
/// half sides and longest side; an error when it is degenerate.
pub(super) fn scaled_box(
    surface: &[Point3<f64>],
    box_scale: f64,
) -> Result<(Point3<f64>, V3, f64), GpisError> {
    // The scaled bounding box of the surface points.
    let mut lo = Point3::from([f64::INFINITY; 3]);
    let mut hi = Point3::from([f64::NEG_INFINITY; 3]);
    for p in surface {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let centre = nalgebra::center(&lo, &hi);
    let half = (hi - lo) * (0.5 * box_scale);
    let longest = 2.0 * half.max();
    if !(longest > 1e-6) {
        return Err(GpisError::Degenerate { longest });
    }
    Ok((centre, half, longest))
}

/// The training points: the surface points at value 0, the exterior points of the box at
/// half its longest side, and interior points (softmax-weighted means of the surface
/// points, seeded) at minus a quarter of it.
pub(super) fn training_points(
    surface: &[Point3<f64>],
    (centre, half, longest): (Point3<f64>, V3, f64),
    params: &GpisParams,
) -> Vec<TrainingPoint> {
    let mut training: Vec<TrainingPoint> = surface
        .iter()
        .map(|&position| TrainingPoint {
            position,
            value: 0.0,
            noise: params.surface_noise,
        })
        .collect();
    for e in exterior_offsets(params.exterior) {
        training.push(TrainingPoint {
            position: centre + half.component_mul(&e),
            value: 0.5 * longest,
            noise: params.exterior_noise,
        });
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(params.seed);
    let mut logits = vec![0.0; surface.len()];
    for _ in 0..params.interior_points {
        for l in logits.iter_mut() {
            *l = params.interior_temperature * rng.random::<f64>();
        }
        let top = logits.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let (mut sum, mut acc) = (0.0, V3::zeros());
        for (l, p) in logits.iter().zip(surface) {
            let w = (l - top).exp();
            sum += w;
            acc += p.coords * w;
        }
        training.push(TrainingPoint {
            position: Point3::from(acc / sum),
            value: -0.25 * longest,
            noise: params.interior_noise,
        });
    }
    training
}

pub(super) fn check_params(p: &GpisParams) -> Result<(), GpisError> {
    let bad = |reason: String| Err(GpisError::BadParams { reason });
    if p.max_surface_points == 0 || p.max_surface_points > 5000 {
        return bad(format!(
            "max_surface_points must be 1 to 5000 (the fit is cubic in it), got {}",
            p.max_surface_points
        ));
    }
    for (name, v) in [
        ("surface_noise", p.surface_noise),
        ("exterior_noise", p.exterior_noise),
        ("interior_noise", p.interior_noise),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return bad(format!(
                "{name} must be a positive standard deviation in metres, got {v}"
            ));
        }
    }
    if !(p.box_scale >= 1.0 && p.box_scale.is_finite()) {
        return bad(format!(
            "box_scale must be at least 1 (the exterior points must lie outside the cloud), got {}",
            p.box_scale
        ));
    }
    if !(p.interior_temperature >= 0.0 && p.interior_temperature.is_finite()) {
        return bad(format!(
            "interior_temperature must be finite and ≥ 0, got {}",
            p.interior_temperature
        ));
    }
    Ok(())
}

/// Exterior points as offsets in units of the box half-size.
fn exterior_offsets(layout: ExteriorLayout) -> Vec<V3> {
    let mut out = Vec::new();
    for i in 0..8 {
        out.push(V3::new(
            if i & 1 == 0 { -1.0 } else { 1.0 },
            if i & 2 == 0 { -1.0 } else { 1.0 },
            if i & 4 == 0 { -1.0 } else { 1.0 },
        ));
    }
    match layout {
        ExteriorLayout::CornersAndFaceCentres => {
            for a in 0..3 {
                for s in [-1.0, 1.0] {
                    let mut v = V3::zeros();
                    v[a] = s;
                    out.push(v);
                }
            }
        }
        ExteriorLayout::CornersAndEdgeMidpoints => {
            // An edge runs along axis a; the other two coordinates are at ±1.
            for a in 0..3 {
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                for sb in [-1.0, 1.0] {
                    for sc in [-1.0, 1.0] {
                        let mut v = V3::zeros();
                        v[b] = sb;
                        v[c] = sc;
                        out.push(v);
                    }
                }
            }
        }
    }
    out
}
