//! Each grasp's own pregrasp and squeeze, designed from its contacts after the optimiser
//! (`docs/validation.md`). The **pregrasp** is BODex's: the wrist stays and the fingers open
//! until every contact of the grasp sits [`CLOSING_DEPTH`] out along the object's outward
//! normal. The **squeeze** is one of two designs ([`SqueezeDesign`]): BODex's,
//! `2·q_grasp − q_pre`, every contact commanded as far into the object as it was opened,
//! with whatever force the joints' levers give; or the **balanced** squeeze
//! ([`balanced_squeeze`]), which presses with forces that balance on the object: each
//! finger contact is given a force of about [`SQUEEZE`]`.force` inwards, adjusted inside its
//! friction cone until the forces and their moments on the object cancel, and each finger's
//! position targets are set past the grasp by what its drives (BimanDexGraspBench's gains,
//! `crate::hand::dexgraspbench_drive`) need to press with them. With drives this soft
//! (0.4–1.5 N·m/rad) and an object free in space the squeeze is what grips, and an
//! unbalanced one pushes the object out of the hands before any load comes; a fixed
//! 0.9 / 1.1 scaling of the joint angles moves contacts by whatever the joint values happen
//! to be.
use nalgebra::{DMatrix, DVector, Vector3};

use crate::energy::{BimanualEnergy, Depths, EnergyScratch, GraspState, CONTACTS_PER_HAND};
use crate::hand::{
    dexgraspbench_drives, Active, Bimanual, HandModel, HandPoint, HandPose, LinkFrames, Side,
    JOINT_OFFSET, NUM_JOINTS,
};
use crate::object::ObjectField;
/// A grasp's closing and the scaling of a record without one, as the grasp record stores
/// them ([`crate::run::record`]).
pub use crate::run::record::{Closing, SqueezeDesign, SCALED_PREGRASP, SCALED_SQUEEZE};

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
/// [`BimanualEnergy::deepest_penetrations`] measures them) is kept. The squeeze is then
/// `squeeze`'s: BODex's `2·q − q_pre` of that pregrasp (as deep as the fingers opened), or
/// [`balanced_squeeze`] at [`SQUEEZE`].
pub fn design_clear<F: ObjectField>(
    energy: &BimanualEnergy<'_, F>,
    field: &F,
    state: &GraspState,
    active: Active,
    squeeze: SqueezeDesign,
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
            let squeeze = match squeeze {
                SqueezeDesign::Bodex => Bimanual::from_fn(|side| -> [f64; NUM_JOINTS] {
                    let (q, r) = (state.poses[side].joints, ranges[side]);
                    std::array::from_fn(|k| {
                        if fraction == 0.0 {
                            q[k]
                        } else {
                            (2.0 * q[k] - pregrasp[side][k]).clamp(r[k][0], r[k][1])
                        }
                    })
                }),
                SqueezeDesign::Balanced => {
                    let (gains, limits) = dexgraspbench_drives();
                    balanced_squeeze(
                        hands,
                        &state.poses,
                        &state.contacts,
                        active,
                        field,
                        SQUEEZE,
                        &gains,
                        &limits,
                    )
                }
            };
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
    // (link, point in the link frame, point at the grasp, outward normal there), for the
    // contacts a finger moves.
    let targets: Vec<(usize, Vector3<f64>, Vector3<f64>, Vector3<f64>)> =
        contact_points(hand, &frames, contacts, field)
            .filter(|(c, _, _)| !hand.chain(c.link).is_empty())
            .map(|(c, p, n)| (c.link, c.position, p, n))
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

/// Each of `contacts` (indices into the hand's contact candidates) with its point at the
/// pose of `frames` and the object's outward unit normal there; a contact where the field
/// has no direction is left out.
fn contact_points<'h, F: ObjectField>(
    hand: &'h HandModel,
    frames: &'h LinkFrames,
    contacts: &'h [usize; CONTACTS_PER_HAND],
    field: &'h F,
) -> impl Iterator<Item = (&'h HandPoint, Vector3<f64>, Vector3<f64>)> + 'h {
    let candidates = hand.contact_candidates();
    contacts.iter().filter_map(move |&c| {
        let c = &candidates[c];
        let p = frames.point(c.link, &c.position);
        let n = field.distance_gradient(&p).1.try_normalize(1e-12)?;
        Some((c, p, n))
    })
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

/// The force and friction of the balanced squeeze ([`SqueezeDesign::Balanced`]; measured on
/// the DexYCB grasps under `force6`, `docs/validation.md`).
pub const SQUEEZE: Balance = Balance {
    force: 3.0,
    mu: 0.3,
};

/// The settings of [`balanced_squeeze`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Balance {
    /// The inward force each finger contact is to press with, N.
    pub force: f64,
    /// The friction coefficient the contact forces may use.
    pub mu: f64,
}

/// One contact of a grasp with the force the squeeze presses it with
/// ([`squeeze_forces`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PressingContact {
    pub side: Side,
    /// Where it touches, in the grasp frame.
    pub point: Vector3<f64>,
    /// The object's outward unit normal there.
    pub normal: Vector3<f64>,
    /// The point's 3 × 22 Jacobian in the finger joints; `None` on the palm, which no
    /// finger joint moves (it presses back only as far as the object is pushed into it).
    pub jacobian: Option<[[f64; NUM_JOINTS]; 3]>,
    /// The force of the hand on the object there, N.
    pub force: Vector3<f64>,
}

