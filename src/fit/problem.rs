//! The output-error problem: the maneuvers, the parameters and the stacked rows,
//! and the predictions and residuals at a parameter vector.
//!
//! For each maneuver the model ([`Model`]) is trimmed at the maneuver's
//! condition as the record shows it (airspeed, climb rate, heading and altitude
//! over the trim segment), its memory of the run before the window is flown
//! through the measured history ([`Model::start`]: the UH-1H's lags and
//! stabilizer bar), the measured inputs are flown (by default as changes from
//! the record's own trim on top of the model's trim, so that the model starts
//! in trim with the pilot's inputs), and every chosen output channel is
//! compared sample for sample.  The parameters are in [`super::params`], the
//! maneuvers' data in [`crate::dynamics::maneuver`], the sensitivities in
//! [`super::sensitivity`], the noise weights in [`crate::lsq::noise`].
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
use crate::dynamics::maneuver::{Channels, ManeuverData};
use crate::dynamics::sim::{SampledInputs, SimOptions, Trajectory, simulate, simulate_outputs};
use crate::lsq::jacobian::{BlockJacobian, Difference};
use crate::lsq::solver::LeastSquaresProblem;
use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::record::maneuver::Maneuver;
use crate::record::noise::record_noise_sigma;
use crate::system::{Dynamics, History, Model, ParameterSet, Rows, TrimPoint};

/// The rows of the stacked residual vector: for each maneuver and output, the
/// sample indices with a measurement.
#[derive(Debug, Clone)]
pub struct RowBlock {
    pub maneuver: usize,
    pub output: usize,
    pub samples: Vec<usize>,
    pub first_row: usize,
}

/// The output-error problem of a model `M`.
pub struct OutputErrorProblem<M: Model> {
    /// The model, flown where the record was.
    pub model: M,
    pub base: M::Set,
    pub spec: FitSpec,
    pub params: Vec<Param>,
    pub maneuvers: Vec<ManeuverData>,
    pub outputs: Vec<Channel>,
    /// Each fit output's index among the model's outputs.
    pub output_index: Vec<usize>,
    pub blocks: Vec<RowBlock>,
    /// Data rows (without the prior rows).
    pub n_data_rows: usize,
    /// Parameters with priors, in order (their rows follow the data rows).
    pub prior_params: Vec<usize>,
    /// Measurement noise of each output, 1 sigma (residual units), estimated from
    /// the record alone ([`record_noise_sigma`]): the weights of the sensitivity
    /// analysis before the fit, when the residuals still hold the model's error.
    pub noise_sigma: Vec<f64>,
    /// Each output's resampling ratio (time-base rate over its sensor's rate):
    /// residuals are judged at the sensor's own rate.
    pub sensor_stride: Vec<usize>,
    /// Simulations run, for the benchmark figures.
    pub simulations: AtomicU64,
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

/// The dynamics of a fit's maneuvers at one parameter vector.
pub struct Models<D> {
    models: Vec<D>,
    of_maneuver: Vec<usize>,
}

impl<D> Models<D> {
    /// The dynamics of maneuver `mi`.
    pub fn of(&self, mi: usize) -> &D {
        &self.models[self.of_maneuver[mi]]
    }
}

/// Predictions of every maneuver: `[maneuver][output][sample]`.
pub type Predictions = Vec<Vec<Vec<f64>>>;

/// The dynamics of a problem's model.
pub type DynamicsOf<M> = <M as Model>::Dynamics;

/// The record channels of the model's signals named `names`, or the
/// maneuver's error naming the first that is none.
fn channels_of<'a>(names: impl Iterator<Item = &'a str>) -> Result<Vec<Channel>, String> {
    names.map(|n| Channel::of_name(n).ok_or_else(|| n.to_string())).collect()
}

