//! What the schedule and the structure searches share: a candidate extension
//! of the model, its test against the model it extends, and one ranking.
//!
//! A candidate is refitted from the fit it extends (or, in the schedule
//! search, judged by its score test at the one-set optimum,
//! [`super::score`]), and tested by the likelihood ratio against that fit's
//! own model refitted the same way from the same point
//! ([`crate::lsq::significance`]), divided by the colored-residual variance
//! ratio of the added directions.  The candidates are ranked by their p-value
//! (ties, underflowing to 0, by the larger corrected statistic), adjusted for
//! the number tried (Holm).  The data *require* the best when its adjusted
//! p-value is below [`REQUIRED_P`], its BIC falls, and it lowers some
//! condition's residual variance by more than
//! [`crate::fit::conditions::MATERIAL_SAVING`].

use crate::coeffs::Extension;
use crate::fit::result::{FitResult, ParamStatus};
use crate::lsq::significance::{LikelihoodRatio, holm_adjusted, quad_form};
use crate::record::maneuver::Condition;

/// The p-value a candidate must beat to be required.
pub const REQUIRED_P: f64 = 1e-3;

/// What a candidate adds to the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CandidateKind {
    /// A free coefficient scheduled on airspeed.
    Schedule,
    /// A structure switch freed.
    Switch,
    /// A structure extension, its parameters freed.
    Extension(Extension),
}

impl CandidateKind {
    /// Its name in JSON: `schedule`, `switch`, `extension`.
    pub fn name(self) -> &'static str {
        match self {
            CandidateKind::Schedule => "schedule",
            CandidateKind::Switch => "switch",
            CandidateKind::Extension(_) => "extension",
        }
    }

    /// Whether a requirement needs the candidate's refit converged.  An
    /// extension's does not: a fit that ran out of iterations or stalled has a
    /// best iterate whose cost only falls with more, so its likelihood ratio
    /// understates the converged one's, and a test it passes the converged
    /// fit passes too.  On a record that needs two extensions, each alone runs
    /// out of iterations; requiring convergence made the search say the
    /// report's structure explained a record whose hover residual variance
    /// fell 48 % with one of them.
    pub fn must_converge(self) -> bool {
        !matches!(self, CandidateKind::Extension(_))
    }
}

/// One candidate's fit and its test against the model it extends; its fit's
/// sets are `S`s.
#[derive(Debug, Clone)]
pub struct Candidate<S = crate::coeffs::Coefficients> {
    /// The coefficient scheduled, the switch freed or the extension's name.
    pub name: String,
    pub kind: CandidateKind,
    /// The test: the likelihood ratio of its refit, or its score test where it
    /// was not refitted; `None` when the candidate's fit failed.
    pub test: Option<LikelihoodRatio>,
    /// The score test at the one-set optimum (`None` where it was not taken).
    pub score: Option<LikelihoodRatio>,
    /// Whether the candidate was refitted (else its test, values and variance
    /// fall are the score test's: one Gauss-Newton step from the fit).
    pub refitted: bool,
    /// The test's p-value adjusted for the number of candidates the search
    /// tried (Holm-Bonferroni): with a dozen candidates, one would reach
    /// p < 0.01 by chance in about one search in eight.
    pub p_adjusted: f64,
    /// The candidate's values, (label, value, standard error): per schedule
    /// point (its condition's name), the switch's one value, or the
    /// extension's parameters.
    pub values: Vec<(String, f64, f64)>,
    /// Per condition: the fall of its residual variance (geometric mean over
    /// channels) from the fit it extends, fraction.
    pub variance_fall: Vec<(Condition, f64)>,
    /// Mean Theil coefficient of the held-out maneuvers' primary outputs, flown
    /// by the candidate's set (`None` without held-out maneuvers).
    pub holdout_theil: Option<f64>,
    /// Whether the candidate's fit converged, and why not.
    pub termination: String,
    pub converged: bool,
    /// Whether the fit has an estimate (it did not diverge).
    pub has_estimate: bool,
    /// The candidate's whole fit (kept for the best one).
    pub fit: Option<Box<FitResult<S>>>,
    /// Why the candidate could not be fitted.
    pub error: Option<String>,
}

impl<S> Candidate<S> {
    /// A candidate whose fit failed, with `message`.
    pub fn failed(name: &str, kind: CandidateKind, score: Option<LikelihoodRatio>, message: String) -> Self {
        Candidate {
            name: name.to_string(),
            kind,
            test: None,
            score,
            refitted: true,
            p_adjusted: 1.0,
            values: Vec::new(),
            variance_fall: Vec::new(),
            holdout_theil: None,
            termination: "failed".into(),
            converged: false,
            has_estimate: false,
            fit: None,
            error: Some(message),
        }
    }

