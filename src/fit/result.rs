//! The result of a fit: estimates with their statistics, the metrics of every
//! maneuver and channel, the traces for plots, and the fitted coefficient set.

use nalgebra::DVector;
use serde::Serialize;

pub use super::estimates::{Estimate, ParamStatus};
use super::part60::{Part60Check, checks_for, evaluate};
use super::problem::OutputErrorProblem;
use super::spec::{Domain, FitSpec, Method};
use super::stats::{Direction, Statistics, Whiteness, rms_error, theil, whiteness};
use crate::coeffs::Coefficients;
use crate::coeffs::provenance::{EstimateRecord, Provenance, TurbulenceRecord};
use crate::dynamics::maneuver::ManeuverData;
use crate::lsq::observe::Iteration;
use crate::lsq::solver::Outcome;
use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::record::maneuver::Maneuver;
use crate::system::{Model, ParameterSet, Rows};

/// Metrics of one output channel of one maneuver (record units).
#[derive(Debug, Clone, Serialize)]
pub struct ChannelMetrics {
    pub channel: Channel,
    pub rms_before: f64,
    pub rms_after: f64,
    /// Theil inequality coefficient of the changes from trim.
    pub theil_before: f64,
    pub theil_after: f64,
    pub whiteness: Whiteness,
}

/// Time histories of one maneuver (model units), for plots and recordings.
#[derive(Debug, Clone, Serialize)]
pub struct Trace {
    pub t_s: Vec<f64>,
    /// The model's inputs as measured, one row per sample, and their record
    /// channels.
    #[serde(skip)]
    pub inputs: Rows,
    pub input_channels: Vec<Channel>,
    /// Per output channel (the fit's `outputs` order).
    pub measured: Vec<Vec<f64>>,
    pub start: Vec<Vec<f64>>,
    pub fitted: Vec<Vec<f64>>,
    /// The fitted model's pose at each sample: north, east, down (ft, from the
    /// window's first sample), phi, theta, psi (rad).
    pub pose: Vec<[f64; 6]>,
}

/// One maneuver's result.
#[derive(Debug, Clone, Serialize)]
pub struct ManeuverResult {
    pub maneuver: Maneuver,
    pub channels: Vec<ChannelMetrics>,
    pub part60_before: Vec<Part60Check>,
    pub part60: Vec<Part60Check>,
    #[serde(skip)]
    pub trace: Trace,
}

/// Everything a fit produces, its sets an `S` (a coefficient set of the
/// TM-73254 model unless said).
#[derive(Debug, Clone)]
pub struct FitResult<S = Coefficients> {
    pub record: String,
    pub record_sha256: Option<String>,
    pub spec_origin: String,
    /// The spec's text, kept in the fitted set so it can be accepted and checked.
    pub spec_text: String,
    /// Rate of the record's uniform time base, Hz.
    pub record_rate_hz: f64,
    /// The channel map the record was read with (set by the caller).
    pub channel_map: Option<String>,
    /// The data compatibility check run before the fit and the corrections it
    /// applied to the record (`None`: not run).
    pub compat: Option<crate::compat::CompatApplied>,
    pub spec_sha256: String,
    pub outputs: Vec<Channel>,
    pub parameters: Vec<Estimate>,
    pub correlation: nalgebra::DMatrix<f64>,
    pub high_correlations: Vec<(String, String, f64)>,
    /// The spec's limits: |correlation| named above, insensitivity (%) flagged above.
    pub correlation_limit: f64,
    pub insensitivity_limit_percent: f64,
    /// Lag window of the colored-residual correction, s.
    pub colored_lag_s: f64,
    pub directions_before: Vec<Direction>,
    pub directions_after: Vec<Direction>,
    pub relative_singular_values: Vec<f64>,
    /// Noise standard deviation of each output (the ML estimate), record units.
    pub noise_sigma: Vec<f64>,
    pub cost_before: f64,
    pub cost_after: f64,
    pub iterations: u64,
    /// How the solver's run ended.
    pub outcome: Outcome,
    pub history: Vec<Iteration>,
    /// The estimator, and the domain of the data it fitted.
    pub method: Method,
    pub domain: Domain,
    pub maneuvers: Vec<ManeuverResult>,
    pub start: S,
    pub fitted: S,
    pub seconds: f64,
    pub simulations: u64,
    /// Wall and CPU time and simulations by phase.
    pub profile: crate::lsq::profile::Profile,
    pub date: String,
    /// The parameters' covariance at the estimate: colored-residual and
    /// Cramér-Rao (parameter order).
    pub covariance: nalgebra::DMatrix<f64>,
    pub covariance_cr: nalgebra::DMatrix<f64>,
    /// The concentrated negative log-likelihood at the estimate, in all and per
    /// condition ([`crate::lsq::significance::concentrated_nll`]).
    pub likelihood: Likelihood,
    /// How the conditions' own estimates differ from the joint one.
    pub split: Option<super::conditions::ConditionSplit>,
    /// What a 1 % error in each output's scale factor would move the
    /// coefficients by ([`super::scale_effect`]).
    pub scale_effects: Vec<super::scale_effect::ScaleEffect>,
    /// In a fit of both domains, what its frequency-response rows came to.
    pub frequency: Option<super::summary::FrequencyRows>,
    /// A filter-error fit's relaxation and turbulence estimates (`None`: output
    /// error).
    pub filter: Option<super::summary::FilterSummary>,
    /// Output error with the control sensors' noise: the noise it flew
    /// (`None`: another estimator).
    pub input_noise: Option<super::summary::InputNoiseSummary>,
    /// Each control sensor's noise as the record shows it (output error takes
    /// the measured controls as exact).
    pub control_noise: Vec<crate::record::noise::ControlNoise>,
}

