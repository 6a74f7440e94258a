//! The output-error problem: parameters, maneuvers, predictions, sensitivities.
//!
//! For each maneuver the model is trimmed at the maneuver's condition as the record
//! shows it (airspeed, climb rate, heading and altitude over the trim segment), the
//! measured pilot inputs are flown (by default as changes from the record's own trim
//! on top of the model's trim, so that the model starts in trim with the pilot's
//! inputs), and every chosen output channel is compared sample for sample.
//!
//! Parameters are model coefficients (shared by all maneuvers, hover and forward
//! flight alike), input time delays (shared), measurement biases (global or per
//! maneuver) and per-maneuver initial-condition offsets.  Sensitivities are central
//! differences, computed in parallel over parameters and maneuvers; those of the
//! biases are exact (a bias moves its channel one for one).

use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::FitError;
use super::spec::{BiasMode, FitSpec, Inputs, Prior};
use crate::channels::Channel;
use crate::coeffs::Coefficients;
use crate::maneuver::Maneuver;
use crate::model::Uh1h;
use crate::record::FlightRecord;
use crate::sim::{SampledInputs, SimOptions, simulate_outputs};
use crate::state::{Controls, STATE_NAMES, State};
use crate::trim::{TrimRequest, trim};

/// What a parameter is.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamKind {
    /// A model coefficient (dotted name) and the coefficients tied to it, with their
    /// ratio to it in the starting set.
    Coefficient { name: String, ties: Vec<(String, f64)> },
    /// Input time delay of one control (index in collective, long, lat, pedal).
    Delay { control: usize },
    /// Measurement bias of an output channel, for one maneuver or all.
    Bias { channel: Channel, maneuver: Option<usize> },
    /// Offset of one initial state of one maneuver.
    InitialCondition { maneuver: usize, state: usize },
    /// Offset of one control (index in collective, long, lat, pedal) over one
    /// maneuver: the record's trim segment is not exactly the aircraft's trim.
    ControlOffset { maneuver: usize, control: usize },
}

/// One estimated parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub kind: ParamKind,
    /// Name for reports (`tail_rotor.T4`, `bias.p_rad_s`, `m03.ic.q_rad_s`).
    pub label: String,
    /// Unit of its value (coefficients: the file's).
    pub unit: String,
    pub initial: f64,
    pub lower: f64,
    pub upper: f64,
    pub prior: Option<Prior>,
    /// Central-difference step.
    pub step: f64,
    /// Typical magnitude, for relative tests.
    pub scale: f64,
}

/// One maneuver prepared for the fit.
#[derive(Debug, Clone)]
pub struct ManeuverData {
    pub maneuver: Maneuver,
    /// Window: first sample time, step, samples.
    pub t0_s: f64,
    pub dt_s: f64,
    pub n: usize,
    /// Index of the window's first sample in the record.
    pub record_index: usize,
    /// Measured controls over the window.
    pub inputs: Vec<Controls>,
    /// Mean measured controls over the trim before the window.
    pub trim_inputs: Controls,
    /// The trim condition the record shows.
    pub request: TrimRequest,
    /// Measured outputs over the window, per spec output (NaN = missing).
    pub measured: Vec<Vec<f64>>,
    /// Mean measured outputs over the trim segment (for perturbation metrics).
    pub measured_trim: Vec<f64>,
    /// Number of the window's samples before the input onset.
    pub pre_samples: usize,
    /// Measured roll and pitch rates and controls from the start of the data run to
    /// the window: the memory of the lags and the bar (see
    /// [`OutputErrorProblem::lag_states`]).
    pub history_pq: Vec<(f64, f64)>,
    pub history_controls: Vec<Controls>,
}

/// The rows of the stacked residual vector: for each maneuver and output, the
/// sample indices with a measurement.
#[derive(Debug, Clone)]
pub struct RowBlock {
    pub maneuver: usize,
    pub output: usize,
    pub samples: Vec<usize>,
    pub first_row: usize,
}

/// Sensitivities dy/dθ held by maneuver: a maneuver's block has a column only for
/// the parameters that move it (its own biases and initial conditions, and every
/// shared one), so per-maneuver parameters cost no dense storage.
#[derive(Debug, Clone)]
pub struct BlockJacobian {
    pub n_params: usize,
    pub blocks: Vec<JacBlock>,
    /// Prior rows: (row, parameter, d(row)/d(parameter)).
    pub priors: Vec<(usize, usize, f64)>,
}

