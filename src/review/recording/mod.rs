//! Rerun recordings of fits, simulations and records.
//!
//! A fit's recording (`reports/<run>/fit.rrd`) holds, on the `flight_time`
//! timeline (the record's clock, s):
//!
//! | entity | what |
//! |---|---|
//! | `/responses/<channel>/<maneuver>/{flight,model_baseline,model_fitted}` | every output, display units |
//! | `/inputs/<control>/<maneuver>` | the pilot's inputs as recorded, in |
//! | `/residuals/<channel>/<maneuver>` | measured − fitted |
//! | `/world/model`, `/world/flight` | the fitted model's path with its attitude, and the recorded attitude on the same path, each with a simple body (`…/body`, `…/rotor`) |
//! | `/world/path` | the fitted model's path over the current maneuver |
//! | `/maneuvers` | a text entry at each maneuver's start |
//!
//! and on the `iteration` timeline (0 = the start), written while the fit runs
//! by [`FitProgress`]: `/fit/cost`, `/fit/coefficients/<name>` (file units) and
//! `/fit/change_percent/<name>`.  Static text documents hold the coefficient
//! table (`/fit/summary`) and the iterations (`/fit/iterations`).
//!
//! The default layout ([`fit_layout`], [`record_layout`]) is written into the
//! file before the recording, so that the viewer opens on it: a tab per
//! condition with each maneuver's defining output over its input, zoomed to its
//! window, then one view per output, the inputs, the residuals, and the 3-D view
//! beside the summary.  Every view shows data on the flight-time timeline the
//! time panel opens on (a view of the iteration timeline would carry an error
//! marker there), and `scripts/viewer-check.py` checks in the real viewer that
//! none is empty or in error.
//!
//! The recording goes to a temporary file beside its target and is renamed into
//! place when complete: a fit that fails leaves no recording behind.
//!
//! The files: [`ids`] (the application id, timelines, colors), [`sink`]
//! (where a recording goes, written atomically), [`layout`]
//! (the default blueprint), [`draw`] (series, styles, the helicopter's body),
//! one per product ([`fit`], [`front`], [`freq`], [`flight`]), and [`read`]
//! (a recording read back, for tests and checks).

pub mod draw;
pub mod fit;
pub mod flight;
pub mod freq;
pub mod front;
pub mod ids;
pub mod layout;
pub mod read;
pub mod sink;

pub use fit::{FIT_WORDS, FitProgress, LayoutWords, VALIDATION_WORDS, fit_layout, fit_layout_as, log_fit, log_fit_as};
pub use flight::{log_record, log_trajectory, record_layout};
pub use freq::{LOG_FREQ, freq_layout, log_freq};
pub use front::{FRONT_POINT, front_layout, log_front};
pub use ids::{APP_ID, BASELINE_RGB, FITTED_RGB, FLIGHT_TIME, ITERATION, MEASURED_RGB};
pub use layout::Layout;
pub use read::{EntityContents, RrdContents, read_rrd};
pub use sink::{Recording, Sinks};
