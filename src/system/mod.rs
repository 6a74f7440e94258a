//! The model interface: what an estimator needs of a model.
//!
//! A model is seen in two parts:
//! - [`Dynamics`]: the model at one set of parameter values and one flight
//!   condition, ẋ = f(x, u, w), y = g(x, u, w), with its states x, its inputs
//!   u (record channels: the pilot's controls), its disturbances w (the air's
//!   motion, the filter-error method's process noise) and its outputs y
//!   (record channels), each named ([`Signals`]) and sized at run time, in the
//!   model's own units;
//! - [`Model`]: the model over its parameters: its parameter sets
//!   ([`ParameterSet`]), its dynamics at a set and a condition, its trim at a
//!   condition the record shows, and where a flight of it starts from the
//!   record's history before the window.
//!
//! The estimators, the frequency responses and the studies are written over
//! these traits; the TM-73254 UH-1H is one implementation
//! ([`crate::tm73254`]).

use std::borrow::Cow;

use thiserror::Error;

use crate::coeffs::{CoeffError, Extension, Schedule};

pub mod rows;
pub mod trim_request;

pub use rows::Rows;
pub use trim_request::TrimRequest;

/// A model's failure to evaluate (a root it cannot find, a state it cannot
/// take): the model's own error, boxed.
#[derive(Debug, Error)]
#[error(transparent)]
pub struct Fault(pub Box<dyn std::error::Error + Send + Sync>);

impl Fault {
    /// A fault that is a message only.
    pub fn message(text: impl Into<String>) -> Self {
        Fault(text.into().into())
    }
}

/// One signal of a model: its name (the house's, its unit in it: `p_rad_s`;
/// an input's or an output's is the record channel it is compared with).
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub name: Cow<'static, str>,
    /// An attitude angle (the frequency responses' bandwidth criteria read
    /// the attitude responses).
    pub angle: bool,
}

impl Signal {
    /// A signal that is not an angle.
    pub const fn named(name: &'static str) -> Self {
        Signal { name: Cow::Borrowed(name), angle: false }
    }

    /// An attitude angle.
    pub const fn angle(name: &'static str) -> Self {
        Signal { name: Cow::Borrowed(name), angle: true }
    }
}

/// What drives a disturbance input of a model: the process noise the
/// filter-error method estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Disturbance {
    /// The air's velocity along one body axis (0 forward, 1 right, 2 down),
    /// ft/s: turbulence, shaped by the Dryden filter of that axis.
    Gust { axis: usize },
}

/// The names of a model's states, inputs and outputs, and its disturbances,
/// in vector order.
#[derive(Debug, Clone, PartialEq)]
pub struct Signals {
    pub states: Vec<Signal>,
    pub inputs: Vec<Signal>,
    pub outputs: Vec<Signal>,
    pub disturbances: Vec<Disturbance>,
}

impl Signals {
    /// The index of the state named `name`.
    pub fn state(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }

    /// The index of the input named `name`.
    pub fn input(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|s| s.name == name)
    }

    /// The index of the output named `name`.
    pub fn output(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|s| s.name == name)
    }
}

/// The forward differences' steps, as a fraction of the central ones a model
/// gives ([`Dynamics::state_step`]): a forward difference's error is half its
/// step times the curvature, and at a kink (u|u| at hover, u = 0) the step
/// itself, so its steps are a hundredth.
pub const FORWARD_STEP_FRACTION: f64 = 1e-2;

/// A model at one set of parameter values and one flight condition:
/// ẋ = f(x, u, w), y = g(x, u, w).
///
/// Every slice is in [`Signals`] order: `x` and `xdot` the states, `u` the
/// inputs, `w` the disturbances (an empty slice, or zeros, in still air), `y`
/// the outputs.  `hint` is what the model carries from one evaluation to the
/// next (a root finder's starting point; NaN where there is none): each
/// evaluation returns the one the next should start from.  It changes nothing
/// but the speed of an evaluation.
pub trait Dynamics: Send + Sync {
    /// The model's signals.
    fn signals(&self) -> &Signals;

    /// The state derivative and the outputs at (x, u, w).
    fn evaluate(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        xdot: &mut [f64],
        y: &mut [f64],
    ) -> Result<f64, Fault>;

    /// The state derivative alone (an integrator's inner stages).
    fn derivative(&self, x: &[f64], u: &[f64], w: &[f64], hint: f64, xdot: &mut [f64]) -> Result<f64, Fault>;

