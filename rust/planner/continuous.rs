//! Continuous actions planned on the readout that takes the action as an
//! input ([`crate::readout`]): `u' = A u + B v + c` per unit, `B` read
//! straight from the model ([`crate::linear`]).
//!
//! The goal's quadratic cost `e^T Q e` (`e = u - g`, `Q = diag(pi)`) and an
//! action cost `w^T R w` on `w = v - v_bar` (`v_bar` the mean of the action
//! values, `R = rho I`) give two planners:
//!
//! - [`ContinuousKind::Lqr`]: the model linearised at the goal, with the
//!   goal's drift `r = A g + B v_bar + c - g` in the affine state
//!   `z = (e, 1)`,
//!
//!   ```text
//!   z' = [[A, r], [0, 1]] z + [[B], [0]] w,   P from the discounted Riccati
//!   equation, K = (R + B_z^T P B_z)^-1 B_z^T P A_z,   v = clip(v_bar - K z)
//!   ```
//!
//!   a winner-free decision: one matrix-vector product;
//! - [`ContinuousKind::Ilqr`]: iterative LQR (Li & Todorov 2004) over a
//!   receding horizon `H`, on the time-varying linearisation of the readout
//!   along the rollout as it crosses units:
//!
//!   ```text
//!   J = sum_{t<H} beta^t (e_t^T Q e_t + w_t^T R w_t) + beta^H z_H^T P z_H
//!   ```
//!
//!   with LQR's `P` as the terminal cost. Each iteration linearises at every
//!   state of the current rollout (`A_t`, `B_t` of the unit recognising
//!   `u_t`), runs the backward pass
//!
//!   ```text
//!   Q_u = l_u + A^T V_x      Q_v = l_v + B^T V_x
//!   Q_uu = l_uu + A^T V_xx A  Q_vv = l_vv + B^T V_xx B  Q_vu = B^T V_xx A
//!   k = -Q_vv^-1 Q_v,  K = -Q_vv^-1 Q_vu
//!   V_x = Q_u + K^T Q_vv k + K^T Q_v + Q_vu^T k
//!   V_xx = Q_uu + K^T Q_vv K + K^T Q_vu + Q_vu^T K
//!   ```
//!
//!   and a forward pass `v_t = clip(v_t + alpha k_t + K_t (u_hat_t - u_t))`
//!   on the readout itself, halving `alpha` until the cost falls. The first
//!   sequence is LQR's rollout. Actions are clamped to the box the action
//!   values span (clamping in the forward pass, not a box-constrained QP).
//!
//! A planner holds a copy of the map and the compiled readout, so it decides
//! without the model and from any thread.

use nalgebra::{DMatrix, DVector};

use super::riccati;
use super::settle::Settled;
use crate::error::{Result, value_error};
use crate::linear::Linearisation;
use crate::params::positive;
use crate::readout::{LocalMaps, Predictor, PredictorScratch, Reading, ReadoutStats};
use crate::som::Som;

/// The iterations of [`ContinuousKind::Ilqr`] when none is given.
pub const DEFAULT_ILQR_ITERATIONS: usize = 10;

/// Most iterations of [`ContinuousKind::Ilqr`].
pub const MAX_ILQR_ITERATIONS: usize = 1000;

/// Steps of the closed loop [`ContinuousPlanner::region`] runs from each
/// start when none is given.
pub const DEFAULT_REGION_HORIZON: usize = 100;

/// The share of the starts below its level that
/// [`ContinuousPlanner::region`] asks to converge when none is given.
pub const DEFAULT_REGION_SHARE: f64 = 0.8;

/// A start of [`ContinuousPlanner::region`] converges where its excess cost
/// falls below this fraction of where it began.
const REGION_FALL: f64 = 0.1;

/// Halvings of the step `alpha` a forward pass tries before it gives up.
const LINE_SEARCH_STEPS: usize = 10;

/// iLQR stops once an iteration lowers the cost by less than this fraction.
const ILQR_TOLERANCE: f64 = 1e-9;

/// Which continuous planner, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContinuousKind {
    /// LQR at the goal: `v = clip(v_bar - K z)`.
    Lqr,
    /// iLQR over a receding horizon with LQR's cost-to-go at its end.
    Ilqr {
        /// `H`, in `1..=MAX_HORIZON`.
        horizon: usize,
        /// Most iterations, in `1..=MAX_ILQR_ITERATIONS`.
        iterations: usize,
    },
}

