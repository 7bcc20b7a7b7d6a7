//! The paper's search and the path search on continuous predictions
//! instead of the mode walk: every action sequence of length `H` is rolled out from
//! the state itself with a continuous readout ([`crate::readout`]), each
//! predicted state `u_k` fed back through recognition, and scored
//!
//! ```text
//! final cost  d(u_H, g)                          (PlannerKind::Search)
//! path cost   sum_{k=1..H} beta^(k-1) d(u_k, g)  (PlannerKind::Path)
//! ```
//!
//! with `d` the goal distance. The search is exhaustive, depth first,
//! sharing each prefix's prediction among its continuations (`K + K^2 +
//! ... + K^H` one-step predictions); the first sequence in lexicographic
//! order with the lowest cost wins, as in the table searches. The cost of a
//! decision grows as `K^H`, so at most [`MAX_ROLLOUT_SEQUENCES`] sequences
//! are searched.

use super::chain::Inputs;
use super::weighted_distance;
use crate::error::{Result, value_error};
use crate::readout::{LocalMaps, Predictor, PredictorScratch, Reading};
use crate::som::Som;

/// Most action sequences (`K^H`) a rollout search enumerates per decision.
pub const MAX_ROLLOUT_SEQUENCES: usize = 1 << 16;

/// What a rollout search predicts with, copied from the model when the
/// planner is compiled.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Rollouts {
    pub(super) maps: LocalMaps,
    pub(super) reading: Reading,
    /// The readout on `(u, v)` and the action values `v_a` (K x M, flat),
    /// where a point chain steps by it (`action_input`).
    pub(super) inputs: Option<(LocalMaps, Vec<f64>)>,
}

/// What a sequence is scored against: the target and precision of the goal
/// distance, the horizon, and `None` for the final cost or `Some(beta)` for
/// the path cost.
#[derive(Clone, Copy)]
pub(super) struct Scoring<'a> {
    pub(super) target: &'a [f32],
    pub(super) precision: &'a [f32],
    pub(super) horizon: usize,
    pub(super) discount: Option<f64>,
}

/// The best sequence found and its cost.
pub(super) struct Best {
    pub(super) actions: Vec<usize>,
    pub(super) states: Vec<f32>,
    pub(super) cost: f64,
}

/// Fails unless `n_actions^horizon <= MAX_ROLLOUT_SEQUENCES`.
pub(super) fn check_size(n_actions: usize, horizon: usize) -> Result<()> {
    let sequences = u32::try_from(horizon)
        .ok()
        .and_then(|h| n_actions.checked_pow(h));
    if sequences.is_none_or(|s| s > MAX_ROLLOUT_SEQUENCES) {
        return Err(value_error!(
            "a rollout search over {n_actions} actions and horizon {horizon} would enumerate \
             {n_actions}^{horizon} sequences, more than {MAX_ROLLOUT_SEQUENCES}; \
             use a shorter horizon"
        ));
    }
    Ok(())
}

/// The search's state: the rolled-out states by depth and the best so far.
struct Search<'a> {
    predictor: Predictor<'a>,
    scratch: PredictorScratch,
    scoring: Scoring<'a>,
    n_actions: usize,
    /// `states[k * D..]`: the state after `k` actions (`k = 0` the start).
    states: Vec<f32>,
    actions: Vec<usize>,
    best: Best,
    /// Whether a sequence was scored (so that a search where every sequence
    /// costs infinity still returns the first one).
    found: bool,
}

impl Rollouts {
    /// The readout on `som`.
    pub(super) fn predictor<'a>(&'a self, som: &'a Som) -> Predictor<'a> {
        Predictor {
            som,
            maps: &self.maps,
            reading: self.reading,
        }
    }

    /// The readout on `(u, v)` on `som`, where the planner steps by it.
    pub(super) fn inputs<'a>(&'a self, som: &'a Som) -> Option<Inputs<'a>> {
        self.inputs.as_ref().map(|(maps, values)| Inputs {
            predictor: Predictor {
                som,
                maps,
                reading: self.reading,
            },
            values,
        })
    }

    /// The best sequence of actions from `u` by `scoring`.
    pub(super) fn search(
        &self,
        som: &Som,
        n_actions: usize,
        u: &[f32],
        scoring: Scoring<'_>,
    ) -> Best {
        let (d, horizon) = (som.dim(), scoring.horizon);
        let mut states = vec![0.0; (horizon + 1) * d];
        states[..d].copy_from_slice(u);
        let mut search = Search {
            predictor: self.predictor(som),
            scratch: PredictorScratch::new(som),
            scoring,
            n_actions,
            states,
            actions: vec![0; horizon],
            best: Best {
                actions: vec![0; horizon],
                states: vec![0.0; horizon * d],
                cost: f64::INFINITY,
            },
            found: false,
        };
        search.descend(0, 0.0, 1.0);
        search.best
    }
}

impl Search<'_> {
    /// Tries every action at `depth` (with `cost` accumulated so far and
    /// `weight = beta^depth` for the next state's cost).
    fn descend(&mut self, depth: usize, cost: f64, weight: f64) {
        let Scoring {
            target,
            precision,
            horizon,
            discount,
        } = self.scoring;
        let d = target.len();
        for a in 0..self.n_actions {
            let (done, rest) = self.states.split_at_mut((depth + 1) * d);
            let next = &mut rest[..d];
            self.predictor
                .step(&done[depth * d..], a, &mut self.scratch, next);
            self.actions[depth] = a;
            let here = weighted_distance(next, target, precision);
            // A prediction that left the finite numbers scores infinitely bad.
            let here = if here.is_finite() {
                here
            } else {
                f64::INFINITY
            };
            let cost = match discount {
                None => here,
                Some(_) => cost + weight * here,
            };
            if depth + 1 < horizon {
                let weight = weight * discount.unwrap_or(1.0);
                self.descend(depth + 1, cost, weight);
            } else if cost < self.best.cost || !self.found {
                self.found = true;
                self.best.cost = cost;
                self.best.actions.copy_from_slice(&self.actions);
                self.best.states.copy_from_slice(&self.states[d..]);
            }
        }
    }
}
