//! Per-episode schedules of the neighbourhood width and learning rate.
//!
//! Pretraining (paper, "to assure correct unfolding") decays sigma and eta
//! exponentially per episode: after episode k of n,
//! `value_k = start * (end / start)^(k / n)`.

use crate::error::{Result, value_error};

/// Longest schedule accepted (its values take 800 MB).
pub const MAX_EPISODES: usize = 100_000_000;

/// A value per episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// The same value every episode.
    Constant(f64),
    /// `start * (end / start)^(k / episodes)` at episode k.
    Exponential {
        /// Value at episode 0.
        start: f64,
        /// Value the decay approaches at episode `episodes`.
        end: f64,
        /// Length of the decay.
        episodes: usize,
    },
}

impl Schedule {
    /// An exponential decay; `start` and `end` must be finite and > 0 and
    /// `episodes` in `1..=MAX_EPISODES`.
    pub fn exponential(start: f64, end: f64, episodes: usize) -> Result<Self> {
        if !(start.is_finite() && start > 0.0 && end.is_finite() && end > 0.0) {
            return Err(value_error!(
                "an exponential schedule needs finite start and end > 0, got {start} and {end}"
            ));
        }
        if episodes == 0 || episodes > MAX_EPISODES {
            return Err(value_error!(
                "an exponential schedule needs episodes in 1..={MAX_EPISODES}, got {episodes}"
            ));
        }
        Ok(Self::Exponential {
            start,
            end,
            episodes,
        })
    }

    /// The value at episode `k`.
    pub fn at(&self, k: usize) -> f64 {
        match *self {
            Self::Constant(v) => v,
            Self::Exponential {
                start,
                end,
                episodes,
            } => start * (end / start).powf(k as f64 / episodes as f64),
        }
    }

    /// The values of episodes `0..n`.
    pub fn values(&self, n: usize) -> Vec<f64> {
        (0..n).map(|k| self.at(k)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn papers_pretraining_schedule() {
        let sigma = Schedule::exponential(8.0, 0.1, 1000).unwrap();
        assert_eq!(sigma.at(0), 8.0);
        assert!((sigma.at(500) - (8.0f64 * 0.1).sqrt()).abs() < 1e-12);
        assert!((sigma.at(1000) - 0.1).abs() < 1e-12);
        let values = sigma.values(1000);
        assert!(values.windows(2).all(|w| w[1] < w[0]));
        assert_eq!(Schedule::Constant(0.3).at(77), 0.3);
        assert!(Schedule::exponential(0.0, 1.0, 10).is_err());
        assert!(Schedule::exponential(1.0, 1.0, 0).is_err());
    }
}
