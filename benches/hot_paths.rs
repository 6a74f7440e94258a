//! The hot paths, measured by criterion: the model's evaluation, a 12 s
//! maneuver, the trim, the fit's parts (a maneuver's simulation, one
//! sensitivity matrix), the filter-error method's filtered prediction and
//! gain, and the frequency responses of a sweep and of the linearised model.
//!
//! `cargo bench --profile dev --bench hot_paths` (the dev profile optimises
//! this crate, not its dependencies; plain `cargo bench` builds release).
//! docs/performance.md holds the figures and their targets.

mod support;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};

use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::dynamics::sim::{SimOptions, Step, StepInputs, simulate, simulate_outputs};
use uh1h_fit::dynamics::trim::{TrimRequest, trim};
use uh1h_fit::model::Uh1h;
use uh1h_fit::state::Axis;
use uh1h_fit::tm73254::{Tm73254, Uh1hSystem};

use support::{flightdata, read_checked};

/// A setup that fails is a broken benchmark, not a figure: stop with its error.
fn ready<T, E: std::fmt::Display>(r: Result<T, E>, what: &str) -> T {
    r.unwrap_or_else(|e| panic!("setting up {what}: {e}"))
}

/// One evaluation of the model, a 12 s maneuver at 0.01 s (the outputs alone
/// and the whole trajectory) at 60 kt and in hover, and the trim at 60 kt.
fn model(c: &mut Criterion) {
    let coeffs = ready(Coefficients::baseline(), "the baseline coefficients");
    let mut g = c.benchmark_group("model");
    for (label, req) in [("60 kt", TrimRequest::level(101.27)), ("hover", TrimRequest::hover())] {
        let model = ready(
            Uh1h::at_condition(&coeffs, req.airspeed_ft_s / uh1h_fit::record::channels::FT_S_PER_KT, 0.0),
            "the model",
        );
        let t = ready(trim(&model, &req), "the trim");
        let lambda = t.evaluation.main_rotor.lambda;
        let env = t.environment;
        let mut x = t.state;
        x.p_rad_s = 0.05;
        x.q_rad_s = -0.03;
        ready(model.evaluate(&x, &t.controls, &env, lambda), "the evaluation");
        g.bench_function(format!("evaluation, {label}"), |b| {
            b.iter(|| black_box(model.evaluate(black_box(&x), black_box(&t.controls), &env, black_box(lambda)).ok()));
        });
        let inputs = StepInputs::hold(t.controls).with_step(Step { axis: Axis::Lateral, amount_in: 1.0, t_s: 1.0 });
        let opts = SimOptions::default();
        let sys = Uh1hSystem::new(model.clone(), env);
        let x0 = t.state.to_array();
        let mut out = uh1h_fit::system::Rows::default();
        ready(simulate_outputs(&sys, &x0, lambda, &inputs, 0.0, 1200, &opts, &mut out), "the maneuver");
        g.bench_function(format!("12 s maneuver, outputs only, {label}"), |b| {
            b.iter(|| {
                black_box(simulate_outputs(&sys, black_box(&x0), lambda, &inputs, 0.0, 1200, &opts, &mut out).ok())
            });
        });
        ready(simulate(&sys, &x0, lambda, &inputs, 0.0, 1200, &opts), "the maneuver");
        g.bench_function(format!("12 s maneuver, full trajectory, {label}"), |b| {
            b.iter(|| black_box(simulate(&sys, black_box(&x0), lambda, &inputs, 0.0, 1200, &opts).ok()));
        });
    }
    let req = TrimRequest::level(101.27);
    let model = ready(Uh1h::at_condition(&coeffs, 60.0, 0.0), "the model");
    g.bench_function("trim at 60 kt", |b| b.iter(|| black_box(trim(&model, black_box(&req)).ok())));
    g.finish();
}

/// The default fit's parts on the sample record: the longest maneuver's
/// simulation with its trim (one thread), and one sensitivity matrix by
/// forward differences and by the variational equations (every thread).
fn fit_parts(c: &mut Criterion) {
    use uh1h_fit::fit::OutputErrorProblem;
    use uh1h_fit::lsq::Difference;
    let record = ready(read_checked(&flightdata("sample-flight.mcap")), "the sample record");
    let spec = ready(uh1h_fit::fit::FitSpec::default_spec(), "the default spec");
    let base = ready(
        uh1h_fit::coeffs::loading::with_loading(
            &ready(Coefficients::baseline(), "the baseline"),
            record.metadata.gross_weight_lb,
            record.metadata.cg_station_in,
        ),
        "the loading",
    );
    let maneuvers = uh1h_fit::record::maneuver::detect(&record);
    let selected: Vec<_> = uh1h_fit::fit::select(&maneuvers, &spec).into_iter().cloned().collect();
    let problem =
        ready(OutputErrorProblem::new(&record, &selected, Tm73254::for_record(&record), base, &spec), "the fit");
    let theta = problem.initial();
    let longest = (0..problem.maneuvers.len()).max_by_key(|&m| problem.maneuvers[m].n).unwrap_or(0);
    let model = ready(problem.model_for(&theta, longest), "the maneuver's model");
    let mut g = c.benchmark_group("fit");
    ready(problem.predict_maneuver(&model, &theta, longest), "the maneuver's prediction");
    g.bench_function(format!("maneuver simulation with its trim ({} samples)", problem.maneuvers[longest].n), |b| {
        b.iter(|| black_box(problem.predict_maneuver(&model, &theta, longest).is_ok()));
    });
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let threads = rayon::current_num_threads();
    ready(problem.jacobian_by_differences(&theta, Difference::Forward), "the sensitivities");
    g.bench_function(format!("sensitivity matrix, forward differences ({threads} threads)"), |b| {
        b.iter(|| black_box(problem.jacobian_by_differences(&theta, Difference::Forward).is_ok()));
    });
    ready(problem.jacobian_variational(&theta, Difference::Forward), "the sensitivities");
    g.bench_function(format!("sensitivity matrix, variational ({threads} threads)"), |b| {
        b.iter(|| black_box(problem.jacobian_variational(&theta, Difference::Forward).is_ok()));
    });
    g.finish();
}

