//! A flight record on one uniform time base, in the model's units.
//!
//! Every reader ([`crate::ingest`]) produces a [`FlightRecord`]; every writer (the
//! simulation's CSV, the synthetic flight test) starts from one.  Channels are held
//! in the model's units (ft, ft/s, ft/s², rad, in) and converted to the record
//! convention's SI units only when written.  A missing sample is NaN.

/// Flight-record channels, units and the one SI/English conversion.
pub mod channels;
/// The flight condition of a maneuver, and condition names.
pub mod condition;
/// Writing records in the convention (MCAP, CSV).
pub mod export;
pub mod json;
/// Maneuver detection in a flight record.
pub mod maneuver;
/// A signal's noise from the signal alone.
pub mod noise;

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use crate::record::channels::Channel;
use crate::state::Axis;

/// Record metadata (the MCAP `aircraft` metadata record, or CSV `# key = value` lines).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Metadata {
    /// Aircraft type (UH-1H).
    pub aircraft_type: Option<String>,
    pub gross_weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    pub cg_waterline_in: Option<f64>,
    pub density_altitude_ft: Option<f64>,
    pub test_date: Option<String>,
    pub tail_number: Option<String>,
    /// Where the accelerometers are, as an instrumentation sheet gives it:
    /// station, butt line (right positive) and waterline, in
    /// (`accel_station_in`, `accel_butt_line_in`, `accel_waterline_in`).
    pub accelerometer_in: Option<[f64; 3]>,
    /// Any other key, kept verbatim.
    pub extra: BTreeMap<String, String>,
}

impl Metadata {
    /// The metadata as ordered key/value strings, as the record convention names them.
    pub fn to_pairs(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        if let Some(v) = &self.aircraft_type {
            out.push(("type".to_string(), v.clone()));
        }
        if let Some(v) = self.gross_weight_lb {
            out.push(("gross_weight_lb".to_string(), format!("{v}")));
        }
        if let Some(v) = self.cg_station_in {
            out.push(("cg_station_in".to_string(), format!("{v}")));
        }
        if let Some(v) = self.cg_waterline_in {
            out.push(("cg_waterline_in".to_string(), format!("{v}")));
        }
        if let Some(v) = self.density_altitude_ft {
            out.push(("density_altitude_ft".to_string(), format!("{v}")));
        }
        if let Some(v) = &self.test_date {
            out.push(("test_date".to_string(), v.clone()));
        }
        if let Some(v) = &self.tail_number {
            out.push(("tail_number".to_string(), v.clone()));
        }
        if let Some([sta, bl, wl]) = self.accelerometer_in {
            out.push(("accel_station_in".to_string(), format!("{sta}")));
            out.push(("accel_butt_line_in".to_string(), format!("{bl}")));
            out.push(("accel_waterline_in".to_string(), format!("{wl}")));
        }
        for (k, v) in &self.extra {
            out.push((k.clone(), v.clone()));
        }
        out
    }
}

/// A maneuver marked in the record (`/maneuver` messages, `# maneuver = ...` lines).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ManeuverMarker {
    pub name: String,
    /// The condition its label names (unknown where the label is not one:
    /// then the maneuver's measured airspeed tells).
    pub condition: condition::Condition,
    pub axis: Axis,
    pub start_s: f64,
    pub end_s: f64,
    /// The test point's nominal airspeed, kt, where the marker gives it (for
    /// records without air data).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub airspeed_kt: Option<f64>,
}

impl ManeuverMarker {
    /// The marker as the CSV layout's metadata line, `# maneuver = name,
    /// condition, axis, start_s, end_s[, airspeed_kt]` (with its newline).
    pub fn csv_line(&self) -> String {
        let airspeed = self.airspeed_kt.map(|kt| format!(", {kt}")).unwrap_or_default();
        format!(
            "# maneuver = {}, {}, {}, {}, {}{airspeed}\n",
            self.name,
            self.condition,
            self.axis.name(),
            self.start_s,
            self.end_s
        )
    }
}

/// Where a channel came from and how it was sampled before resampling.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ChannelProvenance {
    /// Topic/field or column it was read from.
    pub source: String,
    /// Samples read.
    pub samples: usize,
    /// Median sample rate of the original, Hz.
    pub rate_hz: f64,
    /// Gaps longer than the resampling allows to bridge: (start_s, end_s).
    pub gaps: Vec<(f64, f64)>,
    /// Samples that were missing or dropped (empty cells, non-finite values).
    pub dropouts: usize,
    /// The sensor's noise, 1 σ in the model's unit, from the samples as read
    /// (before resampling, which averages neighbours and reads low), and its
    /// standard error ([`noise::noise_sigma_with_error`]); NaN where the
    /// channel has too few samples.
    pub noise_sigma: f64,
    pub noise_sigma_std_error: f64,
}

