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

use sapsom_infer::kernels;

use crate::som::Som;

/// Most neighbours a decision may read (a policy artifact holds at most
/// [`sapsom_infer::format::MAX_NEIGHBOURS`]).
pub const MAX_NEIGHBOURS: usize = 1024;

/// Buffers an interpolated decision reuses: the nearest units.
#[derive(Clone, Debug, Default)]
pub(crate) struct NeighbourScratch {
    nearest: Vec<(f32, usize)>,
}

/// `argmin_a Q~(u, a)` over the `k` units nearest the checked state `u`
/// (see the module; the winner's values alone where a distance overflows
/// f32), with `q` the action values at `[a * N + s]`: the policy artifact's
/// decision ([`kernels::interpolated_decision`]), so that an `interpolated`
/// artifact decides the same bits.
pub(crate) fn interpolated_action(
    som: &Som,
    q: &[f64],
    k: usize,
    u: &[f32],
    scratch: &mut NeighbourScratch,
) -> usize {
    let n = som.grid().len();
    let nearest = &mut scratch.nearest;
    nearest.resize(k.min(n), (0.0, 0));
    kernels::interpolated_decision(som.codebook().as_slice(), n, som.weights(), u, q, nearest)
}
