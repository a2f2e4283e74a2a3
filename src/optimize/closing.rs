//! Each grasp's own pregrasp and squeeze, designed from its contacts after the optimiser
//! (BODex's recipe, `docs/validation.md`): the **pregrasp** keeps the wrist and opens the
//! fingers until every contact of the grasp sits [`CLOSING_DEPTH`] out along the object's
//! outward normal; the **squeeze** is `2·q_grasp − q_pre`, every contact commanded about as
//! far into the object. With soft position-driven fingers (BimanDexGraspBench's kp of
//! 0.4–1.5 N·m/rad) the squeeze depth is what grips; a fixed 0.9 / 1.1 scaling of the joint
//! angles instead moves contacts by whatever the joint values happen to be (nothing for a
//! joint near 0, centimetres for a curled one).
use nalgebra::{DMatrix, DVector, Vector3};

use crate::energy::{BimanualEnergy, Depths, EnergyScratch, GraspState, CONTACTS_PER_HAND};
use crate::hand::{
    Active, Bimanual, HandModel, HandPose, LinkFrames, Side, JOINT_OFFSET, NUM_JOINTS,
};
use crate::object::ObjectField;
/// A grasp's closing and the scaling of a record without one, as the grasp record stores
/// them ([`crate::run::record`]).
pub use crate::run::record::{Closing, SCALED_PREGRASP, SCALED_SQUEEZE};

/// How far out (pregrasp) and in (squeeze) each contact is commanded, metres (BODex: 1 cm).
pub const CLOSING_DEPTH: f64 = 0.01;
/// Gauss–Newton steps towards the pregrasp's contact targets (each a damped least-squares
/// solve on the finger joints, at most [`MAX_STEP`] per joint).
const STEPS: usize = 12;
/// The largest change of one joint in one step, rad: a trust region, so that the
/// linearisation holds over the step.
const MAX_STEP: f64 = 0.1;
/// A contact whose fingers move it along its normal by less than this per radian (its row
/// of the Jacobian, m/rad) is left where it is: the fingers cannot open it (a side contact,
/// a finger at its limit), and solving for it would swing the joints by radians.
const MIN_LEVER: f64 = 0.005;
/// The steps stop once every contact is this close to its target, metres.
const REACHED: f64 = 1e-5;
/// Damping of the least-squares solve, m/rad: keeps the step small where the rows are
/// nearly dependent (two contacts on one finger asking for different motions).
const DAMPING: f64 = 0.005;

/// How deep the opened fingers may overlap the object, each other or the other hand,
/// metres, where the grasp itself overlaps less: half the benchmark's 1 cm pregrasp gate,
/// a margin for the difference between our collision primitives and its meshes.
pub const PREGRASP_CLEARANCE: f64 = 0.005;
/// The fractions of the designed opening tried in turn until the pregrasp is clear
/// ([`PREGRASP_CLEARANCE`]); 0 is the grasp itself.
const OPENING_FRACTIONS: [f64; 5] = [1.0, 0.5, 0.25, 0.125, 0.0];

/// [`design`], with the opening cut back where it would drive a finger into the object, into
/// another finger or into the other hand: opening a finger whose contact is at its tip can
/// swing its middle link inwards, or an abduction into its neighbour. The largest fraction
/// of the opening in [`OPENING_FRACTIONS`] whose pregrasp overlaps nothing deeper than
/// `max(grasp's own depth, PREGRASP_CLEARANCE)` (on the collision primitives, as
/// [`BimanualEnergy::deepest_penetrations`] measures them) is kept; the squeeze is then
/// `2·q − q_pre` of that pregrasp, so it presses as deep as the fingers opened.
pub fn design_clear<F: ObjectField>(
    energy: &BimanualEnergy<'_, F>,
    field: &F,
    state: &GraspState,
    active: Active,
    scratch: &mut EnergyScratch,
) -> Closing {
    let hands = energy.hands();
    let full = design(
        hands,
        &state.poses,
        &state.contacts,
        active,
        field,
        CLOSING_DEPTH,
    );
    let at_grasp = energy.deepest_penetrations(state, scratch);
    let limit = |grasp: f64| grasp.max(PREGRASP_CLEARANCE);
    let clear = |d: &Depths| {
        d.hand_object <= limit(at_grasp.hand_object)
            && d.self_collision <= limit(at_grasp.self_collision)
            && d.inter_hand <= limit(at_grasp.inter_hand)
    };
    let ranges = hands.map(|h| h.joint_ranges());
    let mut open = *state;
    for fraction in OPENING_FRACTIONS {
        let pregrasp = Bimanual::from_fn(|side| -> [f64; NUM_JOINTS] {
            let q = state.poses[side].joints;
            std::array::from_fn(|k| q[k] + fraction * (full.pregrasp[side][k] - q[k]))
        });
        for side in Side::BOTH {
            open.poses[side].joints = pregrasp[side];
        }
        if fraction == 0.0 || clear(&energy.deepest_penetrations(&open, scratch)) {
            let squeeze = Bimanual::from_fn(|side| -> [f64; NUM_JOINTS] {
                let (q, r) = (state.poses[side].joints, ranges[side]);
                std::array::from_fn(|k| {
                    if fraction == 0.0 {
                        q[k]
                    } else {
                        (2.0 * q[k] - pregrasp[side][k]).clamp(r[k][0], r[k][1])
                    }
                })
            });
            return Closing { pregrasp, squeeze };
        }
    }
    unreachable!("the last fraction is 0, which is always taken")
}

