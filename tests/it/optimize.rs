//! Tests of the optimiser: initialisation geometry, the accept/reject rule, energy
//! descent on an embedded object, determinism over thread counts and seeds, and a
//! throughput print (`--ignored --nocapture`).

use crate::common::{can, hands};
use dualgrasp::energy::*;
use dualgrasp::hand::*;
use dualgrasp::object::{ObjectInput, ObjectModel, ObjectOptions, Scaling, SdfParams};
use dualgrasp::optimize::*;
use dualgrasp::run::record::{GraspRecord, OptimizeResult};
use nalgebra::Point3;

fn settings(batch: usize, iters: u32, seed: u64, threads: usize) -> OptimizeSettings {
    OptimizeSettings {
        iters,
        batch,
        seed,
        threads,
        record_every: 25,
        ..Default::default()
    }
}

fn bits(r: &OptimizeResult) -> Vec<u64> {
    let mut v = Vec::new();
    for g in &r.grasps {
        v.extend(g.left.iter().chain(&g.right).map(|x| x.to_bits()));
        v.extend(
            g.contacts
                .left
                .iter()
                .chain(&g.contacts.right)
                .map(|&c| c as u64),
        );
        v.push(g.energy.total.to_bits());
        v.push(g.energy.dis.to_bits());
        v.push(g.energy.pen.to_bits());
    }
    for h in &r.history {
        v.push(h.mean.total.to_bits());
    }
    v
}

#[test]
fn initial_hands_on_opposite_sides_and_outside() {
    let can = can();
    let init = Initializer::new(&can.mesh, &can.name, hands()).unwrap();
    let surface: Vec<_> = can.surface.iter().map(|s| s.position).collect();
    let energy = BimanualEnergy::new(
        hands(),
        &can.sdf,
        &surface,
        Point3::origin(),
        EnergyConfig::default(),
    );
    let mut scratch = energy.scratch();
    let mut frames = hands().map(LinkFrames::new);
    let mut hull_count = 0;
    for i in 0..64 {
        let mut rng = grasp_rng(3, "can", i, dualgrasp::energy::Active::Both);
        let s = init.sample(&mut rng);
        let (l, r) = (s.poses.left.translation, s.poses.right.translation);
        assert!(
            l.x < 0.0 && r.x > 0.0,
            "grasp {i}: left palm x {} right palm x {}",
            l.x,
            r.x
        );
        for side in Side::BOTH {
            let pose = &s.poses[side];
            // Palm −y points roughly at the object (within the 30° cone of the inward
            // direction, which itself points at the hull).
            let to_object = (-pose.translation).normalize();
            let palm_normal = -pose.rotation().column(1).into_owned();
            assert!(
                palm_normal.dot(&to_object) > 0.3,
                "grasp {i} {side:?}: palm faces away"
            );
            let d = can.sdf.distance(&Point3::from(pose.translation));
            assert!(
                (0.18..0.45).contains(&d),
                "grasp {i} {side:?}: wrist {d} m from the object"
            );
            // Joints within range, contacts distinct.
            for (q, rg) in pose.joints.iter().zip(hands()[side].joint_ranges()) {
                assert!(*q >= rg[0] && *q <= rg[1]);
            }
            let c = s.contacts[side];
            for a in 0..4 {
                for b in 0..a {
                    assert_ne!(c[a], c[b]);
                }
            }
            // Every contact candidate is outside the object.
            hands()[side].forward(pose, &mut frames[side]);
            for p in hands()[side].contact_candidates() {
                let w = frames[side].point(p.link, &p.position);
                assert!(
                    can.sdf.distance(&Point3::from(w)) > 0.02,
                    "grasp {i} {side:?}: a finger starts near or inside the object"
                );
            }
        }
        let b = energy.evaluate(&s, &mut scratch, None);
        assert_eq!((b.pen, b.bimpen), (0.0, 0.0), "grasp {i}: {b:?}");
        hull_count += 1;
    }
    assert_eq!(hull_count, 64);
}