/// The likelihood of a fit's residuals, with the noise at its estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Likelihood {
    /// ½ Σ_c N_c ln σ̂_c² over every data row (and ½ r² of the prior rows).
    pub nll: f64,
    /// Data rows.
    pub n_rows: usize,
    /// Per condition: its negative log-likelihood (its own noise estimate) and rows.
    pub by_condition: Vec<(crate::record::maneuver::Condition, f64, usize)>,
}

impl Likelihood {
    /// Per condition: the fall of its residual variance (geometric mean over
    /// channels) from this fit's to that of `extended`, a fit of the same data
    /// with more parameters, fraction.
    pub fn variance_fall(&self, extended: &Likelihood) -> Vec<(crate::record::maneuver::Condition, f64)> {
        self.by_condition
            .iter()
            .filter_map(|(c, nll_c, rows)| {
                let (_, nll_1, _) = extended.by_condition.iter().find(|x| x.0 == *c)?;
                Some((*c, 1.0 - (-2.0 * (nll_c - nll_1) / (*rows).max(1) as f64).exp()))
            })
            .collect()
    }
}

/// What [`build`] needs.
pub struct Inputs<'a, M: Model> {
    pub problem: &'a OutputErrorProblem<M>,
    pub spec: &'a FitSpec,
    pub base: &'a M::Set,
    pub theta_start: &'a DVector<f64>,
    pub theta: &'a DVector<f64>,
    pub stats: &'a Statistics,
    pub before_directions: Vec<Direction>,
    pub insensitive: Vec<(String, f64)>,
    pub dropped: Vec<String>,
    pub channel_weights: Vec<f64>,
    pub y_start: &'a [Vec<Vec<f64>>],
    pub y_fit: &'a [Vec<Vec<f64>>],
    /// The fitted model's pose through each maneuver.
    pub poses: Vec<Vec<[f64; 6]>>,
    pub cost_before: f64,
    pub cost_after: f64,
    pub iterations: u64,
    pub outcome: Outcome,
    pub history: Vec<Iteration>,
    pub method: Method,
    pub domain: Domain,
    pub fitted: M::Set,
    pub record: &'a FlightRecord,
    pub seconds: f64,
    pub simulations: u64,
    pub profile: crate::lsq::profile::Profile,
    pub likelihood: Likelihood,
    pub split: Option<super::conditions::ConditionSplit>,
    pub scale_effects: Vec<super::scale_effect::ScaleEffect>,
}

/// The set's constants that follow others by definition made to follow them
/// after a fit by `spec` ([`ParameterSet::with_derived`]).
pub fn with_derived<S: ParameterSet>(c: S, spec: &FitSpec) -> S {
    c.with_derived(&|n: &str| spec.free.iter().any(|f| f.name == n))
}

