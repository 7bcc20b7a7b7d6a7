//! Goals (paper 3.3.2): a target `u_g` with a precision vector `pi_g`, and
//! the distance `d(u, u_g) = sum_i pi_i (u_i - u_g,i)^2` every planner scores.

use crate::error::{Result, check_finite, check_rows, value_error};

/// A target state `u_g` and precision `pi_g`; `imprint` replaces the target by
/// the codebook vector of its winner, `w_{s*(u_g)}`, when a model plans;
/// `at_end` says what an episode's end means for the goal, where the model
/// learned them ([`crate::transitions::Ends`]; the value planner reads it).
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    target: Vec<f32>,
    precision: Vec<f32>,
    imprint: bool,
    at_end: AtEnd,
}

/// What an episode's end costs a goal's value planner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AtEnd {
    /// The agent stays where the episode ended and pays that unit's cost at
    /// every step left (a fallen pole stays fallen): ending far from the goal
    /// is worst.
    #[default]
    Stay,
    /// The episode is over and nothing more is paid (the goal is one that
    /// ending reaches: the mountain car's flag, the acrobot's line).
    Stop,
}

impl AtEnd {
    /// `"stay"` or `"stop"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "stay" => Ok(Self::Stay),
            "stop" => Ok(Self::Stop),
            other => Err(value_error!(
                "at_end must be \"stay\" or \"stop\", got {other:?}"
            )),
        }
    }

    /// The name [`Self::from_name`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stay => "stay",
            Self::Stop => "stop",
        }
    }
}

impl Goal {
    /// A goal from a target and a precision of the same length, finite, with
    /// nonnegative precisions.
    pub fn new(target: Vec<f32>, precision: Vec<f32>, imprint: bool) -> Result<Self> {
        if target.is_empty() || target.len() != precision.len() {
            return Err(value_error!(
                "target and precision must be non-empty and of one length, got {} and {}",
                target.len(),
                precision.len()
            ));
        }
        check_finite("target", &target)?;
        check_finite("precision", &precision)?;
        if let Some(i) = precision.iter().position(|&p| p < 0.0) {
            return Err(value_error!(
                "precision must be >= 0, but entry {i} is {}",
                precision[i]
            ));
        }
        Ok(Self {
            target,
            precision,
            imprint,
            at_end: AtEnd::Stay,
        })
    }

    /// The same goal with `at_end`.
    pub fn with_at_end(mut self, at_end: AtEnd) -> Self {
        self.at_end = at_end;
        self
    }

    /// What an episode's end costs this goal.
    pub fn at_end(&self) -> AtEnd {
        self.at_end
    }

    /// The one-shot goal of a demonstration (`states`: rows of `dim`):
    /// `u_g` = the mean, `pi_g` = the inverse (population) variance capped at
    /// `max_precision`, and precisions below `min_precision` set to 0.
    pub fn from_demonstration(
        states: &[f32],
        dim: usize,
        imprint: bool,
        max_precision: f32,
        min_precision: f32,
    ) -> Result<Self> {
        let rows = check_rows("demonstration", states, dim)?;
        check_precision_range(max_precision, min_precision)?;
        let n = rows.len() as f64;
        let mut mean = vec![0.0f64; dim];
        for row in rows.clone() {
            for (m, &v) in mean.iter_mut().zip(row) {
                *m += f64::from(v) / n;
            }
        }
        let mut variance = vec![0.0f64; dim];
        for row in rows {
            for ((s, &v), &m) in variance.iter_mut().zip(row).zip(&mean) {
                *s += (f64::from(v) - m).powi(2) / n;
            }
        }
        let precision = variance
            .iter()
            .map(|&var| precision_of(var, max_precision, min_precision))
            .collect();
        let target = mean.iter().map(|&m| m as f32).collect();
        Self::new(target, precision, imprint)
    }

    /// `u_g` as given.
    pub fn target(&self) -> &[f32] {
        &self.target
    }

    /// `pi_g`.
    pub fn precision(&self) -> &[f32] {
        &self.precision
    }

    /// Whether planning imprints the target onto the map.
    pub fn imprint(&self) -> bool {
        self.imprint
    }

    /// Dimension of the goal.
    pub fn dim(&self) -> usize {
        self.target.len()
    }

