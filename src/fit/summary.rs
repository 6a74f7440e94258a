//! What an estimator reports beyond the output-error fit it builds on: the
//! filter-error method's turbulence and relaxation, the fit in both domains'
//! frequency-response rows.  Plain data, below the estimators that fill it and
//! the result that carries it.

use serde::Serialize;

use super::spec::FrequencyModel;
use crate::record::channels::Channel;
use crate::record::maneuver::Condition;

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

/// One input sensor's noise as the estimator flies it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControlSensor {
    /// The record channel.
    pub channel: Channel,
    /// Its index among the model's inputs.
    pub input: usize,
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
    /// The history channels' noise, 1 σ (model units), which the model's
    /// memory flies (the UH-1H's roll and pitch gyros, rad/s, which its
    /// stabilizer bar flies; `None`: not shown by the record).
    pub history: Vec<(Channel, Option<f64>)>,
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

impl FilterSummary {
    /// Every intensity in the category `none` (below a tenth of light
    /// turbulence's at its condition): a record flown in calm air.
    pub fn calm_air(&self) -> bool {
        !self.intensities.is_empty() && self.intensities.iter().all(|i| i.category == "none")
    }

    /// What a filter-error fit of a record flown in calm air should tell its
    /// user, if it was one (see docs/estimation.md, "The filter-error method
    /// in calm air").
    pub fn calm_air_note(&self) -> Option<&'static str> {
        self.calm_air().then_some(
            "every intensity is below a tenth of light turbulence's: the record shows calm air, and the \
             filter has no turbulence to correct. Output error (the default method) is the method here, in a \
             fraction of the time (on three calm records measured, its estimates lay within 2.2 standard errors \
             of this method's). Near their floor the intensities leave the filter-error likelihood so flat that its iterations can end at optima up to a \
             standard error apart.",
        )
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::condition::Condition;

    fn summary(sigmas: &[(&'static str, f64)]) -> FilterSummary {
        let intensities = sigmas
            .iter()
            .map(|&(axis, sigma_ft_s)| Intensity {
                condition: Condition::Hover,
                axis,
                sigma_ft_s,
                std_error_ft_s: 0.01,
                category: crate::turbulence::category(
                    sigma_ft_s,
                    match axis {
                        "u" => crate::turbulence::GustAxis::U,
                        "v" => crate::turbulence::GustAxis::V,
                        _ => crate::turbulence::GustAxis::W,
                    },
                    0.0,
                    0.0,
                ),
            })
            .collect();
        FilterSummary { updates: 3, ln_det_r: vec![], intensities, max_kc: 0.5, bound_states: 0 }
    }

    /// Calm air is every intensity below a tenth of light turbulence's; one
    /// axis in light turbulence, or no intensities at all, is not.
    #[test]
    fn calm_air_is_every_intensity_below_a_tenth_of_light() {
        let calm = summary(&[("u", 0.01), ("v", 0.05), ("w", 0.13)]);
        assert!(calm.calm_air());
        assert!(calm.calm_air_note().is_some_and(|n| n.contains("Output error")));
        let light_w = summary(&[("u", 0.01), ("v", 0.05), ("w", 2.5)]);
        assert!(!light_w.calm_air() && light_w.calm_air_note().is_none());
        assert!(!summary(&[]).calm_air());
    }
}
