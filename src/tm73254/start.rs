//! Where a flight of the UH-1H starts: its lag and bar states flown through
//! the measured history of the run before the window, and the rotor's
//! extension states settled.
//!
//! The aircraft is flown, not parked, before the input: the stabilizer bar
//! still holds the rates of the last seconds (τ_B ≈ 3 s) and the control-axis
//! and collective lags the pilot's last movements.  So the model's own lag and
//! bar equations ([`Uh1h::lag_derivatives`], eqs. 25-28 and 32-33) are flown
//! by the simulation's integrator through the measured history of the run up
//! to the window's first sample (rates less their estimated sensor biases;
//! controls as the model flies them, interpolated as a simulation
//! interpolates them), from their steady state at the run's first sample.

use crate::dynamics::integrate::Method;
use crate::model::Uh1h;
use crate::state::{Axis, Controls, LagState};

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
/// between the samples as [`crate::dynamics::sim::SampledInputs`] interpolates
/// the controls of a simulation.  A history of fewer than two samples returns
/// `start`.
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

/// The lag and bar states at the end of `history` (controls as flown, roll
/// and pitch rates less their biases), from their steady state at its first
/// sample; `None` for a history of fewer than two samples.
pub fn lags_through(model: &Uh1h, history: &[LagHistorySample], dt_s: f64) -> Option<LagState> {
    let first = history.first().filter(|_| history.len() >= 2)?;
    let start = model.steady_lags(&first.controls, 0.0, 0.0);
    Some(fly_lags(model, start, history, dt_s, crate::dynamics::sim::SimOptions::default().method))
}
