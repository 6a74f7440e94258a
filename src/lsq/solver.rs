//! A bounded Levenberg-Marquardt solver for argmin, with step halving and the
//! maximum-likelihood relaxation of the measurement-noise weights.
//!
//! It works on any [`LeastSquaresProblem`]: residuals, block sensitivities and
//! bounds; the noise weights are a [`NoiseModel`] the caller hands it.  Each
//! iteration:
//! 1. (maximum likelihood, as an outer loop) once an iteration lowers the cost by
//!    less than `tol_relax` with a step below `relax_step` standard errors, the noise variance of every output channel is
//!    re-estimated from the residuals, R_c = mean(r_c²), and the rows of channel c
//!    are weighted by 1/sqrt(R_c) (the relaxation of SIDPAC and FVSysID);
//! 2. the sensitivities J = dy/dθ are computed (forward), or, if asked for (off by
//!    default), carried over a short accepted step by Schubert's sparse Broyden
//!    (secant) update: for up to
//!    `max_jacobian_age` iterations and `max_jacobian_drift` standard errors of
//!    summed steps.  A step that fails on carried sensitivities is tried again
//!    from the same iterate on fresh ones, and convergence passed on
//!    sensitivities carried further than `tol_step` is judged again on fresh
//!    ones, so that a stall and convergence are judged as without the update;
//! 3. parameters at a bound whose gradient pushes outward are held (active set),
//!    and so are those whose information is below ε of the largest (in their
//!    scales): rounding noise, not signal;
//! 4. the damped normal equations (JᵀWJ + λ·diag(JᵀWJ)) δ = JᵀWr are solved;
//! 5. the step is halved (up to 6 times) until the cost falls; if it never does,
//!    λ grows tenfold and the step is solved again (up to 4 times);
//! 6. convergence is declared when the relative cost change is below `tol_cost`,
//!    every step-tested parameter (the model's coefficients and delays) moved less
//!    than `tol_step` of its standard error (from the pseudo-inverse of H, so that
//!    drift along a direction the record cannot see does not hold the fit up), and
//!    the noise variances changed less than 5 % (all three at once); or when no
//!    step lowers the cost and the undamped Gauss-Newton step predicts neither a
//!    decrease nor a move beyond those tolerances (the minimum to working
//!    precision).  No step with a promise of one is a stall, not convergence.
//!
//! The cost of different iterations is weighted differently (the weights are
//! re-estimated), so the result is the last iterate, not argmin's "best".  How the
//! run ended is a typed [`Outcome`].

use argmin::core::{Error, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus};
use nalgebra::{DMatrix, DVector};

use super::jacobian::{BlockJacobian, Difference, spd_inverse_diagonal, spd_solve};
use super::noise::NoiseModel;
use super::profile::{Profile, Stopwatch};

/// The argmin state of the fit: parameters, residuals and the last Jacobian.
pub type LmState = IterState<DVector<f64>, (), BlockJacobian, (), DVector<f64>, f64>;

/// What the solver needs of a problem: weighted least squares in bounded
/// parameters, with sensitivities held by blocks of rows.
pub trait LeastSquaresProblem {
    type Error: std::error::Error + Send + Sync + 'static;

    /// Lower and upper bounds of every parameter.
    fn bounds(&self) -> (DVector<f64>, DVector<f64>);
    /// Typical magnitude of every parameter (for relative tolerances).
    fn scales(&self) -> DVector<f64>;
    /// The parameters whose steps the convergence test judges (the others may
    /// drift along a valley of no consequence).
    fn step_tested(&self) -> Vec<bool>;
    /// The residuals z − y(θ).
    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, Self::Error>;
    /// The sensitivities of the predictions, dy/dθ = −∂r/∂θ.
    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, Self::Error>;
    /// The parameters whose sensitivities are exact and constant (a bias moves its
    /// channel one for one): a secant update leaves them alone.
    fn exact_params(&self) -> Vec<bool> {
        vec![false; self.scales().len()]
    }
    /// Simulations run so far (for the profile; 0 if not counted).
    fn simulations(&self) -> u64 {
        0
    }
}

/// A borrowed problem is a problem (argmin's executor owns what it solves).
impl<T: LeastSquaresProblem + ?Sized> LeastSquaresProblem for &T {
    type Error = T::Error;
    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        (**self).bounds()
    }
    fn scales(&self) -> DVector<f64> {
        (**self).scales()
    }
    fn step_tested(&self) -> Vec<bool> {
        (**self).step_tested()
    }
    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, Self::Error> {
        (**self).residuals(theta)
    }
    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, Self::Error> {
        (**self).sensitivities(theta, difference)
    }
    fn exact_params(&self) -> Vec<bool> {
        (**self).exact_params()
    }
    fn simulations(&self) -> u64 {
        (**self).simulations()
    }
}

