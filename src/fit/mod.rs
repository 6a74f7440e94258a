//! The fit: output-error estimation of model coefficients over all maneuvers of a
//! record at once (hover and forward flight share one set of coefficients).
//!
//! [`run`] prepares the [`problem::OutputErrorProblem`], looks for coefficients the
//! record cannot see (and by default fixes them), runs the bounded
//! Levenberg-Marquardt [`solver::BoundedLm`] through argmin's executor (so that
//! progress reaches every observer), and computes the [`stats`] and the per
//! maneuver and channel metrics of the [`FitResult`].

pub mod both;
pub mod conditions;
pub mod filter;
pub mod maneuver_data;
pub mod noise;
pub mod observe;
pub mod params;
pub mod pareto;
pub mod part60;
pub mod problem;
pub mod profile;
pub mod result;
pub mod schedule_search;
pub mod sensitivity;
pub mod significance;
pub mod solver;
pub mod spec;
pub mod stats;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Executor, State};
use nalgebra::DVector;
use rayon::prelude::*;
use thiserror::Error;

use crate::coeffs::{CoeffError, Coefficients};
use crate::dynamics::sim::SimError;
use crate::dynamics::trim::TrimError;
use crate::model::ModelError;
use crate::record::FlightRecord;
use crate::record::maneuver::{Condition, Maneuver};
pub use noise::NoiseModel;
pub use params::{Param, ParamKind};
pub use problem::OutputErrorProblem;
pub use result::{FitResult, ParamStatus};
pub use sensitivity::Difference;
pub use solver::{BoundedLm, LeastSquaresProblem, LmState, Outcome};
pub use spec::{FitSpec, SpecError};

