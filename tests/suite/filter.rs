//! The filter-error method (`fit --method filter-error`) on records flown in
//! Dryden turbulence: the shipped light-turbulence record, six more seeds in
//! light and moderate turbulence, and the calm sample record.

use super::common::{flightdata, num, run_cli as run};

use uh1h_fit::fit::Estimator;
use uh1h_fit::lsq::LeastSquaresProblem;
use uh1h_fit::turbulence::{Dryden, Level};

fn truth() -> uh1h_fit::coeffs::Coefficients {
    uh1h_fit::coeffs::Coefficients::load(std::path::Path::new(&flightdata("sample-truth.toml"))).unwrap()
}

/// `fit RECORD --json --dry-run` with `extra` arguments.
fn fit_json(record: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["fit", record, "--json", "--dry-run", "--no-recording"];
    args.extend(extra);
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let v = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    super::common::assert_follows_schema("fit", &v);
    v
}

/// Each coefficient's (estimate − truth)/s.e., and its relative error.
fn errors(v: &serde_json::Value) -> Vec<(String, f64, f64)> {
    let t = truth();
    v["coefficients"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(name, c)| {
            let want = t.scalar(name).unwrap();
            let e = num(&c["estimate"]) - want;
            (name.clone(), e / num(&c["std_error"]), e / want.abs())
        })
        .collect()
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

/// The intensities flown: (condition, axis) → σ, ft/s (the plan's altitudes,
/// 500 ft in hover and 1000 ft at 60 kt).
fn flown(level: Level, condition: &str, axis: &str) -> f64 {
    let d = if condition == "hover" { Dryden::at(level, 500.0, 0.0) } else { Dryden::at(level, 1000.0, 101.3) };
    d.sigma_ft_s[["u", "v", "w"].iter().position(|a| *a == axis).unwrap()]
}

/// The shipped record flown in light turbulence: the filter-error method lands
/// within three of its standard errors of the truth (measured: RMS z 1.18, at
/// most 1.95), errs thirteen times less than output error (whose result says
/// its residuals are not white and recommends the filter-error method), and
/// finds the turbulence's intensity within 30 % on every axis (measured: 5 %).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_filter_error_method_recovers_the_truth_in_light_turbulence() {
    let record = flightdata("turbulent-flight.mcap");
    let fem = fit_json(&record, &["--method", "filter-error"]);
    assert_eq!(fem["method"], "filter_error");
    assert_eq!(fem["converged"], true, "{}", fem["termination"]);
    let e = errors(&fem);
    for (name, z, _) in &e {
        assert!(z.abs() < 3.0, "{name}: z {z:.2}");
    }
    let rms_z = rms(e.iter().map(|x| x.1));
    assert!((0.6..=1.5).contains(&rms_z), "RMS z {rms_z:.2}");
    for t in fem["filter"]["turbulence"].as_array().unwrap() {
        let (c, a) = (t["condition"].as_str().unwrap(), t["axis"].as_str().unwrap());
        let want = flown(Level::Light, c, a);
        let got = num(&t["sigma_ft_s"]);
        assert!((got / want - 1.0).abs() < 0.3, "{c} σ_{a}: {got:.2} ft/s against {want:.2} flown");
        assert_eq!(t["category"], "light", "{t}");
    }
    // (the default: output error, its bounds with the inputs' noise)
    let oe = fit_json(&record, &[]);
    assert_eq!(oe["method"], "input_noise");
    assert_eq!(oe["recommends_filter_error"], true);
    let (rel_fem, rel_oe) = (rms(e.iter().map(|x| x.2)), rms(errors(&oe).iter().map(|x| x.2)));
    assert!(rel_oe >= 3.0 * rel_fem, "RMS relative error: output error {rel_oe:.4}, filter error {rel_fem:.4}");
}

