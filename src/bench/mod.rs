//! The measurements behind `pipeline bench`: throughput of the inner-loop primitives
//! (kinematics, signed distance, one energy evaluation), of the optimiser and of the
//! validator, and the partial-view fits, on this machine. Each function does a fixed
//! amount of work after a warm-up and returns what it measured; the CLI prints it. They are
//! figures for notes, never test gates.
use std::hint::black_box;
use std::time::Instant;

use anyhow::Context as _;
use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::energy::EnergyProfile;
use crate::hand::{Bimanual, HandModel, HandPose, LinkFrames, Side, POSE_DIM};
use crate::object::ObjectModel;

mod diffusion;
mod gpis;
mod optimize;
mod validate;

pub use diffusion::{diffusion, DiffusionBench};
pub use gpis::{gpis, GpisFit, GpisGridFit};
pub use optimize::{optimize, optimize_rate, OptimizeBench};
pub use validate::{validate, BareStepCost, ConvexFcCost, FailFastCompare, ValidateBench};

/// One throughput figure: `count` units of work in `seconds`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rate {
    pub label: String,
    pub count: f64,
    pub seconds: f64,
    /// What is counted (`poses`, `queries`, `grasps`).
    pub unit: &'static str,
}

impl Rate {
    /// `label   N unit/s  (t µs each)`.
    pub fn line(&self) -> String {
        let per = self.seconds / self.count;
        let (scaled, suffix) = if per < 1e-6 {
            (per * 1e9, "ns")
        } else {
            (per * 1e6, "µs")
        };
        format!(
            "{:<44} {:>12.0} {}/s  ({scaled:.1} {suffix} each)",
            self.label,
            self.count / self.seconds,
            self.unit
        )
    }
}

/// Runs `work` once to warm up, then `reps` times, and returns seconds per rep.
pub fn time<F: FnMut()>(reps: usize, mut work: F) -> f64 {
    work();
    let start = Instant::now();
    for _ in 0..reps {
        work();
    }
    start.elapsed().as_secs_f64() / reps as f64
}

/// Each energy stage's share of the profiled time, in percent: kinematics, the contact
/// terms, E_pen, E_spen, E_bimpen, E_joint.
pub fn shares(p: &EnergyProfile) -> [f64; 6] {
    let total = p.kinematics + p.contacts + p.pen + p.spen + p.bimpen + p.joints;
    [p.kinematics, p.contacts, p.pen, p.spen, p.bimpen, p.joints].map(|x| 100.0 * x / total)
}

/// Random hand poses within the joint limits (seeded).
pub fn random_poses(hand: &HandModel, n: usize, seed: u64) -> Vec<HandPose> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let ranges = hand.joint_ranges();
    (0..n)
        .map(|_| {
            let axis = Vector3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            );
            let r: Matrix3<f64> = Rotation3::new(axis * 4.0).into_inner();
            let t = Vector3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>(),
            ) * 0.3;
            let mut q = [0.0; 22];
            for (k, qk) in q.iter_mut().enumerate() {
                *qk = ranges[k][0] + rng.random::<f64>() * (ranges[k][1] - ranges[k][0]);
            }
            HandPose::from_rotation(t, &r, q)
        })
        .collect()
}

/// Both hand models.
pub fn hands() -> anyhow::Result<(HandModel, HandModel)> {
    Ok((
        HandModel::load(Side::Left).context("cannot load the left hand model")?,
        HandModel::load(Side::Right).context("cannot load the right hand model")?,
    ))
}

/// Forward kinematics (one thread and batched), a contact point with its gradient, and the
/// hand's signed distance over all its geoms.
pub fn kinematics() -> anyhow::Result<Vec<Rate>> {
    let hand = HandModel::load(Side::Right).context("cannot load the right hand model")?;
    let poses = random_poses(&hand, 4096, 7);
    let mut frames = LinkFrames::new(&hand);
    let mut out = Vec::new();
    let s = time(20, || {
        for p in &poses {
            hand.forward(black_box(p), &mut frames);
        }
        black_box(&frames);
    });
    out.push(Rate {
        label: "kinematics: forward, 1 thread".into(),
        count: poses.len() as f64,
        seconds: s,
        unit: "poses",
    });

    let mut batch = vec![LinkFrames::new(&hand); poses.len()];
    let s = time(20, || hand.forward_batch(black_box(&poses), &mut batch));
    out.push(Rate {
        label: format!(
            "kinematics: forward_batch, {} threads",
            rayon::current_num_threads()
        ),
        count: poses.len() as f64,
        seconds: s,
        unit: "poses",
    });

    // The optimiser's per-contact cost: a contact point and its gradient chained to 31 numbers.
    let candidates = hand.contact_candidates();
    hand.forward(&poses[0], &mut frames);
    let mut grad = [0.0; POSE_DIM];
    let s = time(200, || {
        for c in candidates {
            let p = frames.point(c.link, &c.position);
            hand.accumulate_point_gradient(
                &frames,
                c.link,
                &p,
                &Vector3::new(0.1, -0.2, 0.3),
                &mut grad,
            );
        }
        black_box(&grad);
    });
    out.push(Rate {
        label: "kinematics: contact point + gradient".into(),
        count: candidates.len() as f64,
        seconds: s,
        unit: "points",
    });

    // Object points against the hand's collision primitives (E_pen's inner query).
    hand.forward_with_geoms(&poses[0], &mut frames);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let origin = *frames.translation(0);
    let queries: Vec<Vector3<f64>> = (0..2000)
        .map(|_| {
            origin
                + Vector3::new(
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>(),
                ) * 0.2
        })
        .collect();
    let s = time(50, || {
        let mut acc = 0.0;
        for q in &queries {
            acc += hand.signed_distance(&frames, q).distance;
        }
        black_box(acc);
    });
    out.push(Rate {
        label: "kinematics: hand signed distance (all geoms)".into(),
        count: queries.len() as f64,
        seconds: s,
        unit: "queries",
    });
    Ok(out)
}