/// How well one model output `y` (model units, over the maneuver's window)
/// matches output `oi` of maneuver `md`.
#[derive(Debug, Clone)]
pub struct ChannelFit {
    /// RMS error, record units.
    pub rms: f64,
    /// Theil inequality coefficient of the changes from trim.
    pub theil: f64,
    /// The Part 60 checks of this channel (none for most maneuvers and channels).
    pub part60: Vec<Part60Check>,
}

/// Score one channel of one maneuver: the metrics of a fit, and of `uh1h-fit check`.
pub fn channel_fit(md: &ManeuverData, oi: usize, ch: Channel, y: &[f64]) -> ChannelFit {
    let z = &md.measured[oi];
    let pre = md.pre_samples.max(1).min(y.len().max(1));
    // Flight and model measured from their trims over the same samples: the
    // window's part before the input (the trim segment's mean where the flight
    // has no sample there), so that a drift between two intervals is not counted
    // as model error.
    let mean = |v: &[f64]| {
        let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if f.is_empty() { f64::NAN } else { f.iter().sum::<f64>() / f.len() as f64 }
    };
    let zt = Some(mean(&z[..pre.min(z.len())])).filter(|v| v.is_finite()).unwrap_or(md.measured_trim[oi]);
    let y_trim = mean(&y[..pre.min(y.len())]);
    let pert = |v: &[f64], trim: f64| -> Vec<f64> { v.iter().map(|x| x - trim).collect() };
    let part60 = checks_for(&md.maneuver)
        .into_iter()
        .filter(|(_, c, ..)| c == &ch)
        .map(|(test, c, what, pct, abs)| evaluate(test, c, what, pct, abs, z, y, zt, y_trim, md.pre_samples, md.dt_s))
        .collect();
    ChannelFit { rms: rms_error(z, y) * ch.record_per_model(), theil: theil(&pert(z, zt), &pert(y, y_trim)), part60 }
}

