//! Proof of match: a coefficient set flown against a record it was not fitted
//! to (the verification step of Tischler & Remple ch. 12; the Part 60 tests).
//!
//! The set's coefficients are held; only what differs from one flight to the
//! next is estimated, as in verification practice: each maneuver's initial
//! conditions, control offsets and the measurement biases the spec names
//! (Tischler & Remple: "bias and reference shifts").  Each maneuver is then
//! judged on its primary output (the response to its input, [`defining_output`]):
//! the Theil inequality coefficient of its changes from trim, its RMS error, its
//! Part 60 verdict (steps only) and the whiteness of its residuals.
//!
//! A fitted set carries the loading its fit started from (its provenance's
//! `loading`); the set is moved from it to the record's loading, so that what
//! the fit moved the c.g. by is kept and a set validated on its own record
//! reproduces its fit.

use serde::Serialize;

use crate::coeffs::Coefficients;
use crate::coeffs::loading::{moved_loading, with_loading};
use crate::coeffs::provenance::Provenance;
use crate::fit::error::FitError;
use crate::fit::result::FitResult;
use crate::fit::run::run;
use crate::fit::spec::{Domain, FitSpec, ManeuverSelection, Method};
use crate::fit::stats::Whiteness;
use crate::lsq::observe::FitObserver;
use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::record::maneuver::{Condition, Maneuver, Shape, defining_output};
use crate::state::Axis;
use crate::system::{Model, ParameterSet};

/// A maneuver's primary output matches when its Theil inequality coefficient
/// is at most this: Jategaonkar (2015, sec. 11.3) reads values below 0.25-0.3
/// as good agreement; the stricter end is taken.
pub const THEIL_LIMIT: f64 = 0.25;

/// One maneuver's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct ManeuverValidation {
    pub name: String,
    pub condition: Condition,
    pub axis: Axis,
    pub shape: Shape,
    /// The output it is judged on.
    pub primary: Channel,
    /// Theil inequality coefficient of the primary output's changes from trim.
    pub theil: f64,
    /// RMS error of the primary output, record units.
    pub rms: f64,
    /// That RMS error over the output's sensor noise as the record shows it
    /// ([`crate::record::noise::record_noise_sigma`]): about 1 where the set explains
    /// the flight to the noise; NaN where the record shows no noise.
    pub rms_over_noise: f64,
    /// The Part 60 checks that apply (steps only): passed, of.
    pub part60_passed: usize,
    pub part60_checks: usize,
    pub whiteness: Whiteness,
    /// Why the set cannot fly the maneuver at all (its trim or its flight
    /// fails, the message with its causes): a failed maneuver with no figures.
    pub unflown: Option<String>,
}

impl ManeuverValidation {
    /// The Part 60 verdict, where a test applies.
    pub fn part60_pass(&self) -> Option<bool> {
        (self.part60_checks > 0).then_some(self.part60_passed == self.part60_checks)
    }

    /// Whether the set matches this maneuver: its primary output's Theil
    /// coefficient within [`THEIL_LIMIT`] and its Part 60 checks (where a test
    /// applies) passed.
    pub fn pass(&self) -> bool {
        self.unflown.is_none()
            && self.theil.is_finite()
            && self.theil <= THEIL_LIMIT
            && self.part60_pass() != Some(false)
    }
}

/// The validation of a set (an `S`) on a record.
#[derive(Debug, Clone)]
pub struct Validation<S = Coefficients> {
    pub record: String,
    /// Where the set came from (its file).
    pub set: String,
    pub maneuvers: Vec<ManeuverValidation>,
    /// The flight of the set: its coefficients held, the nuisance parameters
    /// estimated (its traces, metrics and Part 60 checks are the plots' and the
    /// recording's).
    pub flown: FitResult<S>,
    /// The gross weight (lb) and c.g. station (in) the set was flown at (NaN
    /// for a set without a loading).
    pub loading: (f64, f64),
    pub warnings: Vec<String>,
}

impl<S> Validation<S> {
    /// (maneuvers that pass, maneuvers).
    pub fn passed(&self) -> (usize, usize) {
        (self.maneuvers.iter().filter(|m| m.pass()).count(), self.maneuvers.len())
    }

    /// Mean Theil coefficient of the primary outputs.
    pub fn mean_theil(&self) -> f64 {
        let v: Vec<f64> = self.maneuvers.iter().map(|m| m.theil).filter(|t| t.is_finite()).collect();
        if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
    }
}

/// `set` at `record`'s loading (`weight_lb`, `cg_station_in` over the record's
/// metadata): moved from the loading its fit started from where its provenance
/// records one, else loaded as a fit's start is.
pub fn set_at_loading(
    set: &Coefficients,
    record: &FlightRecord,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
) -> Result<Coefficients, FitError> {
    let weight = weight_lb.or(record.metadata.gross_weight_lb);
    let cg = cg_station_in.or(record.metadata.cg_station_in);
    let from = match Provenance::of(set) {
        Some(p) => p?.loading,
        None => None,
    };
    Ok(match from {
        Some(l) => moved_loading(set, l.cg_station_in, weight.or(Some(l.gross_weight_lb)), cg)?,
        None => with_loading(set, weight, cg)?,
    })
}

