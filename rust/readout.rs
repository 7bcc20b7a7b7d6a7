//! Readouts: how a prediction turns what the model learned into a state.
//!
//! The paper's readouts name units ([`Readout::Mode`], [`Readout::Expectation`]
//! in [`crate::transitions`]): a predicted state is a codebook vector, or a
//! mixture of them, so prediction is bounded by the map's quantization. The
//! continuous readouts here predict a state that varies within a unit's cell.
//! They are learned online from every transition `(u_t, a_t, u_{t+1})` of
//! joint training (wherever `T_a` learns: `learn_transitions`), in the same
//! pass as the map and `T_a`, weighted by the
//! neighbourhood `h_s(u_t)` of `u_t`'s recognition (the winner's weight is 1;
//! units below [`READOUT_FLOOR`] are skipped). Per unit `s` and action `a`,
//! with `d_t = u_{t+1} - u_t`:
//!
//! ```text
//! W     = sum_t h                                   weight
//! mu_u  = sum_t h u_t / W                           mean state
//! mu_d  = sum_t h d_t / W                           mean displacement
//! S_uu  = sum_t h (u_t - mu_u)(u_t - mu_u)^T        state scatter
//! S_du  = sum_t h (d_t - mu_d)(u_t - mu_u)^T        cross scatter
//! ```
//!
//! kept exact in one pass by West's weighted form of Welford's update
//! (`W' = W + h`, `f = h W / W'`, `S += f (x - mean)(y - mean)^T` with the
//! old means, then `mean += (h / W') (x - mean)`). From them:
//!
//! - [`Readout::Displacement`]: `u' = u + mu_d(a, s*(u))`;
//! - [`Readout::LocalLinear`] (a local linear map, Ritter, Martinetz &
//!   Schulten 1992): `u' = u + mu_d + J (u - mu_u)` with
//!   `J = S_du (S_uu + R)^-1`, `R = rho diag(S_uu)`: the neighbourhood-weighted
//!   least-squares fit of `d = c + J u` with a free intercept, written about
//!   the unit's data mean `mu_u` (which its codebook vector tracks). The ridge
//!   `rho` ([`Params::readout_ridge`](crate::Params::readout_ridge)) is
//!   relative to each component's own spread, so the rule does not depend on
//!   the units of the state;
//! - their density forms average the unit predictions under the recognition
//!   density `p` of `u`: `u' = u + sum_j p_j D_j(u) / sum_j p_j` over the
//!   support's units that have data.
//!
//! A unit that has no data for an action (`W = 0`) predicts no motion and is
//! reported as unknown. Multi-step predictions feed each predicted state back
//! through recognition.
//!
//! **The action as an input.** A model whose discrete actions stand for
//! continuous ones ([`Params::action_values`](crate::Params::action_values),
//! `v_a` of `M` components) also learns one readout per unit pooled over all
//! actions, on the input `x = (u, v)` with `v` the action taken:
//!
//! ```text
//! d = mu_d + J_u (u - mu_u) + J_v (v - mu_v),    [J_u J_v] = S_dx (S_xx + R)^-1
//! ```
//!
//! the same statistics and fit on `D + M` inputs (`mu_x = (mu_u, mu_v)`,
//! `S_xx`, `S_dx`), so that a planner reads the input matrix `B = J_v`
//! straight from the model ([`crate::linear`]).

use sapsom_infer::local::UnitMap;

use crate::error::{Result, value_error};
use crate::grid::Grid;
use crate::som::{Recognition, Som, Width};

/// Neighbours whose activation is below this (the winner's is 1) do not
/// learn the readouts: they would carry less than 0.1 % of the winner's
/// weight, at the cost of a scatter update each.
pub const READOUT_FLOOR: f32 = 1e-3;

/// The default ridge `rho` of the local linear readout.
pub const DEFAULT_READOUT_RIDGE: f64 = 1e-3;

/// How a prediction turns the learned model into a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Readout {
    /// `w_{next_a(s)}`: the most likely next unit other than the current one
    /// (the paper's prediction by mode).
    Mode,
    /// `sum_j (T_a p)_j w_j`, with `p` the recognition density of the state.
    Expectation,
    /// `u + mu_d(a, s*(u))`: the winner's mean displacement.
    Displacement,
    /// `u + mu_d + J (u - mu_u)` of the winner: its local linear map.
    LocalLinear,
    /// The displacement averaged under the recognition density.
    DisplacementDensity,
    /// The local linear map averaged under the recognition density.
    LocalLinearDensity,
}

impl Readout {
    /// Every readout, in the order of their names.
    pub const ALL: [Self; 6] = [
        Self::Mode,
        Self::Expectation,
        Self::Displacement,
        Self::LocalLinear,
        Self::DisplacementDensity,
        Self::LocalLinearDensity,
    ];

