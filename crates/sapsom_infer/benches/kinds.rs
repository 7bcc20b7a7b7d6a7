//! One decision of each kind beyond the table at 16 x 16, D = 4, K = 2 (the
//! shape of CartPole's model-predictive recipe; random maps, the recipe's
//! recognition weights), of `continuous_lqr` at D = 4, M = 1, and of
//! `interpolated` in the shapes of MountainCar's (24 x 24, D = 2, K = 3, 16
//! neighbours) and Acrobot's recipes (16 x 16, D = 6, K = 3, 64 neighbours):
//! `cargo bench -p sapsom_infer --bench kinds` (the no_std build: baseline
//! instructions) and `cargo bench -p sapsom_infer --features std --bench
//! kinds` (AVX2 where the CPU has it, as the main crate and the C ABI run it).

use criterion::{Criterion, criterion_group, criterion_main};
use sapsom_infer::Policy;
use sapsom_infer::format::{self, Kind, Meta, Sections};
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

/// The artifact `write` makes, in an 8-byte aligned buffer.
fn aligned(write: impl Fn(&mut [u8]) -> Result<usize, format::Error>) -> (Vec<u64>, usize) {
    let mut bytes = vec![0u8; 1 << 20];
    let len = write(&mut bytes).expect("valid");
    let mut words = vec![0u64; len.div_ceil(8)];
    for (i, &b) in bytes[..len].iter().enumerate() {
        words[i / 8] |= u64::from(b) << (8 * (i % 8));
    }
    (words, len)
}

fn view(words: &[u64], len: usize) -> &[u8] {
    // SAFETY: `words` covers `len <= 8 * words.len()` bytes, borrowed shared.
    unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), len) }
}

fn benches(c: &mut Criterion) {
    let (n, d, k) = (256, 4, 2);
    let mut coin = Coin(0x9e37_79b9_7f4a_7c15);
    let mut draw = |count: usize, scale: f32| -> Vec<f32> {
        (0..count).map(|_| scale * coin.next()).collect()
    };
    let codebook = draw(n * d, 1.0);
    let maps = draw(k * n * (d * d + 2 * d), 0.1);
    let known: Vec<u8> = (0..k * n).map(|c| u8::from(c % 7 != 0)).collect();
    let target = [0.0f64; 4];
    let p: Vec<f64> = (0..25)
        .map(|i| if i % 6 == 0 { 1.0 } else { 0.01 })
        .collect();
    let goal_maps: Vec<f64> = (0..k * (d * d + d))
        .map(|i| f64::from(i as u8) * 1e-3)
        .collect();
    let weights = [1e-4f32, 1e-4, 100.0, 1.0];
    let meta = Meta {
        rows: 16,
        cols: 16,
        n_actions: k,
        planner: "lqr",
    };
    let local = Sections {
        codebook: &codebook,
        weights: Some(&weights),
        maps: &maps,
        ..Sections::default()
    };
    let lqr = Sections {
        known: &known,
        target: &target,
        cost_to_go: &p,
        goal_maps: &goal_maps,
        ..local
    };
    let lookahead = Sections {
        target_f32: &[0.0; 4],
        precision: &[0.0, 0.0, 1.0, 1.0],
        ..local
    };
    let u = [0.01f32, 0.1, -0.02, -0.15];
    for (name, kind, sections) in [
        ("decide_lqr_16x16", Kind::Lqr, lqr),
        ("decide_lookahead_16x16", Kind::Lookahead, lookahead),
    ] {
        let (words, len) = aligned(|out| format::encode_local(out, kind, &meta, &sections));
        let policy = Policy::from_bytes(view(&words, len)).expect("valid");
        c.bench_function(name, |b| {
            b.iter(|| policy.decide(black_box(&u)).expect("ok"))
        });
    }
    let gain = [0.5, -0.2, 3.0, 1.0, 0.1];
    let continuous = Sections {
        target: &target,
        centre: &[0.0],
        low: &[-3.0],
        high: &[3.0],
        gain: &gain,
        ..Sections::default()
    };
    let (words, len) = aligned(|out| format::encode_continuous(out, "lqr", &continuous));
    let policy = Policy::from_bytes(view(&words, len)).expect("valid");
    let mut v = [0.0f32; 1];
    c.bench_function("decide_continuous_lqr_d4_m1", |b| {
        b.iter(|| policy.decide_continuous(black_box(&u), &mut v).expect("ok"))
    });
    for (name, side, d, neighbours) in [
        ("decide_interpolated_24x24_d2_k16", 24, 2, 16u8),
        ("decide_interpolated_16x16_d6_k64", 16, 6, 64u8),
    ] {
        let n = side * side;
        let codebook = draw(n * d, 1.0);
        let values: Vec<f64> = draw(3 * n, 10.0).into_iter().map(f64::from).collect();
        let weights = vec![1.0f32; d];
        let sections = Sections {
            codebook: &codebook,
            weights: Some(&weights),
            neighbours: &[neighbours],
            values: &values,
            ..Sections::default()
        };
        let meta = Meta {
            rows: side,
            cols: side,
            n_actions: 3,
            planner: "value",
        };
        let (words, len) =
            aligned(|out| format::encode_local(out, Kind::Interpolated, &meta, &sections));
        let policy = Policy::from_bytes(view(&words, len)).expect("valid");
        let u = draw(d, 0.5);
        c.bench_function(name, |b| {
            b.iter(|| policy.decide(black_box(&u)).expect("ok"))
        });
    }
}

criterion_group!(kinds_benches, benches);
criterion_main!(kinds_benches);
