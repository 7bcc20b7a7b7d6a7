//! Transition learning and readouts: one matrix `T_a` per action.
//!
//! `T_a[s', s] ~ p(s' | s, do(a))`, column = current unit, row = next unit,
//! initialised to `1/N`. After action `a_t` (paper eq. 5):
//!
//! ```text
//! T_{a_t} += gamma * (p_{t+1} - T_{a_t} p_t) p_t^T
//! ```
//!
//! Matrices are column-major, so the column of a current unit is contiguous
//! and both `T_a p_t` and the rank-1 update walk only the columns in the
//! support of `p_t`. The update keeps every column sum at 1 (the error
//! `p_{t+1} - T p_t` sums to zero when the columns of `T` do).
//!
//! Readouts (paper 3.3.1):
//! - mode: `next_a(s) = argmax_{s' != s} T_a[s', s]` (the current unit is
//!   excluded "to avoid deadlocks"); a column never trained, with
//!   `max_j T_a[j, s] < 1/(N-1)`, has no prediction and the rollout stays at `s`;
//! - expectation: `u_hat = sum_j (T_a p)_j w_j`.
//!
//! For planning on expected costs, [`MarkovChain`] turns each column into a
//! probability distribution: eq. 5 keeps column sums at 1 but can drive
//! entries below zero, so the chain clips them at zero and renormalises; an
//! untrained column becomes "stay at `s`", as in the mode readout.

use nalgebra::DMatrix;

use crate::error::{Result, value_error};
use crate::kernels;
use crate::som::Recognition;

/// Entries of `T` and of the error `p_{t+1} - T p_t` smaller than this in
/// magnitude are set to zero. With activations flushed below
/// [`FLUSH_BELOW`](crate::som::FLUSH_BELOW), every product in `T p` and in the
/// update then stays a normal float32: subnormal operands are many times
/// slower. The change to `T` is below 1e-15 per entry.
pub const FLUSH_T_BELOW: f32 = 1e-15;

#[inline]
fn flushed(value: f32) -> f32 {
    if value.abs() < FLUSH_T_BELOW {
        0.0
    } else {
        value
    }
}

/// The K transition matrices of a map with N units.
#[derive(Clone, Debug, PartialEq)]
pub struct Transitions {
    matrices: Vec<DMatrix<f32>>,
}

impl Transitions {
    /// `n_actions` uniform matrices of `n_units x n_units`, every entry `1/N`.
    pub(crate) fn uniform(n_actions: usize, n_units: usize) -> Self {
        let value = 1.0 / n_units as f32;
        Self {
            matrices: vec![DMatrix::from_element(n_units, n_units, value); n_actions],
        }
    }

    /// Matrices as given, checked square, of one size, and finite.
    pub fn from_matrices(matrices: Vec<DMatrix<f32>>, n_units: usize) -> Result<Self> {
        if matrices.is_empty() || n_units < 2 {
            return Err(value_error!(
                "transitions need at least one matrix of at least 2 units, got {} of {n_units}",
                matrices.len()
            ));
        }
        for (a, m) in matrices.iter().enumerate() {
            if m.shape() != (n_units, n_units) {
                return Err(value_error!(
                    "transition matrix {a} must be {n_units} x {n_units}, got {:?}",
                    m.shape()
                ));
            }
            if let Some(k) = m.as_slice().iter().position(|v| !v.is_finite()) {
                return Err(value_error!(
                    "transitions must be finite, but entry [{a}, {}, {}] is {}",
                    k % n_units,
                    k / n_units,
                    m.as_slice()[k]
                ));
            }
        }
        Ok(Self { matrices })
    }

    /// Number of actions K.
    pub fn n_actions(&self) -> usize {
        self.matrices.len()
    }

    /// Number of units N.
    pub fn n_units(&self) -> usize {
        self.matrices[0].nrows()
    }

    /// `T_a`, indexed `[(next, current)]`.
    pub fn matrix(&self, a: usize) -> &DMatrix<f32> {
        &self.matrices[a]
    }

    /// Column `s` of `T_a`: the predicted distribution after `a` from unit `s`.
    pub fn column(&self, a: usize, s: usize) -> &[f32] {
        let n = self.n_units();
        &self.matrices[a].as_slice()[s * n..(s + 1) * n]
    }

    /// `out = T_a p` over the support of `rec` (exact when the support holds
    /// every nonzero activation).
    pub fn predict_density(&self, a: usize, rec: &Recognition, out: &mut [f32]) {
        out.fill(0.0);
        let p = rec.density();
        for &s in rec.support() {
            kernels::add_scaled(out, p[s], self.column(a, s));
        }
    }

