//! Simulation: fly a time history of inputs through a model ([`Dynamics`])
//! from an initial state with a fixed-step integrator, and sample its outputs.

use thiserror::Error;

use std::collections::BTreeMap;

use crate::dynamics::integrate::{Method, Stages};
use crate::record::channels::Channel;
use crate::record::{FlightRecord, Metadata, Provenance};
use crate::state::{Axis, Controls};
use crate::system::{Dynamics, Fault, Rows};

/// Errors of a simulation.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    #[error("model failed at t = {t_s:.3} s")]
    Model {
        t_s: f64,
        #[source]
        source: Fault,
    },
    #[error("simulation diverged at t = {t_s:.3} s: {what}")]
    Diverged { t_s: f64, what: String },
    #[error("invalid simulation setup: {0}")]
    Setup(String),
}

/// A model's inputs as a function of time.
pub trait InputSource {
    /// The inputs at `t_s`, one per model input, into `out`.
    fn inputs_at(&self, t_s: f64, out: &mut [f64]);
}

/// Constant controls with an optional ideal step on one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInputs {
    pub trim: Controls,
    pub steps: [Option<Step>; 4],
}

/// An ideal step of `amount_in` on `axis` at `t_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub axis: Axis,
    pub amount_in: f64,
    pub t_s: f64,
}

impl StepInputs {
    pub fn hold(trim: Controls) -> Self {
        Self { trim, steps: [None; 4] }
    }

    pub fn with_step(mut self, step: Step) -> Self {
        if let Some(slot) = self.steps.iter_mut().find(|s| s.is_none()) {
            *slot = Some(step);
        }
        self
    }

    /// The controls at `t_s`.
    #[inline]
    pub fn controls_at(&self, t_s: f64) -> Controls {
        let mut c = self.trim;
        for s in self.steps.iter().flatten() {
            if t_s >= s.t_s {
                c.set(s.axis, c.get(s.axis) + s.amount_in);
            }
        }
        c
    }
}

impl InputSource for StepInputs {
    #[inline]
    fn inputs_at(&self, t_s: f64, out: &mut [f64]) {
        out.copy_from_slice(&self.controls_at(t_s).to_array());
    }
}

/// Inputs sampled on a uniform time base, linearly interpolated (held at the
/// ends), each with an offset and a time delay of its own.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledInputs {
    pub t0_s: f64,
    pub dt_s: f64,
    /// One row per sample, one value per input.
    pub samples: Rows,
    /// Added to every sample (a per-maneuver trim offset, or zero).
    pub offset: Vec<f64>,
    /// Each input's time delay, s.
    pub delay_s: Vec<f64>,
}

impl SampledInputs {
    /// The inputs `samples` from `t0_s` every `dt_s`, without offsets or delays.
    pub fn new(t0_s: f64, dt_s: f64, samples: Rows) -> Self {
        let n = samples.width();
        Self { t0_s, dt_s, samples, offset: vec![0.0; n], delay_s: vec![0.0; n] }
    }

    /// The pilot's controls sampled from `t0_s` every `dt_s`.
    pub fn of_controls(t0_s: f64, dt_s: f64, samples: &[Controls]) -> Self {
        let mut rows = Rows::with_capacity(4, samples.len());
        for c in samples {
            rows.push(&c.to_array());
        }
        Self::new(t0_s, dt_s, rows)
    }

    /// Number of inputs.
    pub fn width(&self) -> usize {
        self.samples.width()
    }

    /// Input `k` at `t_s`, without its offset.
    #[inline]
    fn channel_at(&self, t_s: f64, k: usize) -> f64 {
        let n = self.samples.len();
        if n == 0 {
            return 0.0;
        }
        let x = (t_s - self.delay_s[k] - self.t0_s) / self.dt_s;
        if x <= 0.0 {
            return self.samples.row(0)[k];
        }
        let i = x.floor() as usize;
        if i + 1 >= n {
            return self.samples.row(n - 1)[k];
        }
        let f = x - i as f64;
        let a = self.samples.row(i)[k];
        let b = self.samples.row(i + 1)[k];
        a + f * (b - a)
    }

    /// The inputs at `t_s` as a new vector.
    pub fn at(&self, t_s: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.width()];
        self.inputs_at(t_s, &mut out);
        out
    }
}

