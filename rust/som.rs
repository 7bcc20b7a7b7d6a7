//! The state representation: a Kohonen map with a data-driven neighbourhood.
//!
//! For an input `u` (paper eqs. 1-4):
//! - winner `s*(u) = argmin_j ||u - w_j||` (ties to the lowest index), where
//!   the distance is the paper's Euclidean one or, when the map has
//!   recognition weights `lambda`, `||u - w_j||^2 = sum_i lambda_i (u_i - w_j,i)^2`
//!   (every distance the map computes uses it; the codebook still learns
//!   every component, so a component of weight 0 is carried, not recognised);
//! - width `sigma = max(sigma0 * min_j ||u - w_j|| / mean_j ||u - w_j||, sigma_min)`
//!   (adaptive, eq. 3, floored as in the reference code) or a fixed width
//!   (pretraining);
//! - activation `h_j = exp(-||pos(s*) - pos(j)||^2 / (2 sigma^2))` (eq. 2);
//! - recognition density `p_j = h_j / sum_k h_k` (eq. 4);
//! - learning `w_j += eta * h_j * (u - w_j)` with the winner and `h` computed
//!   before the update (eq. 2).
//!
//! The codebook is stored in f32. Distances are compared in f32 (in f64 for an
//! input whose squares would overflow f32); widths and the learning step are
//! computed in f64, so no finite input can overflow them.

use nalgebra::DMatrix;

use crate::error::{Result, check_rows, value_error};
use crate::grid::Grid;
use crate::kernels;
use crate::rng::Random;
use sapsom_infer::kernels::{self as infer, argmin};

/// Activations below this (the winner's is 1) are flushed to exactly zero:
/// Gaussian tails would otherwise reach subnormal floats in the transition
/// products, which are many times slower. A unit this far out carries less
/// than 1e-17 of the winner's weight.
pub const FLUSH_BELOW: f64 = 1e-17;

/// Standard deviation of the codebook initialisation `N(0, 0.1^2)`.
pub const INIT_STD: f64 = 0.1;

/// How the neighbourhood width is chosen for one presentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Width {
    /// Paper eq. 3: `max(sigma0 * d_min / d_mean, sigma_min)`.
    Adaptive {
        /// 25 % of the map diameter in the paper.
        sigma0: f64,
        /// The reference code's floor.
        sigma_min: f64,
    },
    /// A width given by a schedule (pretraining).
    Fixed(f64),
}

/// What the map makes of one input: its winner, width, activation and density.
///
/// Buffers are kept and reused between presentations, so a training loop
/// allocates nothing per step.
#[derive(Clone, Debug)]
pub struct Recognition {
    /// `s*(u)`.
    pub winner: usize,
    /// `||u - w_{s*}||`, the quantization error of this input.
    pub quantization_error: f64,
    /// The neighbourhood width used.
    pub sigma: f64,
    distances: Vec<f32>,
    row_factor: Vec<f64>,
    col_factor: Vec<f64>,
    activation: Vec<f32>,
    density: Vec<f32>,
    support: Vec<usize>,
}

impl Recognition {
    /// Empty buffers for a map on `grid`.
    pub fn new(grid: Grid) -> Self {
        let n = grid.len();
        Self {
            winner: 0,
            quantization_error: 0.0,
            sigma: 0.0,
            distances: vec![0.0; n],
            row_factor: vec![0.0; grid.rows()],
            col_factor: vec![0.0; grid.cols()],
            activation: vec![0.0; n],
            density: vec![0.0; n],
            support: Vec::with_capacity(n),
        }
    }

    /// `||u - w_j||` for every unit j.
    pub fn distances(&self) -> &[f32] {
        &self.distances
    }

    /// `h_j`, flushed to zero below [`FLUSH_BELOW`].
    pub fn activation(&self) -> &[f32] {
        &self.activation
    }

    /// `p_j = h_j / sum_k h_k`.
    pub fn density(&self) -> &[f32] {
        &self.density
    }

    /// The units, ascending, whose activation is nonzero and at least the
    /// support threshold times the winner's: the columns transition learning
    /// touches.
    pub fn support(&self) -> &[usize] {
        &self.support
    }
}