/// Convergence tests and limits.
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// The weights are re-estimated when an iteration lowers the cost by less than
    /// this, with a step below `relax_step` standard errors.
    pub tol_relax: f64,
    pub relax_step: f64,
    pub tol_cost: f64,
    pub tol_step: f64,
    pub tol_weights: f64,
    pub max_halvings: usize,
    pub max_lambda_increases: usize,
    /// Iterations that may reuse secant-updated sensitivities before fresh ones
    /// (0: fresh sensitivities every iteration, the default).  Measured on the
    /// sample record's fits, carrying them saves simulations in the descent but
    /// slows the end, where the maximum-likelihood relaxation alternates small
    /// steps with new weights and secant updates converge only linearly: the
    /// default fit took 12 iterations for 10 (3.25 s for 3.67 s), a three-
    /// coefficient fit 25 (the limit) for 17.  Worth it where a simulation costs
    /// far more than the normal equations.
    pub max_jacobian_age: usize,
    /// ... and the summed steps, in standard errors, they may be carried over.
    pub max_jacobian_drift: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            tol_relax: 1e-3,
            relax_step: 1.0,
            tol_cost: 1e-4,
            tol_step: 0.1,
            tol_weights: 0.05,
            max_halvings: 6,
            max_lambda_increases: 4,
            max_jacobian_age: 0,
            max_jacobian_drift: 2.0,
        }
    }
}

/// How a run of the solver ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The cost change, the steps and the weights all passed their tests (or no
    /// step lowers the cost any more where the Gauss-Newton model predicts none
    /// worth taking: the minimum to working precision).
    Converged,
    /// No step lowers the cost although the Gauss-Newton model predicts one that
    /// would: the sensitivities do not describe the residuals there.
    Stalled,
    /// The iteration limit came first.
    IterationLimit,
    /// The damping grew without bound.
    Diverged,
}

impl Outcome {
    /// True for a run that reached a minimum.
    pub fn converged(self) -> bool {
        self == Outcome::Converged
    }

    /// The outcome in words.
    pub fn text(self) -> &'static str {
        match self {
            Outcome::Converged => "Solver converged",
            Outcome::Stalled => "stalled: no step lowers the cost although the sensitivities promise one",
            Outcome::IterationLimit => "Maximum number of iterations reached",
            Outcome::Diverged => "damping grew without bound: the fit diverged",
        }
    }
}

/// The solver.
#[derive(Debug, Clone)]
pub struct BoundedLm {
    pub lambda: f64,
    pub tol: Tolerances,
    /// The noise weights (re-estimated when maximum likelihood, else fixed).
    pub noise: NoiseModel,
    lower: DVector<f64>,
    upper: DVector<f64>,
    scale: DVector<f64>,
    step_tested: Vec<bool>,
    exact: Vec<bool>,
    outcome: Option<Outcome>,
    /// The sensitivities at the current iterate, fresh or secant-updated, with
    /// their age (secant updates since the last fresh computation) and the
    /// iterate they describe.
    jacobian: Option<Carried>,
    /// Where the time went, by phase.
    pub profile: Profile,
}

impl BoundedLm {
    pub fn new<P: LeastSquaresProblem>(problem: &P, noise: NoiseModel) -> Self {
        let (lower, upper) = problem.bounds();
        Self {
            lambda: 1e-3,
            tol: Tolerances::default(),
            noise,
            lower,
            upper,
            scale: problem.scales(),
            step_tested: problem.step_tested(),
            exact: problem.exact_params(),
            outcome: None,
            jacobian: None,
            profile: Profile::new(),
        }
    }

    /// Start from sensitivities already computed (fresh) at the starting point
    /// `theta`, as the screening before a fit computes them.
    pub fn with_jacobian(mut self, jacobian: BlockJacobian, theta: DVector<f64>) -> Self {
        self.jacobian = Some(Carried { jacobian, age: 0, at: theta, drift_se: 0.0 });
        self
    }

    /// The sensitivities the run ended with and the iterate they describe (fresh
    /// or secant-updated), if it kept any.
    pub fn carried(&self) -> Option<(&BlockJacobian, &DVector<f64>)> {
        self.jacobian.as_ref().map(|c| (&c.jacobian, &c.at))
    }

    /// How the finished run ended.  The solver decides every end but one: argmin's
    /// own stop at the iteration limit (no target cost, time limit or interrupt
    /// handler is configured).
    pub fn outcome(&self) -> Outcome {
        self.outcome.unwrap_or(Outcome::IterationLimit)
    }

    fn clamp(&self, theta: &DVector<f64>) -> DVector<f64> {
        theta.zip_zip_map(&self.lower, &self.upper, |x, l, u| x.clamp(l, u))
    }
}

