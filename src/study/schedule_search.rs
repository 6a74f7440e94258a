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

pub use super::candidates::REQUIRED_P;
use super::candidates::{Candidate, CandidateKind, rank, ranks_before, test_of};
use super::score::{Column, ScoreBase, ScoreTest};
use crate::coeffs::schedule::fmt_kt;
use crate::fit::error::FitError;
use crate::fit::result::{FitResult, ParamStatus};
use crate::fit::spec::FitSpec;
use crate::lsq::significance::LikelihoodRatio;
use crate::record::FlightRecord;
use crate::record::maneuver::Maneuver;
use crate::system::{Model, ParameterSet};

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
// Long: The search's stages (candidates, score test, refits, ranking) share the fit's sensitivities and the candidates.
#[allow(clippy::too_many_lines)]
// Arguments: the fit's inputs as `fit::run` takes them, its result, the screening and the progress callback; see `fit::run_both`.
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
            let mut c = Candidate::failed(&name, kind, score_test, String::new());
            (c.test, c.refitted, c.p_adjusted, c.values) = (score_test, false, f64::NAN, s.values);
            (c.variance_fall, c.termination, c.error) = (s.test.variance_fall, why, None);
            candidates.push(c);
            continue;
        }
        progress(k, n, &name);
        k += 1;
        let res = match crate::fit::run::run_warm(record, maneuvers, model, &start, &cspec, Vec::new(), &warm) {
            Ok(r) => r,
            Err(FitError::Interrupted(i)) => return Err(FitError::Interrupted(i)),
            Err(e) => {
                candidates.push(Candidate::failed(&name, kind, score_test, crate::io::error_chain(&e)));
                continue;
            }
        };
        // The added directions: a schedule's differences between neighbouring
        // points, a switch's own value.
        let mut values = Vec::new();
        let directions: Vec<Vec<(usize, f64)>> = match kind {
            CandidateKind::Schedule => {
                let prefix = format!("{name}@");
                let idx: Vec<usize> =
                    (0..res.parameters.len()).filter(|&pi| res.parameters[pi].label.starts_with(&prefix)).collect();
                for (&pi, &kt) in idx.iter().zip(&points_kt) {
                    let p = &res.parameters[pi];
                    values.push((point_name(kt), p.estimate, p.std_error));
                }
                idx.windows(2).map(|w| vec![(w[0], -1.0), (w[1], 1.0)]).collect()
            }
            _ => match res.parameters.iter().position(|p| p.label == name) {
                Some(pi) => {
                    let p = &res.parameters[pi];
                    values.push(("all".into(), p.estimate, p.std_error));
                    vec![vec![(pi, 1.0)]]
                }
                None => Vec::new(),
            },
        };
        let test = test_of(nll0, &res, &directions);
        if let Some(t) = test
            && best.as_ref().is_none_or(|(_, b)| ranks_before(&t, b))
        {
            best = Some((name.clone(), t));
        }
        let mut c = Candidate::refitted(&name, kind, &null, res, test, values);
        c.score = score_test;
        candidates.push(c);
    }
    rank(&mut candidates);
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
        // (an extension's parameters are its search's, which refits them)
        CandidateKind::Extension(_) => None,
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
/// variance of the added direction over its Cramér-Rao one): left uncorrected,
/// the score's side, on residuals colored by turbulence or by dynamics the
/// model lacks (corrections of 6 to 250), lets every significant candidate
/// "beat" the best and be refitted.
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