/// The sensitivities of one maneuver's rows.
#[derive(Debug, Clone)]
pub struct JacBlock {
    pub maneuver: usize,
    pub first_row: usize,
    /// Parameter index of each column.
    pub cols: Vec<usize>,
    /// rows × cols.
    pub j: DMatrix<f64>,
}

impl BlockJacobian {
    /// The weighted normal equations: H = JᵀW²J and b = JᵀW²r, with row weights `w`.
    pub fn normal_equations(&self, w: &DVector<f64>, r: &DVector<f64>) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.n_params;
        let parts: Vec<(DMatrix<f64>, DVector<f64>)> = self
            .blocks
            .par_iter()
            .map(|b| {
                let nr = b.j.nrows();
                let mut jw = b.j.clone();
                let mut rw = DVector::zeros(nr);
                for i in 0..nr {
                    let wi = w[b.first_row + i];
                    jw.row_mut(i).scale_mut(wi);
                    rw[i] = wi * wi * r[b.first_row + i];
                }
                let h = jw.transpose() * &jw;
                let g = b.j.transpose() * rw;
                (h, g)
            })
            .collect();
        let mut h = DMatrix::zeros(n, n);
        let mut g = DVector::zeros(n);
        for (b, (hb, gb)) in self.blocks.iter().zip(parts) {
            for (a, &ca) in b.cols.iter().enumerate() {
                g[ca] += gb[a];
                for (c, &cc) in b.cols.iter().enumerate() {
                    h[(ca, cc)] += hb[(a, c)];
                }
            }
        }
        for &(row, p, d) in &self.priors {
            let wi = w[row];
            h[(p, p)] += wi * wi * d * d;
            g[p] += wi * wi * d * r[row];
        }
        (h, g)
    }
}

/// Finite-difference scheme of the sensitivities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Difference {
    Forward,
    Central,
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
}

/// Noise of a measured signal, 1 sigma, from the signal alone: the robust spread
/// (median absolute value / 0.6745) of x[k] - (x[k-s] + x[k+s]) / 2, divided by
/// sqrt(1.5) (its variance for white noise).  A smooth signal contributes only its
/// curvature, s² dt² x'' / 2, and the median ignores the few samples at input
/// edges.  `stride` is the resampling ratio (time-base rate over the sensor's
/// own): the differences then span independent samples, and of the `stride`
/// phases the one that falls on the sensor's own samples (the largest spread;
/// the others are interpolated and read low) is taken.
pub fn record_noise_sigma<'a>(pieces: impl Iterator<Item = &'a [f64]>, stride: usize) -> f64 {
    let s = stride.max(1);
    let mut d: Vec<Vec<f64>> = vec![Vec::new(); s];
    for x in pieces {
        for k in s..x.len().saturating_sub(s) {
            let v = x[k] - 0.5 * (x[k - s] + x[k + s]);
            if v.is_finite() {
                d[k % s].push(v.abs());
            }
        }
    }
    d.into_iter()
        .filter(|p| !p.is_empty())
        .map(|mut p| {
            let mid = p.len() / 2;
            let (_, median, _) = p.select_nth_unstable_by(mid, f64::total_cmp);
            *median / 0.6745 / 1.5f64.sqrt()
        })
        .fold(f64::NAN, f64::max)
}