fn candidate(total: f64, x0: f64) -> Candidate {
    let mut poses = Bimanual::new(HandPose::default(), HandPose::default());
    poses.left.translation.x = x0;
    let mut grad = [0.0; STATE_DIM];
    grad[5] = x0 * 2.0;
    Candidate {
        state: GraspState::new(poses, Bimanual::new([0, 1, 2, 3], [4, 5, 6, 7])),
        energy: EnergyBreakdown {
            total,
            dis: total / 2.0,
            ..Default::default()
        },
        grad,
    }
}

#[test]
fn rejected_proposal_restores_the_state_exactly() {
    let before = candidate(1.0, 0.1);
    let mut proposal = candidate(2.0, 0.3);
    proposal.state.contacts.right = [9, 10, 11, 12];
    // exp((1 − 2)/0.5) = 0.135: u = 0.5 rejects.
    let mut current = before;
    assert!(!accept_or_reject(&mut current, &proposal, 0.5, 0.5));
    assert_eq!(current, before);
    assert_eq!(
        current.state.to_array().map(f64::to_bits),
        before.state.to_array().map(f64::to_bits)
    );
    // u = 0.1 < 0.135 accepts the worse proposal.
    assert!(accept_or_reject(&mut current, &proposal, 0.5, 0.1));
    assert_eq!(current, proposal);
    // A lower energy is always accepted; a NaN energy never.
    let mut current = before;
    assert!(accept_or_reject(
        &mut current,
        &candidate(0.5, 0.2),
        1e-3,
        0.999_999
    ));
    let mut current = before;
    assert!(!accept_or_reject(
        &mut current,
        &candidate(f64::NAN, 0.2),
        10.0,
        0.0
    ));
    assert_eq!(current, before);
}

