//! Tests of each grasp's own pregrasp and squeeze (`dualgrasp::optimize::closing`): the
//! pregrasp's opening, the clearance cut-back, and the balanced squeeze's forces and targets,
//! on grasps the optimiser makes of an embedded object.

use crate::common::{can, hands};
use dualgrasp::energy::*;
use dualgrasp::hand::*;
use dualgrasp::object::{ObjectField, SdfGrid};
use dualgrasp::optimize::closing::{
    balanced_squeeze, design_hand, squeeze_forces, PressingContact, CLOSING_DEPTH,
    PREGRASP_CLEARANCE, SQUEEZE,
};
use dualgrasp::optimize::*;
use dualgrasp::run::record::OptimizeResult;
use nalgebra::{Point3, Vector3};

/// Six grasps of the can, each with its closing of `squeeze`.
fn can_grasps(squeeze: SqueezeDesign) -> OptimizeResult {
    let settings = OptimizeSettings {
        iters: 1500,
        batch: 6,
        seed: 3,
        threads: 2,
        record_every: 25,
        squeeze,
        ..Default::default()
    };
    optimize_object(
        can(),
        hands(),
        &EnergyConfig::default(),
        &settings,
        &mut |_: &Progress| {},
    )
    .unwrap()
}

fn field() -> &'static SdfGrid {
    can().collision_sdf().unwrap()
}

/// The fraction of the full opening `pre` is (one of the design's fractions), and how many
/// of the hand's finger contacts sit 1 cm out (±1 mm) at the full opening, of how many.
fn opening_of(
    side: Side,
    pose: &HandPose,
    contacts: &[usize; CONTACTS_PER_HAND],
    pre: &[f64; NUM_JOINTS],
) -> (f64, usize, usize) {
    let hand = hands()[side];
    let q = pose.joints;
    let (full, _) = design_hand(hand, pose, contacts, field(), CLOSING_DEPTH);
    let fraction = [1.0, 0.5, 0.25, 0.125, 0.0]
        .into_iter()
        .find(|f| (0..NUM_JOINTS).all(|k| pre[k] == q[k] + f * (full[k] - q[k])))
        .expect("the pregrasp is a fraction of the designed opening");
    let ranges = hand.joint_ranges();
    for k in 0..NUM_JOINTS {
        assert!(full[k] >= ranges[k][0] && full[k] <= ranges[k][1]);
    }
    let (mut open_frames, mut grasp_frames) = (LinkFrames::new(hand), LinkFrames::new(hand));
    let mut open = *pose;
    open.joints = full;
    hand.forward(&open, &mut open_frames);
    hand.forward(pose, &mut grasp_frames);
    let (mut reached, mut moving) = (0, 0);
    for &c in contacts {
        let cp = &hand.contact_candidates()[c];
        if hand.chain(cp.link).is_empty() {
            continue;
        }
        moving += 1;
        let at_grasp = grasp_frames.point(cp.link, &cp.position);
        let n = field().distance_gradient(&at_grasp).1.normalize();
        let out = (open_frames.point(cp.link, &cp.position) - at_grasp).dot(&n);
        reached += usize::from((out - CLOSING_DEPTH).abs() < 1e-3);
    }
    (fraction, reached, moving)
}

