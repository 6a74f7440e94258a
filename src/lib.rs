#![doc = include_str!("../README.md")]
//!
//! # Layers
//!
//! Each module imports only from the layers below it (no cycles):
//!
//! 1. [`io`], [`state`]: atomic files and hashes; the states and controls;
//!    [`freq`]: frequency responses of sampled signals;
//! 2. [`coeffs`]: coefficient sets and the aircraft's loading;
//! 3. [`model`]: the TM-73254 force-and-moment model;
//! 4. [`record`]: channels, flight records, maneuvers, writing records;
//! 5. [`dynamics`]: integration, simulation, trim, linearisation;
//! 6. [`ingest`]: reading records; [`synth`]: the synthetic flight test;
//! 7. [`fit`]: the estimator;
//! 8. [`review`], [`acceptance`]: recordings and reports; known-good sets;
//! 9. [`batch`]: fleets and Monte Carlo studies, sharded onto a scheduler.
//!
//! [`interrupt`] (SIGINT, SIGTERM as a request to stop at the next safe point)
//! sits beside [`io`] in the first layer.

/// Known-good coefficient sets: acceptance and regression checks.
pub mod acceptance;
/// Batches of fits (fleets, Monte Carlo) sharded onto Slurm or Kubernetes.
pub mod batch;
/// Coefficient sets: strict TOML loading, dotted names, writing; the loading.
pub mod coeffs;
/// Integration, simulation, trim and linearisation.
pub mod dynamics;
/// The fit: output-error estimation with its statistics.
pub mod fit;
/// Frequency responses from time histories (composite windows, coherence).
pub mod freq;
/// Reading flight records (MCAP, CSV, ROS 2) onto one time base.
pub mod ingest;
/// SIGINT and SIGTERM as a request to stop at the next safe point.
pub mod interrupt;
/// Atomic file output, hashes, timestamps.
pub mod io;
/// The TM-73254 force-and-moment model, one component per file.
pub mod model;
/// Channels, flight records on one time base, maneuvers, writing records.
pub mod record;
/// Review of a run: Rerun recordings, the report and its plots.
pub mod review;
/// The integrated states and the pilot's controls.
pub mod state;
/// The synthetic flight-test generator.
pub mod synth;
/// Atmospheric turbulence: the Dryden field and its generator.
pub mod turbulence;
