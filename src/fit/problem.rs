//! The output-error problem: the maneuvers, the parameters and the stacked rows,
//! and the predictions and residuals at a parameter vector.
//!
//! For each maneuver the model is trimmed at the maneuver's condition as the record
//! shows it (airspeed, climb rate, heading and altitude over the trim segment), the
//! lag and bar states are flown through the run's measured history up to the
//! window, the measured pilot inputs are flown (by default as changes from the
//! record's own trim on top of the model's trim, so that the model starts in trim
//! with the pilot's inputs), and every chosen output channel is compared sample
//! for sample.  The parameters are in [`super::params`], the maneuvers' data in
//! [`crate::dynamics::maneuver`], the sensitivities in [`super::sensitivity`],
//! the noise weights in [`crate::lsq::noise`].
//!
//! The other time-domain estimators wrap this problem and share its
//! maneuvers, parameters and rows: the filter-error method
//! ([`super::filter::FilterErrorProblem`]) flies them through a Kalman filter,
//! the fit in both domains ([`super::joint::JointProblem`]) adds the sweeps'
//! frequency-response rows.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use nalgebra::DVector;
use rayon::prelude::*;

use super::error::FitError;
use super::params::{Param, ParamKind, parameters};
use super::spec::{FitSpec, Inputs};
use crate::coeffs::Coefficients;
use crate::dynamics::maneuver::ManeuverData;
use crate::dynamics::sim::{
    LagHistorySample, SampledInputs, SimOptions, Trajectory, fly_lags, simulate, simulate_outputs,
};
use crate::dynamics::trim::{TrimResult, trim};
use crate::lsq::jacobian::{BlockJacobian, Difference};
use crate::lsq::solver::LeastSquaresProblem;
use crate::model::Uh1h;
use crate::record::FlightRecord;
use crate::record::channels::{Channel, Outputs};
use crate::record::maneuver::Maneuver;
use crate::record::noise::record_noise_sigma;
use crate::state::{Axis, Controls, LagState, State};

/// The rows of the stacked residual vector: for each maneuver and output, the
/// sample indices with a measurement.
#[derive(Debug, Clone)]
pub struct RowBlock {
    pub maneuver: usize,
    pub output: usize,
    pub samples: Vec<usize>,
    pub first_row: usize,
}

/// The output-error problem.
pub struct OutputErrorProblem {
    pub base: Coefficients,
    pub spec: FitSpec,
    pub params: Vec<Param>,
    pub maneuvers: Vec<ManeuverData>,
    pub outputs: Vec<Channel>,
    pub blocks: Vec<RowBlock>,
    /// Data rows (without the prior rows).
    pub n_data_rows: usize,
    /// Parameters with priors, in order (their rows follow the data rows).
    pub prior_params: Vec<usize>,
    pub density_altitude_ft: f64,
    /// Measurement noise of each output, 1 sigma (residual units), estimated from
    /// the record alone ([`record_noise_sigma`]): the weights of the sensitivity
    /// analysis before the fit, when the residuals still hold the model's error.
    pub noise_sigma: Vec<f64>,
    /// Each output's resampling ratio (time-base rate over its sensor's rate):
    /// residuals are judged at the sensor's own rate.
    pub sensor_stride: Vec<usize>,
    /// Simulations run, for the benchmark figures.
    pub simulations: AtomicU64,
    /// Where the record's accelerometers are (station, butt line, waterline;
    /// in), if its metadata says: `None` at the c.g.
    pub accelerometer_in: Option<[f64; 3]>,
    /// The last predictions of every maneuver and the parameters they are for.
    last_predictions: PredictionCache,
}

/// The last predictions of every maneuver and the parameters they are for: the
/// solver asks for the residuals at an iterate, then for the sensitivities
/// there, whose forward differences start from the same predictions.
#[derive(Debug, Default)]
pub struct PredictionCache(Mutex<Option<(DVector<f64>, Arc<Predictions>)>>);

