//! Models the user writes (`fit --model`): a research aircraft's short-period
//! derivative model and a pitch-rate equivalent system, each flown by the
//! tool's own simulation through 3211s and doublets of an elevator (a channel
//! beyond the convention) at 130 m/s (beyond the UH-1H's plausible airspeed),
//! written to CSV with sensor noise, and identified from a start 30-60 % off:
//! the derivatives, and the transfer function's modes and delay, come back
//! within their bounds at several seeds.  And a bad model file is an error
//! that names the file, the line and the thing.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde_json::Value;
use uh1h_fit::dynamics::sim::{SampledInputs, SimOptions, simulate};
use uh1h_fit::linear::{ConditionConstants, LinearModel, LinearSet, ModelFile, isa_density_kg_m3};
use uh1h_fit::record::channels::{Channel, M_PER_FT};
use uh1h_fit::record::condition::Condition;
use uh1h_fit::record::{FlightRecord, ManeuverMarker, Provenance};
use uh1h_fit::state::Axis;
use uh1h_fit::system::{Model, ParameterSet, Rows};

use crate::common::{BIN, outcome};

/// The true airspeed of the test point, m/s.
const V_M_S: f64 = 130.0;

/// The short-period model's file, its parameters starting at `values`
/// (Za, Zde, Ma, Mq, Mde).
fn short_period(values: [f64; 5]) -> String {
    let [za, zde, ma, mq, mde] = values;
    format!(
        r#"# A short-period model: alpha and q from the elevator.
[model]
name = "short-period"
states = ["alpha_rad", "q_rad_s"]
inputs = ["elevator_rad"]
outputs = ["alpha_rad", "q_rad_s", "az_m_s2"]

[parameters]
Za = {{ value = {za}, min = -5.0, max = 0.0, unit = "1/s" }}
Zde = {{ value = {zde}, min = -2.0, max = 2.0, unit = "1/s" }}
Ma = {{ value = {ma}, min = -20.0, max = 5.0, unit = "1/s^2" }}
Mq = {{ value = {mq}, min = -10.0, max = 0.0, unit = "1/s" }}
Mde = {{ value = {mde}, min = -30.0, max = 0.0, unit = "1/s^2" }}

[derivatives.alpha_rad]
alpha_rad = "Za"
q_rad_s = 1
elevator_rad = "Zde"

[derivatives.q_rad_s]
alpha_rad = "Ma"
q_rad_s = "Mq"
elevator_rad = "Mde"

# The normal specific force, body z down: V (alpha' - q)
[outputs.az_m_s2]
alpha_rad = "V_m_s*Za"
elevator_rad = "V_m_s*Zde"

[fit]
method = "output_error"
initial_conditions = ["alpha_rad", "q_rad_s"]

[limits]
airspeed_m_s = [30.0, 250.0]
"#
    )
}

/// The pitch-rate equivalent system's file: q/de = K (s + L) / (s^2 + 2 zeta
/// omega s + omega^2) e^(-tau s), starting at `values` (K, L, zeta, omega,
/// tau).
fn equivalent_system(values: [f64; 5]) -> String {
    let [k, l, zeta, omega, tau] = values;
    format!(
        r#"[model]
name = "pitch-loes"
form = "transfer_function"
input = "elevator_rad"
output = "q_rad_s"
numerator = ["K", "K*L"]
denominator = [1, "2*zeta*omega", "omega^2"]

[parameters]
K = {{ value = {k}, min = -30.0, max = 0.0 }}
L = {{ value = {l}, min = 0.05, max = 5.0, unit = "1/s" }}
zeta = {{ value = {zeta}, min = 0.05, max = 2.0 }}
omega = {{ value = {omega}, min = 0.3, max = 10.0, unit = "rad/s" }}

[delays]
elevator_rad = {{ value = {tau}, max = 0.3 }}

[fit]
method = "output_error"
"#
    )
}

