//! The optimiser stage: initialisation ([`Initializer`], BimanGrasp's mirrored
//! convex-hull placement) and the annealer ([`Annealer`], [`run`]), wired for one object
//! by [`optimize_object`], and per named variant by [`optimize_variant`] (what a CLI
//! calls): the energy variants run [`optimize_object`]; `left` / `right` optimise one hand
//! under the single-hand energy with the other parked at [`parked_pose`]; `uni2bim` joins
//! a `left` and a `right` run grasp by grasp and evaluates each pair once as a bimanual
//! grasp.
//!
//! Determinism: grasp `i` of object `name` with seed `s` draws everything (initial pose,
//! contacts, re-draws, Metropolis decisions) from its own ChaCha8 stream seeded by
//! SHA-256 of (`s`, `name`, `i`) ([`grasp_rng`]), and no state is shared between grasps,
//! so results are bit-identical for any thread count and for any batch size (grasp `i`
//! is the same in a batch of 8 and of 64). Single-hand runs use their own streams (the
//! same function with the hand), shared by `left` / `right` and the halves of `uni2bim`.
//!
//! E_vew's form matters for the search: with the proposal's slide form (det GGᵀ)^(−1/2)
//! (`vew_form: inverse_sqrt_det`) the annealer rejects almost every proposal while the
//! hands are far and they never reach the object; the release's (Πσ)^(−1/10), the default,
//! does (docs/performance.md).
mod anneal;
pub mod closing;
mod init;

/// The object as the optimiser plans on it, re-exported from [`crate::object`] where it lives.
pub use crate::object::PlanningObject;
/// The optimiser's settings, as the grasp record stores them ([`crate::run::record`]).
pub use crate::run::record::{
    ContactRedraw, HistoryRow, OptimizeSettings, Schedule, SqueezeDesign, DEFAULT_ITERS,
};
pub use anneal::{
    accept_or_reject, mean_breakdown, rejection_limit, run, Annealer, Candidate, Chain,
    GraspProblem, Observer, Progress, ReportIterations,
};
pub use init::{
    InitError, Initializer, CONE_HALF_ANGLE, HULL_INFLATION, JOINT_JITTER, SIDE_MARGIN,
    WRIST_DISTANCE,
};

use std::time::Instant;

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

use crate::energy::{
    BimanualEnergy, EnergyConfig, GraspState, ObjectGeometry, Variant, CONTACTS_PER_HAND,
};
use crate::hand::{Active, Bimanual, ConvexPiece, HandModel, HandPose, Side, NUM_JOINTS};
use crate::object::{ObjectField, ObjectModel, SdfGrid};
use crate::run::record::{GraspRecord, OptimizeResult, OptimizeTimings};