impl InputSource for SampledInputs {
    #[inline]
    fn inputs_at(&self, t_s: f64, out: &mut [f64]) {
        let n = self.samples.len();
        let delay = self.delay_s.first().copied().unwrap_or(0.0);
        if n == 0 || self.delay_s.iter().any(|d| *d != delay) {
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.channel_at(t_s, k) + self.offset[k];
            }
            return;
        }
        // (every input delayed alike: one place on the time base for all)
        let x = (t_s - delay - self.t0_s) / self.dt_s;
        let i = if x <= 0.0 { 0 } else { x.floor() as usize };
        if x <= 0.0 || i + 1 >= n {
            let row = self.samples.row(if x <= 0.0 { 0 } else { n - 1 });
            for ((o, &v), &off) in out.iter_mut().zip(row).zip(&self.offset) {
                *o = v + off;
            }
            return;
        }
        let f = x - i as f64;
        let (a, b) = (self.samples.row(i), self.samples.row(i + 1));
        for (((o, &a), &b), &off) in out.iter_mut().zip(a).zip(b).zip(&self.offset) {
            *o = a + f * (b - a) + off;
        }
    }
}

/// Inputs delayed by the model's own time delays, per input.
struct Delayed<'a, I: ?Sized> {
    inner: &'a I,
    delay_s: &'a [f64],
}

impl<I: InputSource + ?Sized> InputSource for Delayed<'_, I> {
    fn inputs_at(&self, t_s: f64, out: &mut [f64]) {
        let mut each = vec![0.0; out.len()];
        for (k, o) in out.iter_mut().enumerate() {
            self.inner.inputs_at(t_s - self.delay_s.get(k).copied().unwrap_or(0.0), &mut each);
            *o = each[k];
        }
    }
}

/// How to simulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    pub dt_s: f64,
    pub method: Method,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self { dt_s: 0.01, method: Method::Rk4 }
    }
}

/// A simulated time history.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    pub t_s: Vec<f64>,
    /// The model's states, inputs (as flown) and outputs at each sample, in
    /// its [`crate::system::Signals`] order and units.
    pub states: Rows,
    pub inputs: Rows,
    pub outputs: Rows,
}

impl Trajectory {
    /// The trajectory as a flight record: every input and output of `model`
    /// that is a record channel, one run.
    pub fn to_record<D: Dynamics + ?Sized>(&self, model: &D, dt_s: f64, source: &str) -> FlightRecord {
        let sig = model.signals();
        let mut channels = BTreeMap::new();
        for (rows, names) in [(&self.inputs, &sig.inputs), (&self.outputs, &sig.outputs)] {
            for (k, s) in names.iter().enumerate() {
                if let Some(ch) = Channel::from_name(&s.name) {
                    channels.insert(ch, rows.column(k));
                }
            }
        }
        let n = self.t_s.len();
        FlightRecord {
            source: source.to_string(),
            t_s: self.t_s.clone(),
            dt_s,
            channels,
            metadata: Metadata::default(),
            markers: Vec::new(),
            runs: std::iter::once(0..n).collect(),
            provenance: Provenance {
                format: "simulation".into(),
                resample_method: "none (simulated on this time base)".into(),
                ..Provenance::default()
            },
            clock_origin_ns: 0,
        }
    }
}

/// A state the model cannot fly, as the divergence it is.
pub(crate) fn check_state<D: Dynamics + ?Sized>(model: &D, x: &[f64], t_s: f64) -> Result<(), SimError> {
    model.check_state(x).map_err(|what| SimError::Diverged { t_s, what })
}

/// One sample of a flight as [`run`] passes it on: the time, the state, the
/// inputs as flown, the derivative and outputs there, and the hint the
/// evaluation returned.
pub(crate) struct Sample<'a> {
    pub t_s: f64,
    pub x: &'a [f64],
    pub u: &'a [f64],
    pub xdot: &'a [f64],
    pub y: &'a [f64],
    pub hint: f64,
}

/// The integration loop: calls `sink` at each of the `n_steps + 1` samples
/// (the evaluation at the start of each step is RK4's first stage, so the
/// outputs cost nothing extra) and returns the final state.
// Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<D, I, S>(
    model: &D,
    x0: &[f64],
    hint0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    sink: S,
) -> Result<Vec<f64>, SimError>
where
    D: Dynamics + ?Sized,
    I: InputSource + ?Sized,
    S: FnMut(&Sample),
{
    if !(opts.dt_s > 0.0 && opts.dt_s.is_finite()) {
        return Err(SimError::Setup(format!("time step {} s must be positive", opts.dt_s)));
    }
    let ns = model.signals().states.len();
    if x0.len() != ns {
        return Err(SimError::Setup(format!("an initial state of {} values for a model of {ns} states", x0.len())));
    }
    check_state(model, x0, t0_s)?;
    model.check_step(opts.dt_s).map_err(SimError::Setup)?;
    // The model's own delays: it flies each input this long after the source
    // gives it.
    match model.input_delay_s().filter(|d| d.iter().any(|v| *v != 0.0)) {
        Some(delay_s) => fly(model, x0, hint0, &Delayed { inner: inputs, delay_s }, t0_s, n_steps, opts, sink),
        None => fly(model, x0, hint0, inputs, t0_s, n_steps, opts, sink),
    }
}

