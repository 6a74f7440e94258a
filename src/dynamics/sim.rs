//! Simulation: fly a time history of pilot inputs through the model from an initial
//! state with a fixed-step integrator, and sample the outputs of the flight record.

use thiserror::Error;

use std::collections::BTreeMap;

use crate::dynamics::integrate::Method;
use crate::model::{Environment, Evaluation, ModelError, Uh1h};
use crate::record::channels::{Channel, N_OUTPUTS, Outputs};
use crate::record::{FlightRecord, Metadata, Provenance};
use crate::state::{Axis, Controls, LagState, State, StateDot};

/// Errors of a simulation.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    #[error("model failed at t = {t_s:.3} s")]
    Model {
        t_s: f64,
        #[source]
        source: ModelError,
    },
    #[error("simulation diverged at t = {t_s:.3} s: {what}")]
    Diverged { t_s: f64, what: String },
    #[error("invalid simulation setup: {0}")]
    Setup(String),
}

/// Pilot inputs as a function of time.
pub trait InputSource {
    fn controls_at(&self, t_s: f64) -> Controls;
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
}

impl InputSource for StepInputs {
    #[inline]
    fn controls_at(&self, t_s: f64) -> Controls {
        let mut c = self.trim;
        for s in self.steps.iter().flatten() {
            if t_s >= s.t_s {
                c.set(s.axis, c.get(s.axis) + s.amount_in);
            }
        }
        c
    }
}

/// Controls sampled on a uniform time base, linearly interpolated (held at the ends).
#[derive(Debug, Clone, PartialEq)]
pub struct SampledInputs {
    pub t0_s: f64,
    pub dt_s: f64,
    pub samples: Vec<Controls>,
    /// Added to every sample (a per-maneuver trim offset, or zero).
    pub offset: Controls,
    /// Input time delay per axis (collective, longitudinal, lateral, pedal), s.
    pub delay_s: [f64; 4],
}

impl SampledInputs {
    pub fn new(t0_s: f64, dt_s: f64, samples: Vec<Controls>) -> Self {
        Self { t0_s, dt_s, samples, offset: Controls::default(), delay_s: [0.0; 4] }
    }

    #[inline]
    fn channel_at(&self, t_s: f64, k: usize) -> f64 {
        let n = self.samples.len();
        if n == 0 {
            return 0.0;
        }
        let x = (t_s - self.delay_s[k] - self.t0_s) / self.dt_s;
        if x <= 0.0 {
            return self.samples[0].to_array()[k];
        }
        let i = x.floor() as usize;
        if i + 1 >= n {
            return self.samples[n - 1].to_array()[k];
        }
        let f = x - i as f64;
        let a = self.samples[i].to_array()[k];
        let b = self.samples[i + 1].to_array()[k];
        a + f * (b - a)
    }
}

impl InputSource for SampledInputs {
    #[inline]
    fn controls_at(&self, t_s: f64) -> Controls {
        let o = self.offset.to_array();
        Controls::from_array(std::array::from_fn(|k| self.channel_at(t_s, k) + o[k]))
    }
}

/// The shortest structure-extension lag a simulation flies, in time steps.
pub const MIN_LAG_STEPS: f64 = 0.8;

/// A structure extension's lag that a step of `dt_s` cannot integrate (RK4 on
/// a lag of τ is stable to τ ≈ dt/2.8, the coupled rotor-body modes sooner) is
/// an error naming it, rather than a divergence that names nothing.
pub fn check_lags(model: &Uh1h, dt_s: f64) -> Result<(), SimError> {
    let lags = [
        (crate::coeffs::structure::TAU_FLAP, model.rotor_lags.tau_flap_s),
        (crate::coeffs::structure::TAU_INFLOW, model.rotor_lags.tau_inflow_s),
    ];
    for (name, tau) in lags {
        if tau > 0.0 && tau < MIN_LAG_STEPS * dt_s {
            return Err(SimError::Setup(format!(
                "{name} = {tau} s is too short for the time step {dt_s} s (at least {MIN_LAG_STEPS} steps, {:.4} s; \
                 or 0, the report's instantaneous rotor)",
                MIN_LAG_STEPS * dt_s
            )));
        }
    }
    Ok(())
}

/// Inputs delayed by the model's `delay` extension, per control.
struct Delayed<'a, I> {
    inner: &'a I,
    delay_s: [f64; 4],
}

impl<I: InputSource> InputSource for Delayed<'_, I> {
    #[inline]
    fn controls_at(&self, t_s: f64) -> Controls {
        if self.delay_s == [0.0; 4] {
            return self.inner.controls_at(t_s);
        }
        Controls::from_array(std::array::from_fn(|k| self.inner.controls_at(t_s - self.delay_s[k]).to_array()[k]))
    }
}