/// A Kohonen map: a lattice, a codebook of one vector per unit, and the
/// metric it recognises with.
#[derive(Clone, Debug, PartialEq)]
pub struct Som {
    grid: Grid,
    /// N x D, column-major: column i holds feature i of every unit, so the
    /// winner search and the learning step run over contiguous units.
    codebook: DMatrix<f32>,
    /// `lambda_i` of the weighted distance; `None` is the paper's Euclidean one.
    weights: Option<Vec<f32>>,
}

impl Som {
    /// A map on `grid` whose codebook entries are drawn i.i.d. from
    /// `N(0, 0.1^2)` by the seeded generator, unit by unit.
    pub fn new(grid: Grid, dim: usize, seed: u64) -> Self {
        let mut rng = Random::new(seed);
        let n = grid.len();
        let mut codebook = DMatrix::zeros(n, dim);
        for j in 0..n {
            for i in 0..dim {
                codebook[(j, i)] = (INIT_STD * rng.normal()) as f32;
            }
        }
        Self {
            grid,
            codebook,
            weights: None,
        }
    }

    /// The same map recognising with weights `lambda` (D entries, checked by
    /// [`Params::check`](crate::Params::check)), or Euclidean for `None`.
    pub fn with_weights(self, weights: Option<Vec<f32>>) -> Self {
        Self { weights, ..self }
    }

    /// The recognition weights `lambda`, `None` for the Euclidean distance.
    pub fn weights(&self) -> Option<&[f32]> {
        self.weights.as_deref()
    }

    /// `lambda_i`, 1 for the Euclidean distance.
    fn weight(&self, i: usize) -> f32 {
        self.weights.as_ref().map_or(1.0, |w| w[i])
    }

    /// A map with the given codebook (N x D, column-major), checked finite.
    pub fn from_codebook(grid: Grid, codebook: DMatrix<f32>) -> Result<Self> {
        if codebook.nrows() != grid.len() {
            return Err(value_error!(
                "the codebook must have one row per unit ({}), got {}",
                grid.len(),
                codebook.nrows()
            ));
        }
        if let Some(k) = codebook.as_slice().iter().position(|v| !v.is_finite()) {
            let (n, value) = (codebook.nrows(), codebook.as_slice()[k]);
            return Err(value_error!(
                "the codebook must be finite, but entry [{}, {}] is {value}",
                k % n,
                k / n
            ));
        }
        Ok(Self {
            grid,
            codebook,
            weights: None,
        })
    }

    /// The lattice.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// State dimension D.
    pub fn dim(&self) -> usize {
        self.codebook.ncols()
    }

    /// The codebook, N x D (row j is `w_j`).
    pub fn codebook(&self) -> &DMatrix<f32> {
        &self.codebook
    }

