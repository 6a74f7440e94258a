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

/// Run the tool with `args`: its exit code, stdout and stderr.
pub fn run_cli(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uh1h-fit")).args(args).output().expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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