/// Six more records, three seeds each in light and moderate turbulence (hover
/// and 60 kt in each): against the truth, the filter-error estimates have an
/// RMS of (estimate − truth)/s.e. in 0.6-1.5 at each level and none lies four
/// of its standard errors away, their errors are at least three times smaller
/// than output error's on the same record, and the intensities lie within 30 %
/// of those flown.  (Of 39 estimates at a level whose z has an RMS of 1.2, the
/// largest passes 3 four times in ten and 4 about once in thirty: with
/// the maneuvers found where the pilot's inputs start, `tail_rotor.T4` of the
/// first moderate seed lies 3.34 from the truth, the other two seeds' −0.52
/// and +1.93; light RMS 1.30, largest 2.29; moderate RMS 1.21.)  Measured in
/// the comments below.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn six_seeds_of_light_and_moderate_turbulence() {
    let dir = tempfile::tempdir().unwrap();
    let truth_file = flightdata("sample-truth.toml");
    let mut z_light = Vec::new();
    let mut z_moderate = Vec::new();
    for (level, name) in [(Level::Light, "light"), (Level::Moderate, "moderate")] {
        for seed in ["1", "2", "3"] {
            let record = dir.path().join(format!("{name}-{seed}.mcap"));
            let r = record.to_str().unwrap();
            let (code, _, err) =
                run(&["synth", "--coeffs", &truth_file, "--seed", seed, "--turbulence", name, "--out", r]);
            assert_eq!(code, 0, "{err}");
            let fem = fit_json(r, &["--method", "filter-error"]);
            assert_eq!(fem["converged"], true, "{name} seed {seed}: {}", fem["termination"]);
            let oe = fit_json(r, &[]);
            let e = errors(&fem);
            // (measured: 10 to 46 times)
            let (rel_fem, rel_oe) = (rms(e.iter().map(|x| x.2)), rms(errors(&oe).iter().map(|x| x.2)));
            assert!(rel_oe >= 3.0 * rel_fem, "{name} seed {seed}: output error {rel_oe:.4}, filter error {rel_fem:.4}");
            for t in fem["filter"]["turbulence"].as_array().unwrap() {
                let (c, a) = (t["condition"].as_str().unwrap(), t["axis"].as_str().unwrap());
                let (want, got) = (flown(level, c, a), num(&t["sigma_ft_s"]));
                assert!((got / want - 1.0).abs() < 0.3, "{name} seed {seed}, {c} σ_{a}: {got:.2} against {want:.2}");
            }
            let zs = e.iter().map(|x| x.1);
            if level == Level::Light { z_light.extend(zs) } else { z_moderate.extend(zs) }
        }
    }
    for (name, z) in [("light", &z_light), ("moderate", &z_moderate)] {
        let worst = z.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let r = rms(z.iter().copied());
        eprintln!("{name}: RMS z {r:.2}, largest |z| {worst:.2}");
        assert!(worst < 4.0, "{name}: a coefficient {worst:.2} standard errors from the truth");
        assert!((0.6..=1.5).contains(&r), "{name}: RMS z {r:.2}");
    }
}

