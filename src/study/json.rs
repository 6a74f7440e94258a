//! The studies as their `--json` prints them: the searches' candidates
//! (`fit --find-schedule`, `--find-structure`), the validation (`validate`,
//! `fit --holdout`) and the trade-off front (`pareto`).

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::Serialize;

use super::candidates::Candidate;
use super::pareto::Front;
use super::schedule_search::ScheduleSearch;
use super::structure_search::StructureSearch;
use super::validate::{Holdout, THEIL_LIMIT, Validation};
use crate::json::{Named, Num};
use crate::record::condition::Condition;

/// What every candidate of a search says: its test against the model it
/// extends, and its fit.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CandidateJson {
    /// The coefficient scheduled, the switch freed or the extension's name.
    pub name: String,
    /// The p-value adjusted for the candidates tried (Holm); null where
    /// the candidate's fit failed.
    pub p_value: Option<Num>,
    pub p_value_single: Option<Num>,
    pub delta_bic: Option<Num>,
    /// The likelihood-ratio statistic, its colored-residual correction, and
    /// the corrected statistic the p-value is of.
    pub lr_statistic: Option<Num>,
    pub lr_correction: Option<Num>,
    pub lr_corrected: Option<Num>,
    pub dof: Option<usize>,
    /// The standard errors of the candidate's values, by their labels.
    pub std_errors: Named<Num>,
    /// Each condition's fall of residual variance, fraction.
    pub variance_fall: Named<Num>,
    pub converged: bool,
    pub termination: String,
    pub required: bool,
    pub error: Option<String>,
}

fn candidate<S>(c: &Candidate<S>, required: bool) -> CandidateJson {
    let t = c.test;
    CandidateJson {
        name: c.name.clone(),
        p_value: t.map(|_| Num(c.p_adjusted)),
        p_value_single: t.map(|t| Num(t.p_value)),
        delta_bic: t.map(|t| Num(t.delta_bic)),
        lr_statistic: t.map(|t| Num(t.statistic)),
        lr_correction: t.map(|t| Num(t.correction)),
        lr_corrected: t.map(|t| Num(t.corrected)),
        dof: t.map(|t| t.dof),
        std_errors: c.values.iter().map(|(k, _, s)| (k.clone(), Num(*s))).collect(),
        variance_fall: c.variance_fall.iter().map(|(k, v)| (k.to_string(), Num(*v))).collect(),
        converged: c.converged,
        termination: c.termination.clone(),
        required,
        error: c.error.clone(),
    }
}

fn values<S>(c: &Candidate<S>) -> Named<Num> {
    c.values.iter().map(|(k, v, _)| (k.clone(), Num(*v))).collect()
}

/// A candidate of the schedule search.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ScheduleCandidateJson {
    #[serde(flatten)]
    pub candidate: CandidateJson,
    #[schemars(extend("enum" = ["schedule", "switch"]))]
    pub kind: &'static str,
    /// The candidate's values: per schedule point (`hover`, `60kt`), or the
    /// switch's (`all`).
    pub values: Named<Num>,
    /// Whether it was refitted (else its test and values are its score test's).
    pub refitted: bool,
    /// Its score test at the one-set optimum (null where not taken).
    pub score_statistic: Option<Num>,
    pub score_corrected: Option<Num>,
    pub score_p_value_single: Option<Num>,
}

impl<S> ScheduleSearch<S> {
    /// The candidates' views, best first.
    pub fn json(&self) -> Vec<ScheduleCandidateJson> {
        self.candidates
            .iter()
            .map(|c| ScheduleCandidateJson {
                candidate: candidate(c, c.required()),
                kind: c.kind.name(),
                values: values(c),
                refitted: c.refitted,
                score_statistic: c.score.map(|t| Num(t.statistic)),
                score_corrected: c.score.map(|t| Num(t.corrected)),
                score_p_value_single: c.score.map(|t| Num(t.p_value)),
            })
            .collect()
    }
}

/// A candidate of the structure search.
#[derive(Debug, Serialize, JsonSchema)]
pub struct StructureCandidateJson {
    #[serde(flatten)]
    pub candidate: CandidateJson,
    /// The extension's parameters as fitted.
    pub parameters: Named<Num>,
    /// The held-out maneuvers' mean Theil flown by the candidate's set, and
    /// by the structure it extends (null without held-out maneuvers).
    pub holdout_theil: Option<Num>,
    pub holdout_theil_without: Option<Num>,
    /// Whether it flies the held-out maneuvers worse than the structure it extends.
    pub overfits: bool,
}