/// How to simulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    pub dt_s: f64,
    pub method: Method,
    pub env: Environment,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self { dt_s: 0.01, method: Method::Rk4, env: Environment::default() }
    }
}

/// A simulated time history.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    pub t_s: Vec<f64>,
    pub states: Vec<State>,
    pub controls: Vec<Controls>,
    /// Output channels at each sample, model units, [`Channel::OUTPUTS`] order.
    pub outputs: Vec<Outputs>,
    /// Main-rotor thrust, torque and power at each sample (lb, ft·lb, hp).
    pub rotor: Vec<RotorSample>,
}

impl Trajectory {
    /// The trajectory as a flight record (every channel, one run).
    pub fn to_record(&self, dt_s: f64, source: &str) -> FlightRecord {
        let mut channels = BTreeMap::new();
        for (k, ch) in Channel::CONTROLS.iter().enumerate() {
            channels.insert(*ch, self.controls.iter().map(|c| c.to_array()[k]).collect());
        }
        for (k, ch) in Channel::OUTPUTS.iter().enumerate() {
            channels.insert(*ch, self.outputs.iter().map(|y| y[k]).collect());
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

/// Rotor quantities worth plotting beside the record's channels.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorSample {
    pub thrust_lb: f64,
    pub torque_ft_lb: f64,
    pub power_hp: f64,
    pub lambda: f64,
    pub mu: f64,
    pub tail_thrust_lb: f64,
    pub beta_max_rad: f64,
}

/// The record's output channels from a state and its evaluation (model units).
#[inline]
pub fn outputs(x: &State, e: &Evaluation) -> Outputs {
    // (what the accelerometers read, where they are)
    let sf = e.accelerometer_ft_s2;
    let climb = e.xdot.h_ft;
    let mut y = [0.0; N_OUTPUTS];
    y[0] = x.p_rad_s;
    y[1] = x.q_rad_s;
    y[2] = x.r_rad_s;
    y[3] = x.phi_rad;
    y[4] = x.theta_rad;
    y[5] = x.psi_rad;
    y[6] = sf[0];
    y[7] = sf[1];
    y[8] = sf[2];
    // (the air-data boom reads the speed through the air: the gust's too)
    let [ua, va, wa] = e.air_velocity_ft_s;
    y[9] = (ua * ua + va * va + wa * wa).sqrt();
    y[10] = x.h_ft;
    y[11] = climb;
    y[12] = x.u_ft_s;
    y[13] = x.v_ft_s;
    y[14] = x.w_ft_s;
    debug_assert_eq!(Channel::OUTPUTS[11], Channel::ClimbRate);
    y
}

pub(crate) fn check_state(x: &State, t_s: f64) -> Result<(), SimError> {
    if !x.is_finite() {
        return Err(SimError::Diverged { t_s, what: "a state is not finite".into() });
    }
    if x.theta_rad.abs() > 85f64.to_radians() {
        return Err(SimError::Diverged {
            t_s,
            what: format!("pitch attitude {:.1} deg is near the Euler singularity", x.theta_rad.to_degrees()),
        });
    }
    if x.airspeed_ft_s() > 1000.0 || x.p_rad_s.abs() > 20.0 || x.q_rad_s.abs() > 20.0 || x.r_rad_s.abs() > 20.0 {
        return Err(SimError::Diverged { t_s, what: "speed or body rate beyond any physical value".into() });
    }
    Ok(())
}

/// The integration loop: calls `sink(t, x, evaluation)` at each of the `n_steps + 1`
/// samples (the evaluation at the start of each step is RK4's first stage, so the
/// outputs cost nothing extra) and returns the final state.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<I: InputSource, S: FnMut(f64, &State, &Controls, &Evaluation)>(
    model: &Uh1h,
    x0: &State,
    lambda0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    mut sink: S,
) -> Result<State, SimError> {
    if !(opts.dt_s > 0.0 && opts.dt_s.is_finite()) {
        return Err(SimError::Setup(format!("time step {} s must be positive", opts.dt_s)));
    }
    check_state(x0, t0_s)?;
    check_lags(model, opts.dt_s)?;
    let env = opts.env;
    let model_err = |t_s: f64| move |source| SimError::Model { t_s, source };
    // The `delay` structure extension: the model flies each control this long
    // after the source gives it.
    let delayed = Delayed { inner: inputs, delay_s: model.input_delay_s };
    let inputs = &delayed;
    // The inflow root of the last evaluation starts the next one (spec §2).
    let mut hint = lambda0;
    let mut x = *x0;
    for i in 0..=n_steps {
        let t = t0_s + i as f64 * opts.dt_s;
        let u = inputs.controls_at(t);
        let e = model.evaluate(&x, &u, &env, hint).map_err(model_err(t))?;
        hint = e.main_rotor.lambda;
        sink(t, &x, &u, &e);
        if i == n_steps {
            break;
        }
        let mut f = |ts: f64, xs: &State| -> Result<StateDot, SimError> {
            let (xdot, lambda) = model.derivatives(xs, &inputs.controls_at(ts), &env, hint).map_err(model_err(ts))?;
            hint = lambda;
            Ok(xdot)
        };
        x = opts.method.advance(&e.xdot, &mut f, t, &x, opts.dt_s)?;
        check_state(&x, t + opts.dt_s)?;
    }
    Ok(x)
}

/// One sample of a measured history that the lag and bar states are flown
/// through: the controls as the model flies them and the body rates the bar
/// senses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagHistorySample {
    pub controls: Controls,
    pub p_rad_s: f64,
    pub q_rad_s: f64,
}

