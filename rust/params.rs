//! Hyperparameters: a builder ([`Params`]) checked once into [`CheckedParams`].
//!
//! Defaults are the paper's: a 16 x 16 map, `sigma0 = 0.25 * max(rows, cols)`,
//! `eta = gamma = 0.05`, and the reference code's floor `sigma_min = 1`.

use crate::error::{Result, value_error};

/// Largest memory the transition matrices may take (`n_actions * N^2` f32),
/// checked before anything is allocated.
pub const MAX_TRANSITION_BYTES: usize = 4 << 30;

/// Largest readout statistics accepted: `8 K N (1 + 2 D + 2 D^2)` bytes
/// (their `D x D` scatters grow with the square of the dimension).
pub const MAX_READOUT_BYTES: usize = 1 << 30;
/// Largest state dimension accepted.
pub const MAX_DIM: usize = 4096;
/// Largest number of discrete actions accepted.
pub const MAX_ACTIONS: usize = 256;

/// Hyperparameters of a [`SapSom`](crate::SapSom), as a user writes them.
///
/// ```
/// let params = sapsom_rs::Params { rows: 8, cols: 8, ..Default::default() }.check()?;
/// assert_eq!(params.sigma0(), 2.0);
/// # Ok::<(), sapsom_rs::Error>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Map rows.
    pub rows: usize,
    /// Map columns.
    pub cols: usize,
    /// State dimension D.
    pub dim: usize,
    /// Number of discrete actions K.
    pub n_actions: usize,
    /// Seed of the codebook initialisation.
    pub seed: u64,
    /// `sigma0` of the adaptive width (paper eq. 3); `None` is `0.25 * max(rows, cols)`.
    pub sigma0: Option<f64>,
    /// Floor of the adaptive width, `sigma = max(sigma, sigma_min)`.
    pub sigma_min: f64,
    /// SOM learning rate `eta`.
    pub som_learning_rate: f64,
    /// Transition learning rate `gamma` (paper eq. 5; not a discount factor).
    pub transition_learning_rate: f64,
    /// Activations below `support_threshold` times the winner's are left out
    /// of transition learning and of `T_a p`; 0 is the exact dense update.
    /// The default 1e-6 keeps `max |T_sparse - T_dense| / max |T_dense|` below
    /// 1e-6 over the paper's whole schedule (4.1e-7 measured;
    /// `tests/test_sparse_support.py`); the map always learns densely.
    pub support_threshold: f64,
    /// Recognition weights `lambda` (D entries, finite, >= 0, not all 0): the
    /// map recognises with `sum_i lambda_i (u_i - w_j,i)^2` instead of the
    /// paper's Euclidean distance (every component still learns). `None`, or
    /// all ones, is the paper's distance.
    pub recognition_weights: Option<Vec<f64>>,
    /// Ridge `rho` of the local linear readout, `J = S_du (S_uu + rho
    /// diag(S_uu))^-1`, relative to each component's spread (finite, >= 0;
    /// see [`crate::readout`]).
    pub readout_ridge: f64,
    /// Whether joint training learns the continuous readouts (see
    /// [`crate::readout`]); they take `8 K N (1 + 2 D + 2 D^2)` bytes, at
    /// most [`MAX_READOUT_BYTES`]. Off, the model is the paper's alone.
    pub learn_readouts: bool,
    /// Whether joint training learns how often entering each unit ends an
    /// episode (termination, [`crate::transitions::Ends`]), which the value
    /// planner then treats as absorbing. Off (the default), the model is the
    /// paper's.
    pub learn_termination: bool,
    /// The continuous action `v_a` each discrete action stands for, `K x M`
    /// row-major (finite; for example a Box action space's discretization).
    /// Given, joint training also learns the readout that takes the action as
    /// an input ([`crate::readout`]), from which planners read `B` and decide
    /// continuous actions inside the box the values span. `None` (the
    /// default): the actions are only labels, as in the paper.
    pub action_values: Option<Vec<f64>>,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            rows: 16,
            cols: 16,
            dim: 4,
            n_actions: 2,
            seed: 0,
            sigma0: None,
            sigma_min: 1.0,
            som_learning_rate: 0.05,
            transition_learning_rate: 0.05,
            support_threshold: 1e-6,
            recognition_weights: None,
            readout_ridge: crate::readout::DEFAULT_READOUT_RIDGE,
            learn_readouts: true,
            learn_termination: false,
            action_values: None,
        }
    }
}