impl PredictionCache {
    /// The predictions at `theta`: those kept, if they are for `theta`, else
    /// `predict`'s (then kept).
    pub fn get_or(
        &self,
        theta: &DVector<f64>,
        predict: impl FnOnce() -> Result<Predictions, FitError>,
    ) -> Result<Arc<Predictions>, FitError> {
        if let Ok(last) = self.0.lock()
            && let Some((at, y)) = last.as_ref()
            && at == theta
        {
            return Ok(Arc::clone(y));
        }
        let y = Arc::new(predict()?);
        if let Ok(mut last) = self.0.lock() {
            *last = Some((theta.clone(), Arc::clone(&y)));
        }
        Ok(y)
    }

    /// Drop the kept predictions (what they were computed with has changed).
    pub fn forget(&self) {
        if let Ok(mut last) = self.0.lock() {
            *last = None;
        }
    }
}

/// The models of a fit's maneuvers at one parameter vector.
pub struct Models {
    models: Vec<Uh1h>,
    of_maneuver: Vec<usize>,
}

impl Models {
    /// The model of maneuver `mi`.
    pub fn of(&self, mi: usize) -> &Uh1h {
        &self.models[self.of_maneuver[mi]]
    }
}

/// Predictions of every maneuver: `[maneuver][output][sample]`.
pub type Predictions = Vec<Vec<Vec<f64>>>;

impl OutputErrorProblem {
    /// Prepare the problem from a record and its (selected) maneuvers.
    pub fn new(
        record: &FlightRecord,
        maneuvers: &[Maneuver],
        base: Coefficients,
        spec: &FitSpec,
    ) -> Result<Self, FitError> {
        let dt = record.dt_s;
        let mut data = Vec::new();
        for m in maneuvers {
            data.push(ManeuverData::prepare(record, m, spec.window_span(), &spec.outputs, dt)?);
        }
        if data.is_empty() {
            return Err(FitError::NoManeuvers { record: record.source.clone() });
        }
        let outputs: Vec<Channel> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        if outputs.is_empty() {
            return Err(FitError::NoOutputs {
                outputs: spec.outputs.iter().map(|c| c.name()).collect::<Vec<_>>().join(", "),
                record: record.source.clone(),
            });
        }
        let params = parameters(spec, &base, &data, &outputs)?;
        // Rows.
        let mut blocks = Vec::new();
        let mut row = 0;
        for (mi, m) in data.iter().enumerate() {
            for (oi, ch) in outputs.iter().enumerate() {
                let spec_index = spec.outputs.iter().position(|c| c == ch).unwrap_or(oi);
                let samples: Vec<usize> = (0..m.n).filter(|&k| m.measured[spec_index][k].is_finite()).collect();
                let len = samples.len();
                blocks.push(RowBlock { maneuver: mi, output: oi, samples, first_row: row });
                row += len;
            }
        }
        // Measured outputs in `outputs` order only.
        for m in data.iter_mut() {
            // (`outputs` are the spec's outputs that the record has, in its order)
            let keep: Vec<usize> = outputs.iter().filter_map(|c| spec.outputs.iter().position(|s| s == c)).collect();
            m.measured = keep.iter().map(|&i| m.measured[i].clone()).collect();
            m.measured_trim = keep.iter().map(|&i| m.measured_trim[i]).collect();
        }
        let prior_params = params.iter().enumerate().filter(|(_, p)| p.prior.is_some()).map(|(i, _)| i).collect();
        let density_altitude_ft = record.metadata.density_altitude_ft.unwrap_or(0.0);
        let sensor_stride: Vec<usize> = outputs
            .iter()
            .map(|c| {
                let rate_hz = record.provenance.channels.get(c).map(|p| p.rate_hz).unwrap_or(0.0);
                if rate_hz > 0.0 { ((1.0 / dt) / rate_hz).round().max(1.0) as usize } else { 1 }
            })
            .collect();
        let noise_sigma = sensor_stride
            .iter()
            .enumerate()
            .map(|(o, &stride)| record_noise_sigma(data.iter().map(|m| m.measured[o].as_slice()), stride))
            .collect();
        Ok(Self {
            base,
            spec: spec.clone(),
            params,
            maneuvers: data,
            outputs,
            blocks,
            n_data_rows: row,
            prior_params,
            density_altitude_ft,
            noise_sigma,
            sensor_stride,
            simulations: AtomicU64::new(0),
            accelerometer_in: record.metadata.accelerometer_in,
            last_predictions: PredictionCache::default(),
        })
    }

    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// The rows: the data rows, then one per prior.
    pub fn n_rows(&self) -> usize {
        self.n_data_rows + self.prior_params.len()
    }