/// [`run`] on inputs as the model flies them.
// Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
#[allow(clippy::too_many_arguments)]
fn fly<D, I, S>(
    model: &D,
    x0: &[f64],
    hint0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    mut sink: S,
) -> Result<Vec<f64>, SimError>
where
    D: Dynamics + ?Sized,
    I: InputSource + ?Sized,
    S: FnMut(&Sample),
{
    let sig = model.signals();
    let (ns, nu, ny) = (sig.states.len(), sig.inputs.len(), sig.outputs.len());
    let model_err = |t_s: f64| move |source| SimError::Model { t_s, source };
    // (the last evaluation's hint starts the next one)
    let mut hint = hint0;
    let mut x = x0.to_vec();
    let (mut u, mut us) = (vec![0.0; nu], vec![0.0; nu]);
    let (mut xdot, mut y) = (vec![0.0; ns], vec![0.0; ny]);
    let mut stages = Stages::new(ns);
    for i in 0..=n_steps {
        let t = t0_s + i as f64 * opts.dt_s;
        inputs.inputs_at(t, &mut u);
        hint = model.evaluate(&x, &u, &[], hint, &mut xdot, &mut y).map_err(model_err(t))?;
        sink(&Sample { t_s: t, x: &x, u: &u, xdot: &xdot, y: &y, hint });
        if i == n_steps {
            break;
        }
        let mut f = |ts: f64, xs: &[f64], out: &mut [f64]| -> Result<(), SimError> {
            inputs.inputs_at(ts, &mut us);
            hint = model.derivative(xs, &us, &[], hint, out).map_err(model_err(ts))?;
            Ok(())
        };
        opts.method.advance_slices(&xdot, &mut f, t, &mut x, opts.dt_s, &mut stages)?;
        check_state(model, &x, t + opts.dt_s)?;
    }
    Ok(x)
}

/// Fly `inputs` from `x0` at `t0_s` for `n_steps` steps; `n_steps + 1` samples.
/// `hint0` is the model's hint at the initial state (NaN if unknown).
pub fn simulate<D: Dynamics + ?Sized, I: InputSource + ?Sized>(
    model: &D,
    x0: &[f64],
    hint0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
) -> Result<Trajectory, SimError> {
    let sig = model.signals();
    let mut traj = Trajectory {
        t_s: Vec::with_capacity(n_steps + 1),
        states: Rows::with_capacity(sig.states.len(), n_steps + 1),
        inputs: Rows::with_capacity(sig.inputs.len(), n_steps + 1),
        outputs: Rows::with_capacity(sig.outputs.len(), n_steps + 1),
    };
    run(model, x0, hint0, inputs, t0_s, n_steps, opts, |s| {
        traj.t_s.push(s.t_s);
        traj.states.push(s.x);
        traj.inputs.push(s.u);
        traj.outputs.push(s.y);
    })?;
    Ok(traj)
}

/// The outputs only, without the trajectory bookkeeping: the fit's inner loop.
/// Writes `n_steps + 1` output rows into `out` (cleared first) and returns the
/// final state.
// Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
#[allow(clippy::too_many_arguments)]
pub fn simulate_outputs<D: Dynamics + ?Sized, I: InputSource + ?Sized>(
    model: &D,
    x0: &[f64],
    hint0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    out: &mut Rows,
) -> Result<Vec<f64>, SimError> {
    *out = Rows::with_capacity(model.signals().outputs.len(), n_steps + 1);
    run(model, x0, hint0, inputs, t0_s, n_steps, opts, |s| out.push(s.y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_inputs_switch_at_the_step_time() {
        let s = StepInputs::hold(Controls { collective_in: 4.0, ..Controls::default() }).with_step(Step {
            axis: Axis::Pedal,
            amount_in: 1.0,
            t_s: 1.0,
        });
        assert_eq!(s.controls_at(0.999).pedal_in, 0.0);
        assert_eq!(s.controls_at(1.0).pedal_in, 1.0);
        assert_eq!(s.controls_at(5.0).collective_in, 4.0);
    }

    #[test]
    fn sampled_inputs_interpolate_and_hold() {
        let samples = [
            Controls { collective_in: 1.0, ..Controls::default() },
            Controls { collective_in: 3.0, ..Controls::default() },
        ];
        let mut s = SampledInputs::of_controls(10.0, 0.5, &samples);
        assert_eq!(s.at(9.0)[0], 1.0);
        assert_eq!(s.at(10.25)[0], 2.0);
        assert_eq!(s.at(20.0)[0], 3.0);
        s.delay_s[0] = 0.25;
        assert_eq!(s.at(10.5)[0], 2.0);
        s.offset[0] = 0.5;
        assert_eq!(s.at(20.0)[0], 3.5);
    }
}
