//! Running a time-domain fit: the maneuvers a spec selects, the starting set
//! at the record's loading ([`setup`]), and the fit itself ([`run`],
//! [`run_warm`], [`run_both`]), one generic run over the estimators
//! ([`Estimator`]).

use nalgebra::DVector;
use rayon::prelude::*;

use super::conditions;
use super::error::FitError;
use super::estimator::{Estimator, Iterated};
use super::filter::FilterErrorProblem;
use super::input_noise::InputNoiseProblem;
use super::joint::{JointProblem, Sweeps};
use super::params::{Param, ParamKind};
use super::problem::OutputErrorProblem;
use super::result::{self, FitResult};
use super::spec::{Domain, FitSpec, Method, Weights};
use super::stats;
use super::summary::MethodSummary;
use crate::coeffs::Coefficients;
use crate::dynamics::maneuver::Window;
use crate::freq::model::SweepModel;
use crate::lsq::jacobian::Difference;
use crate::lsq::noise::NoiseModel;
use crate::lsq::observe::FitObserver;
use crate::lsq::profile::{Profile, Stopwatch};
use crate::lsq::significance;
use crate::record::FlightRecord;
use crate::record::maneuver::{Condition, Maneuver};
use crate::system::Model;

/// The maneuvers of a record that the spec selects for a time-domain fit.
/// Frequency sweeps are not among them: a minute of an unstable hover flown open
/// loop through a model diverges long before its end, so a sweep is judged by
/// its frequency responses (`uh1h-fit freq`), not its time history.
pub fn select<'a>(maneuvers: &'a [Maneuver], spec: &FitSpec) -> Vec<&'a Maneuver> {
    let s = &spec.maneuvers;
    maneuvers
        .iter()
        .filter(|m| m.shape != crate::record::maneuver::Shape::Sweep)
        .filter(|m| s.include.is_empty() || s.include.iter().any(|p| super::spec::glob(p, &m.name)))
        .filter(|m| !s.exclude.iter().any(|p| super::spec::glob(p, &m.name)))
        .filter(|m| s.conditions.is_empty() || s.conditions.contains(&m.condition))
        .collect()
}

/// The maneuvers a fit of `record` by `spec` takes, with their windows' first and
/// last sample times, s (those whose window is too short are left out, as the
/// fit would refuse them).
pub fn windows(record: &FlightRecord, maneuvers: &[Maneuver], spec: &FitSpec) -> Vec<(Maneuver, f64, f64)> {
    select(maneuvers, spec)
        .into_iter()
        .filter_map(|m| {
            let (t0, t1) = Window::of(record, m, spec.window_span()).ok()?.span_s(record);
            Some((m.clone(), t0, t1))
        })
        .collect()
}

/// The spec with some free coefficients fixed at their starting values.
fn without(spec: &FitSpec, fixed: &[String]) -> FitSpec {
    let mut s = spec.clone();
    s.free.retain(|f| !fixed.contains(&f.name));
    s
}

/// What a fit of a record starts from: its spec, its starting set at the
/// record's loading, and the maneuvers found in it (with what detection had to
/// say).
#[derive(Debug, Clone)]
pub struct Setup {
    pub spec: FitSpec,
    pub base: Coefficients,
    pub detection: crate::record::maneuver::Detection,
}

/// The [`Setup`] of a fit of `record`: the spec at `spec` (else the default),
/// the set at `coeffs` (else the report's baseline) with the gross weight and
/// c.g. `weight_lb`, `cg_station_in` (else the record's metadata, else the
/// set's), and its maneuvers; an error when it holds none.
pub fn setup(
    record: &FlightRecord,
    spec: Option<&std::path::Path>,
    coeffs: Option<&std::path::Path>,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
) -> Result<Setup, FitError> {
    let spec = match spec {
        Some(p) => FitSpec::load(p)?,
        None => FitSpec::default_spec()?,
    };
    let base = match coeffs {
        Some(p) => Coefficients::load(p)?,
        None => Coefficients::baseline()?,
    };
    let base = crate::coeffs::loading::with_loading(
        &base,
        weight_lb.or(record.metadata.gross_weight_lb),
        cg_station_in.or(record.metadata.cg_station_in),
    )?;
    let detection = crate::record::maneuver::detect_all(record);
    if detection.maneuvers.is_empty() {
        return Err(FitError::NoManeuversFound { record: record.source.clone() });
    }
    Ok(Setup { spec, base, detection })
}

