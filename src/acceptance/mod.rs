//! Known-good coefficient sets and their regression checks (`uh1h-fit accept`,
//! `uh1h-fit check`).
//!
//! A set in `fits/` that has been reviewed and signed off carries an
//! `[acceptance]` table that says what it was accepted against and what it must
//! keep:
//!
//! * `kind = "record"`: a fitted set, accepted against the flight record it was
//!   fitted to (path and SHA-256, ingest rate and channel map), with the fit spec's
//!   text, the nuisance parameters of the fit (initial-condition and control
//!   offsets, biases), and per maneuver and channel the RMS error, Theil
//!   coefficient and Part 60 verdicts at acceptance;
//! * `kind = "check_values"`: the report's baseline, accepted against the check
//!   values of spec §14 (trims at hover and 60 kt, step-response peaks), each with
//!   the tolerance the spec's printed digits allow.
//!
//! Both kinds carry the model version they were accepted with
//! ([`crate::model::MODEL_VERSION`]), their tolerances, and a golden trace of the
//! model's responses (`fits/golden/<set>-<hash>.trace.csv`, [`golden`]).
//!
//! [`check`] re-trims and re-flies a set and compares: a metric may not get worse
//! than its tolerance allows (`rms <= accepted * (1 + rms_relative)`,
//! `theil <= accepted + theil_absolute`), a Part 60 test that passed must still
//! pass, every golden sample must stay within `trace_fraction` of its channel's
//! excursion, and a check value within its tolerance.  A record that is missing or
//! changed, a set that cannot be read, and a set accepted under another model
//! version are reported as such ([`SetStatus::CannotCheck`]), not as metric
//! failures.

pub mod check_values;
pub mod golden;
pub mod record;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::coeffs::{CoeffError, Coefficients};
use crate::io::WriteError;
use golden::Golden;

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

