//! Running the solver on a problem through argmin's executor: the last iterate,
//! how the run ended, its iterations and profile, stopping between iterations
//! on SIGINT or SIGTERM.

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Executor, State};
use nalgebra::DVector;

use super::error::FitError;
use super::jacobian::BlockJacobian;
use super::profile::Profile;
use super::solver::{BoundedLm, LeastSquaresProblem, LmState, Outcome};

/// Stops the fit between iterations once SIGINT or SIGTERM has arrived.
pub struct StopOnSignal;

impl Observe<LmState> for StopOnSignal {
    fn observe_iter(&mut self, _state: &LmState, _kv: &argmin::core::KV) -> Result<(), argmin::core::Error> {
        crate::interrupt::check().map_err(|i| FitError::Interrupted(i).into())
    }
}

/// Run `solver` on `problem` from `theta` for at most `max_iters` iterations,
/// stopping on a signal: the last iterate, how the run ended, the iterations.
pub fn solve_with<P: LeastSquaresProblem<Error = FitError>>(
    problem: P,
    solver: BoundedLm,
    theta: &DVector<f64>,
    max_iters: u64,
) -> Result<(DVector<f64>, Outcome, u64), FitError> {
    let (theta, outcome, iterations, _) = solve_with_profile(problem, solver, theta, max_iters, &mut Profile::new())?;
    Ok((theta, outcome, iterations))
}

/// [`solve_with`], the solver's profile added to `profile`.
pub fn solve_with_profile<P: LeastSquaresProblem<Error = FitError>>(
    problem: P,
    solver: BoundedLm,
    theta: &DVector<f64>,
    max_iters: u64,
    profile: &mut Profile,
) -> Result<(DVector<f64>, Outcome, u64, Option<BlockJacobian>), FitError> {
    let res = Executor::new(problem, solver)
        .configure(|s: LmState| s.param(theta.clone()).max_iters(max_iters))
        .add_observer(StopOnSignal, ObserverMode::Always)
        .run()
        .map_err(|e| match e.downcast::<FitError>() {
            Ok(fe) => fe,
            Err(e) => FitError::Solver(e.into()),
        })?;
    let iterations = res.state().get_iter();
    let theta = res.state().get_param().cloned().unwrap_or_else(|| theta.clone());
    profile.extend(&res.solver().profile);
    // (the sensitivities the run ended with, where they describe its last iterate)
    let carried = res.solver().carried().filter(|(_, at)| **at == theta).map(|(j, _)| j.clone());
    Ok((theta, res.solver().outcome(), iterations, carried))
}