/// A length that puts torques (N·m) beside forces (N) in the balance, metres.
const BALANCE_LENGTH: f64 = 0.1;
/// Weight of the pull towards each finger contact's nominal force, against the balance.
const BALANCE_REGULARISER: f64 = 0.05;
/// Projected-gradient steps of the balance.
const BALANCE_STEPS: usize = 4000;

/// The contacts of the hands in `active` (the grasp's contact candidates `contacts` at
/// `poses`, against `field`) with the forces of the balanced squeeze: f_i in the friction
/// cone of `balance.mu`, every finger contact pressing in with at least half of
/// `balance.force`, palm contacts free, minimising ½‖Σ f_i‖² + ½‖Σ a_i × f_i‖² (a_i the
/// contact's offset from the contacts' mean over [`BALANCE_LENGTH`]) plus
/// [`BALANCE_REGULARISER`]·½‖f_i − f⁰_i‖² towards `balance.force` along each finger
/// contact's inward normal; projected gradient steps from f⁰, a fixed count, so the result
/// is the same bits on every machine.
pub fn squeeze_forces<F: ObjectField>(
    hands: Bimanual<&HandModel>,
    poses: &Bimanual<HandPose>,
    contacts: &Bimanual<[usize; CONTACTS_PER_HAND]>,
    active: Active,
    field: &F,
    balance: Balance,
) -> Vec<PressingContact> {
    let mut cs: Vec<PressingContact> = Vec::new();
    for side in Side::BOTH {
        if !active.includes(side) {
            continue;
        }
        let hand = hands[side];
        let mut frames = LinkFrames::new(hand);
        hand.forward(&poses[side], &mut frames);
        for (c, p, n) in contact_points(hand, &frames, &contacts[side], field) {
            let jacobian = (!hand.chain(c.link).is_empty()).then(|| {
                let j = hand.point_jacobian(&frames, c.link, &c.position);
                std::array::from_fn(|r| std::array::from_fn(|k| j[(r, JOINT_OFFSET + k)]))
            });
            let force = if jacobian.is_some() {
                -n * balance.force
            } else {
                Vector3::zeros()
            };
            cs.push(PressingContact {
                side,
                point: p,
                normal: n,
                jacobian,
                force,
            });
        }
    }
    balance_forces(&mut cs, balance);
    cs
}

