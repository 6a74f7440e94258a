//! Reading flight records: MCAP (the convention's JSON layout, ROS 2 `cdr`
//! messages of any type) and CSV, through a channel map, into one checked
//! [`FlightRecord`] on a uniform time base.
//!
//! Every defect is an error or a warning that names the file, the channel (or
//! topic, column) and the time; no input makes a reader panic.

pub mod channel_map;
pub mod csv;
pub mod json;
pub mod mcap;
pub mod resample;
pub mod ros;
pub mod units;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use thiserror::Error;

pub use channel_map::ChannelMap;

use crate::record::channels::Channel;
use crate::record::{ChannelProvenance, FlightRecord, ManeuverMarker, Metadata, Provenance};
use resample::{Resampler, Series, runs, unwrap_angle};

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
    #[error("{path}: metadata `{key}` = `{value}` is not a number")]
    Metadata { path: String, key: String, value: String },
    #[error("{path}: maneuver marker: {detail}")]
    Marker { path: String, detail: String },
    #[error("{path}: no data run of at least {min_s} s with every required channel")]
    NoRun { path: String, min_s: f64 },
    #[error("invalid ingest option: {0}")]
    Options(String),
}

/// Full throws of the four controls (for channels given in percent of travel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlThrows {
    pub collective_in: f64,
    pub long_in: f64,
    pub lat_in: f64,
    pub pedal_in: f64,
}

impl Default for ControlThrows {
    /// The report's baseline set's (its Table 2).
    fn default() -> Self {
        static BASELINE: std::sync::OnceLock<ControlThrows> = std::sync::OnceLock::new();
        *BASELINE.get_or_init(|| {
            crate::coeffs::Coefficients::baseline()
                .and_then(|c| Self::of_set(&c))
                .expect("the compiled-in baseline set holds every control's travel")
        })
    }
}

impl ControlThrows {
    /// The full throws of a coefficient set's controls (`controls.*_travel`).
    pub fn of_set(c: &crate::coeffs::Coefficients) -> Result<Self, crate::coeffs::CoeffError> {
        Ok(Self {
            collective_in: c.scalar("controls.collective_travel")?,
            long_in: c.scalar("controls.long_stick_travel")?,
            lat_in: c.scalar("controls.lat_stick_travel")?,
            pedal_in: c.scalar("controls.pedal_travel")?,
        })
    }

    pub fn of(&self, ch: Channel) -> f64 {
        match ch {
            Channel::CollectiveIn => self.collective_in,
            Channel::LongCyclicIn => self.long_in,
            Channel::LatCyclicIn => self.lat_in,
            Channel::PedalIn => self.pedal_in,
            _ => 1.0,
        }
    }
}

/// How to read and resample.
#[derive(Debug, Clone)]
pub struct IngestOptions {
    /// Rate of the uniform time base, Hz.
    pub rate_hz: f64,
    pub channel_map: ChannelMap,
    /// A stop of every required channel longer than this splits the record into runs, s.
    pub run_gap_s: f64,
    /// Gaps of up to this many of a channel's own sample periods are interpolated over.
    pub bridge_periods: f64,
    /// Runs shorter than this are dropped (with a warning), s.
    pub min_run_s: f64,
    pub throws: ControlThrows,
    /// Read a truncated MCAP up to the cut (with a warning) instead of failing.
    pub salvage_truncated: bool,
}

impl Default for IngestOptions {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            channel_map: ChannelMap::default(),
            run_gap_s: 1.0,
            bridge_periods: 3.0,
            min_run_s: 1.0,
            throws: ControlThrows::default(),
            salvage_truncated: false,
        }
    }
}

/// The channels a record must have: the pilot's controls and the body rates.
pub const REQUIRED: [Channel; 7] = [
    Channel::CollectiveIn,
    Channel::LongCyclicIn,
    Channel::LatCyclicIn,
    Channel::PedalIn,
    Channel::P,
    Channel::Q,
    Channel::R,
];

/// A channel as read, before resampling.
#[derive(Debug, Clone)]
pub struct RawChannel {
    /// Topic/field or column, for messages.
    pub source: String,
    /// Sample times (shared by the channels of one topic), s.
    pub t_s: Arc<Vec<f64>>,
    /// Values in the model's units; NaN = missing sample.
    pub v: Vec<f64>,
    pub dropouts: usize,
}

/// What a reader produces.
#[derive(Debug, Clone, Default)]
pub struct RawRecord {
    pub channels: BTreeMap<Channel, RawChannel>,
    pub metadata: BTreeMap<String, String>,
    /// Markers, on the same (possibly shifted) clock as the channels.
    pub markers: Vec<ManeuverMarker>,
    pub warnings: Vec<String>,
    pub format: Format,
    /// The stamp, ns on the file's clock, that the channels' times count from.
    pub clock_origin_ns: i64,
}

