//! The fit against truth: synthetic flight tests flown with known coefficients.
//!
//! Every record here is flown by `synth` with `flightdata/sample-truth.toml`
//! (which differs from the report's baseline by up to 40 %) and seen through
//! flight-test sensors; the fit starts from the baseline, as `uh1h-fit FILE` does.

use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::fit::{self, FitResult, FitSpec, ParamStatus};
use uh1h_fit::ingest::{self, Format};
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::maneuver::{self, Maneuver};
use uh1h_fit::synth::SynthOptions;

use super::common::{flight_test_plan as plan, fly, root, sample_truth as truth, start};

/// Fly the plan with the truth set and read the record back as the CLI would.
fn record(opts: &SynthOptions) -> (FlightRecord, Vec<Maneuver>) {
    let r = fly(&truth(), &plan(), opts);
    let m = maneuver::detect(&r);
    assert_eq!(m.len(), 16, "the plan's 16 maneuvers are found");
    (r, m)
}

fn spec(toml: &str) -> FitSpec {
    FitSpec::from_toml_str(toml, "test spec").unwrap()
}

/// The default spec, edited.
fn default_with(edits: &[(&str, &str)]) -> String {
    let mut s = fit::spec::DEFAULT_SPEC.to_string();
    for (from, to) in edits {
        assert!(s.contains(from), "default spec has no `{from}`");
        s = s.replacen(from, to, 1);
    }
    s
}

const DEFAULT_ICS: &str =
    r#"free = ["u_ft_s", "v_ft_s", "w_ft_s", "p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad"]"#;
const WITH_BAR_ICS: &str = r#"free = ["u_ft_s", "v_ft_s", "w_ft_s", "p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad", "a1cb_rad", "b1cb_rad"]"#;

fn run(r: &FlightRecord, m: &[Maneuver], base: &Coefficients, spec: &FitSpec) -> FitResult {
    let res = fit::run(r, m, &uh1h_fit::tm73254::Tm73254::for_record(r), base, spec, Vec::new()).unwrap();
    assert!(res.converged(), "{} after {} iterations", res.termination(), res.iterations);
    res
}

/// (est - truth) / std_error of every free coefficient.
fn z_values(res: &FitResult, truth: &Coefficients) -> Vec<(String, f64)> {
    res.coefficients()
        .filter(|p| p.status != ParamStatus::InsensitiveFixed)
        .map(|p| (p.label.clone(), (p.estimate - truth.scalar(&p.label).unwrap()) / p.std_error))
        .collect()
}

/// The fit from the baseline recovers every one of the 13 coefficients to within
/// three of its own standard errors, and over six noise realizations of one
/// flight the errors scatter like the standard errors say (RMS of z between 0.6
/// and 1.5; pure Cramer-Rao bounds give about 2.5 here, see below).
///
/// The record meets output error's premise of known inputs (`exact_inputs`);
/// the bar states at each window's start are estimated (they are otherwise set
/// from the measured, noisy rates, whose noise the default estimator then puts
/// into the bounds).  Noisy control sensors: see `input_noise`.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn truth_is_recovered_within_three_standard_errors_and_the_bounds_are_calibrated() {
    let truth = truth();
    let spec = spec(&default_with(&[(DEFAULT_ICS, WITH_BAR_ICS)]));
    let mut zs = Vec::new();
    let mut cr_zs = Vec::new();
    for noise_seed in 0..6 {
        let (r, m) = record(&SynthOptions { exact_inputs: true, noise_seed, ..SynthOptions::new(11519) });
        let res = run(&r, &m, &start(&r), &spec);
        let z = z_values(&res, &truth);
        assert_eq!(z.len(), 13, "every default coefficient is estimated: {z:?}");
        if noise_seed == 0 {
            for (name, z) in &z {
                assert!(z.abs() < 3.0, "{name}: {z:+.2} standard errors from the truth");
            }
        }
        zs.extend(z.iter().map(|(_, z)| *z));
        cr_zs.extend(
            res.coefficients().map(|p| (p.estimate - truth.scalar(&p.label).unwrap()) / p.std_error_cramer_rao),
        );
    }
    let rms = |v: &[f64]| (v.iter().map(|z| z * z).sum::<f64>() / v.len() as f64).sqrt();
    let (rms_z, rms_cr) = (rms(&zs), rms(&cr_zs));
    eprintln!(
        "RMS of (estimate - truth) / std error over {} estimates: {rms_z:.2} (Cramer-Rao: {rms_cr:.2})",
        zs.len()
    );
    assert!((0.6..1.5).contains(&rms_z), "RMS z with the colored-residual correction: {rms_z:.2}");
    // The correction is doing work: the raw Cramer-Rao bounds are optimistic by
    // more than the floor at the Cramer-Rao bound could account for (measured:
    // 1.16 vs 1.01).
    assert!(rms_cr > 1.05 * rms_z, "Cramer-Rao RMS z {rms_cr:.2} vs corrected {rms_z:.2}");
}

