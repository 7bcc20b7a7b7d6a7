//! The fused winner search against a naive scalar reference written here:
//! every map size around the lane widths (4 and 8) and the unrolled feature
//! counts, Euclidean and weighted (zero weights included), exact ties and
//! states whose squares overflow f32.

mod common;

use common::Coin;
use sapsom_infer::kernels;

/// `argmin_j sum_i lambda_i (u_i - w_j,i)^2`, the first minimum: f32 from 0
/// in feature order, weight-0 features skipped; in f64 when the smallest f32
/// distance is not finite.
fn naive(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> usize {
    let dim = u.len();
    let d32 = |j: usize| {
        let mut d = 0.0f32;
        for i in 0..dim {
            let e = u[i] - codebook[i * n + j];
            match weights {
                None => d += e * e,
                Some(w) if w[i] != 0.0 => d += w[i] * (e * e),
                Some(_) => {}
            }
        }
        d
    };
    let mut best = (d32(0), 0);
    for j in 1..n {
        let d = d32(j);
        if d < best.0 {
            best = (d, j);
        }
    }
    if best.0.is_finite() {
        return best.1;
    }
    let d64 = |j: usize| {
        let mut d = 0.0f64;
        for i in 0..dim {
            let lambda = weights.map_or(1.0, |w| f64::from(w[i]));
            let e = f64::from(u[i]) - f64::from(codebook[i * n + j]);
            d += lambda * (e * e);
        }
        d
    };
    let mut best = (d64(0), 0);
    for j in 1..n {
        let d = d64(j);
        if d < best.0 {
            best = (d, j);
        }
    }
    best.1
}

const SIZES: [usize; 16] = [1, 2, 3, 5, 7, 8, 9, 15, 16, 17, 63, 64, 100, 256, 257, 1024];
const DIMS: [usize; 5] = [1, 2, 3, 4, 7];

/// Weights for `dim` features: none, all positive, or some exactly zero
/// (at least one nonzero).
fn weights(coin: &mut Coin, dim: usize, kind: usize) -> Option<Vec<f32>> {
    match kind {
        0 => None,
        1 => Some(
            (0..dim)
                .map(|_| 1e-3 + coin.uniform().abs() * 10.0)
                .collect(),
        ),
        _ => {
            let mut w: Vec<f32> = (0..dim)
                .map(|_| {
                    if coin.below(2) == 0 {
                        0.0
                    } else {
                        1e-3 + coin.uniform().abs() * 10.0
                    }
                })
                .collect();
            let keep = coin.below(dim);
            if w.iter().all(|&x| x == 0.0) {
                w[keep] = 1.0;
            }
            Some(w)
        }
    }
}

/// Checks `winner` and `winner_blocked` against `naive`.
fn check(codebook: &[f32], n: usize, w: Option<&[f32]>, u: &[f32], what: &str) {
    let expect = naive(codebook, n, w, u);
    assert_eq!(
        kernels::winner(codebook, n, w, u),
        expect,
        "{what}: n {n} D {} weights {w:?} u {u:?}",
        u.len()
    );
    assert_eq!(
        kernels::winner_blocked(codebook, n, w, u),
        expect,
        "blocked, {what}: n {n} D {} weights {w:?} u {u:?}",
        u.len()
    );
}

#[test]
fn random_codebooks() {
    let mut coin = Coin(12);
    for &n in &SIZES {
        for &dim in &DIMS {
            for kind in 0..3 {
                for _ in 0..4 {
                    let codebook: Vec<f32> = (0..n * dim).map(|_| coin.uniform()).collect();
                    let w = weights(&mut coin, dim, kind);
                    for _ in 0..25 {
                        let u: Vec<f32> = (0..dim).map(|_| 1.5 * coin.uniform()).collect();
                        check(&codebook, n, w.as_deref(), &u, "random");
                    }
                }
            }
        }
    }
}

#[test]
fn exact_ties_go_to_the_lowest_unit() {
    let mut coin = Coin(13);
    for &n in &SIZES {
        for &dim in &DIMS {
            for kind in 0..3 {
                for _ in 0..8 {
                    // A few distinct units, copied all over the map: every
                    // distance appears many times, in every lane.
                    let distinct = 1 + coin.below(4);
                    let codebook = coin.tied_codebook(n, dim, distinct);
                    let w = weights(&mut coin, dim, kind);
                    for _ in 0..10 {
                        let u: Vec<f32> = (0..dim).map(|_| coin.uniform()).collect();
                        check(&codebook, n, w.as_deref(), &u, "ties");
                    }
                    // A state at one of the units: distance 0, many times.
                    let j = coin.below(n);
                    let at: Vec<f32> = (0..dim).map(|i| codebook[i * n + j]).collect();
                    check(&codebook, n, w.as_deref(), &at, "ties at 0");
                }
                // Every unit the same: unit 0.
                let codebook = vec![0.25f32; n * dim];
                let w = weights(&mut coin, dim, kind);
                let u = vec![0.5f32; dim];
                assert_eq!(kernels::winner(&codebook, n, w.as_deref(), &u), 0);
                check(&codebook, n, w.as_deref(), &u, "all equal");
            }
        }
    }
}

#[test]
fn overflowing_squares_take_the_f64_path() {
    let mut coin = Coin(14);
    for &n in &SIZES {
        for &dim in &DIMS {
            for kind in 0..3 {
                let w = weights(&mut coin, dim, kind);
                for trial in 0..12 {
                    // Codebook at scale 1, or spread to 1e36 so that the f64
                    // distances differ; states at about 1e30 (or 3e38).
                    let spread = if trial % 2 == 0 { 1.0 } else { 1e36 };
                    let codebook: Vec<f32> =
                        (0..n * dim).map(|_| spread * coin.uniform()).collect();
                    let scale = if trial % 3 == 0 { 3e38 } else { 1e30 };
                    let u: Vec<f32> = (0..dim).map(|_| scale * coin.uniform()).collect();
                    check(&codebook, n, w.as_deref(), &u, "overflow");
                    // One feature huge, the others small: some squares
                    // overflow (when that feature counts), some do not.
                    let mut u: Vec<f32> = (0..dim).map(|_| coin.uniform()).collect();
                    u[coin.below(dim)] = 1e30;
                    check(&codebook, n, w.as_deref(), &u, "one huge feature");
                }
            }
        }
    }
}

#[test]
fn the_winner_of_a_few_hand_made_maps() {
    // The nearest unit in the tail (after the last full chunk of 8 lanes),
    // in the last odd chunk, and the first of two equal ones across lanes.
    for n in [9usize, 17, 23, 24, 31, 33] {
        for target in [0, n / 2, n - 1] {
            let mut codebook = vec![1.0f32; n];
            codebook[target] = 0.0;
            assert_eq!(kernels::winner(&codebook, n, None, &[0.0]), target);
            if target + 5 < n {
                codebook[target + 5] = 0.0;
                assert_eq!(kernels::winner(&codebook, n, None, &[0.0]), target);
            }
        }
    }
    // n = 0 is unit 0, as before.
    assert_eq!(kernels::winner(&[], 0, None, &[0.0]), 0);
}
