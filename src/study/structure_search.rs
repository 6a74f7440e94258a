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
//! They are ranked as [`super::schedule_search`] ranks its candidates: the
//! likelihood-ratio test against the fit's structure refitted the same way
//! from the same point, corrected for colored residuals, its p-value adjusted
//! for the number of candidates (Holm), and the change of BIC.  The data
//! *require* the best candidate when its adjusted p-value is below
//! [`super::schedule_search::REQUIRED_P`], its BIC falls, and it lowers some
//! condition's residual variance by more than
//! [`crate::fit::conditions::MATERIAL_SAVING`].  With held-out maneuvers
//! (`--holdout SHAPE`), each candidate's fitted set is validated on them
//! beside its test: an extension that fits the record better but flies the
//! held-out maneuvers worse is overfitting, and is said to be.
//!
//! The test is conservative where a time constant's null value (zero) lies on
//! its bound (a mixture of χ² laws would halve the p-value); the ranking is not
//! affected.

use super::schedule_search::REQUIRED_P;
use crate::coeffs::Extension;
use crate::fit::error::FitError;
use crate::fit::result::{FitResult, ParamStatus};
use crate::fit::spec::FitSpec;
use crate::lsq::significance::{LikelihoodRatio, holm_adjusted, quad_form};
use crate::record::FlightRecord;
use crate::record::maneuver::{Condition, Maneuver};
use crate::system::{Model, ParameterSet};

/// One candidate's fit and its test against the fit it extends; its fit's
/// sets are `S`s.
#[derive(Debug, Clone)]
pub struct StructureCandidate<S = crate::coeffs::Coefficients> {
    pub extension: Extension,
    /// The test; `None` when the candidate's fit failed.
    pub test: Option<LikelihoodRatio>,
    /// The p-value adjusted for the search (Holm-Bonferroni).
    pub p_adjusted: f64,
    /// The extension's parameters as fitted: (name, value, standard error).
    pub parameters: Vec<(String, f64, f64)>,
    /// Per condition: the fall of its residual variance from the fit it extends.
    pub variance_fall: Vec<(Condition, f64)>,
    /// Mean Theil coefficient of the held-out maneuvers' primary outputs, flown
    /// by the candidate's set (`None` without held-out maneuvers).
    pub holdout_theil: Option<f64>,
    pub termination: String,
    pub converged: bool,
    /// Whether the fit has an estimate (it did not diverge).
    pub has_estimate: bool,
    /// The candidate's whole fit (kept for the best one).
    pub fit: Option<Box<FitResult<S>>>,
    /// Why the candidate could not be fitted.
    pub error: Option<String>,
}

impl<S> StructureCandidate<S> {
    /// The p-value of its own test (1 for a failed candidate).
    pub fn p_single(&self) -> f64 {
        self.test.map_or(1.0, |t| t.p_value)
    }

    /// The largest fall of a condition's residual variance.
    pub fn largest_fall(&self) -> f64 {
        self.variance_fall.iter().map(|x| x.1).fold(0.0, f64::max)
    }

    /// Whether the data require this candidate (as a schedule search's rule,
    /// but for convergence: a candidate's fit that ran out of iterations or
    /// stalled has a best iterate whose cost only falls with more, so its
    /// likelihood ratio understates the converged one's, and a test it passes
    /// the converged fit passes too.  On a record that needs two extensions,
    /// each alone runs out of iterations; requiring convergence made the search
    /// say the report's structure explained a record that 48 % of its hover
    /// residual variance said otherwise of).
    pub fn required(&self) -> bool {
        self.has_estimate
            && self.p_adjusted < REQUIRED_P
            && self.test.is_some_and(|t| t.delta_bic < 0.0)
            && self.largest_fall() > crate::fit::conditions::MATERIAL_SAVING
    }

