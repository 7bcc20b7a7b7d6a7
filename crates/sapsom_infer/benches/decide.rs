//! One decision of the no_std core at 8 x 8, 16 x 16 and 32 x 32 (D = 4, a
//! random codebook, Euclidean and weighted): `cargo bench -p sapsom_infer`
//! (the no_std build: baseline instructions) and `cargo bench -p
//! sapsom_infer --features std` (AVX2 where the CPU has it, as the main crate
//! and the C ABI run it); the 16 x 16 rows also time the winner search alone
//! (`winner_16x16_*`, the fused search every decision runs) against the
//! blocked two-pass search it replaced (`winner_blocked_*`) and the
//! full-buffer search the main crate used before that (`winner_full_buffer_*`).

use criterion::{Criterion, criterion_group, criterion_main};
use sapsom_infer::{Policy, format, kernels};
use std::hint::black_box;

/// xorshift64* in [-1, 1).
struct Coin(u64);

impl Coin {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40;
        bits as f32 / (1u64 << 23) as f32 - 1.0
    }
}

/// An artifact of a `side x side` map, D = 4, in a buffer of u32 (aligned).
fn artifact(side: usize, weighted: bool) -> (Vec<u32>, usize) {
    let (n, dim) = (side * side, 4);
    let mut coin = Coin(0x9e37_79b9_7f4a_7c15);
    let codebook: Vec<f32> = (0..n * dim).map(|_| coin.next()).collect();
    let weights = [1e-4f32, 1e-4, 100.0, 1.0];
    let table: Vec<u8> = (0..n).map(|j| (j % 2) as u8).collect();
    let len = format::encoded_len(n, dim, weighted).expect("fits");
    let mut words = vec![0u32; len.div_ceil(4)];
    let meta = format::Meta {
        rows: side,
        cols: side,
        n_actions: 2,
        planner: "value",
    };
    // SAFETY: `words` holds at least `len` bytes, borrowed exclusively.
    let bytes = unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), len) };
    format::encode(
        bytes,
        &meta,
        &codebook,
        weighted.then_some(&weights[..]),
        &table,
    )
    .expect("ok");
    (words, len)
}

fn benches(c: &mut Criterion) {
    for side in [8, 16, 32] {
        for weighted in [false, true] {
            let (words, len) = artifact(side, weighted);
            // SAFETY: `words` outlives `bytes`, which covers `len <= 4 * words.len()` bytes.
            let bytes = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), len) };
            let policy = Policy::from_bytes(bytes).expect("valid");
            let u = [0.01f32, 0.1, -0.02, -0.15];
            let metric = if weighted { "weighted" } else { "euclidean" };
            c.bench_function(&format!("decide_{side}x{side}_{metric}"), |b| {
                b.iter(|| policy.decide(black_box(&u)).expect("ok"))
            });
            if side == 16 {
                let n = policy.n_units();
                let mut scratch = vec![0.0f32; n];
                let (codebook, weights) = (policy.codebook(), policy.weights());
                c.bench_function(&format!("winner_{side}x{side}_{metric}"), |b| {
                    b.iter(|| kernels::winner(codebook, n, weights, black_box(&u)))
                });
                c.bench_function(&format!("winner_blocked_{side}x{side}_{metric}"), |b| {
                    b.iter(|| kernels::winner_blocked(codebook, n, weights, black_box(&u)))
                });
                // The main crate's search before it moved here: every distance
                // into an N-entry buffer, then the first minimum.
                c.bench_function(&format!("winner_full_buffer_{side}x{side}_{metric}"), |b| {
                    b.iter(|| {
                        kernels::squared_distances(
                            codebook,
                            n,
                            weights,
                            black_box(&u),
                            &mut scratch,
                        );
                        kernels::argmin(&scratch)
                    })
                });
            }
        }
    }
}

criterion_group!(core_benches, benches);
criterion_main!(core_benches);
