//! The decision arithmetic on the local linear model: the one copy that
//! `sapsom_rs`'s planners and every artifact kind beyond the table run, so
//! that an exported policy decides bit for bit what its planner decides.
//!
//! A unit `s` of the local linear readout holds, per action `a`, the anchor
//! `mu_u` (P entries: the state's D, then the action's M where the action is
//! an input), the offset `mu_d` (D) and the Jacobian `J` (D x P, row-major),
//! all f32. Everything below is computed in f64 from those f32 values:
//!
//! ```text
//! the readout's motion   m_i(x) = mu_d,i + sum_k J_ik (x_k - mu_u,k)     (k = 0 .. P-1 in order)
//! its prediction         u'_i   = f32(u_i + (0 + m_i(x)))                 (x = u: the state alone)
//! LQR's affine form      u'     = A u + c,   A = I + J,   c = mu_d - J mu_u
//!                        c_i    = 0 + (mu_d,i - J_i0 mu_u,0 - J_i1 mu_u,1 - ...)
//!                        u'_i   = c_i + sum_k A_ik u_k                    (sum from -0, k in order)
//! the goal distance      d(u, g) = sum_i pi_i (u_i - g_i)^2               (in f64, i in order)
//! the cost-to-go         V(u)   = z^T P z,   z = (u - g, 1),   P (D+1) x (D+1) row-major
//!                               = sum_i z_i (sum_k P_ik z_k)
//! continuous LQR         v      = clip(v_bar - K z, low, high),   K M x (D+1) row-major
//!                        v_j    = v_bar_j - sum_k K_jk z_k
//! ```
//!
//! A discrete decision takes the first action of lowest cost (ties to the
//! lowest action); a cost that is not finite counts as infinite, so that a
//! decision where every prediction left the finite numbers takes action 0.

/// One unit's local linear map for one action, as the readout stores it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitMap<'a> {
    /// `J`, D x P row-major (row i: displacement component i).
    pub jacobian: &'a [f32],
    /// `mu_u`, P entries.
    pub anchor: &'a [f32],
    /// `mu_d`, D entries.
    pub offset: &'a [f32],
}

impl UnitMap<'_> {
    /// `m_i(x) = mu_d,i + sum_k J_ik (x_k - mu_u,k)` in f64 (`x` of P
    /// entries).
    #[inline]
    pub fn motion(&self, i: usize, x: &[f32]) -> f64 {
        let p = self.anchor.len();
        let row = &self.jacobian[i * p..(i + 1) * p];
        let mut v = f64::from(self.offset[i]);
        for ((&j, &xk), &mk) in row.iter().zip(x).zip(self.anchor) {
            v += f64::from(j) * (f64::from(xk) - f64::from(mk));
        }
        v
    }

    /// The readout's prediction `u'_i = f32(u_i + (0 + m_i(x)))` into `out`
    /// (D entries, as `u`).
    #[inline]
    pub fn predict(&self, u: &[f32], x: &[f32], out: &mut [f32]) {
        for (i, (o, &ui)) in out.iter_mut().zip(u).enumerate() {
            *o = (f64::from(ui) + (0.0 + self.motion(i, x))) as f32;
        }
    }

    /// `mu_d,i - sum_k J_ik mu_u,k` (k in order), the affine offset before
    /// it is added to anything.
    #[inline]
    pub fn affine_offset(&self, i: usize) -> f64 {
        let p = self.anchor.len();
        let row = &self.jacobian[i * p..(i + 1) * p];
        let mut c = f64::from(self.offset[i]);
        for (&j, &mk) in row.iter().zip(self.anchor) {
            c -= f64::from(j) * f64::from(mk);
        }
        c
    }
}

/// `c + sum_k a_k u_k`, the sum taken in order from `-0` (Rust's float
/// `sum`): one row of an affine map.
#[inline]
pub fn affine_row(c: f64, a: impl Iterator<Item = f64>, u: &[f64]) -> f64 {
    c + a.zip(u).map(|(a, &u)| a * u).sum::<f64>()
}

/// An action's affine map `u' = A u + c` at one state, as LQR steps it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Affine<'a> {
    /// A unit's map: `A = I + J`, `c = 0 + (mu_d - J mu_u)` (J square).
    Unit(UnitMap<'a>),
    /// A map given whole, in f64: `A` (D x D row-major) and `c` (D).
    Dense {
        /// `A`, row-major.
        a: &'a [f64],
        /// `c`.
        c: &'a [f64],
    },
}