/// Assemble the result.
// Long: The result's fields from the estimator's inputs, in the result's order, each a few lines.
#[allow(clippy::too_many_lines)]
pub fn build<M: Model>(i: Inputs<'_, M>) -> FitResult<M::Set> {
    let p = i.problem;
    let st = i.stats;
    let limit = i.spec.options.correlation_limit;
    let mut parameters = Vec::new();
    // Coefficients dropped before the fit come first, as the user freed them.
    for name in &i.dropped {
        let v = i.base.value(name).unwrap_or(f64::NAN);
        // (the worst of a scheduled coefficient's points)
        let pct = i
            .insensitive
            .iter()
            .filter(|(n, _)| n == name || n.strip_prefix(name.as_str()).is_some_and(|r| r.starts_with('@')))
            .map(|x| x.1)
            .fold(f64::NAN, f64::max);
        parameters.push(Estimate {
            label: name.clone(),
            kind: "coefficient",
            unit: i.base.unit(name).unwrap_or("").to_string(),
            baseline: v,
            estimate: v,
            std_error: f64::NAN,
            std_error_cramer_rao: f64::NAN,
            input_noise_share: f64::NAN,
            input_noise_share_gyros: f64::NAN,
            insensitivity_percent: pct,
            at_bound: None,
            status: ParamStatus::InsensitiveFixed,
            correlated_with: vec![],
        });
    }
    let mut high = Vec::new();
    for (k, param) in p.params.iter().enumerate() {
        let est = i.theta[k];
        let at_bound = super::estimates::at_bound(est, param.lower, param.upper, param.scale);
        let correlated: Vec<(String, f64)> = (0..p.params.len())
            .filter(|&j| j != k && st.correlation[(k, j)].abs() > limit)
            .map(|j| (p.params[j].label.clone(), st.correlation[(k, j)]))
            .collect();
        for (j, other) in p.params.iter().enumerate().skip(k + 1) {
            if st.correlation[(k, j)].abs() > limit {
                high.push((param.label.clone(), other.label.clone(), st.correlation[(k, j)]));
            }
        }
        let ins = 100.0 * st.insensitivity[k] / est.abs().max(param.scale);
        let is_coefficient = param.kind.is_coefficient();
        let status = ParamStatus::of(
            at_bound.is_some(),
            is_coefficient,
            ins > i.spec.options.insensitivity_limit_percent,
            !correlated.is_empty(),
            st.std_error[k],
            est,
        );
        parameters.push(Estimate {
            label: param.label.clone(),
            kind: param.kind.name(),
            unit: param.unit.clone(),
            baseline: i.theta_start[k],
            estimate: est,
            std_error: st.std_error[k],
            std_error_cramer_rao: st.std_error_cr[k],
            input_noise_share: st.input_noise_share.get(k).copied().unwrap_or(f64::NAN),
            input_noise_share_gyros: st.input_noise_share_gyros.get(k).copied().unwrap_or(f64::NAN),
            insensitivity_percent: ins,
            at_bound,
            status,
            correlated_with: correlated,
        });
    }
    high.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));

    let mut maneuvers = Vec::new();
    for (mi, md) in p.maneuvers.iter().enumerate() {
        let mut channels = Vec::new();
        let mut part60 = Vec::new();
        let mut part60_before = Vec::new();
        for (oi, ch) in p.outputs.iter().enumerate() {
            let z = &md.measured[oi];
            let before = channel_fit(md, oi, *ch, &i.y_start[mi][oi]);
            let after = channel_fit(md, oi, *ch, &i.y_fit[mi][oi]);
            let resid: Vec<f64> = z.iter().zip(&i.y_fit[mi][oi]).map(|(a, b)| a - b).collect();
            channels.push(ChannelMetrics {
                channel: *ch,
                rms_before: before.rms,
                rms_after: after.rms,
                theil_before: before.theil,
                theil_after: after.theil,
                whiteness: whiteness(
                    &resid.iter().step_by(p.sensor_stride.get(oi).copied().unwrap_or(1)).copied().collect::<Vec<_>>(),
                ),
            });
            part60.extend(after.part60);
            part60_before.extend(before.part60);
        }
        maneuvers.push(ManeuverResult {
            maneuver: md.maneuver.clone(),
            channels,
            part60_before,
            part60,
            trace: Trace {
                t_s: (0..md.n).map(|k| md.t0_s + k as f64 * md.dt_s).collect(),
                inputs: md.inputs.clone(),
                input_channels: md.input_channels.clone(),
                measured: md.measured.clone(),
                start: i.y_start[mi].clone(),
                fitted: i.y_fit[mi].clone(),
                pose: i.poses.get(mi).cloned().unwrap_or_default(),
            },
        });
    }
    FitResult {
        control_noise: crate::record::noise::control_noise(
            i.record,
            p.maneuvers.first().map_or(&[][..], |m| m.input_channels.as_slice()),
        ),
        record: i.record.source.clone(),
        record_sha256: i.record.provenance.file_sha256.clone(),
        spec_origin: i.spec.origin.clone(),
        spec_text: i.spec.text.clone(),
        record_rate_hz: 1.0 / i.record.dt_s,
        channel_map: None,
        compat: None,
        spec_sha256: crate::io::sha256_hex(i.spec.text.as_bytes()),
        outputs: p.outputs.clone(),
        parameters,
        correlation: st.correlation.clone(),
        high_correlations: high,
        correlation_limit: i.spec.options.correlation_limit,
        insensitivity_limit_percent: i.spec.options.insensitivity_limit_percent,
        colored_lag_s: i.spec.options.colored_lag_s,
        directions_before: i.before_directions,
        directions_after: st.directions.clone(),
        relative_singular_values: st.singular_values.clone(),
        noise_sigma: i.channel_weights.iter().zip(&p.outputs).map(|(w, c)| c.record_per_model() / w).collect(),
        cost_before: i.cost_before,
        cost_after: i.cost_after,
        iterations: i.iterations,
        outcome: i.outcome,
        history: i.history,
        method: i.method,
        domain: i.domain,
        maneuvers,
        start: i.base.clone(),
        fitted: i.fitted,
        seconds: i.seconds,
        simulations: i.simulations,
        profile: i.profile,
        date: crate::io::utc_now_rfc3339(),
        covariance: st.covariance.clone(),
        covariance_cr: st.covariance_cr.clone(),
        likelihood: i.likelihood,
        split: i.split,
        scale_effects: i.scale_effects,
        frequency: None,
        filter: None,
        input_noise: None,
    }
}

impl<S> FitResult<S> {
    /// True when the solver reached a minimum.
    pub fn converged(&self) -> bool {
        self.outcome.converged()
    }

