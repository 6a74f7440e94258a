//! The filter-error method (`[fit] method = "filter_error"`): output error's
//! remedy for flight in turbulence (Jategaonkar, *Flight Vehicle System
//! Identification*, 2nd ed., ch. 5; FVSysID's `ml_fem2`, `gainmat`, `kcle1`,
//! `fcompn`).
//!
//! Output error flies the model open loop and calls every deviation
//! measurement noise.  In turbulence the aircraft is pushed by forces the model
//! does not see; the deviations accumulate, the residuals are colored, and the
//! estimates are poor.  Here the model's nonlinear prediction is corrected at
//! every sample by a steady-state Kalman gain, and the innovations (measured
//! minus predicted, before the correction) are what the fit matches.
//!
//! - **The turbulence model.** Each axis' gust is the Dryden shaping filter
//!   with the time constant L/V of the maneuver's altitude and airspeed
//!   ([`crate::turbulence`]), as `synth` flies it: u first order, v and w second
//!   order, five more states of the filter, driven by white noise whose density
//!   gives each axis its stationary σ.  The model sees them as its wind input
//!   ([`crate::model::Environment::gust_body_ft_s`]).  Their intensities σ_u,
//!   σ_v, σ_w (ft/s, per condition: hover's recirculation is not forward
//!   flight's gusts) are the process noise's distribution, diagonal, estimated
//!   with the coefficients.  A control-position sensor's noise enters the same
//!   states the gusts do, through the same forces, and is absorbed there.
//! - **The gain.** At each maneuver's trim the model is linearised (A, C; the
//!   gust columns by differences of the wind input), the 15 states that feed
//!   back (the horizontal position and the altitude do not) with the five gust
//!   states, discretised (Φ = e^(AΔt); Q = 2σ_u²Δt/T_u on u's state and σ²Δt/T
//!   on v's and w's first stages), and the
//!   filter's Riccati equation is solved by doubling ([`crate::dynamics::riccati`]);
//!   K = P Cᵀ (C P Cᵀ + R_m)⁻¹ with R_m the measurement noise: the innovations'
//!   covariance R less the predicted state's share diag(C P Cᵀ) (a fixed point,
//!   since P depends on R_m; Jategaonkar's continuous-time form takes R for both,
//!   which in discrete time counts the state's uncertainty twice and overstated
//!   σ_w by half in moderate turbulence).  A state whose diag(KC) exceeds 1 (a
//!   gain that over-corrects) has its row of K scaled to 1 (FVSysID's `kcle1`
//!   imposes the same bound as a constraint on the step).
//! - **The sensitivities** come from the filter's variational equations
//!   ([`crate::dynamics::filter_variational`], [`sensitivity`]): one pass per
//!   maneuver carries dx/dθ through the model linearised along the filtered
//!   flight, the correction and the shaping filters, with the gain's change
//!   ∂K/∂θ from the gains solved at each coefficient's and intensity's step.
//!   With `sensitivities = "differences"` they are finite differences of the
//!   filtered predictions, each with its own gain.
//! - **The relaxation.** R is fixed within four Gauss-Newton (bounded
//!   Levenberg-Marquardt) iterations, then estimated in closed form from the
//!   innovations, R = diag(mean ν²) (the time-domain fit's channel weights), and
//!   R_m with it.  The method may take [`ITERATION_FACTOR`] times the spec's
//!   `max_iterations`.
//!   After each new R the turbulence intensities are compensated by
//!   Jategaonkar's heuristic (eq. 5.41): σ_i ← σ_i Σ_k C_ki²/R_k · √(R'_k/R_k) /
//!   Σ_k C_ki²/R_k, kept only where it lowers the cost, and dropped for good
//!   once det R rises from one estimate to the next (from there it only rocks
//!   R and the intensities back and forth).  The fit has converged
//!   when det R changes by less than 1e-4 of itself from one estimate to the
//!   next (with R at its estimate, ln det R is the cost less a constant, so
//!   this is the cost's change too; FVSysID's `tolR`).  The screening before
//!   the fit (what the record can see) is output error's; fixed weights are refused (R is the weights).
//!   Progress reaches no observer during the relaxation (no progress bar).
//! - **Statistics**: the Cramér-Rao bounds from the innovations' sensitivities,
//!   with the colored-residual correction as in output error (white innovations
//!   leave it at the Cramér-Rao bound); the innovations' whiteness per channel.
//!
//! [`FilterErrorProblem`] is its own problem beside the output-error one: it
//! wraps an [`OutputErrorProblem`] (the maneuvers, parameters and rows it
//! shares) and predicts, differences and iterates its own way: the filter in
//! [`crate::dynamics::gust_filter`], the problem in [`problem`], its
//! iterations in [`relax`], and here the estimator the run takes.

pub mod problem;
pub mod relax;
pub mod sensitivity;

use nalgebra::DVector;

pub use problem::{FilterErrorProblem, Relaxation};
pub use relax::{INNER_ITERATIONS, ITERATION_FACTOR, Relaxed, TOL_DET_R, relax};

use crate::fit::error::FitError;
use crate::fit::estimator::{Estimator, Iterated};
use crate::fit::params::ParamKind;
use crate::fit::problem::{OutputErrorProblem, Predictions};
use crate::fit::spec::FitSpec;
use crate::fit::summary::{FilterSummary, Intensity, MethodSummary};
use crate::lsq::jacobian::{BlockJacobian, Difference};
use crate::lsq::noise::NoiseModel;
use crate::lsq::observe::FitObserver;
use crate::lsq::solver::LeastSquaresProblem;
use crate::system::{Disturbance, Dynamics, Model};

