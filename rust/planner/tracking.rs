//! Tracking a trajectory goal ([`Trajectory`]) on the model: one-shot
//! imitation of a demonstrated path.
//!
//! **Time-varying LQR.** At each target `g_t` the readout is linearised
//! ([`crate::linear`]; the nearest unit with data where `g_t`'s own has
//! none, and on the readout on `(u, v)` the nearest whose `B != 0`): for
//! discrete actions the relaxation of [`super::lqr`]
//! (`u' = A u + c_bar + B w`, `B` the actions' effects around their mean
//! `c_bar = mean_a (A_a g_t + c_a) - A g_t`), for continuous ones the
//! readout on `(u, v)` (`u' = A u + B v + c`, `w = v - v_bar`). On the
//! error `e_t = u_t - g_t` this is
//!
//! ```text
//! e_{t+1} = A_t e_t + r_t + B_t w_t,    r_t = A_t g_t + c_bar_t - g_{t+1}
//! ```
//!
//! (`r_t` the demonstration's motion the model does not make by itself).
//! On `z_t = (e_t, 1)` with `F_t = sqrt(beta) [[A_t, r_t], [0, 1]]`,
//! `G_t = sqrt(beta) [[B_t], [0]]`, `Q_t = diag(pi_t, 0)` and `R = rho I`,
//! the cost `sum_t beta^t (z_t^T Q_t z_t + w_t^T R w_t) + beta^T z_T^T P_T z_T`
//! is minimised by the backward Riccati recursion
//!
//! ```text
//! K_t = (R + G_t^T P_{t+1} G_t)^-1 G_t^T P_{t+1} F_t
//! P_t = Q_t + F_t^T P_{t+1} (F_t - G_t K_t)
//! ```
//!
//! from `P_T = Q_T`. From `T` on the path's end is held, by the
//! infinite-horizon LQR at `g_T` (kept out of the recursion: a path that
//! ends moving cannot be held, and its hold would bend the whole path).
//!
//! A decision at step `t`: continuous actions take `v = clip(v_bar - K_t z_t)`;
//! discrete ones predict each action one step ahead on the state's own unit
//! and take `argmin_a V_{t+1}(u'_a)`, `V_t(u) = z_t^T P_t z_t`, as the LQR
//! planner does at a fixed goal.
//!
//! **Receding-horizon MPC** (discrete actions): the cross-entropy search of
//! [`super::mpc`] over `H` steps, scored by `d_{t+k}` along the moving
//! window of targets with `V_{t+H}` at its end, its first sequence the
//! time-varying LQR's own rollout: for starts off the demonstration, where
//! the linearisation along the path does not hold. With a tail of `L`
//! steps the time-varying LQR carries each rollout on to `t + H + L`, and
//! `V_{t+H+L}` is taken there: the cost at the horizon's end is then that
//! of decisions among the model's actions (which may be too weak to hold
//! what the quadratic `V` would), not of the relaxation's.

use nalgebra::{DMatrix, DVector};

use super::AtEnd;
use super::continuous::{checked_bounds, input_system, value_box};
use super::lqr::{CostToGo, LqrScratch, choose_by_cost_to_go, relaxation};
use super::mpc::{Objective, Sampler, Scored};
use super::riccati;
use super::trajectory::Trajectory;
use crate::error::{Result, check_vector, value_error};
use crate::linear::Linearisation;
use crate::params::positive;
use crate::readout::{LocalMaps, Predictor, Reading};
use crate::som::Som;

/// How a tracker decides, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrackingKind {
    /// Time-varying LQR along the targets.
    Lqr,
    /// The cross-entropy search over a receding horizon (discrete actions).
    Mpc {
        /// `H`, in `1..=MAX_HORIZON`.
        horizon: usize,
        /// Sequences drawn per round, >= 1.
        samples: usize,
        /// `L`, the steps each rollout is carried past `H` by the
        /// time-varying LQR (its tail, [`super::mpc`]), in `0..=MAX_HORIZON`.
        tail: usize,
    },
}