/// Run the fit of `model` to `record` from the set `base`: output error, or
/// the filter-error method where the spec asks for it.
pub fn run<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    base: &M::Set,
    spec: &FitSpec,
    observers: Vec<Box<dyn FitObserver>>,
) -> Result<FitResult<M::Set>, FitError> {
    run_warm(record, maneuvers, model, base, spec, observers, &[])
}

/// Start parameters at the values of `warm` (by label), inside their bounds.
pub fn apply_warm<M: Model>(problem: &mut OutputErrorProblem<M>, warm: &[(String, f64)]) {
    for p in problem.params.iter_mut() {
        if let Some((_, v)) = warm.iter().find(|(l, _)| *l == p.label)
            && v.is_finite()
        {
            p.initial = v.clamp(p.lower, p.upper);
        }
    }
}

/// [`run`], with the parameters named in `warm` (by label: nuisance parameters
/// of a fit of the same record, say) starting at the values given there: a fit
/// that extends another starts where that one ended.
pub fn run_warm<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    base: &M::Set,
    spec: &FitSpec,
    observers: Vec<Box<dyn FitObserver>>,
    warm: &[(String, f64)],
) -> Result<FitResult<M::Set>, FitError> {
    if spec.options.domain != Domain::Time {
        return Err(FitError::Refused {
            what: "time-domain fit".into(),
            detail: format!(
                "the spec {} asks for `domain = \"{}\"`, which this fit does not take (`uh1h-fit fit --domain` does)",
                spec.origin,
                spec.options.domain.name()
            ),
        });
    }
    let selected: Vec<Maneuver> = select(maneuvers, spec).into_iter().cloned().collect();
    let base = &spec.structured_start(base)?;
    let time = |s: &FitSpec| OutputErrorProblem::new(record, &selected, model.clone(), base.clone(), s);
    match spec.options.method {
        Method::InputNoise => run_estimator(record, base, spec, observers, warm, |s: &FitSpec| {
            Ok(InputNoiseProblem::new(time(s)?, record))
        }),
        Method::OutputError => run_estimator(record, base, spec, observers, warm, time),
        Method::FilterError => {
            run_estimator(record, base, spec, observers, warm, |s: &FitSpec| FilterErrorProblem::new(time(s)?))
        }
    }
}

/// The fit of `record` in both domains ([`super::joint`]): its maneuvers' time
/// histories and the on-axis frequency responses of the sweeps in `sweeps`, in
/// one cost.
// Arguments: `run`'s inputs (record, maneuvers, model, start, spec, observers) and the sweeps; one struct of the fit's inputs across `run`, `run_both`, the searches and the score test is the better shape, not yet made.
#[allow(clippy::too_many_arguments)]
pub fn run_both<M: SweepModel>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    base: &M::Set,
    spec: &FitSpec,
    observers: Vec<Box<dyn FitObserver>>,
    sweeps: &Sweeps<M>,
) -> Result<FitResult<M::Set>, FitError> {
    let selected: Vec<Maneuver> = select(maneuvers, spec).into_iter().cloned().collect();
    let base = &spec.structured_start(base)?;
    let joint = |s: &FitSpec| {
        JointProblem::new(OutputErrorProblem::new(record, &selected, model.clone(), base.clone(), s)?, sweeps)
    };
    run_estimator(record, base, spec, observers, &[], joint)
}

