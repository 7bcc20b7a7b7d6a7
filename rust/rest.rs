//! The goal as a rest point: one linearisation of the readout on `(u, v)`
//! pooled over the units nearest the goal.
//!
//! A goal that random exploration seldom reaches (a pole upright) has few
//! units about it, each fitted on a handful of transitions: the goal's own
//! unit's `J` is then as much noise as dynamics, and LQR's gain on it changes
//! from seed to seed. Pooling the statistics (Chan's parallel combination) of the
//! units nearest the goal, in order of the goal distance of their codebook
//! vectors `d(w_s, g) = sum_i pi_i (w_s,i - g_i)^2`, until they hold a share
//! `q` of all the data, fits one map on all of them:
//!
//! ```text
//! J = [J_u J_v] = S_dx (S_xx + r W diag(sigma^2))^-1
//! ```
//!
//! with `W`, `S_xx`, `S_dx` the pooled statistics, `sigma_i^2` the variance of
//! input `i` over all the data and `r` ([`POOLED_RIDGE`]) a ridge relative to
//! it: directions along which the pooled data barely vary (`cos theta` near
//! upright) get coefficients near zero instead of noise. The goal is taken to
//! be a rest point of the nominal action `v_bar` (the mean of the action
//! values): the fit's own offset, which a curved observation (`cos theta`
//! along a circle) biases, is replaced by the one that holds the goal still,
//!
//! ```text
//! u' = A u + B v + c,   A = I + J_u,   B = J_v,   c = g - A g - B v_bar
//! ```
//!
//! so LQR on it spends no action on a drift the real system does not have.

use crate::error::{Result, value_error};
use crate::linear::Linearisation;
use crate::readout::ReadoutStats;
use crate::som::Som;

/// `r`, the pooled fit's ridge relative to each input's variance over all
/// the data (see the module).
pub const POOLED_RIDGE: f64 = 0.02;

/// The linearisation of the readout on `(u, v)` (`stats`, one action) about
/// the goal `target` taken as a rest point of `centre` (see the module),
/// pooled over the units nearest it (`precision` the goal distance's) that
/// hold a share `share` in (0, 1] of the data.
pub fn at_rest(
    stats: &ReadoutStats,
    som: &Som,
    target: &[f32],
    precision: &[f32],
    share: f64,
    centre: &[f64],
) -> Result<Linearisation> {
    if !(share > 0.0 && share <= 1.0) {
        return Err(value_error!(
            "the pooled share must be in (0, 1], got {share}"
        ));
    }
    let (d, p, n) = (som.dim(), stats.inputs(), stats.n_units());
    let m = p - d;
    let all = stats.pool(0..n);
    if all.weight <= 0.0 {
        return Err(value_error!(
            "the readout on (state, action) has no data: train the model on transitions first"
        ));
    }
    let distance = |s: usize| -> f64 {
        let w = som.codebook().row(s);
        (0..d)
            .map(|i| f64::from(precision[i]) * (f64::from(w[i]) - f64::from(target[i])).powi(2))
            .sum()
    };
    let mut order: Vec<(f64, usize)> = (0..n).map(|s| (distance(s), s)).collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let mut units = Vec::new();
    let mut held = 0.0;
    for &(_, s) in &order {
        if held >= share * all.weight {
            break;
        }
        held += stats.weight(0, s);
        units.push(s);
    }
    let near = stats.pool(units.iter().copied());
    let ridge: Vec<f64> = (0..p)
        .map(|i| POOLED_RIDGE * near.weight * all.s_xx[i * p + i] / all.weight)
        .collect();
    let j = near.jacobian(&ridge);
    let mut a = vec![0.0; d * d];
    let mut b = vec![0.0; d * m];
    for i in 0..d {
        a[i * d..(i + 1) * d].copy_from_slice(&j[i * p..i * p + d]);
        a[i * d + i] += 1.0;
        b[i * m..(i + 1) * m].copy_from_slice(&j[i * p + d..(i + 1) * p]);
    }
    let c: Vec<f64> = (0..d)
        .map(|i| {
            let moved: f64 = (0..d).map(|k| a[i * d + k] * f64::from(target[k])).sum();
            let pushed: f64 = (0..m).map(|k| b[i * m + k] * centre[k]).sum();
            f64::from(target[i]) - moved - pushed
        })
        .collect();
    Ok(Linearisation::from_input_map(a, b, c))
}