impl<S> StructureSearch<S> {
    /// The candidates' views, most significant first.
    pub fn json(&self) -> Vec<StructureCandidateJson> {
        self.candidates
            .iter()
            .map(|c| StructureCandidateJson {
                candidate: candidate(c, self.comparable(c) && c.required()),
                parameters: values(c),
                holdout_theil: c.holdout_theil.map(Num),
                holdout_theil_without: self.null_holdout_theil.map(Num),
                overfits: self.overfits(c),
            })
            .collect()
    }
}

/// One maneuver of a validation.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ManeuverValidationJson {
    pub name: String,
    pub condition: String,
    pub axis: &'static str,
    pub shape: &'static str,
    /// The output the maneuver is judged on.
    pub primary: &'static str,
    pub theil: Num,
    pub rms: Num,
    pub rms_unit: &'static str,
    pub rms_over_noise: Num,
    /// Whether its Part 60 checks pass (null: none apply).
    pub part60_pass: Option<bool>,
    pub part60_checks: usize,
    pub part60_passed: usize,
    pub residuals_white: bool,
    pub residual_lag1: Num,
    /// Why the set could not fly it, where it could not.
    pub unflown: Option<String>,
    pub pass: bool,
}

/// The loading the set was flown at.
#[derive(Debug, Serialize, JsonSchema)]
pub struct LoadingJson {
    pub gross_weight_lb: f64,
    pub cg_station_in: f64,
}

/// A validation's counts.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ValidationSummaryJson {
    pub maneuvers: usize,
    pub passed: usize,
    pub all_pass: bool,
    pub mean_theil: Num,
    /// The Theil coefficient a maneuver must stay within.
    pub theil_limit: f64,
    pub part60_steps: usize,
    pub part60_steps_passed: usize,
    pub white_residuals: usize,
}

/// A set flown through a record it was not fitted to (`validate --json`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct ValidationJson {
    pub record: String,
    pub set: String,
    /// Null for a set without a loading (a model file's).
    pub loading: Option<LoadingJson>,
    pub maneuvers: Vec<ManeuverValidationJson>,
    pub summary: ValidationSummaryJson,
    pub warnings: Vec<String>,
}

impl<S> Validation<S> {
    /// The validation's view.
    pub fn json(&self) -> ValidationJson {
        let maneuvers = self
            .maneuvers
            .iter()
            .map(|m| ManeuverValidationJson {
                name: m.name.clone(),
                condition: m.condition.to_string(),
                axis: m.axis.name(),
                shape: m.shape.name(),
                primary: m.primary.name(),
                theil: Num(m.theil),
                rms: Num(m.rms),
                rms_unit: m.primary.unit(),
                rms_over_noise: Num(m.rms_over_noise),
                part60_pass: m.part60_pass(),
                part60_checks: m.part60_checks,
                part60_passed: m.part60_passed,
                residuals_white: m.whiteness.white,
                residual_lag1: Num(m.whiteness.lag1),
                unflown: m.unflown.clone(),
                pass: m.pass(),
            })
            .collect();
        let (pass, of) = self.passed();
        let steps: Vec<_> = self.maneuvers.iter().filter(|m| m.part60_checks > 0).collect();
        ValidationJson {
            record: self.record.clone(),
            set: self.set.clone(),
            loading: (self.loading.0.is_finite() && self.loading.1.is_finite())
                .then_some(LoadingJson { gross_weight_lb: self.loading.0, cg_station_in: self.loading.1 }),
            maneuvers,
            summary: ValidationSummaryJson {
                maneuvers: of,
                passed: pass,
                all_pass: pass == of,
                mean_theil: Num(self.mean_theil()),
                theil_limit: THEIL_LIMIT,
                part60_steps: steps.len(),
                part60_steps_passed: steps.iter().filter(|m| m.part60_pass() == Some(true)).count(),
                white_residuals: self.maneuvers.iter().filter(|m| m.whiteness.white).count(),
            },
            warnings: self.warnings.clone(),
        }
    }
}

