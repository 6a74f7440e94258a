//! A fit as `fit --json` prints it: the views of [`FitResult`] (the time
//! domain and both domains) and of [`FrequencyFit`], which give each
//! parameter the same fields ([`EstimateJson`]).

use schemars::JsonSchema;
use serde::Serialize;

use super::estimates::Estimate;
use super::frequency::FrequencyFit;
use super::part60::Part60Check;
use super::result::FitResult;
use super::stats::Direction;
use crate::compat::json::CompatAppliedJson;
use crate::json::{Named, Num, nums};
use crate::record::condition::Condition;

/// One parameter's estimate and its statistics (what a fit does not compute
/// is null).
#[derive(Debug, Serialize, JsonSchema)]
pub struct EstimateJson {
    /// Its unit, as its set's file writes it.
    pub unit: String,
    /// Where the fit started.
    pub baseline: Num,
    pub estimate: Num,
    /// The standard error, corrected for colored residuals (in the frequency
    /// domain, the larger of the sandwich's and the information's).
    pub std_error: Num,
    /// The Cramér-Rao bound.
    pub std_error_cramer_rao: Num,
    /// The share of its variance from the measured inputs' noise.
    pub input_noise_share: Num,
    /// The part of it from the gyros' noise in the stabilizer bar's history.
    pub input_noise_share_gyros: Num,
    /// The change from the start, percent of the start's magnitude.
    pub percent_change: Num,
    /// The standard error, percent of the estimate's magnitude.
    pub cr_percent: Num,
    /// The insensitivity (the error of the parameter alone), percent.
    pub insensitivity_percent: Num,
    /// `lower` or `upper` where it ended at a bound.
    pub at_bound: Option<&'static str>,
    #[schemars(extend("enum" = ["estimated", "correlated", "poorly determined", "at bound", "insensitive (fixed)", "insensitive"]))]
    pub status: &'static str,
    /// The parameters it correlates with beyond the limit: (name, correlation).
    pub correlated_with: Vec<(String, f64)>,
}

impl From<&Estimate> for EstimateJson {
    fn from(p: &Estimate) -> Self {
        EstimateJson {
            unit: p.unit.clone(),
            baseline: Num(p.baseline),
            estimate: Num(p.estimate),
            std_error: Num(p.std_error),
            std_error_cramer_rao: Num(p.std_error_cramer_rao),
            input_noise_share: Num(p.input_noise_share),
            input_noise_share_gyros: Num(p.input_noise_share_gyros),
            percent_change: Num(p.percent_change()),
            cr_percent: Num(p.cr_percent()),
            insensitivity_percent: Num(p.insensitivity_percent),
            at_bound: p.at_bound,
            status: p.status.text(),
            correlated_with: p.correlated_with.clone(),
        }
    }
}

/// The estimates keyed by name.
fn named<'a>(e: impl Iterator<Item = &'a Estimate>) -> Named<EstimateJson> {
    e.map(|p| (p.label.clone(), p.into())).collect()
}

/// How one output channel of one maneuver matches (record units).
#[derive(Debug, Serialize, JsonSchema)]
pub struct ChannelMatchJson {
    pub rms_before: Num,
    pub rms_after: Num,
    /// Theil inequality coefficient of the changes from trim.
    pub theil_before: Num,
    pub theil_after: Num,
    /// Whether the residual passes the whiteness test.
    pub residual_white: bool,
    pub residual_lag1_autocorrelation: Num,
    /// The fraction of the residual's autocorrelations outside the 95 % band.
    pub residual_fraction_outside_95: Num,
}

/// One Part 60 check of one channel of one maneuver.
#[derive(Debug, Serialize, JsonSchema)]
pub struct Part60Json {
    pub test: &'static str,
    pub channel: &'static str,
    pub what: &'static str,
    pub pass: bool,
    /// The largest |error| over the tolerance in the window (below 1 passes).
    pub worst_ratio: Num,
    /// When the worst sample came, s from the onset.
    pub worst_at_s: Num,
    pub window_s: Num,
}

impl From<&Part60Check> for Part60Json {
    fn from(c: &Part60Check) -> Self {
        Part60Json {
            test: c.test,
            channel: c.channel.name(),
            what: c.what,
            pass: c.pass,
            worst_ratio: Num(c.worst_ratio),
            worst_at_s: Num(c.worst_at_s),
            window_s: Num(c.window_s),
        }
    }
}