/// The same maneuvers given twice: the same estimates, standard errors smaller by
/// sqrt(2) (the information doubles; the noise estimate does not change).
#[test]
fn the_same_maneuvers_twice_give_the_same_estimates_with_errors_over_sqrt_2() {
    let (r, m) = record(&SynthOptions::new(11519));
    let small = r#"
[fit]
outputs = ["p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad", "psi_rad", "ax_m_s2", "ay_m_s2", "az_m_s2"]
drop_insensitive = false
[[free]]
name = "tail_rotor.T4"
min = 3.0
max = 60.0
[[free]]
name = "stabilizer_bar.K_B"
min = 0.0
max = 2.0
[[free]]
name = "fuselage.M1"
min = 0.0
max = 5.0
[biases]
psi_rad = "per_maneuver"
[initial_conditions]
free = ["p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad"]
[control_offsets]
free = ["long_cyclic_in", "lat_cyclic_in", "pedal_in"]
[maneuvers]
include = ["m01-*", "m03-*"]
"#;
    let spec = spec(small);
    let base = start(&r);
    let once = run(&r, &m, &base, &spec);
    let chosen: Vec<Maneuver> = fit::select(&m, &spec).into_iter().cloned().collect();
    assert_eq!(chosen.len(), 2);
    let mut twice = chosen.clone();
    twice.extend(chosen.iter().map(|c| Maneuver { name: format!("{}-again", c.name), ..c.clone() }));
    let again = run(&r, &twice, &base, &FitSpec { maneuvers: Default::default(), ..spec.clone() });
    for (a, b) in once.coefficients().zip(again.coefficients()) {
        assert_eq!(a.label, b.label);
        assert!(
            (a.estimate - b.estimate).abs() < 0.05 * a.std_error,
            "{}: {} vs {} (se {})",
            a.label,
            a.estimate,
            b.estimate,
            a.std_error
        );
        let ratio = a.std_error / b.std_error;
        assert!((ratio - 2f64.sqrt()).abs() < 0.01 * 2f64.sqrt(), "{}: std error ratio {ratio:.4}", a.label);
        let ratio_cr = a.std_error_cramer_rao / b.std_error_cramer_rao;
        assert!((ratio_cr - 2f64.sqrt()).abs() < 0.01 * 2f64.sqrt(), "{}: Cramer-Rao ratio {ratio_cr:.4}", a.label);
    }
}