/// Where LQR's model at the goal comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalModel {
    /// The readout at the goal ([`Predictor::linearise_nearest_known`]).
    Unit,
    /// One fit pooled over the units nearest the goal that hold `share` of
    /// the data, the goal a rest point of the nominal action ([`crate::rest`]).
    AtRest {
        /// `q` in (0, 1].
        share: f64,
    },
}

/// The goal compiled for continuous actions on a copy of the model's map and
/// the readout on `(u, v)`.
#[derive(Clone, Debug)]
pub struct ContinuousPlanner {
    kind: ContinuousKind,
    som: Som,
    maps: LocalMaps,
    reading: Reading,
    /// The action values, `K x M` row-major.
    values: Vec<f64>,
    target: DVector<f64>,
    /// `Q = diag(pi)`.
    precision: DVector<f64>,
    discount: f64,
    action_cost: f64,
    centre: DVector<f64>,
    low: DVector<f64>,
    high: DVector<f64>,
    /// `P` on `z = (e, 1)`.
    cost_to_go: DMatrix<f64>,
    /// `K` of `w = -K z`, M x (D + 1) row-major.
    gain: Vec<f64>,
    at_goal: Linearisation,
}

/// The nominal action `v_bar` (the mean of the action values) and the box
/// they span, `(v_bar, low, high)`, of `K x M` row-major `values`.
pub(super) fn value_box(values: &[f64], m: usize) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
    let k = values.len() / m;
    let column = |j: usize| (0..k).map(move |a| values[a * m + j]);
    let centre = DVector::from_fn(m, |j, _| column(j).sum::<f64>() / k as f64);
    let low = DVector::from_fn(m, |j, _| column(j).fold(f64::INFINITY, f64::min));
    let high = DVector::from_fn(m, |j, _| column(j).fold(f64::NEG_INFINITY, f64::max));
    (centre, low, high)
}

/// `(A, r, B)` of the readout on `(u, v)` linearised at `g` (`lin`), on the
/// error `e = u - g` and `w = v - v_bar`: `e' = A e + r + B w` with the
/// drift `r = A g + B v_bar + c - g`.
pub(super) fn input_system(
    lin: &Linearisation,
    g: &DVector<f64>,
    centre: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>) {
    let (d, m) = (lin.dim(), lin.inputs());
    let a = DMatrix::from_row_slice(d, d, lin.a(0));
    let b = DMatrix::from_row_slice(d, m, lin.b(0));
    let c = DVector::from_column_slice(lin.c(0));
    let drift = &a * g + &b * centre + c - g;
    (a, drift, b)
}

/// The box `low <= v <= high` of `m` components, checked: finite, `low <= high`.
pub(super) fn checked_bounds(
    m: usize,
    low: &[f64],
    high: &[f64],
) -> Result<(DVector<f64>, DVector<f64>)> {
    if low.len() != m || high.len() != m {
        return Err(value_error!(
            "bounds need {m} entries each, got {} and {}",
            low.len(),
            high.len()
        ));
    }
    if let Some(j) =
        (0..m).find(|&j| !(low[j].is_finite() && high[j].is_finite() && low[j] <= high[j]))
    {
        return Err(value_error!(
            "bounds need finite low <= high, got [{}, {}] in component {j}",
            low[j],
            high[j]
        ));
    }
    Ok((
        DVector::from_column_slice(low),
        DVector::from_column_slice(high),
    ))
}

/// An action sequence simulated on the readout: its actions, the states
/// they lead through (the start first) and its cost `J`.
struct Sequence {
    actions: Vec<DVector<f64>>,
    states: Vec<DVector<f64>>,
    cost: f64,
}

/// What the planner needs from the model: its map, the compiled readout on
/// `(u, v)` and how it is read, its statistics, and the action values.
pub struct ContinuousModel<'a> {
    /// The readout on `(u, v)` run on the model's map.
    pub predictor: Predictor<'a>,
    /// The statistics that readout is compiled from.
    pub stats: &'a ReadoutStats,
    /// The action values, `K x M` row-major.
    pub values: &'a [f64],
}

