//! Which coefficient must change with speed?  (`uh1h-fit fit --find-schedule`)
//!
//! From the one-set fit, each candidate extends the model by one thing, and is
//! fitted again from the one-set estimate (its nuisance parameters too):
//! - each free coefficient scheduled on airspeed, with a point at each condition
//!   of the record (hover 0 kt, 60 kt, ...): one parameter more per extra
//!   condition;
//! - each structure switch of the model freed in [0, 1]
//!   (`main_rotor.h_force_k_lm2`, the non-classical H-force term, 1 in the
//!   report; `main_rotor.torque_rate_terms`, the shaft-torque rate terms, 0 in
//!   the report): one parameter more.
//!
//! Each candidate is first screened by the score (Lagrange-multiplier) test at
//! the one-set model's refitted optimum ([`super::score`]): one sensitivity
//! pass serves them all.  Those it cannot judge (a scheduled coefficient at a
//! bound, a maneuver flown between the schedule's points) are refitted from the
//! one-set estimate, then, most promising first, those whose score test reaches
//! [`SCREEN_P`] and which could still rank before the best refit so far (with
//! [`SCORE_MARGIN`] times their corrected score statistic: only the best
//! candidate can be required).  The refitted candidates are ranked
//! by the likelihood-ratio test against the one-set model refitted the same way
//! from the same point ([`crate::lsq::significance`], corrected for colored
//! residuals); the others keep their score test, and its one-step values.  The
//! chi-squared p-values are adjusted for the number of candidates tried (Holm),
//! beside the change of BIC.  The data
//! *require* the best candidate when its adjusted p-value is below
//! [`REQUIRED_P`], its BIC falls, and it lowers some condition's residual
//! variance by more than [`crate::fit::conditions::MATERIAL_SAVING`].

use super::score::{Column, ScoreBase, ScoreTest};
use crate::coeffs::schedule::fmt_kt;
use crate::fit::error::FitError;
use crate::fit::result::{FitResult, ParamStatus};
use crate::fit::spec::FitSpec;
use crate::lsq::significance::{LikelihoodRatio, holm_adjusted, quad_form};
use crate::record::FlightRecord;
use crate::record::maneuver::{Condition, Maneuver};
use crate::system::{Model, ParameterSet};

/// The p-value a candidate must beat to be required.
pub const REQUIRED_P: f64 = 1e-3;

/// The score test's p-value (one test alone) below which a candidate is
/// refitted.  Far above what a requirement takes ([`REQUIRED_P`] over the number
/// of candidates): the score test is the likelihood ratio's first-order
/// equivalent, and its colored-residual correction leaves out the inputs'
/// noise, which only makes it the readier to refit.
pub const SCREEN_P: f64 = 0.05;

/// How the search treats its candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Screening {
    /// Screen every candidate by the score test, refit those that pass.
    #[default]
    Score,
    /// Refit every candidate (the score test still reported beside).
    RefitAll,
}

/// What a candidate adds to the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CandidateKind {
    /// A free coefficient scheduled on airspeed.
    Schedule,
    /// A structure switch freed.
    Switch,
}

/// One candidate's fit and its test against the one-set fit; its fit's sets
/// are `S`s.
#[derive(Debug, Clone)]
pub struct Candidate<S = crate::coeffs::Coefficients> {
    pub name: String,
    pub kind: CandidateKind,
    /// The test: the likelihood ratio of its refit, or its score test where it
    /// was not refitted; `None` when the candidate's fit failed.
    pub test: Option<LikelihoodRatio>,
    /// The score test at the one-set optimum (`None` where it could not be
    /// taken).
    pub score: Option<LikelihoodRatio>,
    /// Whether the candidate was refitted (else its test, values and variance
    /// fall are the score test's: one Gauss-Newton step from the one-set fit).
    pub refitted: bool,
    /// The test's p-value adjusted for the number of candidates the search tried
    /// (Holm-Bonferroni): with a dozen candidates, one would reach p < 0.01 by
    /// chance in about one search in eight.
    pub p_adjusted: f64,
    /// The candidate's values: per schedule point (its condition's name, value,
    /// standard error), or the switch's one value.
    pub values: Vec<(String, f64, f64)>,
    /// Per condition: the fall of its residual variance (geometric mean over
    /// channels) from the one-set fit, fraction.
    pub variance_fall: Vec<(Condition, f64)>,
    /// Whether the candidate's fit converged, and why not.
    pub termination: String,
    pub converged: bool,
    /// The candidate's whole fit (kept for the best one).
    pub fit: Option<Box<FitResult<S>>>,
    /// Why the candidate could not be fitted.
    pub error: Option<String>,
}

