//! The recordings' identity, below every other file of the folder: the
//! application id, the timelines, the colors of flight and model.

/// The application id of every recording of the tool (a blueprint saved from
/// the viewer applies to all of them).
pub const APP_ID: &str = "uh1h-fit";
/// The record's clock, s.
pub const FLIGHT_TIME: &str = "flight_time";
/// Fit iterations, 0 = the starting point.
pub const ITERATION: &str = "iteration";

/// Colors: measured (light gray), baseline model (orange), fitted model (blue).
pub const MEASURED_RGB: [u8; 3] = [200, 200, 200];
pub const BASELINE_RGB: [u8; 3] = [240, 140, 40];
pub const FITTED_RGB: [u8; 3] = [70, 150, 255];
