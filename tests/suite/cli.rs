//! The command line: the documented outputs, and clean errors on bad input.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_uh1h-fit"))
}

/// Run and return (exit code, stdout, stderr).
fn run(args: &[&str]) -> (i32, String, String) {
    super::common::outcome(bin().args(args).output().expect("the binary runs"))
}

#[track_caller]
fn assert_clean_failure(args: &[&str], needle: &str) {
    let (code, _, err) = run(args);
    assert_ne!(code, 0, "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(err.contains(needle), "{args:?}: expected `{needle}` in: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line cause expected: {err}");
}

#[test]
fn trim_json_has_the_documented_keys() {
    let (code, out, err) = run(&["trim", "--condition", "60kt", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("trim", &v);
    for key in ["collective_in", "long_cyclic_in", "lat_cyclic_in", "pedal_in", "theta_rad", "phi_rad"] {
        assert!(v[key].is_number(), "missing {key}");
    }
    assert!((v["collective_in"].as_f64().unwrap() - 2.86).abs() < 0.005);
}

#[test]
fn trim_weight_changes_the_collective() {
    let (_, light, _) = run(&["trim", "--json"]);
    let (_, heavy, _) = run(&["trim", "--json", "--weight-lb", "8700"]);
    let light: serde_json::Value = serde_json::from_str(&light).unwrap();
    let heavy: serde_json::Value = serde_json::from_str(&heavy).unwrap();
    assert!(heavy["collective_in"].as_f64().unwrap() > light["collective_in"].as_f64().unwrap() + 1.0);
}

#[test]
fn sim_writes_the_record_layout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    let (code, stdout, err) = run(&[
        "sim",
        "--condition",
        "hover",
        "--step",
        "pedal:1in@1s",
        "--duration",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("peak r"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert!(header.starts_with("time_s,collective_in,long_cyclic_in,lat_cyclic_in,pedal_in,p_rad_s,q_rad_s,r_rad_s"));
    assert!(text.contains("# maneuver = step1-pedal, hover, pedal, 1, 3"));
    assert!(text.contains("# gross_weight_lb = 6158"));
    let rows = text.lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(rows, 1 + 301);
}

#[test]
fn bad_inputs_fail_cleanly() {
    assert_clean_failure(&["trim", "--condition", "warp9"], "condition `warp9`");
    assert_clean_failure(&["trim", "--coeffs", "/nonexistent/set.toml"], "/nonexistent/set.toml");
    assert_clean_failure(&["trim", "--weight-lb=-5"], "gross weight");
    assert_clean_failure(&["trim", "--condition", "140kt", "--weight-lb", "9500"], "cannot trim");
    assert_clean_failure(&["sim", "--step", "yaw:1in@1s", "--out", "/tmp/x.csv"], "unknown control `yaw`");
    assert_clean_failure(&["sim", "--dt", "0", "--out", "/tmp/x.csv"], "--dt");
    assert_clean_failure(&["sim", "--out", "/tmp/x.parquet"], "unknown extension");
    assert_clean_failure(&["inspect", "/tmp/nonexistent-record.mcap"], "nonexistent-record.mcap");
    assert_clean_failure(&["inspect", "Cargo.toml"], "unknown extension");
}

#[test]
fn a_coefficient_file_with_an_unknown_key_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    let text = uh1h_fit::coeffs::BASELINE_TOML.replacen("T5 = {", "T55 = { value = 1.0, unit = \"-\" }\nT5 = {", 1);
    std::fs::write(&path, text).unwrap();
    assert_clean_failure(&["trim", "--coeffs", path.to_str().unwrap()], "unknown key `tail_rotor.T55`");
}

#[test]
fn sim_never_leaves_a_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.csv");
    std::fs::write(&out, "precious").unwrap();
    // The trim fails: the existing file is untouched.
    let (code, _, _) = run(&["sim", "--condition", "140kt", "--weight-lb", "9500", "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
}

fn sample() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/flightdata/sample-flight.mcap").to_string()
}

/// `uh1h-fit fit --json`: the documented keys; the fitted set is complete,
/// loadable with `--coeffs`, and says where it came from.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn fit_json_has_the_documented_keys_and_the_fitted_set_loads() {
    let dir = tempfile::tempdir().unwrap();
    let fits = dir.path().join("fits");
    let reports = dir.path().join("reports");
    let (code, out, err) = run(&[
        "fit",
        &sample(),
        "--fits-dir",
        fits.to_str().unwrap(),
        "--reports-dir",
        reports.to_str().unwrap(),
        "--name",
        "t",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("fit", &v);
    let coeffs = v["coefficients"].as_object().expect("coefficients");
    assert_eq!(coeffs.len(), 13);
    for (name, c) in coeffs {
        for key in ["baseline", "estimate", "std_error"] {
            assert!(c[key].is_number(), "{name}.{key}");
        }
    }
    assert!((coeffs["tail_rotor.T4"]["baseline"].as_f64().unwrap() - 14.897).abs() < 1e-9);
    // The review: report, plots and recording in reports/t/.
    for f in ["report.md", "fit.rrd", "plots/m01-60kt-longitudinal-step.svg"] {
        assert!(reports.join("t").join(f).is_file(), "{f}");
    }
    assert_eq!(v["report"].as_str().unwrap(), reports.join("t/report.md").to_str().unwrap());
    let (before, after) = (v["cost_before"].as_f64().unwrap(), v["cost_after"].as_f64().unwrap());
    assert!(after < 0.01 * before, "{before} -> {after}");
    let maneuvers = v["maneuvers"].as_array().unwrap();
    assert_eq!(maneuvers.len(), 16);
    for m in maneuvers {
        let ch = m["channels"].as_object().unwrap();
        for key in ["rms_before", "rms_after", "theil_before", "theil_after"] {
            assert!(ch["p_rad_s"][key].is_number(), "{} p_rad_s.{key}", m["name"]);
        }
    }
    // The set loads and trims; its provenance names the record by hash.
    let set = fits.join("t.toml");
    let text = std::fs::read_to_string(&set).unwrap();
    assert!(text.contains("[provenance]") && text.contains(v["record_sha256"].as_str().unwrap()), "{text}");
    // A fitted set is not accepted because its starting set (the baseline) was.
    assert!(!text.contains("[acceptance"), "the fitted set inherited an acceptance");
    // Accepting it re-flies the fit: every metric then holds exactly.
    let (code, out, err) = run(&["accept", set.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("144 channel metrics over 16 maneuvers"), "{out}");
    let golden: Vec<_> = std::fs::read_dir(fits.join("golden")).unwrap().filter_map(|e| e.ok()).collect();
    assert!(golden.iter().any(|e| e.file_name().to_string_lossy().starts_with("t-")), "no golden trace of t");
    let (code, out, err) = run(&["check", "--json", set.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    let c: serde_json::Value = serde_json::from_str(&out).unwrap();
    for row in c["sets"][0]["checks"].as_array().unwrap() {
        if row["quantity"] == "rms" {
            let (a, n) = (row["accepted"].as_f64().unwrap(), row["now"].as_f64().unwrap());
            assert!((a - n).abs() <= 1e-5 * a, "accepted {a} vs now {n}: {row}");
        }
    }
    // The fit's metrics and the acceptance's agree (same scoring, same flight).
    let p_rms = v["maneuvers"][0]["channels"]["p_rad_s"]["rms_after"].as_f64().unwrap();
    let row = c["sets"][0]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["maneuver"] == v["maneuvers"][0]["name"] && r["channel"] == "p_rad_s" && r["quantity"] == "rms")
        .unwrap()
        .clone();
    assert!((row["now"].as_f64().unwrap() - p_rms).abs() <= 1e-9 * p_rms, "{row} vs {p_rms}");
    let (code, trim, err) = run(&["trim", "--condition", "60kt", "--coeffs", set.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let trim: serde_json::Value = serde_json::from_str(&trim).unwrap();
    assert!(trim["collective_in"].is_number());
    let (code, list, _) = run(&["coeffs", "--coeffs", set.to_str().unwrap()]);
    assert_eq!(code, 0);
    let t4 = coeffs["tail_rotor.T4"]["estimate"].as_f64().unwrap();
    let line = list.lines().find(|l| l.starts_with("tail_rotor.T4 ")).unwrap();
    let listed: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((listed - t4).abs() <= 1e-6 * t4, "{line} vs {t4}");
}

/// The bare `uh1h-fit FILE` is the fit with every default: it writes
/// `fits/<record>-fit.toml` under the working directory.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_bare_command_fits_with_the_default_spec() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin().arg(sample()).current_dir(dir.path()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("tail_rotor.T4") && text.contains("converged"), "{text}");
    assert!(dir.path().join("fits/sample-flight-fit.toml").is_file());
}

/// A fit that fails (a bad spec, a spec that selects no maneuver) leaves an
/// existing fitted set as it was, and says why in one line.
#[test]
fn a_failing_fit_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let fits = dir.path().join("fits");
    std::fs::create_dir_all(&fits).unwrap();
    let set = fits.join("t.toml");
    std::fs::write(&set, "keep me\n").unwrap();
    let spec_text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/fits/specs/default.toml")).unwrap();
    let none = dir.path().join("none.toml");
    std::fs::write(&none, spec_text.replace("include = []", "include = [\"no-such-*\"]")).unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, spec_text.replace("max_iterations = 100", "max_iterations = 100\nmax_iteration = 3")).unwrap();
    let fits_s = fits.to_str().unwrap();
    let reports = dir.path().join("reports");
    let reports_s = reports.to_str().unwrap();
    let sample = sample();
    for (spec, needle) in [(&none, "no maneuver"), (&bad, "max_iteration")] {
        let spec = spec.to_str().unwrap();
        assert_clean_failure(
            &["fit", &sample, "--spec", spec, "--fits-dir", fits_s, "--reports-dir", reports_s, "--name", "t"],
            needle,
        );
        assert_eq!(std::fs::read_to_string(&set).unwrap(), "keep me\n");
    }
    assert_eq!(std::fs::read_dir(&fits).unwrap().count(), 1, "no temporary file is left behind");
    let left: Vec<_> = super::common::walk(&reports).into_iter().filter(|p| p.is_file()).collect();
    assert!(left.is_empty(), "a failed fit leaves no report or recording: {left:?}");
    assert!(!reports.join("t").exists(), "a failed fit leaves no empty run folder");
}

/// A fit that stops at its iteration limit ends with its best iterate: written,
/// and marked "not converged" in the set's provenance, the report and the
/// summary (a compromise between conditions that no one set can match is a
/// finding, not a failure).
#[test]
fn a_fit_at_its_iteration_limit_writes_its_best_iterate_marked_not_converged() {
    let dir = tempfile::tempdir().unwrap();
    let spec_text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/fits/specs/default.toml")).unwrap();
    let one = dir.path().join("one.toml");
    std::fs::write(&one, spec_text.replace("max_iterations = 100", "max_iterations = 2")).unwrap();
    let (fits, reports) = (dir.path().join("fits"), dir.path().join("reports"));
    let (code, out, err) = run(&[
        "fit",
        &sample(),
        "--spec",
        one.to_str().unwrap(),
        "--fits-dir",
        fits.to_str().unwrap(),
        "--reports-dir",
        reports.to_str().unwrap(),
        "--name",
        "t",
        "--no-recording",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Maximum number of iterations reached") && out.contains("marked not converged"), "{out}");
    let set = uh1h_fit::coeffs::Coefficients::load(&fits.join("t.toml")).unwrap();
    let prov = set.extra("provenance").unwrap();
    assert_eq!(prov.get("converged").and_then(|v| v.as_bool()), Some(false));
    assert_eq!(prov.get("iterations").and_then(|v| v.as_integer()), Some(2));
    let report = std::fs::read_to_string(reports.join("t/report.md")).unwrap();
    assert!(report.contains("**Not converged.**"), "{report}");
    // Not a known-good set.
    assert_clean_failure(&["accept", fits.join("t.toml").to_str().unwrap()], "did not converge");
}

#[test]
fn synth_reproduces_the_shipped_sample_byte_for_byte() {
    // The commands that made flightdata/sample-flight.mcap and its companion
    // flightdata/speed-mismatch.mcap (a truth scheduled on airspeed) and
    // flightdata/sweep-flight.mcap (the sweep plan) and
    // flightdata/turbulent-flight.mcap (light Dryden turbulence): the same seed gives the same
    // bytes (the maneuvers are flown in parallel, each from its own random stream
    // drawn in plan order).
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = tempfile::tempdir().unwrap();
    let sweep_plan = format!("{root}/flightdata/sweep-plan.toml");
    for (truth, plan, turbulence, shipped) in [
        ("sample-truth.toml", None, None, "sample-flight.mcap"),
        ("speed-mismatch-truth.toml", None, None, "speed-mismatch.mcap"),
        ("sample-truth.toml", Some(sweep_plan.as_str()), None, "sweep-flight.mcap"),
        ("sample-truth.toml", None, Some("light"), "turbulent-flight.mcap"),
    ] {
        let out = dir.path().join(shipped);
        let truth = format!("{root}/flightdata/{truth}");
        let mut args = vec!["synth", "--coeffs", &truth, "--seed", "11519", "--out", out.to_str().unwrap()];
        if let Some(plan) = plan {
            args.extend(["--plan", plan]);
        }
        if let Some(level) = turbulence {
            args.extend(["--turbulence", level]);
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        let made = std::fs::read(&out).unwrap();
        let want = std::fs::read(format!("{root}/flightdata/{shipped}")).unwrap();
        assert!(
            made == want,
            "synth no longer reproduces flightdata/{shipped} ({} vs {} bytes)",
            made.len(),
            want.len()
        );
    }
}

/// `fit --find-schedule --json`: the candidates, best first, with their p-value,
/// BIC change and values per condition (`hover`, `60kt`).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn find_schedule_json_lists_the_candidates_best_first() {
    let dir = tempfile::tempdir().unwrap();
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/quick-spec.toml");
    let (code, out, err) = run(&[
        "fit",
        &sample(),
        "--spec",
        spec,
        "--find-schedule",
        "--json",
        "--dry-run",
        "--fits-dir",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("fit", &v);
    let list = v["schedule_candidates"].as_array().expect("schedule_candidates");
    // Three free coefficients scheduled, two structure switches freed.
    assert_eq!(list.len(), 5, "{list:?}");
    let mut last = 0.0;
    for c in list {
        let p = c["p_value"].as_f64().unwrap_or_else(|| panic!("{c}"));
        assert!((0.0..=1.0).contains(&p) && p >= last, "best first: {list:?}");
        last = p;
        assert!(c["delta_bic"].is_number() && c["name"].is_string(), "{c}");
        // Both statistics: the score test of every candidate, and whether it was refitted.
        assert!(c["score_p_value_single"].is_number() && c["refitted"].is_boolean(), "{c}");
    }
    let t4 = list.iter().find(|c| c["name"] == "tail_rotor.T4").unwrap();
    assert!(t4["values"]["hover"].is_number() && t4["values"]["60kt"].is_number(), "{t4}");
    assert!(v["conditions"]["p_value"].is_number() && v["conditions"]["disagree"].is_boolean());
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "--dry-run writes nothing");
}

/// `--refit-all` belongs to the schedule search: alone it is refused, naming
/// the flag it needs, before anything is read or fitted.
#[test]
fn refit_all_without_the_schedule_search_is_refused() {
    let (code, out, err) = run(&["fit", &sample(), "--refit-all", "--dry-run"]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(err.contains("--find-schedule"), "{err}");
}

/// `uh1h-fit pareto --json`: the documented keys per point, from all-forward to
/// all-hover; with a run folder, the report, its plot and the recording.
#[test]
fn pareto_json_has_the_documented_keys_and_writes_its_review() {
    let dir = tempfile::tempdir().unwrap();
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/quick-spec.toml");
    let reports = dir.path().join("reports");
    let (code, out, err) = run(&[
        "pareto",
        &sample(),
        "--spec",
        spec,
        "--points",
        "3",
        "--json",
        "--reports-dir",
        reports.to_str().unwrap(),
        "--run",
        "p",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("pareto", &v);
    let points = v["points"].as_array().expect("points");
    assert!(points.len() >= 3);
    assert_eq!(points[0]["weight_hover"].as_f64(), Some(0.0));
    assert_eq!(points.last().unwrap()["weight_hover"].as_f64(), Some(1.0));
    for p in points {
        for key in ["weight_hover", "cost_hover", "cost_60kt", "price_hover", "price_60kt"] {
            assert!(p[key].is_number(), "{key}: {p}");
        }
        assert!(p["coefficients"]["tail_rotor.T4"].is_number(), "{p}");
        assert!(p["part60"]["hover"]["checks"].is_number(), "{p}");
    }
    for f in ["pareto.md", "pareto.svg", "pareto.rrd", "report.html"] {
        assert!(reports.join("p").join(f).is_file(), "{f}");
    }
    assert_clean_failure(&["pareto", &sample(), "--points", "2"], "--points");
    // A record of one condition (written by the Python mcap library) has no front.
    let one = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/python-convention.mcap");
    assert_clean_failure(&["pareto", one, "--dry-run"], "needs hover and forward-flight maneuvers");
}

/// A scheduled set is a coefficient set everywhere: `sim` (and its trim) takes it
/// at its condition, and a fit that schedules a coefficient writes a set that
/// `accept` signs off and `check` re-flies.
#[test]
fn a_scheduled_set_is_flown_accepted_and_checked() {
    let root = env!("CARGO_MANIFEST_DIR");
    let truth = format!("{root}/flightdata/speed-mismatch-truth.toml");
    // A pedal step flown at each condition: the scheduled truth flies as the set
    // with T4 at that condition's value, and the two values fly differently.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(&truth).unwrap();
    let at = |v: &str| {
        let body: String = text.split("\n[[schedule]]").next().unwrap().to_string();
        let body = body.replace(
            "T4 = { value = 17.5, unit = \"lb/(ft/s)\"",
            &format!("T4 = {{ value = {v}, unit = \"lb/(ft/s)\""),
        );
        assert!(body.contains(&format!("T4 = {{ value = {v},")), "the truth's T4 line");
        let path = dir.path().join(format!("t4-{v}.toml"));
        std::fs::write(&path, body).unwrap();
        path.display().to_string()
    };
    let flown = |coeffs: &str, cond: &str| -> Vec<String> {
        let out = dir.path().join("s.csv");
        let (code, _, err) = run(&[
            "sim",
            "--coeffs",
            coeffs,
            "--condition",
            cond,
            "--step",
            "pedal:0.5in@1s",
            "--duration",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        std::fs::read_to_string(&out).unwrap().lines().filter(|l| !l.starts_with('#')).map(str::to_string).collect()
    };
    let (low, high) = (at("15.8"), at("17.5"));
    for cond in ["hover", "60kt"] {
        assert_ne!(flown(&low, cond), flown(&high, cond), "T4 moves the response at {cond}");
    }
    assert_eq!(flown(&truth, "hover"), flown(&low, "hover"));
    assert_eq!(flown(&truth, "60kt"), flown(&high, "60kt"));
    // Fit with T4 scheduled, accept, check.
    let spec = dir.path().join("spec.toml");
    let quick = std::fs::read_to_string(format!("{root}/tests/fixtures/quick-spec.toml")).unwrap();
    std::fs::write(
        &spec,
        format!("{quick}\n[[schedule]]\nname = \"tail_rotor.T4\"\non = \"airspeed_kt\"\npoints = [0, 60]\n"),
    )
    .unwrap();
    let fits = dir.path().join("fits");
    let (code, _, err) = run(&[
        "fit",
        &format!("{root}/flightdata/speed-mismatch.mcap"),
        "--spec",
        spec.to_str().unwrap(),
        "--name",
        "sch",
        "--fits-dir",
        fits.to_str().unwrap(),
        "--reports-dir",
        dir.path().join("r").to_str().unwrap(),
        "--no-recording",
    ]);
    assert_eq!(code, 0, "{err}");
    let set = fits.join("sch.toml");
    let fitted = uh1h_fit::coeffs::Coefficients::load(&set).unwrap();
    assert!(fitted.schedule("tail_rotor.T4").is_some());
    let (code, out, err) = run(&["accept", set.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = run(&["check", set.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("HOLDS"), "{out}");
}
