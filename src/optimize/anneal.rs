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

use super::init::draw_distinct;
use crate::energy::{
    BimanualEnergy, EnergyBreakdown, EnergyScratch, GraspState, CONTACTS_PER_HAND, GRASP_DIM,
    STATE_DIM,
};
use crate::hand::{Active, Bimanual, Side, POSE_DIM};
use crate::object::ObjectField;
use crate::run::record::{ContactRedraw, HistoryRow, Schedule};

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