impl<S> Candidate<S> {
    /// The p-value of one test alone (1 for a failed candidate).
    pub fn p_single(&self) -> f64 {
        self.test.map_or(1.0, |t| t.p_value)
    }

    /// The p-value adjusted for the search ([`Candidate::p_adjusted`]).
    pub fn p_value(&self) -> f64 {
        self.p_adjusted
    }

    /// The values as a line says them: `hover 15.807, 60kt 17.494` (with their
    /// standard errors, `± 0.031`, if `with_se`).
    pub fn values_text(&self, with_se: bool) -> String {
        let sig = crate::text::sig;
        let v: Vec<String> = self
            .values
            .iter()
            .map(
                |(k, v, se)| {
                    if with_se { format!("{k} {} ± {}", sig(*v), sig(*se)) } else { format!("{k} {}", sig(*v)) }
                },
            )
            .collect();
        v.join(", ")
    }

    /// The fall of each condition's residual variance: `hover 3.0 %, 60kt 9.8 %`.
    pub fn fall_text(&self) -> String {
        let v: Vec<String> = self.variance_fall.iter().map(|(k, f)| format!("{k} {:.1} %", 100.0 * f)).collect();
        v.join(", ")
    }

    /// The largest fall of a condition's residual variance.
    pub fn largest_fall(&self) -> f64 {
        self.variance_fall.iter().map(|x| x.1).fold(0.0, f64::max)
    }

    /// Whether the data require this candidate.
    pub fn required(&self) -> bool {
        self.converged
            && self.p_adjusted < REQUIRED_P
            && self.test.is_some_and(|t| t.delta_bic < 0.0)
            && self.largest_fall() > crate::fit::conditions::MATERIAL_SAVING
    }
}

/// The search's outcome: every candidate, best first.
#[derive(Debug, Clone)]
pub struct ScheduleSearch<S = crate::coeffs::Coefficients> {
    /// The schedule points, kt (one per condition of the record).
    pub points_kt: Vec<f64>,
    pub candidates: Vec<Candidate<S>>,
    /// The one-set model's negative log-likelihood, refitted as the candidates
    /// are, and whether that refit converged.
    pub null_nll: f64,
    pub null_converged: bool,
    /// Why the score test could not be taken, where it could not (every
    /// candidate was then refitted).
    pub score_error: Option<String>,
}

impl<S> ScheduleSearch<S> {
    /// The candidate the data require, if any (the best one); none when the
    /// one-set refit the candidates are tested against did not converge (a
    /// candidate that merely goes on converging would look like a better model).
    pub fn required(&self) -> Option<&Candidate<S>> {
        self.candidates.first().filter(|c| self.null_converged && c.required())
    }

