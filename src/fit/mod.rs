//! The estimators: model coefficients estimated over all maneuvers of a
//! record at once (hover and forward flight share one set of coefficients),
//! and what one fit says about itself.
//!
//! The estimators are sibling problems of the least-squares engine
//! ([`crate::lsq`]):
//! - [`problem::OutputErrorProblem`], output error in the time domain;
//! - [`input_noise::InputNoiseProblem`], output error whose bounds take in the
//!   measured controls' noise (the default), which wraps it;
//! - [`filter::FilterErrorProblem`], the filter-error method, which wraps it;
//! - [`joint::JointProblem`], the fit in both domains, which wraps it with the
//!   sweeps' frequency-response rows;
//! - [`frequency::FrequencyProblem`], the fit of the sweeps' responses alone.
//!
//! [`run`] prepares a time-domain estimator's problem ([`estimator::Estimator`]),
//! looks for coefficients the record cannot see (and by default fixes them),
//! iterates, and computes the [`stats`] and the per maneuver and channel metrics
//! of the [`FitResult`].

pub mod conditions;
pub mod error;
pub mod estimates;
pub mod estimator;
pub mod filter;
pub mod frequency;
pub mod input_noise;
pub mod joint;
pub mod json;
pub mod params;
pub mod part60;
pub mod problem;
pub mod result;
pub mod run;
pub mod scale_effect;
pub mod sensitivity;
pub mod spec;
pub mod stats;
pub mod summary;

pub use error::FitError;
pub use estimator::Estimator;
pub use filter::FilterErrorProblem;
pub use joint::JointProblem;
pub use params::{Param, ParamKind};
pub use problem::OutputErrorProblem;
pub use result::{FitResult, ParamStatus};
pub use run::{Setup, coefficient_values, likelihood_of, run, run_both, run_warm, select, setup, windows};
pub use spec::{FitSpec, SpecError};