fn mean_finite(v: &[f64]) -> f64 {
    let (s, n) = v.iter().filter(|x| x.is_finite()).fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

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
            data.push(Self::prepare(record, m, spec, dt)?);
        }
        if data.is_empty() {
            return Err(FitError::NoManeuvers { record: record.source.clone() });
        }
        let outputs: Vec<Channel> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        if outputs.is_empty() {
            return Err(FitError::Spec(format!(
                "none of the fit's outputs ({:?}) is in {}",
                spec.outputs, record.source
            )));
        }
        // Parameters.
        let mut params = Vec::new();
        for f in &spec.free {
            let v = base.scalar(&f.name).map_err(|e| FitError::Spec(e.to_string()))?;
            let ties = spec
                .ties
                .iter()
                .filter(|t| t.follows == f.name)
                .map(|t| {
                    let tv = base.scalar(&t.name).map_err(|e| FitError::Spec(e.to_string()))?;
                    Ok((t.name.clone(), if v != 0.0 { tv / v } else { 0.0 }))
                })
                .collect::<Result<Vec<_>, FitError>>()?;
            let scale = v.abs().max(0.01 * (f.max - f.min));
            params.push(Param {
                kind: ParamKind::Coefficient { name: f.name.clone(), ties },
                label: f.name.clone(),
                unit: crate::coeffs::unit_of(&f.name).unwrap_or("").to_string(),
                initial: v,
                lower: f.min,
                upper: f.max,
                prior: f.prior,
                step: 1e-4 * scale,
                scale,
            });
        }
        for (ch, d) in &spec.delays {
            let control = Channel::CONTROLS.iter().position(|c| c == ch).unwrap_or(0);
            params.push(Param {
                kind: ParamKind::Delay { control },
                label: format!("delay.{}", ch.name()),
                unit: "s".into(),
                initial: d.initial,
                lower: 0.0,
                upper: d.max,
                prior: None,
                step: 2e-3,
                scale: 0.05,
            });
        }
        for ch in &outputs {
            match spec.biases.get(ch).copied().unwrap_or(BiasMode::None) {
                BiasMode::None => {}
                BiasMode::Global => params.push(bias_param(*ch, None, &data)),
                BiasMode::PerManeuver => {
                    for mi in 0..data.len() {
                        params.push(bias_param(*ch, Some(mi), &data));
                    }
                }
            }
        }
        for (mi, _) in data.iter().enumerate() {
            for &s in &spec.initial_conditions {
                let name = STATE_NAMES[s];
                let (step, scale, bound) = if name.ends_with("_ft_s") {
                    (1e-3, 1.0, 30.0)
                } else if name.ends_with("_rad_s") {
                    (1e-5, 0.01, 0.5)
                } else {
                    (1e-5, 0.01, 0.3)
                };
                params.push(Param {
                    kind: ParamKind::InitialCondition { maneuver: mi, state: s },
                    label: format!("{}.ic.{name}", data[mi].maneuver.name),
                    unit: name.rsplit_once('_').map(|(_, u)| u).unwrap_or("").to_string(),
                    initial: 0.0,
                    lower: -bound,
                    upper: bound,
                    prior: None,
                    step,
                    scale,
                });
            }
        }
        for (mi, _) in data.iter().enumerate() {
            for ch in &spec.control_offsets {
                let control = Channel::CONTROLS.iter().position(|c| c == ch).unwrap_or(0);
                params.push(Param {
                    kind: ParamKind::ControlOffset { maneuver: mi, control },
                    label: format!("{}.offset.{}", data[mi].maneuver.name, ch.name()),
                    unit: "in".into(),
                    initial: 0.0,
                    lower: -1.0,
                    upper: 1.0,
                    prior: None,
                    step: 1e-4,
                    scale: 0.01,
                });
            }
        }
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
            let keep: Vec<usize> =
                outputs.iter().map(|c| spec.outputs.iter().position(|s| s == c).unwrap_or(0)).collect();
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
        })
    }

    fn prepare(record: &FlightRecord, m: &Maneuver, spec: &FitSpec, dt: f64) -> Result<ManeuverData, FitError> {
        let bad = |detail: String| FitError::Maneuver { name: m.name.clone(), detail };
        let run = record.runs.get(m.run).ok_or_else(|| bad("no data run".into()))?;
        let idx = |t: f64| record.t_s.partition_point(|&x| x < t - 1e-9);
        let onset = idx(m.start_s);
        let start = idx(m.start_s - spec.options.pre_input_s).max(run.start);
        let end = idx(m.end_s + 1e-9).min(idx(m.start_s + spec.options.max_window_s)).min(run.end);
        if end <= onset + 10 || onset < start {
            return Err(bad(format!("window {:.2}-{:.2} s is too short", m.start_s, m.end_s)));
        }
        // Trim segment: one second before the window (or what the run has).
        let trim_from = idx(record.t_s[start] - 1.0).max(run.start);
        let trim_range = if start > trim_from { trim_from..start } else { start..onset.max(start + 1) };
        let controls: Vec<&[f64]> = Channel::CONTROLS
            .iter()
            .map(|c| record.channel(*c).ok_or_else(|| bad(format!("no {c} channel"))))
            .collect::<Result<_, _>>()?;
        let mut inputs = Vec::with_capacity(end - start);
        for (k, t) in record.t_s.iter().enumerate().take(end).skip(start) {
            let a = [controls[0][k], controls[1][k], controls[2][k], controls[3][k]];
            if a.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("controls are missing at t = {t:.3} s; an input gap cannot be flown")));
            }
            inputs.push(Controls::from_array(a));
        }
        let trim_inputs = Controls::from_array(std::array::from_fn(|i| mean_finite(&controls[i][trim_range.clone()])));
        if trim_inputs.to_array().iter().any(|v| !v.is_finite()) {
            return Err(bad("no control samples in the trim segment".into()));
        }
        let mean_of = |c: Channel| record.channel(c).map(|v| mean_finite(&v[trim_range.clone()])).unwrap_or(f64::NAN);
        let airspeed = if m.condition == "hover" { 0.0 } else { m.airspeed_ft_s };
        if !airspeed.is_finite() {
            return Err(bad(format!("no airspeed for the {} condition", m.condition)));
        }
        let climb = mean_of(Channel::ClimbRate);
        let climb = if climb.is_finite() && climb.abs() < 0.5 * airspeed.max(10.0) { climb } else { 0.0 };
        let heading = mean_of(Channel::Psi);
        let altitude = mean_of(Channel::Altitude);
        let request = TrimRequest {
            airspeed_ft_s: airspeed,
            climb_rate_ft_s: if airspeed > 0.5 { climb } else { 0.0 },
            sideslip_rad: 0.0,
            hub_height_ft: None,
            altitude_ft: if altitude.is_finite() { altitude } else { 0.0 },
            track_rad: if heading.is_finite() { heading } else { 0.0 },
        };
        let measured: Vec<Vec<f64>> = spec
            .outputs
            .iter()
            .map(|c| record.channel(*c).map(|v| v[start..end].to_vec()).unwrap_or_else(|| vec![f64::NAN; end - start]))
            .collect();
        let measured_trim = spec.outputs.iter().map(|c| mean_of(*c)).collect();
        Ok(ManeuverData {
            maneuver: m.clone(),
            t0_s: record.t_s[start],
            dt_s: dt,
            n: end - start,
            record_index: start,
            inputs,
            trim_inputs,
            request,
            measured,
            measured_trim,
            pre_samples: onset - start,
            history_pq: {
                let (p, q) = (record.channel(Channel::P), record.channel(Channel::Q));
                match (p, q) {
                    (Some(p), Some(q)) => (run.start..start)
                        .map(|k| {
                            let ok = p[k].is_finite() && q[k].is_finite();
                            if ok { (p[k], q[k]) } else { (0.0, 0.0) }
                        })
                        .collect(),
                    _ => Vec::new(),
                }
            },
            history_controls: (run.start..start)
                .map(|k| {
                    let a = [controls[0][k], controls[1][k], controls[2][k], controls[3][k]];
                    Controls::from_array(a.map(|v| if v.is_finite() { v } else { f64::NAN }))
                })
                .collect(),
        })
    }

    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    pub fn n_rows(&self) -> usize {
        self.n_data_rows + self.prior_params.len()
    }

    /// Starting parameter vector.
    pub fn initial(&self) -> DVector<f64> {
        DVector::from_iterator(self.params.len(), self.params.iter().map(|p| p.initial))
    }

    /// The coefficient set at a parameter vector (ties follow their leaders).
    pub fn coefficients_at(&self, theta: &DVector<f64>) -> Result<Coefficients, FitError> {
        let mut c = self.base.clone();
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::Coefficient { name, ties } = &p.kind {
                c.set_scalar(name, *v).map_err(|e| FitError::Spec(e.to_string()))?;
                for (t, ratio) in ties {
                    c.set_scalar(t, v * ratio).map_err(|e| FitError::Spec(e.to_string()))?;
                }
            }
        }
        Ok(c)
    }

    pub fn model_at(&self, theta: &DVector<f64>) -> Result<Uh1h, FitError> {
        let c = self.coefficients_at(theta)?;
        Uh1h::from_coeffs_at(&c, self.density_altitude_ft).map_err(|e| FitError::Model(e.to_string()))
    }

    /// Simulated outputs of one maneuver at `theta` (model units, `outputs` order,
    /// biases included): `[output][sample]`.
    pub fn predict_maneuver(&self, model: &Uh1h, theta: &DVector<f64>, mi: usize) -> Result<Vec<Vec<f64>>, FitError> {
        let t = self.trim_maneuver(model, mi)?;
        self.predict_trimmed(model, &t, theta, mi)
    }

    /// The model's trim at maneuver `mi`'s condition.
    pub fn trim_maneuver(&self, model: &Uh1h, mi: usize) -> Result<crate::trim::TrimResult, FitError> {
        let md = &self.maneuvers[mi];
        trim(model, &md.request)
            .map_err(|e| FitError::Trim { maneuver: md.maneuver.name.clone(), detail: e.to_string() })
    }

    /// The flight of maneuver `mi` at `theta` from its trim `t`: the initial state
    /// (trim, lag and bar history, offsets), the inputs as flown, the options.
    fn flight(
        &self,
        model: &Uh1h,
        t: &crate::trim::TrimResult,
        theta: &DVector<f64>,
        mi: usize,
    ) -> (State, SampledInputs, SimOptions) {
        let md = &self.maneuvers[mi];
        let mut delay = [0.0; 4];
        let mut offset = [0.0; 4];
        let mut x0 = t.state.to_array();
        // The lags and the bar carry the history of the run into the window.
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::ControlOffset { maneuver, control } = p.kind
                && maneuver == mi
            {
                offset[control] = *v;
            }
        }
        let lags = self.lag_states(model, theta, mi, &t.controls, &offset, &t.state);
        x0[12..18].copy_from_slice(&lags);
        for (p, v) in self.params.iter().zip(theta.iter()) {
            match p.kind {
                ParamKind::Delay { control } => delay[control] = *v,
                ParamKind::InitialCondition { maneuver, state } if maneuver == mi => x0[state] += v,
                ParamKind::ControlOffset { maneuver, control } if maneuver == mi => offset[control] = *v,
                _ => {}
            }
        }
        let samples: Vec<Controls> = match self.spec.options.inputs {
            Inputs::Deltas => {
                let (tm, tr) = (t.controls.to_array(), md.trim_inputs.to_array());
                md.inputs
                    .iter()
                    .map(|u| Controls::from_array(std::array::from_fn(|i| u.to_array()[i] - tr[i] + tm[i])))
                    .collect()
            }
            Inputs::Absolute => md.inputs.clone(),
        };
        let inputs = SampledInputs {
            t0_s: md.t0_s,
            dt_s: md.dt_s,
            samples,
            offset: Controls::from_array(offset),
            delay_s: delay,
        };
        let opts = SimOptions { dt_s: md.dt_s, env: t.environment, ..SimOptions::default() };
        (State::from_array(&x0), inputs, opts)
    }

    /// The whole simulated flight of maneuver `mi` at `theta` (every state: the
    /// path and attitude for the 3-D view of a recording).
    pub fn trajectory(&self, theta: &DVector<f64>, mi: usize) -> Result<crate::sim::Trajectory, FitError> {
        let model = self.model_at(theta)?;
        let t = self.trim_maneuver(&model, mi)?;
        let md = &self.maneuvers[mi];
        let (x0, inputs, opts) = self.flight(&model, &t, theta, mi);
        crate::sim::simulate(&model, &x0, t.evaluation.main_rotor.lambda, &inputs, md.t0_s, md.n - 1, &opts)
            .map_err(|e| FitError::Simulation { maneuver: md.maneuver.name.clone(), detail: e.to_string() })
    }

    /// [`Self::predict_maneuver`] from a trim already computed with `model`.
    pub fn predict_trimmed(
        &self,
        model: &Uh1h,
        t: &crate::trim::TrimResult,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        self.simulations.fetch_add(1, Ordering::Relaxed);
        let md = &self.maneuvers[mi];
        let (x0, inputs, opts) = self.flight(model, t, theta, mi);
        let mut out = Vec::new();
        simulate_outputs(model, &x0, t.evaluation.main_rotor.lambda, &inputs, md.t0_s, md.n - 1, &opts, &mut out)
            .map_err(|e| FitError::Simulation { maneuver: md.maneuver.name.clone(), detail: e.to_string() })?;
        let mut y: Vec<Vec<f64>> = self
            .outputs
            .iter()
            .map(|c| {
                let k = c.output_index().unwrap_or(0);
                out.iter().map(|o| o[k]).collect()
            })
            .collect();
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::Bias { channel, maneuver } = p.kind
                && maneuver.is_none_or(|m| m == mi)
                && let Some(oi) = self.outputs.iter().position(|c| *c == channel)
            {
                for x in y[oi].iter_mut() {
                    *x += v;
                }
            }
        }
        Ok(y)
    }

    /// The lag and bar states at the window's start (state indices 12-17).
    ///
    /// The aircraft is flown, not parked, before the input: the stabilizer bar
    /// still holds the rates of the last seconds (τ_B ≈ 3 s) and the control-axis
    /// and collective lags the pilot's last movements.  So eqs. 25-28 and 32-33 are
    /// integrated over the measured history of the run before the window (rates
    /// less their estimated sensor biases; controls as the model flies them), from
    /// the steady state of the run's first sample.
    pub fn lag_states(
        &self,
        model: &Uh1h,
        theta: &DVector<f64>,
        mi: usize,
        trim_controls: &Controls,
        offset: &[f64; 4],
        x_trim: &State,
    ) -> [f64; 6] {
        let md = &self.maneuvers[mi];
        let fcs = &model.control_system;
        let bar = &model.stabilizer_bar;
        let flown = |u: &Controls| -> Controls {
            let (tm, tr, a) = (trim_controls.to_array(), md.trim_inputs.to_array(), u.to_array());
            Controls::from_array(std::array::from_fn(|i| {
                let base = match self.spec.options.inputs {
                    Inputs::Deltas => a[i] - tr[i] + tm[i],
                    Inputs::Absolute => a[i],
                };
                if base.is_finite() { base + offset[i] } else { tm[i] + offset[i] }
            }))
        };
        let steady =
            [x_trim.a1s_rad, x_trim.b1s_rad, x_trim.a1cb_rad, x_trim.b1cb_rad, x_trim.theta0_rad, x_trim.theta_tr_rad];
        if md.history_controls.is_empty() {
            return steady;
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
        let decay = |tau: f64| if tau > 0.0 { (-md.dt_s / tau).exp() } else { 0.0 };
        let (ab, ac, a0, atr) = (
            decay(bar.tau_b_s),
            decay(fcs.tau_control_axis_s),
            decay(fcs.tau_collective_s),
            decay(fcs.tau_tail_collective_s),
        );
        // Steady at the first history sample.
        let u0 = flown(&md.history_controls[0]);
        let (mut a1cb, mut b1cb) = (0.0, 0.0);
        let (mut a1s, mut b1s) = fcs.cyclic_sum(fcs.cyclic_pilot(u0.long_cyclic_in, u0.lat_cyclic_in), 0.0, 0.0);
        let mut th0 = fcs.collective_command_rad(u0.collective_in);
        let mut thtr = fcs.tail_collective_command_rad(u0.pedal_in);
        for (k, uc) in md.history_controls.iter().enumerate() {
            let u = flown(uc);
            let (p, q) = md.history_pq.get(k).copied().unwrap_or((bp, bq));
            a1cb = ab * a1cb + (1.0 - ab) * (-bar.k_b_s * (p - bp));
            b1cb = ab * b1cb + (1.0 - ab) * (bar.k_b_s * (q - bq));
            let (a1c, b1c) =
                fcs.cyclic_sum(fcs.cyclic_pilot(u.long_cyclic_in, u.lat_cyclic_in), bar.output(a1cb), bar.output(b1cb));
            a1s = ac * a1s + (1.0 - ac) * a1c;
            b1s = ac * b1s + (1.0 - ac) * b1c;
            th0 = a0 * th0 + (1.0 - a0) * fcs.collective_command_rad(u.collective_in);
            thtr = atr * thtr + (1.0 - atr) * fcs.tail_collective_command_rad(u.pedal_in);
        }
        [a1s, b1s, a1cb, b1cb, th0, thtr]
    }

    /// Predictions of every maneuver at `theta`, in parallel.
    pub fn predict_all(&self, theta: &DVector<f64>) -> Result<Vec<Vec<Vec<f64>>>, FitError> {
        let model = self.model_at(theta)?;
        (0..self.maneuvers.len()).into_par_iter().map(|mi| self.predict_maneuver(&model, theta, mi)).collect()
    }

    /// Stacked residuals z - y (model units; prior rows (mean - theta)/sigma last).
    pub fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let y = self.predict_all(theta)?;
        Ok(self.residuals_of(&y, theta))
    }

    /// Residuals from given predictions.
    pub fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> DVector<f64> {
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
        r
    }

    /// Output channel of each data row (index into `outputs`); prior rows are `None`.
    pub fn row_outputs(&self) -> Vec<Option<usize>> {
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
        self.params
            .iter()
            .enumerate()
            .filter(|(_, p)| match p.kind {
                ParamKind::Coefficient { .. } | ParamKind::Delay { .. } => true,
                ParamKind::Bias { maneuver, .. } => maneuver.is_none_or(|m| m == mi),
                ParamKind::InitialCondition { maneuver, .. } | ParamKind::ControlOffset { maneuver, .. } => {
                    maneuver == mi
                }
            })
            .map(|(j, _)| j)
            .collect()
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

    /// Sensitivities of the predictions, dy/dθ, by maneuver, by central differences
    /// (the residuals' Jacobian is the negative; prior rows hold 1/sigma).
    pub fn jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        self.jacobian_with(theta, Difference::Central)
    }

    /// Sensitivities by the chosen differences: forward differences (half the
    /// simulations) steer the iterations, central ones give the statistics.
    pub fn jacobian_with(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        let nm = self.maneuvers.len();
        let cols: Vec<Vec<usize>> = (0..nm).map(|m| self.maneuver_params(m)).collect();
        // Tasks: the (parameter, maneuver) pairs that need simulations.
        let mut tasks = Vec::new();
        for (m, cs) in cols.iter().enumerate() {
            for &j in cs {
                if !matches!(self.params[j].kind, ParamKind::Bias { .. }) {
                    tasks.push((j, m));
                }
            }
        }
        let nominal = self.model_at(theta)?;
        // Parameters that are not coefficients leave the trim alone: trim once.
        let trims: Vec<crate::trim::TrimResult> =
            (0..nm).into_par_iter().map(|m| self.trim_maneuver(&nominal, m)).collect::<Result<_, _>>()?;
        let base: Option<Vec<Vec<Vec<f64>>>> = match difference {
            Difference::Forward => Some(self.predict_all(theta)?),
            Difference::Central => None,
        };
        // ((parameter, maneuver), d(outputs)/d(parameter) per output and sample)
        type Column = ((usize, usize), Vec<Vec<f64>>);
        let columns: Vec<Column> = tasks
            .par_iter()
            .map(|&(j, m)| {
                let p = &self.params[j];
                let (mut lo, mut hi) = (theta.clone(), theta.clone());
                // Stay inside the bounds (one-sided at a bound).
                hi[j] = (theta[j] + p.step).min(p.upper.max(theta[j]));
                lo[j] = (theta[j] - p.step).max(p.lower.min(theta[j]));
                if base.is_some() {
                    // Forward: one side only, the one inside the bounds.
                    if hi[j] > theta[j] {
                        lo[j] = theta[j];
                    } else {
                        hi[j] = theta[j];
                    }
                }
                let span = hi[j] - lo[j];
                let predict = |x: &DVector<f64>| -> Result<Vec<Vec<f64>>, FitError> {
                    if let Some(b) = &base
                        && x[j] == theta[j]
                    {
                        return Ok(b[m].clone());
                    }
                    if matches!(p.kind, ParamKind::Coefficient { .. }) {
                        self.predict_maneuver(&self.model_at(x)?, x, m)
                    } else {
                        self.predict_trimmed(&nominal, &trims[m], x, m)
                    }
                };
                let (yh, yl) = (predict(&hi)?, predict(&lo)?);
                let d =
                    yh.iter().zip(&yl).map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y) / span).collect()).collect();
                Ok(((j, m), d))
            })
            .collect::<Result<_, FitError>>()?;
        let mut blocks: Vec<JacBlock> = (0..nm)
            .map(|m| {
                let (first_row, n_rows) = self.maneuver_rows(m);
                JacBlock { maneuver: m, first_row, cols: cols[m].clone(), j: DMatrix::zeros(n_rows, cols[m].len()) }
            })
            .collect();
        for ((j, m), d) in columns {
            let blk = &mut blocks[m];
            let Some(c) = blk.cols.iter().position(|&x| x == j) else { continue };
            for b in self.blocks.iter().filter(|b| b.maneuver == m) {
                for (i, &k) in b.samples.iter().enumerate() {
                    blk.j[(b.first_row - blk.first_row + i, c)] = d[b.output][k];
                }
            }
        }
        // Biases: exact.
        for blk in blocks.iter_mut() {
            for (c, &j) in blk.cols.clone().iter().enumerate() {
                if let ParamKind::Bias { channel, .. } = self.params[j].kind {
                    for b in
                        self.blocks.iter().filter(|b| b.maneuver == blk.maneuver && self.outputs[b.output] == channel)
                    {
                        for i in 0..b.samples.len() {
                            blk.j[(b.first_row - blk.first_row + i, c)] = 1.0;
                        }
                    }
                }
            }
        }
        let priors = self
            .prior_params
            .iter()
            .enumerate()
            .filter_map(|(i, &pi)| self.params[pi].prior.map(|pr| (self.n_data_rows + i, pi, 1.0 / pr.sigma)))
            .collect();
        Ok(BlockJacobian { n_params: self.params.len(), blocks, priors })
    }
}

