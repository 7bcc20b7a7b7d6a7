//! Fuzzes the policy-artifact reader that the no_std crate and the C ABI
//! decide from: `sapsom_infer::Policy::from_bytes` must answer every byte
//! string with `Ok` or an `Err`, never a panic, an abort or a hang, and an
//! accepted policy must decide every state (finite or not) with an action in
//! range (or, for `continuous_lqr`, an action inside its box) or an error, of
//! every kind (`table`, `lqr`, `lookahead`, `continuous_lqr`). Each input is tried as given and with its checksum made
//! right, so that mutations get past the checksum to the checks behind it.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sapsom_infer::Policy;
use sapsom_infer::format::{HEADER_LEN, checksum};

/// `data` copied into 8-byte aligned memory (what the reader asks for).
fn aligned(data: &[u8]) -> Vec<u64> {
    let mut words = vec![0u64; data.len().div_ceil(8)];
    // SAFETY: `words` holds at least `data.len()` bytes; any bytes are valid u64.
    let bytes = unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), data.len()) };
    bytes.copy_from_slice(data);
    words
}

fn check(data: &[u8]) {
    let words = aligned(data);
    // SAFETY: the words hold the `data.len()` bytes just copied.
    let bytes = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), data.len()) };
    let Ok(policy) = Policy::from_bytes(bytes) else {
        return;
    };
    let dim = policy.dim();
    let probe = |fill: f32| vec![fill; dim];
    let mut states = vec![probe(0.0), probe(1e30), probe(f32::NAN), probe(f32::INFINITY)];
    states.push(data.iter().cycle().take(dim).map(|&b| f32::from(b) - 128.0).collect());
    let continuous = policy.kind().is_continuous();
    let mut v = vec![0.0f32; policy.n_actions()];
    let sections = policy.sections();
    for u in &states {
        if let Ok(action) = policy.decide(u) {
            assert!(!continuous, "a continuous policy decided a discrete action");
            assert!(action < policy.n_actions(), "an action out of range");
        }
        if policy.decide_continuous(u, &mut v).is_ok() {
            assert!(continuous, "a discrete policy decided a continuous action");
            for (j, &x) in v.iter().enumerate() {
                let (lo, hi) = (sections.low[j] as f32, sections.high[j] as f32);
                assert!(lo <= x && x <= hi, "an action outside the box");
            }
        }
    }
    assert!(policy.decide(&vec![0.0; dim + 1]).is_err(), "a state of the wrong length");
    assert!(policy.decide_continuous(&vec![0.0; dim + 1], &mut v).is_err());
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= HEADER_LEN {
        let mut fixed = data.to_vec();
        let sum = checksum(&fixed);
        fixed[40..44].copy_from_slice(&sum.to_le_bytes());
        check(&fixed);
    }
});
