//! Any bytes read as an MCAP flight record: an error or a record, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use uh1h_fit::ingest::{Format, IngestOptions, read_bytes};

fuzz_target!(|data: &[u8]| {
    for salvage in [false, true] {
        let opts = IngestOptions { salvage_truncated: salvage, ..Default::default() };
        if let Ok(r) = read_bytes(data.to_vec(), Format::Mcap, "fuzz.mcap", &opts) {
            // A record that reads is on one finite, increasing time base.
            assert!(r.dt_s > 0.0 && r.dt_s.is_finite());
        }
    }
});
