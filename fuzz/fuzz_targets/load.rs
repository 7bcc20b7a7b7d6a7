//! Fuzzes the model loader: `SapSom::from_bytes` must answer every byte string
//! with `Ok` or an `Err`, never a panic, an abort, a hang or a huge allocation;
//! whatever it accepts must serialize back to an equal model, and serializing
//! that one again must give the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sapsom_rs::SapSom;

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = SapSom::from_bytes(data) {
        let bytes = model.to_bytes();
        let again = SapSom::from_bytes(&bytes).expect("a saved model loads");
        assert!(again == model, "to_bytes / from_bytes changed the model");
        assert!(again.to_bytes() == bytes, "to_bytes is not deterministic");
    }
});