/// One maneuver's match: the maneuver as `inspect` shows it, and how the fit
/// matches it.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ManeuverMatchJson {
    #[serde(flatten)]
    pub maneuver: crate::record::json::ManeuverJson,
    /// Each fitted output, by its channel's name.
    pub channels: Named<ChannelMatchJson>,
    /// The Part 60 checks at the estimate, and at the start.
    pub part60: Vec<Part60Json>,
    pub part60_before: Vec<Part60Json>,
}

/// One phase of the fit's time.
#[derive(Debug, Serialize, JsonSchema)]
pub struct PhaseJson {
    pub name: &'static str,
    pub wall_s: Num,
    pub cpu_s: Num,
    pub simulations: u64,
    pub count: u64,
    pub parallel_efficiency: Num,
}

/// The fit's time by phase.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ProfileJson {
    pub threads: usize,
    pub cpu_s: Num,
    pub parallel_efficiency: Num,
    pub phases: Vec<PhaseJson>,
}

/// Two parameters correlated beyond the limit.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CorrelationJson {
    pub a: String,
    pub b: String,
    pub rho: f64,
}

/// A control sensor's noise as the record shows it, in.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ControlNoiseJson {
    pub sigma_in: Num,
    pub std_error_in: Num,
}

/// A control sensor's noise as the input-noise estimator flies it.
#[derive(Debug, Serialize, JsonSchema)]
pub struct SensorJson {
    pub sigma_in: Num,
    /// Sensor samples per sample of the record's time base (0.5: a 50 Hz
    /// sensor on a 100 Hz base).
    pub sensor_samples_per_base_sample: Num,
}

/// The noise the input-noise estimator flew.
#[derive(Debug, Serialize, JsonSchema)]
pub struct InputNoiseJson {
    pub draws: usize,
    /// The noise of the rates the model's memory flies (the stabilizer bar's
    /// gyros), rad/s, by axis; null where the record does not show it.
    pub history_rates_rad_s: Named<Option<Num>>,
    /// Each control sensor's, by its channel's name.
    pub controls: Named<SensorJson>,
}

/// One condition's share of the likelihood.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ConditionLikelihoodJson {
    pub condition: String,
    pub negative_concentrated: Num,
    pub rows: usize,
}

/// The concentrated likelihood at the estimate.
#[derive(Debug, Serialize, JsonSchema)]
pub struct LikelihoodJson {
    pub negative_concentrated: Num,
    pub rows: usize,
    pub by_condition: Vec<ConditionLikelihoodJson>,
}

/// An estimate and its standard error.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ValueJson {
    pub estimate: Num,
    pub std_error: Num,
}

/// One parameter of the conditions' own fits.
#[derive(Debug, Serialize, JsonSchema)]
pub struct SplitParameterJson {
    pub label: String,
    /// The joint estimate, each condition's own, and the difference in its
    /// standard errors.
    pub joint: Num,
    pub z: Num,
    pub own: Named<ValueJson>,
}

/// A maneuver and channel that carry the conditions' disagreement.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CarrierJson {
    pub maneuver: String,
    pub channel: &'static str,
    pub share: Num,
}

/// How the conditions' own estimates differ from the joint one.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ConditionsJson {
    pub conditions: Vec<String>,
    pub disagree: bool,
    pub chi2: Num,
    pub dof: usize,
    pub p_value: Num,
    /// The cost each condition's own estimate would save, fraction.
    pub saving: Named<Num>,
    pub parameters: Vec<SplitParameterJson>,
    pub carriers: Vec<CarrierJson>,
}

/// What a 1 % error in one output's scale would move.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ScaleEffectJson {
    pub channel: &'static str,
    /// Why the channel's scale is not verified, where it is not.
    pub scale_unverified: Option<&'static str>,
    /// Each coefficient's move, in its standard errors.
    pub moves_std_errors: Named<Num>,
}

/// What errors in the outputs' scales would move.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ScaleEffectsJson {
    /// The scale error each move is for (0.01: 1 %).
    pub per_scale_error: f64,
    pub channels: Vec<ScaleEffectJson>,
}

