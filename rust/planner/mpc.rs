//! Model-predictive control on continuous rollouts of the local linear
//! readout, for discrete actions: a receding horizon searched by the
//! cross-entropy method over action sequences.
//!
//! A sequence `a_1 .. a_H` from `u_0` is rolled out on the readout
//! (`u_k = A_{a_k}(u_{k-1}) u_{k-1} + c_{a_k}(u_{k-1})`, each step linearised
//! at the unit it reaches) and scored by the discounted goal distance along
//! the way with a terminal cost `V` at the end,
//!
//! ```text
//! J = sum_{k=1..H-1} beta^(k-1) S_{k-1} [(1 - tau_k) c(u_k) + tau_k c(u_k) E]
//!     + beta^(H-1) S_{H-1} [(1 - tau_H) V(u_H) + tau_H c(u_H) E]
//! ```
//!
//! with `V` the LQR cost-to-go ([`super::lqr`], [`Terminal::Lqr`](super::Terminal::Lqr)) or
//! `c(u_H) + beta V_chain(s*(u_H))`, the value planner's expected discounted
//! cost on the learned chain ([`Terminal::Value`](super::Terminal::Value)),
//! `S_k = prod_{j<=k} (1 - tau_j)` the chance the episode is still on and
//! `tau_k` the learned end probability of `u_k`'s unit (zero without learned
//! ends); an end costs its unit's cost for every step left,
//! `E = 1 / (1 - beta)` ([`AtEnd::Stay`]), or once, `E = 1`
//! ([`AtEnd::Stop`]), as in the value planner. With `H = 1`, no ends and no
//! tail this is the LQR planner's decision.
//!
//! **A tail** of `L` steps (default 0) carries every rollout on past `a_H`
//! by the first sequence's policy (each step the action the objective's
//! first sequence takes from the state reached) and runs the sum to
//! `H + L`, its terminal cost at `u_{H+L}`. The tail is not part of the plan
//! and is not searched; it makes the cost at the horizon's end that of a
//! policy held to the model's actions, where a quadratic `V` assumes any
//! push is available (a pendulum carried past the angle its largest torque
//! can hold shows its fall inside the tail, not beyond it).
//!
//! The search: per step a categorical distribution over the actions, uniform
//! at first; each of [`CEM_ITERATIONS`] rounds draws `samples` sequences (the
//! first round's first is the LQR planner's own rollout, so the search is
//! never worse than it), keeps the best eighth and refits the distributions
//! to them (smoothed by [`CEM_SMOOTHING`]). The best sequence seen is the plan
//! and its first action the decision. The draws are seeded by the state's
//! bits, so a decision is repeatable and does not depend on the order or
//! thread it is made in.

use super::AtEnd;
use super::lqr::{Lqr, LqrScratch};
use super::rollout::Best;
use super::weighted_distance;
use crate::readout::Predictor;
use crate::rng::Random;

/// Rounds of the cross-entropy method per decision.
pub const CEM_ITERATIONS: usize = 3;

/// The share of a round's samples its distributions are refitted to.
pub const CEM_ELITE_SHARE: f64 = 0.125;

/// Pseudo-count added to every action when the distributions are refitted,
/// so that no action becomes impossible.
pub const CEM_SMOOTHING: f64 = 0.5;

/// The sampling search's parameters.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Sampler {
    pub(super) horizon: usize,
    pub(super) samples: usize,
    pub(super) discount: f64,
    /// `tau_s` per unit and `E` when the model learned ends.
    pub(super) ends: Option<(Vec<f32>, f64)>,
    /// The value planner's `V(s)` per unit, when it gives the terminal cost.
    pub(super) terminal_values: Option<Vec<f64>>,
    /// `L`: steps each rollout is carried past `H` by the objective's first
    /// sequence (the tail, not part of the plan; `J` runs to `H + L`).
    pub(super) tail: usize,
}

/// What a search scores against: the readout it rolls out on, and the
/// objective of each step.
pub(super) struct Scored<'a, O: Objective> {
    pub(super) predictor: Predictor<'a>,
    pub(super) n_actions: usize,
    pub(super) objective: O,
}