/// The fit of `record` by the estimator that `build` makes of a spec: the
/// screening of what the record can see (and the spec's coefficients it cannot,
/// fixed), the iterations, the statistics and the result.
fn run_estimator<E: Estimator>(
    record: &FlightRecord,
    base: &<E::Model as Model>::Set,
    spec: &FitSpec,
    observers: Vec<Box<dyn FitObserver>>,
    warm: &[(String, f64)],
    build: impl Fn(&FitSpec) -> Result<E, FitError>,
) -> Result<FitResult<<E::Model as Model>::Set>, FitError> {
    spec.check_start(base)?;
    let started = std::time::Instant::now();
    let mut profile = Profile::new();
    let sims = |p: &E| p.simulations();

    // Before the fit: what can the record see?
    let watch = Stopwatch::start(0);
    let mut full = build(spec)?;
    apply_warm(full.output_error_mut(), warm);
    let theta0 = full.output_error().initial();
    let r0 = full.residuals(&theta0)?;
    // Weights from the record's own noise: the baseline's residuals hold its error
    // (up to a hundred times the noise), and would hide what the data can see.
    let sigma = full.probe_sigma(&r0);
    let probe = NoiseModel::from_record_noise(full.row_channels(), &sigma, &r0);
    // Forward differences suffice to see what the record cannot see.
    let j0 = full.sensitivities(&theta0, Difference::Forward)?;
    let before = stats::screen(full.output_error(), &theta0, &j0, &r0, &probe);
    let limit = spec.options.insensitivity_limit_percent;
    // (label, insensitivity %) of each coefficient (or scheduled point) the record
    // cannot see, and the coefficients they belong to.
    let mut insensitive = Vec::new();
    let mut blind: Vec<String> = Vec::new();
    for (i, p) in full.output_error().params.iter().enumerate() {
        if let ParamKind::Coefficient { name, .. } = &p.kind {
            let pct = 100.0 * before.insensitivity[i] / p.initial.abs().max(p.scale);
            if pct > limit {
                insensitive.push((p.label.clone(), pct));
                if !blind.contains(name) {
                    blind.push(name.clone());
                }
            }
        }
    }
    // A scheduled coefficient that one of its conditions cannot see is fixed whole.
    let dropped: Vec<String> = if spec.options.drop_insensitive { blind } else { Vec::new() };
    let fit_spec = without(spec, &dropped);
    let screening_sims = sims(&full);
    // The screening's sensitivities at the start are the first iteration's.
    let (problem, j_start) = if dropped.is_empty() {
        (full, Some(j0))
    } else {
        let mut p = build(&fit_spec)?;
        apply_warm(p.output_error_mut(), warm);
        let j = p.reuse_jacobian(&j0, &full);
        (p, j)
    };
    let (wall, cpu, _) = watch.stop(0);
    profile.add("screening", (wall, cpu, screening_sims));
    let before_directions = before.directions.clone();

    // The fit.
    let ml = spec.options.weights == Weights::Ml;
    let outputs = &problem.output_error().outputs;
    let weights: Vec<f64> = if ml {
        vec![1.0; outputs.len()]
    } else {
        // 1/record unit to 1/model unit: a residual of e model units is e·k record units.
        outputs.iter().map(|c| spec.weights.get(c).copied().unwrap_or(1.0) * c.record_per_model()).collect()
    };
    let theta_start = problem.output_error().initial();
    let noise = problem.noise_model(weights, ml);
    let (problem, iterated) = problem.iterate(spec, &theta_start, noise, j_start, observers)?;
    profile.extend(&iterated.profile);
    crate::interrupt::check()?;
    finish(
        record,
        spec,
        base,
        &problem,
        Start { theta: theta_start, started, before_directions, insensitive, dropped },
        iterated,
        profile,
    )
}

/// What a fit started from: its parameters, the clock, and what the screening
/// found.
struct Start {
    theta: DVector<f64>,
    started: std::time::Instant,
    before_directions: Vec<stats::Direction>,
    insensitive: Vec<(String, f64)>,
    dropped: Vec<String>,
}

