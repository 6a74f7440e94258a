//! The verbs' `--json` outputs, whole: a result's view with the files the
//! verb wrote.  Their JSON Schemas are published in `docs/schema/`.

use std::path::Path;

use schemars::JsonSchema;
use serde::Serialize;

use crate::fit::json::{FrequencyFitJson, TimeFitJson};
use crate::freq::json::AnalysisJson;
use crate::study::json::{HoldoutJson, ScheduleCandidateJson, StructureCandidateJson, ValidationJson};

/// A path as the outputs give it.
pub(crate) fn path(p: Option<&Path>) -> Option<String> {
    p.map(|p| p.display().to_string())
}

/// `fit --json`: a time-domain fit (or both domains), or a frequency-domain one.
#[derive(Debug, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum FitRunJson {
    Time(Box<TimeRunJson>),
    Frequency(Box<FrequencyRunJson>),
}

/// A time-domain fit (or both domains) and what the run wrote and searched.
#[derive(Debug, Serialize, JsonSchema)]
pub struct TimeRunJson {
    #[serde(flatten)]
    pub fit: TimeFitJson,
    /// The fitted set written (null: a dry run, or not converged).
    pub fitted_set: Option<String>,
    pub report: Option<String>,
    pub recording: Option<String>,
    /// The schedule search's candidates (`--find-schedule`), best first, and
    /// the scheduled set it wrote.
    pub schedule_candidates: Option<Vec<ScheduleCandidateJson>>,
    pub scheduled_set: Option<String>,
    /// The structure search's candidates (`--find-structure`), and the
    /// extended set it wrote.
    pub structure_candidates: Option<Vec<StructureCandidateJson>>,
    pub structure_set: Option<String>,
    /// The fitted set flown through the maneuvers held out (`--holdout`).
    pub holdout: Option<HoldoutJson>,
    /// The model file fitted (`--model`; null: the TM-73254 model).
    pub model: Option<String>,
    /// Each identified derivative beside the nonlinear model's, where the
    /// model file came from its linearisation (`uh1h-fit linearize`; null
    /// otherwise).
    pub against_nonlinear: Option<Vec<crate::linear::write::AgainstNonlinear>>,
}

/// A frequency-domain fit and what the run wrote.
#[derive(Debug, Serialize, JsonSchema)]
pub struct FrequencyRunJson {
    #[serde(flatten)]
    pub fit: FrequencyFitJson,
    pub fitted_set: Option<String>,
    pub report: Option<String>,
}

/// `validate --json`.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ValidateRunJson {
    #[serde(flatten)]
    pub validation: ValidationJson,
    pub report: String,
    pub recording: Option<String>,
}

/// `freq --json`.
pub type FreqRunJson = AnalysisJson;

/// `compat --json`: the check, and the corrected record it wrote (`--out`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct CompatRunJson {
    #[serde(flatten)]
    pub check: crate::compat::json::CompatJson,
    pub corrected_record: Option<String>,
}

/// `pareto --json`: the front, the data compatibility check the record was
/// corrected by, and the files written.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ParetoRunJson {
    #[serde(flatten)]
    pub front: crate::study::json::FrontJson,
    pub compat: Option<crate::compat::json::CompatAppliedJson>,
    pub report: Option<String>,
    pub recording: Option<String>,
}

/// `check --json`.
pub type CheckRunJson = crate::acceptance::json::CheckJson;

/// `inspect --json`.
pub type InspectRunJson = crate::record::json::InspectJson;

/// `trim --json`.
pub type TrimRunJson = crate::tm73254::json::TrimJson;

/// `merge --json`: a batch's jobs merged into its tables and fleet report.
#[derive(Debug, Serialize, JsonSchema)]
pub struct MergeRunJson {
    pub jobs: usize,
    pub converged: usize,
    pub merged_csv: String,
    pub merged_parquet: String,
    pub report: String,
    /// Each coefficient across the fleet, per spec.
    pub fleet: Vec<crate::batch::merge::FleetCoefficient>,
    /// The coverage of each coefficient's bounds (a Monte Carlo's; empty otherwise).
    pub coverage: Vec<crate::batch::merge::Coverage>,
    pub overhead: crate::batch::merge::Overhead,
    /// Results of jobs the manifest no longer has, or of changed inputs, left out.
    pub stale: Vec<String>,
    /// Jobs of the manifest with no result yet.
    pub missing: Vec<String>,
}