/// Each grasp's own pregrasp opens the fingers until every contact a finger moves sits 1 cm
/// out along the object's normal (the contacts reach it to 1 mm where the joint ranges allow),
/// cut back to a fraction of that opening where it would overlap the object, a finger or the
/// other hand by more than 5 mm; its squeeze is BODex's `2·q − q_pre` within the joint
/// ranges by default, and with `squeeze: balanced` the balanced squeeze against
/// BimanDexGraspBench's finger drives, everything else the same; the record carries both.
#[test]
fn every_grasp_carries_its_own_pregrasp_one_centimetre_out_and_its_squeeze() {
    let r = can_grasps(SqueezeDesign::Bodex);
    let balanced = can_grasps(SqueezeDesign::Balanced);
    let object = can();
    let pieces: Vec<ConvexPiece> = object
        .convex()
        .unwrap()
        .pieces
        .iter()
        .filter_map(|m| ConvexPiece::new(&m.vertices))
        .collect();
    let surface: Vec<_> = object.surface.iter().map(|s| s.position).collect();
    let energy = BimanualEnergy::new(
        hands(),
        field(),
        &surface,
        Point3::origin(),
        EnergyConfig::default(),
    )
    .with_pieces(&pieces);
    let mut scratch = energy.scratch();
    let (gains, limits) = dexgraspbench_drives();
    let (mut reached, mut moving, mut full_openings) = (0, 0, 0);
    for (g, b) in r.grasps.iter().zip(&balanced.grasps) {
        let closing = g.closing.expect("optimize_object designs the closing");
        let poses = g.poses().unwrap();
        assert_eq!((&g.left, &g.right), (&b.left, &b.right));
        let opening = Side::BOTH.map(|side| {
            opening_of(
                side,
                &poses[side],
                &g.contacts[side],
                &closing.pregrasp[side],
            )
        });
        assert_eq!(
            opening[0].0, opening[1].0,
            "both hands open by one fraction"
        );
        full_openings += usize::from(opening[0].0 == 1.0);
        reached += opening[0].1 + opening[1].1;
        moving += opening[0].2 + opening[1].2;
        for side in Side::BOTH {
            let (q, pre, ranges) = (
                poses[side].joints,
                closing.pregrasp[side],
                hands()[side].joint_ranges(),
            );
            for k in 0..NUM_JOINTS {
                let expect = if pre == q {
                    q[k]
                } else {
                    (2.0 * q[k] - pre[k]).clamp(ranges[k][0], ranges[k][1])
                };
                assert_eq!(closing.squeeze[side][k], expect);
            }
        }
        let b_closing = b.closing.expect("optimize_object designs the closing");
        assert_eq!(b_closing.pregrasp, closing.pregrasp);
        let squeeze = balanced_squeeze(
            hands(),
            &poses,
            &g.contacts,
            g.hands,
            field(),
            SQUEEZE,
            &gains,
            &limits,
        );
        assert_eq!(b_closing.squeeze, squeeze);
        // The pregrasp overlaps nothing deeper than the grasp does, or than the clearance.
        let grasp = GraspState::new(poses, g.contacts);
        let mut open = grasp;
        open.poses.left.joints = closing.pregrasp.left;
        open.poses.right.joints = closing.pregrasp.right;
        let (d0, d) = (
            energy.deepest_penetrations(&grasp, &mut scratch),
            energy.deepest_penetrations(&open, &mut scratch),
        );
        for (at_pre, at_grasp) in [
            (d.hand_object, d0.hand_object),
            (d.self_collision, d0.self_collision),
            (d.inter_hand, d0.inter_hand),
        ] {
            assert!(
                at_pre <= at_grasp.max(PREGRASP_CLEARANCE),
                "{d:?} at the pregrasp, {d0:?} at the grasp"
            );
        }
        // Depth 0 gives the grasp back.
        let (pre, sq) = design_hand(hands().left, &poses.left, &g.contacts.left, field(), 0.0);
        assert_eq!((pre, sq), (poses.left.joints, poses.left.joints));
    }
    eprintln!("closing: {reached} of {moving} finger contacts 1 cm out (±1 mm) at the designed opening; {full_openings} of {} grasps open fully", r.grasps.len());
    assert!(
        moving > 0 && reached * 10 >= moving * 8,
        "{reached} of {moving}"
    );
}

/// The net force and moment (about the contacts' mean, over 0.1 m) of `forces` (point, force).
fn net_wrench(forces: &[(Vector3<f64>, Vector3<f64>)]) -> f64 {
    let net: Vector3<f64> = forces.iter().map(|(_, f)| f).sum();
    let centre: Vector3<f64> =
        forces.iter().map(|(p, _)| p).sum::<Vector3<f64>>() / forces.len() as f64;
    let moment: Vector3<f64> = forces
        .iter()
        .map(|(p, f)| (p - centre).cross(f) / 0.1)
        .sum();
    (net.norm_squared() + moment.norm_squared()).sqrt()
}

/// Σ f_i · ∂p_i/∂q_k for every finger joint k of `side`: the torques the contact forces `cs`
/// ask of the joints, by virtual work, with the contact points' motion from central finite
/// differences of the forward kinematics (not the Jacobian the design uses).
fn torques_by_virtual_work(
    side: Side,
    pose: &HandPose,
    contacts: &[usize; CONTACTS_PER_HAND],
    cs: &[PressingContact],
) -> [f64; NUM_JOINTS] {
    let hand = hands()[side];
    let point_of = |joints: [f64; NUM_JOINTS], link: usize, local: &Vector3<f64>| {
        let mut frames = LinkFrames::new(hand);
        let mut at = *pose;
        at.joints = joints;
        hand.forward(&at, &mut frames);
        frames.point(link, local)
    };
    let q = pose.joints;
    let h = 1e-6;
    std::array::from_fn(|k| {
        let (mut up, mut down) = (q, q);
        up[k] += h;
        down[k] -= h;
        contacts
            .iter()
            .filter_map(|&c| {
                let cp = &hand.contact_candidates()[c];
                let at = point_of(q, cp.link, &cp.position);
                let pressing = cs.iter().find(|x| {
                    x.side == side && x.jacobian.is_some() && (x.point - at).norm() < 1e-12
                })?;
                let dp = (point_of(up, cp.link, &cp.position)
                    - point_of(down, cp.link, &cp.position))
                    / (2.0 * h);
                Some(pressing.force.dot(&dp))
            })
            .sum()
    })
}

