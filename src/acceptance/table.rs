//! What an accepted set carries: its `[acceptance]` table (what it was
//! accepted against, its tolerances, metrics and golden trace), the errors of
//! accepting and checking, a check's rows, and how to accept.  Below the
//! checks, the acceptance and the two kinds' own files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::coeffs::{CoeffError, Coefficients};
use crate::io::WriteError;

/// Errors of accepting and checking sets.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum AcceptanceError {
    #[error(transparent)]
    Set(#[from] CoeffError),
    #[error("{set}: no [acceptance] table: the set has not been accepted (see `uh1h-fit accept`)")]
    NotAccepted { set: String },
    #[error("{set}: the [acceptance] table cannot be read: {message}")]
    Malformed { set: String, message: String },
    #[error(
        "{set}: accepted with model version `{accepted}`, this tool implements `{current}`: review the set's \
         responses and accept it again"
    )]
    ModelVersion { set: String, accepted: String, current: String },
    #[error("{set}: the flight record it was accepted against, {record}, is missing")]
    RecordMissing { set: String, record: String },
    #[error("{set}: the flight record {record} has changed since acceptance (SHA-256 now {now}, accepted {accepted})")]
    RecordChanged { set: String, record: String, now: String, accepted: String },
    #[error("{set}: the flight record {record} cannot be read")]
    Record {
        set: String,
        record: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{set}: golden trace {path}: {message}")]
    Golden { set: String, path: String, message: String },
    #[error("{set}: the fit spec it was accepted with")]
    Spec {
        set: String,
        #[source]
        source: Box<crate::fit::SpecError>,
    },
    #[error("{set}: the spec's parameter `{label}` has no accepted value in record.nuisance")]
    Nuisance { set: String, label: String },
    #[error("{set}: the model cannot be flown{what}")]
    Flight {
        set: String,
        /// What was being flown (empty, or ": the hover trim", ...).
        what: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{set}: {message}")]
    Accept { set: String, message: String },
    #[error(transparent)]
    Write(#[from] WriteError),
}

impl AcceptanceError {
    /// A short machine-readable name of the kind of problem (`--json`).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Set(_) => "unreadable_set",
            Self::NotAccepted { .. } => "not_accepted",
            Self::Malformed { .. } => "malformed_acceptance",
            Self::ModelVersion { .. } => "model_version_mismatch",
            Self::RecordMissing { .. } => "record_missing",
            Self::RecordChanged { .. } => "record_changed",
            Self::Record { .. } => "record_unreadable",
            Self::Golden { .. } => "golden_trace",
            Self::Spec { .. } | Self::Nuisance { .. } => "spec",
            Self::Flight { .. } => "flight",
            Self::Accept { .. } => "accept",
            Self::Write(_) => "write",
        }
    }
}

/// A rule of the `[acceptance]` table that a set's table breaks (a table
/// edited into something a check would pass vacuously is malformed).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TableRule {
    #[error("tolerances.{name} = {value} is outside 0..{hi}")]
    Tolerance { name: &'static str, value: f64, hi: f64 },
    #[error("golden.rate_hz = {0} is outside 0.1..100 Hz")]
    GoldenRate(f64),
    #[error("golden.path or golden.sha256 is empty")]
    GoldenRef,
    #[error("{what} = {value} is not a finite, non-negative number")]
    NotNonNegative { what: String, value: f64 },
    #[error("kind = \"record\" without an [acceptance.record] table")]
    NoRecordTable,
    #[error("no maneuvers or no metrics: there is nothing to check")]
    NoMetrics,
    #[error("the metrics are for maneuvers {scored:?}, the record's list is {listed:?}")]
    MetricsOfOtherManeuvers { scored: Vec<String>, listed: Vec<String> },
    #[error("metrics.{0} has no channels")]
    NoChannels(String),
    #[error("metrics.{maneuver} has an RMS for {channel} but no Theil coefficient")]
    NoTheil { maneuver: String, channel: String },
    #[error("record.nuisance `{label}` = {value} is not finite")]
    Nuisance { label: String, value: f64 },
    #[error("no check values: there is nothing to check")]
    NoValues,
    #[error("values.\"{name}\".accepted = {value} is not finite")]
    ValueNotFinite { name: String, value: f64 },
    #[error("values.\"{name}\".tolerance = {value} is not a finite positive number")]
    ToleranceNotPositive { name: String, value: f64 },
}