/// Hyperparameters that passed [`Params::check`]; the only way to build a model.
///
/// `sigma0` is resolved (never `None`), so two checked parameter sets are
/// equal exactly when they describe the same model.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedParams {
    params: Params,
}

impl Params {
    /// Validates every field, refusing maps too large to allocate before
    /// anything is allocated.
    pub fn check(&self) -> Result<CheckedParams> {
        let p = self;
        if p.rows == 0 || p.cols == 0 {
            return Err(value_error!(
                "the map must have at least one row and one column, got rows={} cols={}",
                p.rows,
                p.cols
            ));
        }
        let too_large = || {
            value_error!(
                "a {}x{} map with {} actions needs n_actions * (rows*cols)^2 * 4 bytes of \
                 transition matrices, more than the limit of {} GiB",
                p.rows,
                p.cols,
                p.n_actions,
                MAX_TRANSITION_BYTES >> 30
            )
        };
        let units = p.rows.checked_mul(p.cols).ok_or_else(too_large)?;
        if units < 2 {
            return Err(value_error!(
                "the map needs at least 2 units (rows * cols), got rows={} cols={}",
                p.rows,
                p.cols
            ));
        }
        let bytes = units
            .checked_mul(units)
            .and_then(|n| n.checked_mul(p.n_actions.max(1)))
            .and_then(|n| n.checked_mul(size_of::<f32>()));
        if bytes.is_none_or(|b| b > MAX_TRANSITION_BYTES) {
            return Err(too_large());
        }
        if p.dim == 0 || p.dim > MAX_DIM {
            return Err(value_error!("dim must be in 1..={MAX_DIM}, got {}", p.dim));
        }
        if p.n_actions == 0 || p.n_actions > MAX_ACTIONS {
            return Err(value_error!(
                "n_actions must be in 1..={MAX_ACTIONS}, got {}",
                p.n_actions
            ));
        }
        let sigma0 = p.sigma0.unwrap_or(0.25 * p.rows.max(p.cols) as f64);
        positive("sigma0", sigma0)?;
        positive("sigma_min", p.sigma_min)?;
        unit_interval("som_learning_rate", p.som_learning_rate)?;
        unit_interval("transition_learning_rate", p.transition_learning_rate)?;
        if !(0.0..1.0).contains(&p.support_threshold) {
            return Err(value_error!(
                "support_threshold must be in [0, 1), got {}",
                p.support_threshold
            ));
        }
        if !(p.readout_ridge.is_finite() && p.readout_ridge >= 0.0) {
            return Err(value_error!(
                "readout_ridge must be finite and >= 0, got {}",
                p.readout_ridge
            ));
        }
        let inputs = match &p.action_values {
            None => 0,
            Some(values) => check_action_values(values, p.n_actions, p.learn_readouts)?,
        };
        // The readouts of the state alone, plus the pooled one on (u, v).
        let (d, x) = (p.dim as u128, (p.dim + inputs) as u128);
        let readout_bytes = ((1 + 2 * d + 2 * d * d) * p.n_actions as u128
            + (1 + d + x + x * x + d * x) * u128::from(inputs > 0))
            * 8
            * units as u128;
        if p.learn_readouts && readout_bytes > MAX_READOUT_BYTES as u128 {
            return Err(value_error!(
                "the continuous readouts of a {}x{} map with dim {} and {} actions need \
                 {readout_bytes} bytes, more than the limit of {} GiB; set learn_readouts \
                 to false",
                p.rows,
                p.cols,
                p.dim,
                p.n_actions,
                MAX_READOUT_BYTES >> 30
            ));
        }
        let recognition_weights = match &p.recognition_weights {
            None => None,
            Some(w) => {
                check_weights(w, p.dim)?;
                w.iter().any(|&l| l != 1.0).then(|| w.clone())
            }
        };
        Ok(CheckedParams {
            params: Params {
                sigma0: Some(sigma0),
                recognition_weights,
                ..p.clone()
            },
        })
    }
}

