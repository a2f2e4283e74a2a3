//! The annealer, shaped like argmin: a [`GraspProblem`] (energy and gradient) separate
//! from the solver ([`Annealer`]: propose a step, accept or reject), and one loop owner
//! ([`run`]) that drives a batch of independent [`Chain`]s in parallel and reports to an
//! [`Observer`] (which defaults to nothing: `()`).
//!
//! Per iteration k (0-based) and grasp:
//! - temperature T_k = T_0 · 0.95^⌊k/P_T⌋, step s_k = s_0 · 0.95^⌊k/P_s⌋ ([`Schedule`]),
//!   the periods P_T = 30 and P_s = 50 per 5000 iterations of the run
//!   ([`Schedule::over`]: BimanGrasp's per-iteration schedule at 5000 iterations, the same
//!   cooling spread over a longer run);
//! - only the hands of [`GraspProblem::active`] move (both, or one for the single-hand
//!   variants: the other's pose and contacts are left untouched);
//! - RMSProp of g² with factor 0.98, **bias-corrected** (÷ (1 − 0.98^(k+1))), per grasp;
//!   Δ = s_k · g / (√ema + 1e-6) on all 62 pose parameters and the 8 log-gains of E_sp
//!   (whose gradient is 0, so they stay put, unless w_spring > 0);
//! - each of the 8 contact indices is re-drawn with probability
//!   [`ContactRedraw::probability`] (uniform over the hand's other candidates not already
//!   active, so the 4 stay distinct);
//! - one Metropolis decision per bimanual grasp, probability min(1, exp((E_old − E_new)/T_k));
//!   a rejected proposal leaves pose, contacts, energy and gradient as they were (the
//!   proposal lives in its own buffer; [`accept_or_reject`]). The proposal's evaluation
//!   stops as soon as its energy is certain to fail that test ([`rejection_limit`]), which
//!   changes no decision and saves most of the penetration terms' cost.
//!
//! Nothing couples one grasp to another: RMSProp state and random stream are per grasp, so
//! the result does not depend on the thread count or on the batch composition.
//! No allocation per iteration (SpringGrasp's convex E_fc and E_sp allocate when they are on).
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::init::draw_distinct;
use crate::energy::{
    BimanualEnergy, EnergyBreakdown, EnergyScratch, GraspState, CONTACTS_PER_HAND, GRASP_DIM,
    STATE_DIM,
};
use crate::hand::{Active, Bimanual, Side, POSE_DIM};
use crate::object::ObjectField;

/// What the solver needs of a problem: energy with gradient, working memory, and how
/// many contact candidates each hand has.
pub trait GraspProblem: Sync {
    /// Per-thread working memory.
    type Scratch: Send;
    /// Fresh working memory.
    fn scratch(&self) -> Self::Scratch;
    /// Energy of `state`, its gradient written into `grad`: 62 pose entries, then the 8
    /// log-gains' ([`STATE_DIM`]).
    fn evaluate(
        &self,
        state: &GraspState,
        scratch: &mut Self::Scratch,
        grad: &mut [f64; STATE_DIM],
    ) -> EnergyBreakdown;
    /// [`GraspProblem::evaluate`], or `None` once the energy is shown to exceed `limit`
    /// (then `grad` is unspecified). The default never gives up.
    fn evaluate_below(
        &self,
        state: &GraspState,
        scratch: &mut Self::Scratch,
        grad: &mut [f64; STATE_DIM],
        _limit: f64,
    ) -> Option<EnergyBreakdown> {
        Some(self.evaluate(state, scratch, grad))
    }
    /// Number of contact candidates per hand.
    fn candidates(&self) -> Bimanual<usize>;
    /// The hands being optimised (default both). The annealer neither steps the pose
    /// nor re-draws the contacts of a hand outside it, so that hand stays bit for bit
    /// as it started.
    fn active(&self) -> Active {
        Active::Both
    }
}