/// What a set was accepted against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Record,
    CheckValues,
}

/// The `[acceptance]` table of a set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Acceptance {
    pub kind: Kind,
    /// [`crate::model::MODEL_VERSION`] at acceptance.
    pub model_version: String,
    pub tool: String,
    pub date: String,
    /// What it was accepted against, in words.
    pub against: String,
    /// SHA-256 of the coefficient values at acceptance (a later edit is noted).
    pub coefficients_sha256: String,
    pub tolerances: Tolerances,
    pub golden: GoldenRef,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub record: Option<RecordRef>,
    /// Per maneuver (record kind).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub metrics: BTreeMap<String, ManeuverMetrics>,
    /// Check values (check_values kind).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub values: BTreeMap<String, AcceptedValue>,
}

/// The tolerances an accepted set must keep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// A channel's RMS error may grow by this fraction of its accepted value.
    pub rms_relative: f64,
    /// A channel's Theil coefficient may grow by this much.
    pub theil_absolute: f64,
    /// A golden-trace sample may move by this fraction of its channel's excursion.
    pub trace_fraction: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self { rms_relative: 0.05, theil_absolute: 0.01, trace_fraction: 0.01 }
    }
}

impl Tolerances {
    pub(super) fn validate(&self) -> Result<(), TableRule> {
        for (name, v, hi) in [
            ("rms_relative", self.rms_relative, 10.0),
            ("theil_absolute", self.theil_absolute, 1.0),
            ("trace_fraction", self.trace_fraction, 1.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(TableRule::Tolerance { name, value: v, hi });
            }
        }
        Ok(())
    }
}

/// The golden trace file of a set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoldenRef {
    /// Relative to the set file's folder.
    pub path: String,
    pub sha256: String,
    pub rate_hz: f64,
}

/// The flight record a fitted set was accepted against, and how it was flown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordRef {
    /// As given to the fit (relative to the working folder, or absolute).
    pub path: String,
    pub sha256: String,
    /// Ingest rate, Hz.
    pub rate_hz: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel_map: Option<String>,
    /// The data compatibility corrections the fit applied to the record (the
    /// set's `provenance.compat_corrections`): applied again before it is flown.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub compat_corrections: Vec<crate::coeffs::CorrectionRecord>,
    /// Where the fit spec came from and the SHA-256 of its text (the text is the
    /// set's `provenance.spec_text`).
    pub spec: String,
    pub spec_sha256: String,
    /// The maneuvers flown, in order.
    pub maneuvers: Vec<String>,
    /// Nuisance parameters at the estimate, by label.
    pub nuisance: BTreeMap<String, f64>,
}

/// One maneuver's metrics at acceptance, per channel (record units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManeuverMetrics {
    pub rms: BTreeMap<String, f64>,
    pub theil: BTreeMap<String, f64>,
    /// Part 60 verdicts by `<test> <channel>`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub part60: BTreeMap<String, bool>,
}

/// One check value at acceptance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcceptedValue {
    pub accepted: f64,
    pub tolerance: f64,
    pub unit: String,
}

impl Acceptance {
    /// The `[acceptance]` table of `set`.
    pub fn of(set: &Coefficients) -> Result<Self, AcceptanceError> {
        let table = set.extra("acceptance").ok_or_else(|| AcceptanceError::NotAccepted { set: set.origin().into() })?;
        let acc: Acceptance = table.clone().try_into().map_err(|e: toml::de::Error| AcceptanceError::Malformed {
            set: set.origin().into(),
            message: e.message().to_string(),
        })?;
        acc.validate()
            .map_err(|rule| AcceptanceError::Malformed { set: set.origin().into(), message: rule.to_string() })?;
        Ok(acc)
    }