/// A clock reading above this (about 116 days, ns) is an absolute clock: a
/// recorder stamping from 1970.  Such a record's times are seconds of the UTC day
/// of its first stamp (the origin, that day's midnight, is subtracted in integer
/// nanoseconds, where seconds in `f64` near 1.7e9 would keep only a quarter of a
/// microsecond): the time of day a test card names, the same in every export or
/// cut of one flight.  A clock since boot or since the start of a test is kept
/// as it is, so that its times are the recorder's own.
pub const EPOCH_CLOCK_NS: i64 = 10_000_000_000_000_000;

/// Nanoseconds in a day.
const DAY_NS: i64 = 86_400_000_000_000;

/// The origin of a record's times given its first stamp (see [`EPOCH_CLOCK_NS`]):
/// UTC midnight before it on an absolute clock, else 0.
pub fn clock_origin_ns(first_stamp_ns: i64) -> i64 {
    if first_stamp_ns >= EPOCH_CLOCK_NS { first_stamp_ns - first_stamp_ns.rem_euclid(DAY_NS) } else { 0 }
}

/// The format of a record, from its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    #[default]
    Mcap,
    Csv,
}

impl Format {
    /// The format's name as provenance records it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Mcap => "mcap",
            Format::Csv => "csv",
        }
    }

    pub fn of_path(path: &Path) -> Result<Format, IngestError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "mcap" => Ok(Format::Mcap),
            "csv" => Ok(Format::Csv),
            _ => Err(IngestError::UnknownExtension { path: path.display().to_string(), ext }),
        }
    }
}

/// Read a flight record file.
pub fn read_file(path: &Path, opts: &IngestOptions) -> Result<FlightRecord, IngestError> {
    let format = Format::of_path(path)?;
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| IngestError::Io { path: name.clone(), source })?;
    read_bytes(bytes, format, &name, opts)
}

/// Read a flight record held in memory; `name` stands for the file in messages.
pub fn read_bytes(
    bytes: Vec<u8>,
    format: Format,
    name: &str,
    opts: &IngestOptions,
) -> Result<FlightRecord, IngestError> {
    if !(opts.rate_hz > 0.0 && opts.rate_hz <= 10_000.0) {
        return Err(IngestError::Options(format!("time-base rate {} Hz must be in (0, 10000]", opts.rate_hz)));
    }
    if bytes.is_empty() {
        return Err(IngestError::Empty { path: name.to_string() });
    }
    let sha = crate::io::sha256_hex(&bytes);
    let raw = match format {
        Format::Mcap => {
            let raw = mcap::read(&bytes, name, opts)?;
            drop(bytes); // the file's bytes are not needed for resampling
            raw
        }
        Format::Csv => csv::read(bytes, name, opts)?,
    };
    let mut record = assemble(raw, name, opts)?;
    record.provenance.file_sha256 = Some(sha);
    Ok(record)
}

/// Check strictly increasing times of one source; `t_s` are in file order.
pub fn check_times(t_s: &[f64], source: &str, path: &str) -> Result<(), IngestError> {
    check_order(t_s, source, path)?;
    for w in t_s.windows(2) {
        if w[1] == w[0] {
            return Err(IngestError::TimeRepeated {
                path: path.to_string(),
                source_name: source.to_string(),
                time_s: w[1],
            });
        }
    }
    Ok(())
}

/// Check that times never go backwards (equal ones allowed: a merged multi-rate
/// table may give two rows of different channels the same stamp).
pub fn check_order(t_s: &[f64], source: &str, path: &str) -> Result<(), IngestError> {
    for w in t_s.windows(2) {
        if w[1] < w[0] {
            return Err(IngestError::TimeBackwards {
                path: path.to_string(),
                source_name: source.to_string(),
                time_s: w[1],
                previous_s: w[0],
            });
        }
    }
    Ok(())
}

