//! Searches on the mode walk `s -> next_a(s)`, exact by dynamic programming.
//!
//! The paper's tau-step search scores a sequence by its final state only:
//!
//! ```text
//! V_0(s) = c(s)
//! Q_k(s, a) = V_{k-1}(next_a(s)),   V_k(s) = min_a Q_k(s, a)
//! ```
//!
//! The path search scores every state along the walk, discounted:
//!
//! ```text
//! V_0(s) = 0
//! Q_k(s, a) = c(next_a(s)) + beta V_{k-1}(next_a(s)),   V_k(s) = min_a Q_k(s, a)
//! ```
//!
//! With `choice_k(s) = argmin_a Q_k(s, a)` (lowest action on ties), the
//! sequence read off `choice_H, choice_{H-1}, ...` from `s*(u_0)` is the
//! lexicographically first optimal one: what exhaustive enumeration of all
//! `K^H` sequences in lexicographic order with a strict `<` returns, at
//! `H * K * N` table look-ups.

use super::{Tables, greedy};
use crate::transitions::NextUnits;

/// The paper's search: the cost of the final state after `horizon` steps.
pub(super) fn final_cost(table: &NextUnits, costs: &[f64], horizon: usize) -> Tables {
    backward(table, horizon, costs.to_vec(), |_, v| v)
}

/// The discounted cost summed along the walk, `horizon` steps.
pub(super) fn path_cost(table: &NextUnits, costs: &[f64], horizon: usize, discount: f64) -> Tables {
    backward(table, horizon, vec![0.0; costs.len()], |next, v| {
        costs[next] + discount * v
    })
}

/// `horizon` backups `Q_k(s, a) = backup(next_a(s), V_{k-1}(next_a(s)))`
/// from `V_0 = values`.
fn backward(
    table: &NextUnits,
    horizon: usize,
    mut values: Vec<f64>,
    backup: impl Fn(usize, f64) -> f64,
) -> Tables {
    let (n, k) = (table.n_units(), table.n_actions());
    let mut q = vec![0.0; k * n];
    let mut next_values = vec![0.0; n];
    let mut choices = vec![0u8; horizon * n];
    for step in 0..horizon {
        for (a, row) in q.chunks_exact_mut(n).enumerate() {
            for (s, q) in row.iter_mut().enumerate() {
                let next = table.next(a, s);
                *q = backup(next, values[next]);
            }
        }
        greedy(
            &q,
            n,
            &mut choices[step * n..(step + 1) * n],
            &mut next_values,
        );
        std::mem::swap(&mut values, &mut next_values);
    }
    Tables {
        q,
        values,
        choices,
        iterations: horizon,
    }
}