    /// The same goal with its precision measured in a map's metric:
    /// `pi_i lambda_i`, so that its distance weighs each component as the
    /// map's recognition weights `lambda` do (D entries, finite, >= 0).
    pub fn in_metric(&self, lambda: &[f32]) -> Result<Self> {
        if lambda.len() != self.dim() {
            return Err(value_error!(
                "the metric has {} weights, the goal dimension {}",
                lambda.len(),
                self.dim()
            ));
        }
        let precision = self
            .precision
            .iter()
            .zip(lambda)
            .map(|(&p, &l)| p * l)
            .collect();
        Ok(Self::new(self.target.clone(), precision, self.imprint)?.with_at_end(self.at_end))
    }

    /// `d(u, u_g)` against the raw target; `u` must have [`Self::dim`] entries.
    pub fn distance(&self, u: &[f32]) -> f64 {
        weighted_distance(u, &self.target, &self.precision)
    }
}

/// Refuses a precision range that is not `0 <= min <= max`, `max` finite and > 0.
pub(super) fn check_precision_range(max_precision: f32, min_precision: f32) -> Result<()> {
    if !(max_precision.is_finite() && max_precision > 0.0) {
        return Err(value_error!(
            "max_precision must be finite and > 0, got {max_precision}"
        ));
    }
    if !(0.0..=max_precision).contains(&min_precision) {
        return Err(value_error!(
            "min_precision must be in [0, max_precision = {max_precision}], got {min_precision}"
        ));
    }
    Ok(())
}

/// The precision of a component of variance `var`: `min(1 / var, max)`
/// (`max` where it does not vary), 0 where that is below `min`.
pub(super) fn precision_of(var: f64, max_precision: f32, min_precision: f32) -> f32 {
    let (max, min) = (f64::from(max_precision), f64::from(min_precision));
    let pi = if var > 0.0 { (1.0 / var).min(max) } else { max };
    if pi < min { 0.0 } else { pi as f32 }
}

/// `sum_i pi_i (u_i - g_i)^2`, in f64.
pub(crate) fn weighted_distance(u: &[f32], target: &[f32], precision: &[f32]) -> f64 {
    sapsom_infer::local::goal_distance(u, target, precision)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_validation() {
        assert!(Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true).is_ok());
        assert!(Goal::new(vec![0.0; 4], vec![1.0; 3], true).is_err());
        assert!(Goal::new(vec![], vec![], true).is_err());
        assert!(Goal::new(vec![f32::NAN], vec![1.0], true).is_err());
        let err = Goal::new(vec![0.0, 0.0], vec![1.0, -1.0], true).unwrap_err();
        assert!(err.to_string().contains("entry 1 is -1"));
    }

    #[test]
    fn a_goal_in_a_metric_multiplies_its_precision() {
        let goal = Goal::new(vec![0.0, 0.1], vec![0.5, 1.0], false).unwrap();
        let weighted = goal.in_metric(&[4.0, 0.0]).unwrap();
        assert_eq!(weighted.precision(), &[2.0, 0.0]);
        assert_eq!(weighted.target(), goal.target());
        assert!(!weighted.imprint());
        assert!(goal.in_metric(&[1.0]).is_err());
        assert!(goal.in_metric(&[-1.0, 1.0]).is_err());
    }

    #[test]
    fn demonstration_gives_mean_and_capped_inverse_variance() {
        // x varies widely (var 16 -> precision 1/16 < 0.1 -> 0), theta is fixed
        // (var 0 -> capped 1), theta_dot has var 4 -> 0.25.
        let states = [-4.0, 0.2, -2.0, 4.0, 0.2, 2.0];
        let goal = Goal::from_demonstration(&states, 3, true, 1.0, 0.1).unwrap();
        assert_eq!(goal.target(), &[0.0, 0.2, 0.0]);
        assert_eq!(goal.precision(), &[0.0, 1.0, 0.25]);
        assert!((goal.distance(&[9.0, 0.2, 1.0]) - 0.25).abs() < 1e-12);
        assert!(Goal::from_demonstration(&states, 4, true, 1.0, 0.1).is_err());
        assert!(Goal::from_demonstration(&states, 3, true, 1.0, 2.0).is_err());
    }
}
