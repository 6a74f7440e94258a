//! The frequency responses of a record's sweeps, of the flight and of the
//! model, as CIFER's users compute them.
//!
//! For each sweep (a maneuver of shape `sweep`):
//! - its window runs from two seconds before the onset to the end of its last
//!   cycle; the controls and outputs are block-averaged to a 20 Hz base first
//!   (the same filter on input and output cancels in their ratio, and a sweep to
//!   2.5 Hz has nothing above 10 Hz);
//! - the responses taken are the swept control's on-axis ones (rate and
//!   attitude, or vertical specific force for the collective) and its main
//!   couplings ([`outputs_of`]);
//! - where another control moves too (a pilot's off-axis corrections: a
//!   standard deviation at least [`MOVING_FRACTION`] of the swept control's)
//!   and the output answers it (its partial coherence, [`selected_inputs`]),
//!   the response is conditioned on it ([`super::spectral`]): the MISO step;
//! - windows of [`WINDOWS_S`] (those at most half the record) are combined into
//!   the composite response, on the grid [`grid`].
//!
//! The model's responses are taken two ways at the maneuver's trim (the
//! condition the record shows, the set taken at its airspeed):
//! - (a) linearised: C (jωI − A)⁻¹ B + D at each frequency;
//! - (b) flown: the recorded controls (their deviations from the record's trim,
//!   about the model's trim) fly the nonlinear model, with the simulated pilot's
//!   stabilising feedback on top (an unstable hover flown open loop for a
//!   minute diverges), and the applied controls and the model's outputs pass
//!   through the same pipeline as the flight's.  Identified from the controls
//!   actually applied, the response is the open-loop one.

use nalgebra::Complex;
use thiserror::Error;

use super::{Response, WindowSpectra, conditioned, log_grid, window_spectra};
use crate::dynamics::integrate::Method;
use crate::dynamics::linearize::{LinearSystem, linear_system};
use crate::dynamics::maneuver::{ManeuverData, ManeuverError, WindowSpan};
use crate::dynamics::sim::SimError;
use crate::dynamics::trim::{TrimRequest, trim};
use crate::model::Uh1h;
use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::record::maneuver::{Condition, Maneuver, SWEEP_MAX_S, Shape};
use crate::state::{Axis, Controls, State, StateDot};
use crate::system::Fault;
use crate::tm73254::Uh1hSystem;
use crate::tm73254::system::outputs;

/// Window lengths of the composite response, s (CIFER uses about five, from a
/// few seconds to a good part of the record).
pub const WINDOWS_S: [f64; 5] = [5.0, 8.0, 12.0, 20.0, 30.0];
/// Lowest and highest frequency of the grid, Hz, and its points.
pub const GRID_HZ: (f64, f64, usize) = (0.1, 3.0, 60);
/// A control moves (and the responses are conditioned on it) when its standard
/// deviation over the sweep is at least this fraction of the swept control's.
pub const MOVING_FRACTION: f64 = 0.05;
/// The analysis base: samples are averaged in blocks of a whole number of
/// samples, to this rate or the nearest above it (100 Hz: 20 Hz; 50 Hz: 25 Hz).
pub const ANALYSIS_RATE_HZ: f64 = 20.0;
/// Taken before the sweep's onset, s.
pub const PRE_ONSET_S: f64 = 2.0;

/// The frequency grid of every response.
pub fn grid() -> Vec<f64> {
    log_grid(GRID_HZ.0, GRID_HZ.1, GRID_HZ.2)
}

