//! Fuzzes the C ABI's load path: `sapsom_policy_load` on arbitrary bytes
//! (unaligned, any length) must return an error code with `*out` NULL, or
//! `SAPSOM_OK` with a policy that decides a state (or reports an error code)
//! and is freed; never a crash. Each input is tried as given and with its
//! checksum made right.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sapsom_capi::{
    SAPSOM_OK, SapsomPolicy, sapsom_policy_decide, sapsom_policy_dim, sapsom_policy_free,
    sapsom_policy_load, sapsom_policy_n_actions,
};
use sapsom_infer::format::{HEADER_LEN, checksum};

fn check(data: &[u8]) {
    let mut policy: *mut SapsomPolicy = std::ptr::null_mut();
    // SAFETY: `data` is `data.len()` readable bytes; `policy` is writable.
    let status = unsafe { sapsom_policy_load(data.as_ptr(), data.len(), &mut policy) };
    if status != SAPSOM_OK {
        assert!(policy.is_null(), "a failed load left a policy");
        return;
    }
    assert!(!policy.is_null(), "a load that succeeded gave no policy");
    // SAFETY: `policy` came from a successful load and is freed once, below.
    unsafe {
        let dim = sapsom_policy_dim(policy);
        let state: Vec<f32> = data.iter().cycle().take(dim).map(|&b| f32::from(b)).collect();
        let mut action = usize::MAX as u32;
        if sapsom_policy_decide(policy, state.as_ptr(), dim, &mut action) == SAPSOM_OK {
            assert!((action as usize) < sapsom_policy_n_actions(policy));
        }
        sapsom_policy_free(policy);
    }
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