#[test]
fn schedule_and_redraw_constants() {
    let s = Schedule::default();
    assert_eq!(s.temperature(0), 18.0);
    assert_eq!(s.temperature(29), 18.0);
    assert!((s.temperature(30) - 18.0 * 0.95).abs() < 1e-12);
    assert!((s.step(100) - 0.005 * 0.95f64.powi(2)).abs() < 1e-15);
    assert_eq!(ContactRedraw::default().probability(1.0, 18.0), 0.5);
    assert!((ContactRedraw::Release.probability(18.0, 18.0) - 0.5).abs() < 1e-12);
    let json = serde_json::to_string(&OptimizeSettings {
        contact_redraw: ContactRedraw::Release,
        ..Default::default()
    })
    .unwrap();
    let back: OptimizeSettings = serde_json::from_str(&json).unwrap();
    assert_eq!(back.contact_redraw, ContactRedraw::Release);
    assert_eq!(
        serde_json::from_str::<OptimizeSettings>(r#"{"iters": 10}"#)
            .unwrap()
            .iters,
        10
    );
    assert!(serde_json::from_str::<OptimizeSettings>(r#"{"iterations": 10}"#).is_err());
}

/// The schedule is written for a run length (5000 iterations): a longer run spreads the same
/// cooling over its iterations, a run of that length is BimanGrasp's schedule exactly, and a
/// length of 0 keeps the periods per iteration. Files without the field read as 5000.
#[test]
fn the_schedule_stretches_over_the_run() {
    let s = Schedule::default();
    assert_eq!(s.length, 5000);
    assert_eq!(s.over(5000), s);
    let long = s.over(20000);
    assert_eq!(
        (long.annealing_period, long.step_size_period, long.length),
        (120, 200, 20000)
    );
    // The same temperature and step at the same fraction of the run.
    for k in [0u32, 29, 30, 1234, 4999] {
        assert_eq!(long.temperature(4 * k), s.temperature(k), "k {k}");
        assert_eq!(long.step(4 * k), s.step(k), "k {k}");
    }
    assert_eq!(long.temperature(19999), s.temperature(4999));
    let short = s.over(100);
    assert_eq!((short.annealing_period, short.step_size_period), (1, 1));
    let fixed = Schedule { length: 0, ..s };
    assert_eq!(fixed.over(20000), fixed);
    let mut json: serde_json::Value = serde_json::to_value(s).unwrap();
    json.as_object_mut().unwrap().remove("length");
    assert_eq!(serde_json::from_value::<Schedule>(json).unwrap(), s);
}

#[test]
fn energy_falls_on_the_can() {
    let mut calls = Vec::new();
    let mut observer = |p: &Progress| calls.push((p.iteration, p.mean_total));
    let r = optimize_object(
        can(),
        hands(),
        &EnergyConfig::default(),
        &settings(8, 400, 1, 2),
        &mut observer,
    )
    .unwrap();
    let initial = r.grasps.iter().map(|g| g.initial_energy.total).sum::<f64>() / 8.0;
    let last = r.grasps.iter().map(|g| g.energy.total).sum::<f64>() / 8.0;
    eprintln!(
        "optimize: mean total {initial:.3} -> {last:.3} in 400 iterations; final {:?}",
        r.history.last().unwrap().mean
    );
    assert!(last < 0.5 * initial, "mean total {initial} -> {last}");
    assert!(r
        .grasps
        .iter()
        .all(|g| g.energy.total <= g.initial_energy.total * 1.5));
    assert_eq!(calls.len(), 1 + 400 / 25);
    assert_eq!(calls.first().unwrap().0, 0);
    assert_eq!(calls.last().unwrap().0, 400);
    assert_eq!(r.history.len(), calls.len());
    assert!(r.history_csv().lines().count() == r.history.len() + 1);
    let json = serde_json::to_string(&r.grasps[0]).unwrap();
    let back: GraspRecord = serde_json::from_str(&json).unwrap();
    // serde_json without `float_roundtrip` may be off by an ulp.
    assert_eq!(back.contacts, r.grasps[0].contacts);
    for (a, b) in back
        .left
        .iter()
        .chain(&back.right)
        .zip(r.grasps[0].left.iter().chain(&r.grasps[0].right))
    {
        assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0));
    }
}

/// With the release's E_vew form the hands reach the object: E_dis falls by more than
/// half. (With the seed's slide form (det GGᵀ)^(−1/2) and w_vew 1, E_vew dominates far from
/// the object and almost every proposal is rejected; see the module notes of
/// `dualgrasp::optimize`.)
#[test]
fn hands_approach_the_can_with_the_release_vew() {
    let cfg = EnergyConfig {
        vew_form: VewForm::ProductPow,
        ..Default::default()
    };
    let r = optimize_object(can(), hands(), &cfg, &settings(8, 400, 2, 2), &mut ()).unwrap();
    let initial = r.grasps.iter().map(|g| g.initial_energy.dis).sum::<f64>() / 8.0;
    let last = r.grasps.iter().map(|g| g.energy.dis).sum::<f64>() / 8.0;
    eprintln!("optimize: mean E_dis {initial:.3} -> {last:.3} m in 400 iterations (release E_vew)");
    assert!(last < 0.5 * initial, "mean E_dis {initial} -> {last}");
    for g in &r.grasps {
        for c in [g.contacts.left, g.contacts.right] {
            for a in 0..4 {
                for b in 0..a {
                    assert_ne!(c[a], c[b], "contacts stay distinct");
                }
            }
        }
    }
}

#[test]
fn deterministic_over_threads_and_seeds() {
    let cfg = EnergyConfig::default();
    let one = optimize_object(can(), hands(), &cfg, &settings(4, 60, 7, 1), &mut ()).unwrap();
    let two = optimize_object(can(), hands(), &cfg, &settings(4, 60, 7, 2), &mut ()).unwrap();
    assert_eq!(bits(&one), bits(&two), "1 vs 2 threads");
    let again = optimize_object(can(), hands(), &cfg, &settings(4, 60, 7, 2), &mut ()).unwrap();
    assert_eq!(bits(&one), bits(&again), "same seed");
    let other = optimize_object(can(), hands(), &cfg, &settings(4, 60, 8, 2), &mut ()).unwrap();
    assert_ne!(bits(&one)[..62], bits(&other)[..62], "different seed");
    // Grasp i does not depend on the batch it runs in.
    let small = optimize_object(can(), hands(), &cfg, &settings(2, 60, 7, 2), &mut ()).unwrap();
    assert_eq!(small.grasps[..], one.grasps[..2]);
}

/// Throughput and energy-threshold fractions at the default settings (batch 64,
/// 5000 iterations, 2 threads). Slow: run with `--ignored --nocapture`.
#[test]
#[ignore]
fn throughput_on_the_can() {
    let iters: u32 = std::env::var("DUALGRASP_OPT_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5000);
    let mut s = OptimizeSettings {
        iters,
        batch: 64,
        seed: 0,
        threads: 2,
        record_every: 500,
        ..Default::default()
    };
    let mut obs = |p: &Progress| {
        eprintln!(
            "  it {:5} T {:.3} mean {:.3} best {:.3} acc {:.2}",
            p.iteration, p.temperature, p.mean_total, p.best_total, p.acceptance
        )
    };
    // DUALGRASP_OPT_VEW=release|off: the release's (Πσ)^(−1/10) E_vew, or w_vew 0.
    let mut cfg = EnergyConfig::default();
    match std::env::var("DUALGRASP_OPT_VEW").as_deref() {
        Ok("release") => cfg.vew_form = VewForm::ProductPow,
        Ok("off") => cfg.weights.w_vew = 0.0,
        _ => {}
    }
    if std::env::var("DUALGRASP_OPT_REDRAW").as_deref() == Ok("release") {
        s.contact_redraw = ContactRedraw::Release;
    }
    // DUALGRASP_OPT_OBJECT: another embedded object (default can).
    let name = std::env::var("DUALGRASP_OPT_OBJECT").unwrap_or_else(|_| "can".into());
    let other;
    let object = if name == "can" {
        can()
    } else {
        let options = ObjectOptions {
            sdf: SdfParams {
                voxel: 0.002,
                ..Default::default()
            },
            ..Default::default()
        };
        other = ObjectModel::load(
            ObjectInput::parse(&format!("embedded:{name}")),
            &name,
            Scaling::Metric,
            &options,
        )
        .unwrap();
        &other
    };
    let r = optimize_object(object, hands(), &cfg, &s, &mut obs).unwrap();
    eprintln!("optimize: {:.2} grasps/s (batch 64, {iters} iterations, 2 threads, {name}; {:.1} s annealing, {:.2} s setup)", r.timings.grasps_per_second, r.timings.anneal_seconds, r.timings.setup_seconds);
    let n = r.grasps.len() as f64;
    let frac = |f: &dyn Fn(&EnergyBreakdown) -> bool| {
        r.grasps.iter().filter(|g| f(&g.energy)).count() as f64 / n
    };
    for dis in [0.005, 0.01, 0.02, 0.05] {
        for pen in [0.001, 0.01, 0.02] {
            eprintln!(
                "  E_dis < {dis} and E_pen < {pen}: {:.0}%",
                100.0 * frac(&|e| e.dis < dis && e.pen < pen)
            );
        }
    }
    eprintln!(
        "  E_dis < 0.01: {:.0}%, E_pen < 0.01: {:.0}%, E_bimpen < 0.01: {:.0}%",
        100.0 * frac(&|e| e.dis < 0.01),
        100.0 * frac(&|e| e.pen < 0.01),
        100.0 * frac(&|e| e.bimpen < 0.01)
    );
    eprintln!("  final mean {:?}", r.history.last().unwrap().mean);
}

fn single(side: Side) -> Variant {
    if side == Side::Left {
        Variant::Left
    } else {
        Variant::Right
    }
}

/// `left` / `right`: only that hand moves; the other stays at the parked pose bit for
/// bit, ≥ 1 m from the object; the energy of the optimised hand falls; records say which
/// hand is active and the result names the variant.
#[test]
fn single_hand_runs_move_only_their_hand() {
    for side in Side::BOTH {
        let v = single(side);
        let r = optimize_variant(
            can(),
            hands(),
            v,
            &v.config(),
            &settings(6, 300, 3, 2),
            &mut (),
        )
        .unwrap();
        assert_eq!(r.variant, Some(v));
        let other = side.other();
        let parked = parked_pose(hands()[other]);
        let initial = r.grasps.iter().map(|g| g.initial_energy.total).sum::<f64>() / 6.0;
        let last = r.grasps.iter().map(|g| g.energy.total).sum::<f64>() / 6.0;
        eprintln!(
            "optimize {v}: mean total {initial:.3} -> {last:.3}; final {:?}",
            r.history.last().unwrap().mean
        );
        assert!(last < 0.5 * initial, "{v}: mean total {initial} -> {last}");
        let mut frames = LinkFrames::new(hands()[other]);
        for g in &r.grasps {
            assert_eq!(g.hands, Active::only(side));
            assert_eq!((g.energy.bimpen, g.energy.sep), (0.0, 0.0));
            let poses = g.poses().unwrap();
            assert_eq!(
                poses[other].to_array().map(f64::to_bits),
                parked.to_array().map(f64::to_bits),
                "{v}: the parked hand moved"
            );
            hands()[other].forward_with_geoms(&poses[other], &mut frames);
            for p in hands()[other].contact_candidates() {
                let w = frames.point(p.link, &p.position);
                assert!(
                    can().sdf.distance(&Point3::from(w)) >= 1.0,
                    "{v}: parked hand within 1 m of the object"
                );
            }
            for geom in hands()[other].geoms() {
                let c = frames.point(geom.link, &geom.pos);
                assert!(c.norm() - geom.shape.bounding_radius() >= 1.0);
            }
            // The active hand moved away from its start.
            assert!((poses[side].translation - poses[other].translation).norm() > 1.0);
            assert!(g.energy.total < g.initial_energy.total * 1.5);
        }
        let json = serde_json::to_string(&r.grasps[0]).unwrap();
        assert!(
            json.contains(&format!("\"hands\":\"{}\"", Active::only(side).name())),
            "{json}"
        );
        let back: GraspRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(back.hands, Active::only(side));
    }
    // Old records without `hands` read as both.
    let mut v: serde_json::Value = serde_json::to_value(
        optimize_object(
            can(),
            hands(),
            &EnergyConfig::default(),
            &settings(1, 2, 0, 1),
            &mut (),
        )
        .unwrap()
        .grasps[0]
            .clone(),
    )
    .unwrap();
    assert_eq!(v["hands"], "both");
    v.as_object_mut().unwrap().remove("hands");
    assert_eq!(
        serde_json::from_value::<GraspRecord>(v).unwrap().hands,
        Active::Both
    );
}

/// `left` and `uni2bim` are bit-identical over 1 and 2 threads; uni2bim's hands are
/// the `left` and `right` runs' hands, and its energy is the full bimanual energy of
/// the joined grasp.
#[test]
fn uni2bim_joins_the_single_hand_runs_deterministically() {
    let s1 = settings(4, 80, 11, 1);
    let s2 = settings(4, 80, 11, 2);
    let cfg = Variant::Baseline.config();
    let left1 = optimize_variant(can(), hands(), Variant::Left, &cfg, &s1, &mut ()).unwrap();
    let left2 = optimize_variant(can(), hands(), Variant::Left, &cfg, &s2, &mut ()).unwrap();
    assert_eq!(bits(&left1), bits(&left2), "left: 1 vs 2 threads");
    let right = optimize_variant(can(), hands(), Variant::Right, &cfg, &s2, &mut ()).unwrap();
    let mut seen = Vec::new();
    let mut obs = |p: &Progress| seen.push((p.iteration, p.iters));
    let u1 = optimize_variant(can(), hands(), Variant::Uni2bim, &cfg, &s1, &mut obs).unwrap();
    let u2 = optimize_variant(can(), hands(), Variant::Uni2bim, &cfg, &s2, &mut ()).unwrap();
    assert_eq!(bits(&u1), bits(&u2), "uni2bim: 1 vs 2 threads");
    assert_eq!(u1.variant, Some(Variant::Uni2bim));
    // The observer sees one run of 2·iters iterations.
    assert_eq!(seen.first(), Some(&(0, 160)));
    assert_eq!(seen.last(), Some(&(160, 160)));
    assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0));
    assert_eq!(u1.history.len(), left1.history.len());
    // Different streams per side: the left and right runs do not mirror one draw.
    assert_ne!(
        left1.grasps[0].initial_energy.total.to_bits(),
        right.grasps[0].initial_energy.total.to_bits()
    );
    // The energy the optimiser uses: the grid of the can's convex pieces, and the pieces.
    let planning = dualgrasp::optimize::PlanningObject::from_model(can(), &cfg).unwrap();
    let full = BimanualEnergy::new(
        hands(),
        planning.field,
        &planning.surface,
        Point3::origin(),
        cfg.clone(),
    )
    .with_pieces(&planning.pieces);
    let mut scratch = full.scratch();
    for ((u, l), r) in u1.grasps.iter().zip(&left1.grasps).zip(&right.grasps) {
        assert_eq!(u.hands, Active::Both);
        assert_eq!(
            u.left.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            l.left.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(
            u.right.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            r.right.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(u.contacts, Bimanual::new(l.contacts.left, r.contacts.right));
        let state = u.state().unwrap();
        assert_eq!(full.evaluate(&state, &mut scratch, None), u.energy);
        // Both hands' terms are in it: E_dis adds the two single-hand E_dis.
        assert!((u.energy.dis - (l.energy.dis + r.energy.dis)).abs() < 1e-12);
        assert!((u.acceptance - 0.5 * (l.acceptance + r.acceptance)).abs() < 1e-15);
    }
}

/// The energy variants dispatch to the bimanual optimiser unchanged.
#[test]
fn bimanual_variants_are_optimize_object() {
    let cfg = Variant::Sep.config();
    let a = optimize_variant(
        can(),
        hands(),
        Variant::Sep,
        &cfg,
        &settings(2, 40, 5, 2),
        &mut (),
    )
    .unwrap();
    let b = optimize_object(can(), hands(), &cfg, &settings(2, 40, 5, 2), &mut ()).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!((a.variant, b.variant), (Some(Variant::Sep), None));
    assert!(a.grasps.iter().all(|g| g.hands == Active::Both));
}

/// The `spring` variant optimises the controller gains with the poses: they move, E_sp
/// falls, the record carries them (and a baseline record has none), and the result is the
/// same on 1 and 2 threads.
#[test]
fn spring_variant_optimises_the_gains() {
    let v = Variant::Spring;
    let a = optimize_variant(
        can(),
        hands(),
        v,
        &v.config(),
        &settings(4, 300, 2, 2),
        &mut (),
    )
    .unwrap();
    let b = optimize_variant(
        can(),
        hands(),
        v,
        &v.config(),
        &settings(4, 300, 2, 1),
        &mut (),
    )
    .unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(
        a.grasps
            .iter()
            .map(|g| g.log_gains.map(f64::to_bits))
            .collect::<Vec<_>>(),
        b.grasps
            .iter()
            .map(|g| g.log_gains.map(f64::to_bits))
            .collect::<Vec<_>>()
    );
    assert!(
        a.grasps
            .iter()
            .all(|g| g.log_gains.iter().any(|s| s.abs() > 1e-4)),
        "gains did not move"
    );
    let first: f64 = a.grasps.iter().map(|g| g.initial_energy.spring).sum();
    let last: f64 = a.grasps.iter().map(|g| g.energy.spring).sum();
    assert!(last < first, "E_sp rose: {first} → {last}");
    let json = serde_json::to_string(&a.grasps[0]).unwrap();
    assert!(json.contains("log_gains"));
    let back: GraspRecord = serde_json::from_str(&json).unwrap();
    assert_eq!(back.state().unwrap().log_gains, a.grasps[0].log_gains);
    let base = optimize_variant(
        can(),
        hands(),
        Variant::Baseline,
        &Variant::Baseline.config(),
        &settings(1, 20, 2, 2),
        &mut (),
    )
    .unwrap();
    assert!(!serde_json::to_string(&base.grasps[0])
        .unwrap()
        .contains("log_gains"));
    assert_eq!(base.grasps[0].log_gains, [0.0; 8]);
}

/// The problem without the early stop: `evaluate_below` is the trait's default (always
/// the full evaluation).
struct FullEvaluations<'a, P>(&'a P);

impl<P: GraspProblem> GraspProblem for FullEvaluations<'_, P> {
    type Scratch = P::Scratch;
    fn scratch(&self) -> P::Scratch {
        self.0.scratch()
    }
    fn evaluate(
        &self,
        state: &GraspState,
        scratch: &mut P::Scratch,
        grad: &mut [f64; STATE_DIM],
    ) -> EnergyBreakdown {
        self.0.evaluate(state, scratch, grad)
    }
    fn candidates(&self) -> Bimanual<usize> {
        self.0.candidates()
    }
}

