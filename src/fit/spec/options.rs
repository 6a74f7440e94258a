//! The `[fit]` table of a spec: how a fit weighs, flies, iterates and judges,
//! each option with its default.

use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weights {
    Ml,
    Fixed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Inputs {
    Deltas,
    Absolute,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BiasMode {
    None,
    Global,
    PerManeuver,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitOptions {
    pub outputs: Vec<String>,
    #[serde(default = "d_weights")]
    pub weights: Weights,
    #[serde(default = "d_inputs")]
    pub inputs: Inputs,
    #[serde(default = "d_pre")]
    pub pre_input_s: f64,
    #[serde(default = "d_window")]
    pub max_window_s: f64,
    #[serde(default = "d_iter")]
    pub max_iterations: u64,
    #[serde(default = "d_true")]
    pub drop_insensitive: bool,
    #[serde(default = "d_insens")]
    pub insensitivity_limit_percent: f64,
    #[serde(default = "d_corr")]
    pub correlation_limit: f64,
    /// Lag window of the colored-residual correction, s.
    #[serde(default = "d_lag")]
    pub colored_lag_s: f64,
    /// How the sensitivities are computed (the iterations' and the statistics').
    #[serde(default = "d_sens")]
    pub sensitivities: SensitivityMethod,
    /// What the fit matches: time histories, or sweeps' frequency responses.
    #[serde(default = "d_domain")]
    pub domain: Domain,
    /// The model's responses a frequency-domain fit matches to the flight's.
    #[serde(default = "d_frequency_model")]
    pub frequency_model: FrequencyModel,
    /// In a fit of both domains, the share of the cost the frequency responses
    /// carry, in (0, 1).
    #[serde(default = "d_frequency_weight")]
    pub frequency_weight: f64,
    /// The estimator: output error with the control sensors' noise (the
    /// default), output error taking the controls as exact, or the
    /// filter-error method for flight in turbulence ([`crate::fit::filter`]).
    #[serde(default = "d_method")]
    pub method: Method,
    /// The noise draws the input-noise covariance is estimated from
    /// ([`crate::fit::input_noise`]).
    #[serde(default = "d_input_noise_draws")]
    pub input_noise_draws: usize,
}

/// The time-domain estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Output error with the control sensors' noise (errors in variables): the
    /// output-error estimate, whose bounds take in the noise of the measured
    /// controls (and of the rates the stabilizer bar's history flies),
    /// propagated through the model.
    InputNoise,
    /// Output error: the model flown open loop through the controls as
    /// measured, taken as exact; every deviation is measurement noise.
    OutputError,
    /// The filter-error method: the model's prediction corrected at each sample
    /// by a steady-state Kalman gain, with the turbulence's intensity estimated;
    /// the innovations are fitted.
    FilterError,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::InputNoise => "input_noise",
            Method::OutputError => "output_error",
            Method::FilterError => "filter_error",
        }
    }
}

fn d_method() -> Method {
    Method::InputNoise
}

/// The noise draws behind the input-noise covariance, by default: its
/// sampling error is sqrt(2/64) = 18 % of the inputs' part of a variance, a
/// few percent of a standard error ([`crate::fit::input_noise`]).
pub const DEFAULT_INPUT_NOISE_DRAWS: usize = 64;

fn d_input_noise_draws() -> usize {
    DEFAULT_INPUT_NOISE_DRAWS
}

impl Method {
    /// Output error, with or without the inputs' noise: the estimators that fly
    /// the model open loop (those the trade-off front and the validation take).
    pub fn is_output_error(self) -> bool {
        matches!(self, Method::InputNoise | Method::OutputError)
    }
}

fn d_frequency_weight() -> f64 {
    0.5
}

/// How a frequency-domain fit takes the model's responses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrequencyModel {
    /// Flown through each recorded sweep and identified as the flight is: what
    /// the identification does to both (its windows, the sweep's amplitude)
    /// cancels.  Eight sweep simulations per evaluation.
    Flown,
    /// Linearised at each sweep's trim: no simulation, but every difference
    /// between the flight's identified response and a linear model's is laid
    /// on the coefficients.
    Linearised,
}

impl FrequencyModel {
    /// The name the spec gives it.
    pub fn name(self) -> &'static str {
        match self {
            FrequencyModel::Flown => "flown",
            FrequencyModel::Linearised => "linearised",
        }
    }
}

fn d_frequency_model() -> FrequencyModel {
    FrequencyModel::Flown
}

/// What a fit matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Domain {
    /// The time histories of the steps, doublets and multisteps (output error).
    Time,
    /// The frequency responses of the sweeps (the sum of the on-axis cost J).
    Frequency,
    /// Both together: the time histories of the steps and multisteps, and
    /// the sweeps' on-axis frequency responses, in one cost.
    Both,
}

impl Domain {
    /// The name the spec and the command line give it.
    pub fn name(self) -> &'static str {
        match self {
            Domain::Time => "time",
            Domain::Frequency => "frequency",
            Domain::Both => "both",
        }
    }
}

fn d_domain() -> Domain {
    Domain::Time
}

/// How the sensitivities dy/dθ are computed (the iterations' and the statistics').
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensitivityMethod {
    /// The variational equations, flown beside each maneuver's simulation
    /// ([`crate::dynamics::variational`]).
    Variational,
    /// Finite differences: one perturbed simulation per parameter and maneuver
    /// (forward, in the iterations), or two (central, in the statistics).
    Differences,
}

fn d_sens() -> SensitivityMethod {
    SensitivityMethod::Variational
}

fn d_weights() -> Weights {
    Weights::Ml
}
fn d_inputs() -> Inputs {
    Inputs::Deltas
}
fn d_pre() -> f64 {
    1.0
}
fn d_window() -> f64 {
    14.0
}
fn d_iter() -> u64 {
    25
}
fn d_true() -> bool {
    true
}
fn d_insens() -> f64 {
    10.0
}
fn d_corr() -> f64 {
    0.9
}
fn d_lag() -> f64 {
    2.0
}