/// A turbulence intensity a filter-error fit estimated.
#[derive(Debug, Serialize, JsonSchema)]
pub struct TurbulenceJson {
    pub condition: Condition,
    /// `u`, `v` or `w`.
    pub axis: &'static str,
    pub sigma_ft_s: Num,
    pub std_error_ft_s: Num,
    /// The Dryden category it lies nearest (`none` below a tenth of light).
    pub category: &'static str,
}

/// What a filter-error fit reports beyond an output-error one.
#[derive(Debug, Serialize, JsonSchema)]
pub struct FilterJson {
    pub noise_updates: usize,
    /// ln det R after each update of the noise.
    pub ln_det_r: Vec<Num>,
    /// The largest diag(KC) over the maneuvers' gains, and the states the
    /// bound held.
    pub max_kc: Num,
    pub bound_states: usize,
    pub calm_air: bool,
    pub turbulence: Vec<TurbulenceJson>,
}

/// One response's cost J.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ResponseCostJson {
    pub response: String,
    pub cost_j_before: Num,
    pub cost_j_after: Num,
    /// The frequencies fitted, of `frequencies` (the others flagged or beyond
    /// the model's linear range).
    pub frequencies_fitted: usize,
    pub frequencies: usize,
}

fn responses(costs: &[(String, f64, f64)], fitted: &[usize]) -> Vec<ResponseCostJson> {
    costs
        .iter()
        .zip(fitted)
        .map(|((l, b, a), n)| ResponseCostJson {
            response: l.clone(),
            cost_j_before: Num(*b),
            cost_j_after: Num(*a),
            frequencies_fitted: *n,
            frequencies: crate::freq::metrics::N_COST,
        })
        .collect()
}

/// What the frequency rows of a fit in both domains came to.
#[derive(Debug, Serialize, JsonSchema)]
pub struct FrequencyRowsJson {
    pub sweeps_record: String,
    /// The share of the cost the rows carry, and their weight's factor.
    pub frequency_weight: f64,
    pub emphasis: Num,
    pub share_at_estimate: Num,
    pub cost_j_before: Num,
    pub cost_j_after: Num,
    pub responses: Vec<ResponseCostJson>,
    /// The on-axis responses left out whole.
    pub responses_left_out: Vec<String>,
}

/// A time-domain fit (or a fit in both domains).
#[derive(Debug, Serialize, JsonSchema)]
pub struct TimeFitJson {
    pub record: String,
    pub record_sha256: Option<String>,
    /// Where the spec came from.
    pub spec: String,
    pub converged: bool,
    pub termination: &'static str,
    pub iterations: u64,
    pub seconds: Num,
    pub simulations: u64,
    pub profile: ProfileJson,
    pub cost_before: Num,
    pub cost_after: Num,
    /// The coefficients' estimates, by name.
    pub coefficients: Named<EstimateJson>,
    /// The other parameters' (biases, delays, initial conditions,
    /// turbulence), by name.
    pub nuisance_parameters: Named<EstimateJson>,
    pub correlations_above_limit: Vec<CorrelationJson>,
    /// The directions the record barely sees, before the fit and at its estimate.
    pub insensitive_directions_before: Vec<Direction>,
    pub insensitive_directions_after: Vec<Direction>,
    /// Each output's noise, 1 σ, record units, by channel.
    pub noise_sigma: Named<Num>,
    /// Each control sensor's noise as the record shows it.
    pub control_noise: Named<ControlNoiseJson>,
    /// The noise the input-noise estimator flew (null: another estimator).
    pub input_noise: Option<InputNoiseJson>,
    pub maneuvers: Vec<ManeuverMatchJson>,
    pub log_likelihood: LikelihoodJson,
    pub conditions: Option<ConditionsJson>,
    pub compat: Option<CompatAppliedJson>,
    pub scale_effects: ScaleEffectsJson,
    #[schemars(extend("enum" = ["time", "both"]))]
    pub domain: &'static str,
    #[schemars(extend("enum" = ["input_noise", "output_error", "filter_error"]))]
    pub method: &'static str,
    pub recommends_filter_error: bool,
    pub filter: Option<FilterJson>,
    pub frequency: Option<FrequencyRowsJson>,
}

