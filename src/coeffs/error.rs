//! The errors of loading, querying and writing coefficient sets: below every
//! other file of the module.

use std::path::PathBuf;

use thiserror::Error;

/// Errors of loading, querying and writing coefficient sets.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CoeffError {
    #[error("cannot read coefficient file {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("coefficient file {origin} is not valid TOML: {message}")]
    Parse { origin: String, message: String },
    #[error("unknown key `{key}` in coefficient file {origin}")]
    UnknownKey { key: String, origin: String },
    #[error("missing key `{key}` in coefficient file {origin}")]
    MissingKey { key: String, origin: String },
    #[error("key `{key}` in coefficient file {origin}: unit is \"{found}\", expected \"{expected}\"")]
    UnitMismatch { key: String, origin: String, found: String, expected: String },
    #[error("key `{key}` in coefficient file {origin}: value {value} is not finite")]
    NonFinite { key: String, origin: String, value: f64 },
    #[error("key `{key}` in coefficient file {origin}: {message}")]
    Malformed { key: String, origin: String, message: String },
    #[error("key `{key}` in coefficient file {origin}: {message}")]
    Invalid { key: String, origin: String, message: String },
    #[error("`{name}` is not a scalar coefficient (see `uh1h-fit coeffs` for the list)")]
    NotAScalar { name: String },
    #[error(
        "`{name}` is a parameter of the `{extension}` structure extension, which the set does not carry ([structure] {extension} = {{ ... }}, or fit --structure {extension})"
    )]
    StructureOff { name: String, extension: &'static str },
    #[error("`{name}` is not an array coefficient")]
    NotAnArray { name: String },
    #[error("cannot set `{name}` to {value}: not finite")]
    SetNonFinite { name: String, value: f64 },
    #[error(
        "coefficient set {origin} schedules {names} on airspeed: it is flown at a flight condition, \
         which selects the scheduled values"
    )]
    Scheduled { origin: String, names: String },
}