impl Affine<'_> {
    /// `A u + c` into `out` (D entries each).
    #[inline]
    pub fn step(&self, u: &[f64], out: &mut [f64]) {
        let d = out.len();
        match *self {
            Self::Unit(map) => {
                for (i, o) in out.iter_mut().enumerate() {
                    let row = &map.jacobian[i * d..(i + 1) * d];
                    let a = row.iter().enumerate().map(|(k, &j)| {
                        let identity = if k == i { 1.0 } else { 0.0 };
                        identity + f64::from(j)
                    });
                    *o = affine_row(0.0 + map.affine_offset(i), a, u);
                }
            }
            Self::Dense { a, c } => {
                for (i, o) in out.iter_mut().enumerate() {
                    let row = &a[i * d..(i + 1) * d];
                    *o = affine_row(c[i], row.iter().copied(), u);
                }
            }
        }
    }
}

/// `V(u) = z^T P z` with `z_i = u(i) - g_i` (i < D) and `z_D = 1`: `P` is
/// (D + 1) x (D + 1) row-major, `target` has D entries.
#[inline]
pub fn cost_to_go(p: &[f64], target: &[f64], u: impl Fn(usize) -> f64) -> f64 {
    let d = target.len();
    let n = d + 1;
    let z = |i: usize| if i == d { 1.0 } else { u(i) - target[i] };
    (0..n)
        .map(|i| {
            let row = &p[i * n..(i + 1) * n];
            z(i) * row.iter().enumerate().map(|(k, &p)| p * z(k)).sum::<f64>()
        })
        .sum()
}

/// `d(u, g) = sum_i pi_i (u_i - g_i)^2` in f64.
#[inline]
pub fn goal_distance(u: &[f32], target: &[f32], precision: &[f32]) -> f64 {
    u.iter()
        .zip(target)
        .zip(precision)
        .map(|((&u, &g), &pi)| {
            let e = f64::from(u) - f64::from(g);
            f64::from(pi) * (e * e)
        })
        .sum()
}

/// A cost as a decision compares it: infinite unless finite.
#[inline]
fn finite_or_infinite(v: f64) -> f64 {
    if v.is_finite() { v } else { f64::INFINITY }
}

/// LQR's decision at the f64 state `state` (D entries): for each of
/// `n_actions` actions the prediction `u'_a = map(a)` stepped from `state`
/// into `next` (D entries), its cost-to-go `V(u'_a)` ([`cost_to_go`] on
/// `p`, `target`), handed to `record(a, V)` (infinite where not finite);
/// returns the first action of lowest `V` and that `V` (action 0 when every
/// `V` is infinite).
#[inline]
pub fn lqr_choose<'m>(
    n_actions: usize,
    map: impl Fn(usize) -> Affine<'m>,
    p: &[f64],
    target: &[f64],
    state: &[f64],
    next: &mut [f64],
    mut record: impl FnMut(usize, f64),
) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for a in 0..n_actions {
        map(a).step(state, next);
        let v = finite_or_infinite(cost_to_go(p, target, |i| next[i]));
        record(a, v);
        if v < best.1 {
            best = (a, v);
        }
    }
    best
}

/// The one-step lookahead on the local linear readout at `u`: for each of
/// `n_actions` actions the readout's prediction by `map(a)` (the maps of
/// `u`'s winner) into `next`, scored by [`goal_distance`]; returns the first
/// action of lowest cost and that cost (action 0 when every cost is
/// infinite).
#[inline]
pub fn lookahead_choose<'m>(
    n_actions: usize,
    map: impl Fn(usize) -> UnitMap<'m>,
    u: &[f32],
    target: &[f32],
    precision: &[f32],
    next: &mut [f32],
) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for a in 0..n_actions {
        map(a).predict(u, u, next);
        let cost = finite_or_infinite(goal_distance(next, target, precision));
        if cost < best.1 {
            best = (a, cost);
        }
    }
    best
}

/// Continuous LQR's action `v = clip(v_bar - K z, low, high)` at `u` (D
/// entries) into `out` (M entries): `gain` is `K`, M x (D + 1) row-major,
/// `z = (u - g, 1)`, each `v_j = v_bar_j - sum_k K_jk z_k` (k in order, from
/// -0) clamped to `[low_j, high_j]`.
#[inline]
pub fn continuous_lqr(
    gain: &[f64],
    target: &[f64],
    centre: &[f64],
    bounds: (&[f64], &[f64]),
    u: impl Fn(usize) -> f64,
    mut out: impl FnMut(usize, f64),
) {
    let d = target.len();
    let n = d + 1;
    let z = |k: usize| if k == d { 1.0 } else { u(k) - target[k] };
    for (j, ((&v_bar, &lo), &hi)) in centre.iter().zip(bounds.0).zip(bounds.1).enumerate() {
        let row = &gain[j * n..(j + 1) * n];
        let kz = row.iter().enumerate().map(|(k, &g)| g * z(k)).sum::<f64>();
        out(j, (v_bar - kz).clamp(lo, hi));
    }
}
