//! The C functions called as C calls them: loading, deciding, error codes,
//! NULL pointers.

use std::ffi::CStr;
use std::ptr;

use sapsom_capi::*;
use sapsom_infer::{Policy, format};

/// A 2 x 3 map of dimension 2 with weights, its table `j % 3`.
fn artifact() -> Vec<u8> {
    let codebook: Vec<f32> = (0..12).map(|k| k as f32 * 0.5).collect();
    let table = [0u8, 1, 2, 0, 1, 2];
    let meta = format::Meta {
        rows: 2,
        cols: 3,
        n_actions: 3,
        planner: "value",
    };
    let mut out = vec![0u8; format::encoded_len(6, 2, true).unwrap()];
    format::encode(&mut out, &meta, &codebook, Some(&[1.0, 2.0]), &table).unwrap();
    out
}

fn load(bytes: &[u8]) -> (i32, *mut SapsomPolicy) {
    let mut policy = ptr::null_mut();
    let rc = unsafe { sapsom_policy_load(bytes.as_ptr(), bytes.len(), &mut policy) };
    (rc, policy)
}

#[test]
fn loads_and_decides_as_the_core() {
    let bytes = artifact();
    // An odd address for the caller's bytes: the library copies them aligned.
    let mut shifted = vec![0u8; bytes.len() + 1];
    shifted[1..].copy_from_slice(&bytes);
    let (rc, policy) = load(&shifted[1..]);
    assert_eq!(rc, SAPSOM_OK);
    assert!(!policy.is_null());
    unsafe {
        assert_eq!(sapsom_policy_dim(policy), 2);
        assert_eq!(sapsom_policy_n_units(policy), 6);
        assert_eq!(sapsom_policy_n_actions(policy), 3);
    }
    let words: Vec<u32> = bytes
        .chunks(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let view = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), bytes.len()) };
    let core = Policy::from_bytes(view).unwrap();
    for k in 0..200 {
        let u = [(k % 20) as f32 * 0.3 - 1.0, (k / 20) as f32 * 0.7 - 0.5];
        let mut action = 99u32;
        let rc = unsafe { sapsom_policy_decide(policy, u.as_ptr(), 2, &mut action) };
        assert_eq!(rc, SAPSOM_OK);
        assert_eq!(action as usize, core.decide(&u).unwrap());
    }
    let mut action = 99u32;
    let u = [0.0f32, 0.0, 0.0];
    assert_eq!(
        unsafe { sapsom_policy_decide(policy, u.as_ptr(), 3, &mut action) },
        SAPSOM_WRONG_DIMENSION
    );
    let u = [f32::NAN, 0.0];
    assert_eq!(
        unsafe { sapsom_policy_decide(policy, u.as_ptr(), 2, &mut action) },
        SAPSOM_NON_FINITE_STATE
    );
    assert_eq!(action, 99, "no action is written on error");
    unsafe { sapsom_policy_free(policy) };
}

#[test]
fn null_pointers_are_refused() {
    let bytes = artifact();
    let mut policy = ptr::null_mut();
    assert_eq!(
        unsafe { sapsom_policy_load(ptr::null(), 10, &mut policy) },
        SAPSOM_NULL_ARGUMENT
    );
    assert!(policy.is_null());
    assert_eq!(
        unsafe { sapsom_policy_load(bytes.as_ptr(), bytes.len(), ptr::null_mut()) },
        SAPSOM_NULL_ARGUMENT
    );
    let (_, policy) = load(&bytes);
    let (u, mut a) = ([0.0f32; 2], 0u32);
    unsafe {
        assert_eq!(
            sapsom_policy_decide(ptr::null(), u.as_ptr(), 2, &mut a),
            SAPSOM_NULL_ARGUMENT
        );
        assert_eq!(
            sapsom_policy_decide(policy, ptr::null(), 2, &mut a),
            SAPSOM_NULL_ARGUMENT
        );
        assert_eq!(
            sapsom_policy_decide(policy, u.as_ptr(), 2, ptr::null_mut()),
            SAPSOM_NULL_ARGUMENT
        );
        assert_eq!(sapsom_policy_dim(ptr::null()), 0);
        sapsom_policy_free(ptr::null_mut());
        sapsom_policy_free(policy);
    }
}

#[test]
fn damaged_artifacts_get_their_codes() {
    let bytes = artifact();
    let mut policy = ptr::dangling_mut::<SapsomPolicy>();
    assert_eq!(
        unsafe { sapsom_policy_load(bytes.as_ptr(), 10, &mut policy) },
        SAPSOM_TRUNCATED
    );
    assert!(policy.is_null(), "*out is NULL on error");
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert_eq!(load(&bad).0, SAPSOM_BAD_MAGIC);
    let mut bad = bytes.clone();
    bad[8] = 7;
    assert_eq!(load(&bad).0, SAPSOM_UNSUPPORTED_VERSION);
    let mut bad = bytes.clone();
    bad[70] ^= 1;
    assert_eq!(load(&bad).0, SAPSOM_CHECKSUM_MISMATCH);
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0; 4]);
    assert_eq!(load(&longer).0, SAPSOM_LENGTH_MISMATCH);
    assert_eq!(load(&[]).0, SAPSOM_TRUNCATED);
}

#[test]
fn every_code_has_its_own_message() {
    let mut seen = std::collections::HashSet::new();
    for code in SAPSOM_OK..=SAPSOM_PANIC {
        let text = unsafe { CStr::from_ptr(sapsom_error_message(code)) }
            .to_str()
            .unwrap();
        assert!(seen.insert(text), "code {code} repeats {text:?}");
    }
    let unknown = unsafe { CStr::from_ptr(sapsom_error_message(1234)) };
    assert_eq!(unknown.to_str().unwrap(), "unknown sapsom error code");
}
