//! Known-good sets: every committed set still holds (the CI guard), and
//! `uh1h-fit check` tells a changed model or set (a metric failure, with its table)
//! from a changed record, an unreadable set or another model version (cannot check).

use std::path::{Path, PathBuf};
use std::process::Command;

use uh1h_fit::acceptance::{self, SetStatus};
use uh1h_fit::coeffs::Coefficients;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn run(args: &[&str]) -> (i32, String, String) {
    super::common::outcome(Command::new(super::common::BIN).args(args).current_dir(ROOT).output().unwrap())
}

/// The sets committed in `fits/` (those with an acceptance).
fn committed() -> Vec<PathBuf> {
    ["fits/tm73254-baseline.toml", "fits/sample-flight.toml"].iter().map(|p| Path::new(ROOT).join(p)).collect()
}

#[test]
fn every_committed_set_holds() {
    for set in committed() {
        let c = acceptance::check(&set);
        assert!(c.kind.is_some(), "{} has no acceptance", set.display());
        let failing: Vec<String> = c
            .failed_rows()
            .map(|r| {
                format!(
                    "{} {} {}: accepted {} now {} limit {}",
                    r.maneuver, r.channel, r.quantity, r.accepted, r.now, r.limit
                )
            })
            .collect();
        assert_eq!(c.status, SetStatus::Holds, "{}\n{}", c.verdict(), failing.join("\n"));
        assert!(c.notes.is_empty(), "{}: {:?}", set.display(), c.notes);
    }
    // And through the command, as a user runs it: every set of fits/, exit 0.
    let (code, out, err) = run(&["check"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("fits/sample-flight.toml: HOLDS") && out.contains("fits/tm73254-baseline.toml: HOLDS"),
        "{out}"
    );
    // From inside fits/, the record is found beside the project all the same.
    let out = Command::new(env!("CARGO_BIN_EXE_uh1h-fit"))
        .args(["check", "sample-flight.toml"])
        .current_dir(Path::new(ROOT).join("fits"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
}

/// A copy of a committed set (with its golden trace) in a temporary `fits/`.
fn copy_set(dir: &Path, name: &str) -> PathBuf {
    let fits = dir.join("fits");
    std::fs::create_dir_all(fits.join("golden")).unwrap();
    let set = fits.join(format!("{name}.toml"));
    std::fs::copy(Path::new(ROOT).join(format!("fits/{name}.toml")), &set).unwrap();
    let golden = golden_of(&set);
    std::fs::copy(Path::new(ROOT).join("fits").join(golden.strip_prefix(&fits).unwrap()), &golden).unwrap();
    set
}

/// The golden trace a set's acceptance names.
fn golden_of(set: &Path) -> PathBuf {
    let c = Coefficients::load(set).unwrap();
    let rel = c.extra("acceptance").and_then(|a| a.get("golden")).and_then(|g| g.get("path")).unwrap();
    set.parent().unwrap().join(rel.as_str().unwrap())
}

/// Rewrite a set file with one coefficient changed (keeping its extra tables).
fn perturb(set: &Path, name: &str, factor: f64) {
    let mut c = Coefficients::load(set).unwrap();
    let v = c.scalar(name).unwrap();
    c.set_scalar(name, v * factor).unwrap();
    let extras: Vec<(&str, toml::Table)> = ["provenance", "acceptance"]
        .into_iter()
        .filter_map(|t| c.extra(t).and_then(|v| v.as_table()).map(|x| (t, x.clone())))
        .collect();
    std::fs::write(set, c.to_toml_string(&extras).unwrap()).unwrap();
}

fn edit(set: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(set).unwrap();
    assert!(text.contains(from), "`{from}` not in {}", set.display());
    std::fs::write(set, text.replacen(from, to, 1)).unwrap();
}

fn status_of(set: &Path) -> (i32, serde_json::Value) {
    let (code, out, err) = run(&["check", "--json", set.to_str().unwrap()]);
    assert!(!err.contains("panicked"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
    super::common::assert_follows_schema("check", &v);
    (code, v["sets"][0].clone())
}

#[test]
fn a_changed_coefficient_fails_with_its_table() {
    let dir = tempfile::tempdir().unwrap();
    let set = copy_set(dir.path(), "sample-flight");
    // The tail rotor's thrust coefficient up 10 %: the yaw responses move.
    perturb(&set, "tail_rotor.T4", 1.10);
    let (code, v) = status_of(&set);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["status"], "fails");
    assert!(v["notes"][0].as_str().unwrap().contains("edited since acceptance"), "{v}");
    let failing: Vec<&serde_json::Value> =
        v["checks"].as_array().unwrap().iter().filter(|r| r["pass"] == false).collect();
    assert!(failing.iter().any(|r| r["channel"] == "r_rad_s" && r["quantity"] == "rms"), "{failing:?}");
    assert!(failing.iter().any(|r| r["quantity"] == "trace"), "{failing:?}");
    // The text output is the table of the failing checks and a verdict.
    let (_, out, _) = run(&["check", set.to_str().unwrap()]);
    assert!(out.contains("FAIL") && out.contains("r_rad_s") && out.contains(": FAILS ("), "{out}");

    // The baseline against §14: the pedal step peak moves out of its printed digits.
    let base = copy_set(dir.path(), "tm73254-baseline");
    perturb(&base, "tail_rotor.T4", 1.10);
    let (code, v) = status_of(&base);
    assert_eq!(code, 1, "{v}");
    assert!(
        v["checks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["maneuver"] == "hover pedal step peak yaw rate" && r["pass"] == false),
        "{v}"
    );
}

#[test]
fn record_set_and_model_problems_are_named_not_scored() {
    let dir = tempfile::tempdir().unwrap();
    // A record that is not there.
    let set = copy_set(dir.path(), "sample-flight");
    edit(&set, "path = \"flightdata/sample-flight.mcap\"", "path = \"flightdata/no-such-flight.mcap\"");
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("record_missing")), "{v}");
    assert!(v["error"].as_str().unwrap().contains("no-such-flight.mcap"), "{v}");

    // A record whose content changed (one byte).
    let set = copy_set(dir.path(), "sample-flight");
    let mut bytes = std::fs::read(Path::new(ROOT).join("flightdata/sample-flight.mcap")).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x01;
    let changed = dir.path().join("changed.mcap");
    std::fs::write(&changed, bytes).unwrap();
    edit(&set, "path = \"flightdata/sample-flight.mcap\"", &format!("path = \"{}\"", changed.display()));
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("record_changed")), "{v}");

    // Another model version.
    let set = copy_set(dir.path(), "sample-flight");
    edit(&set, &format!("model_version = \"{}\"", uh1h_fit::model::MODEL_VERSION), "model_version = \"tm73254-0\"");
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("model_version_mismatch")), "{v}");

    // An unreadable set (a misspelt coefficient) and a malformed acceptance.
    let set = copy_set(dir.path(), "tm73254-baseline");
    edit(&set, "[atmosphere]\n", "[atmosphere]\nrhoo = { value = 1.0, unit = \"slug/ft^3\" }\n");
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("unreadable_set")), "{v}");
    assert!(v["error"].as_str().unwrap().contains("rhoo"), "{v}");
    let set = copy_set(dir.path(), "tm73254-baseline");
    edit(&set, "trace_fraction = 0.01", "trace_fractoin = 0.01");
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("malformed_acceptance")), "{v}");

    // A golden trace edited by hand.
    let set = copy_set(dir.path(), "tm73254-baseline");
    let golden = golden_of(&set);
    let text = std::fs::read_to_string(&golden).unwrap();
    std::fs::write(&golden, text.replacen("hover-pedal-step,1.000,", "hover-pedal-step,1.000,1", 1)).unwrap();
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("golden_trace")), "{v}");

    // A set never accepted: skipped over a folder, an error when named.
    let plain = dir.path().join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    let t = std::fs::read_to_string(Path::new(ROOT).join("fits/tm73254-baseline.toml")).unwrap();
    let c = Coefficients::from_toml_str(&t, "baseline").unwrap();
    std::fs::write(plain.join("x.toml"), c.to_toml_string(&[]).unwrap()).unwrap();
    // A folder with nothing accepted in it: nothing was checked, which is no pass.
    let (code, out, _) = run(&["check", "--fits-dir", plain.to_str().unwrap()]);
    assert_eq!(code, 3, "{out}");
    assert!(out.contains("no accepted sets") && out.contains("nothing was checked"), "{out}");
    let (code, v) = status_of(&plain.join("x.toml"));
    assert_eq!((code, v["status"].as_str()), (3, Some("not_accepted")), "{v}");
    let (_, out, _) = run(&["check", plain.join("x.toml").to_str().unwrap()]);
    assert!(out.contains("NOT ACCEPTED") && !out.contains("no accepted sets"), "{out}");

    // Acceptance tables edited into something that would check nothing, or
    // always pass, are malformed, not passes.
    for (from, to) in [
        ("tolerance = 0.5,", "tolerance = inf,"),
        ("[acceptance.values]\n", "[acceptance.valuesx]\n"),
        ("rate_hz = 10.0", "rate_hz = 0.0"),
    ] {
        let set = copy_set(dir.path(), "tm73254-baseline");
        edit(&set, from, to);
        let (code, v) = status_of(&set);
        assert_eq!((code, v["error_kind"].as_str()), (3, Some("malformed_acceptance")), "{from} -> {to}: {v}");
    }
    let set = copy_set(dir.path(), "sample-flight");
    let text = std::fs::read_to_string(&set).unwrap();
    let start = text.find("[acceptance.metrics.m16-60kt-collective-3211]").unwrap();
    let end = start + text[start..].find("\n\n").unwrap();
    std::fs::write(&set, format!("{}{}", &text[..start], &text[end..])).unwrap();
    let (code, v) = status_of(&set);
    assert_eq!((code, v["error_kind"].as_str()), (3, Some("malformed_acceptance")), "{v}");
}

