//! Global and local together: the value planner's plan on the chain far
//! from the goal, the goal's LQR ([`super::lqr`]) near it, switched where
//! LQR is known, on the model, to hold the goal.
//!
//! A chain of units is coarse where the goal needs precision (a pendulum
//! held upright), and LQR's linearisation is local. LQR's cost-to-go
//! `V(u) = z^T P z` is a Lyapunov function of its closed loop where the loop
//! converges, so the region where LQR holds the goal is estimated on the
//! model as the largest level set `{u : V(u) <= l}` on which the closed loop's
//! one-step prediction `f(u)` (the readout, under LQR's action) decreases
//! `V`, but in the band about the goal that discrete actions chatter in:
//!
//! ```text
//! V(f(u)) < V(u)   or   V(f(u)) - V(g) <= b,
//! b = max_{x in the goal's unit} V(f(x)) - V(g)
//! ```
//!
//! with `b` the excess that the points of the goal's own unit (see
//! [`super::chain`]) reach in one step. On such a level set the loop cannot
//! leave it and falls to the band. The starts are every unit's points, in
//! order of increasing `V`; `l` is `V` of the first that breaks the rule
//! (the largest `V` when none does). One-step predictions are the readout's
//! most accurate (a rollout drifts, a state of `(cos theta, sin theta)` off
//! its circle), so the estimate does not depend on how far the model can be
//! rolled out. A decision from `u` is LQR's when `V(u) <= l`, the chain's
//! otherwise.

use super::lqr::{Lqr, LqrScratch};
use crate::readout::Predictor;

/// The level `l` of the region where `lqr` holds its goal `target` on
/// `predictor` (see the module), estimated from `starts` (rows of D, flat);
/// `-inf` (never LQR) without a start.
pub(super) fn region(
    lqr: &Lqr,
    predictor: &Predictor<'_>,
    n_actions: usize,
    target: &[f32],
    starts: &[f32],
) -> f64 {
    let d = predictor.som.dim();
    let som = predictor.som;
    let at_goal = lqr.value_f32(target);
    let mut step = ClosedLoop::new(lqr, predictor, n_actions);
    let mut distances = vec![0.0; som.grid().len()];
    let goal_unit = som.winner(target, &mut distances);
    let mut band = step.next_value(target) - at_goal;
    let mut order = Vec::with_capacity(starts.len() / d);
    for (i, x) in starts.chunks_exact(d).enumerate() {
        let v = lqr.value_f32(x);
        let next = step.next_value(x);
        if som.winner(x, &mut distances) == goal_unit {
            band = band.max(next - at_goal);
        }
        if v.is_finite() {
            order.push((v, next, i));
        }
    }
    order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.2.cmp(&y.2)));
    let mut level = f64::NEG_INFINITY;
    for (v, next, _) in order {
        if !(next < v || next - at_goal <= band) {
            return level.max(at_goal);
        }
        level = v;
    }
    level
}

/// One step of LQR's closed loop on the readout, with its buffers.
struct ClosedLoop<'a> {
    lqr: &'a Lqr,
    predictor: &'a Predictor<'a>,
    scratch: LqrScratch,
    q: Vec<f64>,
    next: Vec<f32>,
}

impl<'a> ClosedLoop<'a> {
    fn new(lqr: &'a Lqr, predictor: &'a Predictor<'a>, n_actions: usize) -> Self {
        Self {
            lqr,
            predictor,
            scratch: LqrScratch::new(predictor, n_actions),
            q: vec![0.0; n_actions],
            next: vec![0.0; predictor.som.dim()],
        }
    }

    /// `V(f(u))`: the cost-to-go of the readout's prediction from `u` under
    /// LQR's action (infinite where the prediction is not finite).
    fn next_value(&mut self, u: &[f32]) -> f64 {
        let (a, _) = self
            .lqr
            .choose(self.predictor, u, None, &mut self.scratch, &mut self.q);
        self.predictor
            .step(u, a, self.scratch.predictor_mut(), &mut self.next);
        let v = self.lqr.value_f32(&self.next);
        if v.is_finite() { v } else { f64::INFINITY }
    }
}
