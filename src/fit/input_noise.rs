//! Output error with the control sensors' noise: the estimator for records
//! whose control positions are measured with noise, as real ones are (errors
//! in variables).
//!
//! Output error flies the model through the controls as measured and takes
//! them as exact.  Their noise n then enters the residuals through the model,
//! r = e − G n (G: the outputs' response to the controls), as a slow, colored
//! error that the fit absorbs mostly into each maneuver's own parameters
//! (initial state, control offsets, biases).  What is absorbed moves the
//! estimates, and the residuals no longer show it: the colored-residual
//! correction of [`super::stats`] cannot see it.  The same holds for the
//! measured roll and pitch rates of the seconds before each window, which the
//! stabilizer bar flies to its state at the window's start (τ_B ≈ 3 s of
//! memory).  On the sample's flight test flown again at 40 seeds, output
//! error's 95 % intervals held the truth 80 % of the time (with this
//! estimator, at 200 seeds: 95.0 %).
//!
//! This estimator keeps output error's estimates and iterations and puts the
//! inputs' noise into the covariance, after the input-noise term of the
//! errors-in-variables least-squares covariance (Söderström, *Errors-in-
//! variables methods in system identification*, Automatica 43, 2007; the
//! sandwich form as in Morelli & Klein, *Aircraft System Identification*,
//! 2nd ed., ch. 6):
//!
//! Cov = M⁻¹ (B_r + B_u) M⁻¹,  B_u = E[s sᵀ], s = Jᵀ W² G n,
//!
//! where B_r is the colored-residual meat of the fit's residuals and B_u the
//! covariance of the score the inputs' noise gives.  What the residuals show
//! of the noise is not taken out of B_r: measured over 200 seeds of the
//! sample's flight test, taking it out (B_seen, the colored-residual meat of
//! the noise's own residuals after the fit's projection, (I − H) G n) leaves
//! the bounds short (95 % intervals 92.8 %, RMS z
//! 1.07); without it they hold (95.0 %, RMS z 0.97; docs/estimation.md).
//! The expectations are taken
//! over `draws` realisations of the noise, flown through the model at the
//! estimate: each control's white noise at its sensor's rate, interpolated
//! onto the time base as the ingest does, over the window and the last
//! [`HISTORY_MEMORY_S`] of its history, and the roll and pitch gyros' over
//! that history, each of the size the record shows
//! ([`crate::record::ChannelProvenance::noise_sigma`]).  The window's part is
//! flown by one variational pass per maneuver, the history's through the lags'
//! and the bar's own equations into the window's initial state.  A bound is
//! never reported below the Cramér-Rao bound plus the inputs' part
//! ([`super::stats::analyze`]).  Each parameter's share of its variance from
//! the inputs' noise is reported, and the part of it from the gyros alone
//! (with exact control positions the whole of it: on the sample's flight test
//! with exact controls, the bounds less the gyros' part are output error's to
//! within 0.6 %).
//!
//! Left out: the noise of the trim's mean controls (a constant the control
//! offsets absorb) and of the trim's air data (a second of 10 Hz samples).
//! The errors-in-variables bias (of order σ², the noise's variance) was not
//! found on the sample's flight test: over 200 seeds no coefficient's mean
//! (estimate − truth)/s.e. is beyond ±0.3, so the estimates are output
//! error's.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::error::FitError;
use super::estimator::{Estimator, InputNoiseScores};
use super::problem::{DynamicsOf, OutputErrorProblem, Predictions};
use super::summary::{ControlSensor, InputNoiseSummary, MethodSummary};
use crate::dynamics::sim::{SampledInputs, simulate_outputs};
use crate::dynamics::variational::{Column, InputChange, simulate_sensitivities};
use crate::lsq::jacobian::{BlockJacobian, Difference, spd_inverse};
use crate::lsq::solver::LeastSquaresProblem;
use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::rng::Rng;
use crate::system::{Dynamics, Model, Rows};

/// The noise draws' seed: the same record gives the same bounds.
const SEED: u64 = 0x1A9E_5EED_0C0F_FEE5;