/// `M`, the components of each action value, or an error unless `values`
/// are `n_actions` rows of the same `M` finite entries (`M` in
/// `1..=MAX_DIM`) and the readouts are learned.
fn check_action_values(values: &[f64], n_actions: usize, learn_readouts: bool) -> Result<usize> {
    if values.is_empty() || !values.len().is_multiple_of(n_actions) {
        return Err(value_error!(
            "action_values must have n_actions = {n_actions} rows of equal length, got {} \
             entries",
            values.len()
        ));
    }
    let inputs = values.len() / n_actions;
    if inputs > MAX_DIM {
        return Err(value_error!(
            "action_values must have at most {MAX_DIM} components, got {inputs}"
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(value_error!(
            "action_values must be finite, but entry {i} is {}",
            values[i]
        ));
    }
    if !learn_readouts {
        return Err(value_error!(
            "action_values need the continuous readouts (learn_readouts is false)"
        ));
    }
    Ok(inputs)
}

/// Fails unless `weights` are `dim` finite values >= 0, not all 0, and
/// representable as float32 (the precision the map computes in).
fn check_weights(weights: &[f64], dim: usize) -> Result<()> {
    if weights.len() != dim {
        return Err(value_error!(
            "recognition_weights must have dim = {dim} entries, got {}",
            weights.len()
        ));
    }
    if let Some(i) = weights
        .iter()
        .position(|&l| !(l.is_finite() && (0.0..=f64::from(f32::MAX)).contains(&l)))
    {
        return Err(value_error!(
            "recognition_weights must be finite and >= 0, but entry {i} is {}",
            weights[i]
        ));
    }
    if weights.iter().all(|&l| l as f32 == 0.0) {
        return Err(value_error!(
            "recognition_weights must not all be 0 (nothing would be recognised)"
        ));
    }
    Ok(())
}

/// Fails unless `value` is finite and > 0.
pub(crate) fn positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(value_error!("{name} must be finite and > 0, got {value}"))
    }
}

/// Fails unless `value` is in [0, 1].
pub(crate) fn unit_interval(name: &str, value: f64) -> Result<()> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(value_error!("{name} must be in [0, 1], got {value}"))
    }
}

