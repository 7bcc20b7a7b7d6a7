//! LQR on the local linear model: the paper's goal is a quadratic cost,
//!
//! ```text
//! c(u) = sum_i pi_i (u_i - g_i)^2 = e^T Q e,    e = u - g,    Q = diag(pi)
//! ```
//!
//! the state cost of a linear-quadratic regulator. The model is linearised at
//! the goal ([`crate::linear`]): each action's `u' = A_a u + c_a` (from the
//! nearest unit with data for it where the goal's own unit has none). Discrete
//! actions are relaxed to a continuous input that moves the state along the
//! actions' effects at the goal,
//!
//! ```text
//! e' = A e + r + B v,   A = mean_a A_a,   r = mean_a (A_a g + c_a) - g,
//! B = [b_1 .. b_K],     b_a = (A_a g + c_a) - mean_a (A_a g + c_a),
//! ```
//!
//! with `r` the goal's drift (zero where the goal is a fixed point, as the
//! upright pole is) and an action cost `R = rho I`. On the affine state
//! `z = (e, 1)` and with a discount `beta`, the cost-to-go
//! `V(u) = z^T P z` solves the Riccati equation ([`super::riccati`]) on
//! `sqrt(beta) [[A, r], [0, 1]]`, `sqrt(beta) [[B], [0]]`,
//! `Q_z = diag(pi, 0)` and `R`. A decision predicts each real action one
//! step ahead by the local linear map of the state's own unit (the goal's
//! where that unit has no data for the action) and takes
//!
//! ```text
//! argmin_a V(A_a(u) u + c_a(u))
//! ```
//!
//! the one-step cost plus the quadratic cost-to-go: a winner search and `K`
//! small quadratic forms.

use nalgebra::{DMatrix, DVector};
use sapsom_infer::local;

use super::riccati;
use crate::error::{Result, value_error};
use crate::linear::Linearisation;
use crate::readout::{Predictor, PredictorScratch, Readout};

/// A goal compiled for LQR: the target, the cost-to-go `P` on `z = (u - g, 1)`
/// and the linearisation at the goal.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Lqr {
    target: Vec<f64>,
    /// `P`, (D + 1) x (D + 1) row-major.
    cost_to_go: Vec<f64>,
    at_goal: Linearisation,
}

/// Buffers a decision reuses.
#[derive(Clone, Debug)]
pub(crate) struct LqrScratch {
    pub(super) predictor: PredictorScratch,
    here: Linearisation,
    state: Vec<f64>,
    next: Vec<f64>,
}

impl LqrScratch {
    /// The predictor's buffers.
    pub(super) fn predictor_mut(&mut self) -> &mut PredictorScratch {
        &mut self.predictor
    }

    pub(crate) fn new(predictor: &Predictor<'_>, n_actions: usize) -> Self {
        let d = predictor.som.dim();
        Self {
            predictor: PredictorScratch::new(predictor.som),
            here: Linearisation::identity(n_actions, d),
            state: vec![0.0; d],
            next: vec![0.0; d],
        }
    }
}

impl Lqr {
    /// LQR for `target` and `precision` on `predictor`'s linearisation at the
    /// target, with discount `beta` and action cost `rho > 0`.
    pub(super) fn compile(
        predictor: &Predictor<'_>,
        n_actions: usize,
        target: &[f32],
        precision: &[f32],
        discount: f64,
        action_cost: f64,
    ) -> Result<Self> {
        let at_goal = predictor.linearise_nearest_known(target, n_actions);
        if let Some(a) = (0..n_actions).find(|&a| !at_goal.known(a)) {
            return Err(value_error!(
                "the local linear readout has no data for action {a}: train the model on \
                 transitions with it first"
            ));
        }
        let g: Vec<f64> = target.iter().map(|&v| f64::from(v)).collect();
        let (a, r, b) = relaxation(&at_goal, &g);
        let (p, _) = riccati::affine_lqr(&a, &r, &b, precision, discount, action_cost)?;
        Ok(Self {
            target: g,
            cost_to_go: p.transpose().as_slice().to_vec(),
            at_goal,
        })
    }

    /// `P` of `V(u) = z^T P z`, (D + 1) x (D + 1) row-major.
    pub(super) fn cost_to_go_matrix(&self) -> &[f64] {
        &self.cost_to_go
    }

