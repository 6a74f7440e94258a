#![doc = include_str!("../README.md")]

/// Known-good coefficient sets: acceptance and regression checks.
pub mod acceptance;
/// Benchmarks behind `uh1h-fit bench`.
pub mod bench;
/// Flight-record channels, units and the one SI/English conversion.
pub mod channels;
/// Coefficient sets: strict TOML loading, dotted names, writing.
pub mod coeffs;
/// Writing records in the convention (MCAP, CSV).
pub mod export;
/// The fit: output-error estimation with its statistics.
pub mod fit;
/// Reading flight records (MCAP, CSV, ROS 2) onto one time base.
pub mod ingest;
/// Fixed-step integrators.
pub mod integrate;
/// Atomic file output, hashes, timestamps.
pub mod io;
/// Linearisation, stability derivatives and modes about a trim.
pub mod linearize;
/// Gross weight and c.g. applied to a coefficient set.
pub mod loading;
/// Maneuver detection in a flight record.
pub mod maneuver;
/// The TM-73254 force-and-moment model, one component per file.
pub mod model;
/// A flight record on one time base, in model units.
pub mod record;
/// Review of a run: Rerun recordings, the report and its plots.
pub mod review;
/// Simulation of input time histories through the model.
pub mod sim;
/// The 18 states and the pilot's controls.
pub mod state;
/// The synthetic flight-test generator.
pub mod synth;
/// Trim at a flight condition.
pub mod trim;
