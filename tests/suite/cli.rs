//! The command line: the documented outputs, and clean errors on bad input.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_uh1h-fit"))
}

/// Run and return (exit code, stdout, stderr).
fn run(args: &[&str]) -> (i32, String, String) {
    let out = bin().args(args).output().expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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