impl<S> FitResult<S> {
    /// The fit's view (`fit --json`).
    // Long: One field per key of the published view (docs/schema/fit.schema.json), in its order.
    #[allow(clippy::too_many_lines)]
    pub fn json(&self) -> TimeFitJson {
        let unverified = self.unverified_scales();
        let maneuvers = self
            .maneuvers
            .iter()
            .map(|m| {
                let channels = m
                    .channels
                    .iter()
                    .map(|c| {
                        let view = ChannelMatchJson {
                            rms_before: Num(c.rms_before),
                            rms_after: Num(c.rms_after),
                            theil_before: Num(c.theil_before),
                            theil_after: Num(c.theil_after),
                            residual_white: c.whiteness.white,
                            residual_lag1_autocorrelation: Num(c.whiteness.lag1),
                            residual_fraction_outside_95: Num(c.whiteness.fraction_outside),
                        };
                        (c.channel.name().to_string(), view)
                    })
                    .collect();
                let mv = &m.maneuver;
                ManeuverMatchJson {
                    maneuver: mv.json(),
                    channels,
                    part60: m.part60.iter().map(Part60Json::from).collect(),
                    part60_before: m.part60_before.iter().map(Part60Json::from).collect(),
                }
            })
            .collect();
        let p = &self.profile;
        TimeFitJson {
            record: self.record.clone(),
            record_sha256: self.record_sha256.clone(),
            spec: self.spec_origin.clone(),
            converged: self.converged(),
            termination: self.termination(),
            iterations: self.iterations,
            seconds: Num(self.seconds),
            simulations: self.simulations,
            profile: ProfileJson {
                threads: p.threads,
                cpu_s: Num(p.cpu_s()),
                parallel_efficiency: Num(p.efficiency()),
                phases: p
                    .phases
                    .iter()
                    .map(|ph| PhaseJson {
                        name: ph.name,
                        wall_s: Num(ph.wall_s),
                        cpu_s: Num(ph.cpu_s),
                        simulations: ph.simulations,
                        count: ph.count,
                        parallel_efficiency: Num(ph.efficiency(p.threads)),
                    })
                    .collect(),
            },
            cost_before: Num(self.cost_before),
            cost_after: Num(self.cost_after),
            coefficients: named(self.coefficients()),
            nuisance_parameters: named(self.parameters.iter().filter(|p| p.kind != "coefficient")),
            correlations_above_limit: self
                .high_correlations
                .iter()
                .map(|(a, b, rho)| CorrelationJson { a: a.clone(), b: b.clone(), rho: *rho })
                .collect(),
            insensitive_directions_before: self.directions_before.clone(),
            insensitive_directions_after: self.directions_after.clone(),
            noise_sigma: self
                .outputs
                .iter()
                .zip(&self.noise_sigma)
                .map(|(c, s)| (c.name().to_string(), Num(*s)))
                .collect(),
            control_noise: self
                .control_noise
                .iter()
                .map(|n| {
                    let view = ControlNoiseJson { sigma_in: Num(n.sigma_in), std_error_in: Num(n.std_error_in) };
                    (n.channel.name().to_string(), view)
                })
                .collect(),
            input_noise: self.input_noise.as_ref().map(|i| InputNoiseJson {
                draws: i.draws,
                history_rates_rad_s: i
                    .history
                    .iter()
                    .map(|(c, s)| (c.name().split('_').next().unwrap_or("").to_string(), s.map(Num)))
                    .collect(),
                controls: i
                    .sensors
                    .iter()
                    .map(|s| {
                        let view = SensorJson {
                            sigma_in: Num(s.sigma_in),
                            sensor_samples_per_base_sample: Num(1.0 / s.stride as f64),
                        };
                        (s.channel.name().to_string(), view)
                    })
                    .collect(),
            }),
            maneuvers,
            log_likelihood: LikelihoodJson {
                negative_concentrated: Num(self.likelihood.nll),
                rows: self.likelihood.n_rows,
                by_condition: self
                    .likelihood
                    .by_condition
                    .iter()
                    .map(|(c, v, n)| ConditionLikelihoodJson {
                        condition: c.to_string(),
                        negative_concentrated: Num(*v),
                        rows: *n,
                    })
                    .collect(),
            },
            conditions: self.split.as_ref().map(|sp| ConditionsJson {
                conditions: sp.conditions.iter().map(|c| c.to_string()).collect(),
                disagree: sp.disagree(),
                chi2: Num(sp.chi2),
                dof: sp.dof,
                p_value: Num(sp.p_value),
                saving: sp.conditions.iter().zip(&sp.saving).map(|(c, s)| (c.to_string(), Num(*s))).collect(),
                parameters: sp
                    .parameters
                    .iter()
                    .map(|p| SplitParameterJson {
                        label: p.label.clone(),
                        joint: Num(p.joint),
                        z: Num(p.z),
                        own: sp
                            .conditions
                            .iter()
                            .zip(&p.own)
                            .map(|(c, (v, se))| (c.to_string(), ValueJson { estimate: Num(*v), std_error: Num(*se) }))
                            .collect(),
                    })
                    .collect(),
                carriers: sp
                    .carriers
                    .iter()
                    .map(|c| CarrierJson {
                        maneuver: c.maneuver.clone(),
                        channel: c.channel.name(),
                        share: Num(c.share),
                    })
                    .collect(),
            }),
            compat: self.compat.as_ref().map(|c| c.json()),
            scale_effects: ScaleEffectsJson {
                per_scale_error: super::scale_effect::PER_SCALE,
                channels: self
                    .scale_effects
                    .iter()
                    .map(|e| ScaleEffectJson {
                        channel: e.channel.name(),
                        scale_unverified: unverified.iter().find(|(c, _)| *c == e.channel).map(|(_, w)| *w),
                        moves_std_errors: e.moves.iter().map(|(l, m)| (l.clone(), Num(*m))).collect(),
                    })
                    .collect(),
            },
            domain: self.domain.name(),
            method: self.method.name(),
            recommends_filter_error: self.recommends_filter_error(),
            filter: self.filter.as_ref().map(|f| FilterJson {
                noise_updates: f.updates,
                ln_det_r: nums(&f.ln_det_r),
                max_kc: Num(f.max_kc),
                bound_states: f.bound_states,
                calm_air: f.calm_air(),
                turbulence: f
                    .intensities
                    .iter()
                    .map(|i| TurbulenceJson {
                        condition: i.condition,
                        axis: i.axis,
                        sigma_ft_s: Num(i.sigma_ft_s),
                        std_error_ft_s: Num(i.std_error_ft_s),
                        category: i.category,
                    })
                    .collect(),
            }),
            frequency: self.frequency.as_ref().map(|f| {
                let (j0, j1) = f.totals();
                FrequencyRowsJson {
                    sweeps_record: f.record.clone(),
                    frequency_weight: f.share,
                    emphasis: Num(f.emphasis),
                    share_at_estimate: Num(f.share_at_estimate),
                    cost_j_before: Num(j0),
                    cost_j_after: Num(j1),
                    responses: responses(&f.costs, &f.fitted),
                    responses_left_out: f.left_out.clone(),
                }
            }),
        }
    }
}

