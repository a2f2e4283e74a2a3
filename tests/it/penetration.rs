//! The energy's penetration terms against the simulator: the deepest hand–object, self and
//! inter-hand penetrations the energy measures on the collision primitives (against the
//! grid of the object's convex pieces) must be what MuJoCo's collision detection reports
//! for the same poses, scene and pieces; and the new terms' gradients match finite
//! differences.
use dualgrasp::energy::{Bimanual, BimanualEnergy, Depths, EnergyConfig, GraspState};
use dualgrasp::hand::{HandPose, Side, FLEXED_POSE};
use dualgrasp::object::{ObjectInput, ObjectModel, ObjectOptions, Scaling};
use dualgrasp::optimize::{optimize_object, Initializer, OptimizeSettings, PlanningObject};
use dualgrasp::validate::{GraspPoses, ValidationConfig, Validator};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{hands, repo_root};

/// An embedded object at the default 1 mm grid, its pieces cached under target/.
fn object(name: &str) -> ObjectModel {
    let options = ObjectOptions {
        cache_dir: Some(repo_root().join("target/test-cache")),
        ..Default::default()
    };
    ObjectModel::load(ObjectInput::parse(name), name, Scaling::Metric, &options).unwrap()
}

/// Poses near the object: each wrist drawn as the optimiser's initialiser draws it, then
/// pulled toward the object centre until the palm is `reach` from it, the joints spread
/// over a quarter of their range around the flexed pose. Such hands reach into the object
/// by a few millimetres to a few centimetres, and sometimes into each other.
fn near_poses(object: &ObjectModel, n: usize, seed: u64) -> Vec<GraspState> {
    let init = Initializer::new(&object.mesh, &object.name, hands()).unwrap();
    let extent = object.bounds.extent().norm() * 0.5;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let mut s = init.sample(&mut rng);
            for side in Side::BOTH {
                let p = &mut s.poses[side];
                let reach = extent * rng.random_range(0.35..0.9) + 0.03;
                let t = p.translation;
                p.translation = t * (reach / t.norm());
                let r = hands()[side].joint_ranges();
                p.joints = std::array::from_fn(|j| {
                    (FLEXED_POSE[j] + 0.25 * (r[j][1] - r[j][0]) * rng.random_range(-1.0..1.0))
                        .clamp(r[j][0], r[j][1])
                });
            }
            s
        })
        .collect()
}

fn as_poses(index: usize, s: &GraspState) -> GraspPoses {
    GraspPoses {
        index,
        hands: vec![s.poses.left, s.poses.right],
        closing: None,
    }
}

/// Largest disagreement allowed, metres: 0.5 mm, the 1 mm grid's
/// stated interpolation error near the surface.
const TOLERANCE: f64 = 5e-4;

/// Up to this depth the two must agree within [`TOLERANCE`], metres. Deeper, the measures
/// part: MuJoCo reports a capsule's minimal translation distance out of a piece (more than
/// its deepest point's depth once it is well inside), and its geom distance between the
/// hands saturates near its 1 cm search distance; there both must only see a deep
/// penetration (more than half of this), which is all the 1 cm gate and the energy's job
/// (pushing it to zero) need.
const SHALLOW: f64 = 8e-3;

const KINDS: [&str; 3] = ["hand–object", "self", "inter-hand"];

