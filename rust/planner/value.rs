//! Expected cost on the learned Markov chain: value iteration, or
//! finite-horizon dynamic programming.
//!
//! With the chain `P_a(s' | s)` (the learned `T_a`, columns clipped at zero and
//! renormalised), the unit costs `c` and a discount `beta`:
//!
//! ```text
//! V_0 = 0
//! Q_k(s, a) = sum_s' P_a(s' | s) (c(s') + beta V_{k-1}(s'))
//! V_k(s) = min_a Q_k(s, a)
//! ```
//!
//! With a horizon `H` the planner stops after `H` backups and keeps the best
//! action of every step to go (a time-varying policy). Without one it iterates
//! until `max_s |V_k(s) - V_{k-1}(s)| <= VALUE_TOLERANCE * max_s V_k(s)`
//! (`beta < 1` makes the backup a contraction, so this happens) and keeps the
//! stationary policy of the last backup. Each backup is `K * N` dot products
//! of length N; `c + beta V` is formed once per backup in float32, the
//! precision of the chain.

use super::{MAX_VALUE_ITERATIONS, Tables, VALUE_TOLERANCE, greedy};
use crate::kernels;
use crate::transitions::MarkovChain;

pub(super) fn expected_cost(
    chain: &MarkovChain,
    costs: &[f64],
    discount: f64,
    horizon: Option<usize>,
) -> Tables {
    let (n, k) = (chain.n_units(), chain.n_actions());
    let backups = horizon.unwrap_or(MAX_VALUE_ITERATIONS);
    let rows = horizon.unwrap_or(1);
    let mut q = vec![0.0; k * n];
    let mut values = vec![0.0; n];
    let mut next_values = vec![0.0; n];
    let mut choices = vec![0u8; rows * n];
    let mut z = vec![0.0f32; n];
    let mut iterations = 0;
    while iterations < backups {
        for ((z, &c), &v) in z.iter_mut().zip(costs).zip(&values) {
            *z = (c + discount * v) as f32;
        }
        for (a, row) in q.chunks_exact_mut(n).enumerate() {
            for (s, q) in row.iter_mut().enumerate() {
                *q = f64::from(kernels::dot(chain.column(a, s), &z));
            }
        }
        let row = if horizon.is_some() { iterations } else { 0 };
        greedy(
            &q,
            n,
            &mut choices[row * n..(row + 1) * n],
            &mut next_values,
        );
        std::mem::swap(&mut values, &mut next_values);
        iterations += 1;
        if horizon.is_none() {
            let change = values
                .iter()
                .zip(&next_values)
                .fold(0.0f64, |m, (v, w)| m.max((v - w).abs()));
            let scale = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if change <= VALUE_TOLERANCE * scale {
                break;
            }
        }
    }
    Tables {
        q,
        values,
        choices,
        iterations,
    }
}