/// The sensors of `record`'s channels `inputs` (the model's inputs, in order)
/// whose noise it shows (finite and positive), at their own rates on its time
/// base.
pub fn control_sensors(record: &FlightRecord, inputs: &[Channel]) -> Vec<ControlSensor> {
    inputs
        .iter()
        .enumerate()
        .filter_map(|(input, c)| {
            let p = record.provenance.channels.get(c)?;
            let sigma_in = p.noise_sigma;
            if !(sigma_in.is_finite() && sigma_in > 0.0) {
                return None;
            }
            Some(ControlSensor { channel: *c, input, sigma_in, stride: stride_of(record, p.rate_hz) })
        })
        .collect()
}

/// A sensor's noise, as a model's history before a window takes it (the
/// UH-1H's roll and pitch gyros, which its stabilizer bar flies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateSensor {
    /// 1 σ, model units.
    pub sigma_rad_s: f64,
    pub stride: usize,
}

/// The noise of `record`'s channels `history` (`None` where the record does
/// not show it).
fn rate_sensors(record: &FlightRecord, history: &[Channel]) -> Vec<Option<RateSensor>> {
    history
        .iter()
        .map(|c| {
            let p = record.provenance.channels.get(c)?;
            let sigma = p.noise_sigma;
            (sigma.is_finite() && sigma > 0.0)
                .then(|| RateSensor { sigma_rad_s: sigma, stride: stride_of(record, p.rate_hz) })
        })
        .collect()
}

/// The seconds of a maneuver's history whose inputs' noise is flown into the
/// model's memory at the window's start: four of the UH-1H bar's time
/// constants (τ_B ≈ 3 s), after which 2 % of it is left.
const HISTORY_MEMORY_S: f64 = 12.0;

/// The samples of `md`'s history whose noise is drawn (the last, the window's
/// first sample, included).
fn history_tail(md: &crate::dynamics::maneuver::ManeuverData) -> usize {
    let keep = (HISTORY_MEMORY_S / md.dt_s).ceil() as usize + 1;
    md.history_inputs.len().min(keep)
}

/// The time base's samples per sample of a sensor of `rate_hz`.
fn stride_of(record: &FlightRecord, rate_hz: f64) -> usize {
    if rate_hz > 0.0 { ((1.0 / record.dt_s) / rate_hz).round().max(1.0) as usize } else { 1 }
}

/// A sensor's white noise (1 σ `sigma`) at its own samples, every `stride`-th
/// sample of the record, linearly interpolated onto the record's samples
/// `first..first + len` as the ingest puts a slower sensor on the time base.
fn sensor_noise(rng: &mut Rng, sigma: f64, stride: usize, first: usize, len: usize) -> Vec<f64> {
    let stride = stride.max(1);
    let first_sample = first / stride;
    let last_sample = (first + len).div_ceil(stride);
    let values: Vec<f64> = (first_sample..=last_sample).map(|_| sigma * rng.normal()).collect();
    (first..first + len)
        .map(|g| {
            let (j, frac) = (g / stride - first_sample, (g % stride) as f64 / stride as f64);
            let a = values[j];
            let b = values.get(j + 1).copied().unwrap_or(a);
            a + frac * (b - a)
        })
        .collect()
}

/// One draw of the noise of a maneuver's measured inputs: the inputs over its
/// window and over the history before it (which the model's memory flies),
/// and the history channels over that history (the UH-1H's roll and pitch
/// rates, which its stabilizer bar flies).
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Per window sample, per input.
    pub window: Rows,
    /// Per history sample (the window's first the last), per input.
    pub history_inputs: Rows,
    /// Per history sample, per history channel (none where the maneuver has
    /// no history of them).
    pub history_outputs: Rows,
}

/// A maneuver's responses to the draws of the inputs' noise, its rows × the
/// draws: (the input sensors', the history channels' sensors').
type BySource = (DMatrix<f64>, DMatrix<f64>);

/// Output error with the input sensors' noise in its bounds.
pub struct InputNoiseProblem<M: Model> {
    pub oe: OutputErrorProblem<M>,
    pub sensors: Vec<ControlSensor>,
    /// The history channels' sensors' noise (the UH-1H's roll and pitch
    /// gyros, which its stabilizer bar's history takes).
    pub rate_sensors: Vec<Option<RateSensor>>,
    /// Noise draws behind the input-noise covariance (0: none; the bounds are
    /// output error's).
    pub draws: usize,
}