    /// Paper eq. 5 for action `a` from `prev` (p_t) to `next` (p_{t+1}).
    /// `scratch` (length N) receives the error `p_{t+1} - T_a p_t`; returns
    /// its norm, the transition error.
    pub fn learn(
        &mut self,
        a: usize,
        prev: &Recognition,
        next: &Recognition,
        gamma: f32,
        scratch: &mut [f32],
    ) -> f64 {
        self.predict_density(a, prev, scratch);
        let mut sq = 0.0f64;
        for (e, &q) in scratch.iter_mut().zip(next.density()) {
            *e = flushed(q - *e);
            sq += f64::from(*e) * f64::from(*e);
        }
        let n = self.n_units();
        let matrix = self.matrices[a].as_mut_slice();
        let p = prev.density();
        for &s in prev.support() {
            let column = &mut matrix[s * n..(s + 1) * n];
            kernels::add_scaled_flushed(column, gamma * p[s], scratch, FLUSH_T_BELOW);
        }
        sq.sqrt()
    }

    /// The mode prediction `next_a(s)`, or `None` for an untrained column.
    pub fn next_unit(&self, a: usize, s: usize) -> Option<usize> {
        let column = self.column(a, s);
        let (best, peak) = peak_excluding(column, s);
        let untrained_below = 1.0 / (column.len() - 1) as f32;
        if peak < untrained_below {
            None
        } else {
            Some(best)
        }
    }

    /// The learned chain `P_a(s' | s)` of every action and unit.
    pub fn chain(&self) -> MarkovChain {
        let (k, n) = (self.n_actions(), self.n_units());
        let mut chain = MarkovChain {
            n_units: n,
            columns: vec![0.0; k * n * n],
            ends: None,
        };
        for a in 0..k {
            for s in 0..n {
                chain.refresh(self, a, s);
            }
        }
        chain
    }

    /// The next-unit table of every action and unit.
    pub fn next_units(&self) -> NextUnits {
        let (k, n) = (self.n_actions(), self.n_units());
        let mut table = NextUnits {
            n_units: n,
            next: vec![0; k * n],
            known: vec![false; k * n],
        };
        for a in 0..k {
            for s in 0..n {
                table.refresh(self, a, s);
            }
        }
        table
    }

    /// The matrices as one array indexed `[a][next][current]`, row-major.
    pub fn to_row_major(&self) -> Vec<f32> {
        let n = self.n_units();
        let mut out = Vec::with_capacity(self.n_actions() * n * n);
        for m in &self.matrices {
            out.extend(m.transpose().as_slice());
        }
        out
    }

    /// The inverse of [`Self::to_row_major`], checked.
    pub fn from_row_major(values: &[f32], n_actions: usize, n_units: usize) -> Result<Self> {
        let nn = n_units * n_units;
        if values.len() != n_actions * nn {
            return Err(value_error!(
                "transitions must have shape ({n_actions}, {n_units}, {n_units}), got {} values",
                values.len()
            ));
        }
        let matrices = values
            .chunks_exact(nn)
            .map(|m| DMatrix::from_row_slice(n_units, n_units, m))
            .collect();
        Self::from_matrices(matrices, n_units)
    }
}

/// The first index of the largest entry of `column` other than `skip`, and
/// the largest entry overall. In lanes of 8 so that the loop compiles to
/// branch-free vector compares; the lanes are merged by (value, lowest
/// index), so ties go to the lowest index. `column` has at least 2 entries.
fn peak_excluding(column: &[f32], skip: usize) -> (usize, f32) {
    const LANES: usize = 8;
    let mut value = [f32::NEG_INFINITY; LANES];
    let mut index = [usize::MAX; LANES];
    let mut peak = [f32::NEG_INFINITY; LANES];
    let chunks = column.chunks_exact(LANES);
    let start = column.len() - chunks.remainder().len();
    for (c, chunk) in chunks.enumerate() {
        for lane in 0..LANES {
            let (j, t) = (c * LANES + lane, chunk[lane]);
            peak[lane] = peak[lane].max(t);
            let candidate = if j == skip { f32::NEG_INFINITY } else { t };
            if candidate > value[lane] {
                value[lane] = candidate;
                index[lane] = j;
            }
        }
    }
    let mut best = (f32::NEG_INFINITY, usize::MAX);
    let mut top = f32::NEG_INFINITY;
    for lane in 0..LANES {
        top = top.max(peak[lane]);
        if value[lane] > best.0 || (value[lane] == best.0 && index[lane] < best.1) {
            best = (value[lane], index[lane]);
        }
    }
    for (k, &t) in column[start..].iter().enumerate() {
        top = top.max(t);
        if start + k != skip && t > best.0 {
            best = (t, start + k);
        }
    }
    (best.1, top)
}