/// Sensitivities carried from one iteration to the next.
#[derive(Debug, Clone)]
struct Carried {
    jacobian: BlockJacobian,
    /// Secant updates since they were computed (0: fresh).
    age: usize,
    /// The iterate they describe.
    at: DVector<f64>,
    /// The steps since they were computed, summed, in standard errors (the
    /// largest of the step-tested parameters').
    drift_se: f64,
}

/// Solve the damped normal equations for the free parameters; returns the step.
fn damped_step(h: &DMatrix<f64>, g: &DVector<f64>, free: &[usize], lambda: f64, n: usize) -> Option<DVector<f64>> {
    let k = free.len();
    let mut a = DMatrix::zeros(k, k);
    let mut b = DVector::zeros(k);
    for (ii, &i) in free.iter().enumerate() {
        b[ii] = -g[i];
        for (jj, &j) in free.iter().enumerate() {
            a[(ii, jj)] = h[(i, j)];
        }
        let d = h[(i, i)].max(1e-300);
        a[(ii, ii)] += lambda * d;
    }
    let x = spd_solve(&a, &b)?;
    let mut step = DVector::zeros(n);
    for (ii, &i) in free.iter().enumerate() {
        step[i] = x[ii];
    }
    Some(step)
}

impl<P: LeastSquaresProblem> Solver<P, LmState> for BoundedLm {
    fn name(&self) -> &str {
        "bounded Levenberg-Marquardt (ML noise relaxation)"
    }

    fn init(&mut self, problem: &mut Problem<P>, state: LmState) -> Result<(LmState, Option<KV>), Error> {
        let theta = state.get_param().cloned().ok_or_else(|| Error::msg("the fit needs a starting point"))?;
        let theta = self.clamp(&theta);
        let sims = |p: &Problem<P>| p.problem.as_ref().map_or(0, |p| p.simulations());
        let watch = Stopwatch::start(sims(problem));
        let r = problem.problem("simulation_sweeps", |p| p.residuals(&theta).map_err(Error::from))?;
        self.profile.add("steps", watch.stop(sims(problem)));
        if self.noise.ml {
            self.noise.estimate(&r);
        }
        let cost = self.noise.cost(&r);
        Ok((state.param(theta).residuals(r).cost(cost), Some(argmin::kv!("lambda" => self.lambda;))))
    }

