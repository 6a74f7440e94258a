//! What the run ([`super::run`]), the statistics and the result take of a
//! time-domain estimator: the [`Estimator`] trait, which output error, the
//! filter-error method and the fit in both domains each implement on their own
//! problem type.
//!
//! Each estimator's problem is built on the output-error problem (its
//! maneuvers, parameters, data and prior rows: [`Estimator::output_error`]) and
//! says how it predicts, which rows it adds, which sensitivities its statistics
//! take, how it iterates and what it reports beyond the fit.  The run is one
//! generic function over the trait; nothing in it asks which estimator it runs.

use argmin::core::observers::ObserverMode;
use argmin::core::{Executor, State};
use nalgebra::{DMatrix, DVector};

use super::error::FitError;
use super::problem::{OutputErrorProblem, Predictions};
use super::spec::{Domain, FitSpec, Method};
use super::summary::MethodSummary;
use crate::lsq::jacobian::BlockJacobian;
use crate::lsq::noise::NoiseModel;
use crate::lsq::observe::{FitObserver, History, Iteration, ParamInfo};
use crate::lsq::profile::Profile;
use crate::lsq::solve::StopOnSignal;
use crate::lsq::solver::{BoundedLm, LeastSquaresProblem};
use crate::system::Model;

/// The scale error [`Estimator::scale_residual_change`] is taken for (and
/// [`super::scale_effect`] reports its moves per): 1 %.
pub const PER_SCALE: f64 = 0.01;

/// The residuals' change, row by row, were output `oi`'s measurements read
/// [`PER_SCALE`] larger than they are, where the predictions do not read the
/// measurements (output error's, but for the bar's and the lags' starting
/// history, flown from the measured roll and pitch rates and left as it is):
/// PER_SCALE times the measured values on the channel's rows.
pub fn measured_scale_change<M: Model>(oe: &OutputErrorProblem<M>, n_rows: usize, oi: usize) -> DVector<f64> {
    let mut v = DVector::zeros(n_rows);
    for b in oe.blocks.iter().filter(|b| b.output == oi) {
        let z = &oe.maneuvers[b.maneuver].measured[oi];
        for (i, &k) in b.samples.iter().enumerate() {
            v[b.first_row + i] = PER_SCALE * z[k];
        }
    }
    v
}

/// How an estimator's iterations ended.
#[derive(Debug, Clone)]
pub struct Iterated {
    pub theta: DVector<f64>,
    pub outcome: crate::lsq::solver::Outcome,
    pub iterations: u64,
    /// The final weights.
    pub noise: NoiseModel,
    /// Every iteration as the observers saw it (empty where none saw them).
    pub history: Vec<Iteration>,
    pub profile: Profile,
}

/// The rows an estimator adds after the output-error problem's data and prior
/// rows, weighted other than by the likelihood: the first of them, and their
/// part of the sandwich's B (the products of their scores; see
/// [`super::stats::analyze`]).
#[derive(Debug, Clone)]
pub struct ExtraScores {
    pub first_row: usize,
    pub meat: DMatrix<f64>,
    /// The same rows' meat in its white form, where the estimator reports no
    /// bound below the one it gives (see [`super::stats::analyze`]).
    pub white_meat: Option<DMatrix<f64>>,
}

/// The scores of the measured inputs' noise at an estimate (see
/// [`super::input_noise`]): their covariance as the model propagates the
/// noise (`whole`: the control sensors' and the bar history's gyros'), in the
/// parameters' space.
#[derive(Debug, Clone)]
pub struct InputNoiseScores {
    pub whole: DMatrix<f64>,
    /// The part of `whole` from the roll and pitch gyros' noise in the
    /// stabilizer bar's history alone (the rest is the controls', up to the
    /// draws' sampling of their cross terms).
    pub gyros: DMatrix<f64>,
    /// The noise draws they were estimated from.
    pub draws: usize,
    /// The information M = JᵀW²J and its inverse they were computed with: the
    /// statistics' own (the same sensitivities and weights), not computed twice.
    pub information: DMatrix<f64>,
    pub covariance_cr: DMatrix<f64>,
}

