//! The committed `include/sapsom.h` is the header cbindgen generates now
//! (build.rs writes it to OUT_DIR). `SAPSOM_BLESS=1` rewrites the committed
//! one instead of failing.

#[test]
fn committed_header_is_current() {
    let generated =
        std::fs::read_to_string(concat!(env!("OUT_DIR"), "/sapsom.h")).expect("generated");
    let committed_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../include/sapsom.h");
    if std::env::var_os("SAPSOM_BLESS").is_some() {
        std::fs::write(committed_path, &generated).expect("write include/sapsom.h");
    }
    let committed = std::fs::read_to_string(committed_path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/sapsom.h is stale: regenerate it with `SAPSOM_BLESS=1 cargo test -p sapsom_capi --test header`"
    );
    for name in [
        "sapsom_policy_load",
        "sapsom_policy_decide",
        "sapsom_policy_free",
        "sapsom_error_message",
    ] {
        assert!(committed.contains(name), "{name}");
    }
}