    // Long: One Levenberg-Marquardt iteration: the step, its test, the damping's update and the convergence tests share the state.
    #[allow(clippy::too_many_lines)]
    fn next_iter(&mut self, problem: &mut Problem<P>, mut state: LmState) -> Result<(LmState, Option<KV>), Error> {
        let theta = state.take_param().ok_or_else(|| Error::msg("no parameters in the fit state"))?;
        let mut r = state.take_residuals().ok_or_else(|| Error::msg("no residuals in the fit state"))?;
        let cost = self.noise.cost(&r);
        let sims = |p: &Problem<P>| p.problem.as_ref().map_or(0, |p| p.simulations());
        // Fresh sensitivities, or those carried to this iterate by secant updates.
        let (mut jac, age, drift_se) = match self.jacobian.take() {
            Some(c) if c.at == theta => (c.jacobian, c.age, c.drift_se),
            _ => {
                let watch = Stopwatch::start(sims(problem));
                let j = problem
                    .problem("jacobians", |p| p.sensitivities(&theta, Difference::Forward).map_err(Error::from))?;
                self.profile.add("sensitivities", watch.stop(sims(problem)));
                (j, 0, 0.0)
            }
        };
        let fresh = age == 0;
        // The residuals' Jacobian is -J: gradient g = -JᵀW²r, Gauss-Newton H = JᵀW²J.
        let watch = Stopwatch::start(0);
        let w = self.noise.row_weights();
        let (h, b) = jac.normal_equations(&w, &r);
        self.profile.add("normal equations", watch.stop(0));
        let g = -b;
        let n = theta.len();
        // Active set: hold parameters at a bound that the gradient pushes outward.
        let eps = |i: usize| 1e-12 * self.scale[i].max(1e-300);
        let at_bound = |i: usize| {
            (theta[i] <= self.lower[i] + eps(i) && g[i] > 0.0) || (theta[i] >= self.upper[i] - eps(i) && g[i] < 0.0)
        };
        // A parameter whose information (in its scale) is below the normal
        // equations' precision, ε of the largest, is not moved: Marquardt's damping
        // is scale-free, so a column of rounding noise would otherwise take as
        // large a step as a column of signal.
        let info = |i: usize| h[(i, i)] * self.scale[i] * self.scale[i];
        let most = (0..n).map(info).filter(|v| v.is_finite()).fold(0.0, f64::max);
        let blind = |i: usize| info(i).is_nan() || info(i) <= f64::EPSILON * most;
        let free: Vec<usize> = (0..n).filter(|&i| !at_bound(i) && !blind(i)).collect();
        let held = (0..n).filter(|&i| at_bound(i)).count();
        let mut accepted = None;
        let mut halvings = 0;
        let lambda_before = self.lambda;
        let watch = Stopwatch::start(sims(problem));
        'lambda: for _ in 0..=self.tol.max_lambda_increases {
            let Some(step) = damped_step(&h, &g, &free, self.lambda, n) else {
                self.lambda *= 10.0;
                continue;
            };
            let mut alpha = 1.0;
            for k in 0..=self.tol.max_halvings {
                let trial = self.clamp(&(&theta + alpha * &step));
                // A trial the model cannot trim or fly is a failed step, not a failed fit.
                if let Ok(rt) = problem.problem("simulation_sweeps", |p| p.residuals(&trial).map_err(Error::from)) {
                    let ct = self.noise.cost(&rt);
                    if ct.is_finite() && ct < cost {
                        accepted = Some((trial, rt, ct));
                        halvings = k;
                        break 'lambda;
                    }
                }
                alpha *= 0.5;
            }
            self.lambda *= 10.0;
        }
        self.profile.add("steps", watch.stop(sims(problem)));
        let none_accepted = accepted.is_none();
        if none_accepted && !fresh {
            // Updated sensitivities that no longer point downhill: try again from
            // the same iterate with fresh ones and the damping it started with.
            self.lambda = lambda_before;
            let kv = argmin::kv!(
                "lambda" => self.lambda;
                "halvings" => halvings as u64;
                "held_at_bounds" => held as u64;
                "relative_cost_change" => 0.0;
                "max_relative_step" => 0.0;
                "weights_updated" => false;
                "fresh_sensitivities" => false;
            );
            return Ok((state.param(theta).residuals(r).cost(cost), Some(kv)));
        }
        // (the variances of the step-tested parameters alone)
        let var = spd_inverse_diagonal(&h, &self.step_tested);
        let sigma = |i: usize| if var[i] >= 0.0 { var[i].sqrt() } else { f64::NAN }.max(1e-300);
        // The largest step of a step-tested parameter, in standard errors.
        let step_in_sigmas = |d: &DVector<f64>| {
            (0..n).filter(|&i| self.step_tested[i]).map(|i| d[i].abs() / sigma(i)).fold(0.0, f64::max)
        };
        let (theta_new, rel_cost, max_step) = match accepted {
            Some((trial, rt, ct)) => {
                let rel = (cost - ct) / cost.max(1e-300);
                // The step test looks at the model's parameters (coefficients, delays):
                // nuisance parameters may drift along a valley of no consequence.
                let s = &trial - &theta;
                let step = step_in_sigmas(&s);
                self.lambda = (self.lambda / 3.0).max(1e-7);
                // Carry the sensitivities over a short step (a secant update):
                // a long one needs fresh sensitivities.
                let drift = drift_se + step;
                if age < self.tol.max_jacobian_age && drift <= self.tol.max_jacobian_drift {
                    // The predictions' change y(θ+s) − y(θ) = r(θ) − r(θ+s).
                    let watch = Stopwatch::start(0);
                    let dy = &r - &rt;
                    jac.secant_update(&s, &dy, &self.scale, &self.exact);
                    self.profile.add("secant update", watch.stop(0));
                    self.jacobian = Some(Carried { jacobian: jac, age: age + 1, at: trial.clone(), drift_se: drift });
                }
                r = rt;
                (trial, rel, step)
            }
            // No step lowers the cost: the minimum for these weights is reached.
            None => (theta, 0.0, 0.0),
        };
        // When no step lowers the cost, the Gauss-Newton model tells a minimum to
        // working precision (the decrease and the step it predicts are within the
        // convergence tests) from a stall (they are not: sensitivities that do not
        // describe the residuals, or a problem the model cannot fly near here).
        let at_minimum = none_accepted
            && damped_step(&h, &g, &free, 0.0, n).is_some_and(|d| {
                let predicted = -(g.dot(&d) + 0.5 * d.dot(&(&h * &d)));
                predicted <= self.tol.tol_cost * cost && step_in_sigmas(&d) < self.tol.tol_step
            });
        // Relaxation: the noise weights are re-estimated once the fit has settled for
        // the current ones (an outer loop), never in the middle of a descent.
        let settled = rel_cost < self.tol.tol_relax && max_step < self.tol.relax_step;
        let mut weight_change = f64::NAN;
        if self.noise.ml && settled {
            let watch = Stopwatch::start(0);
            weight_change = self.noise.estimate(&r);
            self.profile.add("noise update", watch.stop(0));
        }
        let weights_final = !self.noise.ml || weight_change < self.tol.tol_weights;
        // Converged: the step and the cost change are negligible (or the cost no longer
        // moves at all) with weights that no longer change.
        let converged = settled
            && weights_final
            && ((!none_accepted && rel_cost < self.tol.tol_cost && max_step < self.tol.tol_step)
                || (!none_accepted && rel_cost < 1e-9)
                || at_minimum);
        let cost_now = self.noise.cost(&r);
        let mut kv = argmin::kv!(
            "lambda" => self.lambda;
            "halvings" => halvings as u64;
            "held_at_bounds" => held as u64;
            "relative_cost_change" => rel_cost;
            "max_relative_step" => max_step;
            "weights_updated" => weight_change.is_finite();
        );
        if weight_change.is_finite() {
            kv.insert("weight_change", weight_change.into());
        }
        kv.insert("fresh_sensitivities", fresh.into());
        let state = state.param(theta_new).residuals(r).cost(cost_now);
        let state = if converged && drift_se > self.tol.tol_step {
            // Judged on updated sensitivities: judge again on fresh ones.
            self.jacobian = None;
            state
        } else if converged {
            self.outcome = Some(Outcome::Converged);
            state.terminate_with(TerminationReason::SolverConverged)
        } else if none_accepted && weights_final {
            self.outcome = Some(Outcome::Stalled);
            state.terminate_with(TerminationReason::SolverExit(Outcome::Stalled.text().into()))
        } else {
            state
        };
        Ok((state, Some(kv)))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        if self.lambda > 1e12 {
            self.outcome = Some(Outcome::Diverged);
            TerminationStatus::Terminated(TerminationReason::SolverExit(Outcome::Diverged.text().into()))
        } else {
            TerminationStatus::NotTerminated
        }
    }
}