fn bias_param(ch: Channel, maneuver: Option<usize>, data: &[ManeuverData]) -> Param {
    // A bias is bounded by what a working sensor could be off by (model units).
    let bound = match ch {
        Channel::P | Channel::Q | Channel::R => 0.05,
        Channel::Phi | Channel::Theta => 0.1,
        Channel::Psi => 2.0 * std::f64::consts::PI,
        Channel::Ax | Channel::Ay | Channel::Az => 3.0,
        Channel::Airspeed | Channel::U | Channel::V | Channel::W | Channel::ClimbRate => 15.0,
        Channel::Altitude => 500.0,
        _ => 1.0,
    };
    let label = match maneuver {
        Some(m) => format!("{}.bias.{}", data[m].maneuver.name, ch.name()),
        None => format!("bias.{}", ch.name()),
    };
    let scale = bound * 0.01;
    Param {
        kind: ParamKind::Bias { channel: ch, maneuver },
        label,
        unit: ch.model_unit().to_string(),
        initial: 0.0,
        lower: -bound,
        upper: bound,
        prior: None,
        step: 0.0,
        scale,
    }
}

#[cfg(test)]
mod tests {
    use super::record_noise_sigma;

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = crate::synth::rng::Rng::new(seed);
        (0..n).map(|_| rng.normal()).collect()
    }

    #[test]
    fn noise_is_read_off_a_smooth_signal() {
        // A 0.01-sigma white noise on a 0.2 Hz, unit-amplitude swing and a step.
        let dt = 0.01;
        let e = noise(4000, 3);
        let x: Vec<f64> = (0..4000)
            .map(|k| {
                let t = k as f64 * dt;
                (0.4 * std::f64::consts::PI * t).sin() + if t > 20.0 { 0.5 } else { 0.0 } + 0.01 * e[k]
            })
            .collect();
        let s = record_noise_sigma([x.as_slice()].into_iter(), 1);
        assert!((s / 0.01 - 1.0).abs() < 0.1, "{s}");
    }

    #[test]
    fn a_resampled_channel_is_read_at_its_own_rate() {
        // 50 Hz samples put on a 100 Hz base by linear interpolation.
        let e = noise(2001, 5);
        let x: Vec<f64> =
            (0..4000).map(|k| if k % 2 == 0 { e[k / 2] } else { 0.5 * (e[k / 2] + e[k / 2 + 1]) }).collect();
        let s = record_noise_sigma([x.as_slice()].into_iter(), 2);
        assert!((s - 1.0).abs() < 0.1, "{s}");
        assert!(record_noise_sigma(std::iter::empty(), 1).is_nan());
    }
}
