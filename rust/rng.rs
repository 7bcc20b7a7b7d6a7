//! The one portable random generator of the crate: xoshiro256++ seeded by
//! SplitMix64 (`seed_from_u64`), so a seed means the same numbers on every
//! platform. Uniforms take the top 53 bits; normals use Marsaglia's polar
//! method, whose only libm call is `ln` (see the README on determinism).

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A seeded stream of uniform and normal variates.
#[derive(Clone, Debug)]
pub(crate) struct Random {
    inner: Xoshiro256PlusPlus,
    spare_normal: Option<f64>,
}

impl Random {
    /// The stream of `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Self {
            inner: Xoshiro256PlusPlus::seed_from_u64(seed),
            spare_normal: None,
        }
    }

    /// Uniform on [0, 1): `(x >> 11) * 2^-53`.
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.inner.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [low, high): `low + (high - low) * uniform()`.
    pub(crate) fn uniform_in(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.uniform()
    }

    /// Standard normal by the polar method: draw (a, b) uniform in the unit
    /// disc, r2 = a^2 + b^2, then a * f and b * f with f = sqrt(-2 ln r2 / r2).
    pub(crate) fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        loop {
            let a = 2.0 * self.uniform() - 1.0;
            let b = 2.0 * self.uniform() - 1.0;
            let r2 = a * a + b * b;
            if r2 > 0.0 && r2 < 1.0 {
                let f = (-2.0 * r2.ln() / r2).sqrt();
                self.spare_normal = Some(b * f);
                return a * f;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_stream() {
        let (mut a, mut b, mut c) = (Random::new(7), Random::new(7), Random::new(8));
        let xs: Vec<f64> = (0..8).map(|_| a.normal()).collect();
        let ys: Vec<f64> = (0..8).map(|_| b.normal()).collect();
        let zs: Vec<f64> = (0..8).map(|_| c.normal()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs, zs);
    }

    #[test]
    fn moments_are_right() {
        let mut r = Random::new(1);
        let n = 200_000;
        let zs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = zs.iter().sum::<f64>() / n as f64;
        let var = zs.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        let us: Vec<f64> = (0..n).map(|_| r.uniform_in(-0.05, 0.05)).collect();
        assert!(us.iter().all(|u| (-0.05..0.05).contains(u)));
        let umean = us.iter().sum::<f64>() / n as f64;
        assert!(umean.abs() < 1e-3, "uniform mean {umean}");
    }
}