impl<F: ObjectField + Sync> GraspProblem for BimanualEnergy<'_, F> {
    type Scratch = EnergyScratch;
    fn scratch(&self) -> EnergyScratch {
        BimanualEnergy::scratch(self)
    }
    fn evaluate(
        &self,
        state: &GraspState,
        scratch: &mut EnergyScratch,
        grad: &mut [f64; STATE_DIM],
    ) -> EnergyBreakdown {
        let (pose, gains) = grad.split_at_mut(GRASP_DIM);
        let e = BimanualEnergy::evaluate(
            self,
            state,
            scratch,
            Some(pose.try_into().expect("62 pose entries")),
        );
        gains.copy_from_slice(scratch.gain_gradient());
        e
    }
    fn evaluate_below(
        &self,
        state: &GraspState,
        scratch: &mut EnergyScratch,
        grad: &mut [f64; STATE_DIM],
        limit: f64,
    ) -> Option<EnergyBreakdown> {
        let (pose, gains) = grad.split_at_mut(GRASP_DIM);
        let e = BimanualEnergy::evaluate_below(
            self,
            state,
            scratch,
            Some(pose.try_into().expect("62 pose entries")),
            limit,
        )?;
        gains.copy_from_slice(scratch.gain_gradient());
        Some(e)
    }
    fn candidates(&self) -> Bimanual<usize> {
        self.hands().map(|h| h.contact_candidates().len())
    }
    fn active(&self) -> Active {
        BimanualEnergy::active(self)
    }
}

/// Temperature, step and RMSProp constants (defaults: BimanGrasp / DexGraspNet).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    /// T_0 (18).
    pub starting_temperature: f64,
    /// Temperature factor per period (0.95).
    pub temperature_decay: f64,
    /// Iterations per temperature period (30).
    pub annealing_period: u32,
    /// s_0, the step size (0.005).
    pub step_size: f64,
    /// Step factor per period (0.95).
    pub step_size_decay: f64,
    /// Iterations per step period (50).
    pub step_size_period: u32,
    /// RMSProp averaging factor of g² (0.98).
    pub mu: f64,
    /// ε of Δ = s g / (√ema + ε) (1e-6).
    pub epsilon: f64,
    /// The run length, in iterations, the two periods are written for (5000): a run of
    /// `iters` iterations uses periods × iters / length, rounded ([`Schedule::over`]), so
    /// that every run cools to the same final temperature and step size whatever its
    /// length. At 5000 iterations the periods are exactly BimanGrasp's per-iteration
    /// schedule; 0 keeps the periods as written (per iteration) at any length. Missing in
    /// files written before it existed: 5000, as those runs' periods were used at 5000 or
    /// as written.
    #[serde(default = "default_schedule_length")]
    pub length: u32,
}

fn default_schedule_length() -> u32 {
    5000
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule {
            starting_temperature: 18.0,
            temperature_decay: 0.95,
            annealing_period: 30,
            step_size: 0.005,
            step_size_decay: 0.95,
            step_size_period: 50,
            mu: 0.98,
            epsilon: 1e-6,
            length: default_schedule_length(),
        }
    }
}

impl Schedule {
    /// Checks ranges; the message names the field.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("starting_temperature", self.starting_temperature),
            ("step_size", self.step_size),
            ("epsilon", self.epsilon),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!(
                    "schedule.{name} must be a positive number, got {v}"
                ));
            }
        }
        for (name, v) in [
            ("temperature_decay", self.temperature_decay),
            ("step_size_decay", self.step_size_decay),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(format!(
                    "schedule.{name} must be in (0, 1] (a factor per period), got {v}"
                ));
            }
        }
        if !(self.mu >= 0.0 && self.mu < 1.0) {
            return Err(format!(
                "schedule.mu must be in [0, 1) (RMSProp's averaging factor), got {}",
                self.mu
            ));
        }
        for (name, v) in [
            ("annealing_period", self.annealing_period),
            ("step_size_period", self.step_size_period),
        ] {
            if v == 0 {
                return Err(format!("schedule.{name} must be at least 1 iteration"));
            }
        }
        Ok(())
    }

    /// The schedule a run of `iters` iterations anneals with: both periods stretched by
    /// iters / length (rounded, at least 1), `length` then equal to `iters`. The identity
    /// when `iters` equals `length` or `length` is 0.
    pub fn over(&self, iters: u32) -> Schedule {
        if self.length == 0 || iters == self.length {
            return *self;
        }
        let stretch = |period: u32| {
            ((period as f64 * iters as f64 / self.length as f64).round() as u32).max(1)
        };
        Schedule {
            annealing_period: stretch(self.annealing_period),
            step_size_period: stretch(self.step_size_period),
            length: iters,
            ..*self
        }
    }

    /// T_k.
    pub fn temperature(&self, k: u32) -> f64 {
        self.starting_temperature
            * self
                .temperature_decay
                .powi((k / self.annealing_period.max(1)) as i32)
    }

    /// s_k.
    pub fn step(&self, k: u32) -> f64 {
        self.step_size
            * self
                .step_size_decay
                .powi((k / self.step_size_period.max(1)) as i32)
    }
}

