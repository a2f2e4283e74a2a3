//! The bimanual energy: the terms chained through both hands' Jacobians to the 62 pose
//! parameters (31 left, then 31 right).
use std::time::Instant;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::config::{EnergyConfig, FcForm, PenetrationModel, VewForm};
use super::point_grid::PointGrid;
use super::terms::contact::{self, ALL_SPAN, LEFT_SPAN, RIGHT_SPAN};
use super::terms::{self, joints, ContactGrad, Contacts, Span, NUM_CONTACTS};
use crate::hand::{field_depth, pair_distance, pieces_depth, Active, Bimanual, ConvexPiece, GeomShape, HandModel, HandPoint, HandPose, LinkFrames, Side, JOINT_OFFSET, NUM_JOINTS, NUM_LINKS, POSE_DIM};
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

/// Side of the cells of the object-point grid used to find object points near a hand
/// geom, metres.
const POINT_CELL: f64 = 0.015;

/// One bimanual grasp being optimised: both hand poses and, per hand, 4 indices into
/// that hand's [`HandModel::contact_candidates`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspState {
    /// The two hand poses.
    pub poses: Bimanual<HandPose>,
    /// Active contact candidates per hand.
    pub contacts: Bimanual<[usize; CONTACTS_PER_HAND]>,
    /// E_sp's controller log-gains s_i, one per active contact slot (left 0..4, right
    /// 4..8): gain k_i = base_gain · exp(s_i) (see [`crate::energy::SpringSettings`]).
    /// Start at 0; only E_sp reads them, so without it they stay 0.
    pub log_gains: [f64; NUM_CONTACTS],
}

impl GraspState {
    /// Both poses and contacts, log-gains 0.
    pub fn new(poses: Bimanual<HandPose>, contacts: Bimanual<[usize; CONTACTS_PER_HAND]>) -> Self {
        GraspState { poses, contacts, log_gains: [0.0; NUM_CONTACTS] }
    }

    /// The 62-vector `[left pose (31), right pose (31)]`.
    pub fn to_array(&self) -> [f64; GRASP_DIM] {
        let mut x = [0.0; GRASP_DIM];
        self.poses.left.write_to(&mut x[..POSE_DIM]);
        self.poses.right.write_to(&mut x[POSE_DIM..]);
        x
    }

    /// Replaces both poses from a 62-vector (contacts unchanged).
    pub fn set_from_array(&mut self, x: &[f64; GRASP_DIM]) {
        self.poses.left = HandPose::from_slice(&x[..POSE_DIM]).expect("31 numbers");
        self.poses.right = HandPose::from_slice(&x[POSE_DIM..]).expect("31 numbers");
    }

    /// The 70-vector the annealer steps: [`GraspState::to_array`], then the log-gains.
    pub fn to_state_array(&self) -> [f64; STATE_DIM] {
        let mut x = [0.0; STATE_DIM];
        x[..GRASP_DIM].copy_from_slice(&self.to_array());
        x[GRASP_DIM..].copy_from_slice(&self.log_gains);
        x
    }

    /// Replaces poses and log-gains from a 70-vector (contacts unchanged).
    pub fn set_from_state_array(&mut self, x: &[f64; STATE_DIM]) {
        self.set_from_array(x[..GRASP_DIM].try_into().expect("62 numbers"));
        self.log_gains.copy_from_slice(&x[GRASP_DIM..]);
    }
}

/// Every term's unweighted value and the weighted total (always returned).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyBreakdown {
    /// E_dis, metres (Σ |d| over the 8 contacts).
    pub dis: f64,
    /// E_fc (form of [`EnergyConfig::fc_form`]).
    pub fc: f64,
    /// E_vew (form of [`EnergyConfig::vew_form`]).
    pub vew: f64,
    /// E_pen, metres: object points inside either hand (plus hand points inside the
    /// object if [`EnergyConfig::hand_in_object`]).
    pub pen: f64,
    /// E_spen, metres: both hands' self-penetration.
    pub spen: f64,
    /// E_bimpen, metres: points of each hand inside the other, both ways.
    pub bimpen: f64,
    /// E_joint, radians: limit violation over 44 joints.
    pub joints: f64,
    /// E_sep, m².
    pub sep: f64,
    /// E_div.
    pub div: f64,
    /// E_gravity_support.
    pub gravity_support: f64,
    /// E_vertical_stability.
    pub vertical_stability: f64,
    /// E_uncer: Σ shape variance at the contacts (0 on exact shapes). Missing in older
    /// files: 0.
    #[serde(default)]
    pub uncer: f64,
    /// E_sp, SpringGrasp's spring-equilibrium energy (0 unless w_spring > 0). Missing in
    /// older files: 0.
    #[serde(default)]
    pub spring: f64,
    /// Σ w · E.
    pub total: f64,
}

