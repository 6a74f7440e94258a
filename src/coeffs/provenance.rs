//! Where a fitted set came from: the `[provenance]` table that every fit writes
//! beside the coefficients (time domain, frequency domain, both), and that
//! `accept`, `check` and the next fit read.  One typed structure for every kind
//! of fit, written and read through serde; keys it does not know are kept by
//! the set (older writers) and ignored here.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{CoeffError, Coefficients};

/// One coefficient's estimate in a fit's provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateRecord {
    /// The value the fit started from (`start` in sets written before the
    /// frequency-domain fit used this name).
    #[serde(alias = "start")]
    pub baseline: f64,
    pub estimate: f64,
    /// Standard errors, where the fit had them (absent: unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std_error: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std_error_cramer_rao: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<String>,
}

/// A turbulence intensity a filter-error fit estimated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TurbulenceRecord {
    pub sigma_ft_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std_error_ft_s: Option<f64>,
    pub category: String,
}

/// A correction the data compatibility check applied to the record before the
/// fit (in the channel's record units; `kind` is `bias`, `scale` or `delay_s`):
/// whoever re-flies the fit applies it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorrectionRecord {
    pub channel: String,
    pub kind: String,
    pub value: f64,
}

/// The loading a fit started from (the record's, where its metadata gives it,
/// else the starting set's): the fitted c.g. is this plus what the fit moved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadingRecord {
    pub gross_weight_lb: f64,
    pub cg_station_in: f64,
}

impl LoadingRecord {
    /// The loading `set` is at: its gross weight and the c.g. station its
    /// `geometry.x_cg` implies.
    pub fn of(set: &Coefficients) -> Result<Self, CoeffError> {
        Ok(Self {
            gross_weight_lb: set.scalar("mass.weight")?,
            cg_station_in: crate::coeffs::loading::cg_station_in(set)?,
        })
    }
}

/// The `[provenance]` table of a fitted set.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Provenance {
    #[serde(default)]
    pub name: String,
    /// The tool and model version that wrote it.
    #[serde(default)]
    pub tool: String,
    #[serde(default)]
    pub model_version: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub date: Option<String>,
    /// The flight record, its SHA-256, the rate it was read at and its channel map.
    #[serde(default)]
    pub record: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub record_sha256: Option<String>,
    /// The fit spec: its origin, SHA-256 and text.
    #[serde(default)]
    pub spec: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_sha256: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_text: Option<String>,
    /// The estimator (`input_noise`, `output_error`, `filter_error`) of a
    /// time-domain fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// `both` or `frequency` (absent: the time domain).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain: Option<String>,
    /// A frequency-domain fit's model responses (`flown`, `linearised`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_model: Option<String>,
    /// A filter-error fit's turbulence, by `<condition>.<axis>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turbulence: Option<BTreeMap<String, TurbulenceRecord>>,
    /// A fit in both domains: the sweeps' record and its SHA-256, their share.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweeps_record: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweeps_record_sha256: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_weight: Option<f64>,
    /// The sum of the responses' cost J at the start and at the estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_j_before: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_j_after: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub record_rate_hz: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel_map: Option<String>,
    /// Whether the data compatibility check ran before the fit, and the
    /// corrections it applied to the record.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub compat_checked: bool,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub compat_corrections: Vec<CorrectionRecord>,
    /// The loading the fit started from: `validate` moves the set from it to
    /// another record's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loading: Option<LoadingRecord>,
    /// The starting set.
    #[serde(default)]
    pub start: String,
    /// A time-domain fit's weighted cost at the start and at the estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_before: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_after: Option<f64>,
    #[serde(default)]
    pub iterations: u64,
    /// Whether the fit converged (a set that did not is a best iterate).
    #[serde(default)]
    pub converged: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub termination: Option<String>,
    /// The maneuvers fitted.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub maneuvers: Vec<String>,
    /// Every free coefficient's estimate.
    #[serde(default)]
    pub estimates: BTreeMap<String, EstimateRecord>,
    /// The nuisance parameters at the estimate (initial-condition and control
    /// offsets, biases, delays): with the coefficients they reproduce the
    /// fit's responses exactly, which is what `accept` and `check` re-fly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nuisance: Option<BTreeMap<String, f64>>,
}

impl Provenance {
    /// The `tool` this build writes.
    pub fn this_tool() -> String {
        format!("uh1h-fit {}", env!("CARGO_PKG_VERSION"))
    }

    /// The provenance of `set`: `None` without a `[provenance]` table, an
    /// error naming the set where the table cannot be read.
    pub fn of(set: &Coefficients) -> Option<Result<Provenance, CoeffError>> {
        let value = set.extra("provenance")?;
        Some(value.clone().try_into().map_err(|e: toml::de::Error| CoeffError::Malformed {
            key: "provenance".into(),
            origin: set.origin().to_string(),
            message: e.message().to_string(),
        }))
    }

    /// Whether `set` records a fit that converged (`false` also without a
    /// readable provenance).
    pub fn converged_fit(set: &Coefficients) -> bool {
        matches!(Self::of(set), Some(Ok(p)) if p.converged)
    }

    /// As the table written into a set.
    pub fn to_table(&self) -> Result<toml::Table, CoeffError> {
        let bad =
            |message: String| CoeffError::Malformed { key: "provenance".into(), origin: self.name.clone(), message };
        match toml::Value::try_from(self).map_err(|e| bad(e.to_string()))? {
            toml::Value::Table(t) => Ok(t),
            _ => Err(bad("not a table".into())),
        }
    }

    /// `set` written as TOML with this provenance.
    pub fn write(&self, set: &Coefficients) -> Result<String, CoeffError> {
        set.to_toml_string(&[("provenance", self.to_table()?)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_provenance_reads_back_as_written() {
        let mut p = Provenance {
            name: "x-fit".into(),
            tool: Provenance::this_tool(),
            record: "flight.mcap".into(),
            iterations: 7,
            converged: true,
            maneuvers: vec!["m01".into()],
            ..Default::default()
        };
        p.estimates.insert(
            "tail_rotor.T4".into(),
            EstimateRecord {
                baseline: 14.9,
                estimate: 17.5,
                std_error: Some(0.01),
                std_error_cramer_rao: None,
                status: Some("estimated".into()),
            },
        );
        p.nuisance = Some(BTreeMap::from([("bias.p_rad_s".to_string(), 1e-3)]));
        let set = Coefficients::baseline().unwrap();
        let text = p.write(&set).unwrap();
        let back = Coefficients::from_toml_str(&text, "written").unwrap();
        assert_eq!(Provenance::of(&back).unwrap().unwrap(), p);
        assert!(Provenance::converged_fit(&back));
        assert!(!Provenance::converged_fit(&set));
    }

    #[test]
    fn an_older_frequency_set_reads_its_start_as_the_baseline() {
        let t: toml::Table =
            toml::from_str("record = \"r\"\n[estimates.\"fin.k1\"]\nstart = 1.0\nestimate = 2.0\n").unwrap();
        let p: Provenance = toml::Value::Table(t).try_into().unwrap();
        assert_eq!(p.estimates["fin.k1"].baseline, 1.0);
        assert!(!p.converged);
    }

    #[test]
    fn a_malformed_table_is_an_error_naming_the_set() {
        let set = Coefficients::baseline().unwrap();
        let text = set.to_toml_string(&[("provenance", toml::from_str("iterations = \"many\"").unwrap())]).unwrap();
        let back = Coefficients::from_toml_str(&text, "odd.toml").unwrap();
        let e = Provenance::of(&back).unwrap().unwrap_err().to_string();
        assert!(e.contains("odd.toml"), "{e}");
    }
}
