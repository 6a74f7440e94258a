//! The TM-73254 UH-1H as a [`Dynamics`]: the model of [`crate::model`] in its
//! environment, its 21 states, the pilot's four controls, the record's fifteen
//! output channels and the gust's three body-axis components.

use std::borrow::Cow;
use std::sync::LazyLock;

use crate::dynamics::linearize::state_step;
use crate::model::{Environment, Evaluation, ModelError, Uh1h};
use crate::record::channels::{Channel, N_OUTPUTS, Outputs};
use crate::state::{Controls, N_STATES, State, StateDot, StateId};
use crate::system::{Disturbance, Dynamics, Fault, Signal, Signals};

/// The shortest structure-extension lag a simulation flies, in time steps.
pub const MIN_LAG_STEPS: f64 = 0.8;

/// Step of the controls in the forward differences of the variational passes, in.
pub const CONTROL_STEP_IN: f64 = 1e-6;

/// Step of the controls in the central differences of a linearisation, in.
pub const CONTROL_STEP_CENTRAL_IN: f64 = 1e-4;

/// The UH-1H flying in an environment (the ground plane, where the
/// accelerometers are, a steady gust).
#[derive(Debug, Clone, PartialEq)]
pub struct Uh1hSystem {
    pub model: Uh1h,
    pub env: Environment,
}

impl Uh1hSystem {
    pub fn new(model: Uh1h, env: Environment) -> Self {
        Self { model, env }
    }

    /// The environment with the gust `w` (body axes, ft/s; none: the
    /// environment's own).
    #[inline(always)]
    fn env_with(&self, w: &[f64]) -> Environment {
        match w {
            [u, v, wz] => Environment { gust_body_ft_s: [*u, *v, *wz], ..self.env },
            _ => self.env,
        }
    }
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

/// Why a state of the UH-1H is beyond any physical value, if it is.
pub fn check_uh1h_state(x: &State) -> Result<(), String> {
    if !x.is_finite() {
        return Err("a state is not finite".into());
    }
    if x.theta_rad.abs() > 85f64.to_radians() {
        return Err(format!("pitch attitude {:.1} deg is near the Euler singularity", x.theta_rad.to_degrees()));
    }
    if x.airspeed_ft_s() > 1000.0 || x.p_rad_s.abs() > 20.0 || x.q_rad_s.abs() > 20.0 || x.r_rad_s.abs() > 20.0 {
        return Err("speed or body rate beyond any physical value".into());
    }
    Ok(())
}

/// Why a step of `dt_s` cannot integrate a structure extension's lag of the
/// model (RK4 on a lag of τ is stable to τ ≈ dt/2.8, the coupled rotor-body
/// modes sooner), if it cannot: an error naming it, rather than a divergence
/// that names nothing.
pub fn check_lags(model: &Uh1h, dt_s: f64) -> Result<(), String> {
    let lags = [
        (crate::coeffs::structure::TAU_FLAP, model.rotor_lags.tau_flap_s),
        (crate::coeffs::structure::TAU_INFLOW, model.rotor_lags.tau_inflow_s),
    ];
    for (name, tau) in lags {
        if tau > 0.0 && tau < MIN_LAG_STEPS * dt_s {
            return Err(format!(
                "{name} = {tau} s is too short for the time step {dt_s} s (at least {MIN_LAG_STEPS} steps, {:.4} s; \
                 or 0, the report's instantaneous rotor)",
                MIN_LAG_STEPS * dt_s
            ));
        }
    }
    Ok(())
}

/// Whether a state can move the model's derivative or outputs (the positions
/// cannot: the model is the same everywhere over the ground).
const fn feeds_back(s: StateId) -> bool {
    !matches!(s, StateId::XNorth | StateId::YEast)
}

/// A state of the `flapping` or `inflow` structure extension.
const fn is_rotor_extension(s: StateId) -> bool {
    matches!(s, StateId::A1f | StateId::B1f | StateId::LambdaI)
}

/// The states a filter corrects: those that feed back but the altitude, and
/// the heading (measured); the rotor states with `extended`.
const fn is_filtered(s: StateId, extended: bool) -> bool {
    match s {
        StateId::XNorth | StateId::YEast | StateId::H => false,
        _ => extended || !is_rotor_extension(s),
    }
}

/// The indices of the states `keep` keeps, in vector order.
fn states_where(keep: impl Fn(StateId) -> bool) -> Vec<usize> {
    StateId::ALL.into_iter().filter(|s| keep(*s)).map(StateId::index).collect()
}

/// The propagated states: all but the positions and, for the report's
/// structure, the extensions' rotor states (held, unused).
static FEED: LazyLock<Vec<usize>> = LazyLock::new(|| states_where(|s| feeds_back(s) && !is_rotor_extension(s)));
/// With the `flapping` or `inflow` extension: all but the positions.
static FEED_EXT: LazyLock<Vec<usize>> = LazyLock::new(|| states_where(feeds_back));
static FILTERED: LazyLock<Vec<usize>> = LazyLock::new(|| states_where(|s| is_filtered(s, false)));
static FILTERED_EXT: LazyLock<Vec<usize>> = LazyLock::new(|| states_where(|s| is_filtered(s, true)));

/// The UH-1H's signals.
pub static SIGNALS: LazyLock<Signals> = LazyLock::new(|| {
    let angle = |s: StateId| matches!(s, StateId::Phi | StateId::Theta | StateId::Psi);
    Signals {
        states: StateId::ALL.into_iter().map(|s| Signal { name: Cow::Borrowed(s.name()), angle: angle(s) }).collect(),
        inputs: Channel::CONTROLS.into_iter().map(|c| Signal::named(c.name())).collect(),
        outputs: Channel::OUTPUTS
            .into_iter()
            .map(|c| Signal {
                name: Cow::Borrowed(c.name()),
                angle: matches!(c, Channel::Phi | Channel::Theta | Channel::Psi),
            })
            .collect(),
        disturbances: (0..3).map(|axis| Disturbance::Gust { axis }).collect(),
    }
});

/// The state of a slice of [`N_STATES`] values (NaN where it is short).
#[inline(always)]
fn state_of(x: &[f64]) -> State {
    match <&[f64; N_STATES]>::try_from(x) {
        Ok(a) => State::from_array(a),
        Err(_) => State::from_array(&std::array::from_fn(|i| x.get(i).copied().unwrap_or(f64::NAN))),
    }
}

/// The controls of a slice of four values (NaN where it is short).
#[inline(always)]
fn controls_of(u: &[f64]) -> Controls {
    match <[f64; 4]>::try_from(u) {
        Ok(a) => Controls::from_array(a),
        Err(_) => Controls::from_array(std::array::from_fn(|i| u.get(i).copied().unwrap_or(f64::NAN))),
    }
}

fn fault(e: ModelError) -> Fault {
    Fault(Box::new(e))
}

#[inline(always)]
fn write_dot(xdot: &mut [f64], d: &StateDot) {
    xdot.copy_from_slice(&d.to_array());
}

impl Dynamics for Uh1hSystem {
    fn signals(&self) -> &Signals {
        &SIGNALS
    }