    /// The readout's name, as Python spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mode => "mode",
            Self::Expectation => "expectation",
            Self::Displacement => "displacement",
            Self::LocalLinear => "local_linear",
            Self::DisplacementDensity => "displacement_density",
            Self::LocalLinearDensity => "local_linear_density",
        }
    }

    /// The readout of this name.
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL
                    .iter()
                    .map(|r| format!("{:?}", r.name()))
                    .collect();
                value_error!("readout must be one of {}, got {name:?}", names.join(", "))
            })
    }

    /// Whether the readout predicts a continuous state from the learned
    /// displacements (not a codebook vector or a mixture of them).
    pub fn is_continuous(self) -> bool {
        !matches!(self, Self::Mode | Self::Expectation)
    }

    /// Whether the continuous readout applies the Jacobian.
    pub(crate) fn is_linear(self) -> bool {
        matches!(self, Self::LocalLinear | Self::LocalLinearDensity)
    }

    /// Whether the continuous readout averages under the density.
    pub(crate) fn is_density(self) -> bool {
        matches!(self, Self::DisplacementDensity | Self::LocalLinearDensity)
    }
}

/// The names of the statistics, in [`ReadoutStats::to_arrays`] order.
pub const STATISTICS: [&str; 5] = [
    "weight",
    "mean_state",
    "mean_displacement",
    "state_scatter",
    "cross_scatter",
];

/// The shapes of [`STATISTICS`] for `k` actions, `n` units and dimension `d`
/// (the readouts of the state alone).
pub fn statistic_shapes(k: usize, n: usize, d: usize) -> [Vec<usize>; 5] {
    input_statistic_shapes(k, n, d, d)
}

/// The shapes of [`STATISTICS`] for `k` actions, `n` units, dimension `d`
/// and `p` inputs: `W` (K, N), `mu_x` (K, N, P), `mu_d` (K, N, D), `S_xx`
/// (K, N, P, P) and `S_dx` (K, N, D, P).
pub fn input_statistic_shapes(k: usize, n: usize, d: usize, p: usize) -> [Vec<usize>; 5] {
    [
        vec![k, n],
        vec![k, n, p],
        vec![k, n, d],
        vec![k, n, p, p],
        vec![k, n, d, p],
    ]
}

/// The statistics every continuous readout is computed from, per action and
/// unit (see the module documentation), in f64 so that a long training run
/// accumulates no rounding.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadoutStats {
    n_actions: usize,
    n_units: usize,
    dim: usize,
    /// `P`, the inputs: `D` for the state alone, `D + M` with the action.
    inputs: usize,
    /// `W` at `[a * N + s]`.
    weight: Vec<f64>,
    /// `mu_x` (`mu_u` for the state alone) at `[(a * N + s) * P + i]`.
    mean_state: Vec<f64>,
    /// `mu_d` at `[(a * N + s) * D + i]`.
    mean_displacement: Vec<f64>,
    /// `S_xx[i][k]` at `[((a * N + s) * P + i) * P + k]`.
    state_scatter: Vec<f64>,
    /// `S_dx[i][k]` (displacement component i, input k) at
    /// `[((a * N + s) * D + i) * P + k]`.
    cross_scatter: Vec<f64>,
}

impl ReadoutStats {
    /// No data yet, for the readouts of the state alone.
    pub fn new(n_actions: usize, n_units: usize, dim: usize) -> Self {
        Self::with_inputs(n_actions, n_units, dim, dim)
    }

    /// No data yet, on `inputs` inputs (the state's `dim` first).
    pub fn with_inputs(n_actions: usize, n_units: usize, dim: usize, inputs: usize) -> Self {
        let cells = n_actions * n_units;
        Self {
            n_actions,
            n_units,
            dim,
            inputs,
            weight: vec![0.0; cells],
            mean_state: vec![0.0; cells * inputs],
            mean_displacement: vec![0.0; cells * dim],
            state_scatter: vec![0.0; cells * inputs * inputs],
            cross_scatter: vec![0.0; cells * dim * inputs],
        }
    }

    /// `P`, the number of inputs.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Whether no transition was learned.
    pub fn is_empty(&self) -> bool {
        self.weight.iter().all(|&w| w == 0.0)
    }

    /// `W(a, s)`: the neighbourhood-weighted count of transitions learned.
    pub fn weight(&self, a: usize, s: usize) -> f64 {
        self.weight[a * self.n_units + s]
    }

    /// The data of unit `s` pooled over actions: returns `W = sum_a W_a` and
    /// writes the state's mean `mu = sum_a W_a mu_a / W` into `mean` (D) and
    /// its covariance `(sum_a S_a + W_a (mu_a - mu)(mu_a - mu)^T) / W` into
    /// `cov` (D x D, row-major); both zero where `W = 0`.
    pub(crate) fn unit_moments(&self, s: usize, mean: &mut [f64], cov: &mut [f64]) -> f64 {
        let (d, p) = (self.dim, self.inputs);
        mean.fill(0.0);
        cov.fill(0.0);
        let pooled = self.pool((0..self.n_actions).map(|a| a * self.n_units + s));
        if pooled.weight <= 0.0 {
            return 0.0;
        }
        mean.copy_from_slice(&pooled.mean_x[..d]);
        for i in 0..d {
            for k in 0..d {
                cov[i * d + k] = pooled.s_xx[i * p + k] / pooled.weight;
            }
        }
        pooled.weight
    }