/// The costs a search adds up along a sequence, by step `k = 0..H+L-1`
/// from the state the search starts at.
pub(super) trait Objective {
    /// The first sequence's action at step `k` from `u` (`winner`, `u`'s
    /// winner where the rollout knows it; `q`: one slot per action for the
    /// decision's scores).
    fn warm(
        &self,
        predictor: &Predictor<'_>,
        k: usize,
        u: &[f32],
        winner: Option<usize>,
        scratch: &mut LqrScratch,
        q: &mut [f64],
    ) -> usize;
    /// The cost `c_k(u)` of the state `u` the `k`-th step reaches.
    fn stage(&self, k: usize, u: &[f32]) -> f64;
    /// The cost-to-go `V(u)` of the state `u` the last step, `k = H + L - 1`,
    /// reaches.
    fn terminal(&self, k: usize, u: &[f32]) -> f64;
}

/// A fixed goal: `c(u) = d(u, g)` at every step, LQR's cost-to-go at the
/// end and its decisions as the first sequence.
pub(super) struct AtGoal<'a> {
    pub(super) lqr: &'a Lqr,
    pub(super) target: &'a [f32],
    pub(super) precision: &'a [f32],
}

impl Objective for AtGoal<'_> {
    fn warm(
        &self,
        predictor: &Predictor<'_>,
        _: usize,
        u: &[f32],
        winner: Option<usize>,
        scratch: &mut LqrScratch,
        q: &mut [f64],
    ) -> usize {
        self.lqr.choose(predictor, u, winner, scratch, q).0
    }

    fn stage(&self, _: usize, u: &[f32]) -> f64 {
        weighted_distance(u, self.target, self.precision)
    }

    fn terminal(&self, _: usize, u: &[f32]) -> f64 {
        self.lqr.value_f32(u)
    }
}

impl Sampler {
    /// `E` of an end that `at_end` says what it costs, with discount `beta`.
    pub(super) fn end_scale(at_end: AtEnd, discount: f64) -> f64 {
        match at_end {
            AtEnd::Stay => 1.0 / (1.0 - discount),
            AtEnd::Stop => 1.0,
        }
    }

    /// The best sequence from `u` found by the search.
    pub(super) fn search<O: Objective>(
        &self,
        scored: &Scored<'_, O>,
        u: &[f32],
        scratch: &mut LqrScratch,
    ) -> Best {
        let (h, k, d) = (self.horizon, scored.n_actions, u.len());
        let mut random = Random::new(state_hash(u));
        let mut probs = vec![1.0 / k as f64; h * k];
        let elites = ((self.samples as f64 * CEM_ELITE_SHARE).ceil() as usize).max(1);
        // One slot per sample, reused by every round (refilled in sample order).
        let mut round: Vec<(f64, Vec<usize>)> = (0..self.samples)
            .map(|_| (0.0, Vec::with_capacity(h)))
            .collect();
        let mut states = vec![0.0f32; (h + self.tail) * d];
        let mut best = Best {
            actions: vec![0; h],
            states: vec![0.0; h * d],
            cost: f64::INFINITY,
        };
        let mut q = vec![0.0; k];
        // Every rollout starts at `u`: its winner is searched once.
        let first = carries_winners(&scored.predictor).then(|| {
            scored
                .predictor
                .som
                .winner(u, &mut scratch.predictor.distances)
        });
        for iteration in 0..CEM_ITERATIONS {
            for (sample, (cost, actions)) in round.iter_mut().enumerate() {
                let warm = iteration == 0 && sample == 0;
                actions.clear();
                if !warm {
                    for step in 0..h {
                        actions.push(draw(&probs[step * k..(step + 1) * k], &mut random));
                    }
                }
                *cost = self.roll(
                    scored,
                    (u, first),
                    actions,
                    warm,
                    &mut states,
                    scratch,
                    &mut q,
                );
                if *cost < best.cost || warm {
                    best.cost = *cost;
                    best.actions.copy_from_slice(actions);
                    best.states.copy_from_slice(&states[..h * d]);
                }
            }
            round.sort_by(|x, y| x.0.total_cmp(&y.0));
            probs.fill(CEM_SMOOTHING);
            for (_, actions) in round.iter().take(elites) {
                for (step, &a) in actions.iter().enumerate() {
                    probs[step * k + a] += 1.0;
                }
            }
            let total = elites as f64 + k as f64 * CEM_SMOOTHING;
            probs.iter_mut().for_each(|p| *p /= total);
        }
        best
    }