/// The filter's variational sensitivities (the default) against finite
/// differences of the filtered predictions (`sensitivities = "differences"`)
/// on the shipped light-turbulence record: the same estimates within 0.05 of
/// their standard errors (measured: 0.024 at most, `geometry.x_cg` and
/// `lags.tau_collective`, with the likelihood the higher by 0.004; each
/// method's fixed point is where its own Jacobian is orthogonal to the
/// innovations, and the two Jacobians differ by their truncation), the same
/// bounds within 1 % (measured: 0.14 %), the same intensities within 0.05 of
/// theirs, from a tenth of the simulations (measured: 752 passes and
/// predictions against 13440 predictions, with a tighter tolerance on det R).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_variational_sensitivities_give_the_differences_estimates() {
    let record = flightdata("turbulent-flight.mcap");
    let dir = tempfile::tempdir().unwrap();
    let default = std::fs::read_to_string(format!("{}/fits/specs/default.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert!(!default.contains("sensitivities ="), "the default spec sets the sensitivities");
    let spec = dir.path().join("differences.toml");
    std::fs::write(&spec, default.replacen("[fit]\n", "[fit]\nsensitivities = \"differences\"\n", 1)).unwrap();
    let variational = fit_json(&record, &["--method", "filter-error"]);
    let differences = fit_json(&record, &["--method", "filter-error", "--spec", spec.to_str().unwrap()]);
    for fit in [&variational, &differences] {
        assert_eq!(fit["converged"], true, "{}", fit["termination"]);
    }
    for (name, c) in variational["coefficients"].as_object().unwrap() {
        let d = &differences["coefficients"][name];
        let se = num(&d["std_error"]);
        let z = (num(&c["estimate"]) - num(&d["estimate"])) / se;
        assert!(z.abs() < 0.05, "{name}: {} against {} by differences: {z:.3} s.e.", c["estimate"], d["estimate"]);
        let ratio = num(&c["std_error"]) / se;
        assert!((ratio - 1.0).abs() < 0.01, "{name}: s.e. {} against {se:.4e}", c["std_error"]);
    }
    let (tv, td) = (
        variational["filter"]["turbulence"].as_array().unwrap(),
        differences["filter"]["turbulence"].as_array().unwrap(),
    );
    assert_eq!(tv.len(), td.len());
    for (a, b) in tv.iter().zip(td) {
        let z = (num(&a["sigma_ft_s"]) - num(&b["sigma_ft_s"])) / num(&b["std_error_ft_s"]);
        assert!(z.abs() < 0.05, "{a} against {b}");
    }
    assert_eq!(variational["filter"]["calm_air"], false, "light turbulence is not calm air");
    let (sv, sd) = (num(&variational["simulations"]), num(&differences["simulations"]));
    assert!(sv * 10.0 < sd, "simulations: {sv} variational, {sd} by differences");
}

/// In calm air the two methods agree within three of the larger standard
/// error (measured: within 2.2), the intensities the filter-error method
/// finds are far below light turbulence's (at most 0.04 of it), and the fit
/// says the record was flown in calm air.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn in_calm_air_the_two_methods_agree() {
    let record = flightdata("sample-flight.mcap");
    let fem = fit_json(&record, &["--method", "filter-error"]);
    let oe = fit_json(&record, &[]);
    for (name, c) in fem["coefficients"].as_object().unwrap() {
        let o = &oe["coefficients"][name];
        let d = (num(&c["estimate"]) - num(&o["estimate"])).abs();
        let se = num(&c["std_error"]).max(num(&o["std_error"]));
        assert!(d < 3.0 * se, "{name}: {} against {} (s.e. {se:.3e})", c["estimate"], o["estimate"]);
    }
    for t in fem["filter"]["turbulence"].as_array().unwrap() {
        let (c, a) = (t["condition"].as_str().unwrap(), t["axis"].as_str().unwrap());
        let got = num(&t["sigma_ft_s"]);
        assert!(got < 0.1 * flown(Level::Light, c, a), "{c} σ_{a}: {got:.2} ft/s in calm air");
    }
    assert_eq!(oe["recommends_filter_error"], false);
    assert_eq!(fem["filter"]["calm_air"], true, "a calm record's filter-error fit says it was flown in calm air");
}

/// With the turbulence at its floor and a large R the gain all but vanishes:
/// the filtered predictions are output error's simulation, sample for sample,
/// to 1e-3 of each output's excursion (measured: 7e-4 at most).  Not exactly:
/// a steady-state filter stabilises the model's unstable modes whatever R is
/// (as R grows, with the least gain that does), and the UH-1H has them; and the
/// heading, a pure integrator seen directly, keeps a small gain that sums its
/// innovations over the maneuver (it is left out here).
#[test]
fn without_process_noise_the_filter_is_output_error() {
    use uh1h_fit::fit::params::ParamKind;
    let record = uh1h_fit::ingest::read_file(
        std::path::Path::new(&flightdata("sample-flight.mcap")),
        &uh1h_fit::ingest::IngestOptions::default(),
    )
    .unwrap();
    let mut spec = uh1h_fit::fit::FitSpec::default_spec().unwrap();
    spec.options.method = uh1h_fit::fit::spec::Method::FilterError;
    let setup = uh1h_fit::fit::setup(&record, None, None, None, None).unwrap();
    let selected: Vec<_> = uh1h_fit::fit::select(&setup.detection.maneuvers, &spec).into_iter().cloned().collect();
    let oe = uh1h_fit::fit::OutputErrorProblem::new(
        &record,
        &selected[..2],
        uh1h_fit::tm73254::Tm73254::for_record(&record),
        setup.base.clone(),
        &spec,
    )
    .unwrap();
    let problem = uh1h_fit::fit::FilterErrorProblem::new(oe).unwrap();
    let mut theta = problem.oe.initial();
    for (j, p) in problem.oe.params.iter().enumerate() {
        if matches!(p.kind, ParamKind::Turbulence { .. }) {
            theta[j] = p.lower;
        }
    }
    let r = vec![1e6; problem.oe.outputs.len()];
    problem.set_filter_noise(&r, false);
    let plain = problem.predict_all(&theta).unwrap();
    problem.set_filter_noise(&r, true);
    let filtered = problem.predict_all(&theta).unwrap();
    let heading = problem.oe.outputs.iter().position(|c| *c == uh1h_fit::record::channels::Channel::Psi);
    // (the test holds for the rest to 1e-3 of their excursion)
    for (m, (a, b)) in plain.iter().zip(&filtered).enumerate() {
        for (o, (x, y)) in a.iter().zip(b).enumerate().filter(|(o, _)| Some(*o) != heading) {
            let range = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-6);
            let worst = x.iter().zip(y).fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            assert!(worst < 1e-3 * range, "maneuver {m}, output {o}: {worst:e} of {range:e}");
        }
    }
    // And with turbulence and a small R it corrects: the innovations are
    // smaller than output error's residuals (at the baseline's coefficients,
    // whose error the gusts' states take only in part: measured 0.78 of them).
    for (j, p) in problem.oe.params.iter().enumerate() {
        if matches!(p.kind, ParamKind::Turbulence { .. }) {
            theta[j] = 3.0;
        }
    }
    problem.set_filter_noise(&vec![1e-4; problem.oe.outputs.len()], false);
    let oe = problem.residuals(&theta).unwrap().norm();
    problem.set_filter_noise(&vec![1e-4; problem.oe.outputs.len()], true);
    let fem = problem.residuals(&theta).unwrap().norm();
    assert!(fem < 0.9 * oe, "innovations {fem:e} against output error's residuals {oe:e}");
}