/// `P_a(s' | s)`: each column of `T_a` clipped at zero and renormalised to
/// sum 1; an untrained column (see [`Transitions::next_unit`]) puts all its
/// mass on `s` itself.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkovChain {
    n_units: usize,
    /// Column `s` of action `a` at `[(a * N + s) * N ..][.. N]`.
    columns: Vec<f32>,
    /// `tau_s`, the chance that entering unit `s` ends the episode, when the
    /// model learns terminations ([`Ends`]).
    ends: Option<Vec<f32>>,
}

impl MarkovChain {
    /// Number of units N.
    pub fn n_units(&self) -> usize {
        self.n_units
    }

    /// Number of actions K.
    pub fn n_actions(&self) -> usize {
        self.columns.len() / (self.n_units * self.n_units)
    }

    /// `P_a(. | s)`, N entries summing to 1.
    #[inline]
    pub fn column(&self, a: usize, s: usize) -> &[f32] {
        let n = self.n_units;
        &self.columns[(a * n + s) * n..(a * n + s + 1) * n]
    }

    /// `tau_s` of every unit, where the chain knows how episodes end (the
    /// value planner then treats ending as absorbing).
    pub fn ends(&self) -> Option<&[f32]> {
        self.ends.as_deref()
    }

    /// The chain with the ends of `ends`.
    pub(crate) fn with_ends(mut self, ends: Option<&Ends>) -> Self {
        self.ends = ends.map(|e| e.tau.clone());
        self
    }

    /// Copies `tau_s` from `ends` (after they learned).
    pub(crate) fn refresh_ends(&mut self, ends: &Ends) {
        if let Some(tau) = &mut self.ends {
            tau.copy_from_slice(&ends.tau);
        }
    }

    /// Recomputes column `(a, s)` from `transitions` (after it learned).
    pub(crate) fn refresh(&mut self, transitions: &Transitions, a: usize, s: usize) {
        let n = self.n_units;
        let out = &mut self.columns[(a * n + s) * n..(a * n + s + 1) * n];
        let column = transitions.column(a, s);
        let mass: f64 = column.iter().map(|&t| f64::from(t.max(0.0))).sum();
        if transitions.next_unit(a, s).is_none() || mass <= 0.0 {
            out.fill(0.0);
            out[s] = 1.0;
            return;
        }
        for (p, &t) in out.iter_mut().zip(column) {
            *p = (f64::from(t.max(0.0)) / mass) as f32;
        }
    }
}

/// Where episodes end: `tau_s`, how often a state recognised at unit `s`
/// was the last of a *terminated* episode (the environment ended it; a time
/// limit's truncation is not an end), learned by the delta rule of eq. 5 on
/// the recognition density `p` of every state of joint learning:
///
/// ```text
/// tau <- tau + gamma p (e - tau),   e = 1 for a terminated episode's last state, else 0
/// ```
///
/// with the transition learning rate `gamma`, so `tau` stays in [0, 1] and
/// follows the recent frequency of ending at each unit. No reward is
/// involved: that an episode ended is part of the dynamics the agent sees.
#[derive(Clone, Debug, PartialEq)]
pub struct Ends {
    tau: Vec<f32>,
}

impl Ends {
    /// No unit ends an episode yet (`tau = 0`).
    pub fn new(n_units: usize) -> Self {
        Self {
            tau: vec![0.0; n_units],
        }
    }

    /// Ends from `tau` (N values in [0, 1]).
    pub fn from_vec(tau: Vec<f32>) -> Result<Self> {
        if let Some((s, t)) = tau
            .iter()
            .enumerate()
            .find(|(_, t)| !(0.0..=1.0).contains(*t))
        {
            return Err(value_error!("ends must be in [0, 1], but unit {s} has {t}"));
        }
        Ok(Self { tau })
    }

    /// `tau_s` for every unit.
    pub fn tau(&self) -> &[f32] {
        &self.tau
    }

    /// One delta-rule step on the state recognised as `rec`: `ended` says
    /// whether it was the last state of a terminated episode.
    pub(crate) fn learn(&mut self, rec: &Recognition, ended: bool, gamma: f32) {
        let e = if ended { 1.0 } else { 0.0 };
        let density = rec.density();
        for &s in rec.support() {
            let t = &mut self.tau[s];
            *t = (*t + gamma * density[s] * (e - *t)).clamp(0.0, 1.0);
        }
    }
}

/// `next_a(s)` for every action and unit: rollouts become table walks.
/// Untrained entries hold `s` itself (the rollout stays) and are not `known`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NextUnits {
    n_units: usize,
    next: Vec<usize>,
    known: Vec<bool>,
}

impl NextUnits {
    /// Recomputes entry `(a, s)` from `transitions` (after it learned).
    pub(crate) fn refresh(&mut self, transitions: &Transitions, a: usize, s: usize) {
        let prediction = transitions.next_unit(a, s);
        let i = a * self.n_units + s;
        self.next[i] = prediction.unwrap_or(s);
        self.known[i] = prediction.is_some();
    }