/// The actions a tracker plans.
#[derive(Clone, Debug, PartialEq)]
enum Inputs {
    /// `K` discrete actions, with the linearisation at each target (the
    /// maps of actions the state's own unit has no data for).
    Discrete { along: Vec<Linearisation> },
    /// Continuous actions on the readout on `(u, v)`: the gains `K_t`
    /// (`t = 0..=T`, `K_T` the hold's), `v_bar` and the box.
    Continuous {
        gains: Vec<f64>,
        centre: DVector<f64>,
        low: DVector<f64>,
        high: DVector<f64>,
    },
}

/// A trajectory compiled for tracking on a copy of the model's map and
/// readout, so it decides without the model and from any thread.
#[derive(Clone, Debug)]
pub struct Tracker {
    kind: TrackingKind,
    som: Som,
    maps: LocalMaps,
    reading: Reading,
    trajectory: Trajectory,
    /// `g_t` in f64, `T + 1` rows.
    targets: Vec<f64>,
    /// `P_t`, `t = 0..=T`, then the hold's, each (D + 1) x (D + 1) row-major.
    cost_to_go: Vec<f64>,
    inputs: Inputs,
    discount: f64,
    action_cost: f64,
    /// The search of [`TrackingKind::Mpc`] (with the model's learned ends).
    sampler: Option<Sampler>,
}

/// The linear time-varying system along the path: per step its `(A, r, B)`
/// (`t < T`), and the hold's at the end.
struct Along {
    steps: Vec<(DMatrix<f64>, DVector<f64>, DMatrix<f64>)>,
    hold: (DMatrix<f64>, DVector<f64>, DMatrix<f64>),
}

impl Tracker {
    /// Tracking `trajectory` with `n_actions` discrete actions on
    /// `predictor` (a continuous readout of the state), discount
    /// `beta` in (0, 1] and action cost `rho > 0`; `ends` the learned end
    /// probabilities `tau_s`, for the search: an end costs its state's
    /// distance at every step left ([`AtEnd::Stay`]: a fallen pole has left
    /// the path).
    pub fn discrete(
        predictor: &Predictor<'_>,
        n_actions: usize,
        trajectory: Trajectory,
        kind: TrackingKind,
        discount: f64,
        action_cost: f64,
        ends: Option<&[f32]>,
    ) -> Result<Self> {
        check_settings(predictor, &trajectory, kind, discount, action_cost)?;
        let along: Vec<Linearisation> = (0..=trajectory.steps())
            .map(|t| predictor.linearise_nearest_known(trajectory.target(t), n_actions))
            .collect();
        if let Some(a) = (0..n_actions).find(|&a| !along[0].known(a)) {
            return Err(value_error!(
                "the local linear readout has no data for action {a}: train the model on \
                 transitions with it first"
            ));
        }
        let targets = f64_targets(&trajectory);
        let system = |t: usize| {
            let g = &targets[t * trajectory.dim()..(t + 1) * trajectory.dim()];
            relaxation(&along[t], g)
        };
        let system = along_path(&trajectory, &targets, system);
        let (cost_to_go, _) = backward(&trajectory, &system, discount, action_cost)?;
        Ok(Self {
            kind,
            som: predictor.som.clone(),
            maps: predictor.maps.clone(),
            reading: predictor.reading,
            trajectory,
            targets,
            cost_to_go,
            inputs: Inputs::Discrete { along },
            discount,
            action_cost,
            sampler: match kind {
                TrackingKind::Lqr => None,
                TrackingKind::Mpc {
                    horizon,
                    samples,
                    tail,
                } => Some(Sampler {
                    horizon,
                    samples,
                    discount,
                    ends: ends.map(|tau| (tau.to_vec(), Sampler::end_scale(AtEnd::Stay, discount))),
                    terminal_values: None,
                    tail,
                }),
            },
        })
    }

