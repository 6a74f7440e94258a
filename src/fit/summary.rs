//! What an estimator reports beyond the output-error fit it builds on: the
//! filter-error method's turbulence and relaxation, the fit in both domains'
//! frequency-response rows.  Plain data, below the estimators that fill it and
//! the result that carries it.

use serde::Serialize;

use super::spec::FrequencyModel;
use crate::record::maneuver::Condition;
use crate::state::Axis;

/// What an estimator adds to a time-domain fit's result.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum MethodSummary {
    /// Output error: nothing beyond the fit.
    #[default]
    OutputError,
    /// The filter-error method's relaxation and turbulence.
    FilterError(FilterSummary),
    /// A fit in both domains: what its frequency rows came to.
    Joint(FrequencyRows),
    /// Output error with the control sensors' noise: the noise it flew.
    InputNoise(InputNoiseSummary),
}

/// One control sensor's noise as the estimator flies it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControlSensor {
    pub axis: Axis,
    /// 1 σ, model units (in).
    pub sigma_in: f64,
    /// The time base's samples per sensor sample (2: a 50 Hz sensor on a
    /// 100 Hz base).
    pub stride: usize,
}

/// What output error with the control sensors' noise reports beyond output
/// error (each parameter's share of its variance is in the statistics).
#[derive(Debug, Clone, PartialEq)]
pub struct InputNoiseSummary {
    /// The control sensors whose noise the record shows, as flown.
    pub sensors: Vec<ControlSensor>,
    /// The roll and pitch gyros' noise, 1 σ (rad/s), which the stabilizer
    /// bar's history flies (`None`: not shown by the record).
    pub rates_rad_s: [Option<f64>; 2],
    /// The noise draws behind the covariance.
    pub draws: usize,
}

/// The turbulence intensity a filter-error fit estimated on one axis of one
/// condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Intensity {
    pub condition: Condition,
    /// `u`, `v` or `w`.
    pub axis: &'static str,
    pub sigma_ft_s: f64,
    pub std_error_ft_s: f64,
    /// The Dryden category it lies nearest at the condition's altitude and
    /// airspeed (`none` below a tenth of light).
    pub category: &'static str,
}

/// What a filter-error fit reports beyond an output-error one.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterSummary {
    /// Estimates of R, and ln det R after each.
    pub updates: usize,
    pub ln_det_r: Vec<f64>,
    pub intensities: Vec<Intensity>,
    /// The largest diag(KC) over the maneuvers' gains at the estimate (before
    /// the bound), and how many of their states the bound held.
    pub max_kc: f64,
    pub bound_states: usize,
}

/// What the frequency rows of a fit in both domains came to.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyRows {
    /// The sweeps' record, and its SHA-256.
    pub record: String,
    pub record_sha256: Option<String>,
    /// The share of the cost they carry, and their weight's factor.
    pub share: f64,
    pub emphasis: f64,
    /// The share they carry at the estimate, with the final weights.
    pub share_at_estimate: f64,
    pub model: FrequencyModel,
    /// Each response: label, J at the start, J at the estimate.
    pub costs: Vec<(String, f64, f64)>,
    /// Each response's cost frequencies fitted, of 20 (the others flagged or
    /// beyond the linear range).
    pub fitted: Vec<usize>,
    /// The on-axis responses left out whole (every frequency flagged or
    /// beyond the linear range).
    pub left_out: Vec<String>,
}

impl FrequencyRows {
    /// The sums of J at the start and at the estimate.
    pub fn totals(&self) -> (f64, f64) {
        self.costs.iter().fold((0.0, 0.0), |(a, b), c| (a + c.1, b + c.2))
    }
}
