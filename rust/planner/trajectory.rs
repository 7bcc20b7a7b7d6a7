//! A trajectory goal: a time-indexed sequence of targets `g_0 .. g_T`, each
//! with its precisions `pi_t`, scored at step `t` by
//!
//! ```text
//! d_t(u) = sum_i pi_t,i (u_i - g_t,i)^2
//! ```
//!
//! the paper's goal distance (3.3.2) with a target that moves. A component a
//! demonstration does not constrain has precision 0.

use super::goal::{check_precision_range, precision_of};
use crate::error::{Result, check_finite, check_rows, value_error};

/// Targets `g_t` and precisions `pi_t`, `t = 0..=T` (rows of `dim`).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    dim: usize,
    targets: Vec<f32>,
    precisions: Vec<f32>,
}

impl Trajectory {
    /// A trajectory from its targets (`T + 1 >= 2` rows of `dim`) and
    /// precisions: one row for every step, or `T + 1` rows; finite, the
    /// precisions >= 0.
    pub fn new(targets: Vec<f32>, precisions: Vec<f32>, dim: usize) -> Result<Self> {
        let steps = check_rows("targets", &targets, dim)?.len();
        if steps < 2 {
            return Err(value_error!(
                "a trajectory needs at least 2 targets (T + 1 rows), got {steps}"
            ));
        }
        check_finite("targets", &targets)?;
        let precisions = match precisions.len() {
            n if n == dim => precisions.repeat(steps),
            n if n == dim * steps => precisions,
            n => {
                return Err(value_error!(
                    "precisions must have {dim} entries (one row for every step) or {} \
                     ({steps} rows of {dim}), got {n}",
                    dim * steps
                ));
            }
        };
        check_finite("precisions", &precisions)?;
        if let Some(i) = precisions.iter().position(|&p| p < 0.0) {
            return Err(value_error!(
                "precisions must be >= 0, but row {} component {} is {}",
                i / dim,
                i % dim,
                precisions[i]
            ));
        }
        Ok(Self {
            dim,
            targets,
            precisions,
        })
    }

    /// The trajectory of a demonstration (`states`: `T + 1` rows of `dim`):
    /// the targets are its states; the precision of component `i`, the same
    /// at every step, is the inverse of its spread around the smoothed path,
    ///
    /// ```text
    /// s_t = mean_{|k - t| <= w} u_k,    var_i = mean_t (u_t,i - s_t,i)^2
    /// pi_i = min(1 / var_i, max_precision),   0 where below min_precision
    /// ```
    ///
    /// (`w` = `half_width`, the window clipped at the ends): a component that
    /// moves smoothly is tracked closely, one that jitters loosely.
    pub fn from_demonstration(
        states: &[f32],
        dim: usize,
        half_width: usize,
        max_precision: f32,
        min_precision: f32,
    ) -> Result<Self> {
        let rows: Vec<&[f32]> = check_rows("demonstration", states, dim)?.collect();
        check_precision_range(max_precision, min_precision)?;
        check_finite("demonstration", states)?;
        let n = rows.len();
        let mut variance = vec![0.0f64; dim];
        for t in 0..n {
            let window = t.saturating_sub(half_width)..(t + half_width + 1).min(n);
            let count = window.len() as f64;
            for (i, var) in variance.iter_mut().enumerate() {
                let smooth = rows[window.clone()]
                    .iter()
                    .map(|row| f64::from(row[i]))
                    .sum::<f64>()
                    / count;
                *var += (f64::from(rows[t][i]) - smooth).powi(2) / n as f64;
            }
        }
        let precision: Vec<f32> = variance
            .iter()
            .map(|&var| precision_of(var, max_precision, min_precision))
            .collect();
        Self::new(states.to_vec(), precision, dim)
    }

    /// The state dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// `T`: the steps between the first target and the last.
    pub fn steps(&self) -> usize {
        self.targets.len() / self.dim - 1
    }

    /// `g_t` (`t` past `T` reads `g_T`: the path's end is held).
    pub fn target(&self, t: usize) -> &[f32] {
        let t = t.min(self.steps());
        &self.targets[t * self.dim..(t + 1) * self.dim]
    }

    /// `pi_t` (`t` past `T` reads `pi_T`).
    pub fn precision(&self, t: usize) -> &[f32] {
        let t = t.min(self.steps());
        &self.precisions[t * self.dim..(t + 1) * self.dim]
    }

    /// Every target, `T + 1` rows of [`Self::dim`].
    pub fn targets(&self) -> &[f32] {
        &self.targets
    }

    /// Every precision, `T + 1` rows of [`Self::dim`].
    pub fn precisions(&self) -> &[f32] {
        &self.precisions
    }

    /// `d_t(u)`.
    pub fn distance(&self, t: usize, u: &[f32]) -> f64 {
        super::weighted_distance(u, self.target(t), self.precision(t))
    }

    /// The phase of `u` from step `from`: the step in `from..=from + window`
    /// (clipped at `T`) whose target is nearest, `argmin_t d_t(u)` (ties to
    /// the earliest). A phase that only looks ahead never runs backwards.
    pub fn locate(&self, u: &[f32], from: usize, window: usize) -> usize {
        let last = self.steps();
        let from = from.min(last);
        (from..=(from + window).min(last))
            .map(|t| (self.distance(t, u), t))
            .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
            .map_or(from, |(_, t)| t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precisions_broadcast_or_per_step_and_are_checked() {
        let path = Trajectory::new(vec![0.0, 0.0, 1.0, 1.0, 2.0, 2.0], vec![1.0, 0.5], 2).unwrap();
        assert_eq!(path.steps(), 2);
        assert_eq!(path.precision(1), &[1.0, 0.5]);
        assert_eq!(path.target(9), &[2.0, 2.0]);
        assert!(Trajectory::new(vec![0.0, 0.0], vec![1.0, 1.0], 2).is_err());
        assert!(Trajectory::new(vec![0.0; 4], vec![1.0; 3], 2).is_err());
        let err = Trajectory::new(vec![0.0; 4], vec![1.0, 1.0, 1.0, -1.0], 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("row 1 component 1"), "{err}");
        assert!(Trajectory::new(vec![f32::NAN, 0.0], vec![1.0], 1).is_err());
    }

    #[test]
    fn a_smooth_component_is_tracked_closely_a_jittering_one_loosely() {
        // x rises smoothly (no spread around its moving mean but at the
        // ends), y alternates +-1 (spread about 1).
        let states: Vec<f32> = (0..21)
            .flat_map(|t| [t as f32 * 0.1, if t % 2 == 0 { 1.0 } else { -1.0 }])
            .collect();
        let path = Trajectory::from_demonstration(&states, 2, 1, 100.0, 0.0).unwrap();
        let pi = path.precision(0);
        assert!(pi[0] > 50.0 && pi[1] < 1.0, "{pi:?}");
        assert_eq!(path.target(3), &states[6..8]);
        let clipped = Trajectory::from_demonstration(&states, 2, 1, 100.0, 2.0).unwrap();
        assert_eq!(clipped.precision(0)[1], 0.0);
    }

    #[test]
    fn the_phase_looks_ahead_within_its_window() {
        let states: Vec<f32> = (0..11).map(|t| t as f32).collect();
        let path = Trajectory::new(states, vec![1.0], 1).unwrap();
        assert_eq!(path.locate(&[4.2], 0, 10), 4);
        assert_eq!(path.locate(&[4.2], 0, 2), 2);
        assert_eq!(path.locate(&[1.0], 3, 5), 3);
        assert_eq!(path.locate(&[20.0], 8, 5), 10);
    }
}
