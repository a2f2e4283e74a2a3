//! Planning from a partial view: the object as a depth camera sees it from 1–3 viewpoints
//! ([`observe`]), a GPIS fitted to that cloud ([`gpis`], precomputed onto a grid by
//! [`gpis::GpisGrid`]), and the pieces the optimiser needs ([`PlanningObject`]). Grasps
//! planned this way are validated on the true mesh, which the planner never sees.
//!
//! `crate::observe` and `crate::gpis` are the same modules re-exported at the top.
pub mod gpis;
mod gpis_grid;
pub mod observe;

use nalgebra::{Point3, Vector3};

use crate::object::{FieldSample, Mesh, ObjectField, ObjectModel, PlanningObject};
use gpis::{Gpis, GpisError, GpisGrid, GpisParams};
use observe::{default_views, observe, ObserveError, ObservedPoint, Sensor};

/// At most this many observed points go into E_pen (the mesh model uses 2000 samples);
/// the cloud is thinned evenly by index, which keeps every view's share.
pub const MAX_PEN_POINTS: usize = 2000;

/// Settings of a partial observation (serde; unknown keys rejected; missing keys default,
/// so a config file names only what it changes).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PartialSettings {
    pub sensor: Sensor,
    pub gpis: GpisParams,
    /// Seed of the sensor noise (with the object it fixes the cloud).
    pub seed: u64,
    /// Plan on the GPIS precomputed onto a grid of this node spacing, metres
    /// ([`GpisGrid`]; 3 mm keeps it within a few tenths of a mm of the exact GPIS near
    /// the surface), instead of on the exact posterior. Default `None`: the exact GPIS (and
    /// absent from files written without it). Needed in practice for
    /// [`crate::energy::EnergyConfig::uncertain_margin`], which reads σ at every hand point.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid_voxel: Option<f64>,
}

/// Why a partial model could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PartialError {
    #[error("observing `{object}` from {views} view(s): {source}")]
    Observe {
        object: String,
        views: usize,
        source: ObserveError,
    },
    #[error(
        "fitting a GPIS to the {points} points of `{object}` seen from {views} view(s): {source}"
    )]
    Fit {
        object: String,
        views: usize,
        points: usize,
        source: GpisError,
    },
    #[error("`{object}` seen from {views} view(s) gives only {points} points; the optimiser needs at least 4 (move the sensor closer or raise its resolution)")]
    TooFewPoints {
        object: String,
        views: usize,
        points: usize,
    },
    #[error("gridding the GPIS of `{object}` seen from {views} view(s): {source}")]
    Grid {
        object: String,
        views: usize,
        source: GpisError,
    },
}

/// An object seen from `views` viewpoints and the GPIS fitted to it.
pub struct PartialObject {
    pub views: usize,
    pub cloud: Vec<ObservedPoint>,
    pub gpis: Gpis,
    /// The GPIS on a grid, when [`PartialSettings::grid_voxel`] asks for one: then the
    /// planner reads it instead of `gpis`.
    pub grid: Option<GpisGrid>,
    /// The cloud as a mesh without faces: its convex hull seeds the initial wrist poses.
    pub hull: Mesh,
}

