//! The bimanual energy: the terms chained through both hands' Jacobians to the 62 pose
//! parameters (31 left, then 31 right).
use std::time::Instant;

use nalgebra::Point3;

use super::config::{EnergyConfig, PenetrationModel};
use super::point_grid::PointGrid;
use super::term::{self, Group, Term};
use super::terms::contact::{ALL_SPAN, LEFT_SPAN, RIGHT_SPAN};
use super::terms::{joints, ContactGrad, Contacts, Span, NUM_CONTACTS};
use crate::hand::{
    Active, Bimanual, ConvexPiece, HandModel, HandPoint, LinkFrames, Side, JOINT_OFFSET,
    NUM_JOINTS, POSE_DIM,
};
use crate::object::ObjectField;

use crate::V3;

/// A bounding sphere: (centre, radius).
type Sphere = (V3, f64);

/// Active contacts per hand.
pub const CONTACTS_PER_HAND: usize = NUM_CONTACTS / 2;

/// Length of the bimanual parameter vector: 31 left, then 31 right.
pub const GRASP_DIM: usize = 2 * POSE_DIM;

/// Everything the annealer steps: the 62 pose parameters, then the 8 log-gains of E_sp's
/// controllers (4 left, 4 right; [`GraspState::log_gains`]).
pub const STATE_DIM: usize = GRASP_DIM + NUM_CONTACTS;

mod contacts;
mod penetration;
mod state;

pub use penetration::Depths;
pub use state::{EnergyBreakdown, EnergyProfile, GraspState};

/// Side of the cells of the object-point grid used to find object points near a hand
/// geom, metres.
const POINT_CELL: f64 = 0.015;

/// Preallocated working memory of [`BimanualEnergy::evaluate`] (one per thread).
#[derive(Clone, Debug)]
pub struct EnergyScratch {
    frames: Bimanual<LinkFrames>,
    /// World bounding sphere (centre, radius) of each geom.
    geom_sphere: Bimanual<Vec<Sphere>>,
    /// Object signed distance at each geom centre; where a geom is far from the object
    /// (more than its radius plus the cull margin), possibly only a lower bound on it
    /// showing so ([`ObjectField::distance_lower_bound`]).
    geom_dobj: Bimanual<Vec<f64>>,
    /// ∇d at each geom's centre (with `geom_dobj`, the field there), for fields that are a
    /// distance inside too ([`ObjectField::metric_inside`]) and the geom is not far; zero
    /// otherwise.
    geom_gobj: Bimanual<Vec<V3>>,
    /// Bounding sphere of each hand.
    hand_sphere: Bimanual<Sphere>,
    stamp: Vec<u32>,
    generation: u32,
    /// Per object point: deepest signed distance, its geom and ∇d (valid when stamped).
    best_d: Vec<f64>,
    best_geom: Vec<u32>,
    best_grad: Vec<V3>,
    candidates: Vec<u32>,
    contacts: Contacts,
    contact_grad: ContactGrad,
    grad: Bimanual<[f64; POSE_DIM]>,
    /// ∂total/∂s_i of the last evaluation with a gradient (E_sp's log-gains).
    gain_grad: [f64; NUM_CONTACTS],
    /// Collect [`EnergyScratch::timings`] (a few `Instant::now` calls per evaluation).
    pub profile: bool,
    /// Time per stage while `profile` is on.
    pub timings: EnergyProfile,
}

impl EnergyScratch {
    /// The link frames of the last evaluation.
    pub fn frames(&self) -> &Bimanual<LinkFrames> {
        &self.frames
    }

    /// ∂total/∂(log-gains) of the last evaluation with a gradient (zero without E_sp).
    pub fn gain_gradient(&self) -> &[f64; NUM_CONTACTS] {
        &self.gain_grad
    }
}

/// The bimanual energy for one object and two hands.
pub struct BimanualEnergy<'a, F: ObjectField> {
    hands: Bimanual<&'a HandModel>,
    field: &'a F,
    centre: V3,
    /// The largest side of the surface samples' bounding box, metres: the length torques are
    /// measured over in the wrench QP (BODex's box length).
    length: f64,
    object_points: PointGrid,
    hand_points: Bimanual<Vec<HandPoint>>,
    ranges: Bimanual<[[f64; 2]; NUM_JOINTS]>,
    config: EnergyConfig,
    active: Active,
    pieces: &'a [ConvexPiece],
}

/// Margin added to bounding-sphere tests, metres.
const CULL_EPS: f64 = 1e-9;

