//! Many decisions in a loop, for instruction counts that a loaded machine
//! does not blur:
//!
//! ```sh
//! cargo build --release -p sapsom_infer --features std --example decide_loop
//! valgrind --tool=callgrind target/release/examples/decide_loop winner 16 weighted 100000
//! ```
//!
//! `winner` is [`kernels::winner`] (the fused search every decision runs),
//! `blocked` the blocked two-pass search it replaced (256 distances into a
//! stack buffer, then the first minimum: `kernels::winner_blocked`), `full`
//! the full-buffer search the main crate ran before that (every distance
//! into an N-entry buffer, then the first minimum), `decide` a whole
//! [`Policy::decide`].

use sapsom_infer::{Policy, format, kernels};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: decide_loop winner|blocked|full|decide SIDE euclidean|weighted COUNT";
    let [_, method, side, metric, count] = &args[..] else {
        panic!("{usage}");
    };
    let (side, count): (usize, usize) = (side.parse().expect(usage), count.parse().expect(usage));
    let weighted = metric == "weighted";
    let (n, dim) = (side * side, 4);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    };
    let codebook: Vec<f32> = (0..n * dim).map(|_| uniform()).collect();
    let weights = [1e-4f32, 1e-4, 100.0, 1.0];
    let weights = weighted.then_some(&weights[..]);
    let table: Vec<u8> = (0..n).map(|j| (j % 2) as u8).collect();
    let len = format::encoded_len(n, dim, weighted).expect("fits");
    let mut words = vec![0u32; len.div_ceil(4)];
    // SAFETY: `words` holds at least `len` bytes.
    let bytes = unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), len) };
    let meta = format::Meta {
        rows: side,
        cols: side,
        n_actions: 2,
        planner: "value",
    };
    format::encode(bytes, &meta, &codebook, weights, &table).expect("valid");
    let policy = Policy::from_bytes(bytes).expect("valid");
    let states: Vec<[f32; 4]> = (0..1000).map(|_| [0; 4].map(|_| uniform())).collect();
    let mut scratch = vec![0.0f32; n];
    let mut sum = 0usize;
    for k in 0..count {
        let u = std::hint::black_box(&states[k % states.len()]);
        sum += match method.as_str() {
            "winner" => kernels::winner(&codebook, n, weights, u),
            "blocked" => kernels::winner_blocked(&codebook, n, weights, u),
            "full" => {
                kernels::squared_distances(&codebook, n, weights, u, &mut scratch);
                kernels::argmin(&scratch)
            }
            "decide" => policy.decide(u).expect("ok"),
            _ => panic!("{usage}"),
        };
    }
    println!("{method} {side}x{side} {metric}: {count} decisions, sum {sum}");
}