/// The elevator, rad: a trim of -0.02 and, in each 14 s maneuver after 2 s
/// of trim, a 3211 (maneuvers 1 and 3) or a doublet (2) of 0.02 rad, its
/// unit 0.5 s.
fn elevator(t_s: f64) -> f64 {
    let (k, phase) = ((t_s / 14.0).floor() as usize, t_s % 14.0 - 2.0);
    let unit = 0.5;
    let d = if k % 2 == 0 {
        match phase / unit {
            p if (0.0..3.0).contains(&p) => 1.0,
            p if (3.0..5.0).contains(&p) => -1.0,
            p if (5.0..6.0).contains(&p) => 1.0,
            p if (6.0..7.0).contains(&p) => -1.0,
            _ => 0.0,
        }
    } else {
        match phase / unit {
            p if (0.0..2.0).contains(&p) => 1.0,
            p if (2.0..4.0).contains(&p) => -1.0,
            _ => 0.0,
        }
    };
    -0.02 + 0.02 * d
}

/// Three maneuvers of `file`'s model at `truth` flown at 100 Hz, with white
/// noise of `sigma` (record units, per output) from `seed`, about a trim of
/// alpha 0.05 rad and az -9.81 m/s^2: the record, its maneuvers marked.
fn flown(file: &str, truth: &[(&str, f64)], delay_s: Option<f64>, sigma: &[f64], seed: u64) -> FlightRecord {
    let file = Arc::new(ModelFile::from_toml_str(file, "the truth").unwrap());
    let rho = isa_density_kg_m3(0.0);
    let model = LinearModel {
        file: file.clone(),
        conditions: vec![ConditionConstants::of(250.0, V_M_S / M_PER_FT, rho, 0.0, 0.0)],
    };
    let mut set = LinearSet::of(file.clone());
    for (name, v) in truth {
        set.set_value(name, *v).unwrap();
    }
    if let Some(d) = delay_s {
        set.set_input_delay(0, d).unwrap();
    }
    let dynamics = model.dynamics(&set, 250.0).unwrap();
    let (dt, n) = (0.01, 4200);
    let t_s: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let de: Vec<f64> = t_s.iter().map(|t| elevator(*t)).collect();
    let deltas = Rows::from_rows(1, de.iter().map(|d| [d + 0.02])).unwrap();
    let nx = file.states.len();
    let traj = simulate(
        &dynamics,
        &vec![0.0; nx],
        f64::NAN,
        &SampledInputs::new(0.0, dt, deltas),
        0.0,
        n - 1,
        &SimOptions::default(),
    )
    .unwrap();
    let mut rng = uh1h_fit::rng::Rng::new(seed);
    let mut channels: BTreeMap<Channel, Vec<f64>> = BTreeMap::new();
    let elevator = Channel::of_name("elevator_rad").unwrap();
    channels.insert(elevator, de);
    for (o, c) in file.outputs.iter().enumerate() {
        let trim = match c.name() {
            "alpha_rad" => 0.05,
            "az_m_s2" => -9.81 / M_PER_FT,
            _ => 0.0,
        };
        let s = sigma[o] / c.record_per_model();
        channels.insert(*c, traj.outputs.column(o).iter().map(|y| trim + y + s * rng.normal()).collect());
    }
    channels.insert(Channel::Airspeed, vec![V_M_S / M_PER_FT; n]);
    let markers = (0..3)
        .map(|i| ManeuverMarker {
            name: format!("m{}-{}", i + 1, if i % 2 == 0 { "3211" } else { "doublet" }),
            condition: Condition::Unknown,
            axis: Axis::Longitudinal,
            start_s: 14.0 * i as f64 + 2.0,
            end_s: 14.0 * i as f64 + 13.9,
            airspeed_kt: None,
        })
        .collect();
    FlightRecord {
        source: "a linear model's flight".into(),
        t_s,
        dt_s: dt,
        channels,
        metadata: Default::default(),
        markers,
        runs: std::iter::once(0..n).collect(),
        provenance: Provenance::default(),
        clock_origin_ns: 0,
    }
}

