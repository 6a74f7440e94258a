//! What every `--json` output is built of: the view types of `src/*/json.rs`
//! derive `Serialize` and `JsonSchema` from these atoms, so that the schema
//! published in `docs/schema/` is the one the output follows.

use std::borrow::Cow;
use std::collections::BTreeMap;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::{Serialize, Serializer};

/// A number, or `null` where it is not finite (an estimate not made, a bound
/// the data cannot give).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() { s.serialize_f64(self.0) } else { s.serialize_none() }
    }
}

impl JsonSchema for Num {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> Cow<'static, str> {
        "Num".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": ["number", "null"]})
    }
}

impl From<f64> for Num {
    fn from(v: f64) -> Self {
        Num(v)
    }
}

/// `v` as [`Num`]s.
pub fn nums(v: &[f64]) -> Vec<Num> {
    v.iter().map(|&x| Num(x)).collect()
}

/// A map from names to values, in the names' order (as the output prints it).
pub type Named<T> = BTreeMap<String, T>;

/// A view as the JSON value it prints (its objects' keys sorted).
pub fn value<T: Serialize>(view: &T) -> serde_json::Value {
    // (a view holds strings, numbers, maps with string keys and sequences: it
    // cannot fail to serialize)
    serde_json::to_value(view).unwrap_or(serde_json::Value::Null)
}

/// The JSON Schema of view `T`, as `docs/schema/` publishes it.
pub fn schema_of<T: JsonSchema>() -> serde_json::Value {
    // (the schema of what serde prints: every key, an Option's as null)
    let schema =
        schemars::generate::SchemaSettings::draft2020_12().for_serialize().into_generator().into_root_schema_for::<T>();
    schema.to_value()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_number_that_is_not_finite_is_null_and_its_schema_says_so() {
        assert_eq!(value(&vec![Num(1.5), Num(f64::NAN), Num(f64::INFINITY)]), serde_json::json!([1.5, null, null]));
        assert_eq!(schema_of::<Num>()["type"], serde_json::json!(["number", "null"]));
    }
}
