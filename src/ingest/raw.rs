//! What the readers share and produce: the options they read with, a record
//! as a file holds it (channels at their own stamps, metadata, markers) before
//! it is put on one time base, and the checks of its times and markers.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use super::ChannelMap;
use super::error::IngestError;
use crate::record::ManeuverMarker;
use crate::record::channels::Channel;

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
    /// The channels the record must have, whose samples make its data runs:
    /// [`REQUIRED`] for the UH-1H model; a model file's inputs and outputs
    /// for a model the user writes.
    pub required: Vec<Channel>,
    /// Refuse values beyond what a UH-1H can show (a unit mix-up): off for a
    /// record of another aircraft, read for a model file that gives its own.
    pub uh1h_limits: bool,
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
            required: REQUIRED.to_vec(),
            uh1h_limits: true,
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

/// Parse a `/maneuver` JSON message or a CSV `# maneuver = ...` line into a
/// marker; `airspeed` is its optional nominal airspeed, kt.
pub fn parse_marker_fields(
    name: &str,
    condition: &str,
    axis: &str,
    start: &str,
    end: &str,
    airspeed: Option<&str>,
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
    let airspeed_kt = match airspeed.map(str::trim).filter(|s| !s.is_empty()) {
        None => None,
        Some(a) => Some(
            a.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && (0.0..=250.0).contains(v))
                .ok_or_else(|| err(format!("airspeed_kt `{a}` of `{name}` is not an airspeed in kt (0-250)")))?,
        ),
    };
    Ok(ManeuverMarker { name: name.trim().to_string(), condition, axis, start_s, end_s, airspeed_kt })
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

    #[test]
    fn a_marker_may_give_its_nominal_airspeed() {
        let m = parse_marker_fields("tp1", "60kt", "lateral", "1.0", "9.0", Some(" 58.5 "), "r.csv").unwrap();
        assert_eq!(m.airspeed_kt, Some(58.5));
        let m = parse_marker_fields("tp1", "60kt", "lateral", "1.0", "9.0", None, "r.csv").unwrap();
        assert_eq!(m.airspeed_kt, None);
        for bad in ["fast", "-3", "nan"] {
            let e = parse_marker_fields("tp1", "60kt", "lateral", "1.0", "9.0", Some(bad), "r.csv").unwrap_err();
            assert!(e.to_string().contains("airspeed_kt") && e.to_string().contains("r.csv"), "{e}");
        }
    }
}