impl<M: Model> OutputErrorProblem<M> {
    /// Prepare the problem of `model` from a record and its (selected)
    /// maneuvers, from the set `base`.
    pub fn new(
        record: &FlightRecord,
        maneuvers: &[Maneuver],
        model: M,
        base: M::Set,
        spec: &FitSpec,
    ) -> Result<Self, FitError> {
        let dt = record.dt_s;
        // The model's signals at the starting set: what its inputs, outputs
        // and disturbances are is the model's, not the set's.
        let probe = model.undelayed(&base, 0.0).map_err(FitError::Model)?;
        let signals = probe.signals().clone();
        let first = maneuvers.first().map(|m| m.name.clone()).unwrap_or_default();
        let inputs = channels_of(signals.inputs.iter().map(|s| s.name.as_ref())).map_err(|input| {
            crate::dynamics::maneuver::ManeuverError::UnknownInput { maneuver: first.clone(), input }
        })?;
        let history = channels_of(model.history_outputs().iter().copied()).map_err(|input| {
            crate::dynamics::maneuver::ManeuverError::UnknownInput { maneuver: first.clone(), input }
        })?;
        let channels = Channels { inputs, outputs: spec.outputs.clone(), history };
        let mut data = Vec::new();
        for m in maneuvers {
            data.push(ManeuverData::prepare(record, m, spec.window_span(), &channels, dt)?);
        }
        if data.is_empty() {
            return Err(FitError::NoManeuvers { record: record.source.clone() });
        }
        // (the spec's outputs that the record has and the model computes, in
        // its order)
        let outputs: Vec<Channel> = spec
            .outputs
            .iter()
            .copied()
            .filter(|c| record.channels.contains_key(c) && signals.output(c.name()).is_some())
            .collect();
        if outputs.is_empty() {
            return Err(FitError::NoOutputs {
                outputs: spec.outputs.iter().map(|c| c.name()).collect::<Vec<_>>().join(", "),
                record: record.source.clone(),
            });
        }
        let output_index: Vec<usize> = outputs.iter().filter_map(|c| signals.output(c.name())).collect();
        let params = parameters(spec, &base, &signals, &data, &outputs)?;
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
            let keep: Vec<usize> = outputs.iter().filter_map(|c| spec.outputs.iter().position(|s| s == c)).collect();
            m.measured = keep.iter().map(|&i| m.measured[i].clone()).collect();
            m.measured_trim = keep.iter().map(|&i| m.measured_trim[i]).collect();
        }
        let prior_params = params.iter().enumerate().filter(|(_, p)| p.prior.is_some()).map(|(i, _)| i).collect();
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
            model,
            base,
            spec: spec.clone(),
            params,
            maneuvers: data,
            outputs,
            output_index,
            blocks,
            n_data_rows: row,
            prior_params,
            noise_sigma,
            sensor_stride,
            simulations: AtomicU64::new(0),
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

