//! One maneuver prepared for flying: its window of the record, the measured
//! inputs and outputs over it, the trim condition the record shows, and the
//! measured history that carries the lags and the stabilizer bar into the window.
//!
//! The time-domain fit cuts its maneuvers by its spec's window
//! (`pre_input_s`, `max_window_s`), the frequency analysis its sweeps by its own;
//! both take the [`WindowSpan`] they need and the outputs they compare.

use thiserror::Error;

use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::record::maneuver::{Condition, Maneuver};
use crate::system::{Rows, TrimRequest};

/// Why a maneuver cannot be prepared.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ManeuverError {
    #[error("maneuver `{maneuver}`: no data run")]
    NoRun { maneuver: String },
    #[error("maneuver `{maneuver}`: window {start_s:.2}-{end_s:.2} s is too short")]
    TooShort { maneuver: String, start_s: f64, end_s: f64 },
    #[error("maneuver `{maneuver}`: no {channel} channel")]
    NoControl { maneuver: String, channel: Channel },
    #[error("maneuver `{maneuver}`: the model's input `{input}` is not a record channel")]
    UnknownInput { maneuver: String, input: String },
    #[error("maneuver `{maneuver}`: controls are missing at t = {t_s:.3} s; an input gap cannot be flown")]
    ControlGap { maneuver: String, t_s: f64 },
    #[error("maneuver `{maneuver}`: no control samples in the trim segment")]
    NoTrimControls { maneuver: String },
    #[error("maneuver `{maneuver}`: no airspeed for the {condition} condition")]
    NoAirspeed { maneuver: String, condition: Condition },
}

/// How much of the record around a maneuver's input a window takes, s: from
/// `pre_input_s` before the input to the maneuver's end, at most
/// `max_window_s` after the input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowSpan {
    pub pre_input_s: f64,
    pub max_window_s: f64,
}

/// One maneuver prepared for flying.
#[derive(Debug, Clone)]
pub struct ManeuverData {
    pub maneuver: Maneuver,
    /// Window: first sample time, step, samples.
    pub t0_s: f64,
    pub dt_s: f64,
    pub n: usize,
    /// Index of the window's first sample in the record.
    pub record_index: usize,
    /// The record channels the model's inputs are (the pilot's controls).
    pub input_channels: Vec<Channel>,
    /// Measured inputs over the window, one row per sample.
    pub inputs: Rows,
    /// Mean measured inputs over the trim before the window.
    pub trim_inputs: Vec<f64>,
    /// The trim condition the record shows.
    pub request: TrimRequest,
    /// Measured outputs over the window, per output asked for (NaN = missing).
    pub measured: Vec<Vec<f64>>,
    /// Mean measured outputs over the trim segment (for perturbation metrics).
    pub measured_trim: Vec<f64>,
    /// Number of the window's samples before the input onset.
    pub pre_samples: usize,
    /// Measured inputs from the start of the data run up to and including the
    /// window's first sample (none when the window starts the run), and the
    /// record channels `history_channels` over the same samples (no rows
    /// where the record lacks one of them; zeros where a sample of one is
    /// missing): the memory of a model's lags (the UH-1H's stabilizer bar
    /// and control lags, flown through the roll and pitch rates and the
    /// controls).
    pub history_inputs: Rows,
    pub history_channels: Vec<Channel>,
    pub history_outputs: Rows,
}

impl ManeuverData {
    /// The airspeed at which a scheduled coefficient is taken for this maneuver,
    /// kt: its condition's nominal airspeed, else the trim airspeed the record
    /// shows.
    pub fn condition_kt(&self) -> f64 {
        self.maneuver
            .condition
            .nominal_kt()
            .unwrap_or(self.request.airspeed_ft_s / crate::record::channels::FT_S_PER_KT)
    }
}

/// The samples of a maneuver's window in its record: the first, the input's
/// onset, and one past the last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub start: usize,
    pub onset: usize,
    pub end: usize,
}

impl Window {
    /// The window of maneuver `m` of `record` that `span` takes (within the
    /// maneuver's data run).
    pub fn of(record: &FlightRecord, m: &Maneuver, span: WindowSpan) -> Result<Window, ManeuverError> {
        let run = record.runs.get(m.run).ok_or_else(|| ManeuverError::NoRun { maneuver: m.name.clone() })?;
        let idx = |t: f64| record.t_s.partition_point(|&x| x < t - 1e-9);
        let onset = idx(m.start_s);
        let start = idx(m.start_s - span.pre_input_s).max(run.start);
        let end = idx(m.end_s + 1e-9).min(idx(m.start_s + span.max_window_s)).min(run.end);
        if end <= onset + 10 || onset < start {
            return Err(ManeuverError::TooShort { maneuver: m.name.clone(), start_s: m.start_s, end_s: m.end_s });
        }
        Ok(Window { start, onset, end })
    }

