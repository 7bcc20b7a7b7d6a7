//! The inputs of the C example `examples/c/decide.c`, written from Rust (no
//! Python needed): a random `SIDE x SIDE` policy of D = 4 (the codebook and
//! weights of the `decide` bench), 1,000 states and the action of each,
//! computed with the plain reference search (`kernels::winner_reference`):
//!
//! ```sh
//! cargo run --release -p sapsom_infer --example write_decide_files -- DIR 16 euclidean
//! target/c/decide DIR/policy.bin DIR/states.f32 DIR/expected.u8 2000
//! ```
//!
//! `DIR/policy.bin` is the artifact, `DIR/states.f32` little-endian f32
//! states (4 per row), `DIR/expected.u8` one action byte per state.

use sapsom_infer::{Policy, format, kernels};

fn main() -> std::io::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: write_decide_files DIR SIDE euclidean|weighted";
    let [_, dir, side, metric] = &args[..] else {
        panic!("{usage}");
    };
    let side: usize = side.parse().expect(usage);
    let weighted = match metric.as_str() {
        "euclidean" => false,
        "weighted" => true,
        _ => panic!("{usage}"),
    };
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
    let table: Vec<u8> = (0..n).map(|_| u8::from(uniform() > 0.0)).collect();
    let len = format::encoded_len(n, dim, weighted).expect("fits");
    let mut words = vec![0u32; len.div_ceil(4)];
    // SAFETY: `words` holds at least `len` bytes, borrowed exclusively.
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
    let expected: Vec<u8> = states
        .iter()
        .map(|u| table[kernels::winner_reference(&codebook, n, weights, u, &mut scratch)])
        .collect();
    for (u, &a) in states.iter().zip(&expected) {
        assert_eq!(policy.decide(u).expect("ok"), usize::from(a), "state {u:?}");
    }
    let dir = std::path::Path::new(dir);
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("policy.bin"), &*bytes)?;
    let flat: Vec<u8> = states
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    std::fs::write(dir.join("states.f32"), flat)?;
    std::fs::write(dir.join("expected.u8"), &expected)?;
    let ones = expected.iter().filter(|&&a| a == 1).count();
    println!(
        "{}: {side}x{side} {metric}, {len} bytes; {} states ({ones} of action 1)",
        dir.display(),
        states.len()
    );
    Ok(())
}