    /// The statistics of `cells` (`a * N + s`) as those of one cell learned
    /// from all their samples (Chan's parallel combination):
    ///
    /// ```text
    /// W = sum_c W_c,   mu = sum_c W_c mu_c / W,
    /// S_xx = sum_c S_xx,c + W_c (mu_x,c - mu_x)(mu_x,c - mu_x)^T,
    /// S_dx = sum_c S_dx,c + W_c (mu_d,c - mu_d)(mu_x,c - mu_x)^T
    /// ```
    pub(crate) fn pool(&self, cells: impl Iterator<Item = usize> + Clone) -> Pooled {
        let (d, p) = (self.dim, self.inputs);
        let mut out = Pooled {
            weight: cells.clone().map(|c| self.weight[c]).sum(),
            mean_x: vec![0.0; p],
            mean_d: vec![0.0; d],
            s_xx: vec![0.0; p * p],
            s_dx: vec![0.0; d * p],
        };
        if out.weight <= 0.0 {
            return out;
        }
        for c in cells.clone() {
            let w = self.weight[c] / out.weight;
            for (m, &v) in out
                .mean_x
                .iter_mut()
                .zip(&self.mean_state[c * p..(c + 1) * p])
            {
                *m += w * v;
            }
            for (m, &v) in out
                .mean_d
                .iter_mut()
                .zip(&self.mean_displacement[c * d..(c + 1) * d])
            {
                *m += w * v;
            }
        }
        for c in cells {
            let w = self.weight[c];
            let mu_x = &self.mean_state[c * p..(c + 1) * p];
            let mu_d = &self.mean_displacement[c * d..(c + 1) * d];
            let s_xx = &self.state_scatter[c * p * p..(c + 1) * p * p];
            let s_dx = &self.cross_scatter[c * d * p..(c + 1) * d * p];
            for i in 0..p {
                for k in 0..p {
                    out.s_xx[i * p + k] +=
                        s_xx[i * p + k] + w * (mu_x[i] - out.mean_x[i]) * (mu_x[k] - out.mean_x[k]);
                }
            }
            for i in 0..d {
                for k in 0..p {
                    out.s_dx[i * p + k] +=
                        s_dx[i * p + k] + w * (mu_d[i] - out.mean_d[i]) * (mu_x[k] - out.mean_x[k]);
                }
            }
        }
        out
    }

    /// `N`, the units.
    pub(crate) fn n_units(&self) -> usize {
        self.n_units
    }

    /// Learns the transition `u -> u_next` under action `a`, weighted by
    /// the activation of `rec`, the recognition of `u`. The inputs are `u`,
    /// followed by `input` (the action's `M` components) when the statistics
    /// take the action as an input. `sample` is a buffer (any contents) for
    /// the sample and its centred inputs, kept by the caller so that a step
    /// allocates nothing.
    pub(crate) fn learn(
        &mut self,
        a: usize,
        u: &[f32],
        input: &[f64],
        u_next: &[f32],
        rec: &Recognition,
        sample: &mut Vec<f64>,
    ) {
        let (d, p) = (self.dim, self.inputs);
        debug_assert_eq!(u.len() + input.len(), p);
        sample.clear();
        sample.extend(u.iter().map(|&v| f64::from(v)));
        sample.extend_from_slice(input);
        // The displacement is taken in f32, as the states are.
        sample.extend(u_next.iter().zip(u).map(|(&n, &v)| f64::from(n - v)));
        sample.resize(2 * p + d, 0.0);
        let (x, rest) = sample.split_at_mut(p);
        let (disp, centred) = rest.split_at_mut(d);
        for &s in rec.support() {
            let h = rec.activation()[s];
            if h >= READOUT_FLOOR {
                self.add(a * self.n_units + s, f64::from(h), x, disp, centred);
            }
        }
    }