impl PartialObject {
    /// Observes `mesh` (object frame, centred) from the first `views` default viewpoints
    /// and fits the GPIS.
    pub fn observe(
        name: &str,
        mesh: &Mesh,
        views: usize,
        settings: &PartialSettings,
    ) -> Result<Self, PartialError> {
        let dirs = default_views(views).map_err(|source| PartialError::Observe {
            object: name.into(),
            views,
            source,
        })?;
        let cloud = observe(mesh, &dirs, &settings.sensor, settings.seed).map_err(|source| {
            PartialError::Observe {
                object: name.into(),
                views,
                source,
            }
        })?;
        if cloud.len() < 4 {
            return Err(PartialError::TooFewPoints {
                object: name.into(),
                views,
                points: cloud.len(),
            });
        }
        let points: Vec<Point3<f64>> = cloud.iter().map(|c| c.point.position).collect();
        let gpis = Gpis::fit(&points, &settings.gpis).map_err(|source| PartialError::Fit {
            object: name.into(),
            views,
            points: points.len(),
            source,
        })?;
        let grid = match settings.grid_voxel {
            Some(voxel) => {
                Some(
                    GpisGrid::build(&gpis, voxel).map_err(|source| PartialError::Grid {
                        object: name.into(),
                        views,
                        source,
                    })?,
                )
            }
            None => None,
        };
        let hull = Mesh {
            vertices: points,
            faces: Vec::new(),
        };
        Ok(PartialObject {
            views,
            cloud,
            gpis,
            grid,
            hull,
        })
    }

    /// What the optimiser plans on: this object as the field (the grid if one was built,
    /// else the exact GPIS; see the [`ObjectField`] impl), the observed points for E_pen
    /// (at most [`MAX_PEN_POINTS`]) and the cloud's hull for initialisation.
    pub fn planning<'a>(&'a self, name: &'a str) -> PlanningObject<'a, PartialObject> {
        let n = self.cloud.len();
        let step = n.div_ceil(MAX_PEN_POINTS).max(1);
        let surface = self
            .cloud
            .iter()
            .step_by(step)
            .map(|c| c.point.position)
            .collect();
        PlanningObject {
            name,
            hull: &self.hull,
            field: self,
            surface,
            pieces: Vec::new(),
        }
    }
}

/// The field the planner reads: the [`GpisGrid`] when there is one, else the exact
/// [`Gpis`] (one branch per query; the exact path computes exactly what it did before).
impl ObjectField for PartialObject {
    #[inline]
    fn distance_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        match &self.grid {
            Some(g) => g.distance_gradient(p),
            None => self.gpis.distance_gradient(p),
        }
    }

    #[inline]
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        match &self.grid {
            Some(g) => g.distance(p),
            None => ObjectField::distance(&self.gpis, p),
        }
    }

    #[inline]
    fn sample(&self, p: &Vector3<f64>) -> FieldSample {
        match &self.grid {
            Some(g) => g.sample(p),
            None => self.gpis.sample(p),
        }
    }

    fn cull_margin(&self) -> f64 {
        match &self.grid {
            Some(g) => g.cull_margin(),
            None => self.gpis.cull_margin(),
        }
    }

    fn metric_inside(&self) -> bool {
        false
    }

    fn variance_gradient(&self, p: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        match &self.grid {
            Some(g) => ObjectField::variance_gradient(g, p),
            None => ObjectField::variance_gradient(&self.gpis, p),
        }
    }

    #[inline]
    fn distance_std_gradient(&self, p: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        match &self.grid {
            Some(g) => g.distance_std_gradient(p),
            None => ObjectField::distance_std_gradient(&self.gpis, p),
        }
    }

    fn distance_std_bound(&self) -> f64 {
        match &self.grid {
            Some(g) => g.distance_std_bound(),
            None => self.gpis.distance_std_bound(),
        }
    }

    fn observed_std(&self) -> f64 {
        ObjectField::observed_std(&self.gpis)
    }
}

/// How many true surface points [`PartialObject::quality`] compares the GPIS with.
pub const QUALITY_POINTS: usize = 500;
/// How far along the true normal the sign probes sit, metres.
pub const PROBE_OFFSET: f64 = 0.005;
/// Probes whose true signed distance is closer to 0 than this (metres) are not counted: the
/// grid is exact to about 0.5 mm, and a 5 mm probe into a 5 mm wall (the mug) ends on the
/// other surface, where neither sign is wrong.
pub const PROBE_MARGIN: f64 = 0.001;
/// A true surface point counts as seen when a cloud point is this close, metres.
pub const SEEN_RADIUS: f64 = 0.005;