impl<M: Model> Estimator for FilterErrorProblem<M> {
    type Model = M;
    const METHOD: crate::fit::spec::Method = crate::fit::spec::Method::FilterError;
    const DOMAIN: crate::fit::spec::Domain = crate::fit::spec::Domain::Time;

    fn output_error(&self) -> &OutputErrorProblem<M> {
        &self.oe
    }

    fn output_error_mut(&mut self) -> &mut OutputErrorProblem<M> {
        &mut self.oe
    }

    fn predict_all(&self, theta: &DVector<f64>) -> Result<Predictions, FitError> {
        Ok(self.predictions(theta)?.as_ref().clone())
    }

    fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        self.oe.residuals_of(y, theta)
    }

    /// The filter reads the measurements: its predictions are flown again on
    /// the scaled ones, and every channel's innovations change with them.
    fn scale_residual_change(
        &self,
        theta: &DVector<f64>,
        y: &[Vec<Vec<f64>>],
        oi: usize,
    ) -> Result<DVector<f64>, FitError> {
        let mut v = crate::fit::estimator::measured_scale_change(&self.oe, self.n_rows(), oi);
        if !self.filter_active() {
            return Ok(v);
        }
        let scaled = self.oe.predictions_by(theta, |m, t, x, mi| {
            self.oe.count_simulation();
            let mut z = self.oe.maneuvers[mi].measured.clone();
            for s in &mut z[oi] {
                *s *= 1.0 + crate::fit::estimator::PER_SCALE;
            }
            self.predict_filtered_with(m, t, x, mi, &z)
        })?;
        for b in &self.oe.blocks {
            let (now, then) = (&y[b.maneuver][b.output], &scaled[b.maneuver][b.output]);
            for (i, &k) in b.samples.iter().enumerate() {
                v[b.first_row + i] -= then[k] - now[k];
            }
        }
        Ok(v)
    }

    /// Central: the coefficients' forcing and gains from either side (or
    /// central differences of the filtered predictions).
    fn statistics_jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        self.sensitivities(theta, Difference::Central)
    }

    /// The open-loop flight's; a filter-error fit's model is corrected by its
    /// filter, and flown open loop through turbulence it may leave: then it has
    /// no path to draw.
    fn poses(&self, theta: &DVector<f64>, mi: usize) -> Result<Vec<[f64; 6]>, FitError> {
        Ok(self.oe.poses(theta, mi).unwrap_or_default())
    }

    /// The relaxation of R and the Gauss-Newton iterations, at most
    /// [`ITERATION_FACTOR`] times the spec's `max_iterations` (no observer sees
    /// them).
    fn iterate(
        mut self,
        spec: &FitSpec,
        theta_start: &DVector<f64>,
        _noise: NoiseModel,
        _j_start: Option<BlockJacobian>,
        _observers: Vec<Box<dyn FitObserver>>,
    ) -> Result<(Self, Iterated), FitError> {
        crate::interrupt::check()?;
        let rx = relax(&self, theta_start, ITERATION_FACTOR * spec.options.max_iterations)?;
        crate::interrupt::check()?;
        self.relaxation = Relaxation { updates: rx.updates, ln_det_r: rx.ln_det_r.clone() };
        let iterated = Iterated {
            theta: rx.theta,
            outcome: rx.outcome,
            iterations: rx.iterations,
            noise: rx.noise,
            history: Vec::new(),
            profile: rx.profile,
        };
        Ok((self, iterated))
    }

    fn summary(
        &self,
        _theta_start: &DVector<f64>,
        theta: &DVector<f64>,
        _r: &DVector<f64>,
        _noise: &NoiseModel,
        std_errors: &[f64],
    ) -> Result<MethodSummary, FitError> {
        Ok(MethodSummary::FilterError(summary(self, theta, std_errors)))
    }
}

/// The summary of a filter-error fit of `problem` at `theta`, whose
/// parameters' standard errors are `std_errors`.
pub fn summary<M: Model>(problem: &FilterErrorProblem<M>, theta: &DVector<f64>, std_errors: &[f64]) -> FilterSummary {
    let oe = &problem.oe;
    let disturbances = oe.models_at(theta).ok().map(|m| m.of(0).signals().disturbances.clone()).unwrap_or_default();
    let mut intensities = Vec::new();
    for (j, p) in oe.params.iter().enumerate() {
        let ParamKind::Turbulence { condition, maneuvers, disturbance } = &p.kind else { continue };
        let Some(Disturbance::Gust { axis }) = disturbances.get(*disturbance).copied() else { continue };
        let axis = crate::turbulence::GustAxis::ALL[axis.min(2)];
        let se = std_errors.get(j).copied().unwrap_or(f64::NAN);
        let (h, v) = maneuvers
            .first()
            .map(|&m| (oe.maneuvers[m].request.altitude_ft, oe.maneuvers[m].request.airspeed_ft_s))
            .unwrap_or((0.0, 0.0));
        let sigma = theta[j];
        intensities.push(Intensity {
            condition: *condition,
            axis: axis.name(),
            sigma_ft_s: sigma,
            std_error_ft_s: se,
            category: crate::turbulence::category(sigma, axis, h, v),
        });
    }
    let (mut max_kc, mut bound_states) = (0.0f64, 0);
    if let Ok(models) = oe.models_at(theta) {
        for mi in 0..oe.maneuvers.len() {
            let Ok(t) = oe.trim_maneuver(models.of(mi), mi) else { continue };
            if let Ok(g) = problem.filter_gain(models.of(mi), &t, theta, mi) {
                max_kc = max_kc.max(g.max_kc);
                bound_states += g.bound;
            }
        }
    }
    let rx = &problem.relaxation;
    FilterSummary { updates: rx.updates, ln_det_r: rx.ln_det_r.clone(), intensities, max_kc, bound_states }
}