#[test]
fn accepting_again_says_what_changed() {
    let dir = tempfile::tempdir().unwrap();
    let set = copy_set(dir.path(), "sample-flight");
    // Unchanged: the same metrics, nothing to report.
    let (code, out, err) = run(&["accept", set.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("no change from the previous acceptance"), "{out}");
    // A changed coefficient, accepted under a new name: the changes are listed,
    // the original is untouched, and the new set holds.
    let before = std::fs::read(&set).unwrap();
    perturb(&set, "fuselage.M1", 1.05);
    let (code, out, err) = run(&["accept", set.to_str().unwrap(), "--as", "sample-flight-2"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("coefficients (SHA-256)") && out.contains("RMS") && out.contains("golden trace:"), "{out}");
    let second = dir.path().join("fits/sample-flight-2.toml");
    assert!(golden_of(&second).is_file() && golden_of(&set).is_file());
    let (code, v) = status_of(&second);
    assert_eq!(code, 0, "{v}");
    assert_ne!(std::fs::read(&set).unwrap(), before);
    // Accepting as the name of another set does not replace it, unless forced.
    let base = copy_set(dir.path(), "tm73254-baseline");
    let base_before = std::fs::read(&base).unwrap();
    let (code, _, err) = run(&["accept", base.to_str().unwrap(), "--as", "sample-flight-2"]);
    assert_ne!(code, 0);
    assert!(err.contains("exists and is another set") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&base).unwrap(), base_before);
    assert_eq!(status_of(&second).0, 0, "the other set is intact");
    // Odd names are refused.
    for name in [" ", "a/b", ".hidden", ""] {
        let (code, _, err) = run(&["accept", set.to_str().unwrap(), "--as", name]);
        assert_ne!(code, 0, "--as `{name}`");
        assert!(err.contains("plain name"), "{err}");
    }
    // A set without a record in its provenance needs --check-values.
    let (code, _, err) =
        run(&["accept", concat!(env!("CARGO_MANIFEST_DIR"), "/flightdata/sample-truth.toml"), "--as", "x"]);
    assert_ne!(code, 0);
    assert!(err.contains("--check-values") && !err.contains("panicked"), "{err}");
    assert!(!Path::new(ROOT).join("flightdata/x.toml").exists());
}

/// A fit under the name of an accepted set does not replace it unasked.
#[test]
fn a_fit_does_not_overwrite_an_accepted_set() {
    let dir = tempfile::tempdir().unwrap();
    let set = copy_set(dir.path(), "sample-flight");
    let before = std::fs::read(&set).unwrap();
    let fits = dir.path().join("fits");
    let reports = dir.path().join("reports");
    let (code, _, err) = run(&[
        "fit",
        "flightdata/sample-flight.mcap",
        "--name",
        "sample-flight",
        "--fits-dir",
        fits.to_str().unwrap(),
        "--reports-dir",
        reports.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("is an accepted set") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&set).unwrap(), before);
    assert!(!reports.exists());
}