impl<'a, F: ObjectField> BimanualEnergy<'a, F> {
    /// An energy over `field` (world = object frame, z up) with surface samples
    /// `surface` (for E_pen), object centre `centre` (for E_fc, E_vew,
    /// E_vertical_stability), both hands (`hands.left` must be the left hand) and
    /// `config`. Panics if a hand has the wrong side or the config is invalid.
    pub fn new(
        hands: Bimanual<&'a HandModel>,
        field: &'a F,
        surface: &[Point3<f64>],
        centre: Point3<f64>,
        config: EnergyConfig,
    ) -> Self {
        assert_eq!(
            hands.left.side(),
            Side::Left,
            "hands.left must be the left hand"
        );
        assert_eq!(
            hands.right.side(),
            Side::Right,
            "hands.right must be the right hand"
        );
        assert!(
            hands.left.geoms().len() <= 64 && hands.right.geoms().len() <= 64,
            "E_bimpen's geom masks hold at most 64 geoms per hand"
        );
        if let Err(e) = config.validate() {
            panic!("invalid energy config: {e}");
        }
        let object_points = PointGrid::new(surface.iter().map(|p| p.coords).collect(), POINT_CELL);
        let n = config.hand_points;
        let (lo, hi) = surface.iter().fold(
            (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
        );
        let length = (hi - lo).max();
        BimanualEnergy {
            hands,
            field,
            centre: centre.coords,
            length: if length.is_finite() && length > 0.0 {
                length
            } else {
                1.0
            },
            object_points,
            hand_points: hands.map(|h| {
                if n > 0 {
                    h.surface_points(n)
                } else {
                    Vec::new()
                }
            }),
            ranges: hands.map(|h| h.joint_ranges()),
            config,
            active: Active::Both,
            pieces: &[],
        }
    }

    /// The same energy with the object's convex pieces (what the simulator collides): a
    /// box geom's depth in the object is then its minimal translation distance out of
    /// the piece it overlaps most, as MuJoCo measures it, not the depth of its deepest
    /// point in the grid (which is smaller where an edge or a face slices a piece).
    pub fn with_pieces(mut self, pieces: &'a [ConvexPiece]) -> Self {
        self.pieces = pieces;
        self
    }

    /// The same energy over the hands in `active` only. With one hand (the paper's
    /// single-hand rows): E_dis, E_fc, E_vew, E_gravity_support and
    /// E_vertical_stability read that hand's 4 contacts only (G is 6×4), E_pen, E_spen
    /// and E_joint are that hand's, E_div keeps only its in-hand spread part β·mean d
    /// (see [`contact::diversity_single`]), and the cross-hand terms E_bimpen, E_sep and
    /// the exp(−α d_min) of E_div are 0. The other hand's pose is not read (its
    /// kinematics are not even computed) and its 31 gradient entries are exactly 0.
    pub fn with_active(mut self, active: Active) -> Self {
        self.active = active;
        self
    }

    /// Which hands the energy covers.
    pub fn active(&self) -> Active {
        self.active
    }

    /// The contacts the contact terms read.
    fn span(&self) -> Span {
        match self.active {
            Active::Both => ALL_SPAN,
            Active::Left => LEFT_SPAN,
            Active::Right => RIGHT_SPAN,
        }
    }

    /// The sides in the energy, in order.
    fn sides(&self) -> impl Iterator<Item = (usize, Side)> + '_ {
        Side::BOTH
            .into_iter()
            .enumerate()
            .filter(move |(_, side)| self.active.includes(*side))
    }

    /// The configuration.
    pub fn config(&self) -> &EnergyConfig {
        &self.config
    }