    /// A refitted candidate: its fit `res` (kept whole), its `test` against the
    /// model it extends, whose fit is `null`, and its `values`.
    pub fn refitted(
        name: &str,
        kind: CandidateKind,
        null: &FitResult<S>,
        res: FitResult<S>,
        test: Option<LikelihoodRatio>,
        values: Vec<(String, f64, f64)>,
    ) -> Self {
        Candidate {
            name: name.to_string(),
            kind,
            test,
            score: None,
            refitted: true,
            p_adjusted: f64::NAN,
            values,
            variance_fall: null.likelihood.variance_fall(&res.likelihood),
            holdout_theil: None,
            termination: res.termination().to_string(),
            converged: res.converged(),
            has_estimate: res.outcome != crate::lsq::solver::Outcome::Diverged,
            fit: Some(Box::new(res)),
            error: None,
        }
    }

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

    /// Whether the data require this candidate (see the module's doc; a
    /// schedule or a switch must also have converged,
    /// [`CandidateKind::must_converge`]).
    pub fn required(&self) -> bool {
        let fitted = if self.kind.must_converge() { self.converged } else { self.has_estimate };
        fitted
            && self.p_adjusted < REQUIRED_P
            && self.test.is_some_and(|t| t.delta_bic < 0.0)
            && self.largest_fall() > crate::fit::conditions::MATERIAL_SAVING
    }
}

/// The likelihood-ratio test of the refit `res` against the model it extends
/// (negative log-likelihood `null_nll`), over the added `directions` (each a
/// combination of `res`'s parameters, by their index in its parameter list):
/// corrected by the mean colored-residual variance ratio of the directions,
/// one degree of freedom each.  `None` without a direction.
pub fn test_of<S>(null_nll: f64, res: &FitResult<S>, directions: &[Vec<(usize, f64)>]) -> Option<LikelihoodRatio> {
    // The covariance is over the problem's parameters, which the result's
    // parameter list follows after the coefficients the fit dropped (a
    // direction on a dropped one has no place in it).
    let offset = res.parameters.iter().take_while(|p| p.status == ParamStatus::InsensitiveFixed).count();
    let ratios: Vec<f64> = directions
        .iter()
        .map(|d| d.iter().filter_map(|&(i, x)| Some((i.checked_sub(offset)?, x))).collect::<Vec<_>>())
        .map(|d| quad_form(&res.covariance, &d) / quad_form(&res.covariance_cr, &d))
        .filter(|r| r.is_finite())
        .collect();
    let correction = if ratios.is_empty() { 1.0 } else { ratios.iter().sum::<f64>() / ratios.len() as f64 };
    let dof = directions.len();
    (dof > 0).then(|| LikelihoodRatio::new(null_nll, res.likelihood.nll, correction, dof, res.likelihood.n_rows))
}

/// Whether test `a` ranks before test `b`: the smaller p-value, ties (both
/// underflowing to 0) by the larger corrected statistic.
pub fn ranks_before(a: &LikelihoodRatio, b: &LikelihoodRatio) -> bool {
    a.p_value < b.p_value || (a.p_value == b.p_value && a.corrected > b.corrected)
}

/// Rank `candidates`: best first (the order of [`ranks_before`], failed
/// candidates last), their p-values adjusted over those tested (Holm's
/// step-down), and the whole fit kept for the best alone.
pub fn rank<S>(candidates: &mut [Candidate<S>]) {
    candidates.sort_by(|a, b| {
        a.p_single().total_cmp(&b.p_single()).then_with(|| {
            let s = |c: &Candidate<S>| c.test.map_or(0.0, |t| t.corrected);
            s(b).total_cmp(&s(a))
        })
    });
    let tested: Vec<f64> = candidates.iter().filter(|c| c.test.is_some()).map(|c| c.p_single()).collect();
    for (c, p) in candidates.iter_mut().filter(|c| c.test.is_some()).zip(holm_adjusted(&tested)) {
        c.p_adjusted = p;
    }
    for c in candidates.iter_mut().skip(1) {
        c.fit = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tested(name: &str, statistic: f64) -> Candidate {
        let mut c = Candidate::failed(name, CandidateKind::Switch, None, String::new());
        c.test = Some(LikelihoodRatio::new(0.5 * statistic, 0.0, 1.0, 1, 100_000));
        c.error = None;
        c
    }

    #[test]
    fn candidates_rank_by_p_value_then_statistic_with_failures_last() {
        let failed = Candidate::failed("failed", CandidateKind::Schedule, None, "no trim".into());
        let mut c = vec![failed, tested("weak", 4.0), tested("huge", 9000.0), tested("huger", 12000.0)];
        rank(&mut c);
        let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["huger", "huge", "weak", "failed"]);
        // Holm: the smallest p times three (tested), the largest alone.
        assert!(c[2].p_adjusted >= c[2].p_single() && c[2].p_adjusted <= 1.0);
        assert_eq!(c[3].p_adjusted, 1.0);
        assert!(ranks_before(c[0].test.as_ref().unwrap(), c[1].test.as_ref().unwrap()));
    }

    #[test]
    fn an_extension_need_not_converge_to_be_required_but_a_schedule_must() {
        assert!(!CandidateKind::Extension(Extension::Flapping).must_converge());
        assert!(CandidateKind::Schedule.must_converge() && CandidateKind::Switch.must_converge());
    }
}
