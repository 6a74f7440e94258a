//! Reading flight records: MCAP (the convention's JSON layout, ROS 2 `cdr`
//! messages of any type) and CSV, through a channel map, into one checked
//! [`FlightRecord`] on a uniform time base.
//!
//! Every defect is an error or a warning that names the file, the channel (or
//! topic, column) and the time; no input makes a reader panic.

pub mod channel_map;
pub mod csv;
pub mod error;
pub mod json;
pub mod mcap;
pub mod raw;
pub mod resample;
pub mod ros;
pub mod units;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

pub use channel_map::ChannelMap;
pub use error::IngestError;
pub use raw::{
    ControlThrows, EPOCH_CLOCK_NS, Format, IngestOptions, REQUIRED, RawChannel, RawRecord, check_order, check_times,
    clock_origin_ns, parse_marker_fields,
};

use crate::record::channels::Channel;
use crate::record::{ChannelProvenance, FlightRecord, Metadata, Provenance};
use resample::{Resampler, Series, runs, unwrap_angle};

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
        // (a channel beyond the convention has no UH-1H limit)
        Channel::Named(_) => (f64::NEG_INFINITY, f64::INFINITY),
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
    let mut accel = [None; 3];
    for (k, v) in raw {
        match k.as_str() {
            "accel_station_in" => accel[0] = Some(number(k, v)?),
            "accel_butt_line_in" => accel[1] = Some(number(k, v)?),
            "accel_waterline_in" => accel[2] = Some(number(k, v)?),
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
    m.accelerometer_in = match accel {
        [Some(a), Some(b), Some(c)] => Some([a, b, c]),
        [None, None, None] => None,
        _ => {
            let missing: Vec<&str> = ["accel_station_in", "accel_butt_line_in", "accel_waterline_in"]
                .into_iter()
                .zip(accel)
                .filter(|(_, v)| v.is_none())
                .map(|(k, _)| k)
                .collect();
            return Err(IngestError::AccelerometerIncomplete { path: path.to_string(), missing: missing.join(", ") });
        }
    };
    Ok(m)
}

/// Checks, unit sanity, runs and resampling: a [`RawRecord`] becomes a [`FlightRecord`].
pub fn assemble(raw: RawRecord, path: &str, opts: &IngestOptions) -> Result<FlightRecord, IngestError> {
    let mut warnings = raw.warnings;
    let required = &opts.required;
    if required.is_empty() {
        return Err(IngestError::Empty { path: path.to_string() });
    }
    for &ch in required {
        let present = raw.channels.get(&ch).is_some_and(|c| c.v.iter().any(|v| v.is_finite()));
        if !present {
            let src = opts.channel_map.sources.get(&ch).cloned().unwrap_or_else(|| channel_map::Source::of(ch));
            let looked_for = match raw.format {
                Format::Csv => format!("column `{}`", src.column),
                _ => src.describe_mcap(),
            };
            return Err(IngestError::MissingChannel { path: path.to_string(), channel: ch, looked_for });
        }
    }
    // Plausibility: catches unit mix-ups (deg/s read as rad/s, ft as m).
    for (ch, c) in raw.channels.iter().filter(|_| opts.uh1h_limits) {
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
    for ch in required {
        let t = &raw.channels[ch].t_s;
        if !required_times.iter().any(|x| Arc::ptr_eq(x, t)) {
            required_times.push(t);
        }
    }
    let required_times: Vec<&[f64]> = required_times.iter().map(|t| t.as_slice()).collect();
    let mut spans = Vec::new();
    for (a, b) in runs(&required_times, opts.run_gap_s) {
        // The run's grid covers the instants at which every required channel has data.
        let start =
            required.iter().filter_map(|ch| raw.channels[ch].t_s.iter().copied().find(|t| *t >= a)).fold(a, f64::max);
        let end = required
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
        // (the sensor's noise from its own samples: resampling averages
        // neighbours, and a channel read between its samples reads low)
        let (noise_sigma, noise_sigma_std_error) = crate::record::noise::noise_sigma_with_error(&v, 1, 16);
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
                noise_sigma,
                noise_sigma_std_error,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    #[test]
    fn the_accelerometers_position_takes_all_three_keys_and_round_trips() {
        let keys = [("accel_station_in", "150.5"), ("accel_butt_line_in", "-10"), ("accel_waterline_in", "60")];
        let m = parse_metadata(&raw(&keys), "r.mcap").unwrap();
        assert_eq!(m.accelerometer_in, Some([150.5, -10.0, 60.0]));
        let back: BTreeMap<String, String> = m.to_pairs().into_iter().collect();
        assert_eq!(parse_metadata(&back, "r.mcap").unwrap().accelerometer_in, m.accelerometer_in);
        assert_eq!(parse_metadata(&raw(&[]), "r.mcap").unwrap().accelerometer_in, None);
        let err = parse_metadata(&raw(&keys[..1]), "r.mcap").unwrap_err().to_string();
        assert!(
            err.contains("r.mcap") && err.contains("accel_butt_line_in") && err.contains("accel_waterline_in"),
            "{err}"
        );
        let err = parse_metadata(&raw(&[("accel_station_in", "aft")]), "r.mcap").unwrap_err().to_string();
        assert!(err.contains("accel_station_in") && err.contains("aft"), "{err}");
    }
}