/// What a set was accepted against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    fn validate(&self) -> Result<(), String> {
        for (name, v, hi) in [
            ("rms_relative", self.rms_relative, 10.0),
            ("theil_absolute", self.theil_absolute, 1.0),
            ("trace_fraction", self.trace_fraction, 1.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(format!("tolerances.{name} = {v} is outside 0..{hi}"));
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
        acc.validate().map_err(|message| AcceptanceError::Malformed { set: set.origin().into(), message })?;
        Ok(acc)
    }

    /// Everything a check relies on: a table that was edited into something a
    /// check would pass vacuously (no metrics, an infinite tolerance) is malformed.
    fn validate(&self) -> Result<(), String> {
        self.tolerances.validate()?;
        let g = &self.golden;
        if !(g.rate_hz.is_finite() && (0.1..=100.0).contains(&g.rate_hz)) {
            return Err(format!("golden.rate_hz = {} is outside 0.1..100 Hz", g.rate_hz));
        }
        if g.path.trim().is_empty() || g.sha256.len() != 64 {
            return Err("golden.path or golden.sha256 is empty".into());
        }
        let bad = |what: String, v: f64| Err(format!("{what} = {v} is not a finite, non-negative number"));
        match self.kind {
            Kind::Record => {
                let Some(r) = &self.record else {
                    return Err("kind = \"record\" without an [acceptance.record] table".into());
                };
                if !(r.rate_hz.is_finite() && r.rate_hz > 0.0) {
                    return bad("record.rate_hz".into(), r.rate_hz);
                }
                if r.maneuvers.is_empty() || self.metrics.is_empty() {
                    return Err("no maneuvers or no metrics: there is nothing to check".into());
                }
                let listed: std::collections::BTreeSet<&String> = r.maneuvers.iter().collect();
                let scored: std::collections::BTreeSet<&String> = self.metrics.keys().collect();
                if listed != scored {
                    return Err(format!(
                        "the metrics are for maneuvers {:?}, the record's list is {:?}",
                        scored.iter().collect::<Vec<_>>(),
                        listed.iter().collect::<Vec<_>>()
                    ));
                }
                for (m, mm) in &self.metrics {
                    if mm.rms.is_empty() {
                        return Err(format!("metrics.{m} has no channels"));
                    }
                    for (ch, v) in mm.rms.iter().chain(&mm.theil) {
                        if !(v.is_finite() && *v >= 0.0) {
                            return bad(format!("metrics.{m} {ch}"), *v);
                        }
                    }
                    if let Some(ch) = mm.rms.keys().find(|c| !mm.theil.contains_key(*c)) {
                        return Err(format!("metrics.{m} has an RMS for {ch} but no Theil coefficient"));
                    }
                }
                if let Some((k, v)) = r.nuisance.iter().find(|(_, v)| !v.is_finite()) {
                    return Err(format!("record.nuisance `{k}` = {v} is not finite"));
                }
            }
            Kind::CheckValues => {
                if self.values.is_empty() {
                    return Err("no check values: there is nothing to check".into());
                }
                for (n, v) in &self.values {
                    if !v.accepted.is_finite() {
                        return Err(format!("values.\"{n}\".accepted = {} is not finite", v.accepted));
                    }
                    if !(v.tolerance.is_finite() && v.tolerance > 0.0) {
                        return Err(format!(
                            "values.\"{n}\".tolerance = {} is not a finite positive number",
                            v.tolerance
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    pub fn to_table(&self) -> Result<toml::Table, String> {
        toml::Table::try_from(self).map_err(|e| e.to_string())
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

/// The verdict on one set.
#[derive(Debug, Clone, PartialEq)]
pub enum SetStatus {
    /// Every check within its tolerance.
    Holds,
    /// Some checks out of tolerance (see the rows).
    Fails,
    /// No `[acceptance]` table (skipped by `check` over a folder).
    NotAccepted,
    /// The set could not be checked: the error says why (missing or changed record,
    /// unreadable set, model version, ...).
    CannotCheck { kind: &'static str, message: String },
}

/// The check of one set.
#[derive(Debug, Clone)]
pub struct SetCheck {
    pub path: PathBuf,
    pub kind: Option<Kind>,
    pub status: SetStatus,
    pub rows: Vec<CheckRow>,
    /// Things worth knowing that do not fail the check.
    pub notes: Vec<String>,
}

impl SetCheck {
    pub fn failed_rows(&self) -> impl Iterator<Item = &CheckRow> {
        self.rows.iter().filter(|r| !r.pass)
    }

    /// One line: the verdict.
    pub fn verdict(&self) -> String {
        let name = self.path.display();
        match &self.status {
            SetStatus::Holds => format!("{name}: HOLDS ({} checks within tolerance)", self.rows.len()),
            SetStatus::Fails => {
                format!("{name}: FAILS ({} of {} checks out of tolerance)", self.failed_rows().count(), self.rows.len())
            }
            SetStatus::NotAccepted => format!("{name}: not accepted (no [acceptance] table), skipped"),
            SetStatus::CannotCheck { message, .. } => format!("{name}: CANNOT CHECK: {message}"),
        }
    }

    pub fn holds(&self) -> bool {
        matches!(self.status, SetStatus::Holds | SetStatus::NotAccepted)
    }

    pub fn to_json(&self) -> serde_json::Value {
        let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
        let (status, error_kind, error) = match &self.status {
            SetStatus::Holds => ("holds", None, None),
            SetStatus::Fails => ("fails", None, None),
            SetStatus::NotAccepted => ("not_accepted", None, None),
            SetStatus::CannotCheck { kind, message } => ("cannot_check", Some(*kind), Some(message.clone())),
        };
        serde_json::json!({
            "set": self.path.display().to_string(),
            "kind": self.kind,
            "status": status,
            "error_kind": error_kind,
            "error": error,
            "verdict": self.verdict(),
            "notes": self.notes,
            "checks": self.rows.iter().map(|r| serde_json::json!({
                "maneuver": r.maneuver, "channel": r.channel, "quantity": r.quantity,
                "accepted": num(r.accepted), "now": num(r.now), "limit": num(r.limit),
                "tolerance": r.tolerance, "pass": r.pass, "detail": r.detail,
            })).collect::<Vec<_>>(),
        })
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
fn set_dir(path: &Path) -> PathBuf {
    // Absolute where the set exists, so that its parent is known whatever the
    // working folder.
    let path = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::env::current_dir().unwrap_or_else(|_| PathBuf::from(".")),
    }
}

/// Read and verify a set's golden trace.
fn read_golden(set_path: &Path, g: &GoldenRef) -> Result<Golden, AcceptanceError> {
    let path = set_dir(set_path).join(&g.path);
    let err = |message: String| AcceptanceError::Golden {
        set: set_path.display().to_string(),
        path: path.display().to_string(),
        message,
    };
    let bytes = std::fs::read(&path).map_err(|e| err(format!("cannot be read: {e}")))?;
    let sha = crate::io::sha256_hex(&bytes);
    if sha != g.sha256 {
        return Err(err(format!("has changed since acceptance (SHA-256 now {sha}, accepted {})", g.sha256)));
    }
    let text = String::from_utf8(bytes).map_err(|_| err("is not UTF-8 text".into()))?;
    let origin = path.display().to_string();
    Golden::parse(&text, &origin).map_err(|m| {
        // The parser names the file; the error names it already.
        let m = m.strip_prefix(origin.as_str()).unwrap_or(&m).trim_start_matches(':').trim_start();
        err(m.to_string())
    })
}

/// Check one set file.  Never fails: whatever goes wrong is the set's status.
pub fn check(path: &Path) -> SetCheck {
    let mut out = SetCheck {
        path: path.to_path_buf(),
        kind: None,
        status: SetStatus::Holds,
        rows: Vec::new(),
        notes: Vec::new(),
    };
    let result = (|| -> Result<(), AcceptanceError> {
        let set = Coefficients::load(path)?;
        let acc = match Acceptance::of(&set) {
            Err(AcceptanceError::NotAccepted { .. }) => {
                out.status = SetStatus::NotAccepted;
                return Ok(());
            }
            other => other?,
        };
        out.kind = Some(acc.kind);
        if acc.model_version != crate::model::MODEL_VERSION {
            return Err(AcceptanceError::ModelVersion {
                set: path.display().to_string(),
                accepted: acc.model_version.clone(),
                current: crate::model::MODEL_VERSION.into(),
            });
        }
        if coefficients_sha256(&set) != acc.coefficients_sha256 {
            out.notes.push("the coefficients have been edited since acceptance".into());
        }
        let accepted_golden = read_golden(path, &acc.golden)?;
        let (rows, now_golden, notes) = match acc.kind {
            Kind::Record => record::check(path, &set, &acc)?,
            Kind::CheckValues => check_values::check(path, &set, &acc)?,
        };
        out.rows = rows;
        out.notes.extend(notes);
        out.rows.extend(golden::compare(&accepted_golden, &now_golden, acc.tolerances.trace_fraction));
        out.status = if out.rows.iter().all(|r| r.pass) { SetStatus::Holds } else { SetStatus::Fails };
        Ok(())
    })();
    if let Err(e) = result {
        out.status = SetStatus::CannotCheck { kind: e.kind(), message: crate::io::error_chain(&e) };
    }
    out
}

/// The `*.toml` sets directly in `dir`, sorted.
pub fn sets_in(dir: &Path) -> Result<Vec<PathBuf>, AcceptanceError> {
    let rd = std::fs::read_dir(dir).map_err(|e| AcceptanceError::Accept {
        set: dir.display().to_string(),
        message: format!("cannot list the folder: {e}"),
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    Ok(v)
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

/// What an acceptance wrote and what changed from the previous one.
#[derive(Debug, Clone)]
pub struct Accepted {
    pub set: PathBuf,
    pub golden: PathBuf,
    pub acceptance: Acceptance,
    /// Differences from the previous acceptance (empty for a first one).
    pub changes: Vec<String>,
    pub first: bool,
}

/// Accept the set at `path` (re-flying it) and write it to `out` with its
/// `[acceptance]` table, and its golden trace to `<out dir>/golden/<name>-<hash>.trace.csv`.
/// Both are written atomically; on any error nothing is written.
pub fn accept(path: &Path, out: &Path, opts: &AcceptOptions) -> Result<Accepted, AcceptanceError> {
    opts.tolerances
        .validate()
        .map_err(|message| AcceptanceError::Accept { set: path.display().to_string(), message })?;
    let set = Coefficients::load(path)?;
    let same_file = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    // A fit that stopped short of its optimum is a finding to look at, not a
    // known-good set.
    if set.extra("provenance").and_then(|p| p.get("converged")).and_then(|v| v.as_bool()) == Some(false) {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message:
                "its fit did not converge (provenance: converged = false): it is a best iterate, not a known-good set"
                    .into(),
        });
    }
    let in_place = same_file(path, out);
    if !in_place && out.exists() && !opts.force {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message: format!(
                "{} exists and is another set: give another name, or --force to replace it",
                out.display()
            ),
        });
    }
    let mut replaced = None;
    let previous = match Acceptance::of(&set) {
        Ok(a) => Some(a),
        Err(AcceptanceError::NotAccepted { .. }) => None,
        Err(e @ AcceptanceError::Malformed { .. }) => {
            replaced = Some(format!("the previous [acceptance] table could not be read and is replaced ({e})"));
            None
        }
        Err(e) => return Err(e),
    };
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("set").to_string();
    let kind = if opts.check_values {
        Kind::CheckValues
    } else if set.extra("provenance").and_then(|p| p.get("record")).is_some() {
        Kind::Record
    } else if previous.as_ref().is_some_and(|p| p.kind == Kind::CheckValues) {
        Kind::CheckValues
    } else {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message: "the set names no flight record in [provenance] (it was not written by a fit); \
                      accept it against the spec's check values with --check-values"
                .into(),
        });
    };
    let (mut acc, golden) = match kind {
        Kind::Record => record::accept(path, &set, opts)?,
        Kind::CheckValues => check_values::accept(path, &set, opts)?,
    };
    let csv = golden.to_csv(&format!("{stem}, {}", acc.against));
    let sha = crate::io::sha256_hex(csv.as_bytes());
    // Named by its content: writing it never touches the trace another
    // acceptance (this set's previous one, or the set accepted --as another
    // name) refers to, so a failure below leaves every set as it was.
    let golden_rel = format!("golden/{stem}-{}.trace.csv", &sha[..12]);
    acc.golden = GoldenRef { path: golden_rel.clone(), sha256: sha, rate_hz: opts.golden_rate_hz };
    let changes = match &previous {
        Some(p) => describe_changes(path, p, &acc, &golden),
        None => replaced.into_iter().collect(),
    };
    let table =
        acc.to_table().map_err(|message| AcceptanceError::Accept { set: path.display().to_string(), message })?;
    let mut extras = vec![("acceptance", table)];
    if let Some(prov) = set.extra("provenance").and_then(|p| p.as_table()) {
        extras.push(("provenance", prov.clone()));
    }
    let text = set.to_toml_string(&extras)?;
    // The written set must read back, with the acceptance it was given.
    let back = Coefficients::from_toml_str(&text, &out.display().to_string())?;
    if Acceptance::of(&back)? != acc {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message: "the acceptance table does not read back as written".into(),
        });
    }
    let out_dir = set_dir(out);
    let golden_path = out_dir.join(&golden_rel);
    let existed = golden_path.exists();
    crate::io::write_atomic(&golden_path, csv.as_bytes())?;
    if let Err(e) = crate::io::write_atomic(out, text.as_bytes()) {
        if !existed {
            std::fs::remove_file(&golden_path).ok();
        }
        return Err(e.into());
    }
    // The trace of the acceptance this one replaces in the same file.
    if in_place
        && let Some(p) = &previous
        && p.golden.path != golden_rel
    {
        std::fs::remove_file(out_dir.join(&p.golden.path)).ok();
    }
    Ok(Accepted {
        set: out.to_path_buf(),
        // As the user named the set's folder, for messages.
        golden: out.parent().map(|p| p.join(&golden_rel)).unwrap_or_else(|| PathBuf::from(&golden_rel)),
        acceptance: acc,
        first: previous.is_none() && changes.is_empty(),
        changes,
    })
}

/// What moved between two acceptances of one set.
fn describe_changes(path: &Path, old: &Acceptance, new: &Acceptance, golden: &Golden) -> Vec<String> {
    let mut v = Vec::new();
    for (what, a, b) in [
        ("model version", &old.model_version, &new.model_version),
        ("coefficients (SHA-256)", &old.coefficients_sha256, &new.coefficients_sha256),
        ("tool", &old.tool, &new.tool),
    ] {
        if a != b {
            v.push(format!("{what}: {a} -> {b}"));
        }
    }
    if let (Some(a), Some(b)) = (&old.record, &new.record) {
        if a.sha256 != b.sha256 || a.path != b.path {
            v.push(format!(
                "record: {} ({}) -> {} ({})",
                a.path,
                &a.sha256[..a.sha256.len().min(12)],
                b.path,
                &b.sha256[..b.sha256.len().min(12)]
            ));
        }
        if a.spec_sha256 != b.spec_sha256 {
            v.push(format!("fit spec: {} -> {}", a.spec, b.spec));
        }
    }
    if old.tolerances != new.tolerances {
        v.push(format!("tolerances: {:?} -> {:?}", old.tolerances, new.tolerances));
    }
    let same_rate = old.golden.rate_hz == new.golden.rate_hz;
    if !same_rate {
        v.push(format!("golden trace rate: {} Hz -> {} Hz", old.golden.rate_hz, new.golden.rate_hz));
    }
    for (m, a) in &old.metrics {
        let Some(b) = new.metrics.get(m) else {
            v.push(format!("{m}: no longer flown"));
            continue;
        };
        for (ch, x) in &a.rms {
            if let Some(y) = b.rms.get(ch)
                && (x - y).abs() > 1e-9 * x.abs().max(1e-12)
            {
                v.push(format!("{m} {ch}: RMS {x:.5} -> {y:.5}"));
            }
        }
        for (ch, x) in &a.theil {
            if let Some(y) = b.theil.get(ch)
                && (x - y).abs() > 1e-6
            {
                v.push(format!("{m} {ch}: Theil {x:.4} -> {y:.4}"));
            }
        }
        for (test, x) in &a.part60 {
            if let Some(y) = b.part60.get(test)
                && x != y
            {
                v.push(format!("{m} Part 60 {test}: {} -> {}", pass_text(*x), pass_text(*y)));
            }
        }
    }
    for m in new.metrics.keys().filter(|m| !old.metrics.contains_key(*m)) {
        v.push(format!("{m}: newly flown"));
    }
    for (name, a) in &old.values {
        if let Some(b) = new.values.get(name)
            && a != b
        {
            v.push(format!("{name}: {} -> {} {}", a.accepted, b.accepted, b.unit));
        }
    }
    // The response shape, against the previous golden trace (at the same rate).
    if !same_rate {
        return v;
    }
    match read_golden(path, &old.golden) {
        Ok(g) => {
            let moved: Vec<_> = golden::compare(&g, golden, 0.0).into_iter().filter(|r| !r.pass).collect();
            if let Some(worst) =
                moved.iter().max_by(|a, b| (a.now / a.accepted.max(1e-12)).total_cmp(&(b.now / b.accepted.max(1e-12))))
            {
                v.push(format!(
                    "golden trace: {} of {} channel traces moved; most: {} {} by {:.3} ({:.2}% of its excursion)",
                    moved.len(),
                    g.traces.len() * g.channels.len(),
                    worst.maneuver,
                    worst.channel,
                    worst.now,
                    100.0 * worst.now / worst.accepted.max(1e-12)
                ));
            }
        }
        Err(e) => v.push(format!("previous golden trace not compared: {e}")),
    }
    v
}

fn pass_text(p: bool) -> &'static str {
    if p { "pass" } else { "fail" }
}