    /// How the solver's run ended, in words.
    pub fn termination(&self) -> &'static str {
        self.outcome.text()
    }

    /// Channels (over every maneuver) whose residuals pass the whiteness check,
    /// and how many there are.
    pub fn white_channels(&self) -> (usize, usize) {
        let all = self.maneuvers.iter().flat_map(|m| m.channels.iter());
        all.fold((0, 0), |(w, n), c| (w + usize::from(c.whiteness.white), n + 1))
    }

    /// The output channels whose scale factor the data compatibility check did
    /// not verify, with why: not identifiable from the record's kinematics, not
    /// in its error model, not estimated, or not checked at all (`--no-compat`).
    /// The attitudes, the check's reference, are taken as exact.
    pub fn unverified_scales(&self) -> Vec<(Channel, &'static str)> {
        use crate::compat::Status;
        self.outputs
            .iter()
            .filter_map(|&c| {
                let Some(compat) = &self.compat else { return Some((c, "not checked")) };
                let why = match compat.check.channels.iter().find(|e| e.channel == c).map(|e| e.scale.status) {
                    None => "not in the check",
                    Some(Status::Estimated | Status::Reference) => return None,
                    Some(Status::NotIdentifiable) => "not identifiable",
                    Some(Status::NotModelled) => "not modelled",
                    Some(Status::NotEstimated) => "not estimated",
                };
                Some((c, why))
            })
            .collect()
    }

    /// What an error in the scale factors the check did not verify would do
    /// to the coefficients, in words (the terminal and the report print it):
    /// a heading, then each such channel's largest moves per 1 % of error.
    pub fn scale_effect_lines(&self) -> Vec<String> {
        let unverified = self.unverified_scales();
        let effects: Vec<(&super::scale_effect::ScaleEffect, &str)> = unverified
            .iter()
            .filter_map(|(c, why)| self.scale_effects.iter().find(|e| e.channel == *c).map(|e| (e, *why)))
            .collect();
        if effects.is_empty() {
            return Vec::new();
        }
        let head = if self.compat.is_some() {
            "Scale factors the data compatibility check did not verify (the attitudes, its reference, it takes as \
             exact) go into the coefficients unseen"
        } else {
            "The instruments' scale factors were not checked (--no-compat), and go into the coefficients unseen"
        };
        let mut out =
            vec![format!("{head}; a channel reading 1 % high would move them by (standard errors, first order):")];
        for (e, why) in effects {
            let moves: Vec<String> = e.largest(0.1).iter().take(4).map(|(l, m)| format!("{l} {m:+.2}")).collect();
            let moves = if e.moves.iter().all(|(_, m)| m.is_nan()) {
                "not computed".to_string()
            } else if moves.is_empty() {
                "no coefficient by 0.1 or more".to_string()
            } else {
                moves.join(", ")
            };
            out.push(format!("  {} ({why}): {moves}", e.channel.name()));
        }
        out
    }

    /// The conditions' finding in words ([`super::conditions::ConditionSplit::lines_for`],
    /// with the advice for colored residuals where [`Self::recommends_filter_error`]);
    /// empty with one condition.
    pub fn condition_lines(&self) -> Vec<String> {
        self.split.as_ref().map_or_else(Vec::new, |s| s.lines_for(&self.record, self.recommends_filter_error()))
    }

    /// An output-error fit whose residuals fail the whiteness check in more than
    /// half the channels: what flight in turbulence leaves, and the filter-error
    /// method's case.
    pub fn recommends_filter_error(&self) -> bool {
        let (w, n) = self.white_channels();
        self.filter.is_none() && n > 0 && 2 * w < n
    }

    /// What a search's negative verdict from this fit must be read with, where
    /// the fit's residuals are colored in most channels and its method is
    /// output error: what they hold is turbulence or a structure no candidate
    /// adds, and a candidate may be hidden under it.
    pub fn search_negative_caveat(&self) -> Option<String> {
        self.recommends_filter_error().then(|| {
            let (w, n) = self.white_channels();
            format!(
                "the residuals are white in only {w} of {n} channels (turbulence, or dynamics the model lacks): what \
                 they hold may hide a candidate; refit with `--method filter-error` and search again"
            )
        })
    }

    /// What a search's verdict from this fit must be read with, where the
    /// fit's residuals are colored in most channels and its method is output
    /// error: the likelihood ratio is corrected for the color, but the search
    /// may still take the turbulence's response, or a structure the model
    /// lacks, for the candidate's.  (On a record flown in light turbulence with
    /// instrument errors, output error required `fuselage.M1` scheduled on
    /// airspeed at p 9e-8 where its truth holds it constant.)
    pub fn search_caveat(&self) -> Option<String> {
        self.recommends_filter_error().then(|| {
            let (w, n) = self.white_channels();
            format!(
                "found by output error with the residuals white in only {w} of {n} channels (turbulence, or dynamics \
                 the model lacks): the candidate may stand in for what the model cannot follow; confirm it with \
                 `--method filter-error` before taking it"
            )
        })
    }

    /// The coefficient results only.
    pub fn coefficients(&self) -> impl Iterator<Item = &Estimate> {
        self.parameters.iter().filter(|p| p.kind == "coefficient")
    }
}

