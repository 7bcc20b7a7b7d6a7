//! The k nearest units (`kernels::nearest_units`) against a sort of every
//! unit by (distance, index), with exact ties, and the interpolated action
//! (`kernels::interpolated_action`) against its formula.

mod common;

use common::Coin;
use sapsom_infer::kernels;

/// Every unit's f32 distance in feature order, sorted by (distance, index).
fn sorted(codebook: &[f32], n: usize, u: &[f32]) -> Vec<(f32, usize)> {
    let mut all: Vec<(f32, usize)> = (0..n)
        .map(|j| {
            let mut d = 0.0f32;
            for (i, &ui) in u.iter().enumerate() {
                let e = ui - codebook[i * n + j];
                d += e * e;
            }
            (d, j)
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all
}

#[test]
fn the_nearest_units_are_the_first_of_the_sort_ties_to_the_lowest() {
    let mut coin = Coin(21);
    for &n in &[1usize, 2, 7, 64, 255, 256, 257, 600] {
        for &dim in &[1usize, 3] {
            // Few distinct units copied all over the map: many exact ties.
            let distinct = 1 + coin.below(5);
            let codebook = coin.tied_codebook(n, dim, distinct);
            for k in [1, 2, 5, 64].into_iter().filter(|&k| k <= n) {
                let u: Vec<f32> = (0..dim).map(|_| coin.uniform()).collect();
                let mut best = vec![(0.0f32, 0usize); k];
                assert!(kernels::nearest_units(&codebook, n, None, &u, &mut best).is_some());
                assert_eq!(best, sorted(&codebook, n, &u)[..k], "n {n} dim {dim} k {k}");
            }
        }
    }
    let mut none = vec![(0.0f32, 0usize); 3];
    assert!(kernels::nearest_units(&[0.0, 1.0], 2, None, &[0.5], &mut none).is_none());
    let mut one = [(0.0f32, 0usize)];
    assert!(kernels::nearest_units(&[0.0, 1.0], 2, None, &[f32::MAX], &mut one).is_none());
}

#[test]
fn the_interpolated_action_weighs_by_inverse_distance() {
    // Two units, two actions: Q(., 0) = (0, 10), Q(., 1) = (4, 4).
    let values = [0.0, 10.0, 4.0, 4.0];
    // Nearer unit 0 (weights 3/4, 1/4): Q~ = (2.5, 4) -> action 0.
    assert_eq!(
        kernels::interpolated_action(&values, 2, &[(1.0, 0), (3.0, 1)]),
        0
    );
    // Nearer unit 1 (weights 1/4, 3/4): Q~ = (7.5, 4) -> action 1.
    assert_eq!(
        kernels::interpolated_action(&values, 2, &[(1.0, 1), (3.0, 0)]),
        1
    );
    // On a codebook vector that unit alone decides.
    assert_eq!(
        kernels::interpolated_action(&values, 2, &[(0.0, 1), (5.0, 0)]),
        1
    );
    // Ties go to the lowest action.
    assert_eq!(kernels::interpolated_action(&[1.0, 1.0], 1, &[(2.0, 0)]), 0);
}
