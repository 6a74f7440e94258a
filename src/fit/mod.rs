//! The fit: estimation of model coefficients over all maneuvers of a record at
//! once (hover and forward flight share one set of coefficients).
//!
//! The estimators are sibling problems of one solver
//! ([`solver::LeastSquaresProblem`], the bounded Levenberg-Marquardt
//! [`solver::BoundedLm`]):
//! - [`problem::OutputErrorProblem`], output error in the time domain;
//! - [`input_noise::InputNoiseProblem`], output error whose bounds take in the
//!   measured controls' noise (the default), which wraps it;
//! - [`filter::FilterErrorProblem`], the filter-error method, which wraps it;
//! - [`joint::JointProblem`], the fit in both domains, which wraps it with the
//!   sweeps' frequency-response rows;
//! - [`frequency::FrequencyProblem`], the fit of the sweeps' responses alone;
//! - [`pareto`]'s trade-off problem, which wraps output error.
//!
//! [`run`] prepares a time-domain estimator's problem ([`estimator::Estimator`]),
//! looks for coefficients the record cannot see (and by default fixes them),
//! iterates, and computes the [`stats`] and the per maneuver and channel metrics
//! of the [`FitResult`].
//!
//! The files' layers, each naming only those before it in this list (see
//! `docs/layout.md`): `spec/`, `noise`, `profile`, `part60`, `significance`;
//! `error`; `jacobian`; `solver`, `observe`, `solve`; `params`; `problem`,
//! `sensitivity`; `summary`, `estimator`; `stats`, `conditions`, `scale_effect`; `compat/`,
//! `filter/`, `frequency`, `joint`, `input_noise`; `result`; `run`; `score`; `validate`;
//! `schedule_search`, `pareto`.

pub mod compat;
pub mod conditions;
pub mod error;
pub mod estimator;
pub mod filter;
pub mod frequency;
pub mod input_noise;
pub mod jacobian;
pub mod joint;
pub mod noise;
pub mod observe;
pub mod params;
pub mod pareto;
pub mod part60;
pub mod problem;
pub mod profile;
pub mod result;
pub mod run;
pub mod scale_effect;
pub mod schedule_search;
pub mod score;
pub mod sensitivity;
pub mod significance;
pub mod solve;
pub mod solver;
pub mod spec;
pub mod stats;
pub mod structure_search;
pub mod summary;
pub mod validate;

pub use error::FitError;
pub use estimator::Estimator;
pub use filter::FilterErrorProblem;
pub use jacobian::Difference;
pub use joint::JointProblem;
pub use noise::NoiseModel;
pub use params::{Param, ParamKind};
pub use problem::OutputErrorProblem;
pub use result::{FitResult, ParamStatus};
pub use run::{Setup, coefficient_values, likelihood_of, run, run_both, run_warm, select, setup, windows};
pub use solve::{solve_with, solve_with_profile};
pub use solver::{BoundedLm, LeastSquaresProblem, LmState, Outcome};
pub use spec::{FitSpec, SpecError};