/// Starts scattered over the bounds (up to a factor 2 from the baseline) end at
/// one optimum, to a small fraction of a standard error.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn several_starting_points_converge_to_one_optimum() {
    let (r, m) = record(&SynthOptions::new(11519));
    let spec = spec(&default_with(&[("max_iterations = 100", "max_iterations = 40")]));
    let free = ["tail_rotor.T4", "stabilizer_bar.K_B", "fuselage.M1", "lags.tau_control_axis", "geometry.x_cg"];
    let spec =
        FitSpec { free: spec.free.iter().filter(|f| free.contains(&f.name.as_str())).cloned().collect(), ..spec };
    let spec = FitSpec {
        maneuvers: fit::spec::ManeuverSelection {
            include: ["m01-*", "m02-*", "m03-*", "m05-*", "m06-*", "m07-*"].map(String::from).to_vec(),
            ..Default::default()
        },
        ..spec
    };
    let base = start(&r);
    let reference = run(&r, &m, &base, &spec);
    // Deterministic scatter: each start moves every coefficient by a factor in [0.5, 2].
    let factors = [[1.6, 0.6, 1.8, 0.55, 0.8], [0.55, 1.9, 0.5, 1.7, 1.25], [1.3, 1.4, 0.7, 1.2, 0.6]];
    for f in factors {
        let mut b = base.clone();
        for (name, k) in free.iter().zip(f) {
            let v = b.scalar(name).unwrap();
            b.set_scalar(name, v * k).unwrap();
        }
        let res = run(&r, &m, &b, &spec);
        for (a, c) in reference.coefficients().zip(res.coefficients()) {
            assert_eq!(a.label, c.label);
            assert!(
                (a.estimate - c.estimate).abs() < 0.1 * a.std_error,
                "start {f:?}: {} ends at {} vs {} (se {:.3e})",
                a.label,
                c.estimate,
                a.estimate,
                a.std_error
            );
        }
    }
}

/// A coefficient the record cannot see is named insensitive before the fit and
/// fixed, or, if the spec keeps it free, still not called estimated.  Ground
/// effect (`inflow.G1`) does nothing out of ground effect, where this whole
/// flight test was flown.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_coefficient_the_record_cannot_see_is_reported_insensitive() {
    let (r, m) = record(&SynthOptions::new(11519));
    let hover = default_with(&[
        ("conditions = []", "conditions = [\"hover\"]"),
        ("[[free]]", "[[free]]\nname = \"inflow.G1\"\nmin = 0.05\nmax = 1.0\n\n[[free]]"),
    ]);
    let res = run(&r, &m, &start(&r), &spec(&hover));
    assert!(res.maneuvers.iter().all(|m| m.maneuver.condition.is_hover()));
    let find = |res: &FitResult, name: &str| res.coefficients().find(|p| p.label == name).cloned().unwrap();
    let g1 = find(&res, "inflow.G1");
    assert_eq!(g1.status, ParamStatus::InsensitiveFixed, "{g1:?}");
    assert_eq!(g1.estimate, g1.baseline, "a fixed coefficient keeps its starting value");
    let named = |d: &fit::stats::Direction| d.components.iter().any(|(l, c)| l == "inflow.G1" && c.abs() > 0.9);
    assert!(res.directions_before.iter().any(named), "{:?}", res.directions_before);
    // The rest of the default set is visible in hover with flight-test sensors.
    for p in res.coefficients().filter(|p| p.label != "inflow.G1") {
        assert_ne!(p.status, ParamStatus::InsensitiveFixed, "{} in hover", p.label);
    }
    let kept = hover.replace("drop_insensitive = true", "drop_insensitive = false");
    let res = run(&r, &m, &start(&r), &spec(&kept));
    let g1 = find(&res, "inflow.G1");
    assert_eq!(g1.status, ParamStatus::Insensitive, "{g1:?}");
}

