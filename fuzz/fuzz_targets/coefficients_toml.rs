//! Any text read as a coefficient set: an error or a valid set, never a panic; a
//! set that reads writes back to text that reads to the same set.
#![no_main]

use libfuzzer_sys::fuzz_target;
use uh1h_fit::coeffs::Coefficients;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(c) = Coefficients::from_toml_str(text, "fuzz.toml") {
        let back = c.to_toml_string(&[]).expect("a set that reads can be written");
        let again = Coefficients::from_toml_str(&back, "fuzz-back.toml").expect("a written set reads");
        assert!(again == c);
    }
});