    /// West's update of cell `a * N + s` with the sample `(x, d)` of weight
    /// `h`; `centred` (P entries) is a buffer for `x - mu_x`.
    fn add(&mut self, cell: usize, h: f64, x: &[f64], disp: &[f64], centred: &mut [f64]) {
        let (d, p) = (self.dim, self.inputs);
        let total = self.weight[cell] + h;
        let f = h * self.weight[cell] / total;
        let step = h / total;
        self.weight[cell] = total;
        let mean_x = &mut self.mean_state[cell * p..(cell + 1) * p];
        let mean_d = &mut self.mean_displacement[cell * d..(cell + 1) * d];
        let s_xx = &mut self.state_scatter[cell * p * p..(cell + 1) * p * p];
        let s_dx = &mut self.cross_scatter[cell * d * p..(cell + 1) * d * p];
        for ((c, &xk), &mk) in centred.iter_mut().zip(x).zip(mean_x.iter()) {
            *c = xk - mk;
        }
        // (f (x_i - mu_i)) (x_k - mu_k), in that order, row by row.
        for (row, &ci) in s_xx.chunks_exact_mut(p).zip(centred.iter()) {
            let fi = f * ci;
            for (s, &ck) in row.iter_mut().zip(centred.iter()) {
                *s += fi * ck;
            }
        }
        for (i, row) in s_dx.chunks_exact_mut(p).enumerate() {
            let fdi = f * (disp[i] - mean_d[i]);
            for (s, &ck) in row.iter_mut().zip(centred.iter()) {
                *s += fdi * ck;
            }
        }
        for i in 0..p {
            mean_x[i] += step * (x[i] - mean_x[i]);
        }
        for i in 0..d {
            mean_d[i] += step * (disp[i] - mean_d[i]);
        }
    }

    /// The local maps of every action and unit, with ridge `rho`.
    pub fn compile(&self, ridge: f64) -> LocalMaps {
        let (k, n, d, p) = (self.n_actions, self.n_units, self.dim, self.inputs);
        let mut maps = LocalMaps {
            n_units: n,
            dim: d,
            inputs: p,
            known: vec![false; k * n],
            anchor: vec![0.0; k * n * p],
            offset: vec![0.0; k * n * d],
            jacobian: vec![0.0; k * n * d * p],
        };
        let mut system = vec![0.0f64; p * p];
        for cell in 0..k * n {
            if self.weight[cell] == 0.0 {
                continue;
            }
            maps.known[cell] = true;
            let inputs = cell * p..(cell + 1) * p;
            let outputs = cell * d..(cell + 1) * d;
            let rectangle = cell * d * p..(cell + 1) * d * p;
            for (out, &m) in maps.anchor[inputs]
                .iter_mut()
                .zip(&self.mean_state[cell * p..])
            {
                *out = m as f32;
            }
            for (out, &m) in maps.offset[outputs.clone()]
                .iter_mut()
                .zip(&self.mean_displacement[outputs])
            {
                *out = m as f32;
            }
            let s_xx = &self.state_scatter[cell * p * p..(cell + 1) * p * p];
            system.copy_from_slice(s_xx);
            for i in 0..p {
                system[i * p + i] += ridge * s_xx[i * p + i];
            }
            jacobian(
                &mut system,
                &self.cross_scatter[rectangle.clone()],
                p,
                &mut maps.jacobian[rectangle],
            );
        }
        maps
    }

    /// The statistics as flat row-major arrays in the shapes of
    /// [`input_statistic_shapes`] (`W` (K, N), `mu_u` and `mu_d` (K, N, D),
    /// `S_uu` and `S_du` (K, N, D, D) for the state alone), the model file's
    /// tensors in that order.
    pub fn to_arrays(&self) -> [&[f64]; 5] {
        [
            &self.weight,
            &self.mean_state,
            &self.mean_displacement,
            &self.state_scatter,
            &self.cross_scatter,
        ]
    }

    /// Statistics from the arrays of [`Self::to_arrays`], checked: the
    /// sizes, finite values and `W >= 0`.
    pub fn from_arrays(
        n_actions: usize,
        n_units: usize,
        dim: usize,
        arrays: [Vec<f64>; 5],
    ) -> Result<Self> {
        Self::from_input_arrays(n_actions, n_units, dim, dim, arrays)
    }

    /// [`Self::from_arrays`] on `inputs` inputs.
    pub fn from_input_arrays(
        n_actions: usize,
        n_units: usize,
        dim: usize,
        inputs: usize,
        arrays: [Vec<f64>; 5],
    ) -> Result<Self> {
        let shapes = input_statistic_shapes(n_actions, n_units, dim, inputs);
        for ((array, shape), name) in arrays.iter().zip(shapes).zip(STATISTICS) {
            let size: usize = shape.iter().product();
            if array.len() != size {
                return Err(value_error!(
                    "readout {name} must have {size} entries, got {}",
                    array.len()
                ));
            }
            if array.iter().any(|v| !v.is_finite()) {
                return Err(value_error!("readout {name} must be finite"));
            }
        }
        let [
            weight,
            mean_state,
            mean_displacement,
            state_scatter,
            cross_scatter,
        ] = arrays;
        if let Some(cell) = weight.iter().position(|&w| w < 0.0) {
            return Err(value_error!(
                "readout weight must be >= 0, entry {cell} is {}",
                weight[cell]
            ));
        }
        Ok(Self {
            n_actions,
            n_units,
            dim,
            inputs,
            weight,
            mean_state,
            mean_displacement,
            state_scatter,
            cross_scatter,
        })
    }
}

