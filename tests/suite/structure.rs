//! The model's structure extensions (`flapping`, `inflow`, `delay`) and the
//! search for the one a record needs (`fit --find-structure`): each extension
//! reduces to the report's model as its time constant goes to zero; records
//! flown with an extension are found to need it, its parameter recovered within
//! its bounds and the other coefficients with it; records flown without one
//! need none; and a set's structure is checked on the way in.

use uh1h_fit::coeffs::{Coefficients, Structure};
use uh1h_fit::dynamics::sim::{SampledInputs, SimOptions, simulate_outputs};
use uh1h_fit::model::Uh1h;
use uh1h_fit::state::Controls;
use uh1h_fit::system::Rows;
use uh1h_fit::tm73254::Uh1hSystem;

use super::common::{SIXTY_KT_FT_S, baseline, flightdata, num, run_cli, trimmed};

/// The outputs of a lateral doublet and a pedal step flown from trim by `set`.
fn flown(set: &Coefficients, airspeed_ft_s: f64) -> Rows {
    let model = Uh1h::from_coeffs(set).unwrap();
    let t = trimmed(&model, airspeed_ft_s);
    let samples: Vec<Controls> = (0..=600)
        .map(|k| {
            let ts = k as f64 * 0.01;
            let mut c = t.controls;
            if (1.0..2.0).contains(&ts) {
                c.lat_cyclic_in += 0.4;
            } else if (2.0..3.0).contains(&ts) {
                c.lat_cyclic_in -= 0.4;
            }
            if ts >= 3.5 {
                c.pedal_in += 0.3;
                c.long_cyclic_in += 0.2;
            }
            c
        })
        .collect();
    let inputs = SampledInputs::of_controls(0.0, 0.01, &samples);
    let opts = SimOptions { dt_s: 0.01, ..SimOptions::default() };
    let mut out = Rows::default();
    let sys = Uh1hSystem::new(model, t.environment);
    simulate_outputs(&sys, &t.state.to_array(), t.evaluation.main_rotor.lambda, &inputs, 0.0, 600, &opts, &mut out)
        .unwrap();
    out
}

/// The largest difference of the rates and attitudes (rad/s, rad) between two flights.
fn largest_difference(a: &Rows, b: &Rows) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| (0..6).map(|o| (x[o] - y[o]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max)
}

/// TM-73254 with each extension's time constant going to zero: exactly the
/// report's model at zero, and a difference that shrinks in proportion to the
/// time constant (first order, as a lag or a delay is), in hover and at 60 kt.
#[test]
fn each_extension_with_its_time_constant_going_to_zero_reproduces_the_report_model() {
    for airspeed in [0.0, SIXTY_KT_FT_S] {
        let report = flown(&baseline(), airspeed);
        let with = |tau: f64, which: &str| -> Coefficients {
            let s = match which {
                "flapping" => Structure { tau_flap_s: Some(tau), ..Structure::default() },
                "inflow" => Structure { tau_inflow_s: Some(tau), ..Structure::default() },
                _ => Structure { delay_s: Some([tau, tau, tau, tau]), ..Structure::default() },
            };
            baseline().with_structure(s).unwrap()
        };
        for which in ["flapping", "inflow", "delay"] {
            assert_eq!(flown(&with(0.0, which), airspeed), report, "{which} at zero is the report's model");
            let d: Vec<f64> = [0.04, 0.02, 0.01]
                .iter()
                .map(|&tau| largest_difference(&flown(&with(tau, which), airspeed), &report))
                .collect();
            eprintln!("{which} at {airspeed:.0} ft/s: largest difference at 40, 20, 10 ms: {d:?}");
            assert!(d[0] > 1e-5, "{which}: a 40 ms {which} changes the flight ({:.2e})", d[0]);
            for k in 0..2 {
                let ratio = d[k + 1] / d[k];
                assert!(
                    (0.35..0.65).contains(&ratio),
                    "{which}: halving the time constant scales the difference by {ratio:.3}"
                );
            }
        }
    }
}

