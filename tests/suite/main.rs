//! The integration suite: one test binary, modules by ring.
//!
//! - `analytic`: the 6-DOF core and trim against analytic truth;
//! - `check_values`: regression against the spec's §14 check values;
//! - `cli`: the command line, including its errors on bad input;
//! - `ingest`: flight records in, round trips and defects;
//! - `fit`: the estimator against truth (synthetic records of known coefficients);
//! - `review`: the Rerun recording read back, the report against its snapshot.

mod analytic;
mod check_values;
mod cli;
mod common;
mod fit;
mod ingest;
mod review;