/// A time-domain estimator's problem.
pub trait Estimator: LeastSquaresProblem<Error = FitError> + Sync + Sized {
    /// The model it identifies.
    type Model: Model;
    /// The estimator's method, and the domain of its data, as its result says them.
    const METHOD: Method;
    const DOMAIN: Domain;

    /// The output-error problem it is built on: maneuvers, parameters, data and
    /// prior rows.
    fn output_error(&self) -> &OutputErrorProblem<Self::Model>;
    fn output_error_mut(&mut self) -> &mut OutputErrorProblem<Self::Model>;

    /// Its rows: the output-error problem's, and any it adds after them.
    fn n_rows(&self) -> usize {
        self.output_error().n_rows()
    }

    /// The noise-model channel of every row (`None`: a prior's).
    fn row_channels(&self) -> Vec<Option<usize>> {
        self.output_error().row_channels()
    }

    /// Each channel's noise, 1 sigma (residual units), before the fit, with the
    /// residuals `r0` at the start: the weights of the screening.
    fn probe_sigma(&self, _r0: &DVector<f64>) -> Vec<f64> {
        self.output_error().noise_sigma.clone()
    }

    /// The noise model of the fit with the output channels' weights `weights`
    /// (re-estimated where `ml`).
    fn noise_model(&self, weights: Vec<f64>, ml: bool) -> NoiseModel {
        NoiseModel::new(self.row_channels(), weights, ml)
    }

    /// Every maneuver's predictions at `theta` (`[maneuver][output][sample]`).
    fn predict_all(&self, theta: &DVector<f64>) -> Result<Predictions, FitError>;

    /// The residuals of predictions `y`, with the rows computed at `theta`.
    fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> Result<DVector<f64>, FitError>;

    /// The sensitivities the statistics at the estimate take.
    fn statistics_jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError>;

    /// The residuals' change, row by row, were output `oi`'s measurements read
    /// [`PER_SCALE`] larger than they are, at the estimate `theta` whose
    /// predictions are `y` ([`measured_scale_change`] where the predictions do
    /// not read the measurements; an estimator whose predictions do, flies them
    /// again on the scaled ones).  Rows an estimator adds after the data and
    /// prior rows are left unchanged.
    fn scale_residual_change(
        &self,
        _theta: &DVector<f64>,
        _y: &[Vec<Vec<f64>>],
        oi: usize,
    ) -> Result<DVector<f64>, FitError> {
        Ok(measured_scale_change(self.output_error(), self.n_rows(), oi))
    }

    /// The rows after the data and prior ones, if any, and their scores' part
    /// of the sandwich (`jac` the sensitivities, `w` the row weights, `r` the
    /// residuals).
    fn extra_scores(&self, _jac: &BlockJacobian, _w: &DVector<f64>, _r: &DVector<f64>) -> Option<ExtraScores> {
        None
    }

    /// The scores of the measured controls' noise at `theta`, where the
    /// estimator accounts for it (`jac` the sensitivities, `w` the row
    /// weights); `None`: the controls are taken as exact.
    fn input_noise_scores(
        &self,
        _theta: &DVector<f64>,
        _jac: &BlockJacobian,
        _w: &DVector<f64>,
    ) -> Result<Option<InputNoiseScores>, FitError> {
        Ok(None)
    }

    /// Sensitivities computed for `from`, a problem of the same estimator on
    /// the same maneuvers whose parameters include all of this one's, as this
    /// problem's (see [`OutputErrorProblem::reuse_jacobian`]).
    fn reuse_jacobian(&self, j: &BlockJacobian, from: &Self) -> Option<BlockJacobian> {
        self.output_error().reuse_jacobian(j, from.output_error())
    }

    /// The model's pose through maneuver `mi` at `theta`, for the 3-D view
    /// (empty where the model's states do not say it).
    fn poses(&self, theta: &DVector<f64>, mi: usize) -> Result<Vec<[f64; 6]>, FitError> {
        self.output_error().poses(theta, mi)
    }