    /// Count one simulation (for the benchmark figures).
    pub fn count_simulation(&self) {
        self.simulations.fetch_add(1, Ordering::Relaxed);
    }

    /// Starting parameter vector.
    pub fn initial(&self) -> DVector<f64> {
        DVector::from_iterator(self.params.len(), self.params.iter().map(|p| p.initial))
    }

    /// The coefficient set at a parameter vector (ties follow their leaders): the
    /// fitted set, with the schedules of scheduled coefficients.
    pub fn coefficients_at(&self, theta: &DVector<f64>) -> Result<Coefficients, FitError> {
        let mut c = self.base.clone();
        let mut scheduled: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
        for (p, v) in self.params.iter().zip(theta.iter()) {
            let ParamKind::Coefficient { name, ties, point } = &p.kind else { continue };
            match point {
                None => {
                    c.set_scalar(name, *v)?;
                    for (t, ratio) in ties {
                        c.set_scalar(t, v * ratio)?;
                    }
                }
                Some(pt) => match scheduled.iter_mut().find(|(n, ..)| n == name) {
                    Some((_, _, values)) => values[pt.index] = *v,
                    None => {
                        // Points without a parameter (no maneuver flies them) keep
                        // the starting set's value there.
                        let start = self.base.scalar(name)?;
                        let mut values: Vec<f64> = pt
                            .points_kt
                            .iter()
                            .map(|&kt| self.base.schedule(name).map_or(start, |s| s.at(kt)))
                            .collect();
                        values[pt.index] = *v;
                        scheduled.push((name.clone(), pt.points_kt.clone(), values));
                    }
                },
            }
        }
        // The `delay` extension's delays are the fit's delay parameters.
        if c.structure().delay_s.is_some() {
            for (p, v) in self.params.iter().zip(theta.iter()) {
                if let ParamKind::Delay { axis } = p.kind {
                    c.set_scalar(crate::coeffs::structure::DELAY_NAMES[axis.index()], *v)?;
                }
            }
        }
        for (name, points, values) in scheduled {
            let s = crate::coeffs::Schedule::new(&name, points, values).map_err(|message| {
                FitError::Spec(super::spec::SpecError::Invalid {
                    origin: self.spec.origin.clone(),
                    message: format!("schedule `{name}` at the current parameters: {message}"),
                })
            })?;
            c = c.with_schedule(s)?;
        }
        Ok(c)
    }

    /// The coefficient set that flies maneuver `mi` at `theta`: the fitted set taken
    /// at the maneuver's condition.
    pub fn coefficients_for(&self, theta: &DVector<f64>, mi: usize) -> Result<Coefficients, FitError> {
        let c = self.coefficients_at(theta)?;
        if !c.is_scheduled() {
            return Ok(c);
        }
        Ok(c.at_airspeed(self.maneuvers[mi].condition_kt())?)
    }