impl<M: Model> InputNoiseProblem<M> {
    /// The estimator over `oe`'s maneuvers with the noise of `record`'s
    /// input sensors.
    pub fn new(oe: OutputErrorProblem<M>, record: &FlightRecord) -> Self {
        let draws = oe.spec.options.input_noise_draws;
        let (inputs, history) =
            oe.maneuvers.first().map(|m| (m.input_channels.clone(), m.history_channels.clone())).unwrap_or_default();
        Self { sensors: control_sensors(record, &inputs), rate_sensors: rate_sensors(record, &history), oe, draws }
    }

    /// Draw `k` of the measured inputs' noise of maneuver `mi` (see [`Draw`]).
    pub fn draw(&self, mi: usize, k: usize) -> Draw {
        let md = &self.oe.maneuvers[mi];
        let nu = md.input_channels.len();
        let nh = md.history_channels.len();
        let mut rng = Rng::new(SEED ^ ((mi as u64) << 32) ^ k as u64);
        let h = history_tail(md);
        // (the history ends with the window's first sample)
        let first = md.record_index + 1 - h.max(1);
        let len = md.record_index + md.n - first;
        let mut inputs = vec![vec![0.0; nu]; len];
        for s in &self.sensors {
            let mut rng = rng.fork(s.input as u64 + 1);
            for (x, v) in inputs.iter_mut().zip(sensor_noise(&mut rng, s.sigma_in, s.stride, first, len)) {
                x[s.input] = v;
            }
        }
        let mut history_outputs = vec![vec![0.0; nh]; if md.history_outputs.is_empty() { 0 } else { h }];
        for (i, r) in self.rate_sensors.iter().enumerate() {
            let Some(r) = r else { continue };
            let mut rng = rng.fork(10 + i as u64);
            for (x, v) in history_outputs.iter_mut().zip(sensor_noise(&mut rng, r.sigma_rad_s, r.stride, first, h)) {
                x[i] = v;
            }
        }
        let window = inputs.split_off(len - md.n);
        // (the window's first sample closes the history too)
        let mut history_inputs = inputs;
        if h > 0 {
            history_inputs.push(window[0].clone());
        }
        let rows = |w: usize, v: Vec<Vec<f64>>| Rows::from_rows(w, v).unwrap_or_else(|| Rows::new(w));
        Draw {
            window: rows(nu, window),
            history_inputs: rows(nu, history_inputs),
            history_outputs: rows(nh, history_outputs),
        }
    }