/// Fixed weights are given per record unit (1/m/s² for an accelerometer): the
/// fit reports them back as the noise it assumed, in the same units, and lands
/// where the ML-weighted fit does when the weights are the record's noise.
#[test]
fn fixed_weights_are_read_in_record_units() {
    let (r, m) = record(&SynthOptions::new(11519));
    let body = r#"
[[free]]
name = "tail_rotor.T4"
min = 3.0
max = 60.0
[biases]
psi_rad = "per_maneuver"
[initial_conditions]
free = ["p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad"]
[control_offsets]
free = ["pedal_in"]
[maneuvers]
include = ["m03-*"]
"#;
    let outputs = r#"outputs = ["p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad", "psi_rad", "ax_m_s2", "ay_m_s2", "az_m_s2"]"#;
    let ml = run(&r, &m, &start(&r), &spec(&format!("[fit]\n{outputs}\n{body}")));
    let weights: Vec<String> =
        ml.outputs.iter().zip(&ml.noise_sigma).map(|(c, s)| format!("{} = {}", c.name(), 1.0 / s)).collect();
    let fixed_text = format!("[fit]\n{outputs}\nweights = \"fixed\"\n{body}\n[weights]\n{}\n", weights.join("\n"));
    let fixed = run(&r, &m, &start(&r), &spec(&fixed_text));
    for ((c, a), b) in fixed.outputs.iter().zip(&fixed.noise_sigma).zip(&ml.noise_sigma) {
        assert!((a / b - 1.0).abs() < 1e-9, "{}: fixed weights read back as {a}, given {b}", c.name());
    }
    let (a, b) = (&ml.coefficients().next().unwrap(), &fixed.coefficients().next().unwrap());
    assert!((a.estimate - b.estimate).abs() < 0.2 * a.std_error, "ML {} vs fixed {}", a.estimate, b.estimate);
}

/// The lag and bar states a maneuver starts from are the model's own: a record
/// of the model's own flight (a lateral input, then a pedal input) gives, at the
/// window's start, the lag states the model's simulation had there, and a
/// changed lag coefficient moves them with the model.
#[test]
fn the_starting_lag_states_follow_the_models_own_lags() {
    use uh1h_fit::dynamics::sim::{SampledInputs, SimOptions};
    use uh1h_fit::dynamics::trim::{TrimRequest, trim};
    use uh1h_fit::fit::OutputErrorProblem;
    use uh1h_fit::model::Uh1h;
    use uh1h_fit::record::maneuver::{Condition, Shape};
    use uh1h_fit::state::{Axis, Controls, LagState};
    use uh1h_fit::tm73254::{Uh1hSystem, simulate_from_trim, state_from};

    let airspeed = 60.0 * uh1h_fit::record::channels::FT_S_PER_KT;
    let window_s = 2.6;
    let lags_at_window = |tau_control_axis: f64, tau_b: f64| -> (LagState, LagState) {
        let mut c = Coefficients::baseline().unwrap();
        c.set_scalar("lags.tau_control_axis", tau_control_axis).unwrap();
        c.set_scalar("stabilizer_bar.tau_B", tau_b).unwrap();
        let model = Uh1h::from_coeffs(&c).unwrap();
        let t = trim(&model, &TrimRequest::level(airspeed)).unwrap();
        // A lateral input at 1 s and a pedal input at 2 s, each eased in over
        // 0.3 s, sampled as a recorder samples them.
        let ease = |t: f64, at: f64| ((t - at) / 0.3).clamp(0.0, 1.0) * std::f64::consts::PI;
        let samples: Vec<Controls> = (0..=500)
            .map(|k| {
                let time_s = k as f64 * 0.01;
                let mut u = t.controls;
                u.lat_cyclic_in += 0.25 * (1.0 - ease(time_s, 1.0).cos());
                u.pedal_in -= 0.15 * (1.0 - ease(time_s, 2.0).cos());
                u
            })
            .collect();
        let inputs = SampledInputs::of_controls(0.0, 0.01, &samples);
        let traj = simulate_from_trim(&model, &t, &inputs, 0.0, 500, &SimOptions::default()).unwrap();
        let record = traj.to_record(&Uh1hSystem::new(model.clone(), t.environment), 0.01, "the model's own flight");
        let m = Maneuver {
            name: "m01-60kt-lateral-step".into(),
            axis: Axis::Lateral,
            shape: Shape::Step,
            condition: Condition::Forward { kt: 60 },
            airspeed_ft_s: airspeed,
            start_s: window_s + 1.0,
            end_s: 5.0,
            amplitude_in: 0.5,
            hold_s: 4.0,
            trim_start_s: 0.0,
            trim_end_s: window_s + 1.0,
            run: 0,
            marked: true,
        };
        let spec = spec(&default_with(&[("inputs = \"deltas\"", "inputs = \"absolute\"")]));
        let problem =
            OutputErrorProblem::new(&record, &[m], uh1h_fit::tm73254::Tm73254::for_record(&record), c, &spec).unwrap();
        let theta = problem.initial();
        let model = problem.model_for(&theta, 0).unwrap();
        let t = problem.trim_maneuver(&model, 0).unwrap();
        let md = &problem.maneuvers[0];
        let offset = vec![0.0; 4];
        let start = problem.start_state(&model, &theta, 0, &t, &offset, &md.history_inputs, &md.history_outputs);
        let fitted = state_from(&start).lags();
        let k = (window_s / 0.01).round() as usize;
        assert!((traj.t_s[k] - window_s).abs() < 1e-9);
        (fitted, state_from(traj.states.row(k)).lags())
    };
    let close = |a: &LagState, b: &LagState, tol: f64| {
        [
            (a.a1s_rad, b.a1s_rad),
            (a.b1s_rad, b.b1s_rad),
            (a.a1cb_rad, b.a1cb_rad),
            (a.b1cb_rad, b.b1cb_rad),
            (a.theta0_rad, b.theta0_rad),
            (a.theta_tr_rad, b.theta_tr_rad),
        ]
        .iter()
        .all(|(x, y)| (x - y).abs() <= tol)
    };
    let (fit_a, sim_a) = lags_at_window(0.2, 3.3);
    let (fit_b, sim_b) = lags_at_window(0.45, 1.5);
    // Each agrees with its own simulation to 2e-7 rad (1e-5 deg)
    // (the fit sees the rates only at the samples, the simulation between them)...
    assert!(close(&fit_a, &sim_a, 2e-7), "{fit_a:?}\n{sim_a:?}");
    assert!(close(&fit_b, &sim_b, 2e-7), "{fit_b:?}\n{sim_b:?}");
    // ... while the lag coefficients move them by far more.
    assert!(!close(&fit_a, &fit_b, 1e-4), "{fit_a:?}\n{fit_b:?}");
    assert!(!close(&sim_a, &fit_b, 1e-4));
}