/// The filter-error method on the turbulent record's longest maneuver: the
/// plain simulation, the filtered prediction with its gain kept, and the
/// steady-state gain alone (target: prediction and gain within twice the
/// plain simulation).
fn filter(c: &mut Criterion) {
    use uh1h_fit::fit::{FilterErrorProblem, OutputErrorProblem};
    let record = ready(read_checked(&flightdata("turbulent-flight.mcap")), "the turbulent record");
    let mut spec = ready(uh1h_fit::fit::FitSpec::default_spec(), "the default spec");
    spec.options.method = uh1h_fit::fit::spec::Method::FilterError;
    let setup = ready(uh1h_fit::fit::setup(&record, None, None, None, None), "the fit's setup");
    let selected: Vec<_> = uh1h_fit::fit::select(&setup.detection.maneuvers, &spec).into_iter().cloned().collect();
    let problem = ready(
        OutputErrorProblem::new(&record, &selected, Tm73254::for_record(&record), setup.base.clone(), &spec)
            .and_then(FilterErrorProblem::new),
        "the filter-error problem",
    );
    let oe = &problem.oe;
    let theta = oe.initial();
    let longest = (0..oe.maneuvers.len()).max_by_key(|&m| oe.maneuvers[m].n).unwrap_or(0);
    let model = ready(oe.model_for(&theta, longest), "the maneuver's model");
    let trim = ready(oe.trim_maneuver(&model, longest), "the maneuver's trim");
    // R at the record's own noise (any positive R gives the same work).
    let r: Vec<f64> = oe.noise_sigma.iter().map(|s| if s.is_finite() && *s > 0.0 { s * s } else { 1e-4 }).collect();
    let n = oe.maneuvers[longest].n;
    let mut g = c.benchmark_group("filter error");
    problem.set_filter_noise(&r, false);
    ready(problem.predict_trimmed(&model, &trim, &theta, longest), "the plain simulation");
    g.bench_function(format!("plain simulation of a maneuver ({n} samples)"), |b| {
        b.iter(|| black_box(problem.predict_trimmed(&model, &trim, &theta, longest).is_ok()));
    });
    problem.set_filter_noise(&r, true);
    ready(problem.predict_trimmed(&model, &trim, &theta, longest), "the filtered prediction");
    g.bench_function("the same, filtered (the gain kept)", |b| {
        b.iter(|| black_box(problem.predict_trimmed(&model, &trim, &theta, longest).is_ok()));
    });
    ready(problem.solve_gain(&model, &trim, &theta, longest), "the gain");
    g.bench_function("its steady-state gain (linearisation, Riccati by doubling)", |b| {
        b.iter(|| black_box(problem.solve_gain(&model, &trim, &theta, longest).is_ok()));
    });
    g.finish();
}

/// The frequency responses of the sweep record's first sweep (spectral
/// matrices of the four controls and its outputs over the composite windows,
/// the conditioned responses), and the linearised model's response at 100
/// frequencies.
fn frequency(c: &mut Criterion) {
    use uh1h_fit::freq::sweep;
    let path = flightdata("sweep-flight.mcap");
    let r = ready(uh1h_fit::ingest::read_file(&path, &uh1h_fit::ingest::IngestOptions::default()), "the sweep record");
    let setup = ready(uh1h_fit::fit::setup(&r, None, None, None, None), "the setup");
    let Some(m) = setup.detection.maneuvers.iter().find(|m| m.shape == uh1h_fit::record::maneuver::Shape::Sweep) else {
        panic!("{}: no frequency sweep to measure", path.display());
    };
    let data = ready(sweep::prepare(&r, m), "the sweep's data");
    let f = sweep::grid();
    let span_s = data.controls[0].len() as f64 * data.dt_s;
    let mut g = c.benchmark_group("frequency");
    g.bench_function(
        format!("responses of a {span_s:.0} s sweep ({} outputs, {} freq.)", data.outputs.len(), f.len()),
        |b| b.iter(|| black_box(sweep::flight_responses(&data, &f))),
    );
    let model = ready(Uh1h::at_condition(&setup.base, m.condition.nominal_kt().unwrap_or(0.0), 0.0), "the model");
    let t = ready(trim(&model, &data.request), "the trim");
    let ls = ready(
        uh1h_fit::dynamics::linearize::linear_system(
            &Uh1hSystem::new(model.clone(), t.environment),
            &t.state.to_array(),
            &t.controls.to_array(),
            t.evaluation.main_rotor.lambda,
        ),
        "the linear system",
    );
    let f100 = uh1h_fit::freq::log_grid(0.05, 5.0, 100);
    let output = sweep::outputs_of(m.axis)[0];
    g.bench_function("linearised model's response at 100 frequencies", |b| {
        b.iter(|| black_box(sweep::linear_response(&ls, output, m.axis, &f100)));
    });
    g.finish();
}

criterion_group!(benches, model, fit_parts, filter, frequency);
criterion_main!(benches);
