//! Running the solver on a problem through argmin's executor: the last iterate,
//! how the run ended, its iterations and profile, stopping between iterations
//! on SIGINT or SIGTERM.

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Executor, State};
use nalgebra::DVector;

use super::error::SolveError;
use super::jacobian::BlockJacobian;
use super::profile::Profile;
use super::solver::{BoundedLm, LeastSquaresProblem, LmState, Outcome};

/// Stops the fit between iterations once SIGINT or SIGTERM has arrived.
pub struct StopOnSignal;

impl Observe<LmState> for StopOnSignal {
    fn observe_iter(&mut self, _state: &LmState, _kv: &argmin::core::KV) -> Result<(), argmin::core::Error> {
        crate::interrupt::check().map_err(|i| SolveError::Interrupted(i).into())
    }
}

/// Run `solver` on `problem` from `theta` for at most `max_iters` iterations,
/// stopping on a signal: the last iterate, how the run ended, the iterations.
pub fn solve_with<P>(
    problem: P,
    solver: BoundedLm,
    theta: &DVector<f64>,
    max_iters: u64,
) -> Result<(DVector<f64>, Outcome, u64), P::Error>
where
    P: LeastSquaresProblem,
    P::Error: From<SolveError>,
{
    let s = solve_with_profile(problem, solver, theta, max_iters, &mut Profile::new())?;
    Ok((s.theta, s.outcome, s.iterations))
}

/// How a solve ended: the last iterate, how the run ended, its iterations,
/// and the sensitivities it ended with where they describe that iterate.
pub struct Solved {
    pub theta: DVector<f64>,
    pub outcome: Outcome,
    pub iterations: u64,
    pub carried: Option<BlockJacobian>,
}

/// [`solve_with`], the solver's profile added to `profile`.
pub fn solve_with_profile<P>(
    problem: P,
    solver: BoundedLm,
    theta: &DVector<f64>,
    max_iters: u64,
    profile: &mut Profile,
) -> Result<Solved, P::Error>
where
    P: LeastSquaresProblem,
    P::Error: From<SolveError>,
{
    let res = Executor::new(problem, solver)
        .configure(|s: LmState| s.param(theta.clone()).max_iters(max_iters))
        .add_observer(StopOnSignal, ObserverMode::Always)
        .run()
        .map_err(problem_error::<P::Error>)?;
    let iterations = res.state().get_iter();
    let theta = res.state().get_param().cloned().unwrap_or_else(|| theta.clone());
    profile.extend(&res.solver().profile);
    // (the sensitivities the run ended with, where they describe its last iterate)
    let carried = res.solver().carried().filter(|(_, at)| **at == theta).map(|(j, _)| j.clone());
    Ok(Solved { theta, outcome: res.solver().outcome(), iterations, carried })
}

/// An error out of argmin's executor as the problem's own: the problem's
/// (passed through argmin), a stop on a signal, or the solver's.
pub fn problem_error<E>(e: argmin::core::Error) -> E
where
    E: std::error::Error + From<SolveError> + Send + Sync + 'static,
{
    match e.downcast::<E>() {
        Ok(own) => own,
        Err(e) => match e.downcast::<SolveError>() {
            Ok(s) => s.into(),
            Err(e) => SolveError::Solver(e.into()).into(),
        },
    }
}
