//! Where a clamped linear feedback loop certainly settles: the largest
//! ellipsoid about its rest point on which the clamp never binds.
//!
//! LQR on the goal's linear model `e' = A e + B w + r` (`e = u - g`,
//! `w = v - v_bar`, `r` the goal's drift) with the gain `K = [K_e k]` of
//! `z = (e, 1)` runs, while no action is clamped, the affine loop
//!
//! ```text
//! e' = F e + f,   F = A - B K_e,   f = r - B k
//! ```
//!
//! whose rest point is `e* = (I - F)^-1 f`, held by `v* = v_bar - K_e e* - k`.
//! Where `F` is stable (spectral radius below 1), the discrete Lyapunov
//! equation `F^T L F - L = -I` has a positive definite solution, and
//! `(e - e*)^T L (e - e*)` falls at every unclamped step. On the ellipsoid
//!
//! ```text
//! Omega = {e : (e - e*)^T L (e - e*) <= gamma},
//! gamma = min_j m_j^2 / (K_j L^-1 K_j^T),   m_j = min(high_j - v*_j, v*_j - low_j)
//! ```
//!
//! no action component leaves its box (`max |K_j (e - e*)|` over `Omega` is
//! `sqrt(gamma K_j L^-1 K_j^T)`), so `Omega` is invariant and every state in
//! it converges to `e*`: a start whose clamped loop enters `Omega` converges,
//! however slowly its slowest mode decays.

use nalgebra::{DMatrix, DVector};

/// Doubling steps of the Lyapunov solve before a loop is taken as not
/// stable: `F^(2^k)` has vanished long before for any radius below 1 that
/// double precision tells from 1.
const DOUBLINGS: usize = 64;

/// `F^(2^k)` counts as vanished below this norm.
const VANISHED: f64 = 1e-12;

/// The invariant ellipsoid `Omega` of the unclamped loop (see the module).
#[derive(Debug, Clone)]
pub(super) struct Settled {
    rest: DVector<f64>,
    lyapunov: DMatrix<f64>,
    level: f64,
}

impl Settled {
    /// `Omega` of the loop of `a`, `b`, the drift `r` and the gain `K`
    /// (`M x (D + 1)`, row-major, its last column `k`), the actions
    /// `v_bar` in the box `low..high`; `None` where the unclamped loop is
    /// not stable or its rest point's action is outside the box.
    pub(super) fn of(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        drift: &DVector<f64>,
        gain: &[f64],
        centre: &DVector<f64>,
        (low, high): (&DVector<f64>, &DVector<f64>),
    ) -> Option<Self> {
        let (d, m) = (a.nrows(), b.ncols());
        let k = DMatrix::from_row_slice(m, d + 1, gain);
        let k_e = k.columns(0, d).into_owned();
        let offset = k.column(d).into_owned();
        let f = a - b * &k_e;
        let lyapunov = lyapunov(&f)?;
        let rest = (DMatrix::identity(d, d) - &f)
            .lu()
            .solve(&(drift - b * &offset))?;
        let held = centre - &k_e * &rest - offset;
        let inverse = lyapunov.clone().cholesky()?.inverse();
        let mut level = f64::INFINITY;
        for j in 0..m {
            let margin = (high[j] - held[j]).min(held[j] - low[j]);
            if margin < 0.0 {
                return None;
            }
            let row = k_e.row(j);
            let reach = (row * &inverse * row.transpose())[(0, 0)];
            if reach > 0.0 {
                level = level.min(margin * margin / reach);
            }
        }
        Some(Self {
            rest,
            lyapunov,
            level,
        })
    }

    /// Whether `u` is inside `Omega` about the goal `g` (`e = u - g`);
    /// allocation-free, as it runs at every step of every start.
    pub(super) fn holds(&self, u: &DVector<f64>, g: &DVector<f64>) -> bool {
        let x = |i: usize| u[i] - g[i] - self.rest[i];
        let d = self.rest.len();
        let quad: f64 = (0..d)
            .map(|i| x(i) * (0..d).map(|j| self.lyapunov[(i, j)] * x(j)).sum::<f64>())
            .sum();
        quad <= self.level
    }
}

/// `L = sum_t (F^T)^t F^t`, the solution of `F^T L F - L = -I`, by doubling
/// (`L <- L + (F^(2^k))^T L F^(2^k)`); `None` where `F^(2^k)` does not
/// vanish (a spectral radius of 1 or more).
fn lyapunov(f: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let d = f.nrows();
    let mut l = DMatrix::<f64>::identity(d, d);
    let mut power = f.clone();
    for _ in 0..DOUBLINGS {
        if !power.iter().all(|x| x.is_finite()) {
            return None;
        }
        if power.norm() < VANISHED {
            return Some(l);
        }
        l += power.transpose() * &l * &power;
        power = &power * &power;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lyapunov_equation_holds() {
        let f = DMatrix::from_row_slice(2, 2, &[0.9, 0.2, -0.1, 0.99]);
        let l = lyapunov(&f).unwrap();
        let residual = f.transpose() * &l * &f - &l + DMatrix::identity(2, 2);
        assert!(residual.norm() < 1e-9, "residual {}", residual.norm());
    }

    #[test]
    fn an_unstable_loop_has_no_ellipsoid() {
        assert!(lyapunov(&DMatrix::from_row_slice(1, 1, &[1.01])).is_none());
        assert!(lyapunov(&DMatrix::from_row_slice(1, 1, &[1.0])).is_none());
    }

    #[test]
    fn the_ellipsoid_reaches_the_clamp_and_no_further() {
        // e' = 0.9 e + w, K = 0.5: w = -0.5 e, F = 0.4, L = 1 / (1 - 0.16).
        let a = DMatrix::from_element(1, 1, 0.9);
        let b = DMatrix::from_element(1, 1, 1.0);
        let (low, high) = (
            DVector::from_element(1, -1.0),
            DVector::from_element(1, 1.0),
        );
        let centre = DVector::from_element(1, 0.0);
        let s = Settled::of(
            &a,
            &b,
            &DVector::zeros(1),
            &[0.5, 0.0],
            &centre,
            (&low, &high),
        )
        .unwrap();
        // |w| <= 1 while |e| <= 2: the ellipsoid is |e| <= 2.
        let g = DVector::from_element(1, 0.5);
        let at = |e: f64| DVector::from_element(1, 0.5 + e);
        assert!(s.holds(&at(1.99), &g));
        assert!(!s.holds(&at(2.01), &g));
        assert!(s.holds(&at(-1.99), &g));
    }
}