impl EnergyBreakdown {
    /// Field names in the order of [`EnergyBreakdown::values`] (also the CSV column names).
    pub const NAMES: [&'static str; 14] =
        ["dis", "fc", "vew", "pen", "spen", "bimpen", "joints", "sep", "div", "gravity_support", "vertical_stability", "uncer", "spring", "total"];

    /// Every field, in the order of [`EnergyBreakdown::NAMES`].
    pub fn values(&self) -> [f64; 14] {
        [
            self.dis, self.fc, self.vew, self.pen, self.spen, self.bimpen, self.joints, self.sep, self.div,
            self.gravity_support, self.vertical_stability, self.uncer, self.spring, self.total,
        ]
    }

    /// Every field, mutably, in the order of [`EnergyBreakdown::NAMES`].
    pub fn values_mut(&mut self) -> [&mut f64; 14] {
        [
            &mut self.dis, &mut self.fc, &mut self.vew, &mut self.pen, &mut self.spen, &mut self.bimpen,
            &mut self.joints, &mut self.sep, &mut self.div, &mut self.gravity_support,
            &mut self.vertical_stability, &mut self.uncer, &mut self.spring, &mut self.total,
        ]
    }
}

/// Nanoseconds spent per stage, accumulated over evaluations while
/// [`EnergyScratch::profile`] is on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyProfile {
    /// Evaluations counted.
    pub evaluations: u64,
    /// Forward kinematics and geom placement of both hands.
    pub kinematics: f64,
    /// Object queries at the contacts, all contact terms, chaining them to the poses.
    pub contacts: f64,
    /// E_pen.
    pub pen: f64,
    /// E_spen.
    pub spen: f64,
    /// E_bimpen.
    pub bimpen: f64,
    /// E_joint.
    pub joints: f64,
    /// Object field queries of E_pen's primitive search (beyond the one at each geom's
    /// centre that every evaluation makes).
    pub pen_queries: u64,
    /// Geoms E_pen searched (within reach of the object).
    pub pen_geoms: u64,
    /// Of [`EnergyProfile::pen_geoms`], the boxes measured against the convex pieces.
    pub pen_boxes: u64,
}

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
    pub fn new(hands: Bimanual<&'a HandModel>, field: &'a F, surface: &[Point3<f64>], centre: Point3<f64>, config: EnergyConfig) -> Self {
        assert_eq!(hands.left.side(), Side::Left, "hands.left must be the left hand");
        assert_eq!(hands.right.side(), Side::Right, "hands.right must be the right hand");
        assert!(hands.left.geoms().len() <= 64 && hands.right.geoms().len() <= 64, "E_bimpen's geom masks hold at most 64 geoms per hand");
        if let Err(e) = config.validate() {
            panic!("invalid energy config: {e}");
        }
        let object_points = PointGrid::new(surface.iter().map(|p| p.coords).collect(), POINT_CELL);
        let n = config.hand_points;
        BimanualEnergy {
            hands,
            field,
            centre: centre.coords,
            object_points,
            hand_points: hands.map(|h| if n > 0 { h.surface_points(n) } else { Vec::new() }),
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
        Side::BOTH.into_iter().enumerate().filter(move |(_, side)| self.active.includes(*side))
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
            geom_sphere: self.hands.map(|h| vec![(V3::zeros(), 0.0); h.geoms().len()]),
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
    pub fn evaluate(&self, state: &GraspState, s: &mut EnergyScratch, grad: Option<&mut [f64; GRASP_DIM]>) -> EnergyBreakdown {
        self.evaluate_below(state, s, grad, f64::INFINITY).expect("no limit")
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
    pub fn evaluate_below(&self, state: &GraspState, s: &mut EnergyScratch, grad: Option<&mut [f64; GRASP_DIM]>, limit: f64) -> Option<EnergyBreakdown> {
        let want = grad.is_some();
        let w = self.config.weights;
        let mut b = EnergyBreakdown::default();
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

        // Contacts: E_dis, E_fc, E_vew, E_sep, E_div, E_gravity_support, E_vertical_stability.
        self.read_contacts(state, s);
        s.contact_grad.clear();
        let c = &s.contacts;
        let mut g = if want { Some(&mut s.contact_grad) } else { None };
        let eps = self.config.gram_regularization;
        let span = self.span();
        b.dis = contact::distance_over(c, span.clone(), w.w_dis, g.as_deref_mut());
        b.fc = match self.config.fc_form {
            FcForm::DexGraspNet => contact::force_closure_dexgraspnet_over(c, span.clone(), w.w_fc, g.as_deref_mut()),
            FcForm::LogCondition => contact::force_closure_log_condition_over(c, span.clone(), eps, w.w_fc, g.as_deref_mut()),
            FcForm::Convex => terms::convex_fc::convex_force_closure_energy(c, span.clone(), &self.config.convex_fc, w.w_fc, g.as_deref_mut()),
        };
        let p = match self.config.vew_form {
            VewForm::InverseSqrtDet => 0.5,
            VewForm::ProductPow => 0.05,
        };
        b.vew = contact::wrench_volume_over(c, span.clone(), p, eps, w.w_vew, g.as_deref_mut());
        if self.active == Active::Both {
            b.sep = contact::separation(c, self.config.separation_threshold, w.w_contact_sep, g.as_deref_mut());
            b.div = contact::diversity(c, self.config.div_alpha, self.config.div_beta, w.w_div, g.as_deref_mut());
        } else {
            b.div = contact::diversity_single(c, span.clone(), self.config.div_beta, w.w_div, g.as_deref_mut());
        }
        b.gravity_support = contact::gravity_support_over(c, span.clone(), self.config.gravity_threshold, w.w_gravity_support, g.as_deref_mut());
        if w.w_uncer > 0.0 {
            b.uncer = terms::uncertainty::uncertainty_over(c, span.clone(), &self.centre, self.field, w.w_uncer, g.as_deref_mut());
        }
        s.gain_grad = [0.0; NUM_CONTACTS];
        if w.w_spring > 0.0 {
            let gg = if want { Some(&mut s.gain_grad) } else { None };
            b.spring = terms::spring::spring_energy_over(c, span.clone(), &state.log_gains, &self.config.spring, w.w_spring, g.as_deref_mut(), gg);
        }
        b.vertical_stability = contact::vertical_stability_over(c, span, w.w_vertical_stability, g);
        // What the terms computed so far add up to, when the terms still to come cannot
        // lower the total (None: the evaluation runs to the end).
        let stoppable = limit < f64::INFINITY && w.w_pen >= 0.0 && w.w_spen >= 0.0 && w.w_bimpen >= 0.0 && w.w_joints >= 0.0;
        let contact_terms = stoppable.then(|| {
            w.w_dis * b.dis
                + w.w_fc * b.fc
                + w.w_vew * b.vew
                + w.w_contact_sep * b.sep
                + w.w_div * b.div
                + w.w_gravity_support * b.gravity_support
                + w.w_vertical_stability * b.vertical_stability
                + w.w_uncer * b.uncer
                + w.w_spring * b.spring
        });
        // The running total of the terms computed so far, checked against the limit after
        // each group (None: never stops).
        let mut so_far = contact_terms;
        if so_far.is_some_and(|e| e > limit) {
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

        let primitives = self.config.penetration == PenetrationModel::Primitives;
        // A fitted shape is no distance deep inside: its E_pen stays the object-points form.
        // E_pen may stop summing once it alone carries the total past the limit.
        let pen_stop = match contact_terms {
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
        so_far = so_far.map(|e| e + w.w_pen * b.pen);
        if so_far.is_some_and(|e| e > limit) {
            return None;
        }

        for (_, side) in self.sides() {
            if primitives {
                b.spen += self.self_overlap(side, s, w.w_spen, want, None);
                continue;
            }
            let mut tmp = [0.0; POSE_DIM];
            b.spen += self.hands[side].self_penetration(&s.frames[side], if want { Some(&mut tmp) } else { None });
            if want {
                for (a, t) in s.grad[side].iter_mut().zip(&tmp) {
                    *a += w.w_spen * t;
                }
            }
        }
        s.timings.spen += clock.lap();
        so_far = so_far.map(|e| e + w.w_spen * b.spen);
        if so_far.is_some_and(|e| e > limit) {
            return None;
        }

        if self.active == Active::Both {
            b.bimpen = if primitives { self.inter_hand_overlap(s, w.w_bimpen, want, None) } else { self.inter_hand(s, w.w_bimpen, want) };
        }
        s.timings.bimpen += clock.lap();

        for (_, side) in self.sides() {
            let g = if want { Some(&mut s.grad[side][JOINT_OFFSET..]) } else { None };
            b.joints += joints::joint_limits(&state.poses[side].joints, &self.ranges[side], w.w_joints, g);
        }
        s.timings.joints += clock.lap();
        if s.profile {
            s.timings.evaluations += 1;
        }

        b.total = w.w_dis * b.dis
            + w.w_fc * b.fc
            + w.w_vew * b.vew
            + w.w_pen * b.pen
            + w.w_spen * b.spen
            + w.w_bimpen * b.bimpen
            + w.w_joints * b.joints
            + w.w_contact_sep * b.sep
            + w.w_div * b.div
            + w.w_gravity_support * b.gravity_support
            + w.w_vertical_stability * b.vertical_stability
            + w.w_uncer * b.uncer
            + w.w_spring * b.spring;
        if let Some(out) = grad {
            out[..POSE_DIM].copy_from_slice(&s.grad.left);
            out[POSE_DIM..].copy_from_slice(&s.grad.right);
        }
        Some(b)
    }

    /// The deepest hand–object, self and inter-hand penetrations of `state` on the collision
    /// primitives, metres (0 when apart), whatever [`EnergyConfig::penetration`] says: what
    /// the simulator's penetration check measures, for comparing the two.
    pub fn deepest_penetrations(&self, state: &GraspState, s: &mut EnergyScratch) -> Depths {
        let mut out = Depths::default();
        self.place_hands(state, s);
        self.object_depths(s, 0.0, false, Some(&mut out.hand_object), f64::INFINITY);
        for (_, side) in self.sides() {
            self.self_overlap(side, s, 0.0, false, Some(&mut out.self_collision));
        }
        if self.active == Active::Both {
            self.inter_hand_overlap(s, 0.0, false, Some(&mut out.inter_hand));
        }
        out
    }

    /// E_pen on the primitives: Σ over the geoms of both hands of their depth in the object
    /// ([`field_depth`]: r − d at the deepest core point), geoms whose bounding sphere
    /// cannot reach the object skipped. ∂E/∂x = −∇d(p*)ᵀ J(p*) at the deepest point p*
    /// (fixed on the link; the envelope theorem drops the search). With
    /// [`EnergyConfig::hand_in_object`] the hand's surface points inside the object are
    /// added as in the released form (that is where the uncertain margin of a fitted shape
    /// acts). `deepest` collects the largest primitive depth (and skips the points).
    /// Returns the sum and whether it is complete: the sum stops, partial, once it exceeds
    /// `stop_above`.
    fn object_depths(&self, s: &mut EnergyScratch, w: f64, want: bool, mut deepest: Option<&mut f64>, stop_above: f64) -> (f64, bool) {
        let slack = self.field.cull_margin() + CULL_EPS;
        let queries = std::cell::Cell::new(0u64);
        let field = |p: &V3| {
            queries.set(queries.get() + 1);
            self.field.distance_gradient(p)
        };
        let (mut geoms, mut boxes) = (0u64, 0u64);
        let mut e = 0.0;
        for (_, side) in self.sides() {
            let hand = self.hands[side];
            for (k, geom) in hand.geoms().iter().enumerate() {
                let (_, r) = s.geom_sphere[side][k];
                if s.geom_dobj[side][k] - r > slack {
                    continue;
                }
                let placed = hand.placed_geom(&s.frames[side], k);
                let exact_box = matches!(geom.shape, GeomShape::Box { .. }) && !self.pieces.is_empty();
                geoms += 1;
                boxes += exact_box as u64;
                let hit = if exact_box {
                    // A box within reach of the object is measured against the pieces
                    // exactly: a face slicing a thin piece overlaps it far more than its
                    // deepest point in the grid says, and the grid's search can miss it.
                    pieces_depth(&placed, self.pieces)
                } else {
                    let centre = if self.field.metric_inside() { (s.geom_dobj[side][k], s.geom_gobj[side][k]) } else { self.field.distance_gradient(&placed.centre) };
                    field_depth(&placed, centre, &field, 0.0, slack)
                };
                let Some(hit) = hit else { continue };
                if hit.depth <= 0.0 {
                    continue;
                }
                e += hit.depth;
                if e > stop_above {
                    return (e, false);
                }
                if let Some(m) = deepest.as_deref_mut() {
                    *m = m.max(hit.depth);
                }
                if want {
                    hand.accumulate_point_gradient(&s.frames[side], geom.link, &hit.point, &(-w * hit.gradient), &mut s.grad[side]);
                }
            }
            if self.config.hand_in_object && deepest.is_none() {
                e += self.hand_in_object(side, s, w, want);
            }
        }
        if s.profile {
            s.timings.pen_queries += queries.get();
            s.timings.pen_geoms += geoms;
            s.timings.pen_boxes += boxes;
        }
        (e, true)
    }

    /// E_spen on the primitives for one hand: Σ max(0, −distance) over the geom pairs MuJoCo
    /// collides within the hand ([`HandModel::self_pairs`]).
    fn self_overlap(&self, side: Side, s: &mut EnergyScratch, w: f64, want: bool, deepest: Option<&mut f64>) -> f64 {
        let hand = self.hands[side];
        let spheres = &s.geom_sphere[side];
        let mut e = 0.0;
        let mut worst = 0.0f64;
        for &[a, b] in hand.self_pairs() {
            let ((ca, ra), (cb, rb)) = (spheres[a], spheres[b]);
            let lim = ra + rb + CULL_EPS;
            if (ca - cb).norm_squared() >= lim * lim {
                continue;
            }
            let frames = &s.frames[side];
            let Some(c) = pair_distance(&hand.placed_geom(frames, a), &hand.placed_geom(frames, b), 0.0) else { continue };
            e -= c.distance;
            worst = worst.max(-c.distance);
            if want {
                let geoms = hand.geoms();
                hand.accumulate_point_gradient(&s.frames[side], geoms[a].link, &c.point_a, &(w * c.normal), &mut s.grad[side]);
                hand.accumulate_point_gradient(&s.frames[side], geoms[b].link, &c.point_b, &(-w * c.normal), &mut s.grad[side]);
            }
        }
        if let Some(m) = deepest {
            *m = m.max(worst);
        }
        e
    }

    /// E_bimpen on the primitives: Σ max(0, margin − distance) over all left × right geom
    /// pairs (the palms included), both poses get gradients.
    fn inter_hand_overlap(&self, s: &mut EnergyScratch, w: f64, want: bool, deepest: Option<&mut f64>) -> f64 {
        let margin = self.config.bimpen_margin;
        let ((cl, rl), (cr, rr)) = (s.hand_sphere.left, s.hand_sphere.right);
        if (cl - cr).norm() > rl + rr + margin + CULL_EPS {
            return 0.0;
        }
        let (left, right) = (self.hands.left, self.hands.right);
        // The right geoms that can reach the left hand's sphere at all (in order, so the
        // sum is the same as over all of them).
        let mut near = [0usize; 64];
        let mut n_near = 0;
        for (b, (cb, rb)) in s.geom_sphere.right.iter().enumerate() {
            if (cb - cl).norm() <= rb + rl + margin + CULL_EPS {
                near[n_near] = b;
                n_near += 1;
            }
        }
        let mut e = 0.0;
        let mut worst = 0.0f64;
        for a in 0..left.geoms().len() {
            let (ca, ra) = s.geom_sphere.left[a];
            if (ca - cr).norm() > ra + rr + margin + CULL_EPS {
                continue;
            }
            for &b in &near[..n_near] {
                let (cb, rb) = s.geom_sphere.right[b];
                let lim = ra + rb + margin + CULL_EPS;
                if (ca - cb).norm_squared() >= lim * lim {
                    continue;
                }
                let pa = left.placed_geom(&s.frames.left, a);
                let pb = right.placed_geom(&s.frames.right, b);
                let Some(c) = pair_distance(&pa, &pb, margin) else { continue };
                e += margin - c.distance;
                worst = worst.max(-c.distance);
                if want {
                    left.accumulate_point_gradient(&s.frames.left, left.geoms()[a].link, &c.point_a, &(w * c.normal), &mut s.grad.left);
                    right.accumulate_point_gradient(&s.frames.right, right.geoms()[b].link, &c.point_b, &(-w * c.normal), &mut s.grad.right);
                }
            }
        }
        if let Some(m) = deepest {
            *m = m.max(worst);
        }
        e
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
        let far = self.field.cull_margin() + CULL_EPS + self.config.uncertain_margin.max(0.0) * self.field.distance_std_bound();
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
        let r = spheres.iter().map(|(c, r)| (c - mean).norm() + r).fold(0.0, f64::max);
        s.hand_sphere[side] = (mean, r);
    }

    /// Fills `s.contacts` from the active candidates.
    fn read_contacts(&self, state: &GraspState, s: &mut EnergyScratch) {
        for (h, side) in self.sides() {
            let cands = self.hands[side].contact_candidates();
            for (k, &idx) in state.contacts[side].iter().enumerate() {
                let cp = &cands[idx];
                let world = s.frames[side].point(cp.link, &cp.position);
                let f = self.field.sample(&world);
                let i = h * CONTACTS_PER_HAND + k;
                s.contacts.x[i] = world - self.centre;
                s.contacts.n[i] = f.normal;
                s.contacts.d[i] = f.distance;
                s.contacts.g[i] = f.gradient;
            }
        }
    }

    /// Chains the contact gradient (positions, and normals through ∂n/∂x when the
    /// field gives it) to the poses.
    fn chain_contacts(&self, state: &GraspState, s: &mut EnergyScratch) {
        for (h, side) in self.sides() {
            let hand = self.hands[side];
            let cands = hand.contact_candidates();
            for (k, &idx) in state.contacts[side].iter().enumerate() {
                let i = h * CONTACTS_PER_HAND + k;
                let world = s.contacts.x[i] + self.centre;
                let mut gx = s.contact_grad.x[i];
                let gn = s.contact_grad.n[i];
                if gn != V3::zeros() {
                    if let Some(j) = self.field.sample(&world).normal_jacobian {
                        gx += j.transpose() * gn;
                    }
                }
                hand.accumulate_point_gradient(&s.frames[side], cands[idx].link, &world, &gx, &mut s.grad[side]);
            }
        }
    }

    /// E_pen: Σ max(0, −d_hand(p)) over object surface points p inside either hand.
    /// Per geom: skip it if it cannot reach the object surface (|d_obj| at its centre
    /// beyond its bounding radius, or for a capsule at its centre and both segment ends
    /// beyond radius + half length/2, by the 1-Lipschitz bound plus the field's margin);
    /// otherwise test the object points in its bounding sphere against that geom alone.
    /// A point's depth is the largest over the geoms that contain it (the hand is their
    /// union). Optionally adds hand surface points inside the object.
    fn penetration(&self, s: &mut EnergyScratch, w: f64, want: bool) -> f64 {
        let mut e = 0.0;
        let margin = self.field.cull_margin() + CULL_EPS;
        let pts = self.object_points.points();
        for (_, side) in self.sides() {
            let hand = self.hands[side];
            s.generation = s.generation.wrapping_add(1);
            if s.generation == 0 {
                s.stamp.fill(0);
                s.generation = 1;
            }
            s.candidates.clear();
            let frames = &s.frames[side];
            let (stamp, cand, gen) = (&mut s.stamp, &mut s.candidates, s.generation);
            let (best_d, best_g, best_n) = (&mut s.best_d, &mut s.best_geom, &mut s.best_grad);
            for (k, geom) in hand.geoms().iter().enumerate() {
                let (c, r) = s.geom_sphere[side][k];
                let dc = s.geom_dobj[side][k].abs();
                if dc > r + margin {
                    continue;
                }
                let rot = frames.rotation(geom.link) * geom.rot;
                // Candidates: the object points in the cells overlapping the geom's world
                // box, kept if a cheap exact inside test passes; then the full distance.
                let mut visit = |i: usize, p: &V3| {
                    let (d, g) = hand.geom_signed_distance(frames, k, p);
                    if d >= 0.0 {
                        return;
                    }
                    if stamp[i] != gen {
                        stamp[i] = gen;
                        cand.push(i as u32);
                    } else if d >= best_d[i] {
                        return;
                    }
                    best_d[i] = d;
                    best_g[i] = k as u32;
                    best_n[i] = g;
                };
                match geom.shape {
                    GeomShape::Capsule { radius, half_length } => {
                        let u: V3 = rot.column(2).into_owned();
                        let reach = radius + 0.5 * half_length + margin;
                        if dc > reach && self.field.distance(&(c + u * half_length)).abs() > reach && self.field.distance(&(c - u * half_length)).abs() > reach {
                            continue;
                        }
                        let ext = u.abs() * half_length + V3::repeat(radius);
                        let r2 = radius * radius;
                        self.object_points.for_each_in_box(&(c - ext), &(c + ext), |i, p| {
                            let v = p - c;
                            let t = u.dot(&v).clamp(-half_length, half_length);
                            if (v - u * t).norm_squared() < r2 {
                                visit(i, p);
                            }
                        });
                    }
                    GeomShape::Box { half } => {
                        let ext = rot.abs() * half;
                        self.object_points.for_each_in_box(&(c - ext), &(c + ext), |i, p| {
                            let l = rot.tr_mul(&(p - c));
                            if l.x.abs() < half.x && l.y.abs() < half.y && l.z.abs() < half.z {
                                visit(i, p);
                            }
                        });
                    }
                    GeomShape::Sphere { radius } => {
                        let r2 = radius * radius;
                        self.object_points.for_each_in_box(&(c - V3::repeat(radius)), &(c + V3::repeat(radius)), |i, p| {
                            if (p - c).norm_squared() < r2 {
                                visit(i, p);
                            }
                        });
                    }
                }
            }
            for &i in s.candidates.iter() {
                let i = i as usize;
                e -= s.best_d[i];
                if want {
                    // E = −d(p) with p fixed in the world: ∂E/∂x = +(∇d)ᵀ J_link(p).
                    let link = hand.geoms()[s.best_geom[i] as usize].link;
                    hand.accumulate_point_gradient(frames, link, &pts[i], &(s.best_grad[i] * w), &mut s.grad[side]);
                }
            }
            if self.config.hand_in_object {
                e += self.hand_in_object(side, s, w, want);
            }
        }
        e
    }

    /// Σ max(0, −d_obj(p)) over the hand's surface points, skipping links none of whose
    /// geoms reaches into the object. With the uncertain margin k > 0
    /// ([`EnergyConfig::uncertain_margin`]) d_obj is the conservative d − k·σ, gradient
    /// ∇d − k∇σ, and the culling widens by k times the field's bound on σ (the geom test
    /// is a Lipschitz bound on d; d − kσ ≥ d − k·σ_max).
    fn hand_in_object(&self, side: Side, s: &mut EnergyScratch, w: f64, want: bool) -> f64 {
        let hand = self.hands[side];
        let k = self.config.uncertain_margin;
        let mut margin = self.field.cull_margin() + CULL_EPS;
        let mut seen_std = 0.0;
        if k > 0.0 {
            margin += k * self.field.distance_std_bound();
            seen_std = self.field.observed_std();
        }
        let mut e = 0.0;
        for hp in &self.hand_points[side] {
            let near = hand.geoms().iter().enumerate().any(|(k, g)| g.link == hp.link && s.geom_dobj[side][k] <= s.geom_sphere[side][k].1 + margin);
            if !near {
                continue;
            }
            let p = s.frames[side].point(hp.link, &hp.position);
            let (mut d, mut grad) = self.field.distance_gradient(&p);
            if k > 0.0 {
                if let Some((sd, gsd)) = self.field.distance_std_gradient(&p) {
                    let excess = sd - seen_std;
                    if excess > 0.0 {
                        d -= k * excess;
                        grad -= gsd * k;
                    }
                }
            }
            if d < 0.0 {
                e -= d;
                if want {
                    hand.accumulate_point_gradient(&s.frames[side], hp.link, &p, &(-w * grad), &mut s.grad[side]);
                }
            }
        }
        e
    }

    /// E_bimpen: Σ max(0, margin − d_B(p)) over surface points p of hand A against hand
    /// B, for (A, B) = (left, right) and (right, left). Both poses get gradients: p
    /// moves with A, the distance field with B.
    fn inter_hand(&self, s: &mut EnergyScratch, w: f64, want: bool) -> f64 {
        let margin = self.config.bimpen_margin;
        let ((cl, rl), (cr, rr)) = (s.hand_sphere.left, s.hand_sphere.right);
        if (cl - cr).norm() > rl + rr + margin + CULL_EPS {
            return 0.0;
        }
        let mut e = 0.0;
        for a in Side::BOTH {
            let bs = a.other();
            let (hand_a, hand_b) = (self.hands[a], self.hands[bs]);
            let (cb, rb) = s.hand_sphere[bs];
            let reach = rb + margin + CULL_EPS;
            // Per link of A: the geoms of B whose bounding spheres meet one of its geoms'.
            let mut near = [0u64; NUM_LINKS];
            for (ga, &(ca, ra)) in hand_a.geoms().iter().zip(&s.geom_sphere[a]) {
                for (kb, &(c, r)) in s.geom_sphere[bs].iter().enumerate() {
                    let lim = ra + r + margin + CULL_EPS;
                    if (ca - c).norm_squared() < lim * lim {
                        near[ga.link] |= 1 << kb;
                    }
                }
            }
            for hp in self.hand_points[a].iter() {
                let mut mask = near[hp.link];
                if mask == 0 {
                    continue;
                }
                let p = s.frames[a].point(hp.link, &hp.position);
                if (p - cb).norm_squared() >= reach * reach {
                    continue;
                }
                // Distance to the union of the candidate geoms of B (the others are
                // farther than the margin: p lies inside one of A's bounding spheres).
                let (mut best, mut best_k, mut best_g) = (margin, usize::MAX, V3::zeros());
                while mask != 0 {
                    let kb = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let (c, r) = s.geom_sphere[bs][kb];
                    let lim = best + r;
                    if lim <= 0.0 || (p - c).norm_squared() >= lim * lim {
                        continue;
                    }
                    let (d, g) = hand_b.geom_signed_distance(&s.frames[bs], kb, &p);
                    if d < best {
                        (best, best_k, best_g) = (d, kb, g);
                    }
                }
                if best_k == usize::MAX {
                    continue;
                }
                e += margin - best;
                if want {
                    hand_a.accumulate_point_gradient(&s.frames[a], hp.link, &p, &(-w * best_g), &mut s.grad[a]);
                    let link_b = hand_b.geoms()[best_k].link;
                    hand_b.accumulate_point_gradient(&s.frames[bs], link_b, &p, &(w * best_g), &mut s.grad[bs]);
                }
            }
        }
        e
    }
}

/// Deepest penetrations of one grasp on the collision primitives, metres (0 when apart):
/// [`BimanualEnergy::deepest_penetrations`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Depths {
    /// Deepest hand geom in the object.
    pub hand_object: f64,
    /// Deepest overlap of two geoms of one hand that MuJoCo collides.
    pub self_collision: f64,
    /// Deepest overlap of a left and a right geom.
    pub inter_hand: f64,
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
