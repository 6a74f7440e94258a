//! The JSON Schemas published in `docs/schema/`, one per `--json` output:
//! each is the schema its view types generate (so the document cannot drift
//! from the output), and the outputs the other tests produce follow them
//! ([`super::common::assert_follows_schema`]).

use uh1h_fit::json::schema_of;
use uh1h_fit::verbs::json::{
    CheckRunJson, CompatRunJson, FitRunJson, FreqRunJson, InspectRunJson, MergeRunJson, ParetoRunJson, TrimRunJson,
    ValidateRunJson,
};

use super::common::root;

/// Every output's schema, by the name of its file.
fn generated() -> Vec<(&'static str, serde_json::Value)> {
    vec![
        ("fit", schema_of::<FitRunJson>()),
        ("freq", schema_of::<FreqRunJson>()),
        ("validate", schema_of::<ValidateRunJson>()),
        ("compat", schema_of::<CompatRunJson>()),
        ("pareto", schema_of::<ParetoRunJson>()),
        ("check", schema_of::<CheckRunJson>()),
        ("inspect", schema_of::<InspectRunJson>()),
        ("trim", schema_of::<TrimRunJson>()),
        ("merge", schema_of::<MergeRunJson>()),
    ]
}

/// The committed schemas are the generated ones.  After a change to a view,
/// `UH1H_FIT_WRITE_SCHEMAS=1 cargo test --test suite schema` writes them anew
/// (and the diff says what a user's script will see change).
#[test]
fn the_published_schemas_are_the_ones_the_outputs_are_made_by() {
    let write = std::env::var_os("UH1H_FIT_WRITE_SCHEMAS").is_some();
    let mut stale = Vec::new();
    for (name, schema) in generated() {
        let path = root(&format!("docs/schema/{name}.schema.json"));
        let text = serde_json::to_string_pretty(&schema).unwrap() + "\n";
        if write {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &text).unwrap();
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            stale.push(path.display().to_string());
        }
        // Each is a schema a validator takes.
        jsonschema::validator_for(&schema).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    assert!(
        stale.is_empty(),
        "not the schemas the views generate: {stale:?}; `UH1H_FIT_WRITE_SCHEMAS=1 cargo test --test suite schema` writes them"
    );
}

/// A schema holds the outputs to something: a trim's output without one of
/// its numbers, or with a number where a name belongs, does not follow it.
#[test]
fn a_schema_refuses_an_output_that_breaks_it() {
    let (code, out, err) = super::common::run_cli(&["trim", "--json"]);
    assert_eq!(code, 0, "{err}");
    let good: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("trim", &good);
    let validator = jsonschema::validator_for(&super::common::schema("trim")).unwrap();
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("collective_in");
    assert!(!validator.is_valid(&missing));
    let mut wrong = good;
    wrong["condition"] = serde_json::json!(60);
    assert!(!validator.is_valid(&wrong));
}
