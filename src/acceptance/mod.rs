//! Known-good coefficient sets and their regression checks (`uh1h-fit accept`,
//! `uh1h-fit check`).
//!
//! A set in `fits/` that has been reviewed and signed off carries an
//! `[acceptance]` table that says what it was accepted against and what it must
//! keep:
//!
//! * `kind = "record"`: a fitted set, accepted against the flight record it was
//!   fitted to (path and SHA-256, ingest rate and channel map), with the fit spec's
//!   text, the nuisance parameters of the fit (initial-condition and control
//!   offsets, biases), and per maneuver and channel the RMS error, Theil
//!   coefficient and Part 60 verdicts at acceptance;
//! * `kind = "check_values"`: the report's baseline, accepted against the check
//!   values of spec §14 (trims at hover and 60 kt, step-response peaks), each with
//!   the tolerance the spec's printed digits allow.
//!
//! Both kinds carry the model version they were accepted with
//! ([`crate::model::MODEL_VERSION`]), their tolerances, and a golden trace of the
//! model's responses (`fits/golden/<set>-<hash>.trace.csv`, [`golden`]).
//!
//! [`check`] re-trims and re-flies a set and compares: a metric may not get worse
//! than its tolerance allows (`rms <= accepted * (1 + rms_relative)`,
//! `theil <= accepted + theil_absolute`), a Part 60 test that passed must still
//! pass, every golden sample must stay within `trace_fraction` of its channel's
//! excursion, and a check value within its tolerance.  A record that is missing or
//! changed, a set that cannot be read, and a set accepted under another model
//! version are reported as such ([`SetStatus::CannotCheck`]), not as metric
//! failures.

pub mod accept;
pub mod check;
pub mod check_values;
pub mod golden;
pub mod json;
pub mod record;
pub mod table;

pub use accept::{Accepted, accept};
pub use check::{SetCheck, SetStatus, check, sets_in};
pub use table::{
    AcceptOptions, Acceptance, AcceptanceError, AcceptedValue, CheckRow, GoldenRef, Kind, ManeuverMetrics, RecordRef,
    TableRule, Tolerances, coefficients_sha256,
};
