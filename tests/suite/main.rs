//! The integration suite: one test binary, modules by ring.
//!
//! - `acceptance`: the committed known-good sets still hold (`uh1h-fit check`),
//!   and what check reports when a record, set or model changes;
//! - `analytic`: the 6-DOF core and trim against analytic truth;
//! - `batch`: batches of fits, shards, merging, and interrupts;
//! - `check_values`: regression against the spec's §14 check values;
//! - `cli`: the command line, including its errors on bad input;
//! - `common`: the helpers the others share (paths, the CLI, quick specs);
//! - `compat`: the data compatibility check against known instrument errors,
//!   and the fit with and without its corrections;
//! - `filter`: the filter-error method against output error and against truth;
//! - `fit`: the estimator against truth (synthetic records of known coefficients);
//! - `freq`: frequency responses, the frequency-domain fit and the fit in both
//!   domains against truth;
//! - `ingest`: flight records in, round trips and defects;
//! - `input_noise`: the default estimator's bounds with noisy control sensors
//!   (a small Monte Carlo) and with exact ones;
//! - `models`: a model that is not TM-73254, written against the model
//!   interface and identified by the same estimators;
//! - `review`: the Rerun recording read back, the report against its snapshot;
//! - `schedule`: the conditions' split, the schedule search and the trade-off
//!   front;
//! - `schema`: the published JSON Schemas of the `--json` outputs;
//! - `structure`: the model's structure extensions and the search for the one
//!   a record needs;
//! - `validate`: proof of match, a set flown against a record.

mod acceptance;
mod analytic;
mod batch;
mod check_values;
mod cli;
mod common;
mod compat;
mod filter;
mod fit;
mod freq;
mod ingest;
mod input_noise;
mod linear;
mod models;
mod review;
mod schedule;
mod schema;
mod structure;
mod validate;