/// How often a contact index is re-drawn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ContactRedraw {
    /// A fixed probability per index and iteration (DexGraspNet: 0.5).
    Constant(f64),
    /// BimanGrasp's release: min(0.9, 0.5 · √(T_k / T_0)).
    Release,
}

impl Default for ContactRedraw {
    fn default() -> Self {
        ContactRedraw::Constant(0.5)
    }
}

impl ContactRedraw {
    /// The probability at temperature `t` (starting temperature `t0`).
    pub fn probability(&self, t: f64, t0: f64) -> f64 {
        match *self {
            ContactRedraw::Constant(p) => p,
            ContactRedraw::Release => (0.5 * (t / t0).sqrt()).min(0.9),
        }
    }
}

/// A grasp with its energy and gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Poses and contacts.
    pub state: GraspState,
    /// Energy breakdown of `state`.
    pub energy: EnergyBreakdown,
    /// ∂total/∂x of `state` (62 pose entries, then 8 log-gains).
    pub grad: [f64; STATE_DIM],
}

/// The Metropolis decision: with `u` uniform in [0, 1), accepts `proposal` (copies it into
/// `current`) if u < exp((E_current − E_proposal)/T); otherwise `current` is left
/// untouched. A NaN proposal energy is always rejected. Returns whether it accepted.
pub fn accept_or_reject(
    current: &mut Candidate,
    proposal: &Candidate,
    temperature: f64,
    u: f64,
) -> bool {
    let alpha = ((current.energy.total - proposal.energy.total) / temperature).exp();
    if u < alpha {
        *current = *proposal;
        true
    } else {
        false
    }
}

/// An energy above which a proposal is certainly rejected by [`accept_or_reject`] with
/// this `u`: u < exp((E_current − E)/T) ⇔ E < E_current − T ln u, widened by a relative
/// 1e-9 so that rounding in exp, ln and the order of the energy's sum can never turn a
/// proposal the full test would accept into an early rejection. +∞ (never reject early)
/// when u is 0 or T is not a positive number.
pub fn rejection_limit(current: f64, temperature: f64, u: f64) -> f64 {
    if !(temperature > 0.0) || !(u > 0.0) || !current.is_finite() {
        return f64::INFINITY;
    }
    let rise = -temperature * u.ln();
    current + rise + 1e-9 * (current.abs() + rise.abs()) + 1e-12
}

/// One grasp's Markov chain: its state, RMSProp average and random stream.
#[derive(Clone, Debug)]
pub struct Chain {
    /// The current (last accepted) grasp.
    pub current: Candidate,
    proposal: Candidate,
    ema: [f64; STATE_DIM],
    rng: ChaCha8Rng,
    /// Energy of the initial grasp.
    pub initial: EnergyBreakdown,
    /// Proposals accepted so far.
    pub accepted: u64,
}

