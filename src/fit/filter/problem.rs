//! The filter-error method's problem: the output-error problem's maneuvers,
//! parameters and rows, each maneuver flown through its steady-state Kalman
//! filter ([`crate::dynamics::gust_filter`]), the innovations the residuals.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use nalgebra::DVector;

use crate::dynamics::filter_variational::{FilteredFlight, fly_filtered};
use crate::dynamics::gust_filter::{FilterDesign, Gain, steady_gain};
use crate::fit::error::FitError;
use crate::fit::params::ParamKind;
use crate::fit::problem::{DynamicsOf, OutputErrorProblem, PredictionCache, Predictions};
use crate::fit::spec::{SensitivityMethod, Weights};
use crate::lsq::jacobian::{BlockJacobian, Difference};
use crate::lsq::solver::LeastSquaresProblem;
use crate::system::{Model, TrimPoint};
use crate::turbulence::{Dryden, Level};

/// The filter's part of a fit: the innovations' covariance the gains take.
#[derive(Debug)]
struct FilterSetup {
    /// Per fit output, model units².
    r_model: RwLock<Vec<f64>>,
    /// Off: the predictions are output error's (the relaxation's start).
    active: AtomicBool,
    /// The last few gains of each maneuver, by what they depend on (the
    /// coefficients, the maneuver's intensities, R): the sensitivities to a
    /// maneuver's initial state, offsets and biases, most of the columns, fly
    /// with the nominal gain and need not solve it again.
    gains: Mutex<Vec<Vec<KeptGain>>>,
}

/// A kept gain and what it was solved for.
type KeptGain = (Vec<f64>, Gain);

/// Gains kept per maneuver.
const GAINS_KEPT: usize = 32;

impl FilterSetup {
    fn new(n_outputs: usize) -> Self {
        Self {
            r_model: RwLock::new(vec![1.0; n_outputs]),
            active: AtomicBool::new(false),
            gains: Mutex::new(Vec::new()),
        }
    }

    fn cached(&self, mi: usize, key: &[f64]) -> Option<Gain> {
        let g = self.gains.lock().ok()?;
        g.get(mi)?.iter().find(|(k, _)| k.as_slice() == key).map(|(_, g)| g.clone())
    }

    fn keep(&self, mi: usize, key: Vec<f64>, gain: &Gain) {
        if let Ok(mut g) = self.gains.lock() {
            if g.len() <= mi {
                g.resize_with(mi + 1, Vec::new);
            }
            let slot = &mut g[mi];
            if slot.len() >= GAINS_KEPT {
                slot.remove(0);
            }
            slot.push((key, gain.clone()));
        }
    }

    /// The innovations' covariance (diagonal, model units²).
    fn r(&self) -> Vec<f64> {
        self.r_model.read().map(|r| r.clone()).unwrap_or_default()
    }

    fn is_active(&self) -> bool {
        self.active.load(Ordering::Relaxed)
    }
}

/// The relaxation's record of R: its estimates, and ln det R after each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Relaxation {
    pub updates: usize,
    pub ln_det_r: Vec<f64>,
}

/// The filter-error method's problem.
pub struct FilterErrorProblem<M: Model> {
    /// What it shares with output error: the maneuvers, parameters and rows.
    pub oe: OutputErrorProblem<M>,
    /// The innovations' covariance the gains take, whether the filter is on,
    /// and the kept gains.
    setup: FilterSetup,
    /// The last filtered predictions.
    last_predictions: PredictionCache,
    /// What the relaxation came to (set by the iterations).
    pub relaxation: Relaxation,
}