    /// The central-difference step of state `i`, in its unit: small against
    /// the state's range, large against the model's rounding.
    fn state_step(&self, i: usize) -> f64;

    /// The central-difference step of input `k`.
    fn input_step(&self, k: usize) -> f64;

    /// The forward-difference step of input `k` (the variational passes').
    fn forward_input_step(&self, k: usize) -> f64 {
        FORWARD_STEP_FRACTION * self.input_step(k)
    }

    /// The central-difference step of disturbance `k`.
    fn disturbance_step(&self, k: usize) -> f64;

    /// The change of input `k` over which a variational pass holds the
    /// model's Jacobians no longer (an input's edge ends its interval): 500
    /// central steps.
    fn input_span(&self, k: usize) -> f64 {
        500.0 * self.input_step(k)
    }

    /// The states that move the derivative or the outputs, in vector order:
    /// the ones a variational pass propagates (a position over flat ground
    /// moves nothing).
    fn propagated(&self) -> &[usize];

    /// The states a filter corrects, in vector order (a subset of
    /// [`Self::propagated`]).
    fn filtered(&self) -> &[usize];

    /// Integration steps between refreshes of the model's Jacobians in a
    /// variational pass (more often where the model has fast modes).
    fn refresh_steps(&self) -> usize {
        4
    }

    /// Each input's own time delay, s, where the model carries one (the
    /// simulation flies each input this long late).
    fn input_delay_s(&self) -> Option<&[f64]> {
        None
    }

    /// Why a state is beyond what the model can fly (a diverged simulation),
    /// if it is.
    fn check_state(&self, x: &[f64]) -> Result<(), String> {
        if x.iter().all(|v| v.is_finite()) { Ok(()) } else { Err("a state is not finite".into()) }
    }

    /// Why a time step of `dt_s` cannot integrate the model (a lag shorter
    /// than the step), if it cannot.
    fn check_step(&self, _dt_s: f64) -> Result<(), String> {
        Ok(())
    }

    /// Where the aircraft is at state `x`: north, east, down (ft) and the
    /// roll, pitch and heading angles (rad), where the states say.
    fn pose(&self, _x: &[f64]) -> Option<[f64; 6]> {
        None
    }
}

/// A steady flight of a model: where a maneuver's flight starts before its
/// history and its offsets are applied.
#[derive(Debug, Clone, PartialEq)]
pub struct TrimPoint {
    pub state: Vec<f64>,
    pub inputs: Vec<f64>,
    /// The hint of the evaluation at the trim (see [`Dynamics`]).
    pub hint: f64,
}

/// The measured history of a maneuver's data run before its window, which a
/// model's memory (lags, a stabilizer bar) carries into the window: the inputs
/// as the model flies them, and the outputs [`Model::history_outputs`] names,
/// each corrected by its estimated bias; one row per sample up to and
/// including the window's first, at the window's step.
#[derive(Debug, Clone, Copy)]
pub struct History<'a> {
    /// Rows of the model's inputs (row major).
    pub inputs: &'a [f64],
    /// Rows of the history outputs (row major).
    pub outputs: &'a [f64],
    pub dt_s: f64,
}