/// Compares energy and MuJoCo on `states`; returns the worst shallow differences, how many
/// poses had each kind of penetration, how many comparisons were deep, and the
/// disagreements.
fn compare(
    object: &ObjectModel,
    states: &[GraspState],
) -> ([f64; 3], [usize; 3], usize, usize, Vec<String>) {
    let cfg = EnergyConfig::default();
    let planning = PlanningObject::from_model(object, &cfg).unwrap();
    let energy = BimanualEnergy::new(
        hands(),
        planning.field,
        &planning.surface,
        Point3::origin(),
        cfg,
    )
    .with_pieces(&planning.pieces);
    let mut scratch = energy.scratch();
    let pieces = &object.convex().unwrap().pieces;
    let validator = Validator::new(
        &object.name,
        pieces,
        &[Side::Left, Side::Right],
        &[1000.0],
        &ValidationConfig::default(),
    )
    .unwrap();
    let mut ws = validator.workspace();
    let mut worst = [0.0f64; 3];
    let mut seen = [0usize; 3];
    let mut bad = Vec::new();
    let mut deep = 0;
    let mut above = 0;
    for (i, s) in states.iter().enumerate() {
        let e: Depths = energy.deepest_penetrations(s, &mut scratch);
        let m = validator.penetration_at(&as_poses(i, s), &mut ws).unwrap();
        for (k, (a, b)) in [
            (e.hand_object, m.hand_object),
            (e.self_collision, m.self_collision),
            (e.inter_hand, m.inter_hand.max(0.0)),
        ]
        .into_iter()
        .enumerate()
        {
            if a > 0.0 || b > 0.0 {
                seen[k] += 1;
            }
            let d = (a - b).abs();
            let ok = if a.max(b) <= SHALLOW {
                if k == 0 && a > b + TOLERANCE {
                    // MuJoCo's capsule–mesh contacts are taken near the segment's ends, so
                    // a capsule lying across a piece's edge is reported shallower than it
                    // is (seen: 0.53 mm for a true 2.1 mm, which parry3d's GJK/EPA and the
                    // grid agree on). The energy seeing more is allowed, but counted.
                    above += 1;
                    true
                } else {
                    worst[k] = worst[k].max(d);
                    d <= TOLERANCE
                }
            } else {
                deep += 1;
                a.min(b) > 0.5 * SHALLOW
            };
            if !ok {
                bad.push(format!(
                    "{} pose {i} {}: energy {:.2} mm, MuJoCo {:.2} mm",
                    object.name,
                    KINDS[k],
                    a * 1e3,
                    b * 1e3
                ));
            }
        }
    }
    (worst, seen, deep, above, bad)
}