impl<M: Model> FilterErrorProblem<M> {
    /// The filter-error problem on `oe`'s maneuvers, parameters and rows (its
    /// spec's turbulence intensities among them); the filter off until the
    /// relaxation turns it on.  The method estimates the innovations'
    /// covariance, which is its weights: a spec that fixes them is refused.
    pub fn new(oe: OutputErrorProblem<M>) -> Result<Self, FitError> {
        if oe.spec.options.weights != Weights::Ml {
            return Err(FitError::Refused {
                what: "the filter-error method".into(),
                detail: format!(
                    "estimates the innovations' covariance, which is its weights; the spec {} fixes them \
                     (`weights = \"fixed\"`)",
                    oe.spec.origin
                ),
            });
        }
        let n_outputs = oe.outputs.len();
        Ok(Self {
            oe,
            setup: FilterSetup::new(n_outputs),
            last_predictions: PredictionCache::default(),
            relaxation: Relaxation::default(),
        })
    }

    /// The disturbances' intensities (the gusts', ft/s) of maneuver `mi` at
    /// `theta`, one per disturbance of the model (`n`).
    pub fn turbulence_sigma(&self, theta: &DVector<f64>, mi: usize, n: usize) -> Vec<f64> {
        let mut s = vec![0.0; n];
        for (p, v) in self.oe.params.iter().zip(theta.iter()) {
            if let ParamKind::Turbulence { maneuvers, disturbance, .. } = &p.kind
                && maneuvers.contains(&mi)
                && let Some(x) = s.get_mut(*disturbance)
            {
                *x = *v;
            }
        }
        s
    }

    /// Whether the filter runs (off: output error's predictions).
    pub fn filter_active(&self) -> bool {
        self.setup.is_active()
    }

    /// The measurement noise the gains take (diagonal, model units²).
    pub fn measurement_noise(&self) -> Vec<f64> {
        self.setup.r()
    }

    /// Set the measurement noise the gains take, and whether the filter is on
    /// (and drop the kept predictions, which were filtered with the old one).
    pub fn set_filter_noise(&self, r: &[f64], active: bool) {
        if let Ok(mut w) = self.setup.r_model.write() {
            w.clear();
            w.extend_from_slice(r);
        }
        self.setup.active.store(active, Ordering::Relaxed);
        self.last_predictions.forget();
    }