/// Stopping a proposal's evaluation once it is certain to be rejected changes nothing:
/// every chain ends bit for bit where full evaluations take it, with as many acceptances.
#[test]
fn early_rejection_changes_no_chain() {
    let can = can();
    let planning = PlanningObject::from_model(can, &EnergyConfig::default()).unwrap();
    let energy = BimanualEnergy::new(
        hands(),
        planning.field,
        &planning.surface,
        Point3::origin(),
        EnergyConfig::default(),
    )
    .with_pieces(&planning.pieces);
    let init = Initializer::new(&can.mesh, &can.name, hands()).unwrap();
    let annealer = Annealer::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let chains = |problem: &dyn Fn(GraspState, rand_chacha::ChaCha8Rng) -> Chain| -> Vec<Chain> {
        (0..6)
            .map(|i| {
                let mut rng = grasp_rng(5, "can", i, dualgrasp::energy::Active::Both);
                let state = init.sample(&mut rng);
                problem(state, rng)
            })
            .collect()
    };
    let full = FullEvaluations(&energy);
    let mut a = chains(&|st, rng| Chain::new(&energy, st, rng, &mut energy.scratch()));
    let mut b = chains(&|st, rng| Chain::new(&full, st, rng, &mut full.scratch()));
    let ha = run(&energy, &annealer, &mut a, 600, 100, &pool, &mut ());
    let hb = run(&full, &annealer, &mut b, 600, 100, &pool, &mut ());
    assert_eq!(ha, hb);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            x.current.state.to_state_array().map(f64::to_bits),
            y.current.state.to_state_array().map(f64::to_bits)
        );
        assert_eq!(x.current.energy, y.current.energy);
        assert_eq!(x.accepted, y.accepted);
    }
    assert!(a.iter().map(|c| c.accepted).sum::<u64>() > 0);
}