    /// The predictions' change under each draw of the inputs' noise at
    /// `theta`, per maneuver, apart by source: (the inputs', the history
    /// channels'), each its rows (as its block of the sensitivities) × the
    /// draws.  The noise is small (hundredths of an inch): its effect is the
    /// model's linear response, flown for every draw in one variational pass
    /// per maneuver ([`crate::dynamics::variational`]).  The history channels
    /// move only the states the model's memory carries into the window, so
    /// their part is the response to those few states (a column each in the
    /// same pass) times each draw's change of them.  Where the pass cannot fly
    /// the model, by a simulation per draw and source.
    // Long: One pass over the maneuvers with its fallback; the draws, the sources and the columns share its buffers.
    #[allow(clippy::too_many_lines)]
    fn responses(&self, theta: &DVector<f64>) -> Result<Vec<BySource>, FitError> {
        let oe = &self.oe;
        let models = oe.models_at(theta)?;
        let chosen = oe.output_index.clone();
        (0..oe.maneuvers.len())
            .into_par_iter()
            .map(|mi| {
                let md = &oe.maneuvers[mi];
                let model: &DynamicsOf<M> = models.of(mi);
                let n_states = model.signals().states.len();
                let t = oe.trim_maneuver(model, mi)?;
                let (x0, inputs) = oe.flight(model, &t, theta, mi);
                let opts = oe.sim_options(mi);
                let sim_err = |source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source };
                // Each draw's inputs, and its initial state: the model's memory
                // flown through the history with the draw's noise.
                let offset = oe.control_offset(theta, mi);
                let add = |rows: &Rows, noise: &Rows| -> Rows {
                    let mut out = rows.clone();
                    for k in 0..out.len().min(noise.len()) {
                        for (u, dn) in out.row_mut(k).iter_mut().zip(noise.row(k)) {
                            *u += dn;
                        }
                    }
                    out
                };
                // The memory: the last seconds of the history, flown with and
                // without each draw's noise (the UH-1H's lags are linear
                // filters: the difference does not depend on where they start).
                let h = history_tail(md);
                let tail = (h >= 2).then(|| {
                    let hc0 = md.history_inputs.tail(h);
                    let hpq0 = if md.history_outputs.len() >= h {
                        md.history_outputs.tail(h)
                    } else {
                        Rows::new(md.history_channels.len())
                    };
                    let start0 = oe.start_state(model, theta, mi, &t, &offset, &hc0, &hpq0);
                    (hc0, hpq0, start0)
                });
                // Each draw: the window's noisy inputs, and the change of the
                // starting state by the history's input noise and, apart, by
                // its history channels' (the memory is linear: the two add up).
                type Drawn = (SampledInputs, Vec<f64>, Vec<f64>);
                let drawn: Vec<Drawn> = (0..self.draws)
                    .map(|k| {
                        let d = self.draw(mi, k);
                        let mut noisy = inputs.clone();
                        noisy.samples = add(&noisy.samples, &d.window);
                        let (dx_c, dx_g) = match &tail {
                            None => (vec![0.0; n_states], vec![0.0; n_states]),
                            Some((hc0, hpq0, start0)) => {
                                let change = |hc: &Rows, hpq: &Rows| -> Vec<f64> {
                                    let s = oe.start_state(model, theta, mi, &t, &offset, hc, hpq);
                                    s.iter().zip(start0).map(|(a, b)| a - b).collect()
                                };
                                let hc = add(hc0, &d.history_inputs);
                                let hpq = add(hpq0, &d.history_outputs);
                                let dx_g = if d.history_outputs.as_flat().iter().any(|v| *v != 0.0) {
                                    change(hc0, &hpq)
                                } else {
                                    vec![0.0; n_states]
                                };
                                (change(&hc, hpq0), dx_g)
                            }
                        };
                        (noisy, dx_c, dx_g)
                    })
                    .collect();
                // The starting states the history channels move (the bar's, and
                // any lag the rates feed): a unit column each.
                let moved: Vec<usize> = (0..n_states).filter(|&i| drawn.iter().any(|(_, _, g)| g[i] != 0.0)).collect();
                let (first_row, n_rows) = oe.maneuver_rows(mi);
                let mut v = DMatrix::zeros(n_rows, self.draws);
                let mut vg = DMatrix::zeros(n_rows, self.draws);
                let fill = |m: &mut DMatrix<f64>, k: usize, series: &dyn Fn(usize) -> Vec<f64>| {
                    for b in oe.blocks.iter().filter(|b| b.maneuver == mi) {
                        let y = series(b.output);
                        for (i, &s) in b.samples.iter().enumerate() {
                            m[(b.first_row - first_row + i, k)] = y[s];
                        }
                    }
                };
                let mut columns: Vec<Column<DynamicsOf<M>>> = drawn
                    .iter()
                    .map(|(inp, dx_c, _)| Column {
                        dx0: dx_c.clone(),
                        inputs: InputChange::Perturbed(inp),
                        model: None,
                        lower: None,
                        eps: 1.0,
                    })
                    .collect();
                columns.extend(moved.iter().map(|&i| Column {
                    dx0: (0..n_states).map(|j| if j == i { 1.0 } else { 0.0 }).collect(),
                    inputs: InputChange::None,
                    model: None,
                    lower: None,
                    eps: 1.0,
                }));
                oe.count_simulation();
                let pass = simulate_sensitivities(
                    model,
                    &x0,
                    t.hint,
                    &inputs,
                    md.t0_s,
                    md.n - 1,
                    &opts,
                    &columns,
                    &chosen,
                    model.refresh_steps(),
                );
                match pass {
                    Ok(sens) => {
                        for k in 0..self.draws {
                            fill(&mut v, k, &|o| sens.series(k, o).to_vec());
                        }
                        // The history channels' part: the starting states'
                        // responses times each draw's change of them.
                        if !moved.is_empty() {
                            let mut unit = DMatrix::zeros(n_rows, moved.len());
                            for c in 0..moved.len() {
                                fill(&mut unit, c, &|o| sens.series(self.draws + c, o).to_vec());
                            }
                            let change = DMatrix::from_fn(moved.len(), self.draws, |c, k| drawn[k].2[moved[c]]);
                            vg = unit * change;
                        }
                    }
                    Err(_) => {
                        // (a model the pass does not fly: a simulation per draw and source)
                        let mut out = Rows::default();
                        let mut fly = |x0: &[f64], inputs: &SampledInputs| -> Result<Vec<Vec<f64>>, FitError> {
                            oe.count_simulation();
                            simulate_outputs(model, x0, t.hint, inputs, md.t0_s, md.n - 1, &opts, &mut out)
                                .map_err(sim_err)?;
                            Ok(oe.measured_outputs(&out, theta, mi))
                        };
                        let nominal = fly(&x0, &inputs)?;
                        let moved_by = |dx: &[f64]| -> Vec<f64> { x0.iter().zip(dx).map(|(a, b)| a + b).collect() };
                        for (k, (inp, dx_c, dx_g)) in drawn.iter().enumerate() {
                            let y = fly(&moved_by(dx_c), inp)?;
                            fill(&mut v, k, &|o| y[o].iter().zip(&nominal[o]).map(|(a, b)| a - b).collect());
                            if !moved.is_empty() {
                                let y = fly(&moved_by(dx_g), &inputs)?;
                                fill(&mut vg, k, &|o| y[o].iter().zip(&nominal[o]).map(|(a, b)| a - b).collect());
                            }
                        }
                    }
                }
                Ok((v, vg))
            })
            .collect()
    }

    /// The scores of the inputs' noise at `theta` (see the module's
    /// documentation), with the sensitivities `jac` and the row weights `w`:
    /// their covariance whole, and the gyros' part alone.
    pub fn scores(
        &self,
        theta: &DVector<f64>,
        jac: &BlockJacobian,
        w: &DVector<f64>,
    ) -> Result<Option<InputNoiseScores>, FitError> {
        if (self.sensors.is_empty() && self.rate_sensors.iter().all(Option::is_none)) || self.draws == 0 {
            return Ok(None);
        }
        let n = jac.n_params;
        let k_draws = self.draws;
        let v = self.responses(theta)?;
        // s_k = Jᵀ W² v_k, every draw at once, block by block, by source.
        let parts: Vec<(Vec<usize>, DMatrix<f64>, DMatrix<f64>)> = jac
            .blocks
            .par_iter()
            .map(|blk| {
                let nr = blk.j.nrows();
                let wb = w.rows(blk.first_row, nr);
                let mut jt = blk.j.transpose();
                for (mut col, &wi) in jt.column_iter_mut().zip(wb.iter()) {
                    col *= wi * wi;
                }
                let (vc, vg) = &v[blk.maneuver];
                (blk.cols.clone(), &jt * vc, &jt * vg)
            })
            .collect();
        let mut s_c = DMatrix::<f64>::zeros(n, k_draws);
        let mut s_g = DMatrix::<f64>::zeros(n, k_draws);
        for (cols, part_c, part_g) in parts {
            for (a, &c) in cols.iter().enumerate() {
                for k in 0..k_draws {
                    s_c[(c, k)] += part_c[(a, k)];
                    s_g[(c, k)] += part_g[(a, k)];
                }
            }
        }
        let s = &s_c + &s_g;
        let whole = &s * s.transpose() / k_draws as f64;
        let gyros = &s_g * s_g.transpose() / k_draws as f64;
        let (m, _) = jac.normal_equations(w, &DVector::zeros(w.len()));
        let cov_cr = spd_inverse(&m);
        Ok(Some(InputNoiseScores { whole, gyros, draws: k_draws, information: m, covariance_cr: cov_cr }))
    }
}