/// `fit --model` of `record` from the model file `start`, its JSON.
fn fit(dir: &std::path::Path, record: &FlightRecord, start: &str) -> Value {
    let csv = dir.join("flight.csv");
    std::fs::write(&csv, record.to_csv(&[])).unwrap();
    let model = dir.join("model.toml");
    std::fs::write(&model, start).unwrap();
    let out = std::process::Command::new(BIN)
        .args(["fit", csv.to_str().unwrap(), "--model", model.to_str().unwrap(), "--json", "--no-recording"])
        .args([
            "--fits-dir",
            dir.join("fits").to_str().unwrap(),
            "--reports-dir",
            dir.join("reports").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let (code, stdout, stderr) = outcome(out);
    assert_eq!(code, 0, "{stderr}");
    serde_json::from_str(&stdout).unwrap()
}

/// Estimate `name` of a fit's JSON, and its standard error.
fn estimate(j: &Value, section: &str, name: &str) -> (f64, f64) {
    let p = &j[section][name];
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    (num(&p["estimate"]), num(&p["std_error"]))
}

#[test]
fn a_derivative_model_is_recovered_within_its_bounds() {
    let truth = [("Za", -1.2), ("Zde", -0.15), ("Ma", -4.0), ("Mq", -1.5), ("Mde", -6.0)];
    let start = short_period([-0.6, -0.05, -2.0, -0.8, -3.0]);
    for seed in [1, 2, 3] {
        let dir = tempfile::tempdir().unwrap();
        let record = flown(&short_period(truth.map(|t| t.1)), &truth, None, &[0.002, 0.003, 0.2], seed);
        let j = fit(dir.path(), &record, &start);
        assert_eq!(j["converged"], true, "seed {seed}: {}", j["termination"]);
        assert_eq!(j["maneuvers"].as_array().map(Vec::len), Some(3), "the three marked maneuvers");
        for (name, want) in truth {
            let (v, se) = estimate(&j, "coefficients", name);
            let z = (v - want) / se;
            assert!(z.abs() < 3.5, "seed {seed}: {name} {v} ± {se} against {want} (z {z:.2})");
            assert!(se < 0.1 * want.abs(), "seed {seed}: {name} pinned to 10 % ({se})");
        }
        // The fitted model file reads back as a model file, at the estimates.
        let written = ModelFile::load(std::path::Path::new(j["fitted_set"].as_str().unwrap())).unwrap();
        let (za, _) = estimate(&j, "coefficients", "Za");
        assert_eq!(written.parameter("Za").unwrap().value, za);
        assert!(written.text.contains("[provenance]") && written.text.contains("# A short-period model"));
        let report = std::fs::read_to_string(j["report"].as_str().unwrap()).unwrap();
        assert!(report.contains("| model structure | the model's own |") && report.contains("Mde"));
        // The fitted model flies another flight of the truth (`validate --model`): every maneuver passes.
        let other = dir.path().join("other.csv");
        let again = flown(&short_period(truth.map(|t| t.1)), &truth, None, &[0.002, 0.003, 0.2], seed + 100);
        std::fs::write(&other, again.to_csv(&[])).unwrap();
        let out = std::process::Command::new(BIN)
            .args(["validate", other.to_str().unwrap(), "--model", j["fitted_set"].as_str().unwrap(), "--json"])
            .args(["--reports-dir", dir.path().join("reports").to_str().unwrap(), "--no-recording"])
            .output()
            .unwrap();
        let (code, stdout, stderr) = outcome(out);
        assert_eq!(code, 0, "{stdout}{stderr}");
        let v: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["summary"]["all_pass"], true, "{v}");
        crate::common::assert_follows_schema("validate", &v);
    }
}

#[test]
fn an_equivalent_systems_modes_and_delay_are_recovered() {
    let (k, l, zeta, omega, tau) = (-6.0, 1.2, 0.5, 2.5, 0.08);
    let truth = [("K", k), ("L", l), ("zeta", zeta), ("omega", omega)];
    let start = equivalent_system([-3.5, 0.7, 0.8, 1.6, 0.02]);
    for seed in [4, 5] {
        let dir = tempfile::tempdir().unwrap();
        let record = flown(&equivalent_system([k, l, zeta, omega, tau]), &truth, Some(tau), &[0.003], seed);
        let j = fit(dir.path(), &record, &start);
        assert_eq!(j["converged"], true, "seed {seed}: {}", j["termination"]);
        for (name, want) in truth {
            let (v, se) = estimate(&j, "coefficients", name);
            assert!(((v - want) / se).abs() < 3.5, "seed {seed}: {name} {v} ± {se} against {want}");
        }
        let (d, se) = estimate(&j, "nuisance_parameters", "delay.elevator_rad");
        assert!(((d - tau) / se).abs() < 3.5 && se < 0.01, "seed {seed}: delay {d} ± {se} against {tau}");
    }
}

#[test]
fn a_bad_model_file_names_the_file_the_line_and_the_thing() {
    let good = short_period([-1.2, -0.15, -4.0, -1.5, -6.0]);
    assert!(ModelFile::from_toml_str(&good, "good.toml").is_ok());
    let cases: [(&str, &str, &str); 8] = [
        ("Za = { value = -1.2", "Za = { value = -1.2, nonsense = 1", "unknown field `nonsense`"),
        ("alpha_rad = \"Za\"", "alpha_rad = \"Za * Cmq\"", "`Cmq` is neither a parameter nor a constant"),
        ("alpha_rad = \"Za\"", "alpha_rad = \"(Za\"", "not closed"),
        ("elevator_rad = \"Zde\"", "flaps_rad = \"Zde\"", "`flaps_rad` is neither a state nor an input"),
        ("inputs = [\"elevator_rad\"]", "inputs = [\"Elevator-deg\"]", "`Elevator-deg` is not a channel name"),
        ("[parameters]", "[parameters]\nV_m_s = 3.0", "`V_m_s` is a constant of the flight condition"),
        ("[parameters]", "[constants]\nMq = 2.0\n[parameters]", "`Mq` is named twice"),
        ("min = -5.0, max = 0.0, unit = \"1/s\" }", "min = 0.0, max = -5.0, unit = \"1/s\" }", "min < max"),
    ];
    for (from, to, says) in cases {
        let text = good.replacen(from, to, 1);
        assert_ne!(text, good, "{from}");
        let e = ModelFile::from_toml_str(&text, "bad.toml").unwrap_err().to_string();
        assert!(e.starts_with("model file bad.toml, line "), "{e}");
        assert!(e.contains(says), "{e} should say {says}");
        // The line named is the one changed (or, for an added line, next to it).
        let line: usize = e["model file bad.toml, line ".len()..].split(':').next().unwrap().parse().unwrap();
        let changed = text.lines().position(|l| to.lines().any(|t| l.contains(t))).unwrap() + 1;
        assert!(line.abs_diff(changed) <= 2, "{e}: line {line}, changed {changed}");
    }
    // An output with no equation that is no state.
    let text = good.replace("[outputs.az_m_s2]", "[outputs.unused]");
    let e = ModelFile::from_toml_str(&text, "bad.toml").unwrap_err().to_string();
    assert!(e.contains("`unused` is not one of the outputs"), "{e}");
}

#[test]
fn a_model_the_record_cannot_fly_is_a_clear_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let truth = [("Za", -1.2), ("Zde", -0.15), ("Ma", -4.0), ("Mq", -1.5), ("Mde", -6.0)];
    let record = flown(&short_period(truth.map(|t| t.1)), &truth, None, &[0.002, 0.003, 0.2], 9);
    let csv = dir.path().join("flight.csv");
    std::fs::write(&csv, record.to_csv(&[])).unwrap();
    let model = dir.path().join("model.toml");
    // An output the record does not carry.
    std::fs::write(
        &model,
        short_period([-1.0; 5]).replace("\"az_m_s2\"]", "\"nz_g\"]").replace("[outputs.az_m_s2]", "[outputs.nz_g]"),
    )
    .unwrap();
    let fits = dir.path().join("fits");
    let out = std::process::Command::new(BIN)
        .args(["fit", csv.to_str().unwrap(), "--model", model.to_str().unwrap(), "--fits-dir", fits.to_str().unwrap()])
        .output()
        .unwrap();
    let (code, _, stderr) = outcome(out);
    assert_ne!(code, 0);
    assert!(stderr.contains("flight.csv") && stderr.contains("nz_g"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!fits.exists(), "nothing written");
}

/// `linearize` without a file writes the full linear model of the TM-73254
/// UH-1H at a trim: read back as a model file, its modes are the nonlinear
/// model's linearisation's (an analytic truth: the same matrix).
#[test]
fn the_full_linear_model_has_the_nonlinear_models_modes() {
    use uh1h_fit::dynamics::linearize::{linear_system, reduced_eigenvalues};
    use uh1h_fit::system::Dynamics;
    let out = std::process::Command::new(BIN).args(["linearize", "--condition", "60kt", "--dry-run"]).output().unwrap();
    let (code, text, stderr) = outcome(out);
    assert_eq!(code, 0, "{stderr}");
    let file = Arc::new(ModelFile::from_toml_str(&text, "linear.toml").unwrap());
    let dynamics = LinearModel::new(file.clone()).dynamics(&LinearSet::of(file.clone()), 60.0).unwrap();
    let mut ours: Vec<_> = dynamics.a.complex_eigenvalues().iter().copied().collect();
    let tm = uh1h_fit::tm73254::Tm73254::default();
    let set = crate::common::baseline();
    let d = tm.undelayed(&set, 60.0).unwrap();
    let t = tm.trim(&d, &uh1h_fit::system::TrimRequest::level(crate::common::SIXTY_KT_FT_S)).unwrap();
    let ls = linear_system(&d, &t.state, &t.inputs, t.hint).unwrap();
    let theirs = reduced_eigenvalues(&ls.a);
    assert_eq!(d.signals().inputs.len(), file.inputs.len());
    for l in &theirs {
        let k = (0..ours.len()).min_by(|&a, &b| (ours[a] - l).norm().total_cmp(&(ours[b] - l).norm())).unwrap();
        assert!((ours[k] - l).norm() < 1e-6 * l.norm().max(1e-3), "mode {l} is not the file's (nearest {})", ours[k]);
        ours.remove(k);
    }
    assert!(ours.iter().all(|l| l.norm() < 1e-9), "the file's extra modes are the heading's: {ours:?}");
}

/// `linearize --model` fills a file's parameters with the nonlinear model's
/// derivatives, written and read back equal, says what the file leaves out,
/// and a fit from it sets its estimates beside them.
#[test]
fn a_model_file_is_filled_from_the_linearisation_and_read_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let template = crate::common::root("fits/models/uh1h-longitudinal-60kt.toml");
    let out = dir.path().join("lin.toml");
    let run = std::process::Command::new(BIN)
        .args([
            "linearize",
            "--condition",
            "60kt",
            "--model",
            template.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let (code, stdout, stderr) = outcome(run);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("states taken as settled") && stdout.contains("a1s_rad"), "{stdout}");
    let file = ModelFile::load(&out).unwrap();
    let lin = file.linearization.as_ref().expect("its provenance keeps the linearisation");
    assert_eq!(lin.values.len(), file.parameters.len(), "every parameter stands alone in an entry");
    for p in &file.parameters {
        assert_eq!(p.value, lin.values[&p.name], "{}", p.name);
        let line = stdout.lines().find(|l| l.trim_start().starts_with(&format!("{} ", p.name))).unwrap();
        let shown: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!((shown - p.value).abs() <= 1e-4 * p.value.abs(), "{line}");
    }
    // The 60 kt heave damping and collective's lift are a helicopter's.
    let zw = file.parameter("Zw").unwrap().value;
    let zcol = file.parameter("Zcol").unwrap().value;
    assert!((-2.0..-0.3).contains(&zw) && (-8.0..-1.0).contains(&zcol), "Zw {zw}, Zcol {zcol}");
    // A fit from it reports the estimates beside the linearisation's.
    let fit = std::process::Command::new(BIN)
        .args(["fit", &crate::common::flightdata("sample-flight.mcap"), "--model", out.to_str().unwrap()])
        .args(["--json", "--dry-run"])
        .output()
        .unwrap();
    let (code, stdout, stderr) = outcome(fit);
    assert_eq!(code, 0, "{stderr}");
    let j: Value = serde_json::from_str(&stdout).unwrap();
    let against = j["against_nonlinear"].as_array().unwrap();
    assert_eq!(against.len(), file.parameters.len());
    for a in against {
        let z =
            (a["nonlinear"].as_f64().unwrap() - a["identified"].as_f64().unwrap()) / a["std_error"].as_f64().unwrap();
        assert!((z - a["z"].as_f64().unwrap()).abs() < 1e-9 && a["outside"].as_bool() == Some(z.abs() > 2.0));
    }
    crate::common::assert_follows_schema("fit", &j);
}

/// The model files docs/models.md shows are model files.
#[test]
fn the_documented_model_files_read() {
    let text = std::fs::read_to_string(crate::common::root("docs/models.md")).unwrap();
    let blocks: Vec<&str> = text.split("```toml\n").skip(1).map(|b| b.split("```").next().unwrap()).collect();
    assert_eq!(blocks.len(), 2, "the state-space and the transfer-function examples");
    for b in blocks {
        let f = ModelFile::from_toml_str(b, "docs/models.md").unwrap_or_else(|e| panic!("{e}"));
        assert!(!f.parameters.is_empty());
    }
    ModelFile::load(&crate::common::root("fits/models/uh1h-longitudinal-60kt.toml")).unwrap();
}
