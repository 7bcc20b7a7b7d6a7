//! Expected cost on the learned Markov chain: value iteration, or
//! finite-horizon dynamic programming.
//!
//! With the chain `P_a(s' | s)` (the learned `T_a`, columns clipped at zero and
//! renormalised), the unit costs `c` and a discount `beta`:
//!
//! ```text
//! Q(s, a) = sum_s' P_a(s' | s) (c(s') + beta V(s')),   V(s) = min_a Q(s, a)
//! ```
//!
//! With a horizon `H` the planner makes `H` backups of all units from
//! `V_0 = 0` (backward induction) and keeps the best action of every step to
//! go, a time-varying policy.
//!
//! Without one it finds the fixed point, from `V = c / (1 - beta)` or from
//! the values of the planner it refreshes, by Gauss-Seidel sweeps that solve
//! each unit's self-transition exactly. A unit persists for several steps
//! (`p = P_a(s | s)` is large), so plain backups would crawl; but at the
//! fixed point `V(s) = min_a (p_a c(s) + r_a) / (1 - beta p_a)`, with
//! `r_a = sum_{s' != s} P_a(s' | s) (c(s') + beta V(s'))` (if `a*` attains the
//! minimum, `Q(s, a) - V(s) = (1 - beta p_a) (f_a - V(s)) >= 0` for every `a`,
//! with equality at `a*`). Sweeping units in order with that update and the
//! values already updated converges to the same fixed point in far fewer
//! sweeps; they stop when the contraction bound puts every value within
//! [`VALUE_TOLERANCE`](super::VALUE_TOLERANCE) of the largest. A last sweep
//! computes `Q` from the converged `V`, and the policy and values from `Q`.
//!
//! Each sweep is `K * N` dot products of length N, over `c + beta V` kept in
//! float32, the precision of the chain.
//!
//! Where the chain knows how episodes end ([`MarkovChain::ends`]: `tau_s`,
//! the chance that entering `s` ends the episode), the goal's
//! [`AtEnd`](super::goal::AtEnd) says what an end costs: with `Stay` the agent
//! stays in the state it ended in and pays its cost at every step left,
//! `c(s) S` with `S = sum_{i < h} beta^i` for `h` steps left (`1 / (1 - beta)`
//! without a horizon); with `Stop` the episode is over, `S = 0`. Entering `s`
//! then costs
//!
//! ```text
//! z(s) = (1 - tau_s) (c(s) + beta V(s)) + tau_s c(s) S = c~(s) + beta~(s) V(s),
//! c~(s) = c(s) (1 - tau_s + tau_s S),   beta~(s) = beta (1 - tau_s)
//! ```
//!
//! the same form as without ends with a cost and a discount per unit, so the
//! sweeps and their exact self-transition step carry over with `c~` and
//! `beta~(s)` (and the contraction bound with `beta >= beta~`). Without ends
//! `c~ = c` and `beta~ = beta`: the planner computes what it always did.

use super::goal::AtEnd;
use super::{MAX_VALUE_ITERATIONS, Tables, VALUE_TOLERANCE, greedy};
use crate::kernels;
use crate::transitions::MarkovChain;

/// The value planner's tables; value iteration starts from `start` when
/// given (a refresh), from `V = 0` otherwise.
pub(super) fn expected_cost(
    chain: &MarkovChain,
    costs: &[f64],
    discount: f64,
    horizon: Option<usize>,
    at_end: AtEnd,
    start: Option<&[f64]>,
) -> Tables {
    match horizon {
        Some(horizon) => backward_induction(chain, costs, discount, horizon, at_end),
        None => fixed_point(chain, costs, discount, at_end, start),
    }
}

/// What entering each unit costs with `steps` left (None: no horizon):
/// `z(s) = cost[s] + discount[s] V(s)` (see the module).
pub(super) struct Entering {
    pub(super) cost: Vec<f64>,
    pub(super) discount: Vec<f64>,
}

impl Entering {
    pub(super) fn new(
        chain: &MarkovChain,
        costs: &[f64],
        beta: f64,
        steps: Option<usize>,
        at_end: AtEnd,
    ) -> Self {
        let Some(ends) = chain.ends() else {
            return Self {
                cost: costs.to_vec(),
                discount: vec![beta; costs.len()],
            };
        };
        // S = sum_{i < h} beta^i, the cost multiple of an end with h steps left.
        let stay = match (at_end, steps) {
            (AtEnd::Stop, _) => 0.0,
            (AtEnd::Stay, None) => 1.0 / (1.0 - beta),
            (AtEnd::Stay, Some(h)) if beta == 1.0 => h as f64,
            (AtEnd::Stay, Some(h)) => (1.0 - beta.powi(h as i32)) / (1.0 - beta),
        };
        let (cost, discount) = costs
            .iter()
            .zip(ends)
            .map(|(&c, &tau)| {
                let tau = f64::from(tau);
                (c * (1.0 - tau + tau * stay), beta * (1.0 - tau))
            })
            .unzip();
        Self { cost, discount }
    }