    /// Everything a check relies on: a table that was edited into something a
    /// check would pass vacuously (no metrics, an infinite tolerance) is malformed.
    pub(super) fn validate(&self) -> Result<(), TableRule> {
        self.tolerances.validate()?;
        let g = &self.golden;
        if !(g.rate_hz.is_finite() && (0.1..=100.0).contains(&g.rate_hz)) {
            return Err(TableRule::GoldenRate(g.rate_hz));
        }
        if g.path.trim().is_empty() || g.sha256.len() != 64 {
            return Err(TableRule::GoldenRef);
        }
        let bad = |what: String, value: f64| Err(TableRule::NotNonNegative { what, value });
        match self.kind {
            Kind::Record => {
                let Some(r) = &self.record else {
                    return Err(TableRule::NoRecordTable);
                };
                if !(r.rate_hz.is_finite() && r.rate_hz > 0.0) {
                    return bad("record.rate_hz".into(), r.rate_hz);
                }
                if r.maneuvers.is_empty() || self.metrics.is_empty() {
                    return Err(TableRule::NoMetrics);
                }
                let listed: std::collections::BTreeSet<&String> = r.maneuvers.iter().collect();
                let scored: std::collections::BTreeSet<&String> = self.metrics.keys().collect();
                if listed != scored {
                    return Err(TableRule::MetricsOfOtherManeuvers {
                        scored: scored.into_iter().cloned().collect(),
                        listed: listed.into_iter().cloned().collect(),
                    });
                }
                for (m, mm) in &self.metrics {
                    if mm.rms.is_empty() {
                        return Err(TableRule::NoChannels(m.clone()));
                    }
                    for (ch, v) in mm.rms.iter().chain(&mm.theil) {
                        if !(v.is_finite() && *v >= 0.0) {
                            return bad(format!("metrics.{m} {ch}"), *v);
                        }
                    }
                    if let Some(ch) = mm.rms.keys().find(|c| !mm.theil.contains_key(*c)) {
                        return Err(TableRule::NoTheil { maneuver: m.clone(), channel: ch.clone() });
                    }
                }
                if let Some((k, v)) = r.nuisance.iter().find(|(_, v)| !v.is_finite()) {
                    return Err(TableRule::Nuisance { label: k.clone(), value: *v });
                }
            }
            Kind::CheckValues => {
                if self.values.is_empty() {
                    return Err(TableRule::NoValues);
                }
                for (n, v) in &self.values {
                    if !v.accepted.is_finite() {
                        return Err(TableRule::ValueNotFinite { name: n.clone(), value: v.accepted });
                    }
                    if !(v.tolerance.is_finite() && v.tolerance > 0.0) {
                        return Err(TableRule::ToleranceNotPositive { name: n.clone(), value: v.tolerance });
                    }
                }
            }
        }
        Ok(())
    }

    pub fn to_table(&self) -> Result<toml::Table, toml::ser::Error> {
        toml::Table::try_from(self)
    }
}

/// One line of a check's table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckRow {
    pub maneuver: String,
    pub channel: String,
    /// `rms`, `theil`, `part60 <test>`, `trace`, `value`, `flown`.
    pub quantity: String,
    pub accepted: f64,
    pub now: f64,
    /// The largest value of `now` that passes (for `trace`: the deviation allowed).
    pub limit: f64,
    pub tolerance: String,
    pub pass: bool,
    pub detail: String,
}