/// The sensitivities by the variational equations, forward (the iterations') and
/// centred (the statistics'), against central differences of whole simulations,
/// column by column, on the sample record's default fit: every column kind
/// (coefficient, initial condition, control offset, delay) within 1 %
/// (noise-weighted norm of a parameter's columns' difference over their own
/// norm), the centred ones within 0.5 %.
#[test]
fn variational_sensitivities_match_central_differences_on_every_column_kind() {
    use uh1h_fit::fit::OutputErrorProblem;
    use uh1h_fit::lsq::jacobian::Difference;

    let path = root("flightdata/sample-flight.mcap");
    let r = ingest::read_file(&path, &Default::default()).unwrap();
    let m = maneuver::detect(&r);
    let spec = spec(&default_with(&[
        ("colored_lag_s = 2.0", "colored_lag_s = 2.0\nsensitivities = \"variational\""),
        ("[maneuvers]", "[delays]\nlat_cyclic_in = { initial = 0.013, max = 0.2 }\n\n[maneuvers]"),
    ]));
    let problem =
        OutputErrorProblem::new(&r, &m, uh1h_fit::tm73254::Tm73254::for_record(&r), start(&r), &spec).unwrap();
    let theta = problem.initial();
    let central = problem.jacobian_by_differences(&theta, Difference::Central).unwrap();
    for (difference, tol) in [(Difference::Forward, 0.01), (Difference::Central, 0.005)] {
        let variational = problem.jacobian_with(&theta, difference).unwrap();
        check_columns(&problem, &variational, &central, tol, &format!("{difference:?}"));
    }
}