/// Queries of an object's signed-distance grid (with gradient) at points within 2 cm of
/// its surface, as hand points are during a grasp: on one thread, then on all.
pub fn sdf(object: &ObjectModel) -> Vec<Rate> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let points: Vec<Point3<f64>> = (0..100_000)
        .map(|i| {
            let s = &object.surface[i % object.surface.len()];
            s.position + s.normal * (rng.random::<f64>() * 0.04 - 0.02)
        })
        .collect();
    let one = time(10, || {
        let mut acc = 0.0;
        for p in &points {
            acc += object.sdf.query(black_box(p)).0;
        }
        black_box(acc);
    });
    let all = time(10, || {
        let acc: f64 = points.par_iter().map(|p| object.sdf.query(p).0).sum();
        black_box(acc);
    });
    vec![
        Rate {
            label: format!("sdf: query + gradient, 1 thread ({})", object.name),
            count: points.len() as f64,
            seconds: one,
            unit: "queries",
        },
        Rate {
            label: format!(
                "sdf: query + gradient, {} threads ({})",
                rayon::current_num_threads(),
                object.name
            ),
            count: points.len() as f64,
            seconds: all,
            unit: "queries",
        },
    ]
}

/// One bimanual energy evaluation with its gradient on near-grasps of `object` (the hands
/// facing it from both sides, fingers flexed, jittered): variant `all`, its time shares, and
/// SpringGrasp's `convex` and `spring`.
pub fn energy(object: &ObjectModel) -> anyhow::Result<(Vec<Rate>, EnergyProfile)> {
    use crate::energy::{BimanualEnergy, GraspState, Variant, GRASP_DIM};
    use crate::hand::FLEXED_POSE;
    use crate::scene::HandPlacement;

    let (left, right) = hands()?;
    // What the optimiser reads by default: the grid of the convex pieces, and the pieces.
    let planning = crate::optimize::PlanningObject::from_model(object, &Variant::All.config())?;
    let energy = BimanualEnergy::new(
        Bimanual::new(&left, &right),
        planning.field,
        &planning.surface,
        Point3::origin(),
        Variant::All.config(),
    )
    .with_pieces(&planning.pieces);
    let placements = HandPlacement::facing_pair(0.04);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let states: Vec<GraspState> = (0..64)
        .map(|_| {
            let mut pose = |p: &HandPlacement, hand: &HandModel| {
                let ranges = hand.joint_ranges();
                let q = std::array::from_fn(|j| {
                    (FLEXED_POSE[j] + (rng.random::<f64>() - 0.5) * 0.4)
                        .clamp(ranges[j][0], ranges[j][1])
                });
                let t = p.position
                    + Vector3::new(
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                    ) * 0.02;
                HandPose::from_rotation(t, p.rotation.to_rotation_matrix().matrix(), q)
            };
            let poses = Bimanual::new(pose(&placements[0], &left), pose(&placements[1], &right));
            let contacts = Bimanual::new(
                std::array::from_fn(|_| rng.random_range(0..140)),
                std::array::from_fn(|_| rng.random_range(0..140)),
            );
            GraspState::new(poses, contacts)
        })
        .collect();
    let mut scratch = energy.scratch();
    let mut grad = [0.0; GRASP_DIM];
    let n = 3000;
    let mut rates = Vec::new();
    let s = time(3, || {
        for i in 0..n {
            black_box(energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad)));
        }
    });
    rates.push(Rate {
        label: format!(
            "energy: evaluation + gradient (variant all, {})",
            object.name
        ),
        count: n as f64,
        seconds: s,
        unit: "grasps",
    });
    scratch.profile = true;
    for i in 0..n {
        energy.evaluate(&states[i % states.len()], &mut scratch, Some(&mut grad));
    }
    let profile = scratch.timings;
    // SpringGrasp's terms (the convex E_fc is a conic program per evaluation) and BODex's
    // wrench QP (six small QPs per evaluation).
    for v in [Variant::Convex, Variant::Spring, Variant::WrenchQp] {
        let energy = BimanualEnergy::new(
            Bimanual::new(&left, &right),
            planning.field,
            &planning.surface,
            Point3::origin(),
            v.config(),
        )
        .with_pieces(&planning.pieces);
        let mut scratch = energy.scratch();
        let n = if v == Variant::Convex { 300 } else { 3000 };
        let s = time(3, || {
            for i in 0..n {
                black_box(energy.evaluate(
                    &states[i % states.len()],
                    &mut scratch,
                    Some(&mut grad),
                ));
            }
        });
        rates.push(Rate {
            label: format!(
                "energy: evaluation + gradient (variant {v}, {})",
                object.name
            ),
            count: n as f64,
            seconds: s,
            unit: "grasps",
        });
    }
    Ok((rates, profile))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_reads_as_units_per_second_and_time_each() {
        let r = Rate {
            label: "sdf: query".into(),
            count: 1000.0,
            seconds: 0.002,
            unit: "queries",
        };
        let line = r.line();
        assert!(
            line.contains("500000 queries/s") && line.ends_with("(2.0 µs each)"),
            "{line}"
        );
        let fast = Rate {
            label: "x".into(),
            count: 1e6,
            seconds: 0.1,
            unit: "poses",
        };
        assert!(fast.line().ends_with("(100.0 ns each)"), "{}", fast.line());
    }
}