/// Errors of a fit.  A fit that fails leaves nothing written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FitError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Coefficient(#[from] CoeffError),
    #[error(
        "no maneuver of {record} is selected for the fit (a time-domain fit takes steps, doublets, 3-2-1-1s and \
         other pulses; frequency sweeps are analysed by `uh1h-fit freq`)"
    )]
    NoManeuvers { record: String },
    #[error(
        "{record}: a trade-off front needs hover and forward-flight maneuvers; the fit's maneuvers are {found} only"
    )]
    OneCondition { record: String, found: String },
    #[error("no maneuvers found in {record} (see `uh1h-fit inspect`)")]
    NoManeuversFound { record: String },
    #[error("applying the record's loading")]
    Loading(#[from] crate::coeffs::loading::LoadingError),
    #[error("none of the fit's outputs ({outputs}) is in {record}")]
    NoOutputs { outputs: String, record: String },
    #[error("maneuver `{name}`: {detail}")]
    Maneuver { name: String, detail: String },
    /// A combination of options or inputs this fit does not take.
    #[error("{what}: {detail}")]
    Refused { what: String, detail: String },
    #[error("maneuver `{maneuver}`: the model cannot be trimmed at its condition")]
    Trim {
        maneuver: String,
        #[source]
        source: TrimError,
    },
    #[error("maneuver `{maneuver}`: the simulation failed")]
    Simulation {
        maneuver: String,
        #[source]
        source: SimError,
    },
    #[error("the model cannot be built")]
    Model(#[source] ModelError),
    #[error("the fit failed")]
    Solver(#[source] Box<dyn std::error::Error + Send + Sync>),
    #[error(transparent)]
    Interrupted(#[from] crate::interrupt::Interrupted),
}

/// Stops the fit between iterations once SIGINT or SIGTERM has arrived.
struct StopOnSignal;

impl Observe<LmState> for StopOnSignal {
    fn observe_iter(&mut self, _state: &LmState, _kv: &argmin::core::KV) -> Result<(), argmin::core::Error> {
        crate::interrupt::check().map_err(|i| FitError::Interrupted(i).into())
    }
}

/// Lets argmin hold a boxed observer.
impl Observe<LmState> for Box<dyn observe::FitObserver> {
    fn observe_init(&mut self, name: &str, state: &LmState, kv: &argmin::core::KV) -> Result<(), argmin::core::Error> {
        (**self).observe_init(name, state, kv)
    }
    fn observe_iter(&mut self, state: &LmState, kv: &argmin::core::KV) -> Result<(), argmin::core::Error> {
        (**self).observe_iter(state, kv)
    }
    fn observe_final(&mut self, state: &LmState) -> Result<(), argmin::core::Error> {
        (**self).observe_final(state)
    }
}

/// Run `solver` on `problem` from `theta` for at most `max_iters` iterations,
/// stopping on a signal: the last iterate, how the run ended, the iterations.
pub(crate) fn solve_with<P: LeastSquaresProblem<Error = FitError>>(
    problem: P,
    solver: BoundedLm,
    theta: &nalgebra::DVector<f64>,
    max_iters: u64,
) -> Result<(nalgebra::DVector<f64>, Outcome, u64), FitError> {
    let (theta, outcome, iterations, _) =
        solve_with_profile(problem, solver, theta, max_iters, &mut profile::Profile::new())?;
    Ok((theta, outcome, iterations))
}

/// [`solve_with`], the solver's profile added to `profile`.
pub(crate) fn solve_with_profile<P: LeastSquaresProblem<Error = FitError>>(
    problem: P,
    solver: BoundedLm,
    theta: &nalgebra::DVector<f64>,
    max_iters: u64,
    profile: &mut profile::Profile,
) -> Result<(nalgebra::DVector<f64>, Outcome, u64, Option<sensitivity::BlockJacobian>), FitError> {
    let res = Executor::new(problem, solver)
        .configure(|s: LmState| s.param(theta.clone()).max_iters(max_iters))
        .add_observer(StopOnSignal, ObserverMode::Always)
        .run()
        .map_err(|e| match e.downcast::<FitError>() {
            Ok(fe) => fe,
            Err(e) => FitError::Solver(e.into()),
        })?;
    let iterations = res.state().get_iter();
    let theta = res.state().get_param().cloned().unwrap_or_else(|| theta.clone());
    profile.extend(&res.solver().profile);
    // (the sensitivities the run ended with, where they describe its last iterate)
    let carried = res.solver().carried().filter(|(_, at)| **at == theta).map(|(j, _)| j.clone());
    Ok((theta, res.solver().outcome(), iterations, carried))
}

/// The maneuvers of a record that the spec selects for a time-domain fit.
/// Frequency sweeps are not among them: a minute of an unstable hover flown open
/// loop through a model diverges long before its end, so a sweep is judged by
/// its frequency responses (`uh1h-fit freq`), not its time history.
pub fn select<'a>(maneuvers: &'a [Maneuver], spec: &FitSpec) -> Vec<&'a Maneuver> {
    let s = &spec.maneuvers;
    maneuvers
        .iter()
        .filter(|m| m.shape != crate::record::maneuver::Shape::Sweep)
        .filter(|m| s.include.is_empty() || s.include.iter().any(|p| spec::glob(p, &m.name)))
        .filter(|m| !s.exclude.iter().any(|p| spec::glob(p, &m.name)))
        .filter(|m| s.conditions.is_empty() || s.conditions.iter().any(|c| Condition::parse(c) == Some(m.condition)))
        .collect()
}

/// The maneuvers a fit of `record` by `spec` takes, with their windows' first and
/// last sample times, s (those whose window is too short are left out, as the
/// fit would refuse them).
pub fn windows(record: &FlightRecord, maneuvers: &[Maneuver], spec: &FitSpec) -> Vec<(Maneuver, f64, f64)> {
    select(maneuvers, spec)
        .into_iter()
        .filter_map(|m| {
            let (t0, t1) = maneuver_data::Window::of(record, m, spec).ok()?.span_s(record);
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

/// Run the fit of `record` from the coefficient set `base`.
pub fn run(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    base: &Coefficients,
    spec: &FitSpec,
    observers: Vec<Box<dyn observe::FitObserver>>,
) -> Result<FitResult, FitError> {
    run_warm(record, maneuvers, base, spec, observers, &[])
}

/// Start parameters at the values of `warm` (by label), inside their bounds.
fn apply_warm(problem: &mut OutputErrorProblem, warm: &[(String, f64)]) {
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
pub fn run_warm(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    base: &Coefficients,
    spec: &FitSpec,
    observers: Vec<Box<dyn observe::FitObserver>>,
    warm: &[(String, f64)],
) -> Result<FitResult, FitError> {
    if spec.options.domain != spec::Domain::Time {
        return Err(FitError::Refused {
            what: "time-domain fit".into(),
            detail: format!(
                "the spec {} asks for `domain = \"{}\"`, which this fit does not take (`uh1h-fit fit --domain` does)",
                spec.origin,
                spec.options.domain.name()
            ),
        });
    }
    run_inner(record, maneuvers, base, spec, observers, warm, None)
}

/// The fit of `record` in both domains ([`both`]): its maneuvers' time histories
/// and the on-axis frequency responses of the sweeps in `sweeps`, in one cost.
pub fn run_both(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    base: &Coefficients,
    spec: &FitSpec,
    observers: Vec<Box<dyn observe::FitObserver>>,
    sweeps: &both::Sweeps,
) -> Result<FitResult, FitError> {
    run_inner(record, maneuvers, base, spec, observers, &[], Some(sweeps))
}

fn run_inner(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    base: &Coefficients,
    spec: &FitSpec,
    mut observers: Vec<Box<dyn observe::FitObserver>>,
    warm: &[(String, f64)],
    sweeps: Option<&both::Sweeps>,
) -> Result<FitResult, FitError> {
    spec.check_start(base)?;
    if spec.options.method == spec::Method::FilterError && spec.options.weights != spec::Weights::Ml {
        return Err(FitError::Refused {
            what: "the filter-error method".into(),
            detail: format!(
                "estimates the innovations' covariance, which is its weights; the spec {} fixes them \
                 (`weights = \"fixed\"`)",
                spec.origin
            ),
        });
    }
    if sweeps.is_some() && spec.options.method == spec::Method::FilterError {
        return Err(FitError::Refused {
            what: "fit in both domains".into(),
            detail: format!(
                "is an output-error fit; the filter-error method (asked for by {} or --method) does not take \
                 frequency responses",
                spec.origin
            ),
        });
    }
    let with_sweeps = |p: OutputErrorProblem| match sweeps {
        Some(s) => p.with_sweeps(s),
        None => Ok(p),
    };
    let selected: Vec<Maneuver> = select(maneuvers, spec).into_iter().cloned().collect();
    let started = std::time::Instant::now();

    let mut profile = profile::Profile::new();
    let sims = |p: &OutputErrorProblem| p.simulations.load(std::sync::atomic::Ordering::Relaxed);

    // Before the fit: what can the record see?
    let watch = profile::Stopwatch::start(0);
    let mut full = with_sweeps(OutputErrorProblem::new(record, &selected, base.clone(), spec)?)?;
    apply_warm(&mut full, warm);
    let theta0 = full.initial();
    let r0 = full.residuals(&theta0)?;
    // Weights from the record's own noise: the baseline's residuals hold its error
    // (up to a hundred times the noise), and would hide what the data can see.
    // (The frequency rows have no noise of their own apart from the model's
    // error: their RMS at the start, with their share's factor.)
    let mut sigma = full.noise_sigma.clone();
    if let Some(f) = &full.frequency {
        let rf = r0.rows(full.frequency_first_row(), f.n_rows());
        sigma.push((rf.norm_squared() / rf.len().max(1) as f64).sqrt() / f.emphasis);
    }
    let probe = NoiseModel::from_record_noise(full.row_channels(), &sigma, &r0);
    // Forward differences suffice to see what the record cannot see.
    let j0 = full.jacobian_with(&theta0, Difference::Forward)?;
    let before = stats::screen(&full, &theta0, &j0, &r0, &probe);
    let limit = spec.options.insensitivity_limit_percent;
    // (label, insensitivity %) of each coefficient (or scheduled point) the record
    // cannot see, and the coefficients they belong to.
    let mut insensitive = Vec::new();
    let mut blind: Vec<String> = Vec::new();
    for (i, p) in full.params.iter().enumerate() {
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
        let mut p = with_sweeps(OutputErrorProblem::new(record, &selected, base.clone(), &fit_spec)?)?;
        apply_warm(&mut p, warm);
        let j = p.reuse_jacobian(&j0, &full);
        (p, j)
    };
    let (wall, cpu, _) = watch.stop(0);
    profile.add("screening", (wall, cpu, screening_sims));
    let before_directions = before.directions.clone();

    // The fit.
    let ml = spec.options.weights == spec::Weights::Ml;
    let weights: Vec<f64> = if ml {
        vec![1.0; problem.outputs.len()]
    } else {
        // 1/record unit to 1/model unit: a residual of e model units is e·k record units.
        problem.outputs.iter().map(|c| spec.weights.get(c).copied().unwrap_or(1.0) * c.record_per_model()).collect()
    };
    let theta_start = problem.initial();
    let mut noise = NoiseModel::new(problem.row_channels(), weights, ml);
    if let (Some(c), Some(f)) = (problem.frequency_channel(), &problem.frequency) {
        let mut w = noise.channel_weights.clone();
        w.push(1.0);
        noise = NoiseModel::new(problem.row_channels(), w, ml).with_emphasis(c, f.emphasis);
    }
    if problem.filter.is_some() {
        // The filter-error method: its own relaxation of R and the iterations
        // (see `filter`).
        crate::interrupt::check()?;
        let rx = filter::relax(&problem, &theta_start, filter::ITERATION_FACTOR * spec.options.max_iterations)?;
        profile.extend(&rx.profile);
        crate::interrupt::check()?;
        let finish = Finish {
            theta: rx.theta.clone(),
            outcome: rx.outcome,
            iterations: rx.iterations,
            noise: rx.noise.clone(),
            history: Vec::new(),
            relaxed: Some(rx),
        };
        return finish_fit(
            record,
            spec,
            base,
            problem,
            theta_start,
            finish,
            profile,
            started,
            before_directions,
            insensitive,
            dropped,
        );
    }
    let mut solver = BoundedLm::new(&problem, noise);
    if let Some(j) = j_start {
        solver = solver.with_jacobian(j, theta_start.clone());
    }
    let history = observe::History::default();
    let infos: Vec<observe::ParamInfo> = problem
        .params
        .iter()
        .map(|p| observe::ParamInfo {
            label: p.label.clone(),
            unit: p.unit.clone(),
            coefficient: p.kind.is_coefficient(),
            start: p.initial,
        })
        .collect();
    for o in observers.iter_mut() {
        o.parameters(&infos);
    }
    crate::interrupt::check()?;
    let mut exec = Executor::new(problem, solver)
        .configure(|s| s.param(theta_start.clone()).max_iters(spec.options.max_iterations).counting(true))
        .add_observer(StopOnSignal, ObserverMode::Always)
        .add_observer(history.clone(), ObserverMode::Always);
    for o in observers {
        exec = exec.add_observer(o, ObserverMode::Always);
    }
    let res = exec.run().map_err(|e| match e.downcast::<FitError>() {
        Ok(fe) => fe,
        Err(e) => FitError::Solver(e.into()),
    })?;
    let iterations = res.state().get_iter();
    // The last iterate: costs of different iterations carry different weights.
    let theta = res.state().get_param().cloned().unwrap_or_else(|| theta_start.clone());
    let solver = res.solver().clone();
    let outcome = solver.outcome();
    let problem = res.problem.problem.ok_or_else(|| FitError::Solver("the executor lost the problem".into()))?;

    profile.extend(&solver.profile);
    crate::interrupt::check()?;
    let finish =
        Finish { theta, outcome, iterations, noise: solver.noise.clone(), history: history.take(), relaxed: None };
    finish_fit(
        record,
        spec,
        base,
        problem,
        theta_start,
        finish,
        profile,
        started,
        before_directions,
        insensitive,
        dropped,
    )
}

/// How a fit's iterations ended.
struct Finish {
    theta: DVector<f64>,
    outcome: Outcome,
    iterations: u64,
    /// The final weights.
    noise: NoiseModel,
    history: Vec<observe::Iteration>,
    /// The filter-error method's relaxation.
    relaxed: Option<filter::Relaxed>,
}

/// After the iterations: statistics, predictions, the result.
#[allow(clippy::too_many_arguments)]
fn finish_fit(
    record: &FlightRecord,
    spec: &FitSpec,
    base: &Coefficients,
    problem: OutputErrorProblem,
    theta_start: DVector<f64>,
    finish: Finish,
    mut profile: profile::Profile,
    started: std::time::Instant,
    before_directions: Vec<stats::Direction>,
    insensitive: Vec<(String, f64)>,
    dropped: Vec<String>,
) -> Result<FitResult, FitError> {
    let sims = |p: &OutputErrorProblem| p.simulations.load(std::sync::atomic::Ordering::Relaxed);
    let Finish { theta, outcome, iterations, noise, history, relaxed } = finish;
    // After the fit: statistics at the estimate, with the final weights, from
    // fresh sensitivities.
    let watch = profile::Stopwatch::start(sims(&problem));
    let y_fit = problem.predict_all(&theta)?;
    let r = problem.residuals_of(&y_fit, &theta)?;
    let j = problem.jacobian(&theta)?;
    let after = stats::analyze(&problem, &theta, &j, &r, &noise);
    let split = conditions::split(&problem, &theta, &j, &r, &noise.row_weights(), &after);
    let likelihood = likelihood_of(&problem, &r);
    profile.add("statistics", watch.stop(sims(&problem)));
    let watch = profile::Stopwatch::start(sims(&problem));
    let y_start = problem.predict_all(&theta_start)?;
    // (a filter-error fit's model is corrected by its filter; flown open loop
    // through turbulence it may leave, and then has no path to draw)
    let trajectories: Vec<crate::dynamics::sim::Trajectory> = (0..problem.maneuvers.len())
        .into_par_iter()
        .map(|m| match problem.trajectory(&theta, m) {
            Err(_) if problem.filter.is_some() => Ok(Default::default()),
            t => t,
        })
        .collect::<Result<_, _>>()?;
    let r_start = problem.residuals_of(&y_start, &theta_start)?;
    let frequency = match &problem.frequency {
        Some(f) => {
            let mut rows = f.summary(&theta_start, &theta)?;
            // The share of the cost the frequency rows carry at the estimate,
            // with the final weights.
            let w = noise.row_weights();
            let part = |a: usize, b: usize| (a..b).map(|i| (w[i] * r[i]).powi(2)).sum::<f64>();
            rows.share_at_estimate = part(problem.frequency_first_row(), r.len()) / part(0, r.len());
            Some(rows)
        }
        None => None,
    };
    let cost_before = noise.cost(&r_start);
    let cost_after = noise.cost(&r);
    let fitted = problem.coefficients_at(&theta)?;
    let fitted = result::with_derived(fitted, spec);
    // Trajectories are simulations too (they are not counted by the problem).
    let (wall, cpu, n) = watch.stop(sims(&problem));
    profile.add("outputs", (wall, cpu, n + trajectories.len() as u64));
    let seconds = started.elapsed().as_secs_f64();
    let sims = profile.simulations();
    let mut result = result::build(result::Inputs {
        problem: &problem,
        spec,
        base,
        theta_start: &theta_start,
        theta: &theta,
        stats: &after,
        before_directions,
        insensitive,
        dropped,
        channel_weights: noise.channel_weights.clone(),
        y_start: &y_start,
        y_fit: &y_fit,
        trajectories: &trajectories,
        cost_before,
        cost_after,
        iterations,
        outcome,
        history,
        fitted,
        record,
        seconds,
        simulations: sims,
        profile,
        likelihood,
        split,
    });
    result.frequency = frequency;
    result.filter = relaxed.map(|rx| filter::summary(&problem, &rx, &result));
    Ok(result)
}

/// The concentrated likelihood of residuals `r` of `problem`, in all and per
/// condition.
pub fn likelihood_of(problem: &OutputErrorProblem, r: &DVector<f64>) -> result::Likelihood {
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
