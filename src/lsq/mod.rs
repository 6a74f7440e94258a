//! The least-squares engine: weighted least squares in bounded parameters,
//! knowing nothing of the aircraft or the record.
//!
//! A problem ([`LeastSquaresProblem`]) gives residuals, sensitivities held by
//! blocks of rows ([`jacobian::BlockJacobian`]) and bounds; the bounded
//! Levenberg-Marquardt [`BoundedLm`] solves it through argmin's executor
//! ([`solve`]), weighing the rows with a [`NoiseModel`] it may relax by maximum
//! likelihood.  Beside it: the observers of its iterations, the profile of a
//! run by phase, tests of significance and the colored-residual smoother.

pub mod colored;
pub mod error;
pub mod jacobian;
pub mod noise;
pub mod observe;
pub mod profile;
pub mod significance;
pub mod solve;
pub mod solver;

pub use error::SolveError;
pub use jacobian::{BlockJacobian, Difference};
pub use noise::NoiseModel;
pub use solve::{Solved, solve_with, solve_with_profile};
pub use solver::{BoundedLm, LeastSquaresProblem, LmState, Outcome};
