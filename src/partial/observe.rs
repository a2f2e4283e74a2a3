//! Partial observations: the point cloud a depth camera would see of an object, by ray
//! casting its true mesh (parry3d) from 1, 2 or 3 viewpoints, with Gaussian depth noise.
//! This is what SpringGrasp plans from instead of the full mesh.
//!
//! Camera model: each view looks at the object centre (the mesh's bounding-box centre)
//! from `distance` metres along a viewing direction, with a square image of
//! `resolution × resolution` rays. [`Projection::Pinhole`] rays start at the camera and
//! spread over a field of view that just fits the object's bounding sphere (plus 10 %);
//! [`Projection::Orthographic`] rays are parallel and cover the same sphere. A hit at depth
//! t along the unit ray becomes a point at t + N(0, `noise`²) along the same ray: depth
//! noise, as a time-of-flight or stereo sensor has, not isotropic jitter.
//!
//! Default viewpoints ([`default_views`]): 1 to 3 directions 120° apart in azimuth around
//! the vertical axis (z up), starting on +x, all [`DEFAULT_ELEVATION_DEG`] above the
//! horizontal, the way a table-top camera sees an object ("slightly above").
//!
//! Normals: the outward normal of the face hit, turned toward the camera (a visible
//! surface faces the sensor; for a closed, outward-oriented mesh this is its own outward
//! normal, for an open scan it repairs faces of either orientation).
//!
//! Determinism: one ChaCha8 stream seeded with `seed`, rays in a fixed order (view, row,
//! column), so a seed always gives the same cloud.
use nalgebra::{Point3, Vector3};
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::FeatureId;
use rand::{Rng, SeedableRng};

use crate::object::{Mesh, SurfacePoint};

/// Elevation of the default viewpoints above the horizontal, degrees.
pub const DEFAULT_ELEVATION_DEG: f64 = 30.0;

/// The most default viewpoints there are.
pub const MAX_DEFAULT_VIEWS: usize = 3;

/// How the rays of one view are laid out.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    /// Rays from one camera centre (a real depth camera).
    Pinhole,
    /// Parallel rays (an idealised sensor; even coverage regardless of distance).
    Orthographic,
}

/// The sensor (serde; unknown keys rejected; missing keys default).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensor {
    /// Rays per image side (default 64: 4096 rays per view).
    pub resolution: usize,
    /// Camera distance from the object centre, metres (default 0.5; must exceed the
    /// object's bounding-sphere radius).
    pub distance: f64,
    /// Standard deviation of the depth noise, metres (default 0.001; 0 for exact hits).
    pub noise: f64,
    /// Ray layout (default pinhole).
    pub projection: Projection,
}

impl Default for Sensor {
    fn default() -> Self {
        Sensor {
            resolution: 64,
            distance: 0.5,
            noise: 0.001,
            projection: Projection::Pinhole,
        }
    }
}

impl Sensor {
    /// Checks the settings that do not depend on the object (the camera distance must also
    /// exceed the object's bounding-sphere radius, which [`observe`] checks), so that a
    /// command can refuse bad settings before any work.
    pub fn check(&self) -> Result<(), ObserveError> {
        if !(1..=4096).contains(&self.resolution) {
            return Err(ObserveError::BadSensor {
                reason: format!(
                    "resolution must be 1 to 4096 rays per side, got {}",
                    self.resolution
                ),
            });
        }
        if !(self.noise >= 0.0 && self.noise.is_finite()) {
            return Err(ObserveError::BadSensor {
                reason: format!(
                    "noise must be a finite standard deviation ≥ 0 m, got {}",
                    self.noise
                ),
            });
        }
        if !(self.distance > 0.0 && self.distance.is_finite()) {
            return Err(ObserveError::BadSensor {
                reason: format!(
                    "camera distance must be a positive number of metres, got {}",
                    self.distance
                ),
            });
        }
        Ok(())
    }
}

/// One observed point, with the view that saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedPoint {
    /// Position (with noise) and the outward unit normal of the face hit (object frame).
    pub point: SurfacePoint,
    /// Index of the view in the list passed to [`observe`].
    pub view: usize,
}

/// What went wrong while observing; each message names the problem and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObserveError {
    /// No views, or more default views than there are.
    #[error("{count} views requested: choose 1 to {MAX_DEFAULT_VIEWS} default views, or pass your own view directions")]
    ViewCount { count: usize },
    /// A view direction is zero or not finite.
    #[error("view {index}: direction {direction:?} is zero or not finite; give a non-zero direction from the object centre toward the camera")]
    BadView { index: usize, direction: [f64; 3] },
    /// A sensor setting is out of range.
    #[error("invalid sensor setting: {reason}")]
    BadSensor { reason: String },
    /// The mesh has no faces or a non-finite vertex.
    #[error(
        "cannot observe the mesh: {reason} (load it through ObjectModel / validate_mesh first)"
    )]
    BadMesh { reason: String },
}

