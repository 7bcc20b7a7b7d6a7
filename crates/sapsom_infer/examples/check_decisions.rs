//! Decisions of a policy artifact from files, by this crate alone (built
//! without `std`, the code a firmware runs), compared with the ones
//! expected:
//!
//! ```sh
//! cargo build --release -p sapsom_infer --example check_decisions
//! target/release/examples/check_decisions POLICY STATES EXPECTED [REPEATS]
//! ```
//!
//! STATES holds little-endian f32 states, D per row. EXPECTED holds one
//! action byte per state for a discrete kind, or M little-endian f32 action
//! components per state for `continuous_lqr`; a continuous component `v`
//! matches the expected `e` when `|v - e| <= 1e-6 |e|`. Prints how many
//! decisions match, then the time of one decision over REPEATS passes
//! (default 0: none); exits 0 when every decision matches, 1 otherwise, 2
//! on a usage, file or artifact error.

use std::process::ExitCode;
use std::time::Instant;

use sapsom_infer::{Error, Kind, Policy};

/// Relative tolerance of a continuous component.
const RELATIVE: f32 = 1e-6;

fn floats(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Whether the decision for `u` is `expected`: one action byte, or the
/// continuous action's components.
fn matches(
    policy: &Policy<'_>,
    u: &[f32],
    expected: &[u8],
    out: &mut [f32],
) -> Result<bool, Error> {
    Ok(if policy.kind() == Kind::ContinuousLqr {
        policy.decide_continuous(u, out)?;
        let e = floats(expected);
        out.iter()
            .zip(&e)
            .all(|(v, e)| (v - e).abs() <= RELATIVE * e.abs())
    } else {
        policy.decide(u)? == usize::from(expected[0])
    })
}

fn run(args: &[String]) -> Result<bool, String> {
    let [_, policy, states, expected, rest @ ..] = args else {
        return Err("usage: check_decisions POLICY STATES EXPECTED [REPEATS]".into());
    };
    let repeats: usize = match rest {
        [] => 0,
        [r] => r
            .parse()
            .map_err(|_| format!("REPEATS {r:?} is not a count"))?,
        _ => return Err("usage: check_decisions POLICY STATES EXPECTED [REPEATS]".into()),
    };
    let read = |path: &String| std::fs::read(path).map_err(|e| format!("{path}: {e}"));
    let bytes = read(policy)?;
    // The artifact in an 8-byte aligned block, as a firmware's static holds it.
    let mut words = vec![0u64; bytes.len().div_ceil(8)];
    for (i, &b) in bytes.iter().enumerate() {
        words[i / 8] |= u64::from(b) << (8 * (i % 8));
    }
    // SAFETY: `words` covers `bytes.len() <= 8 * words.len()` bytes, borrowed shared.
    let view = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), bytes.len()) };
    let policy = Policy::from_bytes(view).map_err(|e| format!("{policy}: {e}"))?;
    let (dim, m) = (policy.dim(), policy.n_actions());
    let per_state = if policy.kind() == Kind::ContinuousLqr {
        4 * m
    } else {
        1
    };
    let (states, expected) = (floats(&read(states)?), read(expected)?);
    let n = states.len() / dim;
    if n * dim != states.len() || expected.len() != n * per_state {
        return Err(format!(
            "{} state floats (D = {dim}) and {} expected bytes ({per_state} per state) do not match",
            states.len(),
            expected.len()
        ));
    }
    let mut out = vec![0.0f32; m];
    let mut matching = 0;
    for (k, (u, e)) in states
        .chunks_exact(dim)
        .zip(expected.chunks_exact(per_state))
        .enumerate()
    {
        matching +=
            usize::from(matches(&policy, u, e, &mut out).map_err(|e| format!("state {k}: {e}"))?);
    }
    println!(
        "kind {}, decisions {n}, matching {matching}",
        policy.kind().name()
    );
    if repeats > 0 {
        let started = Instant::now();
        let mut sink = 0.0f32;
        for _ in 0..repeats {
            for u in states.chunks_exact(dim) {
                let u = std::hint::black_box(u);
                // Every state decided above, so none fails here.
                if policy.kind() == Kind::ContinuousLqr {
                    sink += policy
                        .decide_continuous(u, &mut out)
                        .map_or(0.0, |()| out[0]);
                } else {
                    sink += policy.decide(u).map_or(0.0, |a| a as f32);
                }
            }
        }
        let ns = started.elapsed().as_secs_f64() * 1e9 / (repeats * n) as f64;
        println!(
            "ns per decision {ns:.1} ({} decisions, sink {sink})",
            repeats * n
        );
    }
    Ok(matching == n)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    match run(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(message) => {
            eprintln!("{message}");
            ExitCode::from(2)
        }
    }
}