/// The early-rejection limit never rejects a proposal the Metropolis test accepts, and is
/// no looser than the rounding it allows for.
#[test]
fn rejection_limit_is_on_the_safe_side_of_the_metropolis_test() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for _ in 0..200_000 {
        let current: f64 = rng.random_range(-5.0..500.0);
        let t: f64 = 18.0 * 0.95f64.powi(rng.random_range(0..170));
        let u: f64 = rng.random();
        let exact = current - t * u.ln();
        let limit = rejection_limit(current, t, u);
        assert!(
            limit >= exact && limit - exact <= 1e-8 * (current.abs() + exact.abs() + 1.0),
            "limit {limit} exact {exact}"
        );
        // Proposals around the threshold, down to the last bits.
        for k in -4i64..=4 {
            let proposal = f64::from_bits((exact.to_bits() as i64 + k) as u64);
            let mut c = candidate(current, 0.0);
            if accept_or_reject(&mut c, &candidate(proposal, 0.0), t, u) {
                assert!(proposal <= limit);
            }
        }
    }
    assert_eq!(rejection_limit(1.0, 0.5, 0.0), f64::INFINITY);
    assert_eq!(rejection_limit(1.0, 0.0, 0.5), f64::INFINITY);
    assert_eq!(rejection_limit(f64::NAN, 0.5, 0.5), f64::INFINITY);
}