#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FreqError {
    #[error("sweep `{record}`: no frequency sweep in the record to analyse (its maneuvers: {maneuvers})")]
    NoSweeps { record: String, maneuvers: String },
    #[error("sweep `{record}`: no sweep could be analysed: {why}")]
    NoneAnalysed { record: String, why: String },
    #[error("sweep `{name}`: is a {shape}, not a sweep")]
    NotASweep { name: String, shape: &'static str },
    #[error("sweep `{name}`: the {axis} control does not move in the sweep's window")]
    Still { name: String, axis: &'static str },
    #[error("sweep: its window of the record")]
    Window(#[from] ManeuverError),
    #[error("sweep `{name}`: trim at its condition")]
    Trim {
        name: String,
        #[source]
        source: Fault,
    },
    #[error("sweep `{name}`: the model")]
    Model {
        name: String,
        #[source]
        source: Fault,
    },
    #[error("sweep `{name}`: flying it through the model")]
    Sim {
        name: String,
        #[source]
        source: SimError,
    },
}

/// The outputs analysed for a sweep of `axis`: on-axis first (rate, attitude),
/// then the main couplings.
pub fn outputs_of(axis: Axis) -> &'static [Channel] {
    match axis {
        Axis::Lateral => &[Channel::P, Channel::Phi, Channel::Q],
        Axis::Longitudinal => &[Channel::Q, Channel::Theta, Channel::P],
        Axis::Pedal => &[Channel::R, Channel::Psi],
        Axis::Collective => &[Channel::Az, Channel::R],
    }
}

/// Whether `output` is an on-axis response of a sweep of `axis`.
pub fn on_axis(axis: Axis, output: Channel) -> bool {
    matches!(
        (axis, output),
        (Axis::Lateral, Channel::P | Channel::Phi)
            | (Axis::Longitudinal, Channel::Q | Channel::Theta)
            | (Axis::Pedal, Channel::R | Channel::Psi)
            | (Axis::Collective, Channel::Az)
    )
}

/// One sweep's time histories on the analysis base.
#[derive(Debug, Clone)]
pub struct SweepData {
    pub maneuver: Maneuver,
    /// Step of the analysis base, s.
    pub dt_s: f64,
    /// The record's step, s (the model is flown on it).
    pub record_dt_s: f64,
    /// Controls on the analysis base, in [`Axis::ALL`] order (in).
    pub controls: [Vec<f64>; 4],
    /// The analysed outputs on the analysis base (model units).
    pub outputs: Vec<(Channel, Vec<f64>)>,
    /// The record's controls on its own base (for flying the model).
    pub record_controls: Vec<Controls>,
    pub trim_controls: Controls,
    pub request: TrimRequest,
    /// Outputs the record lacks or has gaps in over the window.
    pub missing: Vec<Channel>,
    /// The flight's motion on the record's base, for the model to track.
    pub track: Track,
}

/// The channels a flown model tracks the flight on (the pilot's feedback).
pub const TRACKED: [Channel; 8] = [
    Channel::P,
    Channel::Q,
    Channel::R,
    Channel::Phi,
    Channel::Theta,
    Channel::Psi,
    Channel::Altitude,
    Channel::ClimbRate,
];

/// The flight's motion over a sweep: the [`TRACKED`] channels per record
/// sample (model units; NaN where missing) and their means over the trim.
#[derive(Debug, Clone, Default)]
pub struct Track {
    pub samples: Vec<[f64; 8]>,
    pub trim: [f64; 8],
}

impl Track {
    /// The flight's deviation from its trim at sample `k` (0 where unknown).
    fn deviation(&self, k: usize) -> [f64; 8] {
        match self.samples.get(k) {
            Some(s) => std::array::from_fn(|i| {
                let d = s[i] - self.trim[i];
                if d.is_finite() { d } else { 0.0 }
            }),
            None => [0.0; 8],
        }
    }
}

/// Block means of `v`, `k` samples each (the last partial block dropped).
fn decimate(v: &[f64], k: usize) -> Vec<f64> {
    v.chunks_exact(k).map(|c| c.iter().sum::<f64>() / k as f64).collect()
}

/// The sweep `m` of `record`, on the analysis base.
pub fn prepare(record: &FlightRecord, m: &Maneuver) -> Result<SweepData, FreqError> {
    if m.shape != Shape::Sweep {
        return Err(FreqError::NotASweep { name: m.name.clone(), shape: m.shape.name() });
    }
    let analysed = outputs_of(m.axis);
    let mut measured = analysed.to_vec();
    measured.extend(TRACKED.iter().filter(|c| !analysed.contains(c)));
    let span = WindowSpan { pre_input_s: PRE_ONSET_S, max_window_s: SWEEP_MAX_S + PRE_ONSET_S };
    let channels = crate::dynamics::maneuver::Channels {
        inputs: Channel::CONTROLS.to_vec(),
        outputs: measured.clone(),
        history: Vec::new(),
    };
    let data = ManeuverData::prepare(record, m, span, &channels, record.dt_s)?;
    // (1e-9: a record at exactly 100 Hz averages blocks of 5, not 4)
    let k = ((1.0 / (ANALYSIS_RATE_HZ * record.dt_s) + 1e-9).floor() as usize).max(1);
    let controls: [Vec<f64>; 4] = std::array::from_fn(|a| {
        let v: Vec<f64> = data.inputs.column(a);
        decimate(&v, k)
    });
    let mut outputs = Vec::new();
    let mut missing = Vec::new();
    if std_dev(&controls[m.axis.index()]) < 1e-6 {
        return Err(FreqError::Still { name: m.name.clone(), axis: m.axis.name() });
    }
    let column = |c: Channel| measured.iter().position(|x| *x == c);
    let track = Track {
        samples: (0..data.inputs.len())
            .map(|k| std::array::from_fn(|i| column(TRACKED[i]).map_or(f64::NAN, |j| data.measured[j][k])))
            .collect(),
        trim: std::array::from_fn(|i| column(TRACKED[i]).map_or(f64::NAN, |j| data.measured_trim[j])),
    };
    for (c, v) in measured.iter().zip(&data.measured).take(analysed.len()) {
        if v.iter().all(|x| x.is_finite()) {
            outputs.push((*c, decimate(v, k)));
        } else {
            missing.push(*c);
        }
    }
    Ok(SweepData {
        maneuver: m.clone(),
        dt_s: record.dt_s * k as f64,
        record_dt_s: record.dt_s,
        controls,
        outputs,
        record_controls: data.inputs.iter().map(|u| Controls::from_array([u[0], u[1], u[2], u[3]])).collect(),
        trim_controls: Controls::from_array([
            data.trim_inputs[0],
            data.trim_inputs[1],
            data.trim_inputs[2],
            data.trim_inputs[3],
        ]),
        request: data.request,
        missing,
        track,
    })
}

impl SweepData {
    /// The airspeed the set is taken at for this sweep, kt: its condition's
    /// nominal one, else the trim airspeed the record shows.
    pub fn condition_kt(&self) -> f64 {
        self.maneuver
            .condition
            .nominal_kt()
            .unwrap_or(self.request.airspeed_ft_s / crate::record::channels::FT_S_PER_KT)
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// The controls that move during a sweep of `swept` (indices in [`Axis::ALL`]
/// order, the swept one included).
pub fn moving_inputs(controls: &[Vec<f64>; 4], swept: usize) -> Vec<usize> {
    let s = std_dev(&controls[swept]);
    (0..4).filter(|&i| i == swept || std_dev(&controls[i]) >= MOVING_FRACTION * s).collect()
}

/// The windows of [`WINDOWS_S`] a record of `duration_s` supports (at most half
/// of it; the shortest always).
pub fn windows_for(duration_s: f64) -> Vec<f64> {
    let mut w: Vec<f64> = WINDOWS_S.iter().copied().filter(|&w| w <= 0.5 * duration_s).collect();
    if w.is_empty() {
        w.push(WINDOWS_S[0].min(0.5 * duration_s));
    }
    w
}

/// The composite windows of the four controls and `outputs` (the controls first
/// in the spectral matrices, then the outputs).
fn windows_of(controls: &[Vec<f64>; 4], outputs: &[&[f64]], dt_s: f64, f_hz: &[f64]) -> Vec<WindowSpectra> {
    let series: Vec<&[f64]> = controls.iter().map(|v| v.as_slice()).chain(outputs.iter().copied()).collect();
    let n = series.iter().map(|s| s.len()).min().unwrap_or(0);
    windows_for(n as f64 * dt_s).iter().map(|&w| window_spectra(&series, dt_s, w, f_hz)).collect()
}

/// One response of a sweep: flight, and the model both ways.
#[derive(Debug, Clone)]
pub struct SweepResponse {
    pub maneuver: String,
    pub condition: Condition,
    /// The trim the model is taken at, and the airspeed its set is resolved at, kt.
    pub request: TrimRequest,
    pub condition_kt: f64,
    pub input: Channel,
    pub output: Channel,
    /// The other controls the response is conditioned on.
    pub conditioned_on: Vec<Channel>,
    /// The other controls that moved, each with its mean partial coherence
    /// with the output and whether it is conditioned on ([`selected_inputs`]).
    pub secondaries: Vec<Secondary>,
    pub flight: Response,
    /// The flight's plain single-input estimate (see [`FlightResponses`]).
    pub single_input: Response,
    /// (a) the linearised model at the maneuver's trim (model units per inch).
    pub linear: Vec<Complex<f64>>,
    /// (b) the nonlinear model flown through the sweep, identified as the flight.
    pub flown: Response,
}

/// The flight's responses of one sweep, one per analysed output.
#[derive(Debug, Clone)]
pub struct FlightResponses {
    /// Conditioned on the other controls that move ([`moving_inputs`]) and
    /// that its output answers ([`selected_inputs`]).
    pub conditioned: Vec<Response>,
    /// The plain single-input estimate, G_xy / G_xx of the swept control alone:
    /// what the conditioned one is judged against (where the inputs move
    /// together, conditioning can do worse than ignoring the others).
    pub single_input: Vec<Response>,
    /// Per output, the controls its conditioned response is conditioned on
    /// (indices in [`Axis::ALL`] order, the swept one included; see
    /// [`selected_inputs`]).
    pub inputs: Vec<Vec<usize>>,
    /// Per output, the other controls that moved and how the choice saw them.
    pub secondaries: Vec<Vec<Secondary>>,
}

/// The partial coherence a secondary control must hold with an output,
/// averaged over the band where the swept control's response is coherent, for
/// that output's response to be conditioned on it.  Measured on the shipped
/// closed-loop sweeps and three more seeds of their plan: a control with no
/// path to the output there (the pedals to the vertical specific force: 0.15
/// and 0.16) reads 0.06-0.20, noise, one the output answers (the pedals to the yaw rate
/// of a collective sweep) 0.7-0.9.  At 0.2 the on-axis responses are as close
/// to the linearised truth as conditioned on every control that moved, or
/// closer, and the frequency-domain fit's estimates closer to the truth with
/// narrower bounds that still hold; at 0.3 its recovery fell outside its bounds
/// more often (RMS z 1.20 against 1.06, both with the flags of the conditioned
/// controls alone; docs/frequency.md).
pub const SECONDARY_COHERENCE: f64 = 0.2;

/// A control that moved during a sweep besides the swept one, as the choice of
/// a response's conditioning saw it ([`selected_inputs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Secondary {
    /// The control's index in [`Axis::ALL`].
    pub input: usize,
    /// Its partial coherence with the output, every other moving control
    /// conditioned out, averaged over the swept response's coherent band (NaN
    /// where it has none).
    pub mean_partial_coherence: f64,
    /// Whether the response is conditioned on it.
    pub conditioned: bool,
    /// Per frequency, its ordinary coherence with the swept control (the
    /// input-to-input coherence CIFER reports; above
    /// [`super::INPUT_CORRELATION_LIMIT`] the two cannot be told apart).
    pub input_coherence: Vec<f64>,
}

/// The controls the response of channel `output` (an index into `windows`'
/// channels) to the `swept` control is conditioned on, and why: the swept one,
/// and each other `moving` control whose partial coherence with the output,
/// every other moving control conditioned out, averages at least
/// [`SECONDARY_COHERENCE`] over the band where the swept control's response
/// conditioned on them all (`all`) is coherent
/// ([`super::metrics::coherent_band`]; every moving control where it has none).
/// A control the output does not answer costs the estimate an average and,
/// where it moves with the sweep, its trust, and leaving it out biases
/// nothing (the conditioned spectra of Bendat & Piersol ch. 7; the threshold
/// is this tool's, measured as [`SECONDARY_COHERENCE`] says).
/// `input_coherence[j]` is control j's coherence with the swept one per
/// frequency ([`input_coherences`]).
pub fn selected_inputs(
    windows: &[WindowSpectra],
    moving: &[usize],
    swept: usize,
    output: usize,
    all: &Response,
    input_coherence: &[Vec<f64>],
) -> (Vec<usize>, Vec<Secondary>) {
    let band = super::metrics::coherent_band(&all.coherence);
    let secondaries: Vec<Secondary> = moving
        .iter()
        .copied()
        .filter(|&j| j != swept)
        .map(|j| {
            let input_coherence = input_coherence.get(j).cloned().unwrap_or_default();
            let Some((a, b)) = band else {
                return Secondary { input: j, mean_partial_coherence: f64::NAN, conditioned: true, input_coherence };
            };
            let c = conditioned(windows, moving, j, output).coherence;
            let finite: Vec<f64> = c[a..=b].iter().copied().filter(|v| v.is_finite()).collect();
            let mean = if finite.is_empty() { f64::NAN } else { finite.iter().sum::<f64>() / finite.len() as f64 };
            // (a control without a finite partial coherence is kept)
            Secondary {
                input: j,
                mean_partial_coherence: mean,
                conditioned: mean.is_nan() || mean >= SECONDARY_COHERENCE,
                input_coherence,
            }
        })
        .collect();
    let inputs = moving
        .iter()
        .copied()
        .filter(|&j| j == swept || secondaries.iter().any(|s| s.input == j && s.conditioned))
        .collect();
    (inputs, secondaries)
}

/// Each control's ordinary coherence with the `swept` one per frequency, from
/// the composite of `windows` (whose first four channels are the controls in
/// [`Axis::ALL`] order); empty for the swept one and those not `moving`.  The
/// same for every output of a sweep: computed once.
pub fn input_coherences(windows: &[WindowSpectra], moving: &[usize], swept: usize) -> Vec<Vec<f64>> {
    (0..4)
        .map(|j| {
            if j != swept && moving.contains(&j) {
                conditioned(windows, &[swept], swept, j).coherence
            } else {
                Vec::new()
            }
        })
        .collect()
}

/// The flight's responses of one sweep, from one set of spectral matrices:
/// each output's conditioned on the controls [`selected_inputs`] chooses for
/// it, its input correlation (and flag) taken over every control that moved.
pub fn flight_responses(data: &SweepData, f_hz: &[f64]) -> FlightResponses {
    let swept = data.maneuver.axis.index();
    let outs: Vec<&[f64]> = data.outputs.iter().map(|(_, v)| v.as_slice()).collect();
    let moving = moving_inputs(&data.controls, swept);
    let windows = windows_of(&data.controls, &outs, data.dt_s, f_hz);
    // (each output's response conditioned on every control that moved)
    let all: Vec<Response> = (0..outs.len()).map(|k| conditioned(&windows, &moving, swept, 4 + k)).collect();
    let coherences = input_coherences(&windows, &moving, swept);
    let (inputs, secondaries): (Vec<Vec<usize>>, Vec<Vec<Secondary>>) =
        (0..outs.len()).map(|k| selected_inputs(&windows, &moving, swept, 4 + k, &all[k], &coherences)).unzip();
    let (conditioned, single_input) = (0..outs.len())
        .map(|k| {
            let mut r =
                if inputs[k] == moving { all[k].clone() } else { conditioned(&windows, &inputs[k], swept, 4 + k) };
            // The input correlation (and with it the flag) is the swept
            // control's with every control that moved, conditioned on or not:
            // where the sweep moves with one left out, the estimate holds that
            // one's small share of the output as well, and is no more to be
            // trusted than where the conditioning has to split them (measured:
            // flagged against the conditioned controls alone, the
            // frequency-domain fit's recovery fell outside its bounds).
            r.input_correlation = all[k].input_correlation.clone();
            (r, conditioned(&windows, &[swept], swept, 4 + k))
        })
        .unzip();
    FlightResponses { conditioned, single_input, inputs, secondaries }
}

/// The model's responses of one sweep, flown (see [`fly`]) from its trim `t`
/// and identified as the flight's: each output's conditioned on the flight's
/// `inputs` for it and (with `extend`) any other control the model's own
/// corrections move that the flight's do not.
pub fn flown_responses(
    model: &Uh1h,
    t: &crate::dynamics::trim::TrimResult,
    data: &SweepData,
    inputs: &[Vec<usize>],
    extend: bool,
    f_hz: &[f64],
) -> Result<Vec<Response>, FreqError> {
    let m = &data.maneuver;
    let swept = m.axis.index();
    let channels: Vec<Channel> = data.outputs.iter().map(|(c, _)| *c).collect();
    let k = ((data.dt_s / data.record_dt_s).round() as usize).max(1);
    let (sim_controls, sim_outputs) = fly(
        model,
        t,
        &data.record_controls,
        &data.trim_controls,
        Some(&data.track),
        data.record_dt_s,
        &channels,
        swept,
    )
    .map_err(|source| FreqError::Sim { name: m.name.clone(), source })?;
    let sim_controls: [Vec<f64>; 4] = std::array::from_fn(|a| decimate(&sim_controls[a], k));
    let sim_outputs: Vec<Vec<f64>> = sim_outputs.iter().map(|o| decimate(o, k)).collect();
    // (the controls the model's corrections move and the flight's do not)
    let own: Vec<usize> = if extend {
        let flight = moving_inputs(&data.controls, swept);
        moving_inputs(&sim_controls, swept).into_iter().filter(|i| !flight.contains(i)).collect()
    } else {
        Vec::new()
    };
    let sim_outs: Vec<&[f64]> = sim_outputs.iter().map(|v| v.as_slice()).collect();
    let windows = windows_of(&sim_controls, &sim_outs, data.dt_s, f_hz);
    Ok((0..sim_outs.len())
        .map(|k| {
            let mut on: Vec<usize> = inputs.get(k).map_or_else(|| vec![swept], |v| v.clone());
            on.extend(own.iter().copied());
            on.sort_unstable();
            on.dedup();
            conditioned(&windows, &on, swept, 4 + k)
        })
        .collect())
}

/// The flight's responses of one sweep and the model's, both ways.
pub fn analyse(model: &Uh1h, data: &SweepData, f_hz: &[f64]) -> Result<Vec<SweepResponse>, FreqError> {
    let m = &data.maneuver;
    let swept = m.axis.index();
    let FlightResponses { conditioned: flight, single_input, inputs, secondaries } = flight_responses(data, f_hz);
    let t =
        trim(model, &data.request).map_err(|e| FreqError::Trim { name: m.name.clone(), source: Fault(Box::new(e)) })?;
    let ls = linear_system(
        &Uh1hSystem::new(model.clone(), t.environment),
        &t.state.to_array(),
        &t.controls.to_array(),
        t.evaluation.main_rotor.lambda,
    )
    .map_err(|source| FreqError::Model { name: m.name.clone(), source })?;
    let flown = flown_responses(model, &t, data, &inputs, true, f_hz)?;
    Ok(data
        .outputs
        .iter()
        .zip(flight.into_iter().zip(single_input).zip(flown).zip(inputs.iter().zip(secondaries)))
        .map(|((ch, _), (((flight, single_input), flown), (inputs, secondaries)))| SweepResponse {
            maneuver: m.name.clone(),
            condition: m.condition,
            request: data.request,
            condition_kt: data.condition_kt(),
            input: Channel::of_axis(m.axis),
            output: *ch,
            conditioned_on: inputs.iter().filter(|&&i| i != swept).map(|&i| Channel::of_axis(Axis::ALL[i])).collect(),
            secondaries,
            flight,
            single_input,
            linear: linear_response(&ls, *ch, m.axis, f_hz),
            flown,
        })
        .collect())
}

/// The linearised model's response of `output` to the control of `axis`.
pub fn linear_response(ls: &LinearSystem, output: Channel, axis: Axis, f_hz: &[f64]) -> Vec<Complex<f64>> {
    let input = axis.index();
    match output.output_index() {
        Some(o) => ls.response(o, input, f_hz),
        None => vec![Complex::new(f64::NAN, f64::NAN); f_hz.len()],
    }
}

/// What [`fly`] returns: the applied controls ([`Axis::ALL`] order) and the
/// outputs asked for, one sample per recorded one.
pub type Flown = ([Vec<f64>; 4], Vec<Vec<f64>>);

/// Fly recorded controls (sampled every `dt`; their deviations from
/// `trim_controls` about the model's trim `t`) through the model, with the
/// simulated pilot's feedback on top (the synthetic flight test's, without its
/// lag; the `swept` axis on attitude alone): the applied controls and the
/// outputs `channels` (model units), one sample per recorded one.
///
/// With a `track`, the feedback acts on the model's motion less the flight's
/// (each from its trim): the recorded controls already hold the flight pilot's
/// corrections, and a model that flies as the aircraft did needs none of its
/// own, so that its applied controls stay the recorded ones.
// Arguments: the sweep's trim, controls and pilot track, borrowed from the analysis that holds them.
#[allow(clippy::too_many_arguments)]
pub fn fly(
    model: &Uh1h,
    t: &crate::dynamics::trim::TrimResult,
    record_controls: &[Controls],
    trim_controls: &Controls,
    track: Option<&Track>,
    dt: f64,
    channels: &[Channel],
    swept: usize,
) -> Result<Flown, SimError> {
    let forward = t.request.airspeed_ft_s > 1.0;
    let offset: [f64; 4] = std::array::from_fn(|a| t.controls.get(Axis::ALL[a]) - trim_controls.get(Axis::ALL[a]));
    let n = record_controls.len();
    let recorded = |k: usize| -> [f64; 4] {
        let c = record_controls[k.min(n.saturating_sub(1))];
        std::array::from_fn(|a| c.get(Axis::ALL[a]) + offset[a])
    };
    // The `delay` structure extension: the model flies each control this long
    // after the stick gives it, as `dynamics::sim` flies it (the recorded
    // controls between their samples as a straight line; before the first,
    // the first).  The applied controls returned are the stick's, as the
    // flight's are measured, so that the identified response holds the delay
    // as the linearised one does (e^(−jωτ)).  The feedback is not delayed.
    let delay_s = model.input_delay_s;
    let stick_at = |a: usize, time_s: f64| -> f64 {
        let pos = (time_s / dt).max(0.0);
        let k0 = pos.floor() as usize;
        let frac = pos - k0 as f64;
        let (v0, v1) = (recorded(k0)[a], recorded(k0 + 1)[a]);
        v0 + frac * (v1 - v0)
    };
    let gain: [f64; 4] = std::array::from_fn(|a| {
        if a == swept { crate::synth::SWEEP_ON_AXIS_GAIN } else { crate::synth::SWEEP_OFF_AXIS_GAIN }
    });
    let env = t.environment;
    let sim_err = |t_s: f64, source: crate::model::ModelError| SimError::Model { t_s, source: Fault(Box::new(source)) };
    let mut x: State = t.state;
    let mut hint = t.evaluation.main_rotor.lambda;
    let mut applied: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut outs: Vec<Vec<f64>> = vec![Vec::with_capacity(n); channels.len()];
    let indices: Vec<usize> = channels
        .iter()
        .map(|c| c.output_index().ok_or_else(|| SimError::Setup(format!("{c} is not an output the model computes"))))
        .collect::<Result<_, _>>()?;
    let mut climb_ft_s = 0.0;
    for k in 0..n {
        let ts = k as f64 * dt;
        // (the climb rate of the step before: the feedback is held over a step)
        let d = track.map_or([0.0; 8], |tr| tr.deviation(k));
        let mut rel = x;
        rel.p_rad_s -= d[0];
        rel.q_rad_s -= d[1];
        rel.r_rad_s -= d[2];
        let mut target = t.state;
        target.phi_rad += d[3];
        target.theta_rad += d[4];
        target.psi_rad += d[5];
        target.h_ft += d[6];
        // (the model's climb from its trim's, less the flight's from its own)
        let climb = climb_ft_s - t.request.climb_rate_ft_s - d[7];
        let fb = crate::synth::pilot_feedback(&rel, &target, climb, forward, Some(swept));
        let hold: [f64; 4] = std::array::from_fn(|a| gain[a] * fb[a]);
        let (ua, ub) = (recorded(k), recorded(k + 1));
        let u0 = Controls::from_array(std::array::from_fn(|a| ua[a] + hold[a]));
        // (what the model flies at `tt`: the stick's line between its samples,
        // or, on a delayed axis, the stick `delay_s` before)
        let flies = |a: usize, tt: f64| -> f64 {
            if delay_s[a] == 0.0 {
                let s = ((tt - ts) / dt).clamp(0.0, 1.0);
                ua[a] + s * (ub[a] - ua[a]) + hold[a]
            } else {
                stick_at(a, tt - delay_s[a]) + hold[a]
            }
        };
        let flown0 = Controls::from_array(std::array::from_fn(|a| flies(a, ts)));
        let e = model.evaluate(&x, &flown0, &env, hint).map_err(|s| sim_err(ts, s))?;
        hint = e.main_rotor.lambda;
        climb_ft_s = e.xdot.h_ft;
        let y = outputs(&x, &e);
        for (o, &i) in outs.iter_mut().zip(&indices) {
            o.push(y[i]);
        }
        for (a, v) in applied.iter_mut().enumerate() {
            v.push(u0.get(Axis::ALL[a]));
        }
        if k + 1 == n {
            break;
        }
        let mut f = |tt: f64, xs: &State| -> Result<StateDot, crate::model::ModelError> {
            let us = Controls::from_array(std::array::from_fn(|a| flies(a, tt)));
            let (d, l) = model.derivatives(xs, &us, &env, hint)?;
            hint = l;
            Ok(d)
        };
        x = Method::Rk4.advance(&e.xdot, &mut f, ts, &x, dt).map_err(|s| sim_err(ts, s))?;
        if !x.is_finite() || x.theta_rad.abs() > 1.4 || x.phi_rad.abs() > 1.4 {
            return Err(SimError::Diverged {
                t_s: ts,
                what: "the model left the sweep's neighbourhood of trim even with the pilot's feedback".into(),
            });
        }
    }
    Ok((applied, outs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coeffs::Coefficients;
    use crate::dynamics::sim::{SampledInputs, SimOptions};
    use crate::tm73254::simulate_from_trim;

    /// The choice of secondaries: of three other controls, one moves with the
    /// swept one but has no path to the output, one is independent of it and
    /// drives the output, one both moves with it and drives the output.  The
    /// first is left out (its partial coherence is noise), the other two are
    /// conditioned on, and the response conditioned on the choice is the
    /// swept control's own path; the single-input estimate is not.
    #[test]
    fn secondaries_are_conditioned_on_where_the_output_answers_them() {
        let dt = 0.02;
        let n: usize = 6000;
        let mut rng = crate::rng::Rng::new(11);
        let x0: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let x1: Vec<f64> = (0..n).map(|k| 0.7 * x0[k] + 0.5 * rng.normal()).collect();
        let x2: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let x3: Vec<f64> = (0..n).map(|k| 0.7 * x0[k.saturating_sub(1)] + 0.5 * rng.normal()).collect();
        let y: Vec<f64> = (0..n).map(|k| 2.0 * x0[k] + 0.8 * x2[k] - 1.0 * x3[k] + 0.1 * rng.normal()).collect();
        let f = log_grid(0.3, 3.0, 8);
        let windows = [window_spectra(&[&x0, &x1, &x2, &x3, &y], dt, 10.0, &f)];
        let moving = [0, 1, 2, 3];
        let all = conditioned(&windows, &moving, 0, 4);
        let (inputs, secondaries) =
            selected_inputs(&windows, &moving, 0, 4, &all, &input_coherences(&windows, &moving, 0));
        assert_eq!(inputs, vec![0, 2, 3], "{secondaries:?}");
        let pc: Vec<f64> = secondaries.iter().map(|s| s.mean_partial_coherence).collect();
        assert!(pc[0] < 0.1 && pc[1] > 0.8 && pc[2] > 0.5, "{pc:?}");
        assert_eq!(secondaries.iter().map(|s| s.conditioned).collect::<Vec<_>>(), vec![false, true, true]);
        // The input-to-input coherences: x1 and x3 are 0.49 / (0.49 + 0.25) =
        // 0.66 of x0, x2 none of it.
        for (s, expected) in secondaries.iter().zip([0.66, 0.0, 0.66]) {
            let mean = s.input_coherence.iter().sum::<f64>() / s.input_coherence.len() as f64;
            assert!((mean - expected).abs() < 0.06, "{}: {:?}", s.input, s.input_coherence);
        }
        let chosen = conditioned(&windows, &inputs, 0, 4);
        let single = conditioned(&windows, &[0], 0, 4);
        // (each within a few of its random errors: the swept control's part
        // left after x3's is small, and the noise counts for more in it)
        let off: Vec<f64> = chosen.h.iter().map(|h| (h - Complex::new(2.0, 0.0)).norm()).collect();
        assert!(off.iter().all(|d| *d < 0.1), "{off:?}");
        // (alone, x0 carries x3's share through their correlation,
        // 2 − 0.7 e^(−jω dt), and x2's part is noise to it)
        let carried: Vec<f64> = single
            .h
            .iter()
            .zip(&f)
            .map(|(h, f)| (h - (2.0 - Complex::from_polar(0.7, -2.0 * std::f64::consts::PI * f * dt))).norm())
            .collect();
        assert!(carried.iter().sum::<f64>() / carried.len() as f64 <= 0.2, "{carried:?}");
        assert!(single.h.iter().all(|h| (h - Complex::new(2.0, 0.0)).norm() > 0.4), "{:?}", single.h);
        // A response with no coherent band keeps every control that moved.
        let noise: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let windows = [window_spectra(&[&x0, &x1, &x2, &x3, &noise], dt, 10.0, &f)];
        let all = conditioned(&windows, &moving, 0, 4);
        let (inputs, secondaries) =
            selected_inputs(&windows, &moving, 0, 4, &all, &input_coherences(&windows, &moving, 0));
        assert_eq!(inputs, moving.to_vec());
        assert!(secondaries.iter().all(|s| s.conditioned && s.mean_partial_coherence.is_nan()));
    }

    /// A small sweep flown open loop through the nonlinear model at 60 kt and
    /// identified by the pipeline gives the linearised response within 1.5 dB
    /// and 6° where the coherence exceeds 0.9 (what is left is the windows'
    /// leakage near the lightly damped modes, below 0.3 Hz).
    #[test]
    fn a_small_sweep_identified_gives_the_linearised_response() {
        let c = Coefficients::baseline().unwrap();
        let model = Uh1h::at_condition(&c, 60.0, 0.0).unwrap();
        let t = trim(&model, &TrimRequest::level(60.0 * crate::record::channels::FT_S_PER_KT)).unwrap();
        let ls = linear_system(
            &Uh1hSystem::new(model.clone(), t.environment),
            &t.state.to_array(),
            &t.controls.to_array(),
            t.evaluation.main_rotor.lambda,
        )
        .unwrap();
        let dt = 0.01;
        let text = "[[maneuver]]\nname='s'\ncondition='60kt'\naxis='pedal'\nkind='sweep'\namplitude_in=0.05\n\
                    duration_s=70.0";
        let plan = crate::synth::Plan::from_toml_str(text, "x").unwrap();
        for axis in [Axis::Pedal, Axis::Lateral] {
            let mut m = plan.maneuver[0].clone();
            m.axis = axis;
            let a = axis.index();
            let n = (72.0 / dt) as usize;
            let samples: Vec<Controls> = (0..=n)
                .map(|k| {
                    let mut u = t.controls.to_array();
                    u[a] += m.shape(k as f64 * dt - 1.0, 0.15);
                    Controls::from_array(u)
                })
                .collect();
            let inputs = SampledInputs::of_controls(0.0, dt, &samples);
            let traj = simulate_from_trim(&model, &t, &inputs, 0.0, n, &SimOptions::default()).unwrap();
            let controls: [Vec<f64>; 4] =
                std::array::from_fn(|i| decimate(&samples.iter().map(|u| u.to_array()[i]).collect::<Vec<_>>(), 5));
            let out = outputs_of(axis)[0];
            let y = decimate(&traj.outputs.iter().map(|o| o[out.output_index().unwrap()]).collect::<Vec<_>>(), 5);
            let f = grid();
            let r = &conditioned(&windows_of(&controls, &[&y], 5.0 * dt, &f), &[a], a, 4);
            let lin = linear_response(&ls, out, axis, &f);
            let mut checked = 0;
            for i in 0..f.len() {
                if r.coherence[i].is_nan() || r.coherence[i] <= 0.9 || f[i] > 2.4 {
                    continue;
                }
                let ratio = r.h[i] / lin[i];
                assert!(
                    (20.0 * ratio.norm().log10()).abs() < 1.5 && ratio.arg().to_degrees().abs() < 6.0,
                    "{axis:?} at {:.3} Hz: identified {:.4} vs linear {:.4} (coherence {:.3})",
                    f[i],
                    r.h[i],
                    lin[i],
                    r.coherence[i]
                );
                checked += 1;
            }
            assert!(checked > 30, "{axis:?}: {checked} coherent frequencies");
        }
    }

    /// The `delay` extension in a flown sweep: a model that flies the pedal
    /// 0.08 s after its stick flies as the same model without the delay whose
    /// stick is 0.08 s later (before the delay's fix `fly` left the delay out,
    /// and `freq` called the difference to the linearisation, e^(−jωτ), the
    /// model's nonlinearity).
    #[test]
    fn a_delayed_control_is_flown_late() {
        let c = Coefficients::baseline().unwrap();
        let mut delayed = Uh1h::at_condition(&c, 60.0, 0.0).unwrap();
        let plain = delayed.clone();
        let t = trim(&plain, &TrimRequest::level(60.0 * crate::record::channels::FT_S_PER_KT)).unwrap();
        let (dt, lag) = (0.01, 8);
        let pedal = Axis::Pedal.index();
        delayed.input_delay_s[pedal] = lag as f64 * dt;
        let stick = |k: usize| {
            let mut u = t.controls.to_array();
            let tk = k as f64 * dt;
            u[pedal] += 0.1 * (2.0 * std::f64::consts::PI * 0.4 * tk).sin() * (tk / 2.0).min(1.0);
            Controls::from_array(u)
        };
        let n = 1500;
        let record: Vec<Controls> = (0..n).map(stick).collect();
        let late: Vec<Controls> = (0..n).map(|k| stick(k.saturating_sub(lag))).collect();
        let channels = [Channel::R, Channel::Phi];
        let (_, a) = fly(&delayed, &t, &record, &t.controls, None, dt, &channels, pedal).unwrap();
        let (_, b) = fly(&plain, &t, &late, &t.controls, None, dt, &channels, pedal).unwrap();
        let peak = b[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(peak > 1e-3, "the sweep moves the yaw rate: {peak}");
        for (ya, yb) in a.iter().zip(&b) {
            for (k, (va, vb)) in ya.iter().zip(yb).enumerate() {
                assert!((va - vb).abs() <= 1e-9 * peak.max(1.0), "sample {k}: {va} vs {vb}");
            }
        }
        // Without the delay the two differ: the test sees it.
        let (_, c0) = fly(&plain, &t, &record, &t.controls, None, dt, &channels, pedal).unwrap();
        assert!(c0[0].iter().zip(&b[0]).any(|(x, y)| (x - y).abs() > 1e-2 * peak));
    }

    /// The linearised model's response against the nonlinear model flown with a
    /// small sine on each control (open loop, from trim, 60 kt): amplitude and
    /// phase of the steady response by projection on the sine over whole cycles.
    #[test]
    fn the_linearised_response_is_the_flown_one_for_small_inputs() {
        let c = Coefficients::baseline().unwrap();
        let model = Uh1h::at_condition(&c, 60.0, 0.0).unwrap();
        let t = trim(&model, &TrimRequest::level(60.0 * crate::record::channels::FT_S_PER_KT)).unwrap();
        let ls = linear_system(
            &Uh1hSystem::new(model.clone(), t.environment),
            &t.state.to_array(),
            &t.controls.to_array(),
            t.evaluation.main_rotor.lambda,
        )
        .unwrap();
        let dt = 0.01;
        for (axis, output, f) in [
            (Axis::Pedal, Channel::R, 0.2),
            (Axis::Pedal, Channel::R, 0.5),
            (Axis::Pedal, Channel::R, 1.5),
            (Axis::Lateral, Channel::P, 1.0),
            (Axis::Longitudinal, Channel::Q, 1.0),
            (Axis::Collective, Channel::Az, 1.0),
        ] {
            let w = 2.0 * std::f64::consts::PI * f;
            let amp = 0.01;
            let cycles = 6.0;
            let n = ((4.0 + cycles) / f / dt).round() as usize;
            let a = axis.index();
            let samples: Vec<Controls> = (0..=n)
                .map(|k| {
                    let mut u = t.controls.to_array();
                    u[a] += amp * (w * k as f64 * dt).sin();
                    Controls::from_array(u)
                })
                .collect();
            let inputs = SampledInputs::of_controls(0.0, dt, &samples);
            let traj = simulate_from_trim(&model, &t, &inputs, 0.0, n, &SimOptions::default()).unwrap();
            let o = output.output_index().unwrap();
            // The last `cycles` whole cycles, from their first sample (whole cycles
            // of a sine and a cosine sum to nothing over a constant).
            let k0 = n - (cycles / f / dt).round() as usize;
            let (mut s, mut cc) = (0.0, 0.0);
            let len = (n - k0) as f64;
            for k in k0..n {
                let y = traj.outputs.row(k)[o] - traj.outputs.row(k0)[o];
                let tk = k as f64 * dt;
                s += y * (w * tk).sin();
                cc += y * (w * tk).cos();
            }
            // y ≈ A sin(wt + φ): s = A/2 cos φ · len, c = A/2 sin φ · len.
            let flown = Complex::new(s, cc) * (2.0 / len / amp);
            let lin = linear_response(&ls, output, axis, &[f])[0];
            let ratio = flown / lin;
            assert!(
                (ratio.norm() - 1.0).abs() < 0.05 && ratio.arg().abs() < 3f64.to_radians(),
                "{output}/{axis:?} at {f} Hz: flown {flown:.4} vs linear {lin:.4} (ratio {:.3}, {:.1} deg)",
                ratio.norm(),
                ratio.arg().to_degrees()
            );
        }
    }
}