    /// The parameters as a line says them: `tau_flap_s 0.0812 ± 0.0021`.
    pub fn parameters_text(&self) -> String {
        let sig = crate::text::sig;
        self.parameters
            .iter()
            .map(|(k, v, se)| format!("{k} {} ± {}", sig(*v), sig(*se)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The fall of each condition's residual variance: `hover 3.0 %, 60kt 9.8 %`.
    pub fn fall_text(&self) -> String {
        let v: Vec<String> = self.variance_fall.iter().map(|(k, f)| format!("{k} {:.1} %", 100.0 * f)).collect();
        v.join(", ")
    }
}

/// The search's outcome: every candidate, best first.
#[derive(Debug, Clone)]
pub struct StructureSearch<S = crate::coeffs::Coefficients> {
    /// The record searched.
    pub record: String,
    /// The structure the candidates extend (the fit's).
    pub base: Vec<Extension>,
    pub candidates: Vec<StructureCandidate<S>>,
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
    pub fn required(&self) -> Option<&StructureCandidate<S>> {
        self.candidates.first().filter(|c| self.comparable(c) && c.required())
    }

    /// Whether a candidate's test stands against the refit it is compared
    /// with: a converged one, or one whose remaining fall ([`Self::null_slack`])
    /// is small beside the candidate's statistic.
    pub fn comparable(&self, c: &StructureCandidate<S>) -> bool {
        self.null_converged || c.test.is_some_and(|t| t.statistic > self.null_slack)
    }

    /// Whether a candidate flies the held-out maneuvers worse than the fit it
    /// extends (by more than 5 % of its Theil): the extension overfits.
    pub fn overfits(&self, c: &StructureCandidate<S>) -> bool {
        matches!((c.holdout_theil, self.null_holdout_theil), (Some(a), Some(b)) if a > 1.05 * b)
    }

    /// The candidates as JSON, most significant first:
    /// `[{"name", "p_value", "delta_bic", "parameters": {..}, "holdout_theil", ...}]`.
    pub fn to_json(&self) -> serde_json::Value {
        let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
        serde_json::Value::Array(
            self.candidates
                .iter()
                .map(|c| {
                    let params: serde_json::Map<String, serde_json::Value> =
                        c.parameters.iter().map(|(k, v, _)| (k.clone(), num(*v))).collect();
                    let se: serde_json::Map<String, serde_json::Value> =
                        c.parameters.iter().map(|(k, _, s)| (k.clone(), num(*s))).collect();
                    let fall: serde_json::Map<String, serde_json::Value> =
                        c.variance_fall.iter().map(|(k, v)| (k.to_string(), num(*v))).collect();
                    serde_json::json!({
                        "name": c.extension.name(),
                        "p_value": c.test.map(|_| num(c.p_adjusted)),
                        "p_value_single": c.test.map(|t| num(t.p_value)),
                        "delta_bic": c.test.map(|t| num(t.delta_bic)),
                        "lr_statistic": c.test.map(|t| num(t.statistic)),
                        "lr_correction": c.test.map(|t| num(t.correction)),
                        "lr_corrected": c.test.map(|t| num(t.corrected)),
                        "dof": c.test.map(|t| t.dof),
                        "parameters": params,
                        "std_errors": se,
                        "variance_fall": fall,
                        "holdout_theil": c.holdout_theil.map(num),
                        "holdout_theil_without": self.null_holdout_theil.map(num),
                        "overfits": self.overfits(c),
                        "converged": c.converged,
                        "termination": c.termination,
                        "required": self.comparable(c) && c.required(),
                        "error": c.error,
                    })
                })
                .collect(),
        )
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
        let failed = |message: String| StructureCandidate {
            extension: e,
            test: None,
            p_adjusted: 1.0,
            parameters: Vec::new(),
            variance_fall: Vec::new(),
            holdout_theil: None,
            termination: "failed".into(),
            converged: false,
            has_estimate: false,
            fit: None,
            error: Some(message),
        };
        let res = match crate::fit::run::run_warm(record, maneuvers, model, &start, &cspec, Vec::new(), &warm) {
            Ok(r) => r,
            Err(FitError::Interrupted(i)) => return Err(FitError::Interrupted(i)),
            Err(err) => {
                candidates.push(failed(crate::io::error_chain(&err)));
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
        let parameters: Vec<(String, f64, f64)> = added
            .iter()
            .map(|&i| {
                let p = &res.parameters[i];
                (short_name(&p.label), p.estimate, p.std_error)
            })
            .collect();
        // (the covariance is over the problem's parameters, after the dropped ones)
        let offset = res.parameters.iter().take_while(|p| p.status == ParamStatus::InsensitiveFixed).count();
        let ratios: Vec<f64> = added
            .iter()
            .filter_map(|&i| i.checked_sub(offset))
            .map(|i| quad_form(&res.covariance, &[(i, 1.0)]) / quad_form(&res.covariance_cr, &[(i, 1.0)]))
            .filter(|r| r.is_finite())
            .collect();
        let correction = if ratios.is_empty() { 1.0 } else { ratios.iter().sum::<f64>() / ratios.len() as f64 };
        let dof = added.len();
        let test =
            (dof > 0).then(|| LikelihoodRatio::new(nll0, res.likelihood.nll, correction, dof, res.likelihood.n_rows));
        let variance_fall = null.likelihood.variance_fall(&res.likelihood);
        let holdout = holdout_theil(&res.fitted)?;
        candidates.push(StructureCandidate {
            extension: e,
            test,
            p_adjusted: f64::NAN,
            parameters,
            variance_fall,
            holdout_theil: holdout,
            termination: res.termination().to_string(),
            converged: res.converged(),
            has_estimate: res.outcome != crate::lsq::solver::Outcome::Diverged,
            fit: Some(Box::new(res)),
            error: None,
        });
    }
    // Best first: the smallest p-value, ties (underflow to 0) by the larger
    // corrected statistic.
    candidates.sort_by(|a, b| {
        a.p_single().total_cmp(&b.p_single()).then_with(|| {
            let s = |c: &StructureCandidate<M::Set>| c.test.map_or(0.0, |t| t.corrected);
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
