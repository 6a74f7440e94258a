//! Proof of match (`uh1h-fit validate`): the truth flown against its own record
//! passes, the report's baseline does not, and a fitted set validated on the
//! record it was fitted to reproduces its fit.

use super::common::{flightdata, num, run_cli};

fn validate_json(args: &[&str]) -> (i32, serde_json::Value, String) {
    let (code, out, err) = run_cli(args);
    let j = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}\n{err}"));
    (code, j, err)
}

/// The sample record's truth passes every maneuver (exit 0), the report's
/// baseline does not (exit 1), with the documented keys and the report, its
/// plots and the recording written.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_truth_passes_its_record_and_the_baseline_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let reports = dir.path().to_str().unwrap();
    let sample = flightdata("sample-flight.mcap");
    let truth = flightdata("sample-truth.toml");
    let (code, j, err) = validate_json(&["validate", &sample, "--coeffs", &truth, "--json", "--reports-dir", reports]);
    assert_eq!(code, 0, "{j:#}\n{err}");
    let ms = j["maneuvers"].as_array().unwrap();
    assert_eq!(ms.len(), 16, "every maneuver of the record is flown");
    for m in ms {
        for key in ["name", "condition", "theil", "rms", "part60_pass", "pass", "primary", "residuals_white"] {
            assert!(m.get(key).is_some(), "maneuver without `{key}`: {m}");
        }
        assert!(num(&m["theil"]) < 0.25, "{m}");
        // The truth explains the flight to the sensor noise.
        assert!((0.7..1.4).contains(&num(&m["rms_over_noise"])), "{m}");
        assert_ne!(m["part60_pass"], serde_json::json!(false), "{m}");
    }
    // Steps carry a Part 60 verdict, multisteps none.
    assert!(ms.iter().any(|m| m["part60_pass"] == serde_json::json!(true)));
    assert!(ms.iter().any(|m| m["part60_pass"].is_null()));
    assert_eq!(j["summary"]["passed"], serde_json::json!(16));
    assert_eq!(j["summary"]["all_pass"], serde_json::json!(true));
    let report = j["report"].as_str().unwrap();
    let text = std::fs::read_to_string(report).unwrap();
    assert!(text.contains("16 of 16 maneuvers pass"), "{text}");
    let run = std::path::Path::new(report).parent().unwrap();
    assert!(run.join("validate.rrd").exists());
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert_eq!(html.matches("<figure").count(), 16, "every maneuver's plot inline");
    assert!(std::fs::read_dir(run.join("plots")).unwrap().count() >= 16);

    let baseline = format!("{}/fits/tm73254-baseline.toml", env!("CARGO_MANIFEST_DIR"));
    let (code, j, _) = validate_json(&["validate", &sample, "--coeffs", &baseline, "--json", "--reports-dir", reports]);
    assert_eq!(code, 1, "the baseline fails some maneuver: {j:#}");
    let passed = j["summary"]["passed"].as_u64().unwrap();
    let worst = j["maneuvers"].as_array().unwrap().iter().map(|m| num(&m["rms_over_noise"])).fold(0.0, f64::max);
    assert!(worst > 3.0, "the baseline's worst RMS error is {worst:.1} times the noise");
    assert!(passed < 16, "{passed} of 16 pass with the baseline");
    eprintln!("baseline: {passed} of 16 maneuvers pass, mean Theil {}", j["summary"]["mean_theil"]);
}

/// A set fitted to the sample record, validated on it, gives each maneuver the
/// fit's own figures back (its initial conditions and biases re-estimated with
/// the coefficients held land where the fit left them).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_fitted_set_validated_on_its_own_record_reproduces_its_fit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let sample = flightdata("sample-flight.mcap");
    let (code, out, err) =
        run_cli(&["fit", &sample, "--fits-dir", d, "--reports-dir", d, "--name", "own", "--no-recording", "--json"]);
    assert_eq!(code, 0, "{err}");
    let fit: serde_json::Value = serde_json::from_str(&out).unwrap();
    let set = dir.path().join("own.toml");
    let (code, v, err) = validate_json(&[
        "validate",
        &sample,
        "--coeffs",
        set.to_str().unwrap(),
        "--json",
        "--reports-dir",
        d,
        "--no-recording",
    ]);
    assert!(code == 0 || code == 1, "{err}");
    let fitted = fit["maneuvers"].as_array().unwrap();
    let validated = v["maneuvers"].as_array().unwrap();
    assert_eq!(fitted.len(), validated.len());
    for m in validated {
        let name = m["name"].as_str().unwrap();
        let f = fitted.iter().find(|f| f["name"] == m["name"]).unwrap();
        let primary = m["primary"].as_str().unwrap();
        let (a, b) = (num(&f["channels"][primary]["theil_after"]), num(&m["theil"]));
        assert!((a - b).abs() <= 1e-3 * a.max(1e-3) + 1e-5, "{name}: fit Theil {a}, validation {b}");
        let (a, b) = (num(&f["channels"][primary]["rms_after"]), num(&m["rms"]));
        assert!((a - b).abs() <= 2e-3 * a + 1e-9, "{name}: fit RMS {a}, validation {b}");
    }
}

/// A set that cannot be read, and a record with nothing to validate on, are
/// one-line errors naming the thing.
#[test]
fn bad_input_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[main_rotor.constants]\nno_such_key = 1.0\n").unwrap();
    let sample = flightdata("sample-flight.mcap");
    let (code, _, err) = run_cli(&["validate", &sample, "--coeffs", bad.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("no_such_key") && !err.contains("panicked"), "{err}");
    let (code, _, err) = run_cli(&["validate", &sample, "--coeffs", "no/such/set.toml"]);
    assert_ne!(code, 0);
    assert!(err.contains("no/such/set.toml") && !err.contains("panicked"), "{err}");
}

