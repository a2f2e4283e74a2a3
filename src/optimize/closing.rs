//! Each grasp's own pregrasp and squeeze, designed from its contacts after the optimiser
//! (BODex's recipe, `docs/validation.md`): the **pregrasp** keeps the wrist and opens the
//! fingers until every contact of the grasp sits [`CLOSING_DEPTH`] out along the object's
//! outward normal; the **squeeze** is `2·q_grasp − q_pre`, every contact commanded about as
//! far into the object. With soft position-driven fingers (BimanDexGraspBench's kp of
//! 0.4–1.5 N·m/rad) the squeeze depth is what grips; a fixed 0.9 / 1.1 scaling of the joint
//! angles instead moves contacts by whatever the joint values happen to be (nothing for a
//! joint near 0, centimetres for a curled one).
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::energy::CONTACTS_PER_HAND;
use crate::hand::{Active, Bimanual, HandModel, HandPose, LinkFrames, Side, JOINT_OFFSET, NUM_JOINTS};
use crate::object::ObjectField;

/// How far out (pregrasp) and in (squeeze) each contact is commanded, metres (BODex: 1 cm).
pub const CLOSING_DEPTH: f64 = 0.01;
/// Gauss–Newton steps towards the pregrasp's contact targets (each a damped least-squares
/// solve on the finger joints); 3–4 reach them to a tenth of a millimetre.
const STEPS: usize = 8;
/// The steps stop once every contact is this close to its target, metres.
const REACHED: f64 = 1e-5;
/// Damping of the least-squares solve, metres: a contact whose fingers cannot move it
/// (a joint at its limit, a singular finger) takes small joint steps instead of huge ones.
const DAMPING: f64 = 1e-3;

/// A grasp's designed finger joint angles before (pregrasp) and past (squeeze) its grasp, per
/// hand; the wrist poses are the grasp's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Closing {
    /// The fingers opened until each contact is [`CLOSING_DEPTH`] out.
    pub pregrasp: Bimanual<[f64; NUM_JOINTS]>,
    /// `2·q_grasp − q_pre`, clamped to the joint ranges.
    pub squeeze: Bimanual<[f64; NUM_JOINTS]>,
}

/// The pregrasp and squeeze of one hand at `pose` whose contacts are the contact candidates
/// `contacts` (indices into [`HandModel::contact_candidates`]), against `field`.
///
/// Each contact p_i is to move `depth` along n_i, the field's outward unit normal at it in
/// the grasp: the finger joints take damped Gauss–Newton steps on Σ (n_i·(p_i(q) − p_i) −
/// depth)² (the wrist stays), each the smallest such step, clamped to the joint ranges. Contacts on
/// the palm, which no finger joint moves, drop out; so do fingers without a contact, which
/// keep their angles. `depth` 0 gives the grasp's joints back.
pub fn design_hand<F: ObjectField>(hand: &HandModel, pose: &HandPose, contacts: &[usize; CONTACTS_PER_HAND], field: &F, depth: f64) -> ([f64; NUM_JOINTS], [f64; NUM_JOINTS]) {
    let ranges = hand.joint_ranges();
    let clamp = |q: [f64; NUM_JOINTS]| -> [f64; NUM_JOINTS] { std::array::from_fn(|k| q[k].clamp(ranges[k][0], ranges[k][1])) };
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
    // One row a contact: its motion along its normal (sideways motion is free, so the
    // smallest joint step that opens every contact by `depth` is taken).
    let m = targets.len();
    let mut q = pose.joints;
    let mut at = *pose;
    for _ in 0..STEPS {
        at.joints = q;
        hand.forward(&at, &mut frames);
        let mut a = DMatrix::<f64>::zeros(m, NUM_JOINTS);
        let mut r = DVector::<f64>::zeros(m);
        for (i, (link, local, p0, n)) in targets.iter().enumerate() {
            let j = hand.point_jacobian(&frames, *link, local);
            r[i] = depth - n.dot(&(frames.point(*link, local) - p0));
            for k in 0..NUM_JOINTS {
                a[(i, k)] = (0..3).map(|row| n[row] * j[(row, JOINT_OFFSET + k)]).sum();
            }
        }
        if r.amax() < REACHED {
            break;
        }
        // Δq = Aᵀ (A Aᵀ + λ² I)⁻¹ r: the smallest joint step that moves the contacts by r.
        let mut gram = &a * a.transpose();
        for d in 0..m {
            gram[(d, d)] += DAMPING * DAMPING;
        }
        let Some(y) = gram.cholesky().map(|c| c.solve(&r)) else { break };
        let dq = a.transpose() * y;
        q = clamp(std::array::from_fn(|k| q[k] + dq[k]));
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
    Closing { pregrasp: Bimanual::new(l.0, r.0), squeeze: Bimanual::new(l.1, r.1) }
}