    /// The search as JSON: `[{"name", "kind", "p_value", "delta_bic", "values": {condition: value}, ...}]`.
    pub fn to_json(&self) -> serde_json::Value {
        let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
        serde_json::Value::Array(
            self.candidates
                .iter()
                .map(|c| {
                    let values: serde_json::Map<String, serde_json::Value> =
                        c.values.iter().map(|(k, v, _)| (k.clone(), num(*v))).collect();
                    let se: serde_json::Map<String, serde_json::Value> =
                        c.values.iter().map(|(k, _, s)| (k.clone(), num(*s))).collect();
                    let fall: serde_json::Map<String, serde_json::Value> =
                        c.variance_fall.iter().map(|(k, v)| (k.to_string(), num(*v))).collect();
                    serde_json::json!({
                        "name": c.name,
                        "kind": match c.kind { CandidateKind::Schedule => "schedule", CandidateKind::Switch => "switch" },
                        "p_value": c.test.map(|_| num(c.p_adjusted)),
                        "p_value_single": c.test.map(|t| num(t.p_value)),
                        "delta_bic": c.test.map(|t| num(t.delta_bic)),
                        "lr_statistic": c.test.map(|t| num(t.statistic)),
                        "lr_correction": c.test.map(|t| num(t.correction)),
                        "lr_corrected": c.test.map(|t| num(t.corrected)),
                        "dof": c.test.map(|t| t.dof),
                        "values": values,
                        "std_errors": se,
                        "variance_fall": fall,
                        "converged": c.converged,
                        "termination": c.termination,
                        "required": c.required(),
                        "error": c.error,
                        "refitted": c.refitted,
                        "score_statistic": c.score.map(|t| num(t.statistic)),
                        "score_corrected": c.score.map(|t| num(t.corrected)),
                        "score_p_value_single": c.score.map(|t| num(t.p_value)),
                    })
                })
                .collect(),
        )
    }
}

/// A condition's name at a schedule point: `hover` at 0 kt, else `60kt`.
pub fn point_name(kt: f64) -> String {
    if kt == 0.0 { "hover".into() } else { format!("{}kt", fmt_kt(kt)) }
}

/// Run the search from the one-set fit `joint` of `record` by `spec`, calling
/// `progress(k, n, name)` before each candidate it refits.
pub fn find_schedule<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    spec: &FitSpec,
    joint: &FitResult<M::Set>,
    progress: impl FnMut(usize, usize, &str),
) -> Result<ScheduleSearch<M::Set>, FitError> {
    find_schedule_with(record, maneuvers, model, spec, joint, Screening::Score, progress)
}