/// The spec a validation flies by: `spec`'s outputs, weights, biases, initial
/// conditions and control offsets, with every coefficient, tie, schedule and
/// input delay held, every maneuver taken, output error in the time domain.
pub fn validation_spec(spec: &FitSpec) -> FitSpec {
    let mut s = spec.clone();
    s.free.clear();
    s.ties.clear();
    s.schedules.clear();
    s.delays.clear();
    // (the set's own structure extensions are flown as the set has them, the
    // `delay` extension's delays too)
    s.structure = None;
    s.maneuvers = ManeuverSelection::default();
    s.options.method = Method::OutputError;
    s.options.domain = Domain::Time;
    s
}

/// Validate `set` (already at the record's loading: [`set_at_loading`]) on the
/// `maneuvers` of `record` (sweeps are left out, as by the fit), flown by
/// [`validation_spec`] of `spec`.
pub fn validate<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    set: &M::Set,
    spec: &FitSpec,
    observers: Vec<Box<dyn FitObserver>>,
) -> Result<Validation<M::Set>, FitError> {
    let vspec = validation_spec(spec);
    let mut warnings = Vec::new();
    if !spec.delays.is_empty() && set.input_delays_s().is_none() {
        warnings.push(format!(
            "the spec's input delays ({}) are fit parameters, not coefficients of the set: the set is flown without them",
            spec.delays.keys().map(|c| format!("delay.{c}")).collect::<Vec<_>>().join(", ")
        ));
    }
    // A maneuver the set cannot fly (its trim or its flight fails at the set's
    // coefficients, before any offset is estimated) fails with what failed;
    // the others are flown.  (A set fitted to hover alone may hold a
    // forward-flight term where 60 kt has no trim.)
    let selected: Vec<Maneuver> = crate::fit::run::select(maneuvers, &vspec).into_iter().cloned().collect();
    let probe = crate::fit::problem::OutputErrorProblem::new(record, &selected, model.clone(), set.clone(), &vspec)?;
    let theta0 = probe.initial();
    let mut unflown: Vec<(usize, String)> = Vec::new();
    let mut first_failure = None;
    for (mi, md) in probe.maneuvers.iter().enumerate() {
        let flies = probe.model_for(&theta0, mi).and_then(|m| probe.predict_maneuver(&m, &theta0, mi));
        if let Err(e) = flies {
            let Some(why) = e.unflown() else { return Err(e) };
            if let Some(k) = selected.iter().position(|m| m.name == md.maneuver.name) {
                unflown.push((k, why));
            }
            first_failure.get_or_insert(e);
        }
    }
    let flyable: Vec<Maneuver> = selected
        .iter()
        .enumerate()
        .filter(|(k, _)| !unflown.iter().any(|(u, _)| u == k))
        .map(|(_, m)| m.clone())
        .collect();
    if flyable.is_empty()
        && let Some(e) = first_failure
    {
        return Err(e);
    }
    if !unflown.is_empty() {
        warnings.push(format!(
            "the set cannot fly {} of the {} maneuvers (its trim or its flight fails before any offset is estimated): \
             they fail",
            unflown.len(),
            selected.len()
        ));
    }
    let flown = run(record, &flyable, model, set, &vspec, observers)?;
    if !flown.converged() {
        warnings.push(format!(
            "the estimate of the initial conditions and biases did not converge ({}): the figures are its last iterate",
            flown.termination()
        ));
    }
    // Each output's sensor noise: the reader's, from the samples as read (the
    // resampled grid reads a channel slower than it low); else from the flown
    // maneuvers' measurements.
    let noise: Vec<f64> = flown
        .outputs
        .iter()
        .enumerate()
        .map(|(oi, c)| {
            let p = record.provenance.channels.get(c);
            let sigma = match p.map(|p| p.noise_sigma).filter(|s| s.is_finite() && *s > 0.0) {
                Some(s) => s,
                None => {
                    let rate = p.map_or(0.0, |p| p.rate_hz);
                    let stride = if rate > 0.0 { ((1.0 / record.dt_s) / rate).round().max(1.0) as usize } else { 1 };
                    let pieces = flown.maneuvers.iter().map(|m| m.trace.measured[oi].as_slice());
                    crate::record::noise::record_noise_sigma(pieces, stride)
                }
            };
            // (a signal with no noise to speak of, rounded or simulated, has
            // no noise to compare with: below a billionth of its size)
            let size = flown
                .maneuvers
                .iter()
                .flat_map(|m| m.trace.measured[oi].iter())
                .filter(|v| v.is_finite())
                .fold(0.0_f64, |a, v| a.max(v.abs()));
            if sigma > 1e-9 * size.max(1e-3) { sigma * c.record_per_model() } else { f64::NAN }
        })
        .collect();
    let mut out = Vec::new();
    for m in &flown.maneuvers {
        let wanted = defining_output(m.maneuver.axis);
        let Some(c) = m.channels.iter().find(|c| c.channel == wanted).or_else(|| m.channels.first()) else {
            continue;
        };
        out.push(ManeuverValidation {
            name: m.maneuver.name.clone(),
            condition: m.maneuver.condition,
            axis: m.maneuver.axis,
            shape: m.maneuver.shape,
            primary: c.channel,
            theil: c.theil_after,
            rms: c.rms_after,
            rms_over_noise: flown
                .outputs
                .iter()
                .position(|o| *o == c.channel)
                .map_or(f64::NAN, |oi| c.rms_after / noise[oi]),
            part60_passed: m.part60.iter().filter(|p| p.pass).count(),
            part60_checks: m.part60.len(),
            whiteness: c.whiteness,
            unflown: None,
        });
    }
    for (k, why) in unflown {
        let m = &selected[k];
        out.push(ManeuverValidation {
            name: m.name.clone(),
            condition: m.condition,
            axis: m.axis,
            shape: m.shape,
            primary: defining_output(m.axis),
            theil: f64::NAN,
            rms: f64::NAN,
            rms_over_noise: f64::NAN,
            part60_passed: 0,
            part60_checks: 0,
            whiteness: Whiteness { lag1: f64::NAN, fraction_outside: f64::NAN, lags: 0, white: false },
            unflown: Some(why),
        });
    }
    // (in the record's order)
    out.sort_by_key(|v| selected.iter().position(|m| m.name == v.name).unwrap_or(usize::MAX));
    let loading = set.loading().unwrap_or((f64::NAN, f64::NAN));
    Ok(Validation {
        record: record.source.clone(),
        set: set.origin().to_string(),
        maneuvers: out,
        flown,
        loading,
        warnings,
    })
}

