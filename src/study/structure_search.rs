//! Which dynamics does the report's model leave out?  (`uh1h-fit fit --find-structure`)
//!
//! From the fit of the record, each candidate extends the model's structure by
//! one extension ([`crate::coeffs::structure`]) that the fit does not yet take,
//! its parameters freed, and is fitted again from the fit's estimate (its
//! nuisance parameters too):
//! - `flapping`: the tip-path plane through a first-order lag (one parameter);
//! - `inflow`: the induced inflow through a first-order lag (one parameter);
//! - `delay`: an equivalent time delay on each control (four parameters, or
//!   those the fit does not already estimate).
//!
//! They are tested and ranked as [`super::candidates`] says, against the
//! fit's structure refitted the same way from the same point; a candidate
//! whose fit has an estimate may be required unconverged
//! ([`super::candidates::CandidateKind::must_converge`]).  With held-out maneuvers
//! (`--holdout SHAPE`), each candidate's fitted set is validated on them
//! beside its test: an extension that fits the record better but flies the
//! held-out maneuvers worse is overfitting, and is said to be.
//!
//! The test is conservative where a time constant's null value (zero) lies on
//! its bound (a mixture of χ² laws would halve the p-value); the ranking is not
//! affected.

use super::candidates::{Candidate, CandidateKind, rank, test_of};
use crate::coeffs::Extension;
use crate::fit::error::FitError;
use crate::fit::result::{FitResult, ParamStatus};
use crate::fit::spec::FitSpec;
use crate::record::FlightRecord;
use crate::record::maneuver::Maneuver;
use crate::system::{Model, ParameterSet};

/// The search's outcome: every candidate, best first.
#[derive(Debug, Clone)]
pub struct StructureSearch<S = crate::coeffs::Coefficients> {
    /// The record searched.
    pub record: String,
    /// The structure the candidates extend (the fit's).
    pub base: Vec<Extension>,
    pub candidates: Vec<Candidate<S>>,
    /// The fit's structure refitted as the candidates are: its negative
    /// log-likelihood, whether it converged, and its held-out Theil.
    pub null_nll: f64,
    pub null_converged: bool,
    /// What the refit that did not converge could still gain, as a
    /// likelihood-ratio statistic: ten more iterations at its last one's fall
    /// of cost (zero for a converged refit).  On a record the fit's structure
    /// cannot explain, its refit often runs out of iterations; a candidate whose
    /// statistic is far beyond this is required all the same.
    pub null_slack: f64,
    pub null_holdout_theil: Option<f64>,
}

impl<S> StructureSearch<S> {
    /// The candidate the data require, if any (the best one; none when the
    /// refit of the fit's own structure did not converge).
    pub fn required(&self) -> Option<&Candidate<S>> {
        self.candidates.first().filter(|c| self.comparable(c) && c.required())
    }

    /// Whether a candidate's test stands against the refit it is compared
    /// with: a converged one, or one whose remaining fall ([`Self::null_slack`])
    /// is small beside the candidate's statistic.
    pub fn comparable(&self, c: &Candidate<S>) -> bool {
        self.null_converged || c.test.is_some_and(|t| t.statistic > self.null_slack)
    }

    /// Whether a candidate flies the held-out maneuvers worse than the fit it
    /// extends (by more than 5 % of its Theil): the extension overfits.
    pub fn overfits(&self, c: &Candidate<S>) -> bool {
        matches!((c.holdout_theil, self.null_holdout_theil), (Some(a), Some(b)) if a > 1.05 * b)
    }
}

/// The short name of a structure parameter in a search's report: the
/// coefficient's last segment (`tau_flap_s`), or `delay.<axis>_s`.
fn short_name(label: &str) -> String {
    if let Some(rest) = label.strip_prefix("delay.") {
        // (the fit's delay parameters are labelled by their control channel)
        let axis = crate::state::Axis::ALL.into_iter().find(|a| a.channel() == rest);
        return match axis {
            Some(a) => {
                format!("delay.{}", crate::coeffs::structure::DELAY_NAMES[a.index()].rsplit('.').next().unwrap_or(rest))
            }
            None => label.to_string(),
        };
    }
    label.rsplit('.').next().unwrap_or(label).to_string()
}