/// Limits beyond which a value is not a plausible UH-1H measurement (model units).
fn absurd_limit(ch: Channel) -> (f64, f64) {
    match ch {
        Channel::CollectiveIn => (-1.0, 12.5),
        Channel::LongCyclicIn => (-8.0, 8.0),
        Channel::LatCyclicIn => (-8.0, 8.0),
        Channel::PedalIn => (-5.0, 5.0),
        Channel::P | Channel::Q | Channel::R => (-5.0, 5.0),
        Channel::Phi => (-std::f64::consts::PI, std::f64::consts::PI),
        Channel::Theta => (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2),
        Channel::Psi => (f64::NEG_INFINITY, f64::INFINITY),
        Channel::Ax | Channel::Ay | Channel::Az => (-10.0 * 32.174, 10.0 * 32.174),
        Channel::Airspeed => (-30.0, 400.0),
        Channel::Altitude => (-2_000.0, 30_000.0),
        Channel::ClimbRate => (-120.0, 120.0),
        Channel::U | Channel::V | Channel::W => (-400.0, 400.0),
    }
}

fn parse_metadata(raw: &BTreeMap<String, String>, path: &str) -> Result<Metadata, IngestError> {
    let mut m = Metadata::default();
    let number = |key: &str, value: &str| -> Result<f64, IngestError> {
        value.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| IngestError::Metadata {
            path: path.to_string(),
            key: key.to_string(),
            value: value.to_string(),
        })
    };
    for (k, v) in raw {
        match k.as_str() {
            "type" => m.aircraft_type = Some(v.clone()),
            "gross_weight_lb" => m.gross_weight_lb = Some(number(k, v)?),
            "cg_station_in" => m.cg_station_in = Some(number(k, v)?),
            "cg_waterline_in" => m.cg_waterline_in = Some(number(k, v)?),
            "density_altitude_ft" => m.density_altitude_ft = Some(number(k, v)?),
            "test_date" => m.test_date = Some(v.clone()),
            "tail_number" => m.tail_number = Some(v.clone()),
            _ => {
                m.extra.insert(k.clone(), v.clone());
            }
        }
    }
    Ok(m)
}

/// Checks, unit sanity, runs and resampling: a [`RawRecord`] becomes a [`FlightRecord`].
pub fn assemble(raw: RawRecord, path: &str, opts: &IngestOptions) -> Result<FlightRecord, IngestError> {
    let mut warnings = raw.warnings;
    for ch in REQUIRED {
        let present = raw.channels.get(&ch).is_some_and(|c| c.v.iter().any(|v| v.is_finite()));
        if !present {
            let src = &opts.channel_map.sources[&ch];
            let looked_for = match raw.format {
                Format::Csv => format!("column `{}`", src.column),
                _ => src.describe_mcap(),
            };
            return Err(IngestError::MissingChannel { path: path.to_string(), channel: ch, looked_for });
        }
    }
    // Plausibility: catches unit mix-ups (deg/s read as rad/s, ft as m).
    for (ch, c) in &raw.channels {
        let (lo, hi) = absurd_limit(*ch);
        if let Some((t, v)) = c.t_s.iter().zip(&c.v).find(|(_, v)| v.is_finite() && (**v < lo || **v > hi)) {
            let f = ch.record_per_model();
            let limit = if *v < lo { lo * f } else { hi * f };
            return Err(IngestError::Absurd {
                path: path.to_string(),
                channel: *ch,
                time_s: *t,
                value: v * f,
                limit,
                unit: ch.unit(),
            });
        }
    }

    let dt_s = 1.0 / opts.rate_hz;
    // The distinct time bases of the required channels (channels of one topic share one).
    let mut required_times: Vec<&Arc<Vec<f64>>> = Vec::new();
    for ch in REQUIRED {
        let t = &raw.channels[&ch].t_s;
        if !required_times.iter().any(|x| Arc::ptr_eq(x, t)) {
            required_times.push(t);
        }
    }
    let required_times: Vec<&[f64]> = required_times.iter().map(|t| t.as_slice()).collect();
    let mut spans = Vec::new();
    for (a, b) in runs(&required_times, opts.run_gap_s) {
        // The run's grid covers the instants at which every required channel has data.
        let start =
            REQUIRED.iter().filter_map(|ch| raw.channels[ch].t_s.iter().copied().find(|t| *t >= a)).fold(a, f64::max);
        let end = REQUIRED
            .iter()
            .filter_map(|ch| raw.channels[ch].t_s.iter().rev().copied().find(|t| *t <= b))
            .fold(b, f64::min);
        if end - start < opts.min_run_s {
            warnings
                .push(format!("{path}: data run {a:.3}-{b:.3} s is shorter than {} s and was dropped", opts.min_run_s));
            continue;
        }
        spans.push((start, end));
    }
    if spans.is_empty() {
        return Err(IngestError::NoRun { path: path.to_string(), min_s: opts.min_run_s });
    }
    // Grid points sit on whole multiples of the period on the record's clock, so
    // that two records of the same flight (say MCAP and CSV exports) share them.
    let mut t_s = Vec::new();
    let mut run_ranges = Vec::new();
    for (start, end) in &spans {
        let k0 = (start / dt_s - 1e-6).ceil() as i64;
        let k1 = (end / dt_s + 1e-6).floor() as i64;
        if k1 <= k0 {
            continue;
        }
        let first = t_s.len();
        t_s.extend((k0..=k1).map(|k| k as f64 * dt_s));
        run_ranges.push(first..t_s.len());
    }
    if run_ranges.is_empty() {
        return Err(IngestError::NoRun { path: path.to_string(), min_s: opts.min_run_s });
    }

    let mut channels = BTreeMap::new();
    let mut prov_channels = BTreeMap::new();
    for (ch, c) in raw.channels {
        let mut v = c.v;
        if ch.wraps() {
            unwrap_angle(&mut v);
        }
        let mut resampler = Resampler::new(Series { t_s: &c.t_s, v: &v });
        let mut values = Vec::with_capacity(t_s.len());
        let mut gaps = Vec::new();
        for range in &run_ranges {
            let (v, g) = resampler.at(&t_s[range.clone()], dt_s, opts.bridge_periods);
            values.extend(v);
            gaps.extend(g);
        }
        let period = resampler.period_s;
        let samples = c.t_s.len();
        drop(resampler);
        if !gaps.is_empty() {
            let total: f64 = gaps.iter().map(|(a, b)| b - a).sum();
            warnings.push(format!(
                "{path}: {ch} ({}) has {} gap(s) longer than {} sample periods, {total:.2} s in all, first at t = {:.3} s",
                c.source,
                gaps.len(),
                opts.bridge_periods,
                gaps[0].0
            ));
        }
        if c.dropouts > 0 {
            warnings.push(format!("{path}: {ch} ({}) has {} missing sample(s)", c.source, c.dropouts));
        }
        prov_channels.insert(
            ch,
            ChannelProvenance {
                source: c.source,
                samples,
                rate_hz: if period.is_finite() { 1.0 / period } else { 0.0 },
                gaps,
                dropouts: c.dropouts,
            },
        );
        channels.insert(ch, values);
    }
    Ok(FlightRecord {
        source: path.to_string(),
        t_s,
        dt_s,
        channels,
        metadata: parse_metadata(&raw.metadata, path)?,
        markers: raw.markers,
        runs: run_ranges,
        clock_origin_ns: raw.clock_origin_ns,
        provenance: Provenance {
            file_sha256: None,
            format: raw.format.name().to_string(),
            resample_method: format!(
                "uniform {} Hz per data run (runs split at stops > {} s); linear interpolation, block average for channels faster than {} Hz; no bridging of gaps > {} sample periods",
                opts.rate_hz,
                opts.run_gap_s,
                2.0 * opts.rate_hz,
                opts.bridge_periods
            ),
            channels: prov_channels,
            warnings,
        },
    })
}

