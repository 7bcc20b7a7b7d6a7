//! Goals and greedy tau-step planning (paper 3.3.2 and 4.3).
//!
//! A goal is a target `u_g` with a precision vector `pi_g`; the distance is
//! `d(u, u_g) = sum_i pi_i (u_i - u_g,i)^2`. From the true state `u_0` the
//! planner chooses the action sequence `a_1 .. a_tau` whose predicted final
//! state (by mode, a walk `s -> next_a(s)` on the units from `s*(u_0)`)
//! minimises `d`, and executes its first action.
//!
//! The search is exhaustive over all `K^tau` sequences, computed by dynamic
//! programming over the next-unit table instead of enumeration:
//!
//! ```text
//! V_0(s) = d(w_s, target)
//! V_k(s) = min_a V_{k-1}(next_a(s)),   choice_k(s) = argmin_a (lowest a on ties)
//! ```
//!
//! `V_tau(s*(u_0))` is the optimal cost and the chosen sequence, read off
//! `choice_tau, choice_{tau-1}, ...`, is the lexicographically first optimal
//! sequence: exactly what enumeration in lexicographic order with a strict
//! `<` would return, at `tau * K * N` table look-ups instead of `K^tau`.

use crate::error::{Result, check_finite, check_rows, value_error};
use crate::som::Som;
use crate::transitions::NextUnits;

/// Largest horizon accepted (the tables take `horizon * N` bytes).
pub const MAX_HORIZON: usize = 1000;

/// A target state `u_g` and precision `pi_g`; `imprint` replaces the target by
/// the codebook vector of its winner, `w_{s*(u_g)}`, when a model plans.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    target: Vec<f32>,
    precision: Vec<f32>,
    imprint: bool,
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
        })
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
        let (max, min) = (f64::from(max_precision), f64::from(min_precision));
        let precision = variance
            .iter()
            .map(|&var| {
                let pi = if var > 0.0 { (1.0 / var).min(max) } else { max };
                if pi < min { 0.0 } else { pi as f32 }
            })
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

    /// `d(u, u_g)` against the raw target; `u` must have [`Self::dim`] entries.
    pub fn distance(&self, u: &[f32]) -> f64 {
        weighted_distance(u, &self.target, &self.precision)
    }
}

/// `sum_i pi_i (u_i - g_i)^2`, in f64.
fn weighted_distance(u: &[f32], target: &[f32], precision: &[f32]) -> f64 {
    u.iter()
        .zip(target)
        .zip(precision)
        .map(|((&u, &g), &pi)| f64::from(pi) * (f64::from(u) - f64::from(g)).powi(2))
        .sum()
}

/// Fails unless `horizon` is in `1..=MAX_HORIZON`.
pub(crate) fn check_horizon(horizon: usize) -> Result<()> {
    if (1..=MAX_HORIZON).contains(&horizon) {
        Ok(())
    } else {
        Err(value_error!(
            "horizon must be in 1..={MAX_HORIZON}, got {horizon}"
        ))
    }
}

/// The best action sequence from one unit and what it predicts.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The unit planning started from, `s*(u_0)`.
    pub start_unit: usize,
    /// `a_1 .. a_tau`.
    pub actions: Vec<usize>,
    /// The predicted unit after each action.
    pub units: Vec<usize>,
    /// `d(w_{s_tau}, target)`.
    pub cost: f64,
}

/// A goal compiled against a model's codebook and next-unit table for one
/// horizon: afterwards a decision is one winner search and a look-up.
#[derive(Clone, Debug, PartialEq)]
pub struct Planner {
    goal: Goal,
    horizon: usize,
    n_units: usize,
    target: Vec<f32>,
    /// `choices[(k - 1) * N + s]` = best first action with k steps to go.
    choices: Vec<u8>,
    /// `V_tau(s)`.
    values: Vec<f64>,
}

impl Planner {
    /// Compiles `goal` for `horizon` steps on `som` and its `table`.
    pub fn new(som: &Som, table: &NextUnits, goal: &Goal, horizon: usize) -> Result<Self> {
        check_horizon(horizon)?;
        if goal.dim() != som.dim() {
            return Err(value_error!(
                "the goal has dimension {}, the model {}",
                goal.dim(),
                som.dim()
            ));
        }
        let n = table.n_units();
        let mut target = goal.target.clone();
        if goal.imprint {
            let mut scratch = vec![0.0; n];
            som.unit_into(som.winner(&goal.target, &mut scratch), &mut target);
        }
        let mut unit = vec![0.0; som.dim()];
        let mut values: Vec<f64> = (0..n)
            .map(|s| {
                som.unit_into(s, &mut unit);
                weighted_distance(&unit, &target, &goal.precision)
            })
            .collect();
        let mut next_values = vec![0.0; n];
        let mut choices = vec![0u8; horizon * n];
        for k in 0..horizon {
            let choice = &mut choices[k * n..(k + 1) * n];
            for s in 0..n {
                let (mut best_a, mut best_v) = (0, values[table.next(0, s)]);
                for a in 1..table.n_actions() {
                    let v = values[table.next(a, s)];
                    if v < best_v {
                        (best_a, best_v) = (a, v);
                    }
                }
                choice[s] = best_a as u8;
                next_values[s] = best_v;
            }
            std::mem::swap(&mut values, &mut next_values);
        }
        Ok(Self {
            goal: goal.clone(),
            horizon,
            n_units: n,
            target,
            choices,
            values,
        })
    }

    /// Whether this planner answers for `goal` at `horizon`.
    pub fn serves(&self, goal: &Goal, horizon: usize) -> bool {
        self.horizon == horizon && self.goal == *goal
    }

    /// The target planned for (imprinted or raw).
    pub fn target(&self) -> &[f32] {
        &self.target
    }

    /// The first action of the best sequence from unit `s0`.
    #[inline]
    pub fn act_from_unit(&self, s0: usize) -> usize {
        usize::from(self.choices[(self.horizon - 1) * self.n_units + s0])
    }

    /// The whole best sequence from unit `s0`, walked on `table` (the table
    /// the planner was compiled with).
    pub fn plan_from_unit(&self, table: &NextUnits, s0: usize) -> Plan {
        let n = self.n_units;
        let (mut actions, mut units) = (Vec::new(), Vec::new());
        let mut s = s0;
        for k in (0..self.horizon).rev() {
            let a = usize::from(self.choices[k * n + s]);
            s = table.next(a, s);
            actions.push(a);
            units.push(s);
        }
        Plan {
            start_unit: s0,
            actions,
            units,
            cost: self.values[s0],
        }
    }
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
        assert!(check_horizon(0).is_err() && check_horizon(MAX_HORIZON + 1).is_err());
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