/// A solver that holds parameters (the trade-off front's ends hold every
/// coefficient and one condition's maneuvers' own parameters) is given the
/// other columns exactly as the full pass computes them, bit for bit, so that
/// its path is the same (the estimates unchanged), at a fraction of the
/// passes: a maneuver no free parameter moves flies none.
#[test]
fn held_parameters_leave_the_free_columns_as_the_full_pass_computes_them() {
    use uh1h_fit::fit::OutputErrorProblem;
    use uh1h_fit::fit::params::ParamKind;
    use uh1h_fit::lsq::LeastSquaresProblem;
    use uh1h_fit::lsq::jacobian::Difference;

    let path = root("flightdata/sample-flight.mcap");
    let r = ingest::read_file(&path, &Default::default()).unwrap();
    let m = maneuver::detect(&r);
    let problem = OutputErrorProblem::new(
        &r,
        &m,
        uh1h_fit::tm73254::Tm73254::for_record(&r),
        start(&r),
        &spec(&default_with(&[])),
    )
    .unwrap();
    let theta = problem.initial();
    let full = problem.jacobian_variational(&theta, Difference::Forward).unwrap();
    // Held: the coefficients and the hover maneuvers' own parameters.
    let hover = |mi: usize| problem.maneuvers[mi].maneuver.condition.is_hover();
    let held: Vec<bool> = problem
        .params
        .iter()
        .map(|p| match p.kind {
            ParamKind::InitialCondition { maneuver, .. } | ParamKind::ControlOffset { maneuver, .. } => hover(maneuver),
            ParamKind::Bias { maneuver, .. } => maneuver.is_none_or(hover),
            _ => true,
        })
        .collect();
    assert!(held.iter().any(|&h| !h) && held.iter().any(|&h| h));
    let before = problem.simulations();
    let part = problem.jacobian_variational_holding(&theta, Difference::Forward, Some(&held)).unwrap();
    let passes = problem.simulations() - before;
    let forward_maneuvers = (0..problem.maneuvers.len()).filter(|&mi| !hover(mi)).count() as u64;
    assert_eq!(passes, forward_maneuvers, "one pass per maneuver a free parameter moves");
    assert_eq!(part.blocks.len(), full.blocks.len());
    let mut compared = 0;
    for (bp, bf) in part.blocks.iter().zip(&full.blocks) {
        assert_eq!((bp.maneuver, bp.first_row, bp.j.nrows()), (bf.maneuver, bf.first_row, bf.j.nrows()));
        assert!(bp.cols.iter().all(|&p| !held[p]), "a held parameter's column was computed");
        for (c, &p) in bp.cols.iter().enumerate() {
            let cf = bf.cols.iter().position(|&q| q == p).expect("a free column of the full pass");
            assert_eq!(bp.j.column(c), bf.j.column(cf), "{}: the column differs", problem.params[p].label);
            compared += 1;
        }
        // Every free parameter that moves the maneuver has its column.
        let free_in_full = bf.cols.iter().filter(|&&p| !held[p]).count();
        assert_eq!(bp.cols.len(), free_in_full);
    }
    assert!(compared > 0);
}