    /// Tracking `trajectory` with continuous actions on `predictor`, the
    /// readout on `(u, v)`, whose action values (`K x M` row-major) give
    /// `v_bar` and the box (unless `bounds` gives another).
    pub fn continuous(
        predictor: &Predictor<'_>,
        values: &[f64],
        bounds: Option<(&[f64], &[f64])>,
        trajectory: Trajectory,
        discount: f64,
        action_cost: f64,
    ) -> Result<Self> {
        check_settings(
            predictor,
            &trajectory,
            TrackingKind::Lqr,
            discount,
            action_cost,
        )?;
        let d = trajectory.dim();
        let m = predictor.maps.inputs() - d;
        if m == 0 || values.is_empty() {
            return Err(value_error!(
                "continuous tracking needs the readout on (state, action): a model with \
                 action values"
            ));
        }
        let (centre, mut low, mut high) = value_box(values, m);
        if let Some((lo, hi)) = bounds {
            (low, high) = checked_bounds(m, lo, hi)?;
        }
        let along: Vec<Linearisation> = (0..=trajectory.steps())
            .map(|t| predictor.linearise_nearest_known(trajectory.target(t), 1))
            .collect();
        if !along[0].known(0) {
            return Err(value_error!(
                "the readout on (state, action) has no data: train the model on transitions first"
            ));
        }
        let targets = f64_targets(&trajectory);
        let system = |t: usize| {
            let g = DVector::from_column_slice(&targets[t * d..(t + 1) * d]);
            input_system(&along[t], &g, &centre)
        };
        let system = along_path(&trajectory, &targets, system);
        let (cost_to_go, gains) = backward(&trajectory, &system, discount, action_cost)?;
        Ok(Self {
            kind: TrackingKind::Lqr,
            som: predictor.som.clone(),
            maps: predictor.maps.clone(),
            reading: predictor.reading,
            trajectory,
            targets,
            cost_to_go,
            inputs: Inputs::Continuous {
                gains,
                centre,
                low,
                high,
            },
            discount,
            action_cost,
            sampler: None,
        })
    }

    /// How it decides.
    pub fn kind(&self) -> TrackingKind {
        self.kind
    }

    /// The trajectory tracked.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// `beta`.
    pub fn discount(&self) -> f64 {
        self.discount
    }

    /// `rho`.
    pub fn action_cost(&self) -> f64 {
        self.action_cost
    }

    /// Whether it plans continuous actions.
    pub fn is_continuous(&self) -> bool {
        matches!(self.inputs, Inputs::Continuous { .. })
    }

    /// The box continuous actions are clamped to.
    pub fn bounds(&self) -> Option<(&[f64], &[f64])> {
        match &self.inputs {
            Inputs::Continuous { low, high, .. } => Some((low.as_slice(), high.as_slice())),
            Inputs::Discrete { .. } => None,
        }
    }

    /// `P_t`, (D + 1) x (D + 1) row-major: `P_T = Q_T` at the path's end,
    /// and past it the hold's (the infinite-horizon LQR at `g_T`).
    pub fn cost_to_go(&self, t: usize) -> &[f64] {
        let n = (self.trajectory.dim() + 1).pow(2);
        let t = t.min(self.trajectory.steps() + 1);
        &self.cost_to_go[t * n..(t + 1) * n]
    }

    /// `K_t` of continuous tracking (from `T` on, the hold's),
    /// M x (D + 1) row-major.
    pub fn gain(&self, t: usize) -> Option<&[f64]> {
        match &self.inputs {
            Inputs::Continuous { gains, centre, .. } => {
                let n = centre.len() * (self.trajectory.dim() + 1);
                let t = t.min(self.trajectory.steps());
                Some(&gains[t * n..(t + 1) * n])
            }
            Inputs::Discrete { .. } => None,
        }
    }

    /// `V_t(u) = z_t^T P_t z_t`.
    pub fn value(&self, t: usize, u: &[f32]) -> f64 {
        sapsom_infer::local::cost_to_go(self.cost_to_go(t), self.target(t), |i| f64::from(u[i]))
    }

    fn target(&self, t: usize) -> &[f64] {
        let d = self.trajectory.dim();
        let t = t.min(self.trajectory.steps());
        &self.targets[t * d..(t + 1) * d]
    }

