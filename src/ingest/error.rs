//! The errors of reading a flight record, below every reader.

use thiserror::Error;

use crate::record::channels::Channel;

/// Errors of reading a flight record.  Each names the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum IngestError {
    #[error("cannot read {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is empty")]
    Empty { path: String },
    #[error("{path}: unknown extension `{ext}` (expected .mcap or .csv)")]
    UnknownExtension { path: String, ext: String },
    #[error("{path} is not a readable MCAP file: {detail}")]
    Mcap { path: String, detail: String },
    #[error(
        "{path}: topic {topic} has message encoding `{encoding}`, which this reader does not decode (json, or cdr with a channel map)"
    )]
    UnknownEncoding { path: String, topic: String, encoding: String },
    #[error("{path}: topic {topic}: {detail}")]
    UnsupportedSchema { path: String, topic: String, detail: String },
    #[error("{path}: bad message on {topic} at t = {time_s:.3} s: {detail}")]
    BadMessage { path: String, topic: String, time_s: f64, detail: String },
    #[error("{path}: required channel {channel} is missing (looked for {looked_for})")]
    MissingChannel { path: String, channel: Channel, looked_for: String },
    #[error("{path}: {channel} ({source_name}) has a non-finite value `{value}` at t = {time_s:.3} s")]
    NonFinite { path: String, channel: Channel, source_name: String, time_s: f64, value: String },
    #[error("{path}: {channel} ({source_name}) has a non-numeric value `{value}` at t = {time_s:.3} s")]
    NotNumeric { path: String, channel: Channel, source_name: String, time_s: f64, value: String },
    #[error("{path}: time goes backwards in {source_name} at t = {time_s:.6} s (previous sample at {previous_s:.6} s)")]
    TimeBackwards { path: String, source_name: String, time_s: f64, previous_s: f64 },
    #[error("{path}: repeated time stamp t = {time_s:.6} s in {source_name}")]
    TimeRepeated { path: String, source_name: String, time_s: f64 },
    #[error(
        "{path}: {channel} = {value:.4} {unit} at t = {time_s:.3} s is physically absurd (limit {limit} {unit}); check the channel's unit"
    )]
    Absurd { path: String, channel: Channel, time_s: f64, value: f64, limit: f64, unit: &'static str },
    #[error("{path}: CSV: {detail}")]
    Csv { path: String, detail: String },
    #[error("channel map {path}: {detail}")]
    ChannelMap { path: String, detail: String },
    #[error(
        "{path}: the metadata gives the accelerometers' position without {missing} (station, butt line and \
         waterline, in: all three or none)"
    )]
    AccelerometerIncomplete { path: String, missing: String },
    #[error("{path}: metadata `{key}` = `{value}` is not a number")]
    Metadata { path: String, key: String, value: String },
    #[error("{path}: maneuver marker: {detail}")]
    Marker { path: String, detail: String },
    #[error("{path}: no data run of at least {min_s} s with every required channel")]
    NoRun { path: String, min_s: f64 },
    #[error("invalid ingest option: {0}")]
    Options(String),
}
