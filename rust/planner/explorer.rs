//! Exploration planned on the model: towards what the readouts know least.
//!
//! Random pushes (the paper's) and the one-step curiosity of
//! [`crate::explore`] look no further than the next state. An explorer plans
//! several chain steps ahead. On the chain synthesised from the readouts
//! ([`super::chain`]), every option `(a, s)` (action `a` held from unit `s`)
//! earns the novelty bonus
//!
//! ```text
//! b_a(s) = W_0 / (W(a, s) + W_0)
//! ```
//!
//! with `W(a, s)` the readout's neighbourhood-weighted count of transitions of
//! `a` at `s` and `W_0` the `support` at which an option counts as half known:
//! 1 for an option never tried, towards 0 as its data grows. The explorer
//! maximises the discounted novelty it expects to collect,
//!
//! ```text
//! U(s) = max_a Q(s, a),   Q(s, a) = b_a(s) + sum_s' M_a(s', s) U(s'),
//! ```
//!
//! with `M_a` the chain's discounted landings (learned episode ends included:
//! an end collects nothing more). This is count-based optimism planned on a
//! model, in the manner of MBIE-EB (Strehl & Littman, 2008): the explorer
//! heads for the options the data lacks even where they lie several chain
//! steps away. It is the value planner's semi-Markov value iteration on the
//! costs `-b_a(s)`, over the landings a goal's readout chain has. The chain is
//! synthesised for a goal without precision, whose costs are all zero, so no
//! goal enters.

use super::chain::{self, Chain};
use super::{Planner, PlannerSpec, Tables};
use crate::error::{Result, check_rows, check_vector, value_error};
use crate::readout::ReadoutStats;
use crate::som::Som;

/// `W_0` of an explorer when none is given.
pub const DEFAULT_SUPPORT: f64 = 10.0;

/// Exploration compiled on a model (see the module): the novelty bonuses,
/// the values they give, and the greedy action of every unit, with the copy
/// of the map it recognises on (a model that goes on learning does not
/// change it).
#[derive(Clone, Debug, PartialEq)]
pub struct Explorer {
    som: Som,
    support: f64,
    /// `b_a(s)` at `[a * N + s]`.
    bonus: Vec<f64>,
    /// `Q(s, a)` at `[a * N + s]`.
    q: Vec<f64>,
    values: Vec<f64>,
    choices: Vec<u8>,
    iterations: usize,
}

/// Fails unless `spec` plans on a readout chain without a local controller,
/// and `support` is positive and finite.
pub(crate) fn check(spec: &PlannerSpec, support: f64) -> Result<()> {
    if !matches!(spec.kind.chain(), Some(Chain::Readout(_))) || spec.kind.local().is_some() {
        return Err(value_error!(
            "an explorer plans on a value planner's readout chain (chain=\"readout\") without a \
             local controller, got {}",
            spec.kind.description()
        ));
    }
    if spec.kind.neighbours().is_some_and(|k| k > 1) {
        return Err(value_error!(
            "an explorer decides by its winner's action and takes no neighbours"
        ));
    }
    if !(support > 0.0 && support.is_finite()) {
        return Err(value_error!(
            "support (W_0, the count at which an option is half known) must be positive and \
             finite, got {support}"
        ));
    }
    Ok(())
}

impl Explorer {
    /// The explorer on `planner`'s readout chain (compiled for a goal without
    /// precision by [`crate::SapSom::explorer`]), with the bonuses from
    /// `stats` and `W_0 = support`.
    pub(crate) fn new(planner: &Planner, stats: &ReadoutStats, support: f64) -> Self {
        let semi = &planner
            .synthesised()
            .expect("an explorer's planner plans on a readout chain")
            .chain;
        let (n, k) = (semi.n_units(), semi.n_actions());
        let bonus: Vec<f64> = (0..k * n)
            .map(|c| support / (stats.weight(c / n, c % n) + support))
            .collect();
        let discount = planner
            .kind
            .discount()
            .expect("a value planner has a discount");
        let costs = bonus.iter().map(|b| -b).collect();
        let Tables {
            q,
            values,
            choices,
            iterations,
        } = chain::semi_fixed_point(&semi.with_costs(costs), discount, None);
        Self {
            som: planner.som.clone(),
            support,
            bonus,
            q: q.into_iter().map(|q| -q).collect(),
            values: values.into_iter().map(|v| -v).collect(),
            choices,
            iterations,
        }
    }

    /// The most promising action from `u`: the greedy action of its winner.
    pub fn act(&self, u: &[f32]) -> Result<usize> {
        check_vector("state", u, self.som.dim())?;
        Ok(self.act_unchecked(u))
    }

    /// [`Self::act`] for each row of `states`.
    pub fn act_batch(&self, states: &[f32]) -> Result<Vec<usize>> {
        Ok(check_rows("states", states, self.som.dim())?
            .map(|u| self.act_unchecked(u))
            .collect())
    }

    fn act_unchecked(&self, u: &[f32]) -> usize {
        usize::from(self.choices[self.som.winner(u, &mut [])])
    }

    /// The dimension of the states it decides on.
    pub fn dim(&self) -> usize {
        self.som.dim()
    }

    /// `W_0`.
    pub fn support(&self) -> f64 {
        self.support
    }

    /// `b_a(s)` at `[a * N + s]`.
    pub fn bonus(&self) -> &[f64] {
        &self.bonus
    }

    /// `Q(s, a)` at `[a * N + s]`: the discounted novelty expected after
    /// taking `a` at `s`.
    pub fn q_values(&self) -> &[f64] {
        &self.q
    }

    /// `U(s) = max_a Q(s, a)`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The greedy action of every unit.
    pub fn choices(&self) -> &[u8] {
        &self.choices
    }

    /// Sweeps of value iteration it took.
    pub fn iterations(&self) -> usize {
        self.iterations
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::{ChainKind, PlannerKind, PlannerOptions};

    fn value(options: PlannerOptions) -> PlannerSpec {
        PlannerSpec::new(PlannerKind::from_name("value", options).unwrap(), None).unwrap()
    }

    #[test]
    fn an_explorer_needs_a_readout_chain_without_a_local_controller_and_a_positive_support() {
        let readout = PlannerOptions {
            chain: Some(ChainKind::Readout),
            ..Default::default()
        };
        assert!(check(&value(readout), DEFAULT_SUPPORT).is_ok());
        assert!(check(&value(PlannerOptions::default()), DEFAULT_SUPPORT).is_err());
        let hybrid = PlannerOptions {
            local: true,
            ..readout
        };
        assert!(check(&value(hybrid), DEFAULT_SUPPORT).is_err());
        for support in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(check(&value(readout), support).is_err(), "{support}");
        }
    }
}
