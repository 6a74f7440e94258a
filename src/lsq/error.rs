//! The errors of running the solver, below every problem's own: a stop on a
//! signal, and a failure of the solver itself.

use thiserror::Error;

/// Why a solve ended without an iterate of its problem's own making.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SolveError {
    #[error(transparent)]
    Interrupted(#[from] crate::interrupt::Interrupted),
    #[error("the solver failed")]
    Solver(#[source] Box<dyn std::error::Error + Send + Sync>),
}