    /// The linearisation at the goal.
    pub(super) fn at_goal(&self) -> &Linearisation {
        &self.at_goal
    }

    /// `V(u) = z^T P z` with `z = (u - g, 1)`, of an f32 state.
    pub(super) fn value_f32(&self, u: &[f32]) -> f64 {
        local::cost_to_go(&self.cost_to_go, &self.target, |i| f64::from(u[i]))
    }

    /// The best action from `u` and `V` of its prediction (ties to the
    /// lowest action), with `q[a]` set to each action's `V`
    /// ([`choose_by_cost_to_go`] on this goal's `P`; `winner`, `u`'s winner
    /// where the caller knows it).
    pub(super) fn choose(
        &self,
        predictor: &Predictor<'_>,
        u: &[f32],
        winner: Option<usize>,
        scratch: &mut LqrScratch,
        q: &mut [f64],
    ) -> (usize, f64) {
        let cost_to_go = CostToGo {
            p: &self.cost_to_go,
            target: &self.target,
            fallback: &self.at_goal,
        };
        choose_by_cost_to_go(predictor, &cost_to_go, u, winner, scratch, q)
    }
}

/// A quadratic cost-to-go `V(u) = z^T P z`, `z = (u - g, 1)`, and the
/// linearisation a decision falls back on where the state's own unit has no
/// data for an action.
pub(super) struct CostToGo<'a> {
    /// `P`, (D + 1) x (D + 1) row-major.
    pub(super) p: &'a [f64],
    /// `g`.
    pub(super) target: &'a [f64],
    /// The maps of the actions the state's unit does not know.
    pub(super) fallback: &'a Linearisation,
}

/// The best action from `u` by `V` of its one-step prediction (ties to the
/// lowest action) and that `V`, with `q[a]` set to each action's `V`: the
/// decision kernel [`local::lqr_choose`] that an exported `lqr` policy runs
/// too. On the local linear readout each action's map is the winner's own
/// ([`local::Affine::Unit`]; `winner`, `u`'s winner where the caller knows
/// it); on the other readouts it is their linearisation at `u`.
pub(super) fn choose_by_cost_to_go(
    predictor: &Predictor<'_>,
    cost_to_go: &CostToGo<'_>,
    u: &[f32],
    winner: Option<usize>,
    scratch: &mut LqrScratch,
    q: &mut [f64],
) -> (usize, f64) {
    let LqrScratch {
        predictor: buffers,
        here,
        state,
        next,
    } = scratch;
    for (o, &v) in state.iter_mut().zip(u) {
        *o = f64::from(v);
    }
    let CostToGo {
        p,
        target: g,
        fallback,
    } = *cost_to_go;
    let n_actions = q.len();
    let record = |a: usize, v: f64| q[a] = v;
    if predictor.reading.readout == Readout::LocalLinear {
        let s = winner.unwrap_or_else(|| predictor.som.winner(u, &mut buffers.distances));
        let maps = predictor.maps;
        let map = |a: usize| {
            if maps.known(a, s) {
                local::Affine::Unit(maps.unit(a, s))
            } else {
                fallback.affine(a)
            }
        };
        local::lqr_choose(n_actions, map, p, g, state, next, record)
    } else {
        predictor.linearise_into(u, buffers, here);
        let here = &*here;
        let map = |a: usize| {
            if here.known(a) {
                here.affine(a)
            } else {
                fallback.affine(a)
            }
        };
        local::lqr_choose(n_actions, map, p, g, state, next, record)
    }
}

/// `(A, r, B)` of the relaxed model at `g` (see the module documentation).
pub(super) fn relaxation(
    at_goal: &Linearisation,
    g: &[f64],
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>) {
    let (k, d) = (at_goal.n_actions(), at_goal.dim());
    let mut a = DMatrix::<f64>::zeros(d, d);
    let mut effects = DMatrix::<f64>::zeros(d, k);
    let mut next = vec![0.0; d];
    for action in 0..k {
        a += DMatrix::from_row_slice(d, d, at_goal.a(action));
        at_goal.step(action, g, &mut next);
        effects.column_mut(action).copy_from_slice(&next);
    }
    a /= k as f64;
    let mean = effects.column_mean();
    let r = &mean - DVector::from_column_slice(g);
    let b = DMatrix::from_fn(d, k, |i, j| effects[(i, j)] - mean[i]);
    (a, r, b)
}