/// A frequency-domain fit.
#[derive(Debug, Serialize, JsonSchema)]
pub struct FrequencyFitJson {
    #[schemars(extend("enum" = ["frequency"]))]
    pub domain: &'static str,
    /// The model's responses it matched: `flown` or `linearised`.
    pub model: &'static str,
    pub converged: bool,
    pub termination: &'static str,
    pub iterations: u64,
    pub cost_j_before: Num,
    pub cost_j_after: Num,
    /// The coefficients' estimates, by name (the same fields as a
    /// time-domain fit's; those this fit does not compute null).
    pub coefficients: Named<EstimateJson>,
    pub compat: Option<CompatAppliedJson>,
    pub responses: Vec<ResponseCostJson>,
    pub responses_left_out: Vec<String>,
}

impl<S> FrequencyFit<S> {
    /// The fit's view (`fit --domain frequency --json`).
    pub fn json(&self) -> FrequencyFitJson {
        let (j0, j1) = self.totals();
        FrequencyFitJson {
            domain: "frequency",
            model: self.model.name(),
            converged: self.converged(),
            termination: self.outcome.text(),
            iterations: self.iterations,
            cost_j_before: Num(j0),
            cost_j_after: Num(j1),
            coefficients: named(self.estimates.iter()),
            compat: self.compat.as_ref().map(|c| c.json()),
            responses: responses(&self.costs, &self.fitted),
            responses_left_out: self.left_out.clone(),
        }
    }
}