/// How a GPIS compares with the true object on true surface points that it never saw
/// (the first [`QUALITY_POINTS`] of the object's surface samples: a farthest-point sample of
/// the mesh, normals oriented by the grid). Distances are the GPIS's [`ObjectField`]
/// distance (the scaled mean the energy reads), not the raw posterior mean.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GpisQuality {
    /// True surface points compared.
    pub surface_points: usize,
    /// Mean |GPIS distance| on them, metres (0 for a perfect fit).
    pub mean_abs_distance: f64,
    /// Largest |GPIS distance| on them, metres.
    pub max_abs_distance: f64,
    /// Probes counted: each point moved [`PROBE_OFFSET`] in and out along its true normal,
    /// less those within [`PROBE_MARGIN`] of the true surface.
    pub sign_probes: usize,
    /// Fraction of the probes where the GPIS distance has the true sign (negative inside).
    pub sign_accuracy: f64,
    /// The same, for the inward probes only.
    pub sign_accuracy_inside: f64,
    /// The same, for the outward probes only.
    pub sign_accuracy_outside: f64,
    /// True surface points within [`SEEN_RADIUS`] of a cloud point.
    pub seen_points: usize,
    /// The others.
    pub unseen_points: usize,
    /// Mean GPIS variance (m³) at the seen points (`None` when there are none).
    pub variance_seen: Option<f64>,
    /// Mean GPIS variance (m³) at the unseen points (`None` when there are none).
    pub variance_unseen: Option<f64>,
}

impl PartialObject {
    /// Compares the GPIS with `truth`, the object it observed (same frame): see
    /// [`GpisQuality`]. Deterministic: no random draws.
    pub fn quality(&self, truth: &ObjectModel) -> GpisQuality {
        let points = &truth.surface[..truth.surface.len().min(QUALITY_POINTS)];
        let cloud: Vec<Point3<f64>> = self.cloud.iter().map(|c| c.point.position).collect();
        let distance = |p: &Point3<f64>| self.gpis.distance_gradient(&p.coords).0;
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);

        let abs: Vec<f64> = points.iter().map(|s| distance(&s.position).abs()).collect();
        // [inside, outside]: (right, counted).
        let mut probes = [(0usize, 0usize); 2];
        for s in points {
            for (k, sign) in [-1.0, 1.0].into_iter().enumerate() {
                let p = s.position + s.normal * (sign * PROBE_OFFSET);
                let truth_d = truth.sdf.distance(&p);
                if truth_d.abs() < PROBE_MARGIN {
                    continue;
                }
                probes[k].1 += 1;
                if (distance(&p) < 0.0) == (truth_d < 0.0) {
                    probes[k].0 += 1;
                }
            }
        }
        let fraction =
            |(right, n): (usize, usize)| if n == 0 { 0.0 } else { right as f64 / n as f64 };

        let r2 = SEEN_RADIUS * SEEN_RADIUS;
        let (mut seen, mut unseen) = (Vec::new(), Vec::new());
        for s in points {
            let variance = self.gpis.query(&s.position).variance;
            if cloud.iter().any(|c| (c - s.position).norm_squared() <= r2) {
                seen.push(variance);
            } else {
                unseen.push(variance);
            }
        }
        GpisQuality {
            surface_points: points.len(),
            mean_abs_distance: mean(&abs).unwrap_or(0.0),
            max_abs_distance: abs.iter().cloned().fold(0.0, f64::max),
            sign_probes: probes[0].1 + probes[1].1,
            sign_accuracy: fraction((probes[0].0 + probes[1].0, probes[0].1 + probes[1].1)),
            sign_accuracy_inside: fraction(probes[0]),
            sign_accuracy_outside: fraction(probes[1]),
            seen_points: seen.len(),
            unseen_points: unseen.len(),
            variance_seen: mean(&seen),
            variance_unseen: mean(&unseen),
        }
    }
}