#[cfg(test)]
mod tests {
    //! The solver on analytic problems: a linear least-squares problem with a
    //! known answer, a Rosenbrock valley with and without an active bound, and a
    //! nonlinear curve fit against the `levenberg-marquardt` crate (a MINPACK port)
    //! as the oracle where no bound is active.

    use std::convert::Infallible;

    use argmin::core::{Executor, State};
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::lsq::jacobian::JacBlock;

    /// A problem given by its residual function and its residual Jacobian.
    struct Analytic {
        lower: DVector<f64>,
        upper: DVector<f64>,
        r: fn(&DVector<f64>) -> DVector<f64>,
        dr: fn(&DVector<f64>) -> DMatrix<f64>,
    }

    impl LeastSquaresProblem for Analytic {
        type Error = Infallible;
        fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
            (self.lower.clone(), self.upper.clone())
        }
        fn scales(&self) -> DVector<f64> {
            DVector::from_element(self.lower.len(), 1.0)
        }
        fn step_tested(&self) -> Vec<bool> {
            vec![true; self.lower.len()]
        }
        fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, Infallible> {
            Ok((self.r)(theta))
        }
        fn sensitivities(&self, theta: &DVector<f64>, _: Difference) -> Result<BlockJacobian, Infallible> {
            let j = -(self.dr)(theta);
            let n = j.ncols();
            Ok(BlockJacobian {
                n_params: n,
                blocks: vec![JacBlock { maneuver: 0, first_row: 0, cols: (0..n).collect(), j }],
                priors: Vec::new(),
            })
        }
    }

    fn unbounded(n: usize) -> (DVector<f64>, DVector<f64>) {
        (DVector::from_element(n, f64::NEG_INFINITY), DVector::from_element(n, f64::INFINITY))
    }

    /// Run the solver from `start`; `ml`: maximum-likelihood noise weights (as a
    /// fit uses), else unit weights.
    fn solve_with(p: Analytic, start: &[f64], max_iters: u64, ml: bool) -> (DVector<f64>, Outcome) {
        let rows = (p.r)(&DVector::from_column_slice(start)).len();
        let solver = BoundedLm::new(&p, NoiseModel::new(vec![Some(0); rows], vec![1.0], ml));
        let res = Executor::new(p, solver)
            .configure(|s| s.param(DVector::from_column_slice(start)).max_iters(max_iters))
            .run()
            .unwrap();
        (res.state().get_param().unwrap().clone(), res.solver().outcome())
    }

    fn solve(p: Analytic, start: &[f64], max_iters: u64) -> (DVector<f64>, Outcome) {
        solve_with(p, start, max_iters, false)
    }

    /// The least-squares solution of `a x = z` and its standard errors.
    fn least_squares(a: &DMatrix<f64>, z: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let ata = a.transpose() * a;
        let x = ata.clone().cholesky().unwrap().solve(&(a.transpose() * z));
        let s2 = (z - a * &x).norm_squared() / a.nrows() as f64;
        let cov = ata.cholesky().unwrap().inverse() * s2;
        (x, DVector::from_fn(a.ncols(), |i, _| cov[(i, i)].sqrt()))
    }

    // Rows of a linear problem z = A θ + e: t in [0, 2], columns 1, t, t².
    fn linear_a() -> DMatrix<f64> {
        DMatrix::from_fn(40, 3, |i, j| (i as f64 * 0.05).powi(j as i32))
    }

    fn linear_z() -> DVector<f64> {
        let e = |i: usize| 0.01 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
        DVector::from_fn(40, |i, _| {
            let t = i as f64 * 0.05;
            1.5 - 0.7 * t + 0.25 * t * t + e(i)
        })
    }

    fn linear(lower: DVector<f64>, upper: DVector<f64>) -> Analytic {
        Analytic { lower, upper, r: |th| linear_z() - linear_a() * th, dr: |_| -linear_a() }
    }

    #[test]
    fn linear_least_squares_reach_the_normal_equations_solution() {
        // With the noise weights estimated as a fit estimates them, the solver
        // stops within a small fraction of a standard error of the exact answer.
        let (lo, hi) = unbounded(3);
        let (theta, outcome) = solve_with(linear(lo, hi), &[0.0, 0.0, 0.0], 50, true);
        assert!(outcome.converged(), "{outcome:?}");
        let (exact, se) = least_squares(&linear_a(), &linear_z());
        for i in 0..3 {
            assert!((theta[i] - exact[i]).abs() < 1e-3 * se[i], "{theta} vs {exact} (s.e. {se})");
        }
    }

    /// The linear problem with a fourth parameter the data cannot see: its column
    /// is rounding noise (1e-13 of the others), as a sensitivity of a coefficient
    /// that moves nothing comes out.
    fn blind_a() -> DMatrix<f64> {
        let a3 = linear_a();
        DMatrix::from_fn(40, 4, |i, j| if j < 3 { a3[(i, j)] } else { 1e-13 * (((i * 31) % 7) as f64 - 3.0) })
    }

    fn linear_with_a_blind_parameter() -> Analytic {
        Analytic {
            lower: DVector::from_element(4, -10.0),
            upper: DVector::from_element(4, 10.0),
            r: |th| linear_z() - linear_a() * th.rows(0, 3),
            dr: |_| -blind_a(),
        }
    }

    #[test]
    fn a_parameter_without_information_is_not_moved() {
        // Marquardt's damping is scale-free: without the information floor the
        // blind parameter's step, its gradient over its (tiny) curvature, would
        // reach its bound in one iteration.
        let (theta, outcome) = solve_with(linear_with_a_blind_parameter(), &[0.0, 0.0, 0.0, 0.5], 50, true);
        assert!(outcome.converged(), "{outcome:?}");
        assert_eq!(theta[3], 0.5, "{theta}");
        let (exact, se) = least_squares(&linear_a(), &linear_z());
        for i in 0..3 {
            assert!((theta[i] - exact[i]).abs() < 1e-3 * se[i], "{theta} vs {exact} (s.e. {se})");
        }
    }

    #[test]
    fn starting_at_the_minimum_converges_there() {
        let (lo, hi) = unbounded(3);
        let (exact, se) = least_squares(&linear_a(), &linear_z());
        let (theta, outcome) = solve_with(linear(lo, hi), exact.as_slice(), 50, true);
        assert_eq!(outcome, Outcome::Converged);
        assert!((&theta - &exact).amax() < 1e-6 * se.min());
    }

    #[test]
    fn sensitivities_that_point_uphill_stall_and_do_not_converge() {
        // The residuals' Jacobian given with the wrong sign: every step the solver
        // takes raises the cost.
        let (lo, hi) = unbounded(3);
        let p = Analytic { lower: lo, upper: hi, r: |th| linear_z() - linear_a() * th, dr: |_| linear_a() };
        let (theta, outcome) = solve(p, &[0.0, 0.0, 0.0], 50);
        assert_eq!(outcome, Outcome::Stalled);
        assert!(!outcome.converged());
        assert_eq!(theta, DVector::zeros(3));
    }

    #[test]
    fn a_linear_bound_is_held_and_the_rest_refitted() {
        // The slope held at -0.5 (its free optimum is about -0.7): the other two
        // are the least-squares solution with the slope fixed there.
        let lower = DVector::from_vec(vec![f64::NEG_INFINITY, -0.5, f64::NEG_INFINITY]);
        let upper = DVector::from_element(3, f64::INFINITY);
        let (theta, outcome) = solve_with(linear(lower, upper), &[0.0, 0.0, 0.0], 50, true);
        assert!(outcome.converged(), "{outcome:?}");
        assert_eq!(theta[1], -0.5);
        let a = linear_a();
        let z = linear_z() + 0.5 * a.column(1);
        let a2 = DMatrix::from_columns(&[a.column(0), a.column(2)]);
        let (exact, se) = least_squares(&a2, &z);
        assert!((theta[0] - exact[0]).abs() < 1e-3 * se[0] && (theta[2] - exact[1]).abs() < 1e-3 * se[1], "{theta}");
    }

    fn rosenbrock(lower: DVector<f64>, upper: DVector<f64>) -> Analytic {
        Analytic {
            lower,
            upper,
            r: |th| DVector::from_vec(vec![10.0 * (th[1] - th[0] * th[0]), 1.0 - th[0]]),
            dr: |th| DMatrix::from_row_slice(2, 2, &[-20.0 * th[0], 10.0, -1.0, 0.0]),
        }
    }

    #[test]
    fn the_rosenbrock_valley_is_followed_to_its_minimum() {
        let (lo, hi) = unbounded(2);
        let (theta, outcome) = solve(rosenbrock(lo, hi), &[-1.2, 1.0], 200);
        assert!(outcome.converged(), "{outcome:?}");
        assert!((theta[0] - 1.0).abs() < 1e-6 && (theta[1] - 1.0).abs() < 1e-6, "{theta}");
    }

    /// The solver with a given limit on carried (secant-updated) sensitivities.
    fn solve_carrying(p: Analytic, start: &[f64], max_age: usize) -> (DVector<f64>, Outcome, u64) {
        let rows = (p.r)(&DVector::from_column_slice(start)).len();
        let mut solver = BoundedLm::new(&p, NoiseModel::new(vec![Some(0); rows], vec![1.0], false));
        solver.tol.max_jacobian_age = max_age;
        solver.tol.max_jacobian_drift = f64::INFINITY;
        let res = Executor::new(p, solver)
            .configure(|s| s.param(DVector::from_column_slice(start)).max_iters(500))
            .run()
            .unwrap();
        (
            res.state().get_param().unwrap().clone(),
            res.solver().outcome(),
            res.solver().profile.phases.iter().find(|p| p.name == "sensitivities").map_or(0, |p| p.count),
        )
    }

    #[test]
    fn carried_sensitivities_reach_the_same_minimum_with_fewer_evaluations() {
        let (lo, hi) = unbounded(2);
        let (fresh, o1, n_fresh) = solve_carrying(rosenbrock(lo.clone(), hi.clone()), &[-1.2, 1.0], 0);
        let (carried, o2, n_carried) = solve_carrying(rosenbrock(lo, hi), &[-1.2, 1.0], 3);
        assert!(o1.converged() && o2.converged(), "{o1:?} {o2:?}");
        assert!((&fresh - &carried).norm() < 1e-6, "{fresh} vs {carried}");
        assert!((carried[0] - 1.0).abs() < 1e-6 && (carried[1] - 1.0).abs() < 1e-6, "{carried}");
        // Convergence is judged on fresh sensitivities either way; carrying them
        // through the valley computes fewer.
        assert!(n_carried < n_fresh, "{n_carried} fresh computations carrying, {n_fresh} without");
    }

    #[test]
    fn the_secant_update_reproduces_the_step_and_leaves_exact_columns_alone() {
        let j = DMatrix::from_fn(6, 3, |i, c| ((i * 3 + c) as f64 * 0.37).sin());
        let mut bj = BlockJacobian {
            n_params: 4,
            blocks: vec![JacBlock { maneuver: 0, first_row: 2, cols: vec![0, 2, 3], j: j.clone() }],
            priors: Vec::new(),
        };
        // Parameter 2 is exact (a bias): its column stays; 1 is not in the block.
        let exact = [false, false, true, false];
        let scale = DVector::from_vec(vec![1.0, 5.0, 1.0, 0.01]);
        let s = DVector::from_vec(vec![0.1, 3.0, -0.2, 0.002]);
        let dy = DVector::from_fn(8, |i, _| 0.05 * i as f64 - 0.1);
        bj.secant_update(&s, &dy, &scale, &exact);
        let b = &bj.blocks[0];
        assert_eq!(b.j.column(1), j.column(1), "the exact column changed");
        let sb = DVector::from_vec(vec![s[0], s[2], s[3]]);
        let reproduced = &b.j * &sb;
        for i in 0..6 {
            assert!((reproduced[i] - dy[2 + i]).abs() < 1e-12, "row {i}: {} vs {}", reproduced[i], dy[2 + i]);
        }
    }

    #[test]
    fn an_active_bound_stops_the_valley_at_the_bound() {
        // With x <= 0.5 the minimum lies on the bound, at y = x² = 0.25.
        let lower = DVector::from_element(2, f64::NEG_INFINITY);
        let upper = DVector::from_vec(vec![0.5, f64::INFINITY]);
        let (theta, outcome) = solve(rosenbrock(lower, upper), &[-1.2, 1.0], 200);
        assert!(outcome.converged(), "{outcome:?}");
        assert_eq!(theta[0], 0.5);
        assert!((theta[1] - 0.25).abs() < 1e-7, "{theta}");
    }

    #[test]
    fn the_iteration_limit_is_an_outcome_of_its_own() {
        let (lo, hi) = unbounded(2);
        let (_, outcome) = solve(rosenbrock(lo, hi), &[-1.2, 1.0], 2);
        assert_eq!(outcome, Outcome::IterationLimit);
        assert!(!outcome.converged());
    }

    // y = a exp(-b t) + c at 30 points with a little deterministic noise.
    fn decay_z() -> DVector<f64> {
        DVector::from_fn(30, |i, _| {
            let t = i as f64 * 0.2;
            2.0 * (-0.8 * t).exp() + 0.3 + 0.002 * ((i * 37 % 11) as f64 - 5.0)
        })
    }

    fn decay_r(th: &DVector<f64>) -> DVector<f64> {
        let z = decay_z();
        DVector::from_fn(30, |i, _| {
            let t = i as f64 * 0.2;
            z[i] - (th[0] * (-th[1] * t).exp() + th[2])
        })
    }

    fn decay_dr(th: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(30, 3, |i, j| {
            let t = i as f64 * 0.2;
            let e = (-th[1] * t).exp();
            -[e, -th[0] * t * e, 1.0][j]
        })
    }

    struct Oracle(DVector<f64>);

    impl levenberg_marquardt::LeastSquaresProblem<f64, nalgebra::Dyn, nalgebra::Dyn> for Oracle {
        type ResidualStorage = nalgebra::VecStorage<f64, nalgebra::Dyn, nalgebra::U1>;
        type JacobianStorage = nalgebra::VecStorage<f64, nalgebra::Dyn, nalgebra::Dyn>;
        type ParameterStorage = nalgebra::VecStorage<f64, nalgebra::Dyn, nalgebra::U1>;
        fn set_params(&mut self, x: &DVector<f64>) {
            self.0.copy_from(x);
        }
        fn params(&self) -> DVector<f64> {
            self.0.clone()
        }
        fn residuals(&self) -> Option<DVector<f64>> {
            Some(decay_r(&self.0))
        }
        fn jacobian(&self) -> Option<DMatrix<f64>> {
            Some(decay_dr(&self.0))
        }
    }

    #[test]
    fn a_nonlinear_fit_agrees_with_minpack() {
        let start = [1.0, 0.3, 0.0];
        let (lo, hi) = unbounded(3);
        // Fresh sensitivities every iteration: Gauss-Newton's last steps land on
        // the minimum to the oracle's precision.
        let (theta, outcome, _) =
            solve_carrying(Analytic { lower: lo.clone(), upper: hi.clone(), r: decay_r, dr: decay_dr }, &start, 0);
        assert!(outcome.converged(), "{outcome:?}");
        let (oracle, report) =
            levenberg_marquardt::LevenbergMarquardt::new().minimize(Oracle(DVector::from_column_slice(&start)));
        assert!(report.termination.was_successful(), "{:?}", report.termination);
        assert!((&theta - &oracle.0).amax() < 1e-7, "{theta} vs {}", oracle.0);
        // Carried (secant-updated) sensitivities: the convergence test is the same
        // (steps below a tenth of a standard error), the last steps less exact;
        // the estimate lies within a hundredth of a standard error of the oracle's.
        let (carried, outcome, _) =
            solve_carrying(Analytic { lower: lo, upper: hi, r: decay_r, dr: decay_dr }, &start, 2);
        assert!(outcome.converged(), "{outcome:?}");
        let a = decay_dr(&oracle.0);
        let s2 = decay_r(&oracle.0).norm_squared() / (a.nrows() - a.ncols()) as f64;
        let cov = (a.transpose() * &a).cholesky().unwrap().inverse() * s2;
        for i in 0..3 {
            let se = cov[(i, i)].sqrt();
            assert!(
                (carried[i] - oracle.0[i]).abs() < 0.01 * se,
                "parameter {i}: {carried} vs {} (s.e. {se})",
                oracle.0
            );
        }
        // And the same fit with a bound that the optimum does not touch.
        let lower = DVector::from_vec(vec![0.0, 0.0, -1.0]);
        let upper = DVector::from_vec(vec![10.0, 5.0, 1.0]);
        let (bounded, _, _) = solve_carrying(Analytic { lower, upper, r: decay_r, dr: decay_dr }, &start, 0);
        assert!((&bounded - &oracle.0).amax() < 1e-7, "{bounded}");
    }
}
