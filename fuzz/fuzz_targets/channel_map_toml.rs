//! Any text read as a channel map: an error or a map, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use uh1h_fit::ingest::ChannelMap;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = ChannelMap::from_toml_str(text, "fuzz.map.toml");
});