/// [`find_schedule`], screening the candidates as `screening` says.
#[allow(clippy::too_many_arguments)]
pub fn find_schedule_with<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    spec: &FitSpec,
    joint: &FitResult<M::Set>,
    screening: Screening,
    mut progress: impl FnMut(usize, usize, &str),
) -> Result<ScheduleSearch<M::Set>, FitError> {
    // The conditions of the maneuvers the joint fit took: one point each.
    let mut points_kt: Vec<f64> = joint.maneuvers.iter().filter_map(|m| m.maneuver.condition.nominal_kt()).collect();
    points_kt.sort_by(f64::total_cmp);
    points_kt.dedup();
    // Every candidate fits what the joint fit fitted: its coefficients (those it
    // dropped as invisible stay fixed), from its estimate.
    let dropped: Vec<String> = joint
        .parameters
        .iter()
        .filter(|p| p.status == ParamStatus::InsensitiveFixed)
        .map(|p| p.label.clone())
        .collect();
    let mut fit_spec = spec.clone();
    fit_spec.free.retain(|f| !dropped.contains(&f.name));
    fit_spec.options.drop_insensitive = false;
    let start = joint.fitted.clone();
    let warm: Vec<(String, f64)> = joint.parameters.iter().map(|p| (p.label.clone(), p.estimate)).collect();
    // The one-set model refitted the same way as every candidate, from the same
    // point: the test compares like with like, whatever the last few digits of
    // the joint fit's convergence (its noise weights settle slowly).
    progress(0, 0, "the one-set model, refitted");
    let null = crate::fit::run::run_warm(record, maneuvers, model, &start, &fit_spec, Vec::new(), &warm)?;
    let nll0 = null.likelihood.nll;

    let mut plans: Vec<(String, CandidateKind, FitSpec)> = Vec::new();
    if points_kt.len() >= 2 {
        for f in &fit_spec.free {
            if fit_spec.schedules.iter().any(|s| s.name == f.name) || start.schedule(&f.name).is_some() {
                continue;
            }
            if fit_spec.ties.iter().any(|t| t.follows == f.name) {
                continue;
            }
            plans.push((f.name.clone(), CandidateKind::Schedule, fit_spec.with_schedule(&f.name, &points_kt)?));
        }
    }
    // (the model's structure switches: multipliers in [0, 1] that turn one
    // of its terms on)
    let structure_switches = start.switches();
    for sw in &structure_switches {
        if fit_spec.free.iter().any(|f| f.name == *sw) {
            continue;
        }
        let mut s = fit_spec.clone();
        s.free.push(crate::fit::spec::Free { name: sw.to_string(), min: 0.0, max: 1.0, prior: None });
        s.text.push_str(&format!("\n[[free]]\nname = \"{sw}\"\nmin = 0.0\nmax = 1.0\n"));
        plans.push((sw.to_string(), CandidateKind::Switch, s));
    }

    // The score tests, from one sensitivity pass of the one-set model with the
    // structure switches beside it, at the refit's estimate.
    progress(0, 0, "screening the candidates by the score test");
    let null_warm: Vec<(String, f64)> = null.parameters.iter().map(|p| (p.label.clone(), p.estimate)).collect();
    let switches: Vec<String> =
        structure_switches.iter().filter(|sw| !fit_spec.free.iter().any(|f| f.name == **sw)).cloned().collect();
    let mut score_spec = fit_spec.clone();
    for sw in &switches {
        score_spec.free.push(crate::fit::spec::Free { name: sw.clone(), min: 0.0, max: 1.0, prior: None });
    }
    // (a problem the score test cannot be taken on leaves every candidate to its
    // refit; so does an estimator other than output error: the test is taken on
    // output error's residuals and sensitivities, which at a filter-error
    // estimate in turbulence hold the gusts the filter took out)
    let method = fit_spec.options.method;
    let (base, score_error) = if !method.is_output_error() {
        (None, Some(format!("it is output error's, and this fit is by the {} method", method.name().replace('_', "-"))))
    } else {
        match ScoreBase::new(record, maneuvers, model, &start, &score_spec, &null_warm, &switches) {
            Ok(b) => (Some(b), None),
            Err(FitError::Interrupted(i)) => return Err(FitError::Interrupted(i)),
            Err(e) => (None, Some(crate::io::error_chain(&e))),
        }
    };
    let scores: Vec<Option<Score>> =
        plans.iter().map(|(name, kind, _)| base.as_ref().and_then(|b| score_of(b, name, *kind, &points_kt))).collect();
    // Refitted: those the score test cannot judge, then the rest by their score
    // test, most promising first, as long as it reaches SCREEN_P and could
    // still beat the best refit so far (only the best can be required).
    let must = |s: &Option<Score>| s.as_ref().is_none_or(|s| s.test.at_bound || screening == Screening::RefitAll);
    let mut order: Vec<usize> = (0..plans.len()).collect();
    order.sort_by(|&a, &b| {
        let key = |i: usize| {
            scores[i].as_ref().map_or((0.0, f64::INFINITY), |s| (s.test.test.p_value, s.test.test.statistic))
        };
        must(&scores[b]).cmp(&must(&scores[a])).then_with(|| {
            let ((pa, sa), (pb, sb)) = (key(a), key(b));
            pa.total_cmp(&pb).then_with(|| sb.total_cmp(&sa))
        })
    });
    let n = (0..plans.len())
        .filter(|&i| must(&scores[i]) || scores[i].as_ref().is_some_and(|s| s.test.test.p_value < SCREEN_P))
        .count();
    let mut plans: Vec<Option<(String, CandidateKind, FitSpec)>> = plans.into_iter().map(Some).collect();
    let mut scores: Vec<Option<Score>> = scores;
    let mut best: Option<(String, LikelihoodRatio)> = None;
    let mut k = 0;
    let mut candidates = Vec::with_capacity(plans.len());
    for i in order {
        crate::interrupt::check()?;
        let Some((name, kind, cspec)) = plans[i].take() else { continue };
        let score = scores[i].take();
        let score_test = score.as_ref().map(|s| s.test.test);
        let skip = match (&score, must(&score)) {
            (Some(s), false) if s.test.test.p_value >= SCREEN_P => {
                Some(format!("not refitted: its score test (p {:.2}) is far from significant", s.test.test.p_value))
            }
            (Some(s), false) => best.as_ref().filter(|(_, b)| !could_beat(&s.test.test, b)).map(|(leader, _)| {
                format!(
                    "not refitted: its score test (corrected statistic {}, p {:.1e}) cannot beat `{leader}`'s likelihood ratio",
                    crate::text::sig(s.test.test.corrected),
                    s.test.test.p_value
                )
            }),
            _ => None,
        };
        if let (Some(why), Some(s)) = (skip, score) {
            candidates.push(Candidate {
                name: name.clone(),
                kind,
                test: score_test,
                score: score_test,
                refitted: false,
                p_adjusted: f64::NAN,
                values: s.values,
                variance_fall: s.test.variance_fall,
                termination: why,
                converged: false,
                fit: None,
                error: None,
            });
            continue;
        }
        progress(k, n, &name);
        k += 1;
        let failed = |e: String| Candidate {
            name: name.clone(),
            kind,
            test: None,
            score: score_test,
            refitted: true,
            p_adjusted: 1.0,
            values: Vec::new(),
            variance_fall: Vec::new(),
            termination: "failed".into(),
            converged: false,
            fit: None,
            error: Some(e),
        };
        let res = match crate::fit::run::run_warm(record, maneuvers, model, &start, &cspec, Vec::new(), &warm) {
            Ok(r) => r,
            Err(FitError::Interrupted(i)) => return Err(FitError::Interrupted(i)),
            Err(e) => {
                candidates.push(failed(crate::io::error_chain(&e)));
                continue;
            }
        };
        // The added direction and its colored-residual inflation.
        let index = |label: &str| res.parameters.iter().position(|p| p.label == label);
        let mut values = Vec::new();
        let (direction, dof): (Vec<Vec<(usize, f64)>>, usize) = match kind {
            CandidateKind::Schedule => {
                let mut idx = Vec::new();
                for (pi, p) in res.parameters.iter().enumerate() {
                    if p.label.starts_with(&format!("{name}@")) {
                        idx.push(pi);
                    }
                }
                for (&pi, &kt) in idx.iter().zip(&points_kt) {
                    let p = &res.parameters[pi];
                    values.push((point_name(kt), p.estimate, p.std_error));
                }
                let dirs: Vec<Vec<(usize, f64)>> = idx.windows(2).map(|w| vec![(w[0], -1.0), (w[1], 1.0)]).collect();
                let dof = dirs.len();
                (dirs, dof)
            }
            CandidateKind::Switch => match index(&name) {
                Some(pi) => {
                    let p = &res.parameters[pi];
                    values.push(("all".into(), p.estimate, p.std_error));
                    (vec![vec![(pi, 1.0)]], 1)
                }
                None => (Vec::new(), 0),
            },
        };
        // The parameters' own order in the covariance is the problem's, which the
        // result's parameter list follows after the dropped coefficients.
        let offset = res.parameters.iter().take_while(|p| p.status == ParamStatus::InsensitiveFixed).count();
        let shifted: Vec<Vec<(usize, f64)>> =
            // (a direction on a coefficient the refit dropped has no place in its covariance)
            direction.iter().map(|d| d.iter().filter_map(|&(i, x)| Some((i.checked_sub(offset)?, x))).collect()).collect();
        let ratios: Vec<f64> = shifted
            .iter()
            .map(|d| quad_form(&res.covariance, d) / quad_form(&res.covariance_cr, d))
            .filter(|r| r.is_finite())
            .collect();
        let correction = if ratios.is_empty() { 1.0 } else { ratios.iter().sum::<f64>() / ratios.len() as f64 };
        let test =
            (dof > 0).then(|| LikelihoodRatio::new(nll0, res.likelihood.nll, correction, dof, res.likelihood.n_rows));
        let variance_fall = null.likelihood.variance_fall(&res.likelihood);
        if let Some(t) = test
            && best.as_ref().is_none_or(|(_, b)| ranks_before(&t, b))
        {
            best = Some((name.clone(), t));
        }
        candidates.push(Candidate {
            name: name.clone(),
            kind,
            test,
            score: score_test,
            refitted: true,
            p_adjusted: f64::NAN,
            values,
            variance_fall,
            termination: res.termination().to_string(),
            converged: res.converged(),
            fit: Some(Box::new(res)),
            error: None,
        });
    }
    // Best first: the smallest p-value, ties (underflow to 0) by the larger
    // corrected statistic.
    candidates.sort_by(|a, b| {
        a.p_single().total_cmp(&b.p_single()).then_with(|| {
            let s = |c: &Candidate<M::Set>| c.test.map_or(0.0, |t| t.corrected);
            s(b).total_cmp(&s(a))
        })
    });

    // Holm's step-down adjustment over the candidates that were tested.
    let tested: Vec<f64> = candidates.iter().filter(|c| c.test.is_some()).map(|c| c.p_single()).collect();
    for (c, p) in candidates.iter_mut().filter(|c| c.test.is_some()).zip(holm_adjusted(&tested)) {
        c.p_adjusted = p;
    }
    // Keep the best candidate's whole fit only.
    for c in candidates.iter_mut().skip(1) {
        c.fit = None;
    }
    Ok(ScheduleSearch { points_kt, candidates, null_nll: nll0, null_converged: null.converged(), score_error })
}

