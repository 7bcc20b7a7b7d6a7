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
    start: Option<&[f64]>,
) -> Tables {
    match horizon {
        Some(horizon) => backward_induction(chain, costs, discount, horizon),
        None => fixed_point(chain, costs, discount, start),
    }
}

/// `z = c + beta V` in the chain's precision.
fn lookahead(costs: &[f64], discount: f64, values: &[f64], z: &mut [f32]) {
    for ((z, &c), &v) in z.iter_mut().zip(costs).zip(values) {
        *z = (c + discount * v) as f32;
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

fn backward_induction(chain: &MarkovChain, costs: &[f64], discount: f64, horizon: usize) -> Tables {
    let (n, k) = (chain.n_units(), chain.n_actions());
    let mut q = vec![0.0; k * n];
    let mut values = vec![0.0; n];
    let mut choices = vec![0u8; horizon * n];
    let mut z = vec![0.0f32; n];
    for step in 0..horizon {
        lookahead(costs, discount, &values, &mut z);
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

fn fixed_point(chain: &MarkovChain, costs: &[f64], discount: f64, start: Option<&[f64]>) -> Tables {
    let (n, k) = (chain.n_units(), chain.n_actions());
    // Any start reaches the fixed point; `c / (1 - beta)`, the cost of staying
    // at a unit forever, is close to it where units persist, and took 40 %
    // fewer sweeps than `V = 0` on the paper's model (criterion `compile_value`).
    let mut values = start.map_or_else(
        || costs.iter().map(|c| c / (1.0 - discount)).collect(),
        <[f64]>::to_vec,
    );
    let mut z = vec![0.0f32; n];
    lookahead(costs, discount, &values, &mut z);
    let mut sweeps = 0;
    while sweeps < MAX_VALUE_ITERATIONS {
        sweeps += 1;
        let mut change = 0.0f64;
        for s in 0..n {
            let mut best = f64::INFINITY;
            for a in 0..k {
                let column = chain.column(a, s);
                let stay = f64::from(column[s]);
                let rest = f64::from(kernels::dot(column, &z)) - stay * f64::from(z[s]);
                best = best.min((stay * costs[s] + rest) / (1.0 - discount * stay));
            }
            change = change.max((best - values[s]).abs());
            values[s] = best;
            z[s] = (costs[s] + discount * best) as f32;
        }
        let scale = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if change * discount / (1.0 - discount) <= VALUE_TOLERANCE * scale {
            break;
        }
    }
    let mut q = vec![0.0; k * n];
    backup(chain, &z, &mut q);
    let mut choices = vec![0u8; n];
    greedy(&q, n, &mut choices, &mut values);
    Tables {
        q,
        values,
        choices,
        iterations: sweeps,
    }
}