    /// First and last sample time, s.
    pub fn span_s(&self, record: &FlightRecord) -> (f64, f64) {
        (record.t_s[self.start], record.t_s[self.end - 1])
    }
}

impl ManeuverData {
    /// The maneuver `m` of `record` on its time base (step `dt`), in the window
    /// `span` takes, with the model's inputs `inputs`, the measured `outputs`
    /// and the history of the channels `history` a flight's start takes.
    pub fn prepare(
        record: &FlightRecord,
        m: &Maneuver,
        span: WindowSpan,
        channels: &Channels,
        dt: f64,
    ) -> Result<ManeuverData, ManeuverError> {
        let name = || m.name.clone();
        let run = record.runs.get(m.run).ok_or_else(|| ManeuverError::NoRun { maneuver: name() })?;
        let idx = |t: f64| record.t_s.partition_point(|&x| x < t - 1e-9);
        let Window { start, onset, end } = Window::of(record, m, span)?;
        // Trim segment: one second before the window (or what the run has).
        let trim_from = idx(record.t_s[start] - 1.0).max(run.start);
        let trim_range = if start > trim_from { trim_from..start } else { start..onset.max(start + 1) };
        let controls: Vec<&[f64]> = channels
            .inputs
            .iter()
            .map(|c| record.channel(*c).ok_or(ManeuverError::NoControl { maneuver: name(), channel: *c }))
            .collect::<Result<_, _>>()?;
        let nu = controls.len();
        let mut inputs = Rows::with_capacity(nu, end - start);
        let mut row = vec![0.0; nu];
        for (k, t) in record.t_s.iter().enumerate().take(end).skip(start) {
            for (v, c) in row.iter_mut().zip(&controls) {
                *v = c[k];
            }
            if row.iter().any(|v| !v.is_finite()) {
                return Err(ManeuverError::ControlGap { maneuver: name(), t_s: *t });
            }
            inputs.push(&row);
        }
        let trim_inputs: Vec<f64> = controls.iter().map(|c| mean_finite(&c[trim_range.clone()])).collect();
        if trim_inputs.iter().any(|v| !v.is_finite()) {
            return Err(ManeuverError::NoTrimControls { maneuver: name() });
        }
        let mean_of = |c: Channel| record.channel(c).map(|v| mean_finite(&v[trim_range.clone()])).unwrap_or(f64::NAN);
        let airspeed = if m.condition.is_hover() { 0.0 } else { m.airspeed_ft_s };
        if !airspeed.is_finite() {
            return Err(ManeuverError::NoAirspeed { maneuver: name(), condition: m.condition });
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
        let outputs = &channels.outputs;
        let measured: Vec<Vec<f64>> = outputs
            .iter()
            .map(|c| record.channel(*c).map(|v| v[start..end].to_vec()).unwrap_or_else(|| vec![f64::NAN; end - start]))
            .collect();
        let measured_trim = outputs.iter().map(|c| mean_of(*c)).collect();
        let history = if start > run.start { run.start..start + 1 } else { start..start };
        let mut history_inputs = Rows::with_capacity(nu, history.len());
        for k in history.clone() {
            for (v, c) in row.iter_mut().zip(&controls) {
                *v = if c[k].is_finite() { c[k] } else { f64::NAN };
            }
            history_inputs.push(&row);
        }
        let nh = channels.history.len();
        let mut history_outputs = Rows::with_capacity(nh, history.len());
        let series: Option<Vec<&[f64]>> = channels.history.iter().map(|c| record.channel(*c)).collect();
        if let Some(series) = series {
            let mut r = vec![0.0; nh];
            for k in history {
                let ok = series.iter().all(|s| s[k].is_finite());
                for (v, s) in r.iter_mut().zip(&series) {
                    *v = if ok { s[k] } else { 0.0 };
                }
                history_outputs.push(&r);
            }
        }
        Ok(ManeuverData {
            maneuver: m.clone(),
            t0_s: record.t_s[start],
            dt_s: dt,
            n: end - start,
            record_index: start,
            input_channels: channels.inputs.clone(),
            inputs,
            trim_inputs,
            request,
            measured,
            measured_trim,
            pre_samples: onset - start,
            history_inputs,
            history_channels: channels.history.clone(),
            history_outputs,
        })
    }
}

/// The record channels a maneuver is prepared with: the model's inputs, the
/// outputs compared, and the channels whose history before the window a
/// flight's start takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Channels {
    pub inputs: Vec<Channel>,
    pub outputs: Vec<Channel>,
    pub history: Vec<Channel>,
}

fn mean_finite(v: &[f64]) -> f64 {
    let (s, n) = v.iter().filter(|x| x.is_finite()).fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}