/// A candidate's score test and its one-step values.
struct Score {
    test: ScoreTest,
    values: Vec<(String, f64, f64)>,
}

/// The score test of candidate `name` of `kind` at `base`; `None` where the
/// test cannot stand for a refit (the coefficient not a parameter there, a
/// maneuver flown at a speed between the schedule's points).
fn score_of<M: Model>(base: &ScoreBase<M>, name: &str, kind: CandidateKind, points_kt: &[f64]) -> Option<Score> {
    let p = base.param(name)?;
    let theta = base.theta[p];
    // (a one-step value stays within the coefficient's bounds, as a refit's does)
    let (lower, upper) = (base.problem.params[p].lower, base.problem.params[p].upper);
    let value = |change: f64| (theta + change).clamp(lower, upper);
    match kind {
        CandidateKind::Schedule => {
            // Every maneuver flies one of the points (else the schedule
            // interpolates, and a point's column is not one condition's).
            if base.condition_kt.iter().any(|kt| !points_kt.contains(kt)) {
                return None;
            }
            let mut added = Vec::new();
            for &kt in &points_kt[1..] {
                added.push(Column::AtCondition { param: p, condition: base.condition(kt)? });
            }
            let test = base.test(&added);
            let own = base.null_params().iter().position(|&q| q == p)?;
            let first = base.null_params().len();
            let values = points_kt
                .iter()
                .enumerate()
                .map(|(k, &kt)| {
                    let terms: Vec<(usize, f64)> =
                        if k == 0 { vec![(own, 1.0)] } else { vec![(own, 1.0), (first + k - 1, 1.0)] };
                    let (change, se) = test.combination(&terms);
                    (point_name(kt), value(change), se)
                })
                .collect();
            Some(Score { test, values })
        }
        CandidateKind::Switch => {
            let test = base.test(&[Column::Param(p)]);
            let (change, se) = test.combination(&[(base.null_params().len(), 1.0)]);
            Some(Score { test, values: vec![("all".into(), value(change), se)] })
        }
    }
}