/// Run the search from the fit `joint` of `record` by `spec` (its starting set
/// `start`); with `held`, each candidate's set validated on those maneuvers.
/// `progress(k, n, name)` is called before each fit.
// Arguments: the fit's inputs as `fit::run` takes them, its result, the held maneuvers and the progress callback; see `fit::run_both`.
#[allow(clippy::too_many_arguments)]
pub fn find_structure<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    spec: &FitSpec,
    joint: &FitResult<M::Set>,
    held: &[Maneuver],
    mut progress: impl FnMut(usize, usize, &str),
) -> Result<StructureSearch<M::Set>, FitError> {
    // Every candidate fits what the joint fit fitted (the coefficients it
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
    let base: Vec<Extension> = start.extensions();
    let fit_spec = fit_spec.with_structure(&base);
    let warm: Vec<(String, f64)> = joint.parameters.iter().map(|p| (p.label.clone(), p.estimate)).collect();
    let holdout_theil = |set: &M::Set| -> Result<Option<f64>, FitError> {
        if held.is_empty() {
            return Ok(None);
        }
        match super::validate::validate(record, held, model, set, &fit_spec, Vec::new()) {
            Ok(v) => Ok(Some(v.mean_theil())),
            Err(FitError::Interrupted(i)) => Err(FitError::Interrupted(i)),
            Err(_) => Ok(None),
        }
    };
    progress(0, 0, "the fit's structure, refitted");
    let null = crate::fit::run::run_warm(record, maneuvers, model, &start, &fit_spec, Vec::new(), &warm)?;
    let nll0 = null.likelihood.nll;
    let null_slack = if null.converged() {
        0.0
    } else {
        let h = &null.history;
        let fall = match h.len() {
            n if n >= 2 => ((h[n - 2].cost - h[n - 1].cost) / h[n - 1].cost).max(0.0),
            _ => f64::INFINITY,
        };
        10.0 * fall * null.likelihood.n_rows as f64
    };
    let null_holdout_theil = holdout_theil(&null.fitted)?;

    let plans: Vec<Extension> = start.extensions_offered().into_iter().filter(|e| !base.contains(e)).collect();
    let n = plans.len();
    let mut candidates = Vec::with_capacity(n);
    for (k, e) in plans.into_iter().enumerate() {
        crate::interrupt::check()?;
        progress(k, n, e.name());
        let mut list = base.clone();
        list.push(e);
        let cspec = fit_spec.with_structure(&list);
        let kind = CandidateKind::Extension(e);
        let res = match crate::fit::run::run_warm(record, maneuvers, model, &start, &cspec, Vec::new(), &warm) {
            Ok(r) => r,
            Err(FitError::Interrupted(i)) => return Err(FitError::Interrupted(i)),
            Err(err) => {
                candidates.push(Candidate::failed(e.name(), kind, None, crate::io::error_chain(&err)));
                continue;
            }
        };
        // The added parameters: the extension's coefficients, or the delays the
        // fit it extends did not estimate.
        let added: Vec<usize> = res
            .parameters
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                let new_delay = p.label.starts_with("delay.") && !warm.iter().any(|(l, _)| *l == p.label);
                match e {
                    Extension::Delay => new_delay,
                    _ => e.parameters().contains(&p.label.as_str()),
                }
            })
            .map(|(i, _)| i)
            .collect();
        let values: Vec<(String, f64, f64)> = added
            .iter()
            .map(|&i| {
                let p = &res.parameters[i];
                (short_name(&p.label), p.estimate, p.std_error)
            })
            .collect();
        let directions: Vec<Vec<(usize, f64)>> = added.iter().map(|&i| vec![(i, 1.0)]).collect();
        let test = test_of(nll0, &res, &directions);
        let holdout = holdout_theil(&res.fitted)?;
        let mut c = Candidate::refitted(e.name(), kind, &null, res, test, values);
        c.holdout_theil = holdout;
        candidates.push(c);
    }
    rank(&mut candidates);
    Ok(StructureSearch {
        record: record.source.clone(),
        base,
        candidates,
        null_nll: nll0,
        null_converged: null.converged(),
        null_slack,
        null_holdout_theil,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_named_short() {
        assert_eq!(short_name("structure.flapping.tau_flap_s"), "tau_flap_s");
        assert_eq!(short_name(&format!("delay.{}", crate::state::Axis::Lateral.channel())), "delay.lateral_s");
    }
}