impl FitResult {
    /// Where the fitted set came from.
    pub fn provenance(&self, name: &str) -> Provenance {
        let finite = |v: f64| v.is_finite().then_some(v);
        let (domain, sweeps_record, sweeps_record_sha256, frequency_weight, cost_j) = match &self.frequency {
            Some(f) => (
                Some("both".to_string()),
                Some(f.record.clone()),
                Some(f.record_sha256.clone().unwrap_or_default()),
                Some(f.share),
                Some(f.totals()),
            ),
            None => (None, None, None, None, None),
        };
        Provenance {
            name: name.to_string(),
            tool: Provenance::this_tool(),
            model_version: crate::model::MODEL_VERSION.to_string(),
            date: Some(self.date.clone()),
            record: self.record.clone(),
            record_sha256: Some(self.record_sha256.clone().unwrap_or_default()),
            spec: self.spec_origin.clone(),
            spec_sha256: Some(self.spec_sha256.clone()),
            spec_text: Some(self.spec_text.clone()),
            method: Some(self.method.name().to_string()),
            domain,
            frequency_model: None,
            turbulence: self.filter.as_ref().map(|f| {
                f.intensities
                    .iter()
                    .map(|i| {
                        (
                            format!("{}.{}", i.condition, i.axis),
                            TurbulenceRecord {
                                sigma_ft_s: i.sigma_ft_s,
                                std_error_ft_s: finite(i.std_error_ft_s),
                                category: i.category.to_string(),
                            },
                        )
                    })
                    .collect()
            }),
            sweeps_record,
            sweeps_record_sha256,
            frequency_weight,
            cost_j_before: cost_j.map(|c| c.0),
            cost_j_after: cost_j.map(|c| c.1),
            record_rate_hz: Some(self.record_rate_hz),
            channel_map: self.channel_map.clone(),
            compat_checked: self.compat.is_some(),
            compat_corrections: self
                .compat
                .as_ref()
                .map_or_else(Vec::new, |c| c.applied.iter().map(|x| x.to_record()).collect()),
            loading: crate::coeffs::LoadingRecord::of(&self.start).ok(),
            start: self.start.origin().to_string(),
            cost_before: Some(self.cost_before),
            cost_after: Some(self.cost_after),
            iterations: self.iterations,
            converged: self.converged(),
            termination: Some(self.termination().to_string()),
            maneuvers: self.maneuvers.iter().map(|m| m.maneuver.name.clone()).collect(),
            estimates: self
                .coefficients()
                .map(|p| {
                    let se = p.std_error.is_finite();
                    (
                        p.label.clone(),
                        EstimateRecord {
                            baseline: p.baseline,
                            estimate: p.estimate,
                            std_error: se.then_some(p.std_error),
                            std_error_cramer_rao: se.then_some(p.std_error_cramer_rao),
                            status: Some(p.status.text().to_string()),
                        },
                    )
                })
                .collect(),
            nuisance: Some(
                self.parameters
                    .iter()
                    .filter(|p| p.kind != "coefficient")
                    .map(|p| (p.label.clone(), p.estimate))
                    .collect(),
            ),
        }
    }

    /// The fitted coefficient set as TOML, with its `[provenance]` table.
    pub fn fitted_toml(&self, name: &str) -> Result<String, crate::coeffs::CoeffError> {
        self.provenance(name).write(&self.fitted)
    }
}