/// The fitted maneuvers' side of a hold-out.
#[derive(Debug, Serialize, JsonSchema)]
pub struct FittedSideJson {
    pub maneuvers: usize,
    pub mean_theil: Num,
    pub white_residuals: usize,
}

/// A fit's set flown through the maneuvers it held out (`fit --holdout`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct HoldoutJson {
    #[serde(flatten)]
    pub validation: ValidationJson,
    /// The shape held out.
    pub shape: &'static str,
    pub fitted: FittedSideJson,
    /// The held-out maneuvers' mean Theil over the fitted ones'.
    pub theil_ratio: Num,
    pub findings: Vec<String>,
}

impl<S> Holdout<S> {
    /// The hold-out's view.
    pub fn json(&self) -> HoldoutJson {
        HoldoutJson {
            validation: self.validation.json(),
            shape: self.shape.name(),
            fitted: FittedSideJson {
                maneuvers: self.fitted,
                mean_theil: Num(self.fitted_mean_theil),
                white_residuals: self.fitted_white,
            },
            theil_ratio: Num(self.ratio()),
            findings: self.findings(),
        }
    }
}

/// A coefficient the conditions fight over.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ContestedJson {
    pub name: String,
    /// Its move along the front, in its standard errors.
    pub move_std_errors: Num,
}

/// A condition's Part 60 checks at a point.
#[derive(Debug, Serialize, JsonSchema)]
pub struct Part60CountJson {
    pub pass: usize,
    pub checks: usize,
}

/// One point of the front.  Its keys `cost_<forward>` and `price_<forward>`
/// name the forward condition (`cost_60kt`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct ParetoPointJson {
    /// The hover condition's weight in the weighted sum.
    pub weight_hover: Num,
    /// The ε-constraint on the forward price, for a point placed by one.
    pub epsilon: Option<Num>,
    /// An alias of `price_hover`.
    pub cost_hover: Num,
    /// The hover condition's price at the point (1: as good as hover fitted alone).
    pub price_hover: Num,
    /// `price_<forward>`, the forward condition's price (named by its speed,
    /// e.g. `price_60kt`), and its alias `cost_<forward>`.
    #[serde(flatten)]
    pub forward: BTreeMap<String, Num>,
    pub coefficients: Named<Num>,
    /// Each condition's Part 60 checks, by its name.
    pub part60: Named<Part60CountJson>,
    pub converged: bool,
    pub dominated: bool,
    pub unflown: Option<String>,
    pub termination: &'static str,
    pub iterations: u64,
}

/// The hover / forward-flight trade-off front (`pareto --json`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct FrontJson {
    /// The forward condition's name (`60kt`).
    pub forward: String,
    /// The knee's index among the points.
    pub knee: usize,
    pub contested: Vec<ContestedJson>,
    pub points: Vec<ParetoPointJson>,
}

impl<S> Front<S> {
    /// The front's view.
    pub fn json(&self) -> FrontJson {
        let fwd = &self.forward_name;
        FrontJson {
            forward: fwd.clone(),
            knee: self.knee,
            contested: self
                .contested()
                .into_iter()
                .map(|(name, z)| ContestedJson { name, move_std_errors: Num(z) })
                .collect(),
            points: self
                .points
                .iter()
                .map(|p| ParetoPointJson {
                    weight_hover: Num(p.weight_hover),
                    epsilon: p.epsilon.map(Num),
                    cost_hover: Num(p.price_hover),
                    price_hover: Num(p.price_hover),
                    forward: [
                        (format!("cost_{fwd}"), Num(p.price_forward)),
                        (format!("price_{fwd}"), Num(p.price_forward)),
                    ]
                    .into_iter()
                    .collect(),
                    coefficients: p.coefficients.iter().map(|(l, v)| (l.clone(), Num(*v))).collect(),
                    part60: [
                        (
                            Condition::Hover.to_string(),
                            Part60CountJson { pass: p.part60_hover.0, checks: p.part60_hover.1 },
                        ),
                        (fwd.clone(), Part60CountJson { pass: p.part60_forward.0, checks: p.part60_forward.1 }),
                    ]
                    .into_iter()
                    .collect(),
                    converged: p.converged,
                    dominated: p.dominated,
                    unflown: p.unflown.clone(),
                    termination: p.termination,
                    iterations: p.iterations,
                })
                .collect(),
        }
    }
}