    /// The model of every maneuver at `theta`: one model where no coefficient is
    /// scheduled, else one per condition.
    pub fn models_at(&self, theta: &DVector<f64>) -> Result<Models, FitError> {
        let c = self.coefficients_at(theta)?;
        let build = |kt: f64| -> Result<Uh1h, FitError> {
            Uh1h::at_condition(&c, kt, self.density_altitude_ft).map(without_input_delay).map_err(FitError::Model)
        };
        if !c.is_scheduled() {
            return Ok(Models { models: vec![build(0.0)?], of_maneuver: vec![0; self.maneuvers.len()] });
        }
        let mut speeds: Vec<f64> = Vec::new();
        let mut of_maneuver = Vec::with_capacity(self.maneuvers.len());
        for md in &self.maneuvers {
            let kt = md.condition_kt();
            let k = match speeds.iter().position(|&s| s == kt) {
                Some(k) => k,
                None => {
                    speeds.push(kt);
                    speeds.len() - 1
                }
            };
            of_maneuver.push(k);
        }
        let models = speeds.into_iter().map(build).collect::<Result<_, _>>()?;
        Ok(Models { models, of_maneuver })
    }

    /// The model that flies maneuver `mi` at `theta`.
    pub fn model_for(&self, theta: &DVector<f64>, mi: usize) -> Result<Uh1h, FitError> {
        let c = self.coefficients_for(theta, mi)?;
        Uh1h::from_coeffs_at(&c, self.density_altitude_ft).map(without_input_delay).map_err(FitError::Model)
    }

    /// The input delays a flight starts from: the set's `delay` extension's
    /// (the fit's delay parameters replace them).
    fn set_delays(&self) -> [f64; 4] {
        self.base.structure().delay_s.unwrap_or([0.0; 4])
    }

    /// Simulated outputs of one maneuver at `theta` (model units, `outputs` order,
    /// biases included): `[output][sample]`.
    pub fn predict_maneuver(&self, model: &Uh1h, theta: &DVector<f64>, mi: usize) -> Result<Vec<Vec<f64>>, FitError> {
        let t = self.trim_maneuver(model, mi)?;
        self.predict_trimmed(model, &t, theta, mi)
    }

    /// The model's trim at maneuver `mi`'s condition.  Its environment (which
    /// every flight from it carries) holds the record's accelerometer position
    /// (station, butt line, waterline; in): the model's specific force is
    /// compared there, its lever arm from the model's own c.g.
    pub fn trim_maneuver(&self, model: &Uh1h, mi: usize) -> Result<TrimResult, FitError> {
        let md = &self.maneuvers[mi];
        let mut t =
            trim(model, &md.request).map_err(|source| FitError::Trim { maneuver: md.maneuver.name.clone(), source })?;
        t.environment.accelerometer_in = self.accelerometer_in;
        Ok(t)
    }

    /// The controls of maneuver `mi` as the model flies them: the measured sample
    /// `u` (as a change from the record's trim on top of the model's trim
    /// `trim_controls`, or as measured) plus the maneuver's control `offset`.
    fn flown(&self, mi: usize, trim_controls: &Controls, offset: &Controls, u: &Controls) -> Controls {
        let md = &self.maneuvers[mi];
        let mut out = Controls::default();
        for axis in Axis::ALL {
            let tm = trim_controls.get(axis);
            let base = match self.spec.options.inputs {
                Inputs::Deltas => u.get(axis) - md.trim_inputs.get(axis) + tm,
                Inputs::Absolute => u.get(axis),
            };
            let flown = if base.is_finite() { base } else { tm };
            out.set(axis, flown + offset.get(axis));
        }
        out
    }