    /// The iterations from `theta_start` with the noise model `noise`, and the
    /// sensitivities at the start `j_start` where they are known: by default
    /// the bounded Levenberg-Marquardt solver through argmin's executor, every
    /// observer told of every iteration.  The problem comes back with the
    /// iterations' outcome.
    fn iterate(
        self,
        spec: &FitSpec,
        theta_start: &DVector<f64>,
        noise: NoiseModel,
        j_start: Option<BlockJacobian>,
        observers: Vec<Box<dyn FitObserver>>,
    ) -> Result<(Self, Iterated), FitError> {
        iterate_lm(self, spec, theta_start, noise, j_start, observers)
    }

    /// What the estimator reports beyond the fit, at the estimate `theta` from
    /// `theta_start`, with the residuals `r`, the final noise model and the
    /// parameters' standard errors.
    fn summary(
        &self,
        _theta_start: &DVector<f64>,
        _theta: &DVector<f64>,
        _r: &DVector<f64>,
        _noise: &NoiseModel,
        _std_errors: &[f64],
    ) -> Result<MethodSummary, FitError> {
        Ok(MethodSummary::OutputError)
    }
}

/// [`Estimator::iterate`]'s default: the bounded Levenberg-Marquardt solver
/// through argmin's executor, with the observers.
pub fn iterate_lm<E: Estimator>(
    problem: E,
    spec: &FitSpec,
    theta_start: &DVector<f64>,
    noise: NoiseModel,
    j_start: Option<BlockJacobian>,
    mut observers: Vec<Box<dyn FitObserver>>,
) -> Result<(E, Iterated), FitError> {
    let mut solver = BoundedLm::new(&problem, noise);
    if let Some(j) = j_start {
        solver = solver.with_jacobian(j, theta_start.clone());
    }
    let history = History::default();
    let infos: Vec<ParamInfo> = problem
        .output_error()
        .params
        .iter()
        .map(|p| ParamInfo {
            label: p.label.clone(),
            unit: p.unit.clone(),
            coefficient: p.kind.is_coefficient(),
            start: p.initial,
        })
        .collect();
    for o in observers.iter_mut() {
        o.parameters(&infos);
    }
    crate::interrupt::check()?;
    let mut exec = Executor::new(problem, solver)
        .configure(|s| s.param(theta_start.clone()).max_iters(spec.options.max_iterations).counting(true))
        .add_observer(StopOnSignal, ObserverMode::Always)
        .add_observer(history.clone(), ObserverMode::Always);
    for o in observers {
        exec = exec.add_observer(o, ObserverMode::Always);
    }
    let res = exec.run().map_err(crate::lsq::solve::problem_error::<FitError>)?;
    let iterations = res.state().get_iter();
    // The last iterate: costs of different iterations carry different weights.
    let theta = res.state().get_param().cloned().unwrap_or_else(|| theta_start.clone());
    let solver = res.solver().clone();
    let problem = res.problem.problem.ok_or_else(|| FitError::Solver("the executor lost the problem".into()))?;
    let iterated = Iterated {
        theta,
        outcome: solver.outcome(),
        iterations,
        noise: solver.noise.clone(),
        history: history.take(),
        profile: solver.profile.clone(),
    };
    Ok((problem, iterated))
}

/// Output error: the model flown open loop, every deviation measurement noise.
impl<M: Model> Estimator for OutputErrorProblem<M> {
    type Model = M;
    const METHOD: Method = Method::OutputError;
    const DOMAIN: Domain = Domain::Time;

    fn output_error(&self) -> &OutputErrorProblem<M> {
        self
    }

    fn output_error_mut(&mut self) -> &mut OutputErrorProblem<M> {
        self
    }

    fn predict_all(&self, theta: &DVector<f64>) -> Result<Predictions, FitError> {
        OutputErrorProblem::predict_all(self, theta)
    }

    fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        OutputErrorProblem::residuals_of(self, y, theta)
    }

    fn statistics_jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        self.jacobian(theta)
    }
}
