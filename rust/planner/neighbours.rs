//! Deciding between units: the value planner's action values interpolated
//! over the units nearest the state.
//!
//! A unit's action is the best for its cell as a whole, so a state near the
//! border of a cell takes the action of a cell whose other side may need
//! another (a pendulum turning at the end of a swing, an acrobot's links
//! about to reverse). With `k > 1` neighbours a decision from `u` reads the
//! action values of the `k` units nearest `u`, weighted by inverse distance
//! (Shepard's interpolation):
//!
//! ```text
//! Q~(u, a) = sum_{s in N_k(u)} w_s(u) Q(s, a),
//! w_s(u)   = d_s(u)^-1 / sum_{s' in N_k(u)} d_s'(u)^-1,   d_s(u) = ||u - w_s||^2
//! ```
//!
//! in the recognition metric, and takes `argmin_a Q~(u, a)` (the lowest
//! action on ties). A state on a codebook vector (`d_s = 0`) takes that
//! unit's values alone; `k = 1` is the winner's own action, the table's.

use crate::som::Som;

/// Most neighbours a decision may read.
pub const MAX_NEIGHBOURS: usize = 1024;

/// Buffers an interpolated decision reuses.
#[derive(Clone, Debug, Default)]
pub(crate) struct NeighbourScratch {
    distances: Vec<f32>,
    order: Vec<usize>,
    q: Vec<f64>,
}

/// `argmin_a Q~(u, a)` over the `k` units nearest the checked state `u`
/// (see the module), with `q` the action values at `[a * N + s]`; None where
/// a distance overflows f32 (the caller falls back to the winner's action).
pub(crate) fn interpolated_action(
    som: &Som,
    q: &[f64],
    k: usize,
    u: &[f32],
    scratch: &mut NeighbourScratch,
) -> Option<usize> {
    let n = som.grid().len();
    let k = k.min(n);
    let NeighbourScratch {
        distances,
        order,
        q: qa,
    } = scratch;
    distances.resize(n, 0.0);
    som.squared_distances(u, distances);
    if distances.iter().any(|d| !d.is_finite()) {
        return None;
    }
    order.clear();
    order.extend(0..n);
    // Ties go to the lower index, so a decision does not depend on the sort.
    let nearer = |&i: &usize, &j: &usize| distances[i].total_cmp(&distances[j]).then(i.cmp(&j));
    if k < n {
        order.select_nth_unstable_by(k - 1, nearer);
    }
    let nearest = &order[..k];
    let n_actions = q.len() / n;
    qa.clear();
    qa.resize(n_actions, 0.0);
    match nearest.iter().find(|&&s| distances[s] == 0.0) {
        Some(&on) => {
            for (a, v) in qa.iter_mut().enumerate() {
                *v = q[a * n + on];
            }
        }
        None => {
            let total: f64 = nearest.iter().map(|&s| 1.0 / f64::from(distances[s])).sum();
            for &s in nearest {
                let w = 1.0 / f64::from(distances[s]) / total;
                for (a, v) in qa.iter_mut().enumerate() {
                    *v += w * q[a * n + s];
                }
            }
        }
    }
    Some(
        qa.iter()
            .enumerate()
            .fold(0, |best, (a, &v)| if v < qa[best] { a } else { best }),
    )
}