    /// Maneuver `mi`'s control offsets at `theta`.
    pub fn control_offset(&self, theta: &DVector<f64>, mi: usize) -> Controls {
        let mut offset = Controls::default();
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::ControlOffset { maneuver, axis } = p.kind
                && maneuver == mi
            {
                offset.set(axis, *v);
            }
        }
        offset
    }

    /// The flight of maneuver `mi` at `theta` from its trim `t`: the initial state
    /// (trim, lag and bar history, offsets), the inputs as flown, the options.
    pub fn flight(
        &self,
        model: &Uh1h,
        t: &TrimResult,
        theta: &DVector<f64>,
        mi: usize,
    ) -> (State, SampledInputs, SimOptions) {
        let md = &self.maneuvers[mi];
        let mut delay = self.set_delays();
        let offset = self.control_offset(theta, mi);
        // The lags and the bar carry the history of the run into the window.
        let mut x0 = t.state.with_lags(self.lag_states(model, theta, mi, &t.controls, &offset, &t.state));
        for (p, v) in self.params.iter().zip(theta.iter()) {
            match p.kind {
                ParamKind::Delay { axis } => delay[axis.index()] = *v,
                ParamKind::InitialCondition { maneuver, state } if maneuver == mi => x0[state] += v,
                _ => {}
            }
        }
        // The rotor's extension states start settled on the flight's first state
        // (its lags flown through the history, its offsets).
        if let Some(first) = md.inputs.first() {
            let u0 = self.flown(mi, &t.controls, &offset, first);
            if let Ok(settled) = model.settle_rotor(&x0, &u0, &t.environment, t.evaluation.main_rotor.lambda) {
                x0 = settled;
            }
        }
        let samples: Vec<Controls> = match self.spec.options.inputs {
            Inputs::Deltas => md
                .inputs
                .iter()
                .map(|u| {
                    let mut c = Controls::default();
                    for axis in Axis::ALL {
                        c.set(axis, u.get(axis) - md.trim_inputs.get(axis) + t.controls.get(axis));
                    }
                    c
                })
                .collect(),
            Inputs::Absolute => md.inputs.clone(),
        };
        let inputs = SampledInputs { t0_s: md.t0_s, dt_s: md.dt_s, samples, offset, delay_s: delay };
        let opts = SimOptions { dt_s: md.dt_s, env: t.environment, ..SimOptions::default() };
        (x0, inputs, opts)
    }

    /// The whole simulated flight of maneuver `mi` at `theta` (every state: the
    /// path and attitude for the 3-D view of a recording).
    pub fn trajectory(&self, theta: &DVector<f64>, mi: usize) -> Result<Trajectory, FitError> {
        let model = self.model_for(theta, mi)?;
        let t = self.trim_maneuver(&model, mi)?;
        let md = &self.maneuvers[mi];
        let (x0, inputs, opts) = self.flight(&model, &t, theta, mi);
        simulate(&model, &x0, t.evaluation.main_rotor.lambda, &inputs, md.t0_s, md.n - 1, &opts)
            .map_err(|source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source })
    }

    /// [`Self::predict_maneuver`] from a trim already computed with `model`.
    pub fn predict_trimmed(
        &self,
        model: &Uh1h,
        t: &TrimResult,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        self.count_simulation();
        let md = &self.maneuvers[mi];
        let (x0, inputs, opts) = self.flight(model, t, theta, mi);
        let mut out = Vec::new();
        simulate_outputs(model, &x0, t.evaluation.main_rotor.lambda, &inputs, md.t0_s, md.n - 1, &opts, &mut out)
            .map_err(|source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source })?;
        Ok(self.measured_outputs(&out, theta, mi))
    }

    /// The fit's outputs of maneuver `mi` from a simulation's output rows: the
    /// chosen channels, biases added (`[output][sample]`).
    pub fn measured_outputs(&self, out: &[Outputs], theta: &DVector<f64>, mi: usize) -> Vec<Vec<f64>> {
        let bias = self.output_biases(theta, mi);
        self.outputs
            .iter()
            .zip(bias)
            .map(|(c, b)| {
                let k = c.output_index().unwrap_or(0);
                out.iter().map(|o| o[k] + b).collect()
            })
            .collect()
    }

    /// Each fit output's measurement bias in maneuver `mi` at `theta`.
    pub fn output_biases(&self, theta: &DVector<f64>, mi: usize) -> Vec<f64> {
        let mut bias = vec![0.0; self.outputs.len()];
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::Bias { channel, maneuver } = p.kind
                && maneuver.is_none_or(|m| m == mi)
                && let Some(oi) = self.outputs.iter().position(|c| *c == channel)
            {
                bias[oi] += v;
            }
        }
        bias
    }

    /// Drop the kept predictions (what they were computed with has changed).
    pub fn forget_predictions(&self) {
        self.last_predictions.forget();
    }

    /// The lag and bar states at the window's start.
    ///
    /// The aircraft is flown, not parked, before the input: the stabilizer bar
    /// still holds the rates of the last seconds (τ_B ≈ 3 s) and the control-axis
    /// and collective lags the pilot's last movements.  So the model's own lag and
    /// bar equations ([`Uh1h::lag_derivatives`], eqs. 25-28 and 32-33) are flown
    /// by the simulation's integrator through the measured history of the run up
    /// to the window's first sample (rates less their estimated sensor biases;
    /// controls as the model flies them, interpolated as a simulation
    /// interpolates them), from their steady state at the run's first sample.
    pub fn lag_states(
        &self,
        model: &Uh1h,
        theta: &DVector<f64>,
        mi: usize,
        trim_controls: &Controls,
        offset: &Controls,
        x_trim: &State,
    ) -> LagState {
        let md = &self.maneuvers[mi];
        self.lag_states_through(model, theta, mi, trim_controls, offset, x_trim, &md.history_controls, &md.history_pq)
    }

    /// [`Self::lag_states`] through the history `history_controls`,
    /// `history_pq` (as measured, or with another draw of their sensors' noise).
    #[allow(clippy::too_many_arguments)]
    pub fn lag_states_through(
        &self,
        model: &Uh1h,
        theta: &DVector<f64>,
        mi: usize,
        trim_controls: &Controls,
        offset: &Controls,
        x_trim: &State,
        history_controls: &[Controls],
        history_pq: &[(f64, f64)],
    ) -> LagState {
        if history_controls.len() < 2 {
            return x_trim.lags();
        }
        let (mut bp, mut bq) = (0.0, 0.0);
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::Bias { channel, maneuver } = p.kind
                && maneuver.is_none_or(|m| m == mi)
            {
                match channel {
                    Channel::P => bp += v,
                    Channel::Q => bq += v,
                    _ => {}
                }
            }
        }
        let history: Vec<LagHistorySample> = history_controls
            .iter()
            .enumerate()
            .map(|(k, uc)| {
                let (p, q) = history_pq.get(k).copied().unwrap_or((bp, bq));
                LagHistorySample {
                    controls: self.flown(mi, trim_controls, offset, uc),
                    p_rad_s: p - bp,
                    q_rad_s: q - bq,
                }
            })
            .collect();
        let start = model.steady_lags(&history[0].controls, 0.0, 0.0);
        fly_lags(model, start, &history, self.maneuvers[mi].dt_s, SimOptions::default().method)
    }

    /// Predictions of every maneuver at `theta`, in parallel.
    pub fn predict_all(&self, theta: &DVector<f64>) -> Result<Predictions, FitError> {
        Ok(self.predictions(theta)?.as_ref().clone())
    }

    /// [`Self::predict_all`], shared: the last parameters' predictions are kept and
    /// not flown again.
    pub fn predictions(&self, theta: &DVector<f64>) -> Result<Arc<Predictions>, FitError> {
        self.last_predictions
            .get_or(theta, || self.predictions_by(theta, |m, t, x, mi| self.predict_trimmed(m, t, x, mi)))
    }

    /// Every maneuver's predictions at `theta` by `predict` (from the maneuver's
    /// model and its trim), in parallel.
    pub fn predictions_by<F>(&self, theta: &DVector<f64>, predict: F) -> Result<Predictions, FitError>
    where
        F: Fn(&Uh1h, &TrimResult, &DVector<f64>, usize) -> Result<Vec<Vec<f64>>, FitError> + Sync,
    {
        let models = self.models_at(theta)?;
        (0..self.maneuvers.len())
            .into_par_iter()
            .map(|mi| {
                let model = models.of(mi);
                let t = self.trim_maneuver(model, mi)?;
                predict(model, &t, theta, mi)
            })
            .collect()
    }

    /// Stacked residuals z - y (model units; prior rows (mean - theta)/sigma last).
    pub fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let y = self.predictions(theta)?;
        self.residuals_of(&y, theta)
    }

    /// Residuals from given predictions, the prior rows at `theta`.
    pub fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let mut r = DVector::zeros(self.n_rows());
        for b in &self.blocks {
            let z = &self.maneuvers[b.maneuver].measured[b.output];
            let p = &y[b.maneuver][b.output];
            for (i, &k) in b.samples.iter().enumerate() {
                r[b.first_row + i] = z[k] - p[k];
            }
        }
        for (i, &pi) in self.prior_params.iter().enumerate() {
            if let Some(pr) = self.params[pi].prior {
                r[self.n_data_rows + i] = (pr.mean - theta[pi]) / pr.sigma;
            }
        }
        Ok(r)
    }

    /// Output channel of each data row (index into `outputs`); prior rows are
    /// `None`.
    pub fn row_channels(&self) -> Vec<Option<usize>> {
        let mut v = vec![None; self.n_rows()];
        for b in &self.blocks {
            for i in 0..b.samples.len() {
                v[b.first_row + i] = Some(b.output);
            }
        }
        v
    }

    /// The parameters that move maneuver `mi`, in parameter order.
    pub fn maneuver_params(&self, mi: usize) -> Vec<usize> {
        self.params.iter().enumerate().filter(|(_, p)| p.kind.moves(mi)).map(|(j, _)| j).collect()
    }

    /// Rows of maneuver `mi`: (first row, number of rows).
    pub fn maneuver_rows(&self, mi: usize) -> (usize, usize) {
        let mut it = self.blocks.iter().filter(|b| b.maneuver == mi);
        let first = it.next().map(|b| (b.first_row, b.samples.len())).unwrap_or((0, 0));
        let end = self
            .blocks
            .iter()
            .filter(|b| b.maneuver == mi)
            .map(|b| b.first_row + b.samples.len())
            .max()
            .unwrap_or(first.0);
        (first.0, end - first.0)
    }
}

impl LeastSquaresProblem for OutputErrorProblem {
    type Error = FitError;

    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        let p = &self.params;
        (
            DVector::from_iterator(p.len(), p.iter().map(|p| p.lower)),
            DVector::from_iterator(p.len(), p.iter().map(|p| p.upper)),
        )
    }

    fn scales(&self) -> DVector<f64> {
        DVector::from_iterator(self.params.len(), self.params.iter().map(|p| p.scale))
    }

    fn step_tested(&self) -> Vec<bool> {
        self.params.iter().map(|p| p.kind.is_model()).collect()
    }

    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        OutputErrorProblem::residuals(self, theta)
    }

    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        self.jacobian_with(theta, difference)
    }

    fn exact_params(&self) -> Vec<bool> {
        self.params.iter().map(|p| matches!(p.kind, ParamKind::Bias { .. })).collect()
    }

    fn simulations(&self) -> u64 {
        self.simulations.load(Ordering::Relaxed)
    }
}

/// A model whose `delay` extension a fit flies as its input delays instead
/// (the sampled inputs carry them, the variational pass differentiates them).
fn without_input_delay(mut m: Uh1h) -> Uh1h {
    m.input_delay_s = [0.0; 4];
    m
}