/// A held-out maneuver's error counts as much larger than the fitted ones' when
/// the mean Theil coefficient of the held-out primary outputs exceeds the
/// fitted ones' by this factor.
pub const HOLDOUT_RATIO: f64 = 2.0;

/// Cross-validation in the fit (`fit --holdout SHAPE`): the fit made without
/// the maneuvers of one shape, and the fitted set validated on them.
#[derive(Debug, Clone)]
pub struct Holdout<S = Coefficients> {
    pub shape: Shape,
    pub validation: Validation<S>,
    /// The fitted maneuvers' mean Theil coefficient of their primary outputs,
    /// and how many of them have white residuals, of how many.
    pub fitted_mean_theil: f64,
    pub fitted_white: usize,
    pub fitted: usize,
}

impl<S> Holdout<S> {
    /// The holdout of `fit` (made without the `shape` maneuvers) by their
    /// `validation`.
    pub fn of(fit: &FitResult<S>, shape: Shape, validation: Validation<S>) -> Self {
        let primary: Vec<&crate::fit::result::ChannelMetrics> = fit
            .maneuvers
            .iter()
            .filter_map(|m| m.channels.iter().find(|c| c.channel == defining_output(m.maneuver.axis)))
            .collect();
        let theils: Vec<f64> = primary.iter().map(|c| c.theil_after).filter(|t| t.is_finite()).collect();
        let fitted_mean_theil =
            if theils.is_empty() { f64::NAN } else { theils.iter().sum::<f64>() / theils.len() as f64 };
        Self {
            shape,
            fitted_white: primary.iter().filter(|c| c.whiteness.white).count(),
            fitted: primary.len(),
            fitted_mean_theil,
            validation,
        }
    }

    /// The held-out mean Theil coefficient over the fitted one.
    pub fn ratio(&self) -> f64 {
        self.validation.mean_theil() / self.fitted_mean_theil
    }

    /// What the holdout says of the model's structure, in plain words: where
    /// the held-out error is much larger than the fitted one, or the residuals
    /// stay colored, the structure, not noise, limits the match.
    pub fn findings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let shape = self.shape.name();
        if self.ratio() > HOLDOUT_RATIO {
            out.push(format!(
                "the held-out {shape} maneuvers' error is {:.1} times the fitted maneuvers' (mean Theil {:.3} against \
                 {:.3}): the fit does not carry over to inputs it did not see; the model structure, not noise, limits \
                 the match",
                self.ratio(),
                self.validation.mean_theil(),
                self.fitted_mean_theil
            ));
        }
        let held = &self.validation.maneuvers;
        let unflown = held.iter().filter(|m| m.unflown.is_some()).count();
        if unflown > 0 {
            out.push(format!(
                "the fitted set cannot fly {unflown} of the {} held-out {shape} maneuvers (its trim or its flight \
                 fails): what the fit left to maneuvers it did not see is out of the model's flying range there",
                held.len()
            ));
        }
        let colored = held.iter().filter(|m| m.whiteness.lag1.is_finite() && !m.whiteness.white).count();
        if colored * 2 > held.len() {
            out.push(format!(
                "the residuals of {colored} of {} held-out {shape} maneuvers stay colored: what the fitted model \
                 leaves unexplained is not noise but a response its structure (or a coefficient it holds) does not \
                 reproduce, or turbulence",
                held.len()
            ));
        }
        out
    }
}
