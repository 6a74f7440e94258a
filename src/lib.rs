#![doc = include_str!("../README.md")]
//!
//! # Layers
//!
//! Each module names only itself and the modules of the layers below it, and
//! no files form a circle (`scripts/layers.py` checks both, in CI):
//!
//! 1. [`io`], [`json`], [`state`], [`frames`], [`interrupt`], [`rng`], [`text`]: atomic
//!    files and hashes; the atoms of the `--json` views; the states and controls; attitude representations;
//!    SIGINT and SIGTERM as a request to stop at the next safe point; a
//!    deterministic random source; number formatting;
//! 2. [`coeffs`], [`lsq`]: coefficient sets, the aircraft's loading, a fit's
//!    provenance; the least-squares engine (bounded Levenberg-Marquardt over
//!    block sensitivities, the noise weights, tests of significance);
//! 3. [`model`], [`system`]: the TM-73254 force-and-moment model; the model
//!    interface, what an estimator needs of any model (its dynamics, its
//!    parameter sets, its trim and where its flights start);
//! 4. [`record`]: channels, flight records, maneuvers, writing records;
//! 5. [`turbulence`]: the Dryden field and its generator;
//! 6. [`dynamics`], [`compat`]: integration, simulation and the variational
//!    sensitivities of any model, linearisation, the gust filter, the UH-1H's
//!    trim, a maneuver prepared for flying; the data compatibility check, from
//!    the record's kinematics alone;
//! 7. [`tm73254`]: the TM-73254 UH-1H as the estimators see it (its
//!    dynamics, its coefficient sets, its trim, its lags' history);
//! 8. [`ingest`]: reading records; [`synth`]: the synthetic flight test;
//! 9. [`freq`]: frequency responses of sampled signals and of a record's sweeps;
//! 10. [`fit`]: the estimators (output error, filter error, both domains,
//!     frequency domain) and one fit's statistics and result;
//! 11. [`linear`]: models the user writes (linear derivative models and
//!     transfer functions from a model file), with the fit their file asks for;
//! 12. [`study`]: analyses made of many fits (the score test, the schedule and
//!     structure searches, the trade-off front, the proof of match);
//! 13. [`review`], [`acceptance`]: recordings and reports; known-good sets;
//! 14. [`batch`]: fleets and Monte Carlo studies, sharded onto a scheduler;
//! 15. [`verbs`]: the verbs (`fit`, `freq`, `validate`, `sim`) as library
//!     calls, from a request to what was found and written: what the CLI and
//!     the Python package share.
//!
//! The binary (`src/main.rs`, `src/cli/`) sits above them all, one file or
//! folder per verb.

/// Known-good coefficient sets: acceptance and regression checks.
pub mod acceptance;
/// Batches of fits (fleets, Monte Carlo) sharded onto Slurm or Kubernetes.
pub mod batch;
/// Coefficient sets: strict TOML loading, dotted names, writing; the loading.
pub mod coeffs;
/// The data compatibility check: each channel's errors from the kinematics.
pub mod compat;
/// Integration, simulation, trim and linearisation.
pub mod dynamics;
/// The estimators and what one fit says about itself.
pub mod fit;
/// Attitude as ZYX Euler angles and as a unit quaternion.
pub mod frames;
/// Frequency responses from time histories (composite windows, coherence).
pub mod freq;
/// Reading flight records (MCAP, CSV, ROS 2) onto one time base.
pub mod ingest;
/// SIGINT and SIGTERM as a request to stop at the next safe point.
pub mod interrupt;
/// Atomic file output, hashes, timestamps.
pub mod io;
/// The atoms of every `--json` view: numbers that may be null, named maps, schemas.
pub mod json;
/// Models the user writes: derivative models and equivalent systems from a model file.
pub mod linear;
/// The least-squares engine: bounded Levenberg-Marquardt, noise weights, significance.
pub mod lsq;
/// The TM-73254 force-and-moment model, one component per file.
pub mod model;
/// Channels, flight records on one time base, maneuvers, writing records.
pub mod record;
/// Review of a run: Rerun recordings, the report and its plots.
pub mod review;
/// A small deterministic random source (xoshiro256**).
pub mod rng;
/// The integrated states and the pilot's controls.
pub mod state;
/// Studies made of many fits: searches, the trade-off front, proof of match.
pub mod study;
/// The synthetic flight-test generator.
pub mod synth;
/// The model interface: what an estimator needs of a model.
pub mod system;
/// Numbers as tables and summaries print them.
pub mod text;
/// The TM-73254 UH-1H as the estimators identify it.
pub mod tm73254;
/// Atmospheric turbulence: the Dryden field and its generator.
pub mod turbulence;
/// The verbs as library calls, shared by the CLI and the Python package.
pub mod verbs;
