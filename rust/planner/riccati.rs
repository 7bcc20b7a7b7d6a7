//! The discrete algebraic Riccati equation, the heart of LQR:
//!
//! ```text
//! P = Q + A^T P A - A^T P B (R + B^T P B)^-1 B^T P A
//! ```
//!
//! solved for its stabilising solution by the structure-preserving doubling
//! algorithm (Chu, Fan, Lin & Wang 2004), which converges quadratically:
//!
//! ```text
//! A_0 = A,  G_0 = B R^-1 B^T,  H_0 = Q
//! W_k = I + G_k H_k
//! A_{k+1} = A_k W_k^-1 A_k
//! G_{k+1} = G_k + A_k W_k^-1 G_k A_k^T
//! H_{k+1} = H_k + A_k^T H_k W_k^-1 A_k      -> P
//! ```
//!
//! A discount `beta` is the undiscounted equation on `sqrt(beta) A` and
//! `sqrt(beta) B`.

use nalgebra::{DMatrix, DVector};

use crate::error::{Result, value_error};

/// Most doubling steps (each doubles the horizon the solution covers:
/// 2^60 steps are far past any fixed point in f64).
const MAX_DOUBLINGS: usize = 60;

/// The doubling stops once `||H_{k+1} - H_k|| <= RICCATI_TOLERANCE ||H_{k+1}||`
/// (Frobenius norms).
pub const RICCATI_TOLERANCE: f64 = 1e-12;

/// The stabilising `P` of the equation above (its gain leaves no mode of
/// the closed loop growing) (`a`: n x n, `b`: n x m, `q`:
/// n x n symmetric positive semi-definite, `r`: m x m symmetric positive
/// definite). Fails where the doubling meets a singular matrix or does not
/// settle (no stabilising solution: a mode that the cost sees grows and no
/// action reaches it).
pub fn solve_discrete_are(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let r_inv = r
        .clone()
        .cholesky()
        .ok_or_else(|| value_error!("the action cost R must be positive definite"))?
        .inverse();
    let mut a_k = a.clone();
    let mut g = b * r_inv * b.transpose();
    let mut h = q.clone();
    let identity = DMatrix::<f64>::identity(n, n);
    for _ in 0..MAX_DOUBLINGS {
        let w = (&identity + &g * &h)
            .lu()
            .try_inverse()
            .ok_or_else(unsolvable)?;
        let wa = &w * &a_k;
        let next_h = &h + a_k.transpose() * &h * &wa;
        let next_g = &g + &a_k * &w * &g * a_k.transpose();
        a_k = &a_k * wa;
        let change = (&next_h - &h).norm();
        h = (&next_h + next_h.transpose()) * 0.5;
        g = (&next_g + next_g.transpose()) * 0.5;
        if !h.iter().all(|v| v.is_finite()) {
            return Err(unsolvable());
        }
        if change <= RICCATI_TOLERANCE * h.norm() {
            return stabilising(a, b, r, h);
        }
    }
    Err(unsolvable())
}

/// Closed loops whose spectral radius exceeds this are not stabilised (a
/// mode of modulus 1 that the cost does not see stays at 1).
const MARGINAL: f64 = 1.0 + 1e-6;

/// `p` if its gain stabilises `a - b k` (up to the marginal modes the cost
/// does not see): the doubling also settles where a growing mode is out of
/// every action's reach, on a huge `p` that is no solution.
fn stabilising(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let closed = a - b * gain(a, b, r, &p)?;
    let radius = closed
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    if radius <= MARGINAL {
        Ok(p)
    } else {
        Err(unsolvable())
    }
}

fn unsolvable() -> crate::Error {
    value_error!(
        "the Riccati equation has no stabilising solution on this linearisation (a mode the \
         goal's precision weighs grows and no action reaches it); try a discount below 1"
    )
}

/// `(R + B^T P B)^-1 B^T P A`: the gain of `v = -K z` that minimises
/// `v^T R v + (A z + B v)^T P (A z + B v)`.
pub fn gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let bp = b.transpose() * p;
    (r + &bp * b)
        .cholesky()
        .map(|c| c.solve(&(bp * a)))
        .ok_or_else(|| value_error!("R + B^T P B is not positive definite"))
}