impl Chain {
    /// A chain starting at `state` (evaluated here), drawing from `rng` afterwards.
    pub fn new<P: GraspProblem>(
        problem: &P,
        state: GraspState,
        rng: ChaCha8Rng,
        scratch: &mut P::Scratch,
    ) -> Chain {
        let mut grad = [0.0; STATE_DIM];
        let energy = problem.evaluate(&state, scratch, &mut grad);
        let current = Candidate {
            state,
            energy,
            grad,
        };
        Chain {
            current,
            proposal: current,
            ema: [0.0; STATE_DIM],
            rng,
            initial: energy,
            accepted: 0,
        }
    }
}

/// The solver: the schedule and the contact re-draw rule.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Annealer {
    /// Temperature, step, RMSProp.
    pub schedule: Schedule,
    /// Contact re-draw rule.
    pub contact_redraw: ContactRedraw,
}

impl Annealer {
    /// Iteration `k` (0-based) of one chain: propose, evaluate, accept or reject.
    /// Returns whether the proposal was accepted.
    pub fn step<P: GraspProblem>(
        &self,
        problem: &P,
        chain: &mut Chain,
        k: u32,
        scratch: &mut P::Scratch,
    ) -> bool {
        let sch = &self.schedule;
        let t = sch.temperature(k);
        let s = sch.step(k);
        let bias = 1.0 - sch.mu.powi(k as i32 + 1);
        let mut x = chain.current.state.to_state_array();
        let g = &chain.current.grad;
        let active = problem.active();
        // A hand's pose parameters, then its 4 log-gains.
        let half = CONTACTS_PER_HAND;
        let params = match active {
            Active::Both => [0..GRASP_DIM, GRASP_DIM..STATE_DIM],
            Active::Left => [0..POSE_DIM, GRASP_DIM..GRASP_DIM + half],
            Active::Right => [POSE_DIM..GRASP_DIM, GRASP_DIM + half..STATE_DIM],
        };
        for i in params.into_iter().flatten() {
            chain.ema[i] = sch.mu * chain.ema[i] + (1.0 - sch.mu) * g[i] * g[i];
            x[i] -= s * g[i] / ((chain.ema[i] / bias).sqrt() + sch.epsilon);
        }
        let p = &mut chain.proposal;
        p.state = chain.current.state;
        p.state.set_from_state_array(&x);
        let prob = self.contact_redraw.probability(t, sch.starting_temperature);
        let n = problem.candidates();
        for side in Side::BOTH.into_iter().filter(|&s| active.includes(s)) {
            let c = &mut p.state.contacts[side];
            for i in 0..CONTACTS_PER_HAND {
                if chain.rng.random::<f64>() < prob {
                    let mut others = [0usize; CONTACTS_PER_HAND - 1];
                    let mut m = 0;
                    for (j, &v) in c.iter().enumerate() {
                        if j != i {
                            others[m] = v;
                            m += 1;
                        }
                    }
                    c[i] = draw_distinct(n[side], &others, &mut chain.rng);
                }
            }
        }
        // u is drawn before the evaluation (which draws nothing), so the evaluation can stop
        // once the proposal is certain to be rejected: most are, on the contact terms alone.
        let u: f64 = chain.rng.random();
        let limit = rejection_limit(chain.current.energy.total, t, u);
        let Some(energy) = problem.evaluate_below(&p.state, scratch, &mut p.grad, limit) else {
            return false;
        };
        p.energy = energy;
        let accepted = accept_or_reject(&mut chain.current, &chain.proposal, t, u);
        chain.accepted += accepted as u64;
        accepted
    }
}

/// What the loop reports after each block of iterations.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Iterations completed.
    pub iteration: u32,
    /// Iterations in the run.
    pub iters: u32,
    /// Temperature of the last iteration.
    pub temperature: f64,
    /// Mean total energy over the batch.
    pub mean_total: f64,
    /// Lowest total energy in the batch.
    pub best_total: f64,
    /// Fraction of proposals accepted in the last block.
    pub acceptance: f64,
}

/// Hook called by the loop owner (progress bars, logging). `()` does nothing; any
/// `FnMut(&Progress)` closure is an observer.
pub trait Observer {
    /// Called once before the first iteration (iteration 0) and after every block.
    fn observe(&mut self, _progress: &Progress) {}
}

impl Observer for () {}