/// How far a likelihood ratio may exceed the score statistic, for a candidate
/// not refitted: its corrected statistic times this must still lose to the best
/// refit's corrected one.  Both are corrected the same way (the colored-residual
/// variance of the added direction over its Cramér-Rao one); until 2026-12-18
/// the score's side was left uncorrected, which on residuals colored by
/// turbulence or by dynamics the model lacks (corrections of 6 to 250) let
/// every significant candidate "beat" the best and be refitted.
/// Measured, the corrected likelihood ratio over the corrected score statistic:
/// 0.92 for `lags.tau_tail_collective` on `flightdata/speed-mismatch.mcap`
/// (0.41 for T4, refitted first); 1.0-1.16 for five candidates of a record not
/// shipped (light turbulence, instrument errors) and 5.0 for its `fuselage.M1`,
/// the one its data require, refitted (its score came before any refit that
/// could have left it out); 0.31-0.40 on another.  Uncorrected, the likelihood
/// ratio was 0.84-1.18 times the score statistic on the suite's records,
/// 0.88-1.09 on `flightdata/speed-mismatch.mcap`; on that truth flown with
/// flapping the fit does not model, 0.87-1.26 but for `fuselage.M1`, whose
/// refit (out of iterations) reached 9.5 times its score statistic.  A
/// first-order test promises nothing where the model lacks the record's
/// structure: `--refit-all` is the check.
pub const SCORE_MARGIN: f64 = 2.0;