/// Fly the lag and bar states alone (the model's [`Uh1h::lag_derivatives`])
/// from `start`, their state at the first sample of `history`, to its last
/// sample: one step of `dt_s` per interval, the inputs interpolated linearly
/// between the samples as [`SampledInputs`] interpolates the controls of a
/// simulation.  A history of fewer than two samples returns `start`.
pub fn fly_lags(model: &Uh1h, start: LagState, history: &[LagHistorySample], dt_s: f64, method: Method) -> LagState {
    let mut lags = start;
    for (k, w) in history.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let t0 = k as f64 * dt_s;
        let mut f = |t: f64, l: &LagState| -> Result<LagState, std::convert::Infallible> {
            let s = ((t - t0) / dt_s).clamp(0.0, 1.0);
            let mix = |x: f64, y: f64| x + s * (y - x);
            let mut u = Controls::default();
            for axis in Axis::ALL {
                u.set(axis, mix(a.controls.get(axis), b.controls.get(axis)));
            }
            Ok(model.lag_derivatives(l, &u, mix(a.p_rad_s, b.p_rad_s), mix(a.q_rad_s, b.q_rad_s)))
        };
        lags = match method.step(&mut f, t0, &lags, dt_s) {
            Ok(l) => l,
            Err(never) => match never {},
        };
    }
    lags
}

/// Fly `inputs` from `x0` at `t0_s` for `n_steps` steps; `n_steps + 1` samples.
/// `lambda0` is the inflow root of the initial state (NaN if unknown).
pub fn simulate<I: InputSource>(
    model: &Uh1h,
    x0: &State,
    lambda0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
) -> Result<Trajectory, SimError> {
    let mut traj = Trajectory {
        t_s: Vec::with_capacity(n_steps + 1),
        states: Vec::with_capacity(n_steps + 1),
        controls: Vec::with_capacity(n_steps + 1),
        outputs: Vec::with_capacity(n_steps + 1),
        rotor: Vec::with_capacity(n_steps + 1),
    };
    run(model, x0, lambda0, inputs, t0_s, n_steps, opts, |t, x, u, e| {
        traj.t_s.push(t);
        traj.states.push(*x);
        traj.controls.push(*u);
        traj.outputs.push(outputs(x, e));
        traj.rotor.push(RotorSample {
            thrust_lb: e.main_rotor.thrust_lb,
            torque_ft_lb: e.main_rotor.torque_ft_lb,
            power_hp: model.power_hp(e),
            lambda: e.main_rotor.lambda,
            mu: e.main_rotor.mu,
            tail_thrust_lb: e.tail_rotor.thrust_lb,
            beta_max_rad: model.shaft_flapping(e).beta_max_rad,
        });
    })?;
    Ok(traj)
}

/// The outputs only, without the trajectory bookkeeping: the fit's inner loop.
/// Writes `n_steps + 1` output rows into `out` (cleared first) and returns the
/// final state.
#[allow(clippy::too_many_arguments)]
pub fn simulate_outputs<I: InputSource>(
    model: &Uh1h,
    x0: &State,
    lambda0: f64,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    out: &mut Vec<Outputs>,
) -> Result<State, SimError> {
    out.clear();
    out.reserve(n_steps + 1);
    run(model, x0, lambda0, inputs, t0_s, n_steps, opts, |_, x, _, e| out.push(outputs(x, e)))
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
        let samples = vec![
            Controls { collective_in: 1.0, ..Controls::default() },
            Controls { collective_in: 3.0, ..Controls::default() },
        ];
        let mut s = SampledInputs::new(10.0, 0.5, samples);
        assert_eq!(s.controls_at(9.0).collective_in, 1.0);
        assert_eq!(s.controls_at(10.25).collective_in, 2.0);
        assert_eq!(s.controls_at(20.0).collective_in, 3.0);
        s.delay_s[0] = 0.25;
        assert_eq!(s.controls_at(10.5).collective_in, 2.0);
        s.offset.collective_in = 0.5;
        assert_eq!(s.controls_at(20.0).collective_in, 3.5);
    }
}
