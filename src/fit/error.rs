//! The errors of a fit, at the bottom of the fit's layers: every estimator,
//! the statistics and the run return them.

use thiserror::Error;

use super::spec::SpecError;
use crate::coeffs::CoeffError;
use crate::dynamics::gust_filter::GainError;
use crate::dynamics::maneuver::ManeuverError;
use crate::dynamics::sim::SimError;
use crate::system::Fault;

/// Errors of a fit.  A fit that fails leaves nothing written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FitError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Coefficient(#[from] CoeffError),
    #[error(
        "no maneuver of {record} is selected for the fit (a time-domain fit takes steps, doublets, 3-2-1-1s and \
         other pulses; frequency sweeps are analysed by `uh1h-fit freq`)"
    )]
    NoManeuvers { record: String },
    #[error(
        "{record}: a trade-off front needs hover and forward-flight maneuvers; the fit's maneuvers are {found} only"
    )]
    OneCondition { record: String, found: String },
    #[error("no maneuvers found in {record} (see `uh1h-fit inspect`)")]
    NoManeuversFound { record: String },
    #[error("applying the record's loading")]
    Loading(#[from] crate::coeffs::loading::LoadingError),
    #[error("none of the fit's outputs ({outputs}) is in {record}")]
    NoOutputs { outputs: String, record: String },
    #[error(transparent)]
    Maneuver(#[from] ManeuverError),
    #[error(transparent)]
    Frequency(#[from] crate::freq::sweep::FreqError),
    #[error("maneuver `{maneuver}`: the filter-error method's steady-state filter")]
    FilterGain {
        maneuver: String,
        #[source]
        source: GainError,
    },
    /// A combination of options or inputs this fit does not take.
    #[error("{what}: {detail}")]
    Refused { what: String, detail: String },
    #[error("maneuver `{maneuver}`: the model cannot be trimmed at its condition")]
    Trim {
        maneuver: String,
        #[source]
        source: Fault,
    },
    #[error("maneuver `{maneuver}`: the simulation failed")]
    Simulation {
        maneuver: String,
        #[source]
        source: SimError,
    },
    #[error("the model cannot be built")]
    Model(#[source] Fault),
    #[error("the fit failed")]
    Solver(#[source] Box<dyn std::error::Error + Send + Sync>),
    #[error(transparent)]
    Interrupted(#[from] crate::interrupt::Interrupted),
}

impl FitError {
    /// What failed, with its causes on one line, where the error says the
    /// model cannot fly a maneuver at these coefficients (its trim, its
    /// simulation or the model itself fails): a verdict on the coefficients,
    /// not a failure of the fit.  `None` for any other error.
    pub fn unflown(&self) -> Option<String> {
        match self {
            FitError::Trim { .. } | FitError::Simulation { .. } | FitError::Model(_) => {
                Some(crate::io::error_chain(self))
            }
            _ => None,
        }
    }
}

impl From<crate::lsq::SolveError> for FitError {
    fn from(e: crate::lsq::SolveError) -> Self {
        match e {
            crate::lsq::SolveError::Interrupted(i) => FitError::Interrupted(i),
            crate::lsq::SolveError::Solver(s) => FitError::Solver(s),
        }
    }
}