/// How the record was read and put on its time base.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Provenance {
    /// SHA-256 of the input file, where there was one.
    pub file_sha256: Option<String>,
    pub format: String,
    pub resample_method: String,
    pub channels: BTreeMap<Channel, ChannelProvenance>,
    /// Warnings of the reader, each naming the file, the channel and the time.
    pub warnings: Vec<String>,
}

/// A flight record: channels on one uniform time base, in the model's units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlightRecord {
    /// Path or description of the source, for messages.
    pub source: String,
    /// Sample times on the record's own clock, uniform with step `dt_s`.
    pub t_s: Vec<f64>,
    pub dt_s: f64,
    /// Channel values at `t_s`, model units; NaN where there is no data.
    pub channels: BTreeMap<Channel, Vec<f64>>,
    pub metadata: Metadata,
    pub markers: Vec<ManeuverMarker>,
    /// Contiguous data runs as half-open index ranges into `t_s` (recorder on).
    pub runs: Vec<std::ops::Range<usize>>,
    pub provenance: Provenance,
    /// The stamp (ns on the recorder's clock) that `t_s` counts from: 0 for a
    /// clock since boot or since the start of the test, UTC midnight before the
    /// first stamp for an epoch clock (see [`crate::ingest::EPOCH_CLOCK_NS`]).
    pub clock_origin_ns: i64,
}

impl FlightRecord {
    /// The absolute start of a record stamped from the epoch, in UTC
    /// (`2026-12-13T15:27:33.123Z`); `None` for any other clock.
    pub fn start_utc(&self) -> Option<String> {
        if self.clock_origin_ns == 0 {
            return None;
        }
        let first = self.t_s.first().copied().unwrap_or(0.0);
        let ns = self.clock_origin_ns.checked_add((first * 1e9).round() as i64)?;
        Some(crate::io::utc_of_unix_ns(ns))
    }
}

impl FlightRecord {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// A channel's samples, model units.
    pub fn channel(&self, ch: Channel) -> Option<&[f64]> {
        self.channels.get(&ch).map(Vec::as_slice)
    }

    /// Duration from the first to the last sample, s.
    pub fn duration_s(&self) -> f64 {
        match (self.t_s.first(), self.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The record as CSV in the convention's layout: `# key = value` metadata lines,
    /// `# maneuver = ...` markers, a header row starting with `time_s`, SI units, an
    /// empty cell for a missing sample.
    pub fn to_csv(&self, extra_metadata: &[(String, String)]) -> String {
        let mut out = String::new();
        for (k, v) in self.metadata.to_pairs().iter().chain(extra_metadata) {
            let _ = writeln!(out, "# {k} = {v}");
        }
        for m in &self.markers {
            out.push_str(&m.csv_line());
        }
        // (the convention's channels in its order, then those beyond it)
        let cols: Vec<Channel> = self.channels.keys().copied().collect();
        out.push_str("time_s");
        for c in &cols {
            out.push(',');
            out.push_str(c.name());
        }
        out.push('\n');
        for (i, t) in self.t_s.iter().enumerate() {
            let _ = write!(out, "{t}");
            for c in &cols {
                out.push(',');
                let v = self.channels[c][i];
                if v.is_finite() {
                    let _ = write!(out, "{}", v * c.record_per_model());
                }
            }
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_layout_has_metadata_header_and_si_units() {
        let mut r = FlightRecord { t_s: vec![0.0, 0.5], dt_s: 0.5, ..FlightRecord::default() };
        r.channels.insert(Channel::P, vec![0.1, f64::NAN]);
        r.channels.insert(Channel::Airspeed, vec![100.0, 101.0]);
        r.metadata.gross_weight_lb = Some(6158.0);
        r.markers.push(ManeuverMarker {
            name: "m1".into(),
            condition: condition::Condition::Hover,
            axis: Axis::Pedal,
            start_s: 0.0,
            end_s: 0.5,
            airspeed_kt: None,
        });
        let csv = r.to_csv(&[]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "# gross_weight_lb = 6158");
        assert_eq!(lines[1], "# maneuver = m1, hover, pedal, 0, 0.5");
        assert_eq!(lines[2], "time_s,p_rad_s,airspeed_m_s");
        assert_eq!(lines[3], format!("0,0.1,{}", 100.0 * 0.3048));
        assert_eq!(lines[4], format!("0.5,,{}", 101.0 * 0.3048));
    }
}