    /// The steady-state filter of maneuver `mi` with `model` at its trim `t`
    /// (kept, and taken again while the coefficients, the maneuver's intensities
    /// and R are the same).
    pub fn filter_gain(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Gain, FitError> {
        let mut key: Vec<f64> = self
            .oe
            .params
            .iter()
            .zip(theta.iter())
            .filter(|(p, _)| {
                p.kind.is_coefficient()
                    || matches!(&p.kind, ParamKind::Turbulence { maneuvers, .. } if maneuvers.contains(&mi))
            })
            .map(|(_, v)| *v)
            .collect();
        key.extend(self.setup.r());
        if let Some(g) = self.setup.cached(mi, &key) {
            return Ok(g);
        }
        let g = self.solve_gain(model, t, theta, mi)?;
        self.setup.keep(mi, key, &g);
        Ok(g)
    }

    /// [`Self::filter_gain`] solved afresh: the gusts' time constants at the
    /// maneuver's altitude and airspeed, its intensities at `theta`, and the
    /// measurement noise R_m (see `relax`: the innovations' covariance less the
    /// predicted state's share).
    pub fn solve_gain(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Gain, FitError> {
        use crate::system::Dynamics;
        let md = &self.oe.maneuvers[mi];
        let tc = Dryden::at(Level::Light, md.request.altitude_ft, md.request.airspeed_ft_s).time_constants_s();
        let sigma = self.turbulence_sigma(theta, mi, model.signals().disturbances.len());
        let r = self.setup.r();
        let design = FilterDesign { chosen: &self.oe.output_index, tc, sigma: &sigma, r_m: &r, dt_s: md.dt_s };
        steady_gain(model, t, &design)
            .map_err(|source| FitError::FilterGain { maneuver: md.maneuver.name.clone(), source })
    }

    /// The filtered (one-step) predictions of maneuver `mi` at `theta` from its
    /// trim `t` with `model`: at each sample the outputs of the predicted state
    /// (biases added), then the state and gusts corrected by the gain times the
    /// innovation, then flown to the next sample with the gusts held.
    pub fn predict_filtered(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        self.predict_filtered_with(model, t, theta, mi, &self.oe.maneuvers[mi].measured)
    }

    /// [`Self::predict_filtered`] on the measurements `measured` (by fit
    /// output, then sample) in place of the maneuver's own.
    pub fn predict_filtered_with(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
        measured: &[Vec<f64>],
    ) -> Result<Vec<Vec<f64>>, FitError> {
        let oe = &self.oe;
        let md = &oe.maneuvers[mi];
        let gain = self.filter_gain(model, t, theta, mi)?;
        let (x0, inputs) = oe.flight(model, t, theta, mi);
        let (chosen, is_measured) = self.fitted_samples(mi);
        let bias = oe.output_biases(theta, mi);
        let flight = FilteredFlight {
            model,
            gain: &gain,
            x0: &x0,
            hint0: t.hint,
            inputs: &inputs,
            t0_s: md.t0_s,
            dt_s: md.dt_s,
            n: md.n,
            chosen: &chosen,
            measured,
            is_measured: &is_measured,
            bias: &bias,
        };
        fly_filtered(&flight).map_err(|source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source })
    }

    /// The fit's outputs (indices into an outputs row) and which of maneuver
    /// `mi`'s samples are measurements (rows of the fit), per output.
    pub fn fitted_samples(&self, mi: usize) -> (Vec<usize>, Vec<Vec<bool>>) {
        let oe = &self.oe;
        let md = &oe.maneuvers[mi];
        let n_out = oe.outputs.len();
        let chosen = oe.output_index.clone();
        let mut measured = vec![vec![false; md.n]; n_out];
        for b in oe.blocks.iter().filter(|b| b.maneuver == mi) {
            for &k in &b.samples {
                measured[b.output][k] = true;
            }
        }
        (chosen, measured)
    }

    /// Maneuver `mi`'s predictions at `theta` from its trim `t` with `model`:
    /// filtered, or output error's while the filter is off.
    pub fn predict_trimmed(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        if !self.setup.is_active() {
            return self.oe.predict_trimmed(model, t, theta, mi);
        }
        self.oe.count_simulation();
        self.predict_filtered(model, t, theta, mi)
    }

    /// Every maneuver's predictions at `theta`, kept for the next call at the
    /// same parameters.
    pub fn predictions(&self, theta: &DVector<f64>) -> Result<Arc<Predictions>, FitError> {
        self.last_predictions
            .get_or(theta, || self.oe.predictions_by(theta, |m, t, x, mi| self.predict_trimmed(m, t, x, mi)))
    }
}

impl<M: Model> LeastSquaresProblem for FilterErrorProblem<M> {
    type Error = FitError;

    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        self.oe.bounds()
    }

    fn scales(&self) -> DVector<f64> {
        self.oe.scales()
    }

    fn step_tested(&self) -> Vec<bool> {
        self.oe.step_tested()
    }

    /// The innovations (the prior rows after them).
    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let y = self.predictions(theta)?;
        self.oe.residuals_of(&y, theta)
    }

    /// By the spec's method: the filter's variational equations, one pass per
    /// maneuver ([`Self::jacobian_filtered`]; output error's while the filter
    /// is off), or finite differences of the filtered predictions, each with
    /// its own gain (the gain's dependence on the parameters is in them); a
    /// bias enters the innovations and with them every corrected state, and is
    /// differenced like the rest.
    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        if self.oe.spec.options.sensitivities == SensitivityMethod::Variational {
            // (while the filter is off the predictions are output error's)
            if !self.setup.is_active() {
                return self.oe.jacobian_variational(theta, difference);
            }
            return self.jacobian_filtered(theta, difference);
        }
        let base = match difference {
            Difference::Forward => Some(self.predictions(theta)?),
            Difference::Central => None,
        };
        self.oe.differences_of(theta, base, |m, t, x, mi| self.predict_trimmed(m, t, x, mi), false)
    }

    /// Through a filter no parameter's sensitivities are exact.
    fn exact_params(&self) -> Vec<bool> {
        vec![false; self.oe.params.len()]
    }

    fn simulations(&self) -> u64 {
        self.oe.simulations()
    }
}