/// Every parameter's columns in `variational` within `tol` of `central`
/// (noise-weighted), and every column kind seen.
fn check_columns(
    problem: &fit::OutputErrorProblem<uh1h_fit::tm73254::Tm73254>,
    variational: &uh1h_fit::lsq::jacobian::BlockJacobian,
    central: &uh1h_fit::lsq::jacobian::BlockJacobian,
    tol: f64,
    what: &str,
) {
    use uh1h_fit::fit::params::ParamKind;
    // Rows weighted by the record's noise (1/sigma of their channel).
    let w: Vec<f64> =
        problem.row_channels().iter().map(|c| c.map_or(1.0, |c| 1.0 / problem.noise_sigma[c].max(1e-12))).collect();
    // Per parameter, over every maneuver it moves: what the normal equations see.
    let n = problem.params.len();
    let (mut diff, mut norm) = (vec![0.0; n], vec![0.0; n]);
    for (bv, bc) in variational.blocks.iter().zip(&central.blocks) {
        assert_eq!(bv.cols, bc.cols);
        for (c, &p) in bv.cols.iter().enumerate() {
            for i in 0..bv.j.nrows() {
                let wi = w[bv.first_row + i];
                diff[p] += (wi * (bv.j[(i, c)] - bc.j[(i, c)])).powi(2);
                norm[p] += (wi * bc.j[(i, c)]).powi(2);
            }
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for (p, param) in problem.params.iter().enumerate() {
        if matches!(param.kind, ParamKind::Bias { .. }) {
            assert!(diff[p] == 0.0, "bias columns are exact in both");
        }
        if norm[p] == 0.0 {
            continue;
        }
        seen.insert(param.kind.name());
        let rel = (diff[p] / norm[p]).sqrt();
        assert!(rel < tol, "{what}: {}: differs by {:.2} % (at most {} %)", param.label, 100.0 * rel, 100.0 * tol);
    }
    for kind in ["coefficient", "delay", "initial_condition", "control_offset", "bias"] {
        assert!(seen.contains(kind), "no {kind} column");
    }
}

/// A record without air data whose markers name each test point's condition (an
/// IMU and the controls, as a ROS 2 bag often holds): the forward-flight test
/// points trim at their nominal airspeed, said once, the fit has no airspeed
/// output and recovers the truth (the initial forward speed of each maneuver,
/// free, takes up the test points' scatter about the nominal 60 kt).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_record_without_air_data_trims_at_the_nominal_airspeed_and_fits() {
    use uh1h_fit::record::channels::{Channel, FT_S_PER_KT};
    let mut r = fly(&truth(), &plan(), &SynthOptions { markers: true, ..SynthOptions::new(11519) });
    r.channels.remove(&Channel::Airspeed);
    r.provenance.channels.remove(&Channel::Airspeed);
    // (through the CSV layout, markers and all)
    let csv = r.to_csv(&[]);
    let r = ingest::read_bytes(csv.into_bytes(), Format::Csv, "no-air-data.csv", &Default::default()).unwrap();
    assert!(r.channel(Channel::Airspeed).is_none());
    let d = maneuver::detect_all(&r);
    assert_eq!(d.maneuvers.len(), 16, "{:?}", d.warnings);
    let said: Vec<&String> = d.warnings.iter().filter(|w| w.contains("no airspeed is measured")).collect();
    assert_eq!(said.len(), 1, "said once: {:?}", d.warnings);
    assert!(said[0].contains("8 forward-flight"), "{}", said[0]);
    for m in d.maneuvers.iter().filter(|m| !m.condition.is_hover()) {
        assert!((m.airspeed_ft_s - 60.0 * FT_S_PER_KT).abs() < 1e-9, "{}: {}", m.name, m.airspeed_ft_s);
    }
    let c = uh1h_fit::compat::check(&r).unwrap();
    assert!(c.corrections(false).is_empty(), "{:?}", c.corrections(false));
    assert!(c.warnings.iter().any(|w| w.contains("no airspeed")), "{:?}", c.warnings);
    let res = run(&r, &d.maneuvers, &start(&r), &FitSpec::default_spec().unwrap());
    assert!(!res.outputs.contains(&Channel::Airspeed));
    let z = z_values(&res, &truth());
    eprintln!("without air data: {z:?}");
    let rms = (z.iter().map(|(_, z)| z * z).sum::<f64>() / z.len() as f64).sqrt();
    assert!(z.iter().all(|(_, z)| z.abs() < 4.5) && rms < 2.5, "{z:?}");
}