    /// The parameter set at a parameter vector (ties follow their leaders): the
    /// fitted set, with the schedules of scheduled parameters.
    pub fn coefficients_at(&self, theta: &DVector<f64>) -> Result<M::Set, FitError> {
        let mut c = self.base.clone();
        let mut scheduled: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
        for (p, v) in self.params.iter().zip(theta.iter()) {
            let ParamKind::Coefficient { name, ties, point } = &p.kind else { continue };
            match point {
                None => {
                    c.set_value(name, *v)?;
                    for (t, ratio) in ties {
                        c.set_value(t, v * ratio)?;
                    }
                }
                Some(pt) => match scheduled.iter_mut().find(|(n, ..)| n == name) {
                    Some((_, _, values)) => values[pt.index] = *v,
                    None => {
                        // Points without a parameter (no maneuver flies them) keep
                        // the starting set's value there.
                        let start = self.base.value(name)?;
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
        // The set's own input delays are the fit's delay parameters.
        if c.input_delays_s().is_some() {
            for (p, v) in self.params.iter().zip(theta.iter()) {
                if let ParamKind::Delay { input } = p.kind {
                    c.set_input_delay(input, *v)?;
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

    /// The parameter set that flies maneuver `mi` at `theta`: the fitted set
    /// taken at the maneuver's condition.
    pub fn coefficients_for(&self, theta: &DVector<f64>, mi: usize) -> Result<M::Set, FitError> {
        let c = self.coefficients_at(theta)?;
        if !c.is_scheduled() {
            return Ok(c);
        }
        Ok(c.at_airspeed(self.maneuvers[mi].condition_kt())?)
    }

    /// The dynamics of every maneuver at `theta`: one where no parameter is
    /// scheduled, else one per condition.
    pub fn models_at(&self, theta: &DVector<f64>) -> Result<Models<DynamicsOf<M>>, FitError> {
        let c = self.coefficients_at(theta)?;
        let build =
            |kt: f64| -> Result<DynamicsOf<M>, FitError> { self.model.undelayed(&c, kt).map_err(FitError::Model) };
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

    /// The dynamics that fly maneuver `mi` at `theta`.
    pub fn model_for(&self, theta: &DVector<f64>, mi: usize) -> Result<DynamicsOf<M>, FitError> {
        let c = self.coefficients_for(theta, mi)?;
        self.model.undelayed(&c, self.maneuvers[mi].condition_kt()).map_err(FitError::Model)
    }

    /// The input delays a flight starts from: the set's own (the fit's delay
    /// parameters replace them).
    fn set_delays(&self, n_inputs: usize) -> Vec<f64> {
        self.base.input_delays_s().unwrap_or_else(|| vec![0.0; n_inputs])
    }

    /// Simulated outputs of one maneuver at `theta` (model units, `outputs` order,
    /// biases included): `[output][sample]`.
    pub fn predict_maneuver(
        &self,
        model: &DynamicsOf<M>,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        let t = self.trim_maneuver(model, mi)?;
        self.predict_trimmed(model, &t, theta, mi)
    }

    /// The model's trim at maneuver `mi`'s condition.
    pub fn trim_maneuver(&self, model: &DynamicsOf<M>, mi: usize) -> Result<TrimPoint, FitError> {
        let md = &self.maneuvers[mi];
        self.model
            .trim(model, &md.request)
            .map_err(|source| FitError::Trim { maneuver: md.maneuver.name.clone(), source })
    }

    /// The inputs of maneuver `mi` as the model flies them: the measured sample
    /// `u` (as a change from the record's trim on top of the model's trim
    /// `trim_inputs`, or as measured) plus the maneuver's input `offset`.
    fn flown(&self, mi: usize, trim_inputs: &[f64], offset: &[f64], u: &[f64]) -> Vec<f64> {
        self.flown_iter(mi, trim_inputs, offset, u).collect()
    }

    /// [`Self::flown`], one input after the other.
    fn flown_iter<'a>(
        &'a self,
        mi: usize,
        trim_inputs: &'a [f64],
        offset: &'a [f64],
        u: &'a [f64],
    ) -> impl Iterator<Item = f64> + 'a {
        let md = &self.maneuvers[mi];
        (0..trim_inputs.len()).map(move |k| {
            let tm = trim_inputs[k];
            let base = match self.spec.options.inputs {
                Inputs::Deltas => u[k] - md.trim_inputs[k] + tm,
                Inputs::Absolute => u[k],
            };
            let flown = if base.is_finite() { base } else { tm };
            flown + offset[k]
        })
    }

    /// Maneuver `mi`'s input offsets at `theta`, one per model input.
    pub fn control_offset(&self, theta: &DVector<f64>, mi: usize) -> Vec<f64> {
        let mut offset = vec![0.0; self.maneuvers[mi].input_channels.len()];
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::ControlOffset { maneuver, input } = p.kind
                && maneuver == mi
            {
                offset[input] = *v;
            }
        }
        offset
    }

    /// The flight of maneuver `mi` at `theta` from its trim `t`: the initial state
    /// (trim, the model's memory of the history, offsets), the inputs as flown.
    pub fn flight(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
    ) -> (Vec<f64>, SampledInputs) {
        let md = &self.maneuvers[mi];
        let nu = t.inputs.len();
        let mut delay = self.set_delays(nu);
        let offset = self.control_offset(theta, mi);
        // The model's memory carries the history of the run into the window.
        let mut x0 = self.start_state(model, theta, mi, t, &offset, &md.history_inputs, &md.history_outputs);
        for (p, v) in self.params.iter().zip(theta.iter()) {
            match p.kind {
                ParamKind::Delay { input } => delay[input] = *v,
                ParamKind::InitialCondition { maneuver, state } if maneuver == mi => x0[state] += v,
                _ => {}
            }
        }
        // The states the model takes as settled start so on the flight's first
        // state (its memory flown through the history, its offsets).
        if let Some(first) = md.inputs.first() {
            let u0 = self.flown(mi, &t.inputs, &offset, first);
            self.model.settle(model, &mut x0, &u0, t.hint);
        }
        let samples = match self.spec.options.inputs {
            Inputs::Deltas => {
                let mut rows = Rows::with_capacity(nu, md.inputs.len());
                let mut row = vec![0.0; nu];
                for u in md.inputs.iter() {
                    for k in 0..nu {
                        row[k] = u[k] - md.trim_inputs[k] + t.inputs[k];
                    }
                    rows.push(&row);
                }
                rows
            }
            Inputs::Absolute => md.inputs.clone(),
        };
        let inputs = SampledInputs { t0_s: md.t0_s, dt_s: md.dt_s, samples, offset, delay_s: delay };
        (x0, inputs)
    }

    /// The simulation's options of maneuver `mi`.
    pub fn sim_options(&self, mi: usize) -> SimOptions {
        SimOptions { dt_s: self.maneuvers[mi].dt_s, ..SimOptions::default() }
    }

    /// The whole simulated flight of maneuver `mi` at `theta` (every state: the
    /// path and attitude for the 3-D view of a recording).
    pub fn trajectory(&self, theta: &DVector<f64>, mi: usize) -> Result<Trajectory, FitError> {
        let model = self.model_for(theta, mi)?;
        let t = self.trim_maneuver(&model, mi)?;
        let md = &self.maneuvers[mi];
        let (x0, inputs) = self.flight(&model, &t, theta, mi);
        simulate(&model, &x0, t.hint, &inputs, md.t0_s, md.n - 1, &self.sim_options(mi))
            .map_err(|source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source })
    }

    /// The fitted model's pose at each sample of maneuver `mi` at `theta`
    /// (north, east, down from the first sample, and the attitude angles),
    /// where the model's states say it; empty where they do not.
    pub fn poses(&self, theta: &DVector<f64>, mi: usize) -> Result<Vec<[f64; 6]>, FitError> {
        let model = self.model_for(theta, mi)?;
        let traj = self.trajectory(theta, mi)?;
        let poses: Option<Vec<[f64; 6]>> = traj.states.iter().map(|x| model.pose(x)).collect();
        let Some(poses) = poses else { return Ok(Vec::new()) };
        let Some(first) = poses.first().copied() else { return Ok(Vec::new()) };
        Ok(poses.into_iter().map(|p| [p[0] - first[0], p[1] - first[1], p[2] - first[2], p[3], p[4], p[5]]).collect())
    }

    /// [`Self::predict_maneuver`] from a trim already computed with `model`.
    pub fn predict_trimmed(
        &self,
        model: &DynamicsOf<M>,
        t: &TrimPoint,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        self.count_simulation();
        let md = &self.maneuvers[mi];
        let (x0, inputs) = self.flight(model, t, theta, mi);
        let mut out = Rows::default();
        simulate_outputs(model, &x0, t.hint, &inputs, md.t0_s, md.n - 1, &self.sim_options(mi), &mut out)
            .map_err(|source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source })?;
        Ok(self.measured_outputs(&out, theta, mi))
    }

    /// The fit's outputs of maneuver `mi` from a simulation's output rows: the
    /// chosen channels, biases added (`[output][sample]`).
    pub fn measured_outputs(&self, out: &Rows, theta: &DVector<f64>, mi: usize) -> Vec<Vec<f64>> {
        let bias = self.output_biases(theta, mi);
        self.output_index.iter().zip(bias).map(|(&k, b)| out.iter().map(|o| o[k] + b).collect()).collect()
    }

    /// Each fit output's measurement bias in maneuver `mi` at `theta`.
    pub fn output_biases(&self, theta: &DVector<f64>, mi: usize) -> Vec<f64> {
        // (a perturbation model's outputs are changes from the record's trim)
        let mut bias = if self.model.perturbation() {
            self.maneuvers[mi].measured_trim.iter().map(|v| if v.is_finite() { *v } else { 0.0 }).collect()
        } else {
            vec![0.0; self.outputs.len()]
        };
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

    /// The state maneuver `mi`'s flight starts from, before its offsets: the
    /// trim `t` with the model's memory flown through the history
    /// `history_inputs` (as measured, or with another draw of their sensors'
    /// noise), as the model flies them with the maneuver's trim and input
    /// `offset`, and `history_outputs` (the channels [`Model::history_outputs`]
    /// names), each less its estimated bias at `theta`.
    // Arguments: the maneuver's trim and its history rows, borrowed from the caller's buffers on the prediction's path.
    #[allow(clippy::too_many_arguments)]
    pub fn start_state(
        &self,
        model: &DynamicsOf<M>,
        theta: &DVector<f64>,
        mi: usize,
        t: &TrimPoint,
        offset: &[f64],
        history_inputs: &Rows,
        history_outputs: &Rows,
    ) -> Vec<f64> {
        let md = &self.maneuvers[mi];
        let nh = md.history_channels.len();
        let mut bias = vec![0.0; nh];
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::Bias { channel, maneuver } = p.kind
                && maneuver.is_none_or(|m| m == mi)
                && let Some(h) = md.history_channels.iter().position(|c| *c == channel)
            {
                bias[h] += v;
            }
        }
        let n = history_inputs.len();
        let mut inputs = Vec::with_capacity(n * t.inputs.len());
        let mut outputs = Vec::with_capacity(n * nh);
        for (k, u) in history_inputs.iter().enumerate() {
            inputs.extend(self.flown_iter(mi, &t.inputs, offset, u));
            // (a channel the record lacks reads its bias: no rate)
            for (h, b) in bias.iter().enumerate() {
                let z = if k < history_outputs.len() { history_outputs.row(k)[h] } else { *b };
                outputs.push(z - b);
            }
        }
        let history = History { inputs: &inputs, outputs: &outputs, dt_s: md.dt_s };
        self.model.start(model, t, &history)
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
    /// dynamics and its trim), in parallel.
    pub fn predictions_by<F>(&self, theta: &DVector<f64>, predict: F) -> Result<Predictions, FitError>
    where
        F: Fn(&DynamicsOf<M>, &TrimPoint, &DVector<f64>, usize) -> Result<Vec<Vec<f64>>, FitError> + Sync,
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

impl<M: Model> LeastSquaresProblem for OutputErrorProblem<M> {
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