impl CheckRow {
    /// A maneuver or channel accepted but not flown now.
    pub fn missing(maneuver: &str, quantity: &str, detail: &str) -> Self {
        Self {
            maneuver: maneuver.into(),
            channel: "-".into(),
            quantity: quantity.into(),
            accepted: f64::NAN,
            now: f64::NAN,
            limit: f64::NAN,
            tolerance: "must be flown".into(),
            pass: false,
            detail: detail.into(),
        }
    }
}

/// SHA-256 of a set's coefficient values (not its comments or extra tables).
pub fn coefficients_sha256(set: &Coefficients) -> String {
    let mut s = String::new();
    for (name, v) in set.scalars() {
        s.push_str(&format!("{name}={v:?}\n"));
    }
    for name in crate::coeffs::array_names() {
        if let Ok(a) = set.array(name) {
            s.push_str(&format!("{name}={a:?}\n"));
        }
    }
    // (an unscheduled set hashes as it always has)
    for sc in set.schedules() {
        s.push_str(&format!("schedule {}={:?}@{:?}\n", sc.name, sc.values, sc.points_kt));
    }
    crate::io::sha256_hex(s.as_bytes())
}

/// The folder a set's relative paths (its golden trace) are relative to.
pub(super) fn set_dir(path: &Path) -> PathBuf {
    // Absolute where the set exists, so that its parent is known whatever the
    // working folder.
    let path = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::env::current_dir().unwrap_or_else(|_| PathBuf::from(".")),
    }
}

/// How to accept a set.
#[derive(Debug, Clone)]
pub struct AcceptOptions {
    pub tolerances: Tolerances,
    /// Accept against spec §14 (the baseline) rather than the set's fit record.
    pub check_values: bool,
    /// Golden trace rate, Hz.
    pub golden_rate_hz: f64,
    /// Replace another set's file (accepting SET as a NAME that exists).
    pub force: bool,
}

impl Default for AcceptOptions {
    fn default() -> Self {
        Self { tolerances: Tolerances::default(), check_values: false, golden_rate_hz: 10.0, force: false }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// The committed known-good set of the sample record.
    pub(in crate::acceptance) fn sample_set() -> (PathBuf, Coefficients) {
        let path = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/fits/sample-flight.toml"));
        let set = Coefficients::load(&path).unwrap();
        (path, set)
    }

    #[test]
    fn the_committed_sets_table_reads_and_writes_back() {
        let (_, set) = sample_set();
        let acc = Acceptance::of(&set).unwrap();
        assert_eq!(acc.kind, Kind::Record);
        assert!(acc.record.as_ref().is_some_and(|r| !r.maneuvers.is_empty()));
        let back: Acceptance = toml::Value::Table(acc.to_table().unwrap()).try_into().unwrap();
        assert_eq!(back, acc);
        // A set without the table says so, by kind.
        let bare = set.to_toml_string(&[]).unwrap();
        let e = Acceptance::of(&Coefficients::from_toml_str(&bare, "bare.toml").unwrap()).unwrap_err();
        assert!(matches!(e, AcceptanceError::NotAccepted { .. }), "{e}");
    }

    #[test]
    fn a_table_a_check_would_pass_vacuously_is_malformed() {
        let (_, set) = sample_set();
        let acc = Acceptance::of(&set).unwrap();
        let mut a = acc.clone();
        a.tolerances.rms_relative = f64::INFINITY;
        assert!(matches!(a.validate(), Err(TableRule::Tolerance { name: "rms_relative", .. })));
        let mut a = acc.clone();
        a.metrics.clear();
        assert_eq!(a.validate(), Err(TableRule::NoMetrics));
        let mut a = acc.clone();
        a.golden.rate_hz = 0.0;
        assert_eq!(a.validate(), Err(TableRule::GoldenRate(0.0)));
        let mut a = acc.clone();
        let first = a.metrics.keys().next().cloned().unwrap();
        a.metrics.get_mut(&first).unwrap().theil.clear();
        assert!(matches!(a.validate(), Err(TableRule::NoTheil { .. })));
        assert_eq!(acc.validate(), Ok(()));
    }
}