impl ContinuousPlanner {
    /// Compiles the goal `target`, `precision` for `kind` with discount
    /// `beta` in (0, 1] and action cost `rho > 0`, on the model at the goal
    /// that `goal_model` names. Fails where no unit has data, where none
    /// moves the state with the action (`B = 0`), or where the Riccati
    /// equation has no stabilising solution.
    pub fn compile(
        model: ContinuousModel<'_>,
        target: &[f32],
        precision: &[f32],
        goal_model: GoalModel,
        kind: ContinuousKind,
        discount: f64,
        action_cost: f64,
    ) -> Result<Self> {
        if !(discount > 0.0 && discount <= 1.0) {
            return Err(value_error!("discount must be in (0, 1], got {discount}"));
        }
        positive("action_cost", action_cost)?;
        if let ContinuousKind::Ilqr {
            horizon,
            iterations,
        } = kind
        {
            if !(1..=super::MAX_HORIZON).contains(&horizon) {
                return Err(value_error!(
                    "horizon must be in 1..={}, got {horizon}",
                    super::MAX_HORIZON
                ));
            }
            if !(1..=MAX_ILQR_ITERATIONS).contains(&iterations) {
                return Err(value_error!(
                    "iterations must be in 1..={MAX_ILQR_ITERATIONS}, got {iterations}"
                ));
            }
        }
        let predictor = &model.predictor;
        let d = predictor.som.dim();
        let m = predictor.maps.inputs() - d;
        let (centre, low, high) = value_box(model.values, m);
        let at_goal = match goal_model {
            GoalModel::Unit => predictor.linearise_nearest_known(target, 1),
            GoalModel::AtRest { share } => crate::rest::at_rest(
                model.stats,
                predictor.som,
                target,
                precision,
                share,
                centre.as_slice(),
            )?,
        };
        if !at_goal.known(0) {
            return Err(value_error!(
                "the readout on (state, action) has no data: train the model on transitions first"
            ));
        }
        if !at_goal.moves_with_input(0) {
            return Err(value_error!(
                "no unit's readout on (state, action) moves the state with the action \
                 (B = 0: each unit's transitions all took one action), so LQR could never act"
            ));
        }
        let g = DVector::from_iterator(d, target.iter().map(|&v| f64::from(v)));
        let (a, drift, b) = input_system(&at_goal, &g, &centre);
        let (cost_to_go, gain) =
            riccati::affine_lqr(&a, &drift, &b, precision, discount, action_cost)?;
        let precision = DVector::from_iterator(d, precision.iter().map(|&v| f64::from(v)));
        Ok(Self {
            kind,
            som: predictor.som.clone(),
            maps: predictor.maps.clone(),
            reading: predictor.reading,
            values: model.values.to_vec(),
            target: g,
            precision,
            discount,
            action_cost,
            centre,
            low,
            high,
            cost_to_go,
            gain: gain.transpose().as_slice().to_vec(),
            at_goal,
        })
    }

    /// The planner and its parameters.
    pub fn kind(&self) -> ContinuousKind {
        self.kind
    }

    /// `beta`.
    pub fn discount(&self) -> f64 {
        self.discount
    }

    /// `rho` of `R = rho I`.
    pub fn action_cost(&self) -> f64 {
        self.action_cost
    }