/// The pregrasp and squeeze of one hand at `pose` whose contacts are the contact candidates
/// `contacts` (indices into [`HandModel::contact_candidates`]), against `field`.
///
/// Each contact p_i is to move `depth` along n_i, the field's outward unit normal at it in
/// the grasp: the finger joints take damped Gauss–Newton steps on Σ (n_i·(p_i(q) − p_i) −
/// depth)² (the wrist stays), each the smallest such step, clamped to the joint ranges. Contacts on
/// the palm, which no finger joint moves, drop out; so do fingers without a contact, which
/// keep their angles. `depth` 0 gives the grasp's joints back.
pub fn design_hand<F: ObjectField>(
    hand: &HandModel,
    pose: &HandPose,
    contacts: &[usize; CONTACTS_PER_HAND],
    field: &F,
    depth: f64,
) -> ([f64; NUM_JOINTS], [f64; NUM_JOINTS]) {
    let ranges = hand.joint_ranges();
    let clamp = |q: [f64; NUM_JOINTS]| -> [f64; NUM_JOINTS] {
        std::array::from_fn(|k| q[k].clamp(ranges[k][0], ranges[k][1]))
    };
    let mut frames = LinkFrames::new(hand);
    hand.forward(pose, &mut frames);
    let candidates = hand.contact_candidates();
    // (link, point in the link frame, point at the grasp, outward normal there), for the
    // contacts a finger moves.
    let targets: Vec<(usize, Vector3<f64>, Vector3<f64>, Vector3<f64>)> = contacts
        .iter()
        .map(|&c| &candidates[c])
        .filter(|c| !hand.chain(c.link).is_empty())
        .filter_map(|c| {
            let p = frames.point(c.link, &c.position);
            let n = field.distance_gradient(&p).1.try_normalize(1e-12)?;
            Some((c.link, c.position, p, n))
        })
        .collect();
    if depth == 0.0 || targets.is_empty() {
        return (pose.joints, pose.joints);
    }
    let mut q = pose.joints;
    let mut at = *pose;
    let mut rows: Vec<[f64; NUM_JOINTS]> = Vec::with_capacity(targets.len());
    let mut misses: Vec<f64> = Vec::with_capacity(targets.len());
    for _ in 0..STEPS {
        at.joints = q;
        hand.forward(&at, &mut frames);
        rows.clear();
        misses.clear();
        // One row a contact: its motion along its normal (sideways motion is free).
        for (link, local, p0, n) in &targets {
            let j = hand.point_jacobian(&frames, *link, local);
            let row: [f64; NUM_JOINTS] =
                std::array::from_fn(|k| (0..3).map(|r| n[r] * j[(r, JOINT_OFFSET + k)]).sum());
            if row.iter().map(|x| x * x).sum::<f64>().sqrt() >= MIN_LEVER {
                rows.push(row);
                misses.push(depth - n.dot(&(frames.point(*link, local) - p0)));
            }
        }
        if misses.iter().all(|r| r.abs() < REACHED) {
            break;
        }
        let m = rows.len();
        let a = DMatrix::<f64>::from_fn(m, NUM_JOINTS, |i, k| rows[i][k]);
        let r = DVector::<f64>::from_column_slice(&misses);
        // Δq = Aᵀ (A Aᵀ + λ² I)⁻¹ r: the smallest joint step that moves the contacts by r.
        let mut gram = &a * a.transpose();
        for d in 0..m {
            gram[(d, d)] += DAMPING * DAMPING;
        }
        let Some(y) = gram.cholesky().map(|c| c.solve(&r)) else {
            break;
        };
        let dq = a.transpose() * y;
        let shrink = (MAX_STEP / dq.amax()).min(1.0);
        q = clamp(std::array::from_fn(|k| q[k] + shrink * dq[k]));
    }
    let squeeze = clamp(std::array::from_fn(|k| 2.0 * pose.joints[k] - q[k]));
    (q, squeeze)
}

/// The [`Closing`] of a grasp of `hands` at `poses` with `contacts`: designed for the hands in
/// `active`; a hand outside it (parked) keeps its joints in both.
pub fn design<F: ObjectField>(
    hands: Bimanual<&HandModel>,
    poses: &Bimanual<HandPose>,
    contacts: &Bimanual<[usize; CONTACTS_PER_HAND]>,
    active: Active,
    field: &F,
    depth: f64,
) -> Closing {
    let one = |side: Side| {
        if active.includes(side) {
            design_hand(hands[side], &poses[side], &contacts[side], field, depth)
        } else {
            (poses[side].joints, poses[side].joints)
        }
    };
    let (l, r) = (one(Side::Left), one(Side::Right));
    Closing {
        pregrasp: Bimanual::new(l.0, r.0),
        squeeze: Bimanual::new(l.1, r.1),
    }
}