impl<M: Model> LeastSquaresProblem for InputNoiseProblem<M> {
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

    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        self.oe.residuals(theta)
    }

    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        self.oe.sensitivities(theta, difference)
    }

    fn exact_params(&self) -> Vec<bool> {
        self.oe.exact_params()
    }

    fn simulations(&self) -> u64 {
        self.oe.simulations()
    }
}

impl<M: Model> Estimator for InputNoiseProblem<M> {
    type Model = M;
    const METHOD: crate::fit::spec::Method = crate::fit::spec::Method::InputNoise;
    const DOMAIN: crate::fit::spec::Domain = crate::fit::spec::Domain::Time;

    fn output_error(&self) -> &OutputErrorProblem<M> {
        &self.oe
    }

    fn output_error_mut(&mut self) -> &mut OutputErrorProblem<M> {
        &mut self.oe
    }

    fn predict_all(&self, theta: &DVector<f64>) -> Result<Predictions, FitError> {
        self.oe.predict_all(theta)
    }

    fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        self.oe.residuals_of(y, theta)
    }

    fn statistics_jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        self.oe.jacobian(theta)
    }

    fn input_noise_scores(
        &self,
        theta: &DVector<f64>,
        jac: &BlockJacobian,
        w: &DVector<f64>,
    ) -> Result<Option<InputNoiseScores>, FitError> {
        self.scores(theta, jac, w)
    }

    fn reuse_jacobian(&self, j: &BlockJacobian, from: &Self) -> Option<BlockJacobian> {
        self.oe.reuse_jacobian(j, &from.oe)
    }

    fn summary(
        &self,
        _theta_start: &DVector<f64>,
        _theta: &DVector<f64>,
        _r: &DVector<f64>,
        _noise: &crate::lsq::noise::NoiseModel,
        _std_errors: &[f64],
    ) -> Result<MethodSummary, FitError> {
        Ok(MethodSummary::InputNoise(InputNoiseSummary {
            sensors: self.sensors.clone(),
            history: self
                .oe
                .maneuvers
                .first()
                .map(|m| m.history_channels.clone())
                .unwrap_or_default()
                .into_iter()
                .zip(self.rate_sensors.iter().map(|r| r.map(|r| r.sigma_rad_s)))
                .collect(),
            draws: self.draws,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_sensors_noise_is_white_at_its_samples_and_interpolated_between() {
        // A 50 Hz sensor on a 100 Hz base, the window starting between two of
        // its samples.
        let (sigma, first, len) = (0.01, 7, 40_000);
        let x = sensor_noise(&mut Rng::new(5), sigma, 2, first, len);
        assert_eq!(x.len(), len);
        let at = |even: bool| -> Vec<f64> {
            x.iter().enumerate().filter(|(i, _)| ((first + i) % 2 == 0) == even).map(|(_, v)| *v).collect()
        };
        let var = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64;
        let (samples, between) = (at(true), at(false));
        assert!((var(&samples) / (sigma * sigma) - 1.0).abs() < 0.03, "{}", var(&samples));
        assert!((var(&between) / (0.5 * sigma * sigma) - 1.0).abs() < 0.03, "{}", var(&between));
        // Between two samples, their mean; from one sample to the next, no
        // correlation.
        for i in 1..len - 1 {
            if (first + i) % 2 == 1 {
                assert!((x[i] - 0.5 * (x[i - 1] + x[i + 1])).abs() < 1e-15);
            }
        }
        let lag: f64 = samples.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (samples.len() - 1) as f64;
        assert!(lag.abs() < 0.03 * sigma * sigma, "{lag}");
        // One seed, one draw.
        assert_eq!(x, sensor_noise(&mut Rng::new(5), sigma, 2, first, len));
        assert_ne!(x, sensor_noise(&mut Rng::new(6), sigma, 2, first, len));
    }

    #[test]
    fn a_sensor_at_the_base_rate_is_white_on_every_sample() {
        let x = sensor_noise(&mut Rng::new(9), 2.0, 1, 0, 20_000);
        let var = x.iter().map(|a| a * a).sum::<f64>() / x.len() as f64;
        let lag = x.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (x.len() - 1) as f64;
        assert!((var / 4.0 - 1.0).abs() < 0.03 && lag.abs() < 0.1, "{var} {lag}");
    }
}
