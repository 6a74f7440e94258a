//! Any bytes read as a CSV flight record: an error or a record, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use uh1h_fit::ingest::{Format, IngestOptions, read_bytes};

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = read_bytes(data.to_vec(), Format::Csv, "fuzz.csv", &IngestOptions::default()) {
        assert!(r.dt_s > 0.0 && r.dt_s.is_finite());
    }
});