/// Squeeze targets whose finger forces are in equilibrium on the object: the forces of
/// [`squeeze_forces`], and each hand's targets `q + K⁻¹ Σ J_iᵀ f_i`, what its position
/// drives (gains `gains`, N·m/rad) need to press with those forces once the fingers stop on
/// the object. Where a joint's torque would pass 0.9 of its limit (`limits`, N·m) the
/// forces are scaled down together, so the balance holds; targets are clamped to the joint
/// ranges. A hand outside `active` keeps its joints.
#[allow(clippy::too_many_arguments)]
pub fn balanced_squeeze<F: ObjectField>(
    hands: Bimanual<&HandModel>,
    poses: &Bimanual<HandPose>,
    contacts: &Bimanual<[usize; CONTACTS_PER_HAND]>,
    active: Active,
    field: &F,
    balance: Balance,
    gains: &[f64; NUM_JOINTS],
    limits: &[f64; NUM_JOINTS],
) -> Bimanual<[f64; NUM_JOINTS]> {
    let cs = squeeze_forces(hands, poses, contacts, active, field, balance);
    let mut tau = Bimanual::from_fn(|_| [0.0; NUM_JOINTS]);
    for c in &cs {
        if let Some(j) = &c.jacobian {
            for (k, t) in tau[c.side].iter_mut().enumerate() {
                *t += (0..3).map(|r| j[r][k] * c.force[r]).sum::<f64>();
            }
        }
    }
    let worst = Side::BOTH
        .iter()
        .flat_map(|&s| (0..NUM_JOINTS).map(move |k| (s, k)))
        .map(|(s, k)| tau[s][k].abs() / (0.9 * limits[k]))
        .fold(1.0, f64::max);
    Bimanual::from_fn(|side| {
        let (q, r) = (poses[side].joints, hands[side].joint_ranges());
        std::array::from_fn(|k| (q[k] + tau[side][k] / worst / gains[k]).clamp(r[k][0], r[k][1]))
    })
}

/// [`squeeze_forces`]'s minimisation, from the nominal forces in `cs`.
fn balance_forces(cs: &mut [PressingContact], balance: Balance) {
    let nominal: Vec<Vector3<f64>> = cs.iter().map(|c| c.force).collect();
    let centre = cs.iter().map(|c| c.point).sum::<Vector3<f64>>() / cs.len().max(1) as f64;
    let arms: Vec<Vector3<f64>> = cs
        .iter()
        .map(|c| (c.point - centre) / BALANCE_LENGTH)
        .collect();
    let lipschitz: f64 =
        arms.iter().map(|a| 1.0 + a.norm_squared()).sum::<f64>() + BALANCE_REGULARISER;
    let step = 1.0 / lipschitz;
    for _ in 0..BALANCE_STEPS {
        let net: Vector3<f64> = cs.iter().map(|c| c.force).sum();
        let moment: Vector3<f64> = cs.iter().zip(&arms).map(|(c, a)| a.cross(&c.force)).sum();
        for ((c, a), f0) in cs.iter_mut().zip(&arms).zip(&nominal) {
            // ∂/∂f_i of ½‖Σf‖² + ½‖Σ a × f‖² is Σf + (Σ a×f) × a_i.
            let mut g = net + moment.cross(a);
            let min_normal = if c.jacobian.is_some() {
                g += BALANCE_REGULARISER * (c.force - f0);
                0.5 * balance.force
            } else {
                0.0
            };
            c.force = project_cone(c.force - step * g, &c.normal, balance.mu, min_normal);
        }
    }
}
/// `f` moved into the friction cone of inward normal −`normal` with coefficient `mu`, its
/// normal part at least `min_normal`.
fn project_cone(f: Vector3<f64>, normal: &Vector3<f64>, mu: f64, min_normal: f64) -> Vector3<f64> {
    let inward = -normal;
    let fn_ = f.dot(&inward);
    let ft = f - inward * fn_;
    let t = ft.norm();
    let (fn_, ft) = if t <= mu * fn_ {
        (fn_, ft)
    } else if mu * t <= -fn_ {
        (0.0, Vector3::zeros())
    } else {
        let n = (fn_ + mu * t) / (1.0 + mu * mu);
        (n, ft * (mu * n / t))
    };
    inward * fn_.max(min_normal) + ft
}