/// The statistics of several cells pooled ([`ReadoutStats::pool`]): `W`,
/// `mu_x` (P), `mu_d` (D), `S_xx` (P x P) and `S_dx` (D x P), row-major.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Pooled {
    pub(crate) weight: f64,
    pub(crate) mean_x: Vec<f64>,
    pub(crate) mean_d: Vec<f64>,
    pub(crate) s_xx: Vec<f64>,
    pub(crate) s_dx: Vec<f64>,
}

impl Pooled {
    /// `J = S_dx (S_xx + R)^-1` with `R = diag(ridge)` (P entries), D x P
    /// row-major.
    pub(crate) fn jacobian(&self, ridge: &[f64]) -> Vec<f64> {
        let p = self.mean_x.len();
        let mut system = self.s_xx.clone();
        for (i, &r) in ridge.iter().enumerate() {
            system[i * p + i] += r;
        }
        let mut out = vec![0.0f32; self.s_dx.len()];
        jacobian(&mut system, &self.s_dx, p, &mut out);
        out.into_iter().map(f64::from).collect()
    }
}

/// `J = S_dx (S_xx + R)^-1`, by a Cholesky factorisation of the symmetric
/// `P x P` `system = S_xx + R` (overwritten); `cross` and `out` have rows of
/// `P`, one per displacement component. Inputs without spread (a zero
/// pivot) get no Jacobian entries: along them the unit has no information.
fn jacobian(system: &mut [f64], cross: &[f64], d: usize, out: &mut [f32]) {
    // L L^T = A in the lower triangle; a pivot below `tiny` marks a
    // direction without data, left out of the solve.
    let scale = (0..d).map(|i| system[i * d + i]).fold(0.0f64, f64::max);
    let tiny = scale * 1e-12;
    let mut usable = vec![true; d];
    for j in 0..d {
        let mut pivot = system[j * d + j];
        for k in 0..j {
            pivot -= system[j * d + k] * system[j * d + k];
        }
        if pivot.is_nan() || pivot <= tiny {
            usable[j] = false;
            for i in j..d {
                system[i * d + j] = 0.0;
            }
            continue;
        }
        let root = pivot.sqrt();
        system[j * d + j] = root;
        for i in j + 1..d {
            let mut v = system[i * d + j];
            for k in 0..j {
                v -= system[i * d + k] * system[j * d + k];
            }
            system[i * d + j] = v / root;
        }
    }
    // Row r of J solves A x = row r of S_dx (A is symmetric).
    let mut x = vec![0.0f64; d];
    for r in 0..cross.len() / d {
        let b = &cross[r * d..(r + 1) * d];
        for j in 0..d {
            x[j] = if usable[j] {
                let mut v = b[j];
                for k in 0..j {
                    v -= system[j * d + k] * x[k];
                }
                v / system[j * d + j]
            } else {
                0.0
            };
        }
        for j in (0..d).rev() {
            x[j] = if usable[j] {
                let mut v = x[j];
                for k in j + 1..d {
                    v -= system[k * d + j] * x[k];
                }
                v / system[j * d + j]
            } else {
                0.0
            };
        }
        for (o, &v) in out[r * d..(r + 1) * d].iter_mut().zip(&x) {
            *o = v as f32;
        }
    }
}

/// The compiled continuous readouts: per action and unit, the anchor
/// `mu_u`, the offset `mu_d` and the Jacobian `J` (see the module
/// documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct LocalMaps {
    n_units: usize,
    dim: usize,
    inputs: usize,
    known: Vec<bool>,
    anchor: Vec<f32>,
    offset: Vec<f32>,
    jacobian: Vec<f32>,
}

impl LocalMaps {
    /// Whether unit `s` has data for action `a`.
    pub fn known(&self, a: usize, s: usize) -> bool {
        self.known[a * self.n_units + s]
    }

    /// `P`, the inputs of each map (`D`, or `D + M` with the action).
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Whether unit `s`'s map for action `a` moves the state with the action
    /// input: some entry of `J_v` is nonzero. An input without spread in the
    /// unit's data (every transition it learned from took the same action)
    /// gets no entries; false on the maps of the state alone.
    pub fn moves_with_input(&self, a: usize, s: usize) -> bool {
        let d = self.dim;
        self.inputs > d
            && self
                .jacobian(a, s)
                .chunks_exact(self.inputs)
                .any(|row| row[d..].iter().any(|&j| j != 0.0))
    }

    /// `mu_u(a, s)` (`mu_x` of `P` entries).
    pub fn anchor(&self, a: usize, s: usize) -> &[f32] {
        let cell = a * self.n_units + s;
        &self.anchor[cell * self.inputs..(cell + 1) * self.inputs]
    }

    /// `mu_d(a, s)`.
    pub fn offset(&self, a: usize, s: usize) -> &[f32] {
        let cell = a * self.n_units + s;
        &self.offset[cell * self.dim..(cell + 1) * self.dim]
    }