    /// The unit after action `a` from unit `s` (`s` itself where unknown).
    #[inline]
    pub fn next(&self, a: usize, s: usize) -> usize {
        self.next[a * self.n_units + s]
    }

    /// Whether the column of `(a, s)` was trained.
    #[inline]
    pub fn known(&self, a: usize, s: usize) -> bool {
        self.known[a * self.n_units + s]
    }

    /// Number of units N.
    pub fn n_units(&self) -> usize {
        self.n_units
    }

    /// Number of actions K.
    pub fn n_actions(&self) -> usize {
        self.next.len() / self.n_units
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::som::{Som, Width};

    fn setup(support_threshold: f64) -> (Som, Recognition, Recognition) {
        let grid = Grid::new(4, 4);
        let som = Som::new(grid, 2, 5);
        let (mut a, mut b) = (Recognition::new(grid), Recognition::new(grid));
        som.recognise(&[0.05, -0.02], Width::Fixed(0.7), support_threshold, &mut a);
        som.recognise(&[-0.1, 0.08], Width::Fixed(0.7), support_threshold, &mut b);
        (som, a, b)
    }

    fn dense_update(t: &DMatrix<f32>, p: &[f32], q: &[f32], gamma: f32) -> DMatrix<f32> {
        let n = p.len();
        let p = nalgebra::DVector::from_column_slice(p);
        let q = nalgebra::DVector::from_column_slice(q);
        let e = &q - t * &p;
        let mut out = t.clone();
        for s in 0..n {
            for j in 0..n {
                out[(j, s)] += gamma * e[j] * p[s];
            }
        }
        out
    }

    #[test]
    fn delta_rule_matches_the_dense_formula() {
        let (_, p, q) = setup(0.0);
        let mut t = Transitions::uniform(2, 16);
        let mut scratch = vec![0.0; 16];
        for _ in 0..3 {
            let expect = dense_update(t.matrix(1), p.density(), q.density(), 0.3);
            t.learn(1, &p, &q, 0.3, &mut scratch);
            assert!((t.matrix(1) - &expect).abs().max() < 1e-6);
        }
        assert_eq!(
            t.matrix(0),
            Transitions::uniform(2, 16).matrix(0),
            "only T_a learns"
        );
        for s in 0..16 {
            let sum: f32 = t.matrix(1).column(s).sum();
            assert!((sum - 1.0).abs() < 1e-5, "column sums stay 1");
        }
    }

    #[test]
    fn sparse_support_stays_close_to_dense() {
        let (_, p_dense, q_dense) = setup(0.0);
        let (_, p_sparse, q_sparse) = setup(1e-3);
        assert!(p_sparse.support().len() < p_dense.support().len());
        let (mut dense, mut sparse) = (Transitions::uniform(1, 16), Transitions::uniform(1, 16));
        let mut scratch = vec![0.0; 16];
        for _ in 0..20 {
            dense.learn(0, &p_dense, &q_dense, 0.05, &mut scratch);
            sparse.learn(0, &p_sparse, &q_sparse, 0.05, &mut scratch);
        }
        let drift = (dense.matrix(0) - sparse.matrix(0)).abs().max();
        assert!(drift > 0.0 && drift < 1e-3, "drift {drift}");
    }

    #[test]
    fn mode_readout_excludes_the_current_unit_and_knows_untrained_columns() {
        let mut t = Transitions::uniform(1, 4);
        assert_eq!(t.next_unit(0, 2), None);
        let table = t.next_units();
        assert_eq!((table.next(0, 2), table.known(0, 2)), (2, false));
        let m = &mut t.matrices[0];
        m[(0, 2)] = 0.1;
        m[(2, 2)] = 0.7; // staying is the most likely, but excluded
        m[(1, 2)] = 0.2;
        m[(3, 2)] = 0.2; // a tie with unit 1 goes to the lowest index
        assert_eq!(t.next_unit(0, 2), Some(1));
        let table = t.next_units();
        assert_eq!((table.next(0, 2), table.known(0, 2)), (1, true));
    }

    #[test]
    fn row_major_round_trip() {
        let (_, p, q) = setup(0.0);
        let mut t = Transitions::uniform(2, 16);
        t.learn(0, &p, &q, 0.5, &mut [0.0; 16]);
        let flat = t.to_row_major();
        // [a][next][current]: entry (a=0, next=3, current=5).
        assert_eq!(flat[3 * 16 + 5], t.matrix(0)[(3, 5)]);
        assert_eq!(Transitions::from_row_major(&flat, 2, 16).unwrap(), t);
        assert!(Transitions::from_row_major(&flat[1..], 2, 16).is_err());
        assert!(Transitions::from_matrices(Vec::new(), 16).is_err());
    }
}