    fn predictor(&self) -> Predictor<'_> {
        Predictor {
            som: &self.som,
            maps: &self.maps,
            reading: self.reading,
        }
    }

    /// The discrete action at step `t` from state `u`.
    pub fn decide_discrete(&self, u: &[f32], t: usize) -> Result<usize> {
        check_vector("state", u, self.trajectory.dim())?;
        let Inputs::Discrete { along } = &self.inputs else {
            return Err(value_error!(
                "this tracker plans continuous actions: use its continuous decision"
            ));
        };
        let predictor = self.predictor();
        let mut scratch = LqrScratch::new(&predictor, along[0].n_actions());
        Ok(match &self.sampler {
            None => {
                let mut q = vec![0.0; along[0].n_actions()];
                self.lqr_choice(&predictor, along, u, None, t, &mut scratch, &mut q)
                    .0
            }
            Some(sampler) => {
                let scored = Scored {
                    predictor,
                    n_actions: along[0].n_actions(),
                    objective: Tracking {
                        tracker: self,
                        along,
                        start: t,
                    },
                };
                sampler.search(&scored, u, &mut scratch).actions[0]
            }
        })
    }

    /// The time-varying LQR's discrete action at step `t` and `V_{t+1}` of
    /// its prediction (`winner`, `u`'s where the caller knows it).
    #[allow(clippy::too_many_arguments)]
    fn lqr_choice(
        &self,
        predictor: &Predictor<'_>,
        along: &[Linearisation],
        u: &[f32],
        winner: Option<usize>,
        t: usize,
        scratch: &mut LqrScratch,
        q: &mut [f64],
    ) -> (usize, f64) {
        let next = t + 1;
        let cost_to_go = CostToGo {
            p: self.cost_to_go(next),
            target: self.target(next),
            fallback: &along[t.min(along.len() - 1)],
        };
        choose_by_cost_to_go(predictor, &cost_to_go, u, winner, scratch, q)
    }

    /// The continuous action at step `t` from state `u`:
    /// `clip(v_bar - K_t z_t)` (the kernel of an exported `continuous_lqr`
    /// policy, [`sapsom_infer::local::continuous_lqr`]).
    pub fn decide_continuous(&self, u: &[f32], t: usize) -> Result<Vec<f64>> {
        check_vector("state", u, self.trajectory.dim())?;
        let (
            Some(gain),
            Inputs::Continuous {
                centre, low, high, ..
            },
        ) = (self.gain(t), &self.inputs)
        else {
            return Err(value_error!(
                "this tracker plans discrete actions: use its discrete decision"
            ));
        };
        let mut v = vec![0.0; centre.len()];
        sapsom_infer::local::continuous_lqr(
            gain,
            self.target(t),
            centre.as_slice(),
            (low.as_slice(), high.as_slice()),
            |k| f64::from(u[k]),
            |j, x| v[j] = x,
        );
        Ok(v)
    }
}

/// The search's objective along the path from step `start`: `d_{start+k+1}`
/// after the `k`-th step, `V_{start+H}` at the end, the time-varying LQR's
/// decisions as the first sequence.
struct Tracking<'a> {
    tracker: &'a Tracker,
    along: &'a [Linearisation],
    start: usize,
}

impl Objective for Tracking<'_> {
    fn warm(
        &self,
        predictor: &Predictor<'_>,
        k: usize,
        u: &[f32],
        winner: Option<usize>,
        scratch: &mut LqrScratch,
        q: &mut [f64],
    ) -> usize {
        self.tracker
            .lqr_choice(predictor, self.along, u, winner, self.start + k, scratch, q)
            .0
    }

    fn stage(&self, k: usize, u: &[f32]) -> f64 {
        self.tracker.trajectory.distance(self.start + k + 1, u)
    }

    fn terminal(&self, k: usize, u: &[f32]) -> f64 {
        self.tracker.value(self.start + k + 1, u)
    }
}