    /// Writes `w_j` into `out` (length D).
    pub fn unit_into(&self, j: usize, out: &mut [f32]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.codebook[(j, i)];
        }
    }

    /// `||u - w_j||^2` in f32 for every unit into `out` (`u` has D entries);
    /// infinite where a square overflows f32, for inputs beyond about 1e19.
    /// Components of weight 0 are skipped. The kernel is
    /// [`sapsom_infer::kernels::squared_distances`], the one every decision
    /// shares.
    fn squared_distances(&self, u: &[f32], out: &mut [f32]) {
        let n = self.grid.len();
        infer::squared_distances(self.codebook.as_slice(), n, self.weights(), u, out);
    }

    /// `||u - w_j||^2` in f64: the path for inputs whose squares overflow f32.
    fn squared_distances_f64(&self, u: &[f32]) -> Vec<f64> {
        let (n, codebook) = (self.grid.len(), self.codebook.as_slice());
        (0..n)
            .map(|j| infer::squared_distance_f64(codebook, n, self.weights(), u, j))
            .collect()
    }

    /// The winner `s*(u)`; `u` must have D finite entries. Distances are
    /// compared squared, in f32 (in f64 where f32 overflows); ties go to the
    /// lowest index. This is [`sapsom_infer::kernels::winner`], the search
    /// every decision (the no_std policy, the C ABI) makes: it keeps one
    /// block of distances on the stack and allocates nothing; `_scratch`
    /// (N entries) is not written and stays for the callers that pass one.
    pub fn winner(&self, u: &[f32], _scratch: &mut [f32]) -> usize {
        infer::winner(self.codebook.as_slice(), self.grid.len(), self.weights(), u)
    }

    /// The best and the second-best unit for `u`.
    fn two_best(&self, u: &[f32], scratch: &mut [f32]) -> (usize, usize) {
        fn two<T: Copy + PartialOrd>(d: &[T]) -> (usize, usize) {
            let best = argmin(d);
            let mut second = usize::from(best == 0);
            for (j, &v) in d.iter().enumerate() {
                if j != best && v < d[second] {
                    second = j;
                }
            }
            (best, second)
        }
        self.squared_distances(u, scratch);
        let (best, second) = two(scratch);
        if scratch[second].is_finite() {
            (best, second)
        } else {
            two(&self.squared_distances_f64(u))
        }
    }

    /// `||u - w_j||` in f64 for one unit.
    pub(crate) fn distance_to(&self, u: &[f32], j: usize) -> f64 {
        u.iter()
            .enumerate()
            .map(|(i, &ui)| {
                f64::from(self.weight(i))
                    * (f64::from(ui) - f64::from(self.codebook[(j, i)])).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }

    /// Presents `u` without learning: fills `out` with the winner, width,
    /// activation, density and support (see [`Recognition`]).
    pub fn recognise(
        &self,
        u: &[f32],
        width: Width,
        support_threshold: f64,
        out: &mut Recognition,
    ) {
        let n = out.distances.len() as f64;
        self.squared_distances(u, &mut out.distances);
        let mut winner = argmin(&out.distances);
        let mut total = 0.0f64;
        for d in out.distances.iter_mut() {
            *d = d.sqrt();
            total += f64::from(*d);
        }
        let mut d_min = f64::from(out.distances[winner]);
        if !total.is_finite() {
            // Some square overflowed f32: redo the distances in f64.
            let squared = self.squared_distances_f64(u);
            winner = argmin(&squared);
            total = squared.iter().map(|d| d.sqrt()).sum();
            for (d, s) in out.distances.iter_mut().zip(&squared) {
                *d = s.sqrt() as f32;
            }
            d_min = squared[winner].sqrt();
        }
        let d_mean = total / n;
        out.winner = winner;
        out.quantization_error = d_min;
        out.sigma = match width {
            Width::Fixed(sigma) => sigma,
            Width::Adaptive { sigma0, sigma_min } => {
                let ratio = if d_mean > 0.0 { d_min / d_mean } else { 0.0 };
                (sigma0 * ratio).max(sigma_min)
            }
        };
        self.neighbourhood(support_threshold, out);
    }

    /// `h`, `p` and the support around `out.winner` with width `out.sigma`.
    ///
    /// The Gaussian is separable on the lattice:
    /// `h_j = exp(-dr^2 / 2 sigma^2) * exp(-dc^2 / 2 sigma^2)`, so rows + cols
    /// exponentials suffice instead of N.
    fn neighbourhood(&self, support_threshold: f64, out: &mut Recognition) {
        let (wr, wc) = self.grid.position(out.winner);
        // For a width so small that sigma^2 underflows, `inv` is -inf: every
        // unit but the winner (delta 0, exactly 1) then gets exp(-inf) = 0.
        let inv = -0.5 / (out.sigma * out.sigma);
        let gauss = |delta: usize| {
            if delta == 0 {
                1.0
            } else {
                ((delta * delta) as f64 * inv).exp()
            }
        };
        for (r, f) in out.row_factor.iter_mut().enumerate() {
            *f = gauss(r.abs_diff(wr));
        }
        for (c, f) in out.col_factor.iter_mut().enumerate() {
            *f = gauss(c.abs_diff(wc));
        }
        let cols = self.grid.cols();
        let mut total = 0.0f64;
        out.support.clear();
        for (r, &fr) in out.row_factor.iter().enumerate() {
            let row = &mut out.activation[r * cols..(r + 1) * cols];
            for (c, (h, &fc)) in row.iter_mut().zip(&out.col_factor).enumerate() {
                let value = fr * fc;
                if value < FLUSH_BELOW {
                    *h = 0.0;
                    continue;
                }
                *h = value as f32;
                total += value;
                if value >= support_threshold {
                    out.support.push(r * cols + c);
                }
            }
        }
        let scale = (1.0 / total) as f32;
        for (p, &h) in out.density.iter_mut().zip(&out.activation) {
            *p = h * scale;
        }
    }

    /// The learning step `w_j += eta * h_j * (u - w_j)` with the activation of
    /// `rec` (computed from `u` before this update), written as the convex
    /// combination `(1 - k) w_j + k u` with `k = eta h_j` in [0, 1], which no
    /// finite input can overflow.
    pub fn learn(&mut self, u: &[f32], rec: &Recognition, eta: f64) {
        let n = self.grid.len();
        let eta = eta as f32;
        for (feature, &ui) in self.codebook.as_mut_slice().chunks_exact_mut(n).zip(u) {
            kernels::convex_step(feature, ui, eta, &rec.activation);
        }
    }

    /// Mean `||u - w_{s*(u)}||` over `states` (rows of D entries).
    pub fn quantization_error(&self, states: &[f32]) -> Result<f64> {
        let mut scratch = vec![0.0; self.grid.len()];
        let rows = check_rows("states", states, self.dim())?;
        let count = rows.len() as f64;
        let total: f64 = rows
            .map(|u| self.distance_to(u, self.winner(u, &mut scratch)))
            .sum();
        Ok(total / count)
    }

    /// Fraction of `states` whose best and second-best units are not
    /// 8-neighbours on the lattice.
    pub fn topographic_error(&self, states: &[f32]) -> Result<f64> {
        let mut scratch = vec![0.0; self.grid.len()];
        let rows = check_rows("states", states, self.dim())?;
        let count = rows.len() as f64;
        let errors = rows
            .filter(|u| {
                let (best, second) = self.two_best(u, &mut scratch);
                !self.grid.are_neighbours(best, second)
            })
            .count();
        Ok(errors as f64 / count)
    }

    /// U-matrix: for each unit, the mean codebook distance to its
    /// 8-neighbours, row-major (rows x cols).
    pub fn distance_map(&self) -> Vec<f32> {
        let dist = |a: usize, b: usize| -> f64 {
            (0..self.dim())
                .map(|i| {
                    f64::from(self.weight(i))
                        * f64::from(self.codebook[(a, i)] - self.codebook[(b, i)]).powi(2)
                })
                .sum::<f64>()
                .sqrt()
        };
        (0..self.grid.len())
            .map(|j| {
                let (sum, count) = self
                    .grid
                    .neighbours(j)
                    .fold((0.0, 0usize), |(s, c), k| (s + dist(j, k), c + 1));
                if count == 0 {
                    0.0
                } else {
                    (sum / count as f64) as f32
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn som_2x2() -> Som {
        // Units at (0,0), (0,1), (1,0), (1,1) with 1-d codebook 0, 1, 2, 3.
        let grid = Grid::new(2, 2);
        Som::from_codebook(
            grid,
            DMatrix::from_column_slice(4, 1, &[0.0, 1.0, 2.0, 3.0]),
        )
        .unwrap()
    }

    #[test]
    fn adaptive_width_and_density_by_hand() {
        let som = som_2x2();
        let mut rec = Recognition::new(som.grid());
        let width = Width::Adaptive {
            sigma0: 4.0,
            sigma_min: 0.5,
        };
        som.recognise(&[1.2], width, 0.0, &mut rec);
        assert_eq!(rec.winner, 1);
        // distances 1.2, 0.2, 0.8, 1.8: d_min 0.2, d_mean 1.0.
        assert!((rec.quantization_error - 0.2).abs() < 1e-6);
        assert!((rec.sigma - 0.8).abs() < 1e-6);
        // winner (0,1): lattice distances^2 to units 0..3 are 1, 0, 2, 1.
        let g = |d2: f64| (-d2 / (2.0 * 0.64f64)).exp();
        let h = [g(1.0), 1.0, g(2.0), g(1.0)];
        let total: f64 = h.iter().sum();
        for (j, &hj) in h.iter().enumerate() {
            assert!((f64::from(rec.activation()[j]) - hj).abs() < 1e-6);
            assert!((f64::from(rec.density()[j]) - hj / total).abs() < 1e-6);
        }
        assert_eq!(rec.support(), &[0, 1, 2, 3]);
    }

    #[test]
    fn floor_and_ties() {
        let som = som_2x2();
        let mut rec = Recognition::new(som.grid());
        som.recognise(
            &[0.5],
            Width::Adaptive {
                sigma0: 4.0,
                sigma_min: 1.0,
            },
            0.0,
            &mut rec,
        );
        assert_eq!(
            rec.winner, 0,
            "a tie between units 0 and 1 goes to the lowest index"
        );
        som.recognise(
            &[3.0],
            Width::Adaptive {
                sigma0: 4.0,
                sigma_min: 1.0,
            },
            0.0,
            &mut rec,
        );
        assert_eq!(rec.sigma, 1.0, "d_min = 0 gives the floor");
    }

    #[test]
    fn tiny_activations_are_flushed_and_left_out_of_the_support() {
        let grid = Grid::new(1, 64);
        let som = Som::new(grid, 2, 3);
        let mut rec = Recognition::new(grid);
        som.recognise(&[0.0, 0.0], Width::Fixed(1.0), 1e-6, &mut rec);
        let w = rec.winner;
        for (j, &h) in rec.activation().iter().enumerate() {
            let exact = (-((j.abs_diff(w) as f64).powi(2)) / 2.0).exp();
            if exact < FLUSH_BELOW {
                assert_eq!(h, 0.0);
            } else {
                assert!(h.is_normal());
            }
        }
        for &j in rec.support() {
            assert!(f64::from(rec.activation()[j]) >= 1e-6 * 0.999);
        }
        // exp(-d^2/2) >= 1e-6 <=> d <= 5.25: at most 11 units on a line.
        assert!(rec.support().len() <= 11 && rec.support().contains(&w));
        let sum: f32 = rec.density().iter().sum();
        assert!((sum - 1.0).abs() < 1e-5);
    }

    #[test]
    fn learning_moves_units_towards_the_input_by_eta_h() {
        let mut som = som_2x2();
        let mut rec = Recognition::new(som.grid());
        som.recognise(&[1.0], Width::Fixed(1.0), 0.0, &mut rec);
        let before = som.codebook().clone();
        som.learn(&[1.0], &rec, 0.5);
        for j in 0..4 {
            let h = f64::from(rec.activation()[j]);
            let expect = f64::from(before[(j, 0)]) + 0.5 * h * (1.0 - f64::from(before[(j, 0)]));
            assert!((f64::from(som.codebook()[(j, 0)]) - expect).abs() < 1e-6);
        }
    }

    #[test]
    fn initialisation_is_seeded_and_has_the_right_spread() {
        let grid = Grid::new(16, 16);
        let a = Som::new(grid, 4, 0);
        assert_eq!(a, Som::new(grid, 4, 0));
        assert_ne!(a, Som::new(grid, 4, 1));
        let values = a.codebook().as_slice();
        let var = values.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / values.len() as f64;
        assert!((var.sqrt() - INIT_STD).abs() < 0.01, "std {}", var.sqrt());
    }

    #[test]
    fn quality_measures() {
        let som = som_2x2();
        assert!((som.quantization_error(&[0.0, 1.25, 3.5]).unwrap() - 0.25).abs() < 1e-9);
        // 0.4: best 0, second 1 (neighbours); 2.9: best 3, second 2 (neighbours).
        assert_eq!(som.topographic_error(&[0.4, 2.9]).unwrap(), 0.0);
        let line = Som::from_codebook(
            Grid::new(1, 3),
            DMatrix::from_column_slice(3, 1, &[0.0, 5.0, 1.0]),
        )
        .unwrap();
        // 0.4: best 0, second 2, not neighbours on a 1 x 3 line.
        assert_eq!(line.topographic_error(&[0.4]).unwrap(), 1.0);
        assert!(som.quantization_error(&[]).is_err());
        assert!(som.quantization_error(&[f32::NAN]).is_err());
        let map = som.distance_map();
        // unit 0 neighbours 1, 2, 3 at distances 1, 2, 3.
        assert!((map[0] - 2.0).abs() < 1e-6);
    }
}
