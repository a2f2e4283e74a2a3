//! Partial views: observing an object from 1, 2, 3 views, fitting the GPIS and querying it;
//! then the GPIS on 2, 3 and 4 mm grids (build time, accuracy near the surface, query cost).
use std::hint::black_box;
use std::time::Instant;

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::gpis::GpisGrid;
use crate::object::{Mesh, ObjectField};
use crate::partial::{PartialObject, PartialSettings};

/// One fit from a number of views.
#[derive(Debug, Clone)]
pub struct GpisFit {
    pub views: usize,
    pub observed_points: usize,
    pub training_points: usize,
    /// Observing and fitting, seconds.
    pub fit_seconds: f64,
    /// A distance + gradient query, and a full query with variance, seconds.
    pub query_seconds: f64,
    pub variance_query_seconds: f64,
    pub grids: Vec<GpisGridFit>,
}

/// The fit's grid at one voxel size.
#[derive(Debug, Clone)]
pub struct GpisGridFit {
    pub voxel: f64,
    pub dims: [usize; 3],
    pub build_seconds: f64,
    /// |grid − exact| at `points` random points with |exact distance| < 2 cm: distance and σ,
    /// max and mean, metres; the grid's largest σ.
    pub points: usize,
    pub distance_max: f64,
    pub distance_mean: f64,
    pub std_max: f64,
    pub std_mean: f64,
    pub max_std: f64,
    /// Distance + gradient, and with σ, seconds.
    pub query_seconds: f64,
    pub std_query_seconds: f64,
}

/// The fits of `mesh` (named `name`) from 1, 2 and 3 views with the default settings.
pub fn gpis(name: &str, mesh: &Mesh) -> anyhow::Result<Vec<GpisFit>> {
    let settings = PartialSettings::default();
    let extent = mesh.bounds().extent();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let points: Vec<Vector3<f64>> = (0..20_000)
        .map(|_| Vector3::from_fn(|i, _| rng.random_range(-0.6..0.6) * extent[i]))
        .collect();
    let mut out = Vec::new();
    for views in 1..=3 {
        let reps = 5;
        let t0 = Instant::now();
        let mut fitted = None;
        for _ in 0..reps {
            fitted = Some(black_box(PartialObject::observe(
                name, mesh, views, &settings,
            )?));
        }
        let fit_seconds = t0.elapsed().as_secs_f64() / reps as f64;
        let p = fitted.expect("reps > 0");
        let t0 = Instant::now();
        let mut acc = 0.0;
        for q in &points {
            acc += p.gpis.distance_gradient(q).0;
        }
        let query_seconds = t0.elapsed().as_secs_f64() / points.len() as f64;
        let t0 = Instant::now();
        for q in points.iter().take(2000) {
            acc += p.gpis.query(&Point3::from(*q)).variance;
        }
        let variance_query_seconds = t0.elapsed().as_secs_f64() / 2000.0;
        black_box(acc);
        // Random points of the fit's box with |exact distance| < 2 cm, at most 3000.
        let (lo, hi) = p.gpis.bounds();
        let near: Vec<Vector3<f64>> = (0..40_000)
            .map(|_| Vector3::from_fn(|i, _| rng.random_range(lo[i]..hi[i])))
            .filter(|q| p.gpis.distance(q).abs() < 0.02)
            .take(3000)
            .collect();
        let mut grids = Vec::new();
        for voxel in [0.002, 0.003, 0.004] {
            let reps = 3;
            let t0 = Instant::now();
            let mut built = None;
            for _ in 0..reps {
                built = Some(black_box(GpisGrid::build(&p.gpis, voxel)?));
            }
            let build_seconds = t0.elapsed().as_secs_f64() / reps as f64;
            let g = built.expect("reps > 0");
            let a = g.accuracy(&p.gpis, &near);
            let t0 = Instant::now();
            let mut acc = 0.0;
            for q in &points {
                acc += g.distance_gradient(q).0;
            }
            let query_seconds = t0.elapsed().as_secs_f64() / points.len() as f64;
            let t0 = Instant::now();
            for q in &points {
                acc += g.distance_gradient(q).0 + g.distance_std_gradient(q).map_or(0.0, |s| s.0);
            }
            let std_query_seconds = t0.elapsed().as_secs_f64() / points.len() as f64;
            black_box(acc);
            grids.push(GpisGridFit {
                voxel,
                dims: g.dims(),
                build_seconds,
                points: a.points,
                distance_max: a.distance_max,
                distance_mean: a.distance_mean,
                std_max: a.std_max,
                std_mean: a.std_mean,
                max_std: g.max_std(),
                query_seconds,
                std_query_seconds,
            });
        }
        out.push(GpisFit {
            views,
            observed_points: p.cloud.len(),
            training_points: p.gpis.training_points().len(),
            fit_seconds,
            query_seconds,
            variance_query_seconds,
            grids,
        });
    }
    Ok(out)
}