/// Parse a `/maneuver` JSON message or a CSV `# maneuver = ...` line into a marker.
pub fn parse_marker_fields(
    name: &str,
    condition: &str,
    axis: &str,
    start: &str,
    end: &str,
    path: &str,
) -> Result<ManeuverMarker, IngestError> {
    let err = |detail: String| IngestError::Marker { path: path.to_string(), detail };
    let axis =
        crate::state::Axis::parse(axis).ok_or_else(|| err(format!("unknown axis `{axis}` in maneuver `{name}`")))?;
    let start_s: f64 =
        start.trim().parse().map_err(|_| err(format!("start_s `{start}` of `{name}` is not a number")))?;
    let end_s: f64 = end.trim().parse().map_err(|_| err(format!("end_s `{end}` of `{name}` is not a number")))?;
    if !(start_s.is_finite() && end_s.is_finite() && end_s > start_s) {
        return Err(err(format!("maneuver `{name}`: end_s {end_s} must be after start_s {start_s}")));
    }
    let condition = crate::record::maneuver::Condition::of_label(condition);
    Ok(ManeuverMarker { name: name.trim().to_string(), condition, axis, start_s, end_s })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_throws_are_the_sets() {
        // The baseline's are the report's Table 2.
        let t = ControlThrows::default();
        assert_eq!((t.collective_in, t.long_in, t.lat_in, t.pedal_in), (11.0, 12.9, 12.6, 6.9));
        let mut c = crate::coeffs::Coefficients::baseline().unwrap();
        c.set_scalar("controls.pedal_travel", 7.5).unwrap();
        assert_eq!(ControlThrows::of_set(&c).unwrap().of(Channel::PedalIn), 7.5);
        assert_eq!(t.of(Channel::P), 1.0);
    }
}
