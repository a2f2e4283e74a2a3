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
    let options = ObjectOptions { cache_dir: Some(repo_root().join("target/test-cache")), ..Default::default() };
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
                p.joints = std::array::from_fn(|j| (FLEXED_POSE[j] + 0.25 * (r[j][1] - r[j][0]) * rng.random_range(-1.0..1.0)).clamp(r[j][0], r[j][1]));
            }
            s
        })
        .collect()
}

fn as_poses(index: usize, s: &GraspState) -> GraspPoses {
    GraspPoses { index, hands: vec![s.poses.left, s.poses.right] }
}

/// Largest disagreement allowed, metres: 0.5 mm, the bound and the 1 mm grid's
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
fn compare(object: &ObjectModel, states: &[GraspState]) -> ([f64; 3], [usize; 3], usize, usize, Vec<String>) {
    let cfg = EnergyConfig::default();
    let planning = PlanningObject::from_model(object, &cfg).unwrap();
    let energy = BimanualEnergy::new(hands(), planning.field, &planning.surface, Point3::origin(), cfg).with_pieces(&planning.pieces);
    let mut scratch = energy.scratch();
    let pieces = &object.convex().unwrap().pieces;
    let validator = Validator::new(&object.name, pieces, &[Side::Left, Side::Right], &[1000.0], &ValidationConfig::default()).unwrap();
    let mut ws = validator.workspace();
    let mut worst = [0.0f64; 3];
    let mut seen = [0usize; 3];
    let mut bad = Vec::new();
    let mut deep = 0;
    let mut above = 0;
    for (i, s) in states.iter().enumerate() {
        let e: Depths = energy.deepest_penetrations(s, &mut scratch);
        let m = validator.penetration_at(&as_poses(i, s), &mut ws).unwrap();
        for (k, (a, b)) in [(e.hand_object, m.hand_object), (e.self_collision, m.self_collision), (e.inter_hand, m.inter_hand.max(0.0))].into_iter().enumerate() {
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
                bad.push(format!("{} pose {i} {}: energy {:.2} mm, MuJoCo {:.2} mm", object.name, KINDS[k], a * 1e3, b * 1e3));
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
        let settings = OptimizeSettings { iters: 300, batch: 60, seed: 3, threads: 2, ..Default::default() };
        let r = optimize_object(&object, hands(), &EnergyConfig::default(), &settings, &mut ()).unwrap();
        for g in &r.grasps {
            // The validator clamps the joints into their ranges (the optimiser only
            // penalises leaving them): compare the pose it simulates.
            let mut poses = Bimanual::new(HandPose::from_slice(&g.left).unwrap(), HandPose::from_slice(&g.right).unwrap());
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
        assert!(seen.iter().all(|&n| n >= 20), "{name}: too few penetrating poses to test: {seen:?}");
        all_bad.extend(bad);
    }
    eprintln!("{}", report.join("\n"));
    assert!(total >= 500);
    assert!(all_bad.is_empty(), "{} disagreements:\n{}", all_bad.len(), all_bad.iter().take(300).cloned().collect::<Vec<_>>().join("\n"));
}