    /// The box actions are clamped to: the per-component minimum and
    /// maximum of the action values, unless [`Self::with_bounds`] set another.
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (self.low.as_slice(), self.high.as_slice())
    }

    /// The planner with actions clamped to the box `low <= v <= high` (M
    /// finite entries each) instead of the action values' box: for example
    /// the environment's whole action space when the model explored with
    /// small pushes. LQR's gain does not depend on the box; iLQR's rollouts
    /// and line search are clamped to it.
    pub fn with_bounds(mut self, low: &[f64], high: &[f64]) -> Result<Self> {
        (self.low, self.high) = checked_bounds(self.low.len(), low, high)?;
        Ok(self)
    }

    /// `P` of `V(u) = z^T P z`, (D + 1) x (D + 1) row-major.
    pub fn cost_to_go(&self) -> Vec<f64> {
        self.cost_to_go.transpose().as_slice().to_vec()
    }

    /// `K` of `v = clip(v_bar - K z)`, M x (D + 1) row-major.
    pub fn gain(&self) -> Vec<f64> {
        self.gain.clone()
    }

    /// The goal `g` the gain acts on, `z = (u - g, 1)`.
    pub fn target(&self) -> &[f64] {
        self.target.as_slice()
    }

    /// The nominal action `v_bar` (the mean of the action values).
    pub fn centre(&self) -> &[f64] {
        self.centre.as_slice()
    }

    /// The linearisation at the goal (`A`, `B`, `c`).
    pub fn at_goal(&self) -> &Linearisation {
        &self.at_goal
    }

    fn predictor(&self) -> Predictor<'_> {
        Predictor {
            som: &self.som,
            maps: &self.maps,
            reading: self.reading,
        }
    }

    fn clamp(&self, v: &mut DVector<f64>) {
        for ((x, &lo), &hi) in v.iter_mut().zip(&self.low).zip(&self.high) {
            *x = x.clamp(lo, hi);
        }
    }

    /// `z = (u - g, 1)`.
    fn affine(&self, u: &DVector<f64>) -> DVector<f64> {
        let d = u.len();
        let mut z = DVector::<f64>::zeros(d + 1);
        z.rows_mut(0, d).copy_from(&(u - &self.target));
        z[d] = 1.0;
        z
    }

    /// LQR's action at `u`: `clip(v_bar - K z)`.
    /// The kernel an exported `continuous_lqr` policy runs too
    /// ([`sapsom_infer::local::continuous_lqr`]).
    fn lqr_action(&self, u: &DVector<f64>) -> DVector<f64> {
        let mut v = DVector::<f64>::zeros(self.centre.len());
        self.lqr_action_into(u, &mut v);
        v
    }

    /// [`Self::lqr_action`] into `v` (M entries), for loops that step often.
    fn lqr_action_into(&self, u: &DVector<f64>, v: &mut DVector<f64>) {
        sapsom_infer::local::continuous_lqr(
            &self.gain,
            self.target.as_slice(),
            self.centre.as_slice(),
            (self.low.as_slice(), self.high.as_slice()),
            |k| u[k],
            |j, x| v[j] = x,
        );
    }

    /// `V(u) = z^T P z`.
    fn terminal_cost(&self, u: &DVector<f64>) -> f64 {
        let z = self.affine(u);
        z.dot(&(&self.cost_to_go * &z))
    }

    /// `e^T Q e + w^T R w`.
    fn stage_cost(&self, u: &DVector<f64>, v: &DVector<f64>) -> f64 {
        let e = u - &self.target;
        let w = v - &self.centre;
        e.component_mul(&e).dot(&self.precision) + self.action_cost * w.norm_squared()
    }

    /// `E(u) = V(u) - V(g)`: LQR's cost-to-go above the goal's, for a
    /// checked state `u` (D entries).
    pub fn excess(&self, u: &[f32]) -> Result<f64> {
        crate::error::check_vector("state", u, self.som.dim())?;
        let x = DVector::from_iterator(u.len(), u.iter().map(|&v| f64::from(v)));
        Ok(self.excess_at(&x))
    }

    fn excess_at(&self, u: &DVector<f64>) -> f64 {
        let d = u.len();
        self.terminal_cost(u) - self.cost_to_go[(d, d)]
    }

    /// The level `l` of the region `{u : E(u) <= l}` where LQR holds the
    /// goal on its own model at the goal, with the actions clamped to the
    /// box: each start `u_0` (rows of D in `starts`) runs `horizon` steps of
    ///
    /// ```text
    /// u' = A u + B clip(v_bar - K z) + c
    /// ```
    ///
    /// and converges where it enters the ellipsoid about the loop's rest
    /// point on which no action is clamped (see the `settle` module: from there it
    /// converges however slowly), or where `E(u_H) < E(u_0) / 10`. `l` is the largest
    /// `E(u_0)` of a converging start such that at least `share` of the
    /// starts with `E <= l` converge; `-inf` (never LQR) where none does.
    /// The clamp is what bounds the region on a linear model: the estimate
    /// knows the actuator's limits, not the dynamics' curvature away from
    /// the goal, so the starts should be states the system visits.
    pub fn region(&self, starts: &[f32], horizon: usize, share: f64) -> Result<f64> {
        let d = self.som.dim();
        if !(1..=super::MAX_HORIZON).contains(&horizon) {
            return Err(value_error!(
                "horizon must be in 1..={}, got {horizon}",
                super::MAX_HORIZON
            ));
        }
        if !(share > 0.0 && share <= 1.0) {
            return Err(value_error!("share must be in (0, 1], got {share}"));
        }
        let rows = crate::error::check_rows("starts", starts, d)?;
        let (a, drift, b) = input_system(&self.at_goal, &self.target, &self.centre);
        let c = DVector::from_column_slice(self.at_goal.c(0));
        let settled = Settled::of(
            &a,
            &b,
            &drift,
            &self.gain,
            &self.centre,
            (&self.low, &self.high),
        );
        let inside = |u: &DVector<f64>| settled.as_ref().is_some_and(|s| s.holds(u, &self.target));
        let mut runs: Vec<(f64, bool)> = rows
            .map(|x| {
                let mut u = DVector::from_iterator(d, x.iter().map(|&v| f64::from(v)));
                let (mut v, mut au, mut bv) = (
                    DVector::zeros(self.centre.len()),
                    DVector::zeros(d),
                    DVector::zeros(d),
                );
                let first = self.excess_at(&u);
                let mut settles = inside(&u);
                for _ in 0..horizon {
                    if settles {
                        break;
                    }
                    // u' = A u + B v + c, without an allocation per step.
                    self.lqr_action_into(&u, &mut v);
                    au.gemv(1.0, &a, &u, 0.0);
                    bv.gemv(1.0, &b, &v, 0.0);
                    for i in 0..d {
                        u[i] = au[i] + bv[i] + c[i];
                    }
                    settles = inside(&u);
                }
                (first, settles || self.excess_at(&u) < first * REGION_FALL)
            })
            .filter(|(first, _)| first.is_finite())
            .collect();
        runs.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut level = f64::NEG_INFINITY;
        let mut converged = 0usize;
        for (i, &(first, ok)) in runs.iter().enumerate() {
            converged += usize::from(ok);
            if ok && converged as f64 >= share * (i + 1) as f64 {
                level = first;
            }
        }
        Ok(level)
    }

    /// The continuous action for state `u` (D entries; M returned).
    pub fn decide(&self, u: &[f32]) -> Result<Vec<f64>> {
        crate::error::check_vector("state", u, self.som.dim())?;
        let x = DVector::from_iterator(u.len(), u.iter().map(|&v| f64::from(v)));
        let v = match self.kind {
            ContinuousKind::Lqr => self.lqr_action(&x),
            ContinuousKind::Ilqr {
                horizon,
                iterations,
            } => self.ilqr(&x, horizon, iterations).0.swap_remove(0),
        };
        Ok(v.as_slice().to_vec())
    }

    /// The discrete action whose value is nearest (Euclidean) to
    /// [`Self::decide`]'s (ties to the lowest action).
    pub fn decide_discrete(&self, u: &[f32]) -> Result<usize> {
        let v = self.decide(u)?;
        let m = v.len();
        let distance = |a: usize| -> f64 {
            self.values[a * m..(a + 1) * m]
                .iter()
                .zip(&v)
                .map(|(x, y)| (x - y).powi(2))
                .sum()
        };
        let k = self.values.len() / m;
        Ok((0..k)
            .min_by(|&x, &y| distance(x).total_cmp(&distance(y)))
            .unwrap_or(0))
    }

    /// `horizon` steps of the readout from `u`, each action `policy(t, u_t)`
    /// clamped to the box: the actions, the states (`horizon + 1`, `u` first)
    /// and the cost `J` of the sequence (infinite where it is not finite).
    fn simulate(
        &self,
        u: &DVector<f64>,
        horizon: usize,
        scratch: &mut PredictorScratch,
        mut policy: impl FnMut(usize, &DVector<f64>) -> DVector<f64>,
    ) -> Sequence {
        let predictor = self.predictor();
        let d = u.len();
        let mut actions = Vec::with_capacity(horizon);
        let mut states = Vec::with_capacity(horizon + 1);
        states.push(u.clone());
        let (mut cost, mut weight) = (0.0, 1.0);
        let mut here: Vec<f32> = u.iter().map(|&x| x as f32).collect();
        let mut next = vec![0.0f32; d];
        for t in 0..horizon {
            let state = states.last().expect("one state");
            let mut v = policy(t, state);
            self.clamp(&mut v);
            cost += weight * self.stage_cost(state, &v);
            weight *= self.discount;
            predictor.step_input(&here, v.as_slice(), scratch, &mut next);
            here.copy_from_slice(&next);
            states.push(DVector::from_iterator(
                d,
                next.iter().map(|&x| f64::from(x)),
            ));
            actions.push(v);
        }
        cost += weight * self.terminal_cost(states.last().expect("one state"));
        Sequence {
            actions,
            states,
            cost: if cost.is_finite() {
                cost
            } else {
                f64::INFINITY
            },
        }
    }

    /// The iLQR action sequence from `u` and its cost `J` (see the module
    /// documentation); with no iterations, LQR's own rollout.
    fn ilqr(
        &self,
        u: &DVector<f64>,
        horizon: usize,
        iterations: usize,
    ) -> (Vec<DVector<f64>>, f64) {
        let predictor = self.predictor();
        let mut scratch = PredictorScratch::new(&self.som);
        let (d, m) = (u.len(), self.centre.len());
        // LQR's rollout as the first sequence.
        let mut current = self.simulate(u, horizon, &mut scratch, |_, x| self.lqr_action(x));
        let two_q = DMatrix::from_diagonal(&(&self.precision * 2.0));
        let two_r = DMatrix::<f64>::identity(m, m) * (2.0 * self.action_cost);
        let p_ee = self.cost_to_go.view((0, 0), (d, d)).into_owned();
        let p_e1 = self.cost_to_go.view((0, d), (d, 1)).column(0).into_owned();
        let mut local = Linearisation::with_inputs(1, d, m);
        let mut feedforward = vec![DVector::<f64>::zeros(m); horizon];
        let mut feedback = vec![DMatrix::<f64>::zeros(m, d); horizon];
        let mut weights = Vec::with_capacity(horizon + 1);
        let mut w = 1.0;
        for _ in 0..=horizon {
            weights.push(w);
            w *= self.discount;
        }
        let mut here = vec![0.0f32; d];
        for _ in 0..iterations {
            let Sequence {
                actions,
                states,
                cost,
            } = &current;
            // Backward pass on the linearisation along the rollout.
            let e_h = &states[horizon] - &self.target;
            let mut v_x = (&p_ee * &e_h + &p_e1) * (2.0 * weights[horizon]);
            let mut v_xx = &p_ee * (2.0 * weights[horizon]);
            let mut solvable = true;
            for t in (0..horizon).rev() {
                for (h, &x) in here.iter_mut().zip(states[t].iter()) {
                    *h = x as f32;
                }
                predictor.linearise_into(&here, &mut scratch, &mut local);
                let a = DMatrix::from_row_slice(d, d, local.a(0));
                let b = DMatrix::from_row_slice(d, m, local.b(0));
                let wt = weights[t];
                let e = &states[t] - &self.target;
                let l_x = (&two_q * e) * wt;
                let l_v = (&two_r * (&actions[t] - &self.centre)) * wt;
                let at_v = a.transpose() * &v_xx;
                let bt_v = b.transpose() * &v_xx;
                let q_x = l_x + a.transpose() * &v_x;
                let q_v = l_v + b.transpose() * &v_x;
                let q_xx = &two_q * wt + &at_v * &a;
                let q_vv = &two_r * wt + &bt_v * &b;
                let q_vx = &bt_v * &a;
                let Some(chol) = q_vv.clone().cholesky() else {
                    solvable = false;
                    break;
                };
                let k = -chol.solve(&q_v);
                let big_k = -chol.solve(&q_vx);
                v_x = &q_x + big_k.transpose() * (&q_vv * &k + &q_v) + q_vx.transpose() * &k;
                let v_new = &q_xx
                    + big_k.transpose() * &q_vv * &big_k
                    + big_k.transpose() * &q_vx
                    + q_vx.transpose() * &big_k;
                v_xx = (&v_new + v_new.transpose()) * 0.5;
                feedforward[t] = k;
                feedback[t] = big_k;
            }
            if !solvable {
                break;
            }
            // Forward pass with a backtracking line search.
            let mut improved = None;
            let mut alpha = 1.0;
            for _ in 0..LINE_SEARCH_STEPS {
                let trial = self.simulate(u, horizon, &mut scratch, |t, x| {
                    &actions[t] + &feedforward[t] * alpha + &feedback[t] * (x - &states[t])
                });
                if trial.cost < *cost {
                    improved = Some(trial);
                    break;
                }
                alpha *= 0.5;
            }
            let Some(trial) = improved else {
                break;
            };
            let gain = cost - trial.cost;
            current = trial;
            if gain <= ILQR_TOLERANCE * current.cost.abs().max(f64::MIN_POSITIVE) {
                break;
            }
        }
        (current.actions, current.cost)
    }

    /// The iLQR (or, for [`ContinuousKind::Lqr`], LQR-policy) action
    /// sequence of `steps` from `u` and its cost `J`: what a decision
    /// plans, for inspection.
    pub fn plan(&self, u: &[f32], steps: usize) -> Result<(Vec<f64>, f64)> {
        crate::error::check_vector("state", u, self.som.dim())?;
        if !(1..=super::MAX_HORIZON).contains(&steps) {
            return Err(value_error!(
                "steps must be in 1..={}, got {steps}",
                super::MAX_HORIZON
            ));
        }
        let x = DVector::from_iterator(u.len(), u.iter().map(|&v| f64::from(v)));
        let (actions, cost) = match self.kind {
            ContinuousKind::Ilqr { iterations, .. } => self.ilqr(&x, steps, iterations),
            ContinuousKind::Lqr => self.ilqr(&x, steps, 0),
        };
        Ok((
            actions.iter().flat_map(|v| v.iter().copied()).collect(),
            cost,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SapSom;
    use crate::params::Params;
    use crate::planner::Goal;
    use crate::readout::Readout;
    use crate::rng::Random;

    /// `x' = A x + B v`, exactly linear.
    const A: [[f64; 2]; 2] = [[1.0, 0.1], [0.05, 0.98]];
    const B: [f64; 2] = [0.0, 0.1];

    fn step(x: [f64; 2], v: f64) -> [f64; 2] {
        [0, 1].map(|i| A[i][0] * x[0] + A[i][1] * x[1] + B[i] * v)
    }

    /// A 3 x 3 map whose readout on `(u, v)` learned the linear system from
    /// discrete and continuous actions in `[-1, 1]`.
    fn linear_model() -> SapSom {
        let params = Params {
            rows: 3,
            cols: 3,
            dim: 2,
            n_actions: 3,
            readout_ridge: 0.0,
            action_values: Some(vec![-1.0, 0.0, 1.0]),
            ..Default::default()
        }
        .check()
        .unwrap();
        let mut model = SapSom::new(&params);
        let mut rng = Random::new(7);
        for episode in 0..400 {
            let x = [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0)];
            let a = episode % 3;
            let v = if episode % 2 == 0 {
                rng.uniform_in(-1.0, 1.0)
            } else {
                model.params().action_value(a)[0]
            };
            let next = step(x, v);
            let f = |p: [f64; 2]| p.map(|c| c as f32);
            model.begin_episode(&f(x), true).unwrap();
            model.observe_input(a, Some(&[v]), &f(next)).unwrap();
            model.end_episode().unwrap();
        }
        model
    }

    #[test]
    fn the_readout_on_state_and_action_recovers_a_and_b() {
        let model = linear_model();
        for u in [[0.3f32, -0.2], [-0.7, 0.6], [0.0, 0.0]] {
            let lin = model.linearise_input(&u, Readout::LocalLinear).unwrap();
            assert!(lin.known(0));
            let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-3);
            assert!(close(lin.a(0), A.as_flattened()), "{lin:?}");
            assert!(close(lin.b(0), &B), "{lin:?}");
            assert!(close(lin.c(0), &[0.0, 0.0]), "{lin:?}");
        }
        let path = model
            .predict_inputs(&[0.5, 0.5], &[1.0, -0.5], Readout::LocalLinear)
            .unwrap();
        let first = step([0.5, 0.5], 1.0);
        let second = step(first, -0.5);
        for (p, t) in path.iter().zip(first.iter().chain(&second)) {
            assert!((f64::from(*p) - t).abs() < 1e-3, "{path:?}");
        }
    }

    /// The goal at the origin (precision 1 on both components) compiled for
    /// `kind` on `model`, discount 0.99, action cost 0.1.
    fn to_origin(model: &SapSom, kind: ContinuousKind) -> ContinuousPlanner {
        let goal = Goal::new(vec![0.0, 0.0], vec![1.0, 1.0], false).unwrap();
        model
            .continuous_planner(
                &goal,
                GoalModel::Unit,
                kind,
                0.99,
                0.1,
                Readout::LocalLinear,
            )
            .unwrap()
    }

    /// On an exactly linear model LQR's `P` is a fixed point of the Riccati
    /// recursion, so iLQR with it as the terminal cost plans LQR's action
    /// wherever no clamp is active; where one is, iLQR plans no worse.
    #[test]
    fn ilqr_plans_lqrs_action_on_a_linear_model_and_respects_the_box() {
        let model = linear_model();
        let compile = |kind| to_origin(&model, kind);
        let lqr = compile(ContinuousKind::Lqr);
        let ilqr = compile(ContinuousKind::Ilqr {
            horizon: 8,
            iterations: 10,
        });
        assert_eq!(lqr.bounds(), (&[-1.0][..], &[1.0][..]));
        let small = [0.05f32, -0.05];
        let (v_lqr, v_ilqr) = (lqr.decide(&small).unwrap(), ilqr.decide(&small).unwrap());
        assert!(v_lqr[0].abs() < 1.0, "{v_lqr:?}");
        assert!((v_lqr[0] - v_ilqr[0]).abs() < 1e-3, "{v_lqr:?} {v_ilqr:?}");
        let far = [0.9f32, 0.9];
        let v = ilqr.decide(&far).unwrap();
        assert!((-1.0..=1.0).contains(&v[0]), "{v:?}");
        let (_, cost_lqr) = lqr.plan(&far, 8).unwrap();
        let (plan, cost_ilqr) = ilqr.plan(&far, 8).unwrap();
        assert_eq!(plan.len(), 8);
        assert!(cost_ilqr <= cost_lqr + 1e-12, "{cost_ilqr} > {cost_lqr}");
        // The nearest discrete action to LQR's push.
        let a = lqr.decide_discrete(&far).unwrap();
        assert_eq!(
            model.params().action_value(a)[0],
            lqr.decide(&far).unwrap()[0].signum()
        );
    }

    /// A wider box lets LQR push what its gain asks for far from the goal,
    /// and iLQR's plan stays inside the box it is given.
    #[test]
    fn bounds_replace_the_action_values_box() {
        let model = linear_model();
        let compile = |kind| to_origin(&model, kind);
        let far = [0.9f32, 0.9];
        let narrow = compile(ContinuousKind::Lqr);
        let gain = DMatrix::from_row_slice(1, 3, &narrow.gain);
        let unclamped =
            (&narrow.centre - gain * narrow.affine(&DVector::from_vec(vec![0.9, 0.9])))[0];
        assert!(unclamped.abs() > 1.0, "{unclamped}");
        let wide = narrow.clone().with_bounds(&[-10.0], &[10.0]).unwrap();
        assert_eq!(wide.bounds(), (&[-10.0][..], &[10.0][..]));
        assert_eq!(narrow.decide(&far).unwrap()[0], unclamped.clamp(-1.0, 1.0));
        let pushed = wide.decide(&far).unwrap()[0];
        assert!((pushed - unclamped).abs() < 1e-6, "{pushed} {unclamped}");
        let ilqr = compile(ContinuousKind::Ilqr {
            horizon: 6,
            iterations: 10,
        })
        .with_bounds(&[-0.5], &[0.25])
        .unwrap();
        let (plan, _) = ilqr.plan(&far, 6).unwrap();
        assert!(plan.iter().all(|v| (-0.5..=0.25).contains(v)), "{plan:?}");
        for (low, high, needle) in [
            (vec![-1.0, -1.0], vec![1.0, 1.0], "1 entries"),
            (vec![1.0], vec![-1.0], "low <= high"),
            (vec![f64::NAN], vec![1.0], "finite"),
        ] {
            let err = narrow.clone().with_bounds(&low, &high).unwrap_err();
            assert!(err.to_string().contains(needle), "{err}");
        }
    }

    #[test]
    fn models_without_action_values_and_bad_options_are_refused() {
        let plain = SapSom::new(&Params::default().check().unwrap());
        let goal = Goal::new(vec![0.0; 4], vec![1.0; 4], false).unwrap();
        let err = plain
            .continuous_planner(
                &goal,
                GoalModel::Unit,
                ContinuousKind::Lqr,
                0.99,
                0.1,
                Readout::LocalLinear,
            )
            .unwrap_err();
        assert!(err.to_string().contains("action values"), "{err}");
        let model = linear_model();
        let goal = Goal::new(vec![0.0, 0.0], vec![1.0, 1.0], false).unwrap();
        for (kind, discount, cost, needle) in [
            (ContinuousKind::Lqr, 0.0, 0.1, "discount"),
            (ContinuousKind::Lqr, 0.9, -1.0, "action_cost"),
            (
                ContinuousKind::Ilqr {
                    horizon: 0,
                    iterations: 1,
                },
                0.9,
                0.1,
                "horizon",
            ),
            (
                ContinuousKind::Ilqr {
                    horizon: 3,
                    iterations: 0,
                },
                0.9,
                0.1,
                "iterations",
            ),
        ] {
            let err = model
                .continuous_planner(
                    &goal,
                    GoalModel::Unit,
                    kind,
                    discount,
                    cost,
                    Readout::LocalLinear,
                )
                .unwrap_err();
            assert!(err.to_string().contains(needle), "{err}");
        }
        assert!(
            model
                .continuous_planner(
                    &goal,
                    GoalModel::Unit,
                    ContinuousKind::Lqr,
                    0.9,
                    0.1,
                    Readout::Mode
                )
                .is_err()
        );
    }
}
