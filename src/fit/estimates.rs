//! What a fit says of each parameter: its estimate, its bounds, the share of
//! them the inputs' noise carries, and how far it can be trusted.

use serde::Serialize;

/// How far an estimate can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamStatus {
    /// Estimated; standard error within 20 % and no strong correlation.
    Estimated,
    /// Estimated, but strongly correlated with another parameter.
    Correlated,
    /// Standard error above 20 % of the value (Tischler's CR% guideline).
    PoorlyDetermined,
    /// Ended at one of its bounds.
    AtBound,
    /// The record cannot see it; fixed at its starting value before the fit.
    InsensitiveFixed,
    /// The record cannot see it (I% above the limit) but it was left free.
    Insensitive,
}

impl ParamStatus {
    /// The status as the report and the summary print it.
    pub fn text(self) -> &'static str {
        match self {
            ParamStatus::Estimated => "estimated",
            ParamStatus::Correlated => "correlated",
            ParamStatus::PoorlyDetermined => "poorly determined",
            ParamStatus::AtBound => "at bound",
            ParamStatus::InsensitiveFixed => "insensitive (fixed)",
            ParamStatus::Insensitive => "insensitive",
        }
    }
}

/// One parameter's estimate with its statistics: what every fit reports
/// of each parameter, in the time domain and in the frequency domain alike
/// (what an estimator does not compute is NaN, or empty).
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// The parameter's name (a coefficient's dotted name, `bias.q_rad_s`, ...).
    pub label: String,
    /// `coefficient`, or the nuisance parameter's kind (`bias`, `delay`, ...).
    pub kind: &'static str,
    pub unit: String,
    /// Where the fit started.
    pub baseline: f64,
    pub estimate: f64,
    /// Standard error corrected for colored residuals.
    pub std_error: f64,
    /// The Cramér-Rao bound.
    pub std_error_cramer_rao: f64,
    /// The share of its variance (std_error²) from the measured inputs' noise
    /// (the control sensors' and the bar history's gyros'); NaN where the
    /// estimator takes the inputs as exact.
    pub input_noise_share: f64,
    /// The part of it from the gyros' noise in the stabilizer bar's history
    /// (the rest is the controls', up to the draws' sampling of the cross
    /// terms); NaN likewise.
    pub input_noise_share_gyros: f64,
    pub insensitivity_percent: f64,
    pub at_bound: Option<&'static str>,
    pub status: ParamStatus,
    pub correlated_with: Vec<(String, f64)>,
}

impl Estimate {
    /// The change from the start, in percent of the start's magnitude (NaN
    /// from a start of zero).
    pub fn percent_change(&self) -> f64 {
        if self.baseline != 0.0 { 100.0 * (self.estimate - self.baseline) / self.baseline.abs() } else { f64::NAN }
    }
    /// The standard error in percent of the estimate's magnitude (CR%).
    pub fn cr_percent(&self) -> f64 {
        if self.estimate != 0.0 { 100.0 * self.std_error / self.estimate.abs() } else { f64::NAN }
    }
}

impl ParamStatus {
    /// The status of an estimate: at a bound, else insensitive (a coefficient
    /// the record barely sees), else correlated, else poorly determined (a
    /// coefficient's standard error above 20 % of its value, or unknown), else
    /// estimated.
    pub fn of(
        at_bound: bool,
        coefficient: bool,
        insensitive: bool,
        correlated: bool,
        std_error: f64,
        estimate: f64,
    ) -> Self {
        if at_bound {
            ParamStatus::AtBound
        } else if coefficient && insensitive {
            ParamStatus::Insensitive
        } else if correlated {
            ParamStatus::Correlated
        } else if coefficient && (std_error.is_nan() || std_error > 0.2 * estimate.abs()) {
            ParamStatus::PoorlyDetermined
        } else {
            ParamStatus::Estimated
        }
    }
}

/// Which bound an estimate ended at (within a billionth of its scale), if any.
pub fn at_bound(estimate: f64, lower: f64, upper: f64, scale: f64) -> Option<&'static str> {
    let eps = 1e-9 * scale;
    if estimate <= lower + eps {
        Some("lower")
    } else if estimate >= upper - eps {
        Some("upper")
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_status_takes_the_first_that_applies() {
        assert_eq!(ParamStatus::of(true, true, true, true, f64::NAN, 1.0), ParamStatus::AtBound);
        assert_eq!(ParamStatus::of(false, true, true, true, 0.01, 1.0), ParamStatus::Insensitive);
        assert_eq!(ParamStatus::of(false, false, true, true, 0.01, 1.0), ParamStatus::Correlated);
        assert_eq!(ParamStatus::of(false, true, false, false, 0.3, 1.0), ParamStatus::PoorlyDetermined);
        assert_eq!(ParamStatus::of(false, true, false, false, f64::NAN, 1.0), ParamStatus::PoorlyDetermined);
        // (a nuisance parameter's relative error does not count)
        assert_eq!(ParamStatus::of(false, false, false, false, 3.0, 1.0), ParamStatus::Estimated);
        assert_eq!(at_bound(0.0, 0.0, 1.0, 1.0), Some("lower"));
        assert_eq!(at_bound(0.5, 0.0, 1.0, 1.0), None);
    }
}