/// After the iterations: statistics, predictions, the result.
fn finish<E: Estimator>(
    record: &FlightRecord,
    spec: &FitSpec,
    base: &<E::Model as Model>::Set,
    problem: &E,
    start: Start,
    iterated: Iterated,
    mut profile: Profile,
) -> Result<FitResult<<E::Model as Model>::Set>, FitError> {
    let sims = |p: &E| p.simulations();
    let Iterated { theta, outcome, iterations, noise, history, .. } = iterated;
    let oe = problem.output_error();
    let theta_start = &start.theta;
    // After the fit: statistics at the estimate, with the final weights, from
    // fresh sensitivities.
    let watch = Stopwatch::start(sims(problem));
    let y_fit = problem.predict_all(&theta)?;
    let r = problem.residuals_of(&y_fit, &theta)?;
    let j = problem.statistics_jacobian(&theta)?;
    let w = noise.row_weights();
    let (wall, cpu, n) = watch.stop(sims(problem));
    // (the inputs' noise flown through the model, a phase of its own)
    let noise_watch = Stopwatch::start(sims(problem));
    let inputs = problem.input_noise_scores(&theta, &j, &w)?;
    if inputs.is_some() {
        profile.add("input noise", noise_watch.stop(sims(problem)));
    }
    let watch = Stopwatch::start(sims(problem));
    let after = stats::analyze(oe, &theta, &j, &r, &noise, problem.extra_scores(&j, &w, &r), inputs.as_ref());
    let split = conditions::split(oe, &theta, &j, &r, &w, &after);
    // (a diagnostic: an output whose change cannot be computed gets no moves,
    // and the fit stands)
    let changes: Vec<Option<DVector<f64>>> =
        (0..oe.outputs.len()).map(|oi| problem.scale_residual_change(&theta, &y_fit, oi).ok()).collect();
    let scale_effects = super::scale_effect::scale_effects(oe, &j, &w, &changes, &after);
    let likelihood = likelihood_of(oe, &r);
    let (wall2, cpu2, n2) = watch.stop(sims(problem));
    profile.add("statistics", (wall + wall2, cpu + cpu2, n + n2));
    let watch = Stopwatch::start(sims(problem));
    let y_start = problem.predict_all(theta_start)?;
    let poses: Vec<Vec<[f64; 6]>> =
        (0..oe.maneuvers.len()).into_par_iter().map(|m| problem.poses(&theta, m)).collect::<Result<_, _>>()?;
    let r_start = problem.residuals_of(&y_start, theta_start)?;
    let summary = problem.summary(theta_start, &theta, &r, &noise, &after.std_error)?;
    let cost_before = noise.cost(&r_start);
    let cost_after = noise.cost(&r);
    let fitted = oe.coefficients_at(&theta)?;
    let fitted = result::with_derived(fitted, spec);
    // (the poses' flights are simulations too, not counted by the problem)
    let (wall, cpu, n) = watch.stop(sims(problem));
    profile.add("outputs", (wall, cpu, n + poses.len() as u64));
    let seconds = start.started.elapsed().as_secs_f64();
    let simulations = profile.simulations();
    let mut result = result::build(result::Inputs {
        problem: oe,
        spec,
        base,
        theta_start,
        theta: &theta,
        stats: &after,
        before_directions: start.before_directions,
        insensitive: start.insensitive,
        dropped: start.dropped,
        channel_weights: noise.channel_weights.clone(),
        y_start: &y_start,
        y_fit: &y_fit,
        poses,
        cost_before,
        cost_after,
        iterations,
        outcome,
        history,
        method: E::METHOD,
        domain: E::DOMAIN,
        fitted,
        record,
        seconds,
        simulations,
        profile,
        likelihood,
        split,
        scale_effects,
    });
    match summary {
        MethodSummary::OutputError => {}
        MethodSummary::FilterError(f) => result.filter = Some(f),
        MethodSummary::Joint(f) => result.frequency = Some(f),
        MethodSummary::InputNoise(s) => result.input_noise = Some(s),
    }
    Ok(result)
}

/// The concentrated likelihood of residuals `r` of `problem`, in all and per
/// condition.
pub fn likelihood_of<M: Model>(problem: &OutputErrorProblem<M>, r: &DVector<f64>) -> result::Likelihood {
    // (the data rows only: priors and frequency rows are not measurements)
    let rows = problem.row_channels();
    let n = problem.n_data_rows;
    let nll = significance::concentrated_nll(&rows[..n], &r.as_slice()[..n]);
    let mut by_condition: Vec<(Condition, f64, usize)> = Vec::new();
    for md in &problem.maneuvers {
        let c = md.maneuver.condition;
        if by_condition.iter().any(|x| x.0 == c) {
            continue;
        }
        let mut sub_rows = Vec::new();
        let mut sub_r = Vec::new();
        for b in problem.blocks.iter().filter(|b| problem.maneuvers[b.maneuver].maneuver.condition == c) {
            for i in 0..b.samples.len() {
                sub_rows.push(Some(b.output));
                sub_r.push(r[b.first_row + i]);
            }
        }
        by_condition.push((c, significance::concentrated_nll(&sub_rows, &sub_r), sub_r.len()));
    }
    result::Likelihood { nll, n_rows: problem.n_data_rows, by_condition }
}

/// A parameter vector's coefficient values by name (for observers).
pub fn coefficient_values(problem_params: &[Param], theta: &DVector<f64>) -> Vec<(String, f64)> {
    problem_params
        .iter()
        .zip(theta.iter())
        .filter_map(|(p, v)| match &p.kind {
            ParamKind::Coefficient { .. } => Some((p.label.clone(), *v)),
            _ => None,
        })
        .collect()
}