/// A set's `[structure]` is checked: an unknown extension, a negative lag and
/// a spec whose structure contradicts the set's are errors that name them.
#[test]
fn bad_structures_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let baseline_text = uh1h_fit::coeffs::BASELINE_TOML;
    let bad = dir.path().join("negative.toml");
    std::fs::write(&bad, format!("{baseline_text}\n[structure]\nflapping = {{ tau_flap_s = -0.1 }}\n")).unwrap();
    let err = Coefficients::load(&bad).unwrap_err().to_string();
    assert!(err.contains("structure.flapping.tau_flap_s") && err.contains("negative.toml"), "{err}");
    let sample = flightdata("sample-flight.mcap");
    let (code, _, err) = run_cli(&["fit", &sample, "--structure", "flaping", "--dry-run", "--no-recording"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("flaping") && err.contains("flapping, inflow, delay"), "{err}");
    let (code, _, err) = run_cli(&["fit", &sample, "--coeffs", bad.to_str().unwrap(), "--dry-run", "--no-recording"]);
    assert_ne!(code, 0);
    assert!(err.contains("tau_flap_s") && !err.contains("panicked"), "{err}");
    // A lag the time step cannot integrate is named before anything is flown.
    let short = dir.path().join("short.toml");
    std::fs::write(&short, format!("{baseline_text}\n[structure]\nflapping = {{ tau_flap_s = 0.005 }}\n")).unwrap();
    let out = dir.path().join("short.csv");
    let (code, _, err) = run_cli(&[
        "sim",
        "--coeffs",
        short.to_str().unwrap(),
        "--step",
        "pedal:0.5@1",
        "--duration",
        "2",
        "--dt",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("tau_flap_s = 0.005 s is too short for the time step 0.01 s"), "{err}");
    assert!(!out.exists(), "nothing is written");
    // A set that carries `inflow`, fitted by a spec whose structure leaves it out.
    let inflow = dir.path().join("inflow.toml");
    std::fs::write(&inflow, format!("{baseline_text}\n[structure]\ninflow = {{ tau_inflow_s = 0.1 }}\n")).unwrap();
    let spec = dir.path().join("spec.toml");
    let default = std::fs::read_to_string(format!("{}/fits/specs/default.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    std::fs::write(&spec, format!("{default}\n[structure]\nextensions = [\"flapping\"]\n")).unwrap();
    let (code, _, err) = run_cli(&[
        "fit",
        &sample,
        "--coeffs",
        inflow.to_str().unwrap(),
        "--spec",
        spec.to_str().unwrap(),
        "--dry-run",
        "--no-recording",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("`inflow`") && err.contains("spec.toml") && err.contains("inflow.toml"), "{err}");
    // A written set keeps its structure, and reads back.
    let s = Structure { tau_flap_s: Some(0.11), delay_s: Some([0.0, 0.05, 0.04, 0.0]), ..Structure::default() };
    let set = baseline().with_structure(s).unwrap();
    let back = Coefficients::from_toml_str(&set.to_toml_string(&[]).unwrap(), "back").unwrap();
    assert_eq!(back.structure(), &s);
    assert_eq!(back, set);
}

/// Fly the plan of the sample flight test with `truth` (seed `seed`) into `dir`.
fn synth(dir: &std::path::Path, truth: &str, seed: u32, name: &str) -> String {
    let out = dir.join(format!("{name}.mcap"));
    let (code, _, err) = run_cli(&[
        "synth",
        "--coeffs",
        truth,
        "--plan",
        &flightdata("flight-test-plan.toml"),
        "--seed",
        &seed.to_string(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    out.to_str().unwrap().to_string()
}

/// The sample's truth with a `[structure]` table.
fn truth_with(dir: &std::path::Path, name: &str, table: &str) -> String {
    let text = std::fs::read_to_string(flightdata("sample-truth.toml")).unwrap();
    let path = dir.join(format!("{name}-truth.toml"));
    std::fs::write(&path, format!("{text}\n[structure]\n{table}\n")).unwrap();
    path.to_str().unwrap().to_string()
}

/// `fit --find-structure --json` of `record` into `dir`: the JSON and the
/// extended set's path, if one was written.
fn search(dir: &std::path::Path, record: &str, name: &str) -> (serde_json::Value, Option<String>) {
    let d = dir.to_str().unwrap();
    let (code, out, err) = run_cli(&[
        "fit",
        record,
        "--name",
        name,
        "--fits-dir",
        d,
        "--reports-dir",
        d,
        "--no-recording",
        "--find-structure",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("fit", &j);
    let set = j["structure_set"].as_str().map(str::to_string);
    (j, set)
}

/// A case of the search: the extension, its `[structure]` line, its parameters' truth.
type Case = (&'static str, &'static str, &'static [(&'static str, f64)]);

/// The extension a record was flown with is the search's first candidate and
/// required; its parameters land within 3.5 of their standard errors of the
/// truth; the extended fit recovers the other coefficients (the plain fit,
/// short of the structure, does not); the search's JSON carries its keys.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_search_finds_the_extension_a_record_was_flown_with() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [Case; 3] = [
        ("flapping", "flapping = { tau_flap_s = 0.12 }", &[("tau_flap_s", 0.12)]),
        ("inflow", "inflow = { tau_inflow_s = 0.15 }", &[("tau_inflow_s", 0.15)]),
        (
            "delay",
            "delay = { collective_s = 0.0, longitudinal_s = 0.06, lateral_s = 0.08, pedal_s = 0.0 }",
            &[("delay.longitudinal_s", 0.06), ("delay.lateral_s", 0.08)],
        ),
    ];
    let truth_set = Coefficients::load(std::path::Path::new(&flightdata("sample-truth.toml"))).unwrap();
    for (k, (name, table, truth)) in cases.iter().enumerate() {
        let truth_path = truth_with(dir.path(), name, table);
        let record = synth(dir.path(), &truth_path, 3 + k as u32, name);
        let (j, set) = search(dir.path(), &record, name);
        let c = &j["structure_candidates"];
        let first = &c[0];
        assert_eq!(first["name"], serde_json::json!(name), "{c:#}");
        assert_eq!(first["required"], serde_json::json!(true), "{first:#}");
        for key in ["p_value", "delta_bic", "parameters", "std_errors", "holdout_theil", "variance_fall"] {
            assert!(first.get(key).is_some(), "{key}: {first}");
        }
        assert!(num(&first["delta_bic"]) < 0.0 && num(&first["p_value"]) < 1e-3, "{first}");
        for (p, want) in truth.iter() {
            let (got, se) = (num(&first["parameters"][p]), num(&first["std_errors"][p]));
            let z = (got - want) / se;
            eprintln!("{name}: {p} {got:.5} ± {se:.5} (truth {want}, {z:+.2} s.e.)");
            assert!(z.abs() < 3.5, "{name}: {p} = {got} ± {se}, truth {want} ({z:+.1} s.e.)");
        }
        // The others are not required.
        for other in c.as_array().unwrap().iter().skip(1) {
            assert_eq!(other["required"], serde_json::json!(false), "{other}");
        }
        // The extended set, written, carries the extension and recovers the
        // coefficients the plain fit could not.
        let set = Coefficients::load(std::path::Path::new(&set.expect("the extended set is written"))).unwrap();
        assert!(set.structure().extensions().iter().any(|e| e.name() == *name), "{:?}", set.structure());
        let plain = Coefficients::load(&dir.path().join(format!("{name}.toml"))).unwrap();
        let estimates = uh1h_fit::coeffs::Provenance::of(&set).unwrap().unwrap().estimates;
        let (mut worst_ext, mut worst_plain) = (0.0f64, 0.0f64);
        for (label, e) in &estimates {
            let Ok(tv) = truth_set.scalar(label) else { continue };
            let Some(se) = e.std_error.filter(|s| *s > 0.0) else { continue };
            let z_ext = (set.scalar(label).unwrap() - tv) / se;
            let z_plain = (plain.scalar(label).unwrap() - tv) / se;
            worst_ext = worst_ext.max(z_ext.abs());
            worst_plain = worst_plain.max(z_plain.abs());
        }
        eprintln!("{name}: worst coefficient error, extended fit {worst_ext:.1} s.e., plain fit {worst_plain:.1}");
        assert!(worst_ext < 5.0, "{name}: the extended fit's worst coefficient is {worst_ext:.1} s.e. from the truth");
        assert!(worst_plain > 2.0 * worst_ext, "{name}: the plain fit is as good ({worst_plain:.1} s.e.)");
    }
}

/// Records flown without an extension (the sample, and two more seeds of its
/// truth) need none: no candidate is required.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_record_the_report_structure_explains_needs_no_extension() {
    let dir = tempfile::tempdir().unwrap();
    let truth = flightdata("sample-truth.toml");
    let records = [
        flightdata("sample-flight.mcap"),
        synth(dir.path(), &truth, 21, "plain21"),
        synth(dir.path(), &truth, 22, "plain22"),
    ];
    for (k, record) in records.iter().enumerate() {
        let (j, set) = search(dir.path(), record, &format!("plain{k}"));
        let c = j["structure_candidates"].as_array().unwrap();
        assert_eq!(c.len(), 3, "every extension is tried: {c:?}");
        for cand in c {
            assert_eq!(cand["required"], serde_json::json!(false), "{record}: {cand:#}");
        }
        assert!(set.is_none(), "no extended set is written");
    }
}

/// `validate`: the truth with flapping passes every maneuver of its record to
/// the sensor noise; the report's structure (the sample's truth, without
/// flapping) leaves residuals several times the noise; the report's baseline
/// fails.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn validate_tells_the_extended_truth_from_the_report_structure() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_with(dir.path(), "flapping", "flapping = { tau_flap_s = 0.12 }");
    let record = synth(dir.path(), &truth, 3, "flapping");
    let d = dir.path().to_str().unwrap();
    let worst = |set: &str| -> (i32, f64) {
        let (code, out, err) =
            run_cli(&["validate", &record, "--coeffs", set, "--json", "--reports-dir", d, "--no-recording"]);
        let j: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {err}"));
        super::common::assert_follows_schema("validate", &j);
        let w = j["maneuvers"].as_array().unwrap().iter().map(|m| num(&m["rms_over_noise"])).fold(0.0, f64::max);
        (code, w)
    };
    let (code, w) = worst(&truth);
    assert_eq!(code, 0, "the extended truth passes every maneuver");
    assert!(w < 1.4, "the extended truth's worst RMS error is {w:.2} times the noise");
    let (_, w_report) = worst(&flightdata("sample-truth.toml"));
    assert!(w_report > 3.0, "without flapping the worst RMS error is only {w_report:.2} times the noise");
    let baseline = format!("{}/fits/tm73254-baseline.toml", env!("CARGO_MANIFEST_DIR"));
    let (code, w_baseline) = worst(&baseline);
    assert_eq!(code, 1, "the report's baseline fails some maneuver (worst RMS {w_baseline:.1} times the noise)");
}

/// The filter-error method takes the extensions (its gain corrects the rotor
/// states too): a record flown with flapping in light turbulence gives the
/// lag back within its bounds.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_filter_error_method_fits_an_extension_in_turbulence() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_with(dir.path(), "flapping", "flapping = { tau_flap_s = 0.12 }");
    let out = dir.path().join("turbulent.mcap");
    let (code, _, err) = run_cli(&[
        "synth",
        "--coeffs",
        &truth,
        "--plan",
        &flightdata("flight-test-plan.toml"),
        "--seed",
        "4",
        "--turbulence",
        "light",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let d = dir.path().to_str().unwrap();
    let (code, json, err) = run_cli(&[
        "fit",
        out.to_str().unwrap(),
        "--method",
        "filter-error",
        "--structure",
        "flapping",
        "--fits-dir",
        d,
        "--reports-dir",
        d,
        "--no-recording",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&json).unwrap();
    let p = &j["coefficients"][uh1h_fit::coeffs::structure::TAU_FLAP];
    assert_eq!(p["unit"], serde_json::json!("s"), "{}", j["coefficients"]);
    let (got, se) = (num(&p["estimate"]), num(&p["std_error"]));
    eprintln!("filter error in light turbulence: tau_flap_s {got:.5} ± {se:.5} (truth 0.12)");
    assert!(((got - 0.12) / se).abs() < 3.0, "tau_flap_s {got} ± {se}");
}

/// A record that needs two extensions (flapping and inflow): each alone leaves
/// the structure short, so its fit runs out of iterations, and the search
/// still requires the larger (its likelihood ratio is a lower bound on the
/// converged one's); searched again from it, the second is found.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_record_that_needs_two_extensions_gets_them_one_search_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_with(dir.path(), "both", "flapping = { tau_flap_s = 0.12 }\ninflow = { tau_inflow_s = 0.15 }");
    let record = synth(dir.path(), &truth, 8, "both");
    let (j, set) = search(dir.path(), &record, "first");
    let first = &j["structure_candidates"][0];
    assert_eq!(first["name"], serde_json::json!("flapping"), "{:#}", j["structure_candidates"]);
    assert_eq!(first["required"], serde_json::json!(true), "{first:#}");
    assert!(set.is_some());
    let d = dir.path().to_str().unwrap();
    let (code, out, err) = run_cli(&[
        "fit",
        &record,
        "--name",
        "second",
        "--fits-dir",
        d,
        "--reports-dir",
        d,
        "--no-recording",
        "--structure",
        "flapping",
        "--find-structure",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let best = &j["structure_candidates"][0];
    assert_eq!(best["name"], serde_json::json!("inflow"), "{:#}", j["structure_candidates"]);
    assert_eq!(best["required"], serde_json::json!(true), "{best:#}");
    let (got, se) = (num(&best["parameters"]["tau_inflow_s"]), num(&best["std_errors"]["tau_inflow_s"]));
    eprintln!("second search: tau_inflow_s {got:.5} ± {se:.5} (truth 0.15)");
    assert!(((got - 0.15) / se).abs() < 3.5, "tau_inflow_s {got} ± {se}");
    let flap = num(&j["coefficients"][uh1h_fit::coeffs::structure::TAU_FLAP]["estimate"]);
    assert!((flap - 0.12).abs() < 0.01, "the first extension's lag in the second fit: {flap}");
}