/// An observer that reports the anneal's iterations to a [`Progress`](crate::progress::Progress)
/// as its optimise stage, on what `message` names.
pub struct ReportIterations<'a> {
    pub progress: &'a dyn crate::progress::Progress,
    pub message: &'a str,
}

impl Observer for ReportIterations<'_> {
    fn observe(&mut self, p: &Progress) {
        use crate::progress::{Stage, Update};
        self.progress.update(&Update {
            stage: Stage::Optimize,
            done: p.iteration as u64,
            total: p.iters as u64,
            message: self.message,
        });
    }
}

impl<F: FnMut(&Progress)> Observer for F {
    fn observe(&mut self, progress: &Progress) {
        self(progress)
    }
}

/// One row of the energy history: batch means after `iteration` iterations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// Iterations completed.
    pub iteration: u32,
    /// Temperature of the last iteration (T_0 at iteration 0).
    pub temperature: f64,
    /// Step size of the last iteration.
    pub step: f64,
    /// Fraction of proposals accepted since the previous row.
    pub acceptance: f64,
    /// Lowest total energy in the batch.
    pub best_total: f64,
    /// Per-term means over the batch.
    pub mean: EnergyBreakdown,
}

/// Batch mean of every term.
pub fn mean_breakdown<'a>(energies: impl Iterator<Item = &'a EnergyBreakdown>) -> EnergyBreakdown {
    let mut m = EnergyBreakdown::default();
    let mut n = 0usize;
    for e in energies {
        n += 1;
        for (sum, v) in m.values_mut().into_iter().zip(e.values()) {
            *sum += v;
        }
    }
    let f = 1.0 / n.max(1) as f64;
    for v in m.values_mut() {
        *v *= f;
    }
    m
}

/// Runs `iters` iterations of `annealer` on every chain in `pool`, in blocks of `block`
/// iterations (0: one block); after each block (and before the first) records a
/// [`HistoryRow`] and calls `observer`. Deterministic whatever the pool's size.
pub fn run<P: GraspProblem>(
    problem: &P,
    annealer: &Annealer,
    chains: &mut [Chain],
    iters: u32,
    block: u32,
    pool: &rayon::ThreadPool,
    observer: &mut dyn Observer,
) -> Vec<HistoryRow> {
    let block = if block == 0 { iters.max(1) } else { block };
    let sch = annealer.schedule;
    let mut history = Vec::new();
    let record = |chains: &[Chain],
                  iteration: u32,
                  acceptance: f64,
                  history: &mut Vec<HistoryRow>,
                  observer: &mut dyn Observer| {
        let last = iteration.saturating_sub(1);
        let (temperature, step) = if iteration == 0 {
            (sch.temperature(0), sch.step(0))
        } else {
            (sch.temperature(last), sch.step(last))
        };
        let mean = mean_breakdown(chains.iter().map(|c| &c.current.energy));
        let best_total = chains
            .iter()
            .map(|c| c.current.energy.total)
            .fold(f64::INFINITY, f64::min);
        history.push(HistoryRow {
            iteration,
            temperature,
            step,
            acceptance,
            best_total,
            mean,
        });
        observer.observe(&Progress {
            iteration,
            iters,
            temperature,
            mean_total: mean.total,
            best_total,
            acceptance,
        });
    };
    record(chains, 0, 0.0, &mut history, observer);
    let mut k0 = 0u32;
    while k0 < iters {
        let k1 = (k0 + block).min(iters);
        let before: u64 = chains.iter().map(|c| c.accepted).sum();
        pool.install(|| {
            chains.par_iter_mut().for_each_init(
                || problem.scratch(),
                |scratch, chain| {
                    for k in k0..k1 {
                        annealer.step(problem, chain, k, scratch);
                    }
                },
            )
        });
        let after: u64 = chains.iter().map(|c| c.accepted).sum();
        let proposals = (k1 - k0) as f64 * chains.len().max(1) as f64;
        record(
            chains,
            k1,
            (after - before) as f64 / proposals,
            &mut history,
            observer,
        );
        k0 = k1;
    }
    history
}
