//! The local linear model as an object: for a state `u`, the affine map each
//! action's continuous readout ([`crate::readout`]) predicts with,
//!
//! ```text
//! u' = A_a u + c_a,    A_a = I + J,    c_a = mu_d - J mu_u
//! ```
//!
//! of the unit that recognises `u` ([`Readout::LocalLinear`](crate::readout::Readout::LocalLinear)), or averaged
//! under the recognition density of `u` over the support's units that have
//! data ([`Readout::LocalLinearDensity`](crate::readout::Readout::LocalLinearDensity)):
//!
//! ```text
//! A_a = I + sum_j p_j J_j / sum_j p_j,    c_a = sum_j p_j (mu_d,j - J_j mu_u,j) / sum_j p_j
//! ```
//!
//! This is exactly the one-step prediction of [`Predictor::step`] written as
//! matrices (the displacement readouts have `J = 0`): it is what LQR solves
//! on. Rollouts on it are the readout's own ([`Predictor::rollout`]), one
//! linearisation per step as a rollout crosses units.
//!
//! On the readout that takes the action as an input (one pooled action,
//! `J = [J_u J_v]` on `x = (u, v)`), the map has an input matrix:
//!
//! ```text
//! u' = A u + B v + c,    A = I + J_u,    B = J_v,    c = mu_d - J_u mu_u - J_v mu_v
//! ```

use sapsom_infer::local::Affine;

use crate::readout::{Predictor, PredictorScratch};

/// Per action, the affine map `u' = A_a u + c_a` of a continuous readout at
/// one state, in f64.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearisation {
    dim: usize,
    /// `M`, the action's components (0 for the readouts of the state alone).
    inputs: usize,
    /// `A_a`, row-major, at `[a * D * D..]`.
    a: Vec<f64>,
    /// `B_a`, row-major D x M, at `[a * D * M..]`.
    b: Vec<f64>,
    /// `c_a` at `[a * D..]`.
    c: Vec<f64>,
    /// Whether some unit read for action `a` had data (otherwise `A_a = I`,
    /// `c_a = 0`: no motion, as the readout predicts).
    known: Vec<bool>,
}

impl Linearisation {
    /// `I` and `0` for every one of `n_actions` actions (nothing known).
    pub fn identity(n_actions: usize, dim: usize) -> Self {
        Self::with_inputs(n_actions, dim, 0)
    }

    /// `A = I`, `B = 0`, `c = 0` for `n_actions` actions with `inputs`
    /// action components each.
    pub fn with_inputs(n_actions: usize, dim: usize, inputs: usize) -> Self {
        let mut out = Self {
            dim,
            inputs,
            a: vec![0.0; n_actions * dim * dim],
            b: vec![0.0; n_actions * dim * inputs],
            c: vec![0.0; n_actions * dim],
            known: vec![false; n_actions],
        };
        out.reset();
        out
    }

    /// One action's known map `u' = A u + B v + c` (`a` D x D and `b` D x M
    /// row-major, `c` D).
    pub fn from_input_map(a: Vec<f64>, b: Vec<f64>, c: Vec<f64>) -> Self {
        let dim = c.len();
        debug_assert_eq!(a.len(), dim * dim);
        Self {
            dim,
            inputs: b.len() / dim.max(1),
            a,
            b,
            c,
            known: vec![true],
        }
    }

    fn reset(&mut self) {
        for a in 0..self.n_actions() {
            self.reset_action(a);
        }
    }

    /// Action `a` back to `A = I`, `B = 0`, `c = 0`, unknown.
    fn reset_action(&mut self, a: usize) {
        let (d, m) = (self.dim, self.inputs);
        let block = &mut self.a[a * d * d..(a + 1) * d * d];
        block.fill(0.0);
        for i in 0..d {
            block[i * d + i] = 1.0;
        }
        self.b[a * d * m..(a + 1) * d * m].fill(0.0);
        self.c[a * d..(a + 1) * d].fill(0.0);
        self.known[a] = false;
    }

    /// The state dimension `D`.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The number of actions `K`.
    pub fn n_actions(&self) -> usize {
        self.known.len()
    }

    /// `A_a`, row-major (D x D).
    pub fn a(&self, action: usize) -> &[f64] {
        let dd = self.dim * self.dim;
        &self.a[action * dd..(action + 1) * dd]
    }

    /// `M`, the action components `B` maps (0 without an action input).
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// `B_a`, row-major (D x M; empty without an action input).
    pub fn b(&self, action: usize) -> &[f64] {
        let dm = self.dim * self.inputs;
        &self.b[action * dm..(action + 1) * dm]
    }

    /// `c_a` (D).
    pub fn c(&self, action: usize) -> &[f64] {
        &self.c[action * self.dim..(action + 1) * self.dim]
    }

    /// Whether the readout had data for `action` at this state.
    pub fn known(&self, action: usize) -> bool {
        self.known[action]
    }

    /// Whether `action`'s map moves the state with the action input
    /// (`B_a != 0`); false without an action input.
    pub fn moves_with_input(&self, action: usize) -> bool {
        self.b(action).iter().any(|&v| v != 0.0)
    }

