//! Helpers shared by the suite.

use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::dynamics::trim::{TrimRequest, TrimResult, trim};
use uh1h_fit::model::Uh1h;

pub fn baseline() -> Coefficients {
    Coefficients::baseline().expect("the baseline loads")
}

pub fn model() -> Uh1h {
    Uh1h::from_coeffs(&baseline()).expect("the baseline builds")
}

/// 60 kt in ft/s.
pub const SIXTY_KT_FT_S: f64 = 60.0 * uh1h_fit::record::channels::FT_S_PER_KT;

pub fn trimmed(model: &Uh1h, airspeed_ft_s: f64) -> TrimResult {
    let req = if airspeed_ft_s == 0.0 { TrimRequest::hover() } else { TrimRequest::level(airspeed_ft_s) };
    trim(model, &req).expect("trim converges")
}

/// |actual − expected| within half a unit of the last digit the spec gives.
#[track_caller]
pub fn assert_digits(what: &str, actual: f64, expected: f64, decimals: i32) {
    let half_unit = 0.5 * 10f64.powi(-decimals);
    assert!(
        (actual - expected).abs() <= half_unit * (1.0 + 1e-9),
        "{what}: {actual} does not round to {expected} ({decimals} decimals)"
    );
}

/// The tool's executable.
pub const BIN: &str = env!("CARGO_BIN_EXE_uh1h-fit");

/// A finished command's exit code (-1 when a signal ended it), stdout and stderr.
pub fn outcome(out: std::process::Output) -> (i32, String, String) {
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Run the tool with `args`: its exit code, stdout and stderr.
pub fn run_cli(args: &[&str]) -> (i32, String, String) {
    outcome(std::process::Command::new(BIN).args(args).output().expect("the binary runs"))
}

/// Every file and folder under `dir` (none when it does not exist).
pub fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            }
            out.push(p);
        }
    }
    out
}

/// The truth the shipped sample was flown with (`flightdata/sample-truth.toml`).
pub fn sample_truth() -> Coefficients {
    Coefficients::load(&root("flightdata/sample-truth.toml")).expect("the sample truth loads")
}

/// The shipped flight-test plan (`flightdata/flight-test-plan.toml`).
pub fn flight_test_plan() -> uh1h_fit::synth::Plan {
    let path = root("flightdata/flight-test-plan.toml");
    let text = std::fs::read_to_string(&path).expect("the plan is shipped");
    uh1h_fit::synth::Plan::from_toml_str(&text, &path.display().to_string()).expect("the plan parses")
}

/// A synthesis written as MCAP and read back as the CLI reads a file.
pub fn read_back(s: &uh1h_fit::synth::Synthesis) -> uh1h_fit::record::FlightRecord {
    let bytes = uh1h_fit::record::export::to_mcap(&s.streams, &s.metadata, &s.markers).expect("the synthesis writes");
    uh1h_fit::ingest::read_bytes(bytes, uh1h_fit::ingest::Format::Mcap, "synthetic.mcap", &Default::default())
        .expect("the synthesis reads back")
}

/// `plan` flown by `truth` with `opts`, read back as the CLI reads a file.
pub fn fly(
    truth: &Coefficients,
    plan: &uh1h_fit::synth::Plan,
    opts: &uh1h_fit::synth::SynthOptions,
) -> uh1h_fit::record::FlightRecord {
    read_back(&uh1h_fit::synth::generate(truth, plan, opts).expect("the plan flies"))
}

/// The baseline at the record's loading (what `uh1h-fit fit` starts from).
pub fn start(r: &uh1h_fit::record::FlightRecord) -> Coefficients {
    uh1h_fit::coeffs::loading::with_loading(&baseline(), r.metadata.gross_weight_lb, r.metadata.cg_station_in)
        .expect("the record's loading applies")
}

/// A file shipped in `flightdata/`.
pub fn flightdata(name: &str) -> String {
    format!("{}/flightdata/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A JSON number (NaN for null or anything else).
pub fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// A path in the source checkout.
pub fn root(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The published JSON Schema of an output (`docs/schema/<name>.schema.json`).
pub fn schema(name: &str) -> serde_json::Value {
    let path = root(&format!("docs/schema/{name}.schema.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `output` (a verb's `--json`, parsed) follows its published schema `name`.
#[track_caller]
pub fn assert_follows_schema(name: &str, output: &serde_json::Value) {
    let schema = schema(name);
    let validator = jsonschema::validator_for(&schema).unwrap_or_else(|e| panic!("docs/schema/{name}: {e}"));
    let errors: Vec<String> =
        validator.iter_errors(output).take(10).map(|e| format!("{} at {}", e, e.instance_path())).collect();
    assert!(
        errors.is_empty(),
        "the `{name}` output does not follow docs/schema/{name}.schema.json:\n{}",
        errors.join("\n")
    );
}