/// Whether test `a` ranks before test `b`: the smaller p-value, ties (both
/// underflowing to 0) by the larger corrected statistic.
fn ranks_before(a: &LikelihoodRatio, b: &LikelihoodRatio) -> bool {
    a.p_value < b.p_value || (a.p_value == b.p_value && a.corrected > b.corrected)
}

/// Whether a candidate whose score test is `score` could, refitted, rank
/// before the refit `best`: its corrected likelihood ratio taken as
/// [`SCORE_MARGIN`] times its corrected score statistic.
fn could_beat(score: &LikelihoodRatio, best: &LikelihoodRatio) -> bool {
    let optimistic = SCORE_MARGIN * score.corrected;
    let p = crate::lsq::significance::chi2_sf(optimistic, score.dof);
    p < best.p_value || (p == best.p_value && optimistic > best.corrected)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_score_test_is_skipped_only_when_twice_its_statistic_loses_to_the_best_refit() {
        let lr = |statistic: f64, dof: usize| LikelihoodRatio::new(0.5 * statistic, 0.0, 1.0, dof, 100_000);
        // The refit's p-value is finite: the score must promise a smaller one.
        let best = lr(30.0, 1);
        assert!(could_beat(&lr(15.1, 1), &best) && !could_beat(&lr(14.9, 1), &best));
        // Both underflow: the statistics decide.
        let best = lr(5000.0, 1);
        assert!(could_beat(&lr(2600.0, 1), &best) && !could_beat(&lr(2400.0, 1), &best));
        // More degrees of freedom need a larger statistic for the same p.
        assert!(!could_beat(&lr(15.1, 2), &lr(30.0, 1)));
        // Colored residuals: the score's corrected statistic is what counts
        // (raw 2000, corrected 8: twice that loses to a corrected 38).
        let colored =
            |statistic: f64, correction: f64| LikelihoodRatio::new(0.5 * statistic, 0.0, correction, 1, 100_000);
        assert!(!could_beat(&colored(2000.0, 250.0), &colored(4000.0, 105.0)));
        assert!(could_beat(&colored(2000.0, 100.0), &colored(4000.0, 105.0)));
        assert!(ranks_before(&lr(31.0, 1), &lr(30.0, 1)) && !ranks_before(&lr(30.0, 1), &lr(30.0, 1)));
    }
}