/// ≥ 500 poses over two objects (the mug's pieces fill its inside; the box has flat faces
/// for the palm boxes), random ones near the object and optimised ones: every deepest
/// penetration up to 8 mm agrees with MuJoCo's within 0.5 mm (but on at most 1 % of the
/// poses, where MuJoCo's capsule contact is shallower than the capsule's true overlap and
/// the energy sees more), and deeper ones are deep for both.
#[test]
fn energy_penetration_matches_mujoco() {
    let mut total = 0;
    let mut report = Vec::new();
    let mut all_bad = Vec::new();
    for name in ["mug", "box"] {
        let object = object(name);
        let mut states = near_poses(&object, 200, 11);
        let settings = OptimizeSettings {
            iters: 300,
            batch: 60,
            seed: 3,
            threads: 2,
            ..Default::default()
        };
        let r = optimize_object(
            &object,
            hands(),
            &EnergyConfig::default(),
            &settings,
            &mut (),
        )
        .unwrap();
        for g in &r.grasps {
            // The validator clamps the joints into their ranges (the optimiser only
            // penalises leaving them): compare the pose it simulates.
            let mut poses = Bimanual::new(
                HandPose::from_slice(&g.left).unwrap(),
                HandPose::from_slice(&g.right).unwrap(),
            );
            for side in Side::BOTH {
                let r = hands()[side].joint_ranges();
                let q = &mut poses[side].joints;
                *q = std::array::from_fn(|j| q[j].clamp(r[j][0], r[j][1]));
            }
            states.push(GraspState::new(poses, g.contacts));
        }
        total += states.len();
        let (worst, seen, deep, above, bad) = compare(&object, &states);
        assert!(above * 100 <= states.len(), "{name}: the energy saw a hand–object penetration MuJoCo reported shallower on {above} poses (more than 1 %)");
        report.push(format!(
            "{name}: {} poses, penetrating (hand–object, self, inter-hand) {seen:?}, worst difference up to {} mm deep {:.3} / {:.3} / {:.3} mm, {deep} deeper comparisons, {above} where MuJoCo reported a capsule shallower",
            states.len(),
            SHALLOW * 1e3,
            worst[0] * 1e3,
            worst[1] * 1e3,
            worst[2] * 1e3
        ));
        assert!(
            seen.iter().all(|&n| n >= 20),
            "{name}: too few penetrating poses to test: {seen:?}"
        );
        all_bad.extend(bad);
    }
    eprintln!("{}", report.join("\n"));
    assert!(total >= 500);
    assert!(
        all_bad.is_empty(),
        "{} disagreements:\n{}",
        all_bad.len(),
        all_bad
            .iter()
            .take(300)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// The capsule search of [`field_depth`] against closed forms: the field is the distance
/// to the union of two balls (min of the two, so a segment can have two local minima),
/// whose depth along a segment is r − min over the balls of (distance from the ball's
/// centre to the segment − its radius). On 2000 random capsules crossing or passing the
/// balls, a penetrating capsule's depth is exact to 1e-7 m and its point lies on the
/// segment where that depth is attained; a capsule the search calls clear is clear.
#[test]
fn capsule_depth_matches_closed_form() {
    use dualgrasp::hand::{field_depth, GeomShape, PlacedGeom};
    use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
    let balls = [
        (Vector3::new(0.0, 0.0, 0.0), 0.03),
        (Vector3::new(0.05, 0.0, 0.0), 0.02),
    ];
    let field = |p: &Vector3<f64>| {
        balls
            .iter()
            .map(|(c, r)| {
                let v = p - c;
                (v.norm() - r, v.normalize())
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap()
    };
    let segment_distance = |a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>| {
        let t = ((c - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
        (a + (b - a) * t - c).norm()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut penetrating, mut clear) = (0, 0);
    for i in 0..2000 {
        let (radius, half_length) = (
            rng.random_range(0.005..0.012),
            rng.random_range(0.004..0.03),
        );
        let shape = GeomShape::Capsule {
            radius,
            half_length,
        };
        let centre = Vector3::new(
            rng.random_range(-0.05..0.1),
            rng.random_range(-0.06..0.06),
            rng.random_range(-0.06..0.06),
        );
        let axis = Unit::new_normalize(Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let rot: Matrix3<f64> = *Rotation3::rotation_between(&Vector3::z(), &axis)
            .unwrap_or(Rotation3::identity())
            .matrix();
        let g = PlacedGeom {
            shape: &shape,
            centre,
            rot,
        };
        let (a, b) = (
            centre - axis.into_inner() * half_length,
            centre + axis.into_inner() * half_length,
        );
        let exact = balls
            .iter()
            .map(|(c, r)| radius - (segment_distance(&a, &b, c) - r))
            .fold(f64::NEG_INFINITY, f64::max);
        match field_depth(&g, field(&centre), &field, 0.0, 1e-9) {
            Some(hit) => {
                penetrating += 1;
                assert!(
                    (hit.depth - exact).abs() < 1e-7,
                    "capsule {i}: depth {} against exact {exact}",
                    hit.depth
                );
                let d_point = radius - field(&hit.point).0;
                assert!(
                    (d_point - hit.depth).abs() < 1e-12,
                    "capsule {i}: the point is not where the depth is"
                );
                assert!(
                    segment_distance(&a, &b, &hit.point) < 1e-9,
                    "capsule {i}: the point is off the segment"
                );
            }
            None => {
                clear += 1;
                assert!(
                    exact <= 1e-9,
                    "capsule {i}: called clear but {exact} m deep"
                );
            }
        }
    }
    assert!(
        penetrating > 300 && clear > 300,
        "{penetrating} penetrating, {clear} clear: too few of one kind to test"
    );
}