    /// `J(a, s)`, row-major D x P (row i: displacement component i).
    pub fn jacobian(&self, a: usize, s: usize) -> &[f32] {
        let (cell, dp) = (a * self.n_units + s, self.dim * self.inputs);
        &self.jacobian[cell * dp..(cell + 1) * dp]
    }

    /// The map of unit `s` for action `a`, as the decision kernels read it.
    pub fn unit(&self, a: usize, s: usize) -> UnitMap<'_> {
        UnitMap {
            jacobian: self.jacobian(a, s),
            anchor: self.anchor(a, s),
            offset: self.offset(a, s),
        }
    }

    /// Adds `weight * D_s(x)` to `out`: the displacement `mu_d`, plus
    /// `J (x - mu_x)` when `linear` (`x` of `P` inputs).
    fn add_displacement(
        &self,
        a: usize,
        s: usize,
        x: &[f32],
        linear: bool,
        weight: f64,
        out: &mut [f64],
    ) {
        let unit = self.unit(a, s);
        for (i, o) in out.iter_mut().enumerate().take(self.dim) {
            let v = if linear {
                unit.motion(i, x)
            } else {
                f64::from(unit.offset[i])
            };
            *o += weight * v;
        }
    }
}

/// How a continuous readout is read: which one, and the recognition its
/// density forms use (the model's adaptive width and support threshold).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// A continuous readout.
    pub readout: Readout,
    /// The width the density forms recognise with.
    pub width: Width,
    /// The support threshold the density forms recognise with.
    pub support_threshold: f64,
}

/// A continuous readout run on a map: what a rollout needs to predict.
#[derive(Clone, Debug)]
pub struct Predictor<'a> {
    /// The map states are recognised with.
    pub som: &'a Som,
    /// The compiled local maps.
    pub maps: &'a LocalMaps,
    /// The readout and its recognition.
    pub reading: Reading,
}

/// Buffers a [`Predictor`] reuses from step to step (the recognition's
/// only once a density readout asks for it).
#[derive(Clone, Debug)]
pub struct PredictorScratch {
    grid: Grid,
    rec: Option<Recognition>,
    pub(crate) distances: Vec<f32>,
    motion: Vec<f64>,
    /// `x = (u, v)` of the readouts that take the action as an input.
    input: Vec<f32>,
}

impl PredictorScratch {
    /// Buffers for `som`.
    pub fn new(som: &Som) -> Self {
        Self {
            grid: som.grid(),
            rec: None,
            distances: vec![0.0; som.grid().len()],
            motion: vec![0.0; som.dim()],
            input: Vec::new(),
        }
    }

    fn rec(&mut self) -> &mut Recognition {
        let grid = self.grid;
        self.rec.get_or_insert_with(|| Recognition::new(grid))
    }
}