    /// Rolls `actions` out from `u` (with its winner, where known) into
    /// `states` (`H + L` rows) and returns `J`; with `greedy`, `actions` is
    /// filled by the objective's first sequence instead. The tail's `L` steps
    /// take the first sequence's actions and are not pushed to `actions`.
    /// The winner of each state reached is searched once, for its learned end
    /// and its next step both.
    #[allow(clippy::too_many_arguments)]
    fn roll<O: Objective>(
        &self,
        scored: &Scored<'_, O>,
        (u, mut winner): (&[f32], Option<usize>),
        actions: &mut Vec<usize>,
        greedy: bool,
        states: &mut [f32],
        scratch: &mut LqrScratch,
        q: &mut [f64],
    ) -> f64 {
        let (h, d) = (self.horizon, u.len());
        let length = h + self.tail;
        let carry = carries_winners(&scored.predictor);
        let (mut cost, mut alive, mut weight) = (0.0, 1.0, 1.0);
        for step in 0..length {
            let (done, rest) = states.split_at_mut(step * d);
            let current = if step == 0 {
                u
            } else {
                &done[(step - 1) * d..]
            };
            let action = if greedy || step >= h {
                let warm =
                    scored
                        .objective
                        .warm(&scored.predictor, step, current, winner, scratch, q);
                if step < h {
                    actions.push(warm);
                }
                warm
            } else {
                actions[step]
            };
            let next = &mut rest[..d];
            let predictor = &scored.predictor;
            match winner {
                Some(s) => predictor.step_from(current, s, action, &mut scratch.predictor, next),
                None => predictor.step(current, action, &mut scratch.predictor, next),
            };
            let here = scored.objective.stage(step, next);
            let last = step + 1 == length;
            let unit = (self.ends.is_some()
                || (last && self.terminal_values.is_some())
                || (carry && !last))
                .then(|| predictor.som.winner(next, &mut scratch.predictor.distances));
            winner = unit.filter(|_| carry);
            let on = match (last, &self.terminal_values, unit) {
                (false, _, _) => here,
                (true, Some(values), Some(s)) => here + self.discount * values[s],
                (true, _, _) => scored.objective.terminal(step, next),
            };
            let tau = match (&self.ends, unit) {
                (Some((tau, _)), Some(s)) => f64::from(tau[s]),
                _ => 0.0,
            };
            let end = self.ends.as_ref().map_or(0.0, |(_, e)| here * e);
            cost += weight * alive * ((1.0 - tau) * on + tau * end);
            alive *= 1.0 - tau;
            weight *= self.discount;
        }
        if cost.is_finite() {
            cost
        } else {
            f64::INFINITY
        }
    }
}

/// Whether a rollout carries each state's winner to its next step: on the
/// readouts of the winner alone (the density forms recognise each state
/// themselves).
fn carries_winners(predictor: &Predictor<'_>) -> bool {
    !predictor.reading.readout.is_density()
}

/// An index drawn from the categorical distribution `probs` (summing to 1).
fn draw(probs: &[f64], random: &mut Random) -> usize {
    let mut x = random.uniform();
    for (a, &p) in probs.iter().enumerate() {
        if x < p {
            return a;
        }
        x -= p;
    }
    probs.len() - 1
}

/// FNV-1a over the bits of `u`: the same state seeds the same draws.
fn state_hash(u: &[f32]) -> u64 {
    u.iter().fold(0xcbf2_9ce4_8422_2325, |h, v| {
        (h ^ u64::from(v.to_bits())).wrapping_mul(0x0100_0000_01b3)
    })
}