    #[inline]
    fn evaluate(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        xdot: &mut [f64],
        y: &mut [f64],
    ) -> Result<f64, Fault> {
        let xs = state_of(x);
        let e = self.model.evaluate(&xs, &controls_of(u), &self.env_with(w), hint).map_err(fault)?;
        write_dot(xdot, &e.xdot);
        y.copy_from_slice(&outputs(&xs, &e));
        Ok(e.main_rotor.lambda)
    }

    #[inline]
    fn derivative(&self, x: &[f64], u: &[f64], w: &[f64], hint: f64, xdot: &mut [f64]) -> Result<f64, Fault> {
        let (d, lambda) =
            self.model.derivatives(&state_of(x), &controls_of(u), &self.env_with(w), hint).map_err(fault)?;
        write_dot(xdot, &d);
        Ok(lambda)
    }

    fn state_step(&self, i: usize) -> f64 {
        StateId::ALL.get(i).map_or(1e-5, |s| state_step(*s))
    }

    fn input_step(&self, _k: usize) -> f64 {
        CONTROL_STEP_CENTRAL_IN
    }

    fn forward_input_step(&self, _k: usize) -> f64 {
        CONTROL_STEP_IN
    }

    fn disturbance_step(&self, _k: usize) -> f64 {
        state_step(StateId::U)
    }

    fn propagated(&self) -> &[usize] {
        if self.model.has_rotor_states() { &FEED_EXT } else { &FEED }
    }

    fn filtered(&self) -> &[usize] {
        if self.model.has_rotor_states() { &FILTERED_EXT } else { &FILTERED }
    }

    /// Every 4 steps (0.04 s at 100 Hz; the unit test
    /// `columns_match_central_differences_of_the_simulation` holds every
    /// column within 1 % of central differences of whole simulations); with
    /// the rotor's structure extensions (lags of 0.1 s in the coupled
    /// body-rotor modes) every 2.
    fn refresh_steps(&self) -> usize {
        if self.model.has_rotor_states() { 2 } else { 4 }
    }

    fn input_delay_s(&self) -> Option<&[f64]> {
        Some(&self.model.input_delay_s)
    }

    fn check_state(&self, x: &[f64]) -> Result<(), String> {
        check_uh1h_state(&state_of(x))
    }

    fn check_step(&self, dt_s: f64) -> Result<(), String> {
        check_lags(&self.model, dt_s)
    }

    fn pose(&self, x: &[f64]) -> Option<[f64; 6]> {
        let s = state_of(x);
        Some([s.x_north_ft, s.y_east_ft, -s.h_ft, s.phi_rad, s.theta_rad, s.psi_rad])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The filter's states are the ones it always corrected: every state but
    /// the positions and the altitude (the heading among them), the rotor's
    /// only with its extensions.
    #[test]
    fn the_state_sets_are_the_reports() {
        assert_eq!(FEED.len(), N_STATES - 5);
        assert_eq!(FEED_EXT.len(), N_STATES - 2);
        assert_eq!(FILTERED.len(), 15);
        assert!(FILTERED.contains(&StateId::Psi.index()) && !FILTERED.contains(&StateId::H.index()));
        assert_eq!(FILTERED_EXT.len(), 18);
        assert!(FILTERED.iter().all(|i| FEED.contains(i)));
    }
}