impl CheckedParams {
    /// Map rows.
    pub fn rows(&self) -> usize {
        self.params.rows
    }
    /// Map columns.
    pub fn cols(&self) -> usize {
        self.params.cols
    }
    /// Number of units N = rows * cols.
    pub fn n_units(&self) -> usize {
        self.params.rows * self.params.cols
    }
    /// State dimension D.
    pub fn dim(&self) -> usize {
        self.params.dim
    }
    /// Number of actions K.
    pub fn n_actions(&self) -> usize {
        self.params.n_actions
    }
    /// Seed of the codebook initialisation.
    pub fn seed(&self) -> u64 {
        self.params.seed
    }
    /// `sigma0`, resolved from the default where it was not given.
    pub fn sigma0(&self) -> f64 {
        self.params.sigma0.expect("resolved by check")
    }
    /// Floor of the adaptive width.
    pub fn sigma_min(&self) -> f64 {
        self.params.sigma_min
    }
    /// SOM learning rate `eta`.
    pub fn som_learning_rate(&self) -> f64 {
        self.params.som_learning_rate
    }
    /// Transition learning rate `gamma`.
    pub fn transition_learning_rate(&self) -> f64 {
        self.params.transition_learning_rate
    }
    /// Relative activation below which a unit is left out of transition learning.
    pub fn support_threshold(&self) -> f64 {
        self.params.support_threshold
    }
    /// Recognition weights `lambda`, `None` for the paper's Euclidean distance.
    pub fn recognition_weights(&self) -> Option<&[f64]> {
        self.params.recognition_weights.as_deref()
    }
    /// Ridge `rho` of the local linear readout.
    pub fn readout_ridge(&self) -> f64 {
        self.params.readout_ridge
    }
    /// Whether joint training learns the continuous readouts.
    pub fn learn_readouts(&self) -> bool {
        self.params.learn_readouts
    }
    /// Whether joint training learns where episodes terminate.
    pub fn learn_termination(&self) -> bool {
        self.params.learn_termination
    }
    /// The action values, `K x M` row-major (`None`: actions are labels).
    pub fn action_values(&self) -> Option<&[f64]> {
        self.params.action_values.as_deref()
    }
    /// `M`, the components of each action value (0 without them).
    pub fn action_inputs(&self) -> usize {
        self.action_values()
            .map_or(0, |v| v.len() / self.params.n_actions)
    }
    /// `v_a`, the continuous action that discrete action `a` stands for
    /// (empty without action values).
    pub fn action_value(&self, a: usize) -> &[f64] {
        let m = self.action_inputs();
        self.action_values().map_or(&[], |v| &v[a * m..(a + 1) * m])
    }
    /// The recognition weights in the map's precision.
    pub(crate) fn som_weights(&self) -> Option<Vec<f32>> {
        self.recognition_weights()
            .map(|w| w.iter().map(|&l| l as f32).collect())
    }
    /// The parameters as given (with `sigma0` resolved).
    pub fn to_params(&self) -> Params {
        self.params.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rejects(p: Params, needle: &str) {
        let err = p.check().unwrap_err().to_string();
        assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    }

    #[test]
    fn defaults_are_the_papers() {
        let p = Params::default().check().unwrap();
        assert_eq!((p.rows(), p.cols(), p.dim(), p.n_actions()), (16, 16, 4, 2));
        assert_eq!(p.sigma0(), 4.0);
        assert_eq!(p.sigma_min(), 1.0);
        assert_eq!(p.som_learning_rate(), 0.05);
        assert_eq!(p.transition_learning_rate(), 0.05);
    }

    #[test]
    fn sigma0_follows_the_larger_side() {
        let p = Params {
            rows: 4,
            cols: 10,
            ..Default::default()
        }
        .check()
        .unwrap();
        assert_eq!(p.sigma0(), 2.5);
    }

    #[test]
    fn one_test_per_rule() {
        rejects(
            Params {
                rows: 0,
                ..Default::default()
            },
            "rows=0",
        );
        rejects(
            Params {
                cols: 0,
                ..Default::default()
            },
            "cols=0",
        );
        rejects(
            Params {
                rows: 1,
                cols: 1,
                ..Default::default()
            },
            "at least 2 units",
        );
        rejects(
            Params {
                rows: 1 << 16,
                cols: 1 << 16,
                ..Default::default()
            },
            "GiB",
        );
        rejects(
            Params {
                rows: usize::MAX,
                cols: 3,
                ..Default::default()
            },
            "GiB",
        );
        rejects(
            Params {
                dim: 0,
                ..Default::default()
            },
            "dim",
        );
        rejects(
            Params {
                n_actions: 0,
                ..Default::default()
            },
            "n_actions",
        );
        rejects(
            Params {
                n_actions: 1000,
                ..Default::default()
            },
            "n_actions",
        );
        rejects(
            Params {
                sigma0: Some(0.0),
                ..Default::default()
            },
            "sigma0",
        );
        rejects(
            Params {
                sigma0: Some(f64::NAN),
                ..Default::default()
            },
            "sigma0",
        );
        rejects(
            Params {
                sigma_min: -1.0,
                ..Default::default()
            },
            "sigma_min",
        );
        rejects(
            Params {
                som_learning_rate: 1.5,
                ..Default::default()
            },
            "som_learning_rate",
        );
        rejects(
            Params {
                transition_learning_rate: -0.1,
                ..Default::default()
            },
            "transition_learning_rate",
        );
        rejects(
            Params {
                support_threshold: 1.0,
                ..Default::default()
            },
            "support_threshold",
        );
        rejects(
            Params {
                support_threshold: f64::NAN,
                ..Default::default()
            },
            "support_threshold",
        );
        let weights = |w: Vec<f64>| Params {
            recognition_weights: Some(w),
            ..Default::default()
        };
        rejects(weights(vec![1.0; 3]), "dim = 4 entries, got 3");
        rejects(weights(vec![1.0, -1.0, 1.0, 1.0]), "entry 1 is -1");
        rejects(weights(vec![1.0, f64::NAN, 1.0, 1.0]), "entry 1 is NaN");
        rejects(weights(vec![1.0, 1.0, 1e300, 1.0]), "entry 2");
        rejects(weights(vec![0.0; 4]), "not all be 0");
        rejects(
            Params {
                rows: 1,
                cols: 2,
                dim: 4096,
                n_actions: 256,
                ..Default::default()
            },
            "set learn_readouts to false",
        );
        assert!(
            Params {
                rows: 1,
                cols: 2,
                dim: 4096,
                n_actions: 256,
                learn_readouts: false,
                ..Default::default()
            }
            .check()
            .is_ok()
        );
        for ridge in [-1e-3, f64::NAN, f64::INFINITY] {
            rejects(
                Params {
                    readout_ridge: ridge,
                    ..Default::default()
                },
                "readout_ridge",
            );
        }
    }

    #[test]
    fn unit_weights_are_the_papers_distance() {
        let p = Params {
            recognition_weights: Some(vec![1.0; 4]),
            ..Default::default()
        };
        assert_eq!(p.check().unwrap(), Params::default().check().unwrap());
        let p = Params {
            recognition_weights: Some(vec![0.0, 0.1, 1.0, 1.0]),
            ..Default::default()
        };
        assert_eq!(
            p.check().unwrap().recognition_weights(),
            Some(&[0.0, 0.1, 1.0, 1.0][..])
        );
    }
}