fn check_settings(
    predictor: &Predictor<'_>,
    trajectory: &Trajectory,
    kind: TrackingKind,
    discount: f64,
    action_cost: f64,
) -> Result<()> {
    if trajectory.dim() != predictor.som.dim() {
        return Err(value_error!(
            "the trajectory has dimension {}, the model {}",
            trajectory.dim(),
            predictor.som.dim()
        ));
    }
    if !(discount > 0.0 && discount <= 1.0) {
        return Err(value_error!("discount must be in (0, 1], got {discount}"));
    }
    positive("action_cost", action_cost)?;
    if let TrackingKind::Mpc {
        horizon,
        samples,
        tail,
    } = kind
    {
        if !(1..=super::MAX_HORIZON).contains(&horizon) {
            return Err(value_error!(
                "horizon must be in 1..={}, got {horizon}",
                super::MAX_HORIZON
            ));
        }
        if tail > super::MAX_HORIZON {
            return Err(value_error!(
                "tail must be in 0..={}, got {tail}",
                super::MAX_HORIZON
            ));
        }
        if samples == 0 {
            return Err(value_error!("samples must be >= 1"));
        }
    }
    Ok(())
}

fn f64_targets(trajectory: &Trajectory) -> Vec<f64> {
    trajectory.targets().iter().map(|&v| f64::from(v)).collect()
}

/// The system of each step from `system(t)`, the model's `(A, r_0, B)` at
/// `g_t` with `r_0` its drift from `g_t`: `r_t = r_0 + g_t - g_{t+1}`; the
/// hold's is `g_T`'s own.
fn along_path(
    trajectory: &Trajectory,
    targets: &[f64],
    system: impl Fn(usize) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>),
) -> Along {
    let (d, last) = (trajectory.dim(), trajectory.steps());
    let steps = (0..last)
        .map(|t| {
            let (a, drift, b) = system(t);
            let step = DVector::from_fn(d, |i, _| targets[t * d + i] - targets[(t + 1) * d + i]);
            (a, drift + step, b)
        })
        .collect();
    Along {
        steps,
        hold: system(last),
    }
}

/// The backward recursion (module documentation) from `P_T = Q_T`: `P_t`
/// for `t = 0..=T` and the hold's `P` after them, flat; `K_t` for
/// `t = 0..T` and the hold's after them, flat M x (D + 1) each. The hold
/// (the infinite-horizon LQR at `g_T`, for decisions past `T`) falls back on
/// `Q_T` and `K_{T-1}` where the Riccati equation has no stabilising
/// solution there.
fn backward(
    trajectory: &Trajectory,
    system: &Along,
    discount: f64,
    action_cost: f64,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (d, last) = (trajectory.dim(), trajectory.steps());
    let (a, drift, b) = &system.hold;
    let m = b.ncols();
    let r = DMatrix::<f64>::identity(m, m) * action_cost;
    let end = riccati::state_cost(trajectory.precision(last));
    let hold = riccati::affine_lqr(
        a,
        drift,
        b,
        trajectory.precision(last),
        discount,
        action_cost,
    )
    .ok();
    let n = d + 1;
    let mut costs = vec![0.0; (last + 2) * n * n];
    let mut gains = vec![0.0; (last + 1) * m * n];
    let store = |out: &mut [f64], t: usize, matrix: &DMatrix<f64>| {
        let size = matrix.len();
        out[t * size..(t + 1) * size].copy_from_slice(matrix.transpose().as_slice());
    };
    store(&mut costs, last, &end);
    store(&mut costs, last + 1, hold.as_ref().map_or(&end, |(p, _)| p));
    let mut p = end;
    for t in (0..last).rev() {
        let (a, drift, b) = &system.steps[t];
        let (f, g) = riccati::affine_system(a, drift, b, discount);
        let k = riccati::gain(&f, &g, &r, &p)?;
        let next =
            riccati::state_cost(trajectory.precision(t)) + f.transpose() * &p * (&f - &g * &k);
        p = (&next + next.transpose()) * 0.5;
        if !p.iter().all(|v| v.is_finite()) {
            return Err(value_error!(
                "the tracking cost-to-go is not finite at step {t}: the model's linearisation \
                 along the path diverges (try a discount below 1)"
            ));
        }
        store(&mut costs, t, &p);
        store(&mut gains, t, &k);
        if t + 1 == last {
            store(&mut gains, last, hold.as_ref().map_or(&k, |(_, k)| k));
        }
    }
    Ok((costs, gains))
}