/// A point of a model's parameter space: every parameter by name, and the
/// schedules of those that change with airspeed.
pub trait ParameterSet: Clone + std::fmt::Debug + Send + Sync {
    /// The value of parameter `name`.
    fn value(&self, name: &str) -> Result<f64, CoeffError>;
    /// Set parameter `name`.
    fn set_value(&mut self, name: &str, value: f64) -> Result<(), CoeffError>;
    /// The unit of parameter `name`, as its file writes it.
    fn unit(&self, name: &str) -> Option<&str>;
    /// Where the set came from (for messages).
    fn origin(&self) -> &str;
    /// The schedule of `name` on airspeed, if it has one.
    fn schedule(&self, name: &str) -> Option<&Schedule>;
    /// Whether any parameter is scheduled.
    fn is_scheduled(&self) -> bool;
    /// The set with `s` as its parameter's schedule.
    fn with_schedule(self, s: Schedule) -> Result<Self, CoeffError>;
    /// The set at a flight condition of nominal airspeed `kt`: every schedule
    /// taken at it.
    fn at_airspeed(&self, kt: f64) -> Result<Self, CoeffError>;
    /// The delays of the inputs the set carries as parameters of its own (a
    /// fit's delay parameters replace them), in input order.
    fn input_delays_s(&self) -> Option<Vec<f64>> {
        None
    }
    /// Set input `k`'s delay, where the set carries the delays.
    fn set_input_delay(&mut self, _k: usize, _value_s: f64) -> Result<(), CoeffError> {
        Ok(())
    }
    /// The lowest value of `name` a simulation of step `dt_s` can fly, where
    /// the parameter has one (a lag the step cannot integrate).
    fn lowest_flyable(&self, _name: &str, _dt_s: f64) -> Option<f64> {
        None
    }
    /// The structure extensions the set carries (the dynamics it adds to the
    /// model's base structure).
    fn extensions(&self) -> Vec<Extension> {
        Vec::new()
    }
    /// The structure extensions the model offers (a structure search tries
    /// each it does not carry).
    fn extensions_offered(&self) -> Vec<Extension> {
        Vec::new()
    }
    /// The set carrying the extensions `list` (those it does not carry yet at
    /// their starting values).
    fn with_extensions(&self, list: &[Extension]) -> Result<Self, CoeffError> {
        match list.first() {
            None => Ok(self.clone()),
            Some(e) => Err(CoeffError::Invalid {
                key: "structure".into(),
                origin: self.origin().to_string(),
                message: format!("the model has no `{e}` structure extension"),
            }),
        }
    }
    /// The set's structure switches: multipliers in [0, 1] that turn one of
    /// the model's terms on (a schedule search frees them one at a time).
    fn switches(&self) -> Vec<String> {
        Vec::new()
    }
    /// The loading the set flies at: gross weight (lb) and c.g. station (in),
    /// where it has one.
    fn loading(&self) -> Option<(f64, f64)> {
        None
    }
    /// The set at a flight's loading: its gross weight `weight_lb` and c.g.
    /// station `cg_station_in` where given (a set without a loading is left
    /// as it is).
    fn with_loading(
        &self,
        _weight_lb: Option<f64>,
        _cg_station_in: Option<f64>,
    ) -> Result<Self, crate::coeffs::loading::LoadingError> {
        Ok(self.clone())
    }
    /// What a set of the model is called in messages: a coefficient `set`,
    /// a `model file`.
    fn noun(&self) -> &'static str {
        "set"
    }
    /// The model's structure at this set, in words for a report (the
    /// extensions it carries and their values).
    fn structure_text(&self) -> String {
        "the model's own".to_string()
    }
    /// The set with the constants that follow others by definition made to
    /// follow them again, after a fit moved the parameters `freed`.
    fn with_derived(self, _freed: &dyn Fn(&str) -> bool) -> Self {
        self
    }
}

/// A model over its parameters: the sets it is given, the dynamics it flies
/// at a set and a condition, its trim, and where a flight starts.
pub trait Model: Clone + std::fmt::Debug + Send + Sync {
    /// A point of the model's parameter space.
    type Set: ParameterSet;
    /// The model flying at one set and condition.
    type Dynamics: Dynamics;

    /// The dynamics at `set` (schedules resolved) for a flight condition of
    /// nominal airspeed `kt`.
    fn dynamics(&self, set: &Self::Set, kt: f64) -> Result<Self::Dynamics, Fault>;

    /// [`Self::dynamics`] with the set's own input delays left out: a
    /// time-domain fit flies them in the inputs
    /// ([`ParameterSet::input_delays_s`]) and differences them there.
    fn undelayed(&self, set: &Self::Set, kt: f64) -> Result<Self::Dynamics, Fault> {
        self.dynamics(set, kt)
    }

    /// The steady flight of `dynamics` at `request`.
    fn trim(&self, dynamics: &Self::Dynamics, request: &TrimRequest) -> Result<TrimPoint, Fault>;

    /// The record channels whose history before a window the flight's start
    /// takes (besides the inputs), by name.
    fn history_outputs(&self) -> &[&'static str] {
        &[]
    }

    /// The state a maneuver's flight starts from: the trim's, with the memory
    /// the model's states carry of the measured history before the window.
    fn start(&self, _dynamics: &Self::Dynamics, trim: &TrimPoint, _history: &History) -> Vec<f64> {
        trim.state.clone()
    }

    /// Whether the model is a perturbation model: its states, inputs and
    /// outputs are changes from the trim the record shows before each
    /// maneuver, so that its inputs are flown as the measured changes and its
    /// outputs are added to the record's trim outputs before they are
    /// compared.
    fn perturbation(&self) -> bool {
        false
    }

    /// The start `x` with the states the model takes as settled (fast modes at
    /// their quasi-static values) set for the first inputs `u0`.
    fn settle(&self, _dynamics: &Self::Dynamics, _x: &mut [f64], _u0: &[f64], _hint: f64) {}
}