    /// `z = c~ + beta~ V` in the chain's precision.
    fn lookahead(&self, values: &[f64], z: &mut [f32]) {
        for (s, (z, &v)) in z.iter_mut().zip(values).enumerate() {
            *z = (self.cost[s] + self.discount[s] * v) as f32;
        }
    }
}

/// `Q(s, a) = P_a(. | s) . z` for every action and unit.
fn backup(chain: &MarkovChain, z: &[f32], q: &mut [f64]) {
    let n = chain.n_units();
    for (a, row) in q.chunks_exact_mut(n).enumerate() {
        for (s, q) in row.iter_mut().enumerate() {
            *q = f64::from(kernels::dot(chain.column(a, s), z));
        }
    }
}

fn backward_induction(
    chain: &MarkovChain,
    costs: &[f64],
    discount: f64,
    horizon: usize,
    at_end: AtEnd,
) -> Tables {
    let (n, k) = (chain.n_units(), chain.n_actions());
    let mut q = vec![0.0; k * n];
    let mut values = vec![0.0; n];
    let mut choices = vec![0u8; horizon * n];
    let mut z = vec![0.0f32; n];
    for step in 0..horizon {
        // Entering a unit now leaves `step + 1` steps: this one and those of `values`.
        Entering::new(chain, costs, discount, Some(step + 1), at_end).lookahead(&values, &mut z);
        backup(chain, &z, &mut q);
        greedy(&q, n, &mut choices[step * n..(step + 1) * n], &mut values);
    }
    Tables {
        q,
        values,
        choices,
        iterations: horizon,
    }
}

fn fixed_point(
    chain: &MarkovChain,
    costs: &[f64],
    discount: f64,
    at_end: AtEnd,
    start: Option<&[f64]>,
) -> Tables {
    let (n, k) = (chain.n_units(), chain.n_actions());
    // Any start reaches the fixed point; `c / (1 - beta)`, the cost of staying
    // at a unit forever, is close to it where units persist, and took 40 %
    // fewer sweeps than `V = 0` on the paper's model (criterion `compile_value`).
    let mut values = start.map_or_else(
        || costs.iter().map(|c| c / (1.0 - discount)).collect(),
        <[f64]>::to_vec,
    );
    let entering = Entering::new(chain, costs, discount, None, at_end);
    let mut z = vec![0.0f32; n];
    entering.lookahead(&values, &mut z);
    let sweeps = gauss_seidel(&mut values, discount, |s, _| {
        let mut best = f64::INFINITY;
        for a in 0..k {
            let column = chain.column(a, s);
            let stay = f64::from(column[s]);
            let rest = f64::from(kernels::dot(column, &z)) - stay * f64::from(z[s]);
            best = best.min((stay * entering.cost[s] + rest) / (1.0 - entering.discount[s] * stay));
        }
        z[s] = (entering.cost[s] + entering.discount[s] * best) as f32;
        best
    });
    let mut q = vec![0.0; k * n];
    backup(chain, &z, &mut q);
    greedy_tables(q, values, sweeps)
}

/// Gauss-Seidel sweeps over the units, `V(s) <- best_at(s, V)` in order with
/// the values already updated, until the contraction bound
/// `beta / (1 - beta) * (change of the last sweep)` puts every value within
/// [`VALUE_TOLERANCE`] of the largest (or [`MAX_VALUE_ITERATIONS`] sweeps);
/// returns the sweeps made.
pub(super) fn gauss_seidel(
    values: &mut [f64],
    discount: f64,
    mut best_at: impl FnMut(usize, &[f64]) -> f64,
) -> usize {
    let mut sweeps = 0;
    while sweeps < MAX_VALUE_ITERATIONS {
        sweeps += 1;
        let mut change = 0.0f64;
        for s in 0..values.len() {
            let best = best_at(s, values);
            change = change.max((best - values[s]).abs());
            values[s] = best;
        }
        let scale = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if change * discount / (1.0 - discount) <= VALUE_TOLERANCE * scale {
            break;
        }
    }
    sweeps
}

