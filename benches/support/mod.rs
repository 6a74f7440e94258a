//! What the two benchmark targets share: the shipped records and how `fit`
//! makes a record ready.

#![allow(dead_code)] // each target uses its part

use std::path::PathBuf;

/// A file shipped in `flightdata/`, wherever the benchmark is run from.
pub fn flightdata(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("flightdata").join(name)
}

/// `path` read and made ready as `fit` makes a record ready: its data
/// compatibility checked and its scale factors and delays corrected (a record
/// with instrument errors is otherwise fitted as no user would fit it).
pub fn read_checked(path: &std::path::Path) -> anyhow::Result<uh1h_fit::record::FlightRecord> {
    let record = uh1h_fit::ingest::read_file(path, &uh1h_fit::ingest::IngestOptions::default())?;
    Ok(uh1h_fit::compat::prepare(record)?.0)
}

/// The build the figures come from: the dev profile optimises this crate but
/// not its dependencies.
pub fn build_profile() -> &'static str {
    let exe = std::env::current_exe().unwrap_or_default();
    if exe.components().any(|c| c.as_os_str() == "release") {
        "release build"
    } else {
        "dev build: this crate optimised, its dependencies not; `cargo bench` (the release profile) gives the figures to compare"
    }
}