    /// Action `action`'s map as the decision kernels step it.
    pub(crate) fn affine(&self, action: usize) -> Affine<'_> {
        Affine::Dense {
            a: self.a(action),
            c: self.c(action),
        }
    }

    /// `A_a u + c_a` into `out` (both of D entries).
    pub fn step(&self, action: usize, u: &[f64], out: &mut [f64]) {
        self.affine(action).step(u, out);
    }

    /// Adds `weight * (J_u, J_v, mu_d - J mu_x)` of unit `s` for action `a`.
    fn add_unit(&mut self, predictor: &Predictor<'_>, a: usize, s: usize, weight: f64) {
        let (d, m) = (self.dim, self.inputs);
        let p = d + m;
        let maps = predictor.maps;
        debug_assert_eq!(maps.inputs(), p);
        let linear = predictor.reading.readout.is_linear();
        let unit = maps.unit(a, s);
        let block = &mut self.a[a * d * d..(a + 1) * d * d];
        let input = &mut self.b[a * d * m..(a + 1) * d * m];
        let c = &mut self.c[a * d..(a + 1) * d];
        for i in 0..d {
            let ci = if linear {
                for (k, &jik) in unit.jacobian[i * p..(i + 1) * p].iter().enumerate() {
                    let jik = f64::from(jik);
                    if k < d {
                        block[i * d + k] += weight * jik;
                    } else {
                        input[i * m + k - d] += weight * jik;
                    }
                }
                unit.affine_offset(i)
            } else {
                f64::from(unit.offset[i])
            };
            c[i] += weight * ci;
        }
    }
}

impl Predictor<'_> {
    /// The linearisation of this readout at `u` for every action, into
    /// `out` (`out` has this model's actions and dimension).
    pub fn linearise_into(
        &self,
        u: &[f32],
        scratch: &mut PredictorScratch,
        out: &mut Linearisation,
    ) {
        out.reset();
        let d = out.dim;
        let n_actions = out.n_actions();
        if self.reading.readout.is_density() {
            let rec = self.recognise(u, scratch);
            for a in 0..n_actions {
                // J and c accumulate on top of the identity: subtract it,
                // average, then put it back.
                let mut total = 0.0f64;
                for i in 0..d {
                    out.a[a * d * d + i * d + i] = 0.0;
                }
                for &s in rec.support() {
                    let p = f64::from(rec.density()[s]);
                    if p > 0.0 && self.maps.known(a, s) {
                        out.add_unit(self, a, s, p);
                        total += p;
                    }
                }
                if total > 0.0 {
                    let dm = d * out.inputs;
                    out.a[a * d * d..(a + 1) * d * d]
                        .iter_mut()
                        .chain(&mut out.b[a * dm..(a + 1) * dm])
                        .for_each(|v| *v /= total);
                    out.c[a * d..(a + 1) * d]
                        .iter_mut()
                        .for_each(|v| *v /= total);
                }
                for i in 0..d {
                    out.a[a * d * d + i * d + i] += 1.0;
                }
                out.known[a] = total > 0.0;
            }
        } else {
            let s = self.som.winner(u, &mut scratch.distances);
            for a in 0..n_actions {
                if self.maps.known(a, s) {
                    out.add_unit(self, a, s, 1.0);
                    out.known[a] = true;
                }
            }
        }
    }

    /// [`Self::linearise`], where each action the readout does not know at
    /// `u` takes the local map of the unit nearest `u` (in the recognition
    /// metric) that knows it: what LQR solves on at a goal the exploration
    /// did not reach. A map knows an action where it has data for it and, on
    /// the local linear readout with the action as an input, where it moves
    /// the state with the input (`B != 0`): a unit whose transitions all took
    /// the same action has data but no `B`, and LQR on it would never act.
    /// An action no unit knows keeps the map the readout has at `u`.
    pub fn linearise_nearest_known(&self, u: &[f32], n_actions: usize) -> Linearisation {
        let mut out = self.linearise(u, n_actions);
        let actuated = self.maps.inputs() > self.som.dim() && self.reading.readout.is_linear();
        let n = self.som.grid().len();
        for a in 0..n_actions {
            if out.known[a] && (!actuated || out.moves_with_input(a)) {
                continue;
            }
            let nearest = (0..n)
                .filter(|&s| {
                    self.maps.known(a, s) && (!actuated || self.maps.moves_with_input(a, s))
                })
                .map(|s| (self.som.distance_to(u, s), s))
                .min_by(|x, y| x.0.total_cmp(&y.0));
            if let Some((_, s)) = nearest {
                out.reset_action(a);
                out.add_unit(self, a, s, 1.0);
                out.known[a] = true;
            }
        }
        out
    }

    /// [`Self::linearise_into`], allocating.
    pub fn linearise(&self, u: &[f32], n_actions: usize) -> Linearisation {
        let (d, p) = (self.som.dim(), self.maps.inputs());
        let mut out = Linearisation::with_inputs(n_actions, d, p - d);
        self.linearise_into(u, &mut PredictorScratch::new(self.som), &mut out);
        out
    }
}