    /// The two hands.
    pub fn hands(&self) -> Bimanual<&'a HandModel> {
        self.hands
    }

    /// Working memory for [`BimanualEnergy::evaluate`].
    pub fn scratch(&self) -> EnergyScratch {
        EnergyScratch {
            frames: self.hands.map(LinkFrames::new),
            geom_sphere: self
                .hands
                .map(|h| vec![(V3::zeros(), 0.0); h.geoms().len()]),
            geom_dobj: self.hands.map(|h| vec![0.0; h.geoms().len()]),
            geom_gobj: self.hands.map(|h| vec![V3::zeros(); h.geoms().len()]),
            hand_sphere: Bimanual::default(),
            stamp: vec![0; self.object_points.points().len()],
            generation: 0,
            best_d: vec![0.0; self.object_points.points().len()],
            best_geom: vec![0; self.object_points.points().len()],
            best_grad: vec![V3::zeros(); self.object_points.points().len()],
            candidates: Vec::with_capacity(self.object_points.points().len()),
            contacts: Contacts::default(),
            contact_grad: ContactGrad::default(),
            grad: Bimanual::new([0.0; POSE_DIM], [0.0; POSE_DIM]),
            gain_grad: [0.0; NUM_CONTACTS],
            profile: false,
            timings: EnergyProfile::default(),
        }
    }

    /// Evaluates every term for `state`; with `grad`, writes ∂total/∂x (62: left pose,
    /// then right pose) into it (overwriting). No allocation, except in SpringGrasp's terms when
    /// they are on (the convex E_fc's conic program, E_sp's per-contact buffers). Panics if a contact index
    /// is out of range.
    pub fn evaluate(
        &self,
        state: &GraspState,
        s: &mut EnergyScratch,
        grad: Option<&mut [f64; GRASP_DIM]>,
    ) -> EnergyBreakdown {
        self.evaluate_below(state, s, grad, f64::INFINITY)
            .expect("no limit")
    }

    /// [`BimanualEnergy::evaluate`], except that it gives up (returns `None`, `grad` and the
    /// breakdown unfinished) as soon as the energy is shown to exceed `limit`: after the
    /// contact terms, when they alone exceed it, and again during and after E_pen and after
    /// E_spen, since the penetration and joint-limit terms still to come are never negative
    /// (their weights must be ≥ 0 for this to apply; otherwise it never gives up). The
    /// geoms are placed only after the contact terms, which do not read them. The annealer's
    /// Metropolis test rejects most proposals on the contact terms, so it passes its
    /// acceptance threshold here and skips their penetration terms, the larger part of an
    /// evaluation. A finished evaluation is exactly [`BimanualEnergy::evaluate`]'s.
    pub fn evaluate_below(
        &self,
        state: &GraspState,
        s: &mut EnergyScratch,
        grad: Option<&mut [f64; GRASP_DIM]>,
        limit: f64,
    ) -> Option<EnergyBreakdown> {
        let want = grad.is_some();
        let w = self.config.weights;
        let mut clock = Stopwatch::new(s.profile);
        for side in Side::BOTH {
            s.grad[side] = [0.0; POSE_DIM];
        }
        // The geoms wait until the contact terms have had their say: only the penetration
        // terms read them.
        for (_, side) in self.sides() {
            self.hands[side].forward(&state.poses[side], &mut s.frames[side]);
        }
        s.timings.kinematics += clock.lap();

        self.read_contacts(state, s);
        if self.rejected_before_the_qp(state, s, limit) {
            s.timings.contacts += clock.lap();
            return None;
        }
        s.contact_grad.clear();
        s.gain_grad = [0.0; NUM_CONTACTS];
        let mut b = self.contact_terms(
            &s.contacts,
            &state.log_gains,
            want.then_some(&mut s.contact_grad),
            want.then_some(&mut s.gain_grad),
            true,
        );
        // What the contact terms add up to, when the terms still to come cannot lower the
        // total (None: the evaluation runs to the end).
        let stoppable = limit < f64::INFINITY && self.later_terms_never_negative();
        let contact_sum = stoppable.then(|| {
            term::weighted_sum(&w, &b, term::in_group(Group::Contacts))
                .expect("there are contact terms")
        });
        if contact_sum.is_some_and(|e| e > limit) {
            s.timings.contacts += clock.lap();
            return None;
        }
        if want {
            self.chain_contacts(state, s);
        }
        s.timings.contacts += clock.lap();
        for (_, side) in self.sides() {
            self.hands[side].place_geoms(&mut s.frames[side]);
            self.place_bounds(side, s);
        }
        s.timings.kinematics += clock.lap();

        self.hand_terms(state, s, want, (limit, contact_sum), &mut clock, &mut b)?;
        if s.profile {
            s.timings.evaluations += 1;
        }
        b.total = term::weighted_sum(&w, &b, Term::ALL).expect("there are terms");
        if let Some(out) = grad {
            out[..POSE_DIM].copy_from_slice(&s.grad.left);
            out[POSE_DIM..].copy_from_slice(&s.grad.right);
        }
        Some(b)
    }

    /// The terms of the hands' geometry (E_pen, E_spen, E_bimpen) and E_joint into `b`,
    /// their gradients into `s.grad`, after the geoms are placed. `stop` is the limit and
    /// the contact terms' sum when the evaluation may stop early: `None` as soon as the
    /// running total passes the limit, after (or during) E_pen and after E_spen.
    fn hand_terms(
        &self,
        state: &GraspState,
        s: &mut EnergyScratch,
        want: bool,
        (limit, contact_sum): (f64, Option<f64>),
        clock: &mut Stopwatch,
        b: &mut EnergyBreakdown,
    ) -> Option<()> {
        let w = self.config.weights;
        let primitives = self.config.penetration == PenetrationModel::Primitives;
        // A fitted shape is no distance deep inside: its E_pen stays the object-points form.
        // E_pen may stop summing once it alone carries the total past the limit.
        let pen_stop = match contact_sum {
            Some(c) if w.w_pen > 0.0 => (limit - c) / w.w_pen,
            _ => f64::INFINITY,
        };
        b.pen = if primitives && self.field.metric_inside() {
            let (pen, complete) = self.object_depths(s, w.w_pen, want, None, pen_stop);
            if !complete {
                s.timings.pen += clock.lap();
                return None;
            }
            pen
        } else {
            self.penetration(s, w.w_pen, want)
        };
        s.timings.pen += clock.lap();
        // The running total of the terms computed so far (None: never stops).
        let mut so_far = contact_sum.map(|e| e + w.w_pen * b.pen);
        if so_far.is_some_and(|e| e > limit) {
            return None;
        }

        b.spen = self.self_penetration_of_hands(s, want, primitives);
        s.timings.spen += clock.lap();
        so_far = so_far.map(|e| e + w.w_spen * b.spen);
        if so_far.is_some_and(|e| e > limit) {
            return None;
        }

        if self.active == Active::Both {
            b.bimpen = if primitives {
                self.inter_hand_overlap(s, w.w_bimpen, want, None)
            } else {
                self.inter_hand(s, w.w_bimpen, want)
            };
        }
        s.timings.bimpen += clock.lap();

        for (_, side) in self.sides() {
            let g = if want {
                Some(&mut s.grad[side][JOINT_OFFSET..])
            } else {
                None
            };
            b.joints +=
                joints::joint_limits(&state.poses[side].joints, &self.ranges[side], w.w_joints, g);
        }
        s.timings.joints += clock.lap();
        Some(())
    }

    /// E_spen of the hands in the energy: the primitives' self-overlap, or the released
    /// keypoint form; its gradient (weighted) into `s.grad`.
    fn self_penetration_of_hands(
        &self,
        s: &mut EnergyScratch,
        want: bool,
        primitives: bool,
    ) -> f64 {
        let w_spen = self.config.weights.w_spen;
        let mut spen = 0.0;
        for (_, side) in self.sides() {
            if primitives {
                spen += self.self_overlap(side, s, w_spen, want, None);
                continue;
            }
            let mut tmp = [0.0; POSE_DIM];
            spen += self.hands[side]
                .self_penetration(&s.frames[side], if want { Some(&mut tmp) } else { None });
            if want {
                for (a, t) in s.grad[side].iter_mut().zip(&tmp) {
                    *a += w_spen * t;
                }
            }
        }
        spen
    }

    /// Kinematics, geom placement and bounds of the hands in the energy for `state`.
    fn place_hands(&self, state: &GraspState, s: &mut EnergyScratch) {
        for (_, side) in self.sides() {
            self.hands[side].forward_with_geoms(&state.poses[side], &mut s.frames[side]);
            self.place_bounds(side, s);
        }
    }

    /// Geom bounding spheres, the object distance at their centres, the hand's sphere.
    fn place_bounds(&self, side: Side, s: &mut EnergyScratch) {
        let hand = self.hands[side];
        let frames = &s.frames[side];
        let spheres = &mut s.geom_sphere[side];
        // Every reader of geom_dobj skips a geom farther than its radius plus this from
        // the object (E_pen's cull, the object-points form's, hand_in_object's): where the
        // field's cheap lower bound already shows that, it stands in for the query.
        let far = self.field.cull_margin()
            + CULL_EPS
            + self.config.uncertain_margin.max(0.0) * self.field.distance_std_bound();
        let mut mean = V3::zeros();
        for (k, geom) in hand.geoms().iter().enumerate() {
            // Where the primitive is placed (the centre the penetration search starts from).
            let c = V3::from_row_slice(&frames.geoms.sphere[k][..3]);
            let r = geom.shape.bounding_radius();
            spheres[k] = (c, r);
            mean += c;
            let bound = self.field.distance_lower_bound(&c);
            if bound - r > far {
                (s.geom_dobj[side][k], s.geom_gobj[side][k]) = (bound, V3::zeros());
                continue;
            }
            // ∇d too where E_pen's primitive search starts from it (a fitted shape's E_pen
            // reads only d, and its gradient costs more than d).
            if self.field.metric_inside() {
                (s.geom_dobj[side][k], s.geom_gobj[side][k]) = self.field.distance_gradient(&c);
            } else {
                s.geom_dobj[side][k] = self.field.distance(&c);
            }
        }
        mean /= spheres.len() as f64;
        let r = spheres
            .iter()
            .map(|(c, r)| (c - mean).norm() + r)
            .fold(0.0, f64::max);
        s.hand_sphere[side] = (mean, r);
    }
}

/// Lap timer that does nothing when off.
struct Stopwatch(Option<Instant>);

impl Stopwatch {
    fn new(on: bool) -> Self {
        Stopwatch(on.then(Instant::now))
    }
    /// Nanoseconds since the last lap (0 when off).
    fn lap(&mut self) -> f64 {
        match &mut self.0 {
            Some(t) => {
                let now = Instant::now();
                let d = (now - *t).as_secs_f64() * 1e9;
                *t = now;
                d
            }
            None => 0.0,
        }
    }
}