/// The spec of `fits/specs/default.toml` with `tail_rotor.T4` its only free
/// coefficient (no ties).
fn spec_freeing_t4_only() -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/fits/specs/default.toml")).unwrap();
    let head = &text[..text.find("[[free]]").unwrap()];
    let tail = &text[text.find("[biases]").unwrap()..];
    format!("{head}[[free]]\nname = \"tail_rotor.T4\"\nmin = 3.0\nmax = 60.0\n\n{tail}")
}

/// `fit --holdout 3211` fits the other maneuvers and validates the fitted set on
/// the 3-2-1-1s: with the default spec they match as the fitted ones do (no
/// finding); with one coefficient free, the held-out residuals stay colored and
/// the fit says, in the JSON, the summary and the report, that the model, not
/// noise, limits the match.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_holdout_reports_the_held_out_figures_and_says_when_the_model_limits_the_match() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let sample = flightdata("sample-flight.mcap");
    let base = ["fit", &sample, "--holdout", "3211", "--fits-dir", d, "--reports-dir", d, "--no-recording"];
    let (code, out, err) = run_cli(&[&base[..], &["--json", "--name", "full"]].concat());
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let h = &j["holdout"];
    assert_eq!(h["shape"], "3211");
    assert_eq!(h["maneuvers"].as_array().unwrap().len(), 4, "{h:#}");
    assert_eq!(j["maneuvers"].as_array().unwrap().len(), 12, "the fit leaves the 3211s out");
    assert!(j["maneuvers"].as_array().unwrap().iter().all(|m| m["shape"] != "3211"));
    let ratio = num(&h["theil_ratio"]);
    assert!(ratio < 2.0, "held out / fitted Theil {ratio}");
    assert!(h["findings"].as_array().unwrap().is_empty(), "{:#}", h["findings"]);
    assert_eq!(h["summary"]["all_pass"], true);

    let spec = dir.path().join("spec-t4-only.toml");
    std::fs::write(&spec, spec_freeing_t4_only()).unwrap();
    let (code, out, err) =
        run_cli(&[&base[..], &["--json", "--name", "t4", "--spec", spec.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let findings = j["holdout"]["findings"].as_array().unwrap();
    assert!(findings.iter().any(|f| f.as_str().unwrap().contains("stay colored")), "{findings:?}");
    let report = std::fs::read_to_string(j["report"].as_str().unwrap()).unwrap();
    assert!(report.contains("## Held-out maneuvers (3211)") && report.contains("stay colored"), "{report}");
    let (_, out, _) = run_cli(&[&base[..], &["--name", "t4", "--spec", spec.to_str().unwrap()]].concat());
    assert!(out.contains("held out: 4 3211 maneuvers") && out.contains("warning: the residuals"), "{out}");
    // A shape the record does not have is an error naming it.
    let (code, _, err) = run_cli(&["fit", &sample, "--holdout", "other", "--dry-run"]);
    assert_ne!(code, 0);
    assert!(err.contains("no other maneuver to hold out"), "{err}");
    let (code, _, err) = run_cli(&["fit", &sample, "--holdout", "sweep", "--dry-run"]);
    assert_ne!(code, 0);
    assert!(err.contains("not a maneuver shape"), "{err}");
}

/// A set that cannot fly some of the record's maneuvers (here `fuselage.M1` at
/// 5.0, where the model has no level trim at 60 kt, as a fit to hover alone
/// may leave it) is judged on the others: those it cannot fly fail, each with
/// what failed, in the table, the JSON and the report, and the exit is 1, not
/// an error.
#[test]
fn maneuvers_a_set_cannot_fly_fail_and_the_others_are_judged() {
    let dir = tempfile::tempdir().unwrap();
    let reports = dir.path().join("reports");
    let truth = std::fs::read_to_string(flightdata("sample-truth.toml")).unwrap();
    let (head, tail) = truth.split_once("\nM1 = ").expect("the truth sets fuselage.M1");
    let rest = tail.split_once('\n').map_or("", |(_, r)| r);
    let set = dir.path().join("m1-high.toml");
    std::fs::write(&set, format!("{head}\nM1 = {{ value = 5.0, unit = \"ft*lb/(ft/s)^2\" }}\n{rest}")).unwrap();
    let sample = flightdata("sample-flight.mcap");
    let args = ["validate", &sample, "--coeffs", set.to_str().unwrap(), "--json", "--no-recording", "--reports-dir"];
    let (code, j, err) = validate_json(&[&args[..], &[reports.to_str().unwrap()]].concat());
    assert_eq!(code, 1, "{j:#}\n{err}");
    let ms = j["maneuvers"].as_array().unwrap();
    assert_eq!(ms.len(), 16, "every maneuver is judged: {j:#}");
    for m in ms {
        let hover = m["condition"] == "hover";
        if hover {
            assert!(m["unflown"].is_null() && num(&m["theil"]).is_finite(), "{m}");
        } else {
            let why = m["unflown"].as_str().unwrap_or_else(|| panic!("a 60 kt maneuver flown: {m}"));
            assert!(why.contains("cannot be trimmed") && why.contains(m["name"].as_str().unwrap()), "{why}");
            assert_eq!(m["pass"], serde_json::json!(false));
            assert!(m["theil"].is_null(), "{m}");
        }
    }
    assert!(j["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("cannot fly 8 of the 16")));
    let text = std::fs::read_to_string(j["report"].as_str().unwrap()).unwrap();
    assert!(text.contains("**fail**: the set cannot fly it"), "{text}");
}