/// Errors of [`optimize_object`].
#[derive(Debug, thiserror::Error)]
pub enum OptimizeError {
    /// Settings out of range.
    #[error("invalid optimiser settings: {0}")]
    Settings(String),
    /// The initialiser could not be built.
    #[error(transparent)]
    Init(#[from] InitError),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
    /// The object shape the energy reads could not be built (e.g. its convex pieces).
    #[error(transparent)]
    Object(#[from] crate::object::ObjectError),
}

/// The random stream of grasp `index` of `object` under `seed` for a run over the hands
/// in `active`: ChaCha8 seeded with SHA-256(tag ‖ seed ‖ len(object) ‖ object ‖ index),
/// integers little-endian, the tag `dualgrasp/optimize` for both hands and
/// `dualgrasp/optimize/left` or `.../right` for one. The `left` variant and the left run
/// of `uni2bim` share a stream, so with the same seed they give the same left hands.
pub fn grasp_rng(seed: u64, object: &str, index: usize, active: Active) -> ChaCha8Rng {
    let tag: &[u8] = match active {
        Active::Both => b"dualgrasp/optimize",
        Active::Left => b"dualgrasp/optimize/left",
        Active::Right => b"dualgrasp/optimize/right",
    };
    tagged_rng(tag, seed, object, index)
}

/// The stream of item `index` of `object` under `seed` for the purpose named by `tag`:
/// ChaCha8 seeded with SHA-256(tag ‖ seed ‖ len(object) ‖ object ‖ index), integers
/// little-endian. [`grasp_rng`], the polish and the diffusion sampler's noise each use
/// their own tag.
pub fn tagged_rng(tag: &[u8], seed: u64, object: &str, index: usize) -> ChaCha8Rng {
    let mut h = Sha256::new();
    h.update(tag);
    h.update(seed.to_le_bytes());
    h.update((object.len() as u64).to_le_bytes());
    h.update(object.as_bytes());
    h.update((index as u64).to_le_bytes());
    ChaCha8Rng::from_seed(h.finalize().into())
}

/// Distance of a parked hand's palm from the object centre, metres.
pub const PARK_DISTANCE: f64 = 2.0;

/// Where the hand left out of a single-hand grasp is put: palm at x = −2 m (left) or
/// +2 m (right), identity rotation, joints at 0 clamped into their ranges. Every point
/// of the hand is then more than 1.5 m from the object centre (the hand is under 0.5 m
/// long), far outside any object and any contact of the other hand.
pub fn parked_pose(hand: &HandModel) -> HandPose {
    let x = match hand.side() {
        Side::Left => -PARK_DISTANCE,
        Side::Right => PARK_DISTANCE,
    };
    let ranges = hand.joint_ranges();
    let mut joints = [0.0f64; NUM_JOINTS];
    for (q, r) in joints.iter_mut().zip(ranges) {
        *q = q.clamp(r[0], r[1]);
    }
    HandPose::from_rotation(
        nalgebra::Vector3::new(x, 0.0, 0.0),
        &nalgebra::Matrix3::identity(),
        joints,
    )
}

/// [`PlanningObject`] from a mesh model: here rather than in [`crate::object`] because it
/// reads the energy's config (which object geometry the energy collides with).
impl<'a> PlanningObject<'a, SdfGrid> {
    /// The mesh model's hull and surface samples, and the grid `config` asks for
    /// ([`EnergyConfig::object_geometry`]): the union of the convex pieces the simulator
    /// collides (built on first use), or the mesh's own grid.
    pub fn from_model(
        object: &'a ObjectModel,
        config: &EnergyConfig,
    ) -> Result<Self, OptimizeError> {
        let (field, pieces) = match config.object_geometry {
            ObjectGeometry::ConvexPieces => {
                let pieces = object
                    .convex()?
                    .pieces
                    .iter()
                    .filter_map(|m| ConvexPiece::new(&m.vertices))
                    .collect();
                (object.collision_sdf()?, pieces)
            }
            ObjectGeometry::Mesh => (&object.sdf, Vec::new()),
        };
        let surface = object.surface.iter().map(|s| s.position).collect();
        Ok(PlanningObject {
            name: &object.name,
            hull: &object.mesh,
            field,
            surface,
            pieces,
        })
    }
}

/// Optimises `settings.batch` bimanual grasps of `object` (world = object frame, centred:
/// contact positions in E_fc etc. are taken relative to the origin) with both hands
/// (`hands.left` the left hand) under `energy_config`, calling `observer` every
/// `record_every` iterations. Runs on a local rayon pool of `settings.threads` threads.
pub fn optimize_object(
    object: &ObjectModel,
    hands: Bimanual<&HandModel>,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    let pool = check_and_pool(energy_config, settings)?;
    let planning = PlanningObject::from_model(object, energy_config)?;
    let run = run_batch(
        &planning,
        hands,
        energy_config,
        settings,
        Active::Both,
        &pool,
        observer,
    )?;
    Ok(with_closing(
        run.into_result(&object.name, None, settings),
        &planning,
        hands,
    ))
}

/// Optimises `settings.batch` grasps of `object` for `variant`, with the weights of
/// `energy_config` (a CLI passes `variant.config()` or a user's file):
///
/// - `baseline`, `sep`, `gravity`, `all`: the bimanual [`optimize_object`].
/// - `left`, `right`: only that hand is optimised, under the single-hand energy
///   ([`BimanualEnergy::with_active`]); the other hand is put at [`parked_pose`] and
///   never moves (its pose in the records is that pose, its contacts the initial draw).
///   Grasp `i` starts from the same placement draw as a bimanual grasp would, but on the
///   side's own stream ([`grasp_rng`]). Records carry `hands: left|right` and the
///   single-hand energy.
/// - `uni2bim`: a `left` and a `right` run (same seed, their own streams, so each equals
///   the corresponding single-hand variant), then grasp `i` = left hand (pose and
///   contacts) of left grasp `i` + right hand of right grasp `i`, evaluated once as one
///   bimanual grasp under the full energy (no further optimisation). `initial_energy`
///   is the full energy of the two initial hands put together, `acceptance` the mean of
///   the two runs'. The history rows add the two runs' batch means term by term (and
///   their best totals; acceptance is their mean); the observer sees the two runs one
///   after the other as one run of 2·iters iterations.
pub fn optimize_variant(
    object: &ObjectModel,
    hands: Bimanual<&HandModel>,
    variant: Variant,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    optimize_variant_on(
        &PlanningObject::from_model(object, energy_config)?,
        hands,
        variant,
        energy_config,
        settings,
        observer,
    )
}

/// [`optimize_variant`] on any object field (e.g. a shape fitted to a partial view).
pub fn optimize_variant_on<F: ObjectField>(
    object: &PlanningObject<F>,
    hands: Bimanual<&HandModel>,
    variant: Variant,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    Ok(with_closing(
        anneal_variant(object, hands, variant, energy_config, settings, observer)?,
        object,
        hands,
    ))
}

/// Every grasp of `result` with its own pregrasp and squeeze ([`closing::design_clear`], the
/// squeeze of `result.settings.squeeze`), against the field and pieces the optimiser
/// planned on.
pub fn with_closing<F: ObjectField>(
    mut result: OptimizeResult,
    object: &PlanningObject<F>,
    hands: Bimanual<&HandModel>,
) -> OptimizeResult {
    let energy = |active| {
        BimanualEnergy::new(
            hands,
            object.field,
            &object.surface,
            Point3::origin(),
            EnergyConfig::default(),
        )
        .with_pieces(&object.pieces)
        .with_active(active)
    };
    let squeeze = result.settings.squeeze;
    let mut energies: Vec<(Active, BimanualEnergy<'_, F>)> = Vec::new();
    for g in &mut result.grasps {
        let Ok(poses) = g.poses() else {
            continue;
        };
        if !energies.iter().any(|(a, _)| *a == g.hands) {
            energies.push((g.hands, energy(g.hands)));
        }
        let e = &energies
            .iter()
            .find(|(a, _)| *a == g.hands)
            .expect("just added")
            .1;
        let mut scratch = e.scratch();
        g.closing = Some(closing::design_clear(
            e,
            object.field,
            &GraspState::new(poses, g.contacts),
            g.hands,
            squeeze,
            &mut scratch,
        ));
    }
    result
}

/// The grasps of [`optimize_variant_on`] before their pregrasp and squeeze are designed.
fn anneal_variant<F: ObjectField>(
    object: &PlanningObject<F>,
    hands: Bimanual<&HandModel>,
    variant: Variant,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    let pool = check_and_pool(energy_config, settings)?;
    let single = |side: Side, observer: &mut dyn Observer| {
        run_batch(
            object,
            hands,
            energy_config,
            settings,
            Active::only(side),
            &pool,
            observer,
        )
    };
    match variant {
        Variant::Baseline | Variant::Sep | Variant::Gravity | Variant::All | Variant::Stability | Variant::Convex | Variant::Spring | Variant::Uncer | Variant::WrenchQp => {
            let run = run_batch(object, hands, energy_config, settings, Active::Both, &pool, observer)?;
            Ok(run.into_result(object.name, Some(variant), settings))
        }
        Variant::Diffusion => Err(OptimizeError::Settings("the diffusion variant samples from a trained model: run it with `pipeline run --variants diffusion` (its model: --diffusion-model)".into())),
        Variant::Left => Ok(single(Side::Left, observer)?.into_result(object.name, Some(variant), settings)),
        Variant::Right => Ok(single(Side::Right, observer)?.into_result(object.name, Some(variant), settings)),
        Variant::Uni2bim => {
            let iters = settings.iters;
            let left = single(Side::Left, &mut Offset { inner: &mut *observer, offset: 0, iters })?;
            let right = single(Side::Right, &mut Offset { inner: &mut *observer, offset: iters, iters })?;
            let t0 = Instant::now();
            let energy = BimanualEnergy::new(hands, object.field, &object.surface, Point3::origin(), energy_config.clone()).with_pieces(&object.pieces);
            let mut scratch = energy.scratch();
            let join = |l: &GraspState, r: &GraspState| {
                let mut log_gains = l.log_gains;
                log_gains[CONTACTS_PER_HAND..].copy_from_slice(&r.log_gains[CONTACTS_PER_HAND..]);
                GraspState { poses: Bimanual::new(l.poses.left, r.poses.right), contacts: Bimanual::new(l.contacts.left, r.contacts.right), log_gains }
            };
            let mut grasps = Vec::with_capacity(settings.batch);
            for (i, ((lc, li), (rc, ri))) in left.chains.iter().zip(&left.initial).zip(right.chains.iter().zip(&right.initial)).enumerate() {
                let state = join(&lc.current.state, &rc.current.state);
                let energy_now = energy.evaluate(&state, &mut scratch, None);
                let initial_energy = energy.evaluate(&join(li, ri), &mut scratch, None);
                grasps.push(GraspRecord {
                    index: i,
                    left: state.poses.left.to_vec(),
                    right: state.poses.right.to_vec(),
                    contacts: state.contacts,
                    energy: energy_now,
                    initial_energy,
                    acceptance: 0.5 * (acceptance(lc, iters) + acceptance(rc, iters)),
                    hands: Active::Both,
                    log_gains: state.log_gains,
                    closing: None,
                });
            }
            let history = left
                .history
                .iter()
                .zip(&right.history)
                .map(|(l, r)| {
                    let mut mean = l.mean;
                    for (m, v) in mean.values_mut().into_iter().zip(r.mean.values()) {
                        *m += v;
                    }
                    HistoryRow { acceptance: 0.5 * (l.acceptance + r.acceptance), best_total: l.best_total + r.best_total, mean, ..*l }
                })
                .collect();
            let setup_seconds = left.timings.setup_seconds + right.timings.setup_seconds + t0.elapsed().as_secs_f64();
            let anneal_seconds = left.timings.anneal_seconds + right.timings.anneal_seconds;
            Ok(OptimizeResult {
                object: object.name.to_string(),
                source: None,
                variant: Some(variant),
                settings: settings.clone(),
                grasps,
                history,
                timings: OptimizeTimings { setup_seconds, anneal_seconds, grasps_per_second: settings.batch as f64 / anneal_seconds.max(1e-12) },
                sampled: None,
            })
        }
    }
}

/// Reports an inner run's progress shifted by `offset` iterations, out of `2·iters`.
struct Offset<'a> {
    inner: &'a mut dyn Observer,
    offset: u32,
    iters: u32,
}

impl Observer for Offset<'_> {
    fn observe(&mut self, p: &Progress) {
        self.inner.observe(&Progress {
            iteration: p.iteration + self.offset,
            iters: 2 * self.iters,
            ..*p
        });
    }
}

fn acceptance(c: &Chain, iters: u32) -> f64 {
    if iters > 0 {
        c.accepted as f64 / iters as f64
    } else {
        0.0
    }
}

/// Checks the settings and the config, builds the pool.
fn check_and_pool(
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
) -> Result<rayon::ThreadPool, OptimizeError> {
    if settings.batch == 0 {
        return Err(OptimizeError::Settings("batch must be at least 1".into()));
    }
    if let Err(e) = energy_config.validate() {
        return Err(OptimizeError::Settings(format!("energy config: {e}")));
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if settings.threads > 0 {
        builder = builder.num_threads(settings.threads);
    }
    Ok(builder.build()?)
}

/// One annealing run over the hands in `active`.
struct BatchRun {
    active: Active,
    chains: Vec<Chain>,
    initial: Vec<GraspState>,
    history: Vec<HistoryRow>,
    timings: OptimizeTimings,
}

impl BatchRun {
    fn into_result(
        self,
        object: &str,
        variant: Option<Variant>,
        settings: &OptimizeSettings,
    ) -> OptimizeResult {
        let grasps = self
            .chains
            .iter()
            .enumerate()
            .map(|(index, c)| GraspRecord {
                index,
                left: c.current.state.poses.left.to_vec(),
                right: c.current.state.poses.right.to_vec(),
                contacts: c.current.state.contacts,
                energy: c.current.energy,
                initial_energy: c.initial,
                acceptance: acceptance(c, settings.iters),
                hands: self.active,
                log_gains: c.current.state.log_gains,
                closing: None,
            })
            .collect();
        OptimizeResult {
            object: object.to_string(),
            source: None,
            variant,
            settings: settings.clone(),
            grasps,
            history: self.history,
            timings: self.timings,
            sampled: None,
        }
    }
}

fn run_batch<F: ObjectField>(
    object: &PlanningObject<F>,
    hands: Bimanual<&HandModel>,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    active: Active,
    pool: &rayon::ThreadPool,
    observer: &mut dyn Observer,
) -> Result<BatchRun, OptimizeError> {
    let t0 = Instant::now();
    let init = Initializer::new(object.hull, object.name, hands)?;
    let energy = BimanualEnergy::new(
        hands,
        object.field,
        &object.surface,
        Point3::origin(),
        energy_config.clone(),
    )
    .with_active(active)
    .with_pieces(&object.pieces);
    let parked = hands.map(parked_pose);
    let start = |i: usize| {
        let mut rng = grasp_rng(settings.seed, object.name, i, active);
        let mut state = init.sample(&mut rng);
        for side in Side::BOTH {
            if !active.includes(side) {
                state.poses[side] = parked[side];
            }
        }
        (state, rng)
    };
    Ok(anneal_batch(
        &energy, settings, active, pool, observer, t0, start,
    ))
}

/// Anneals `settings.batch` chains, chain `i` starting at `start(i)` (its state and the
/// stream it draws from afterwards), on `settings.schedule` stretched over `settings.iters`;
/// `t0` is when the setup began (for the timings).
fn anneal_batch<P: GraspProblem>(
    energy: &P,
    settings: &OptimizeSettings,
    active: Active,
    pool: &rayon::ThreadPool,
    observer: &mut dyn Observer,
    t0: Instant,
    start: impl Fn(usize) -> (GraspState, ChaCha8Rng) + Sync,
) -> BatchRun {
    let annealer = Annealer {
        schedule: settings.schedule.over(settings.iters),
        contact_redraw: settings.contact_redraw,
    };
    let (mut chains, initial): (Vec<Chain>, Vec<GraspState>) = {
        use rayon::prelude::*;
        pool.install(|| {
            (0..settings.batch)
                .into_par_iter()
                .map_init(
                    || energy.scratch(),
                    |scratch, i| {
                        let (state, rng) = start(i);
                        (Chain::new(energy, state, rng, scratch), state)
                    },
                )
                .unzip()
        })
    };
    let setup_seconds = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let history = run(
        energy,
        &annealer,
        &mut chains,
        settings.iters,
        settings.record_every,
        pool,
        observer,
    );
    let anneal_seconds = t1.elapsed().as_secs_f64();
    let timings = OptimizeTimings {
        setup_seconds,
        anneal_seconds,
        grasps_per_second: settings.batch as f64 / anneal_seconds.max(1e-12),
    };
    BatchRun {
        active,
        chains,
        initial,
        history,
        timings,
    }
}

/// The schedule of a polish: the optimiser's whole cooling (the default schedule)
/// compressed into the polish's iterations. Measured on sampled grasps: starting colder
/// (from where the default schedule is at 20 % or 48 % of its length) leaves 0.2–9 % of
/// the proposals accepted and the hands where the sample put them; the whole cooling
/// brings the contacts onto the surface in 1000 iterations.
pub fn polish_schedule() -> Schedule {
    Schedule::default()
}

/// The contact candidates of `pose` nearest the object (by |signed distance|), distinct:
/// where a grasp that was not optimised here (a sampled one) touches.
pub fn nearest_contacts<F: ObjectField>(
    hand: &HandModel,
    pose: &HandPose,
    field: &F,
) -> [usize; CONTACTS_PER_HAND] {
    let mut frames = crate::hand::LinkFrames::new(hand);
    hand.forward(pose, &mut frames);
    let mut d: Vec<(f64, usize)> = hand
        .contact_candidates()
        .iter()
        .enumerate()
        .map(|(i, c)| (field.distance(&frames.point(c.link, &c.position)).abs(), i))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut out = [0usize; CONTACTS_PER_HAND];
    for (o, (_, i)) in out.iter_mut().zip(d) {
        *o = i;
    }
    out
}

/// Hands deeper than this in the object are moved out by [`retreat`], metres; shallower
/// ones the polish brings out itself, and they hold better for it. Chosen on held-out
/// objects (docs/diffusion.md): moving out every hand with a geom inside lost 10 of the
/// 23 grasps that held at ρ = 5000; moving none left 9 % gated for penetration.
pub const RETREAT_ABOVE: f64 = 0.02;
/// Farthest [`retreat`] moves a hand, metres (beyond it the hand is left where it was).
pub const RETREAT_MAX: f64 = 0.2;
/// Smallest move of a [`retreat`] step, metres.
const RETREAT_STEP: f64 = 0.002;
/// Steps along the way out before [`retreat`] tries straight away from the centre.
const RETREAT_TRIES: usize = 50;

/// `starts` with each hand that is more than [`RETREAT_ABOVE`] inside the object moved out
/// of it, the orientation and joints kept:
/// step by step along the way out of its geoms ([`BimanualEnergy::way_out`]) by the
/// deepest depth, to the first place where none of its geoms is inside; if that does not
/// clear it within [`RETREAT_MAX`], straight away from the object's centre instead. The
/// hands of a sampled grasp start a mean 2.6 cm deep; from outside, the annealer's E_dis
/// brings the contacts onto the surface as it does from the hull initialisation, instead
/// of having to pull a hand out through the object. A hand that neither way clears is left
/// as sampled.
pub fn retreat<F: ObjectField>(
    object: &PlanningObject<F>,
    hands: Bimanual<&HandModel>,
    energy_config: &EnergyConfig,
    starts: &[Bimanual<HandPose>],
) -> Vec<Bimanual<HandPose>> {
    let one = |active| {
        BimanualEnergy::new(
            hands,
            object.field,
            &object.surface,
            Point3::origin(),
            energy_config.clone(),
        )
        .with_pieces(&object.pieces)
        .with_active(active)
    };
    let energies = Bimanual::new(one(Active::Left), one(Active::Right));
    let mut scratch = energies.left.scratch();
    let contacts = Bimanual::new([0; CONTACTS_PER_HAND], [0; CONTACTS_PER_HAND]);
    starts
        .iter()
        .map(|start| {
            let mut out = *start;
            for side in Side::BOTH {
                let energy = &energies[side];
                let mut state = GraspState::new(*start, contacts);
                let sampled = start[side];
                // The hand's deepest depth at `pose` and its way out, in one pass.
                let mut probe = |pose: HandPose| {
                    state.poses[side] = pose;
                    let (depth, way) = energy.way_out(&state, &mut scratch);
                    (depth, way[side])
                };
                if probe(sampled).0 <= RETREAT_ABOVE {
                    continue;
                }
                let mut pose = sampled;
                let mut cleared = None;
                // Bounded: a way out that turns back and forth must not loop for ever.
                for _ in 0..RETREAT_TRIES {
                    if (pose.translation - sampled.translation).norm() > RETREAT_MAX {
                        break;
                    }
                    let (depth, way) = probe(pose);
                    if depth <= 0.0 {
                        cleared = Some(pose);
                        break;
                    }
                    let Some(way) = way.try_normalize(1e-12) else {
                        break;
                    };
                    pose.translation += way * depth.max(RETREAT_STEP);
                }
                if cleared.is_none() {
                    let away = sampled
                        .translation
                        .try_normalize(1e-9)
                        .unwrap_or_else(nalgebra::Vector3::z);
                    let steps = (RETREAT_MAX / RETREAT_STEP).round() as usize;
                    for k in 0..=steps {
                        let mut p = sampled;
                        p.translation += away * (k as f64 * RETREAT_STEP);
                        if probe(p).0 <= 0.0 {
                            cleared = Some(p);
                            break;
                        }
                    }
                }
                out[side] = cleared.unwrap_or(sampled);
            }
            out
        })
        .collect()
}

/// Polishes grasps that start at `starts` (both hands, e.g. sampled by the diffusion
/// model), moved out of the object by [`retreat`], with `settings.iters` iterations of the
/// annealer under `energy_config` on [`polish_schedule`]; contacts start at
/// [`nearest_contacts`]. Grasp `i` draws from its
/// own stream (tag `dualgrasp/polish`, the seed, the object, `i`), so the result does not
/// depend on the thread count. 0 iterations keeps the retreated starts, evaluated.
pub fn polish<F: ObjectField>(
    object: &PlanningObject<F>,
    hands: Bimanual<&HandModel>,
    variant: Variant,
    energy_config: &EnergyConfig,
    settings: &OptimizeSettings,
    starts: &[Bimanual<HandPose>],
    observer: &mut dyn Observer,
) -> Result<OptimizeResult, OptimizeError> {
    let settings = OptimizeSettings {
        batch: starts.len(),
        schedule: polish_schedule(),
        ..settings.clone()
    };
    let pool = check_and_pool(energy_config, &settings)?;
    let t0 = Instant::now();
    let energy = BimanualEnergy::new(
        hands,
        object.field,
        &object.surface,
        Point3::origin(),
        energy_config.clone(),
    )
    .with_pieces(&object.pieces);
    let starts = retreat(object, hands, energy_config, starts);
    let start = |i: usize| {
        let poses = starts[i];
        let contacts = Bimanual::new(
            nearest_contacts(hands.left, &poses.left, object.field),
            nearest_contacts(hands.right, &poses.right, object.field),
        );
        (
            GraspState::new(poses, contacts),
            tagged_rng(b"dualgrasp/polish", settings.seed, object.name, i),
        )
    };
    Ok(with_closing(
        anneal_batch(&energy, &settings, Active::Both, &pool, observer, t0, start).into_result(
            object.name,
            Some(variant),
            &settings,
        ),
        object,
        hands,
    ))
}