/// The tables of the action values `q` (K x N): the greedy choices, `values`
/// set to `min_a Q(s, a)`, after `sweeps` sweeps.
pub(super) fn greedy_tables(q: Vec<f64>, mut values: Vec<f64>, sweeps: usize) -> Tables {
    let mut choices = vec![0u8; values.len()];
    greedy(&q, values.len(), &mut choices, &mut values);
    Tables {
        q,
        values,
        choices,
        iterations: sweeps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transitions::{Ends, Transitions};

    /// `NEXT[a][s]`: from 0, action 0 moves to the safe unit 1 and action 1
    /// to the goal unit 2; 1 and 3 stay, 2 moves on to the costly unit 3
    /// (both actions alike from 1, 2 and 3).
    const NEXT: [[usize; 4]; 2] = [[1, 1, 3, 3], [2, 1, 3, 3]];
    const COSTS: [f64; 4] = [2.0, 1.0, 0.0, 4.0];

    /// The deterministic chain of [`NEXT`], where entering unit `s` ends the
    /// episode with probability `tau[s]` when `ends` is given.
    fn chain(tau: Option<[f32; 4]>) -> MarkovChain {
        let mut t = vec![0.0f32; 2 * 16];
        for (a, next) in NEXT.iter().enumerate() {
            for (s, &to) in next.iter().enumerate() {
                t[a * 16 + to * 4 + s] = 1.0; // row-major [a, next, current]
            }
        }
        let ends = tau.map(|tau| Ends::from_vec(tau.to_vec()).unwrap());
        Transitions::from_row_major(&t, 2, 4)
            .unwrap()
            .chain()
            .with_ends(ends.as_ref())
    }

    /// Plain backups of `V(s) = min_a z(next_a(s))`,
    /// `z(s) = (1 - tau_s) (c(s) + beta V(s)) + tau_s c(s) S`, with `h` steps
    /// (or, without a horizon, to the fixed point, `S = 1 / (1 - beta)`);
    /// `S = 0` when `stop`.
    fn reference(tau: [f64; 4], beta: f64, horizon: Option<usize>, stop: bool) -> Vec<f64> {
        reference_with(COSTS, tau, beta, horizon, stop)
    }

    fn reference_with(
        costs: [f64; 4],
        tau: [f64; 4],
        beta: f64,
        horizon: Option<usize>,
        stop: bool,
    ) -> Vec<f64> {
        let mut v = vec![0.0; 4];
        for h in 1..=horizon.unwrap_or(5000) {
            let stay = if stop {
                0.0
            } else if horizon.is_some() {
                (0..h).map(|i| beta.powi(i as i32)).sum::<f64>()
            } else {
                1.0 / (1.0 - beta)
            };
            let z: Vec<f64> = (0..4)
                .map(|s| (1.0 - tau[s]) * (costs[s] + beta * v[s]) + tau[s] * costs[s] * stay)
                .collect();
            v = (0..4).map(|s| z[NEXT[0][s]].min(z[NEXT[1][s]])).collect();
        }
        v
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-3 * w.abs().max(1.0),
                "{got:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn an_end_at_the_goal_makes_it_worth_reaching() {
        let beta = 0.9;
        // Without ends the goal leads on to the costly unit: the safe unit wins.
        let plain = expected_cost(&chain(None), &COSTS, beta, None, AtEnd::Stay, None);
        assert_close(&plain.values, &reference([0.0; 4], beta, None, false));
        assert_eq!(plain.choices[0], 0);
        // Where entering the goal ends the episode, reaching it is best.
        let tau = [0.0, 0.0, 1.0, 0.0];
        let ended = expected_cost(
            &chain(Some([0.0, 0.0, 1.0, 0.0])),
            &COSTS,
            beta,
            None,
            AtEnd::Stay,
            None,
        );
        assert_close(&ended.values, &reference(tau, beta, None, false));
        assert_eq!(ended.choices[0], 1);
        assert!(ended.values[0].abs() < 1e-9, "{:?}", ended.values);
        // Ends of probability 1/2 everywhere: the same fixed point as plain backups.
        let half = [0.5; 4];
        let tables = expected_cost(
            &chain(Some([0.5; 4])),
            &COSTS,
            beta,
            None,
            AtEnd::Stay,
            None,
        );
        assert_close(&tables.values, &reference(half, beta, None, false));
    }

    #[test]
    fn with_a_horizon_an_end_costs_the_steps_left() {
        for h in 1..8 {
            for beta in [0.9, 1.0] {
                let tables = expected_cost(
                    &chain(Some([0.5; 4])),
                    &COSTS,
                    beta,
                    Some(h),
                    AtEnd::Stay,
                    None,
                );
                assert_close(&tables.values, &reference([0.5; 4], beta, Some(h), false));
            }
        }
    }

    #[test]
    fn a_goal_that_stops_at_an_end_pays_nothing_after_it() {
        let costs = [2.0, 1.0, 3.0, 4.0];
        let tau = [0.0, 0.0, 0.8, 0.0];
        let chained = chain(Some([0.0, 0.0, 0.8, 0.0]));
        for horizon in [None, Some(1), Some(4)] {
            let stay = expected_cost(&chained, &costs, 0.9, horizon, AtEnd::Stay, None);
            let stop = expected_cost(&chained, &costs, 0.9, horizon, AtEnd::Stop, None);
            let want = reference_with(costs, tau, 0.9, horizon, true);
            assert_close(&stop.values, &want);
            if horizon.is_none() {
                // Unit 2 ends the episode 80 % of the time: stopping there is
                // cheap, staying there (cost 3 forever) is not.
                assert_eq!((stay.choices[0], stop.choices[0]), (0, 1));
            }
        }
        // Without learned ends both are the plain chain.
        let plain = chain(None);
        let stay = expected_cost(&plain, &costs, 0.9, None, AtEnd::Stay, None);
        let stop = expected_cost(&plain, &costs, 0.9, None, AtEnd::Stop, None);
        assert_eq!(stay.values, stop.values);
    }
}