/// The `count` default viewing directions (unit, from the object centre toward the
/// camera): azimuths 0°, 120°, 240° (first `count`), elevation [`DEFAULT_ELEVATION_DEG`].
pub fn default_views(count: usize) -> Result<Vec<Vector3<f64>>, ObserveError> {
    if count == 0 || count > MAX_DEFAULT_VIEWS {
        return Err(ObserveError::ViewCount { count });
    }
    let el = DEFAULT_ELEVATION_DEG.to_radians();
    Ok((0..count)
        .map(|k| {
            let az = (k as f64 * 120.0).to_radians();
            Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
        })
        .collect())
}

/// The point cloud of `mesh` seen from each direction in `views` (from the object centre
/// toward the camera; normalised here) by `sensor`, noise drawn from `seed`.
pub fn observe(
    mesh: &Mesh,
    views: &[Vector3<f64>],
    sensor: &Sensor,
    seed: u64,
) -> Result<Vec<ObservedPoint>, ObserveError> {
    if views.is_empty() {
        return Err(ObserveError::ViewCount { count: 0 });
    }
    check_mesh(mesh)?;
    sensor.check()?;
    let bounds = mesh.bounds();
    let centre = bounds.center();
    let radius = 0.5 * bounds.diagonal();
    if !(sensor.distance.is_finite() && sensor.distance > radius * 1.01) {
        return Err(ObserveError::BadSensor {
            reason: format!("camera distance {} m must exceed the object's bounding-sphere radius {radius:.3} m; move the camera back", sensor.distance),
        });
    }
    let dirs = view_directions(views)?;

    let trimesh = mesh.to_trimesh();
    let n_faces = mesh.faces.len() as u32;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let res = sensor.resolution;
    // Image plane half-size: tan of the half field of view (pinhole) or metres (orthographic).
    let margin = 1.1;
    let half = match sensor.projection {
        Projection::Pinhole => (radius / sensor.distance).asin().tan() * margin,
        Projection::Orthographic => radius * margin,
    };
    let max_toi = sensor.distance + 2.0 * radius;
    let mut out = Vec::new();
    for (view, d) in dirs.iter().enumerate() {
        let eye = centre + d * sensor.distance;
        let forward = -d;
        // Image axes: `right` horizontal, `up` as close to +z as the view allows.
        let helper = if forward.z.abs() > 0.99 {
            Vector3::x()
        } else {
            Vector3::z()
        };
        let right = forward.cross(&helper).normalize();
        let up = right.cross(&forward);
        for row in 0..res {
            for col in 0..res {
                let u = ((col as f64 + 0.5) / res as f64 * 2.0 - 1.0) * half;
                let v = ((row as f64 + 0.5) / res as f64 * 2.0 - 1.0) * half;
                let (origin, dir) = match sensor.projection {
                    Projection::Pinhole => (eye, (forward + right * u + up * v).normalize()),
                    Projection::Orthographic => (eye + right * u + up * v, forward),
                };
                // One noise draw per ray (hit or not), so rays do not shift each other's draws.
                let noise = gaussian(&mut rng) * sensor.noise;
                let ray = Ray::new(origin, dir);
                let Some(hit) = trimesh.cast_local_ray_and_get_normal(&ray, max_toi, false) else {
                    continue;
                };
                let mut normal = match hit.feature {
                    FeatureId::Face(f) => mesh
                        .face_cross((f % n_faces) as usize)
                        .try_normalize(0.0)
                        .unwrap_or(hit.normal),
                    _ => hit.normal,
                };
                if normal.dot(&dir) > 0.0 {
                    normal = -normal;
                }
                let position: Point3<f64> = origin + dir * (hit.time_of_impact + noise);
                out.push(ObservedPoint {
                    point: SurfacePoint { position, normal },
                    view,
                });
            }
        }
    }
    Ok(out)
}

/// Checks that the mesh can be seen: it has faces and finite vertices.
fn check_mesh(mesh: &Mesh) -> Result<(), ObserveError> {
    if mesh.faces.is_empty() {
        return Err(ObserveError::BadMesh {
            reason: "it has no faces".into(),
        });
    }
    if let Some(i) = mesh
        .vertices
        .iter()
        .position(|v| !v.coords.iter().all(|c| c.is_finite()))
    {
        return Err(ObserveError::BadMesh {
            reason: format!("vertex {i} is not finite"),
        });
    }
    Ok(())
}

/// The views as unit directions; an error for a zero or non-finite one.
fn view_directions(views: &[Vector3<f64>]) -> Result<Vec<Vector3<f64>>, ObserveError> {
    let mut dirs = Vec::with_capacity(views.len());
    for (index, v) in views.iter().enumerate() {
        match v.try_normalize(1e-12) {
            Some(d) if d.iter().all(|c| c.is_finite()) => dirs.push(d),
            _ => {
                return Err(ObserveError::BadView {
                    index,
                    direction: [v.x, v.y, v.z],
                })
            }
        }
    }
    Ok(dirs)
}

/// The positions of an observed cloud (what [`super::gpis::Gpis::fit`] takes).
pub fn positions(cloud: &[ObservedPoint]) -> Vec<Point3<f64>> {
    cloud.iter().map(|o| o.point.position).collect()
}

/// A standard normal draw (Box–Muller; the `rand` build here has no distributions).
fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]: ln is finite
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