impl Predictor<'_> {
    /// Recognises `u` as the density readouts do, into `scratch`.
    pub(crate) fn recognise<'s>(
        &self,
        u: &[f32],
        scratch: &'s mut PredictorScratch,
    ) -> &'s Recognition {
        let Reading {
            width,
            support_threshold,
            ..
        } = self.reading;
        let rec = scratch.rec();
        self.som.recognise(u, width, support_threshold, rec);
        rec
    }

    /// One step: `u' = u + D(u)` under action `a`, into `out`; returns
    /// whether some unit the prediction read had data. `u` and `out` have
    /// the map's dimension; `readout` is continuous.
    pub fn step(
        &self,
        u: &[f32],
        a: usize,
        scratch: &mut PredictorScratch,
        out: &mut [f32],
    ) -> bool {
        self.step_at(u, &[], a, None, scratch, out)
    }

    /// [`Self::step`] from a state `u` whose winner `s` is known: the
    /// readouts of the winner skip their search (the density forms recognise
    /// `u` as always).
    pub(crate) fn step_from(
        &self,
        u: &[f32],
        s: usize,
        a: usize,
        scratch: &mut PredictorScratch,
        out: &mut [f32],
    ) -> bool {
        self.step_at(u, &[], a, Some(s), scratch, out)
    }

    /// One step of the readout that takes the action as an input (its maps
    /// have `D + M` inputs, one pooled action): `u' = u + D(u, v)` for the
    /// continuous action `v` (M entries), into `out`.
    pub fn step_input(
        &self,
        u: &[f32],
        v: &[f64],
        scratch: &mut PredictorScratch,
        out: &mut [f32],
    ) -> bool {
        self.step_at(u, v, 0, None, scratch, out)
    }

    /// The step on the inputs `x = (u, v)` (`v` empty for the readouts of the
    /// state alone), `x` built in the scratch's buffer.
    fn step_at(
        &self,
        u: &[f32],
        v: &[f64],
        a: usize,
        winner: Option<usize>,
        scratch: &mut PredictorScratch,
        out: &mut [f32],
    ) -> bool {
        let mut x = std::mem::take(&mut scratch.input);
        x.clear();
        x.extend_from_slice(u);
        x.extend(v.iter().map(|&c| c as f32));
        let known = self.step_on(u, &x, a, winner, scratch, out);
        scratch.input = x;
        known
    }

    /// `u' = u + D(x)` under action `a`, recognising `u` (its winner, when
    /// not given) and reading the maps at the inputs `x`.
    fn step_on(
        &self,
        u: &[f32],
        x: &[f32],
        a: usize,
        winner: Option<usize>,
        scratch: &mut PredictorScratch,
        out: &mut [f32],
    ) -> bool {
        let Reading {
            readout,
            width,
            support_threshold,
        } = self.reading;
        let linear = readout.is_linear();
        let motion = &mut scratch.motion;
        motion.fill(0.0);
        let known = if readout.is_density() {
            let rec = scratch
                .rec
                .get_or_insert_with(|| Recognition::new(scratch.grid));
            self.som.recognise(u, width, support_threshold, rec);
            let mut total = 0.0f64;
            for &s in rec.support() {
                let p = f64::from(rec.density()[s]);
                if p > 0.0 && self.maps.known(a, s) {
                    self.maps.add_displacement(a, s, x, linear, p, motion);
                    total += p;
                }
            }
            if total > 0.0 {
                motion.iter_mut().for_each(|m| *m /= total);
            }
            total > 0.0
        } else {
            let s = winner.unwrap_or_else(|| self.som.winner(u, &mut scratch.distances));
            if linear {
                // The prediction the exported lookahead policy makes.
                self.maps.unit(a, s).predict(u, x, out);
                return self.maps.known(a, s);
            }
            self.maps.add_displacement(a, s, x, linear, 1.0, motion);
            self.maps.known(a, s)
        };
        for ((o, &ui), &m) in out.iter_mut().zip(u).zip(motion.iter()) {
            *o = (f64::from(ui) + m) as f32;
        }
        known
    }

    /// The states after each action from `u` (rows of D, flat), each step
    /// fed back through recognition. Fails if a prediction is not finite.
    pub fn rollout(&self, u: &[f32], actions: &[usize], out: &mut [f32]) -> Result<()> {
        let d = self.som.dim();
        let mut scratch = PredictorScratch::new(self.som);
        let mut current = u.to_vec();
        for (row, &a) in out.chunks_exact_mut(d).zip(actions) {
            self.step(&current, a, &mut scratch, row);
            crate::error::check_finite("predicted state", row)?;
            current.copy_from_slice(row);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for r in Readout::ALL {
            assert_eq!(Readout::from_name(r.name()).unwrap(), r);
        }
        let err = Readout::from_name("linear").unwrap_err().to_string();
        assert!(
            err.contains("\"local_linear\"") && err.contains("\"linear\""),
            "{err}"
        );
        assert!(!Readout::Mode.is_continuous() && Readout::LocalLinear.is_continuous());
    }

    /// West's one-pass update against the two-pass weighted means and
    /// scatters of the same samples.
    #[test]
    fn one_pass_statistics_equal_two_pass_ones() {
        let d = 2;
        // (h, u, d) with d the f32 displacement of the f32 states.
        type Sample = (f64, [f32; 2], [f32; 2]);
        let mut stats = ReadoutStats::new(1, 1, d);
        let samples: Vec<Sample> = (0..40)
            .map(|t| {
                let x = f64::from(t);
                let h = 0.1 + (x * 0.37).sin().abs();
                let u = [(x * 0.7).cos() as f32, (0.3 * x - 2.0) as f32];
                let (u0, u1) = (f64::from(u[0]), f64::from(u[1]));
                let next = [
                    (u0 + 0.5 * u0 - 0.1 * u1 + (x * 1.3).sin()) as f32,
                    (u1 + u1 * u1) as f32,
                ];
                let disp = [next[0] - u[0], next[1] - u[1]];
                stats.add(0, h, &u.map(f64::from), &disp.map(f64::from), &mut [0.0; 2]);
                (h, u, disp)
            })
            .collect();
        let w: f64 = samples.iter().map(|s| s.0).sum();
        let mean = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(|s| s.0 * f(s)).sum::<f64>() / w;
        let mu_u = [mean(&|s| f64::from(s.1[0])), mean(&|s| f64::from(s.1[1]))];
        let mu_d = [mean(&|s| f64::from(s.2[0])), mean(&|s| f64::from(s.2[1]))];
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
        assert!(close(stats.weight(0, 0), w));
        for i in 0..d {
            assert!(close(stats.mean_state[i], mu_u[i]));
            assert!(close(stats.mean_displacement[i], mu_d[i]));
            for k in 0..d {
                let s_uu: f64 = samples
                    .iter()
                    .map(|s| s.0 * (f64::from(s.1[i]) - mu_u[i]) * (f64::from(s.1[k]) - mu_u[k]))
                    .sum();
                let s_du: f64 = samples
                    .iter()
                    .map(|s| s.0 * (f64::from(s.2[i]) - mu_d[i]) * (f64::from(s.1[k]) - mu_u[k]))
                    .sum();
                assert!(close(stats.state_scatter[i * d + k], s_uu));
                assert!(close(stats.cross_scatter[i * d + k], s_du));
            }
        }
    }

    /// Pooling cells is learning all their samples in one: Chan's parallel
    /// combination of the per-cell statistics equals the one-cell ones.
    #[test]
    fn pooled_cells_equal_one_cell_learned_from_all_their_samples() {
        let (d, p, n) = (2, 3, 4);
        let mut cells = ReadoutStats::with_inputs(1, n, d, p);
        let mut one = ReadoutStats::with_inputs(1, 1, d, p);
        let mut centred = [0.0; 3];
        for t in 0..60u32 {
            let x = f64::from(t);
            let h = 0.2 + (x * 0.41).cos().abs();
            let input = [(x * 0.3).sin(), 0.1 * x - 3.0, (x * 1.7).cos()];
            let disp = [0.4 * input[0] - 0.2 * input[2], input[1] * input[1] * 0.01];
            // Units 0, 2 and 3 take the samples in turn; unit 1 stays empty.
            let unit = [0, 2, 3][t as usize % 3];
            cells.add(unit, h, &input, &disp, &mut centred);
            one.add(0, h, &input, &disp, &mut centred);
        }
        let pooled = cells.pool(0..n);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
        assert!(close(pooled.weight, one.weight[0]));
        let pairs = [
            (&pooled.mean_x, &one.mean_state),
            (&pooled.mean_d, &one.mean_displacement),
            (&pooled.s_xx, &one.state_scatter),
            (&pooled.s_dx, &one.cross_scatter),
        ];
        for (got, want) in pairs {
            assert_eq!(got.len(), want.len());
            for (&g, &w) in got.iter().zip(want.iter()) {
                assert!(close(g, w), "{g} != {w}");
            }
        }
        // A unit alone pools to itself; no unit pools to nothing.
        let alone = cells.pool(2..3);
        assert!(close(alone.weight, cells.weight(0, 2)));
        assert_eq!(cells.pool(1..2).weight, 0.0);
    }

    /// On exactly linear data `d = c + A u` the local map is `A`, and it
    /// predicts every sample exactly.
    #[test]
    fn a_local_map_recovers_linear_dynamics() {
        let a = [[0.0, 0.02], [-0.3, 0.01]];
        let c = [0.001, -0.05];
        let mut stats = ReadoutStats::new(1, 1, 2);
        for t in 0..30 {
            let x = f64::from(t);
            let u = [(x * 0.9).sin() as f32, (x * 0.4).cos() as f32];
            let dd = [0, 1]
                .map(|i| (c[i] + a[i][0] * f64::from(u[0]) + a[i][1] * f64::from(u[1])) as f32);
            let disp = [u[0] + dd[0] - u[0], u[1] + dd[1] - u[1]];
            stats.add(
                0,
                1.0,
                &u.map(f64::from),
                &disp.map(f64::from),
                &mut [0.0; 2],
            );
        }
        let maps = stats.compile(0.0);
        let jac = maps.jacobian(0, 0);
        for i in 0..2 {
            for k in 0..2 {
                assert!(
                    (f64::from(jac[i * 2 + k]) - a[i][k]).abs() < 1e-4,
                    "{jac:?}"
                );
            }
        }
        // A ridge shrinks the Jacobian towards the mean displacement.
        let shrunk = stats.compile(1.0);
        assert!(shrunk.jacobian(0, 0)[1].abs() < jac[1].abs());
        assert!(maps.known(0, 0));
        assert!(!ReadoutStats::new(1, 1, 2).compile(0.0).known(0, 0));
    }

    #[test]
    fn the_jacobian_solves_the_normal_equations_and_skips_empty_directions() {
        // A = [[2, 1, 0], [1, 3, 0], [0, 0, 0]], rows of S_du: J A = S_du on
        // the first two components, J's third column 0.
        let d = 3;
        let a = [2.0, 1.0, 0.0, 1.0, 3.0, 0.0, 0.0, 0.0, 0.0];
        let j_true = [[0.5, -1.0, 0.0], [2.0, 0.25, 0.0], [0.0, 0.0, 0.0]];
        let mut cross = [0.0; 9];
        for r in 0..d {
            for c in 0..d {
                cross[r * d + c] = (0..d).map(|k| j_true[r][k] * a[k * d + c]).sum();
            }
        }
        let mut system = a;
        let mut out = [0.0f32; 9];
        jacobian(&mut system, &cross, d, &mut out);
        for r in 0..d {
            for c in 0..d {
                assert!(
                    (f64::from(out[r * d + c]) - j_true[r][c]).abs() < 1e-6,
                    "{out:?}"
                );
            }
        }
    }
}