/// The filter reads the measurements, so what an error in a scale factor the
/// data compatibility check cannot pin would move is found by flying the
/// filter again on scaled measurements (`Estimator::scale_residual_change`).
/// A light-turbulence flight read with a 3 % error in `ax_m_s2`'s scale and
/// without: the refit moves as the fit without said, within 0.3 of a standard
/// error and a tenth of the move.  Measured (seed 9090): within 0.14;
/// `stabilizer.H1` +2.62 said against +2.49 moved, `geometry.x_cg` +1.72
/// against +1.83, `geometry.l_H` +1.81 against +1.83.  Output error's formula
/// (the filter's following of the scaled measurements left out) had said, on
/// another such flight, −6.6 for `geometry.x_cg` where the refit moved +2.3.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_filter_says_what_an_unverified_scale_factor_would_move() {
    let dir = tempfile::tempdir().unwrap();
    let truth_file = flightdata("sample-truth.toml");
    let plan = std::fs::read_to_string(flightdata("flight-test-plan.toml")).unwrap();
    let mut fits = Vec::new();
    for k in ["1.0", "0.97"] {
        let p = dir.path().join(format!("plan-{k}.toml"));
        std::fs::write(&p, format!("{plan}\n[sensors]\nscale = {{ ax_m_s2 = {k} }}\n")).unwrap();
        let record = dir.path().join(format!("ax-{k}.mcap"));
        let r = record.to_str().unwrap();
        let args = [
            "synth",
            "--coeffs",
            &truth_file,
            "--plan",
            p.to_str().unwrap(),
            "--seed",
            "9090",
            "--turbulence",
            "light",
        ];
        let (code, _, err) = run(&[&args[..], &["--out", r]].concat());
        assert_eq!(code, 0, "{err}");
        let fem = fit_json(r, &["--method", "filter-error"]);
        assert_eq!(fem["converged"], true, "{}", fem["termination"]);
        fits.push(fem);
    }
    let (base, refit) = (&fits[0], &fits[1]);
    let ax = base["scale_effects"]["channels"].as_array().unwrap().iter().find(|c| c["channel"] == "ax_m_s2").unwrap();
    assert_eq!(ax["scale_unverified"], "not identifiable", "{ax}");
    let mut largest = 0.0f64;
    for (name, c) in base["coefficients"].as_object().unwrap() {
        let se = num(&c["std_error"]);
        let moved = (num(&refit["coefficients"][name]["estimate"]) - num(&c["estimate"])) / se;
        let said = -3.0 * num(&ax["moves_std_errors"][name]);
        eprintln!("{name}: refit moved {moved:+.3}, the fit said {said:+.3} (standard errors)");
        assert!((moved - said).abs() <= 0.3 + 0.1 * said.abs(), "{name}: moved {moved:.3}, said {said:.3}");
        largest = largest.max(said.abs());
    }
    assert!(largest > 1.0, "a 3 % error moves some coefficient visibly: {largest:.2}");
}