/// The balanced squeeze's contact forces (`squeeze_forces`) stay in their friction cones with every
/// finger pressing in with at least half the design force, and balance on the object far
/// better than the nominal forces they start from; the squeeze targets are what the finger
/// drives need to press with them: K·(q_sq − q) equals Σ f_i · ∂p_i/∂q (by virtual work),
/// up to one common scale ≤ 1, at every joint the ranges leave free.
#[test]
fn the_balanced_squeeze_presses_with_forces_that_balance_on_the_object() {
    let r = can_grasps(SqueezeDesign::Balanced);
    let (gains, limits) = dexgraspbench_drives();
    let (mut balanced, mut nominal) = (Vec::new(), Vec::new());
    for g in &r.grasps {
        let poses = g.poses().unwrap();
        let cs = squeeze_forces(hands(), &poses, &g.contacts, g.hands, field(), SQUEEZE);
        assert!(cs.iter().any(|c| c.jacobian.is_some()));
        for c in &cs {
            let inward = -c.normal;
            let fn_ = c.force.dot(&inward);
            let ft = (c.force - inward * fn_).norm();
            assert!(ft <= SQUEEZE.mu * fn_ + 1e-9, "outside its cone: {c:?}");
            if c.jacobian.is_some() {
                assert!(fn_ >= 0.5 * SQUEEZE.force - 1e-9, "{c:?}");
            }
        }
        balanced.push(net_wrench(
            &cs.iter().map(|c| (c.point, c.force)).collect::<Vec<_>>(),
        ));
        nominal.push(net_wrench(
            &cs.iter()
                .filter(|c| c.jacobian.is_some())
                .map(|c| (c.point, -c.normal * SQUEEZE.force))
                .collect::<Vec<_>>(),
        ));
        let squeeze = balanced_squeeze(
            hands(),
            &poses,
            &g.contacts,
            g.hands,
            field(),
            SQUEEZE,
            &gains,
            &limits,
        );
        for side in Side::BOTH {
            let tau = torques_by_virtual_work(side, &poses[side], &g.contacts[side], &cs);
            let (q, ranges) = (poses[side].joints, hands()[side].joint_ranges());
            let free: Vec<(f64, f64)> = (0..NUM_JOINTS)
                .filter(|&k| squeeze[side][k] > ranges[k][0] && squeeze[side][k] < ranges[k][1])
                .map(|k| (gains[k] * (squeeze[side][k] - q[k]), tau[k]))
                .collect();
            let Some(&(from_targets, from_forces)) =
                free.iter().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            else {
                continue;
            };
            if from_forces.abs() < 1e-6 {
                continue;
            }
            let scale = from_targets / from_forces;
            assert!(scale > 0.0 && scale <= 1.0 + 1e-9, "scale {scale}");
            for (t, f) in free {
                assert!(
                    (t - scale * f).abs() < 1e-4 * from_forces.abs().max(1.0),
                    "{t} against {} ({side:?})",
                    scale * f
                );
            }
        }
    }
    balanced.sort_by(f64::total_cmp);
    nominal.sort_by(f64::total_cmp);
    let median = |v: &[f64]| v[v.len() / 2];
    eprintln!(
        "net wrench on the object: median {:.3} balanced, {:.3} nominal",
        median(&balanced),
        median(&nominal)
    );
    assert!(median(&balanced) < 0.2 * median(&nominal));
}

/// `--squeeze balanced` reaches the design through the CLI and is recorded: `pipeline
/// optimize` writes it into the grasps' settings, the pregrasps are BODex's as by default,
/// and the squeezes differ; by default the settings name no squeeze (files read as before).
#[test]
fn the_squeeze_flag_designs_and_records_the_balanced_squeeze() {
    use crate::common::{pipeline, temp_dir, text};
    let dir = temp_dir("closing_squeeze_flag");
    let grasps = |design: &str| -> serde_json::Value {
        let out = dir.join(design);
        let mut args = vec![
            "optimize",
            "--objects",
            "can",
            "--batch",
            "2",
            "--iters",
            "200",
        ];
        args.extend(["--squeeze", design, "--out", out.to_str().unwrap()]);
        let o = pipeline(&args);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        serde_json::from_str(&std::fs::read_to_string(out.join("can/grasps.json")).unwrap())
            .unwrap()
    };
    let (bodex, balanced) = (grasps("bodex"), grasps("balanced"));
    assert!(bodex["settings"].get("squeeze").is_none());
    assert_eq!(balanced["settings"]["squeeze"], "balanced");
    let closings = |g: &serde_json::Value| -> Vec<serde_json::Value> {
        g["grasps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["closing"].clone())
            .collect()
    };
    let (a, b) = (closings(&bodex), closings(&balanced));
    assert_eq!(a.len(), 2);
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(a["pregrasp"], b["pregrasp"]);
        assert_ne!(a["squeeze"], b["squeeze"]);
    }
}