/// The discounted LQR of a goal on the affine state `z = (e, 1)`: for
/// `e' = A e + r + B w` (`r` the goal's drift), the state cost
/// `e^T diag(pi) e` and the action cost `rho |w|^2`, the Riccati equation on
/// `sqrt(beta) [[A, r], [0, 1]]`, `sqrt(beta) [[B], [0]]`,
/// `Q_z = diag(pi, 0)` and `R = rho I`: its `P` and the gain `K` of
/// `w = -K z`.
pub fn affine_lqr(
    a: &DMatrix<f64>,
    drift: &DVector<f64>,
    b: &DMatrix<f64>,
    precision: &[f32],
    discount: f64,
    action_cost: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let (a_z, b_z) = affine_system(a, drift, b, discount);
    let q = state_cost(precision);
    let m = b.ncols();
    let r = DMatrix::<f64>::identity(m, m) * action_cost;
    let p = solve_discrete_are(&a_z, &b_z, &q, &r)?;
    let k = gain(&a_z, &b_z, &r, &p)?;
    Ok((p, k))
}

/// The affine system `z' = sqrt(beta) [[A, r], [0, 1]] z + sqrt(beta) [[B], [0]] w`
/// of `e' = A e + r + B w` on `z = (e, 1)`, discounted by `beta`.
pub fn affine_system(
    a: &DMatrix<f64>,
    drift: &DVector<f64>,
    b: &DMatrix<f64>,
    discount: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let (d, m) = (a.nrows(), b.ncols());
    let n = d + 1;
    let root = discount.sqrt();
    let mut a_z = DMatrix::<f64>::zeros(n, n);
    a_z.view_mut((0, 0), (d, d)).copy_from(a);
    a_z.view_mut((0, d), (d, 1)).copy_from(drift);
    a_z[(d, d)] = 1.0;
    let mut b_z = DMatrix::<f64>::zeros(n, m);
    b_z.view_mut((0, 0), (d, m)).copy_from(b);
    (a_z * root, b_z * root)
}

/// `Q_z = diag(pi, 0)` on `z = (e, 1)`.
pub fn state_cost(precision: &[f32]) -> DMatrix<f64> {
    let n = precision.len() + 1;
    let mut q = DMatrix::<f64>::zeros(n, n);
    for (i, &pi) in precision.iter().enumerate() {
        q[(i, i)] = f64::from(pi);
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> f64 {
        let p = solve_discrete_are(a, b, q, r).unwrap();
        let k = gain(a, b, r, &p).unwrap();
        let right = q + a.transpose() * &p * a - a.transpose() * &p * b * k;
        (right - &p).norm() / p.norm()
    }

    #[test]
    fn a_scalar_equation_has_its_closed_form() {
        // p = q + a^2 p - a^2 p^2 b^2 / (r + b^2 p), with a = b = q = r = 1:
        // p^2 - p - 1 = 0, p = (1 + sqrt 5) / 2.
        let one = DMatrix::from_element(1, 1, 1.0);
        let p = solve_discrete_are(&one, &one, &one, &one).unwrap();
        assert!((p[(0, 0)] - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn an_unstable_system_is_stabilised() {
        // A double integrator with a damped mode and an unstable one.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.0, 0.3, 1.05]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 0.2]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.0, 2.0]));
        let r = DMatrix::from_element(1, 1, 0.1);
        assert!(residual(&a, &b, &q, &r) < 1e-10);
        let p = solve_discrete_are(&a, &b, &q, &r).unwrap();
        let closed = &a - &b * gain(&a, &b, &r, &p).unwrap();
        let radius = closed
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(radius < 1.0, "closed loop spectral radius {radius}");
    }

    #[test]
    fn an_unreachable_growing_mode_is_refused() {
        let a = DMatrix::from_row_slice(2, 2, &[1.2, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        let got = solve_discrete_are(&a, &b, &q, &r);
        let err = got.unwrap_err().to_string();
        assert!(err.contains("no stabilising solution"), "{err}");
        assert!(solve_discrete_are(&a, &b, &q, &(-r)).is_err());
    }
}
