//! What the model-based planners ([`PlannerKind::Lqr`], [`PlannerKind::Mpc`])
//! compile for a goal and how a [`Planner`] uses it: the goal's LQR
//! ([`super::lqr`]), the model-predictive search ([`super::mpc`]) with its
//! terminal cost, and the tables they leave for inspection (the LQR decision
//! at each unit's codebook vector).

use std::sync::Arc;

use super::chain::Imagined;
use super::lqr::{Lqr, LqrScratch};
use super::mpc::{self, Sampler};
use super::rollout::{self, Rollouts};
use super::{Goal, Planner, PlannerKind, Tables, Terminal, hybrid, value};
use crate::error::Result;
use crate::readout::{Predictor, PredictorScratch};
use crate::som::Som;
use crate::transitions::MarkovChain;

/// The LQR of a goal, and the sampling search of the model-predictive
/// planner.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct ModelControl {
    pub(super) lqr: Lqr,
    pub(super) sampler: Option<Sampler>,
    /// The hybrid's level `l` ([`super::hybrid`]): LQR decides where
    /// `V(u) <= l`, the chain elsewhere; None: LQR (or MPC) everywhere.
    pub(super) region: Option<f64>,
}

/// What a model-based planner is compiled on: the readout, the number of
/// actions, the target planned for and the units' goal costs.
pub(super) struct On<'a> {
    pub(super) predictor: Predictor<'a>,
    pub(super) n_actions: usize,
    pub(super) target: &'a [f32],
    pub(super) costs: &'a [f64],
}

impl ModelControl {
    /// `goal` compiled for the model-based `kind` on `on`: its LQR, and for
    /// MPC the search with the learned ends `ends` (`tau_s`) and its
    /// terminal cost (the value planner's values on `chain` where asked).
    pub(super) fn compile(
        kind: PlannerKind,
        goal: &Goal,
        on: &On<'_>,
        ends: Option<&[f32]>,
        chain: &mut impl FnMut() -> Arc<MarkovChain>,
    ) -> Result<Self> {
        let (discount, action_cost) = match kind {
            PlannerKind::Lqr {
                discount,
                action_cost,
            }
            | PlannerKind::Mpc {
                discount,
                action_cost,
                ..
            } => (discount, action_cost),
            _ => unreachable!("only the model-based planners compile a ModelControl"),
        };
        let lqr = Lqr::compile(
            &on.predictor,
            on.n_actions,
            on.target,
            goal.precision(),
            discount,
            action_cost,
        )?;
        let sampler = match kind {
            PlannerKind::Mpc {
                horizon,
                samples,
                terminal,
                ..
            } => Some(Sampler {
                horizon,
                samples,
                discount,
                ends: ends.map(|tau| (tau.to_vec(), Sampler::end_scale(goal.at_end(), discount))),
                terminal_values: match terminal {
                    Terminal::Lqr => None,
                    Terminal::Value => Some(
                        value::expected_cost(
                            &chain(),
                            on.costs,
                            discount,
                            None,
                            goal.at_end(),
                            None,
                        )
                        .values,
                    ),
                },
                tail: 0,
            }),
            _ => None,
        };
        Ok(Self {
            lqr,
            sampler,
            region: None,
        })
    }

    /// The value planner's local LQR (`kind` a value planner with one) on
    /// `on`'s readout, and the region where it holds the goal, estimated
    /// from `starts` (rows of D).
    pub(super) fn hybrid(
        kind: PlannerKind,
        goal: &Goal,
        on: &Imagined<'_>,
        starts: &[f32],
    ) -> Result<Self> {
        let (PlannerKind::Value { discount, .. }, Some(local)) = (kind, kind.local()) else {
            unreachable!("only a value planner with a local controller is a hybrid");
        };
        let lqr = Lqr::compile(
            &on.predictor,
            on.n_actions,
            on.target,
            goal.precision(),
            discount,
            local.action_cost,
        )?;
        let level = hybrid::region(&lqr, &on.predictor, on.n_actions, on.target, starts);
        Ok(Self {
            lqr,
            sampler: None,
            region: Some(level),
        })
    }

    /// The LQR planner's tables: at each unit's codebook vector `w_s`,
    /// `Q(s, a) = V(u'_a)` of the one-step prediction and
    /// `V(s) = min_a Q(s, a)`.
    pub(super) fn lqr_tables(
        &self,
        som: &Som,
        n_actions: usize,
        predictor: &Predictor<'_>,
    ) -> Tables {
        let n = som.grid().len();
        let mut q = vec![0.0; n_actions * n];
        let mut values = vec![0.0; n];
        let mut choices = vec![0u8; n];
        let mut scratch = LqrScratch::new(predictor, n_actions);
        let (mut unit, mut qa) = (vec![0.0; som.dim()], vec![0.0; n_actions]);
        for s in 0..n {
            som.unit_into(s, &mut unit);
            let (a, v) = self
                .lqr
                .choose(predictor, &unit, None, &mut scratch, &mut qa);
            for (action, &value) in qa.iter().enumerate() {
                q[action * n + s] = value;
            }
            values[s] = v;
            choices[s] = a as u8;
        }
        Tables {
            q,
            values,
            choices,
            iterations: 1,
        }
    }
}

impl Planner {
    /// What the model-predictive search scores against.
    pub(super) fn scored<'a>(
        &'a self,
        predictor: Predictor<'a>,
        model: &'a ModelControl,
    ) -> mpc::Scored<'a, mpc::AtGoal<'a>> {
        mpc::Scored {
            predictor,
            n_actions: self.table.n_actions(),
            objective: mpc::AtGoal {
                lqr: &model.lqr,
                target: &self.target,
                precision: self.goal.precision(),
            },
        }
    }

    /// The decisions (LQR's, the hybrid's or a point chain's) from `u` for
    /// `steps` steps on the readout, with `cost` the start's.
    pub(super) fn decision_rollout(
        &self,
        rollouts: &Rollouts,
        u: &[f32],
        steps: usize,
        cost: f64,
    ) -> rollout::Best {
        let predictor = rollouts.predictor(&self.som);
        let inputs = rollouts.inputs(&self.som);
        let n_actions = self.table.n_actions();
        let d = self.som.dim();
        let mut scratch = self.scratch();
        let mut buffers = PredictorScratch::new(&self.som);
        let mut states = vec![0.0f32; steps * d];
        let mut actions = Vec::with_capacity(steps);
        let mut current = u.to_vec();
        for row in states.chunks_exact_mut(d) {
            let a = self.decide(&current, &mut scratch);
            // A chain stepped by the readout on `(u, v_a)` plans its own
            // decisions on it; LQR's are planned on the readout it was
            // compiled on.
            match inputs.as_ref().filter(|_| !self.lqr_decides(&current)) {
                Some(inputs) => inputs.step(&current, a, n_actions, &mut buffers, row),
                None => predictor.step(&current, a, &mut buffers, row),
            };
            actions.push(a);
            current.copy_from_slice(row);
        }
        rollout::Best {
            actions,
            states,
            cost,
        }
    }
}
