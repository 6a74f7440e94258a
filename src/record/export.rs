//! Writing flight records in the record convention: MCAP (one JSON topic per channel
//! group, an `aircraft` metadata record, `/maneuver` markers) and CSV.
//!
//! Writers take per-topic sample streams, so that a record whose sensors run at
//! different rates (the synthetic flight test) is written as it would be logged.
//! Values are written in the convention's SI units, rounded to each channel's
//! resolution ([`resolution_decimals`]), so MCAP and CSV of the same streams hold
//! the same numbers.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use thiserror::Error;

use crate::record::channels::Channel;
use crate::record::{FlightRecord, ManeuverMarker};

#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ExportError {
    #[error("cannot write MCAP: {0}")]
    Mcap(String),
    #[error("stream {topic} has {values} value rows for {times} time stamps")]
    Shape { topic: String, values: usize, times: usize },
}

/// Decimal places each channel is written with (its resolution in record units).
pub fn resolution_decimals(ch: Channel) -> usize {
    match ch {
        Channel::CollectiveIn | Channel::LongCyclicIn | Channel::LatCyclicIn | Channel::PedalIn => 4,
        Channel::P | Channel::Q | Channel::R => 6,
        Channel::Phi | Channel::Theta | Channel::Psi => 6,
        Channel::Ax | Channel::Ay | Channel::Az => 4,
        Channel::Airspeed | Channel::ClimbRate | Channel::U | Channel::V | Channel::W => 3,
        Channel::Altitude => 2,
        Channel::Named(_) => 6,
    }
}

/// A value in record units as the writers print it.
pub fn format_value(ch: Channel, record_value: f64) -> String {
    let s = format!("{:.*}", resolution_decimals(ch), record_value);
    // "-0.0000" reads back as -0; keep the sign of true zero out of the file.
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') { s[1..].to_string() } else { s }
}

/// The samples of one topic: time stamps (ns) and, per message, one value per
/// field in record (SI) units (NaN = field absent from that message).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicStream {
    pub topic: String,
    pub fields: Vec<Channel>,
    pub t_ns: Vec<u64>,
    pub values: Vec<Vec<f64>>,
}

impl TopicStream {
    fn check(&self) -> Result<(), ExportError> {
        if self.values.len() != self.t_ns.len() || self.values.iter().any(|r| r.len() != self.fields.len()) {
            return Err(ExportError::Shape {
                topic: self.topic.clone(),
                values: self.values.len(),
                times: self.t_ns.len(),
            });
        }
        Ok(())
    }
}

/// Streams of a record in the convention's layout as it was recorded: each
/// topic at the rate its channels were read at (the record's provenance; its
/// own rate where that is not known), within the data runs, on the record's own
/// clock, without the samples where a channel has no value (a delay taken back
/// leaves none at a run's end).
pub fn streams_in_layout(r: &FlightRecord) -> Vec<TopicStream> {
    let base_hz = 1.0 / r.dt_s;
    let mut out = Vec::new();
    for topic in Channel::TOPICS.into_iter().chain([Channel::Named("").topic()]) {
        let fields = topic_fields(r, topic);
        if fields.is_empty() {
            continue;
        }
        let rate_hz = fields
            .iter()
            .filter_map(|c| r.provenance.channels.get(c).map(|p| p.rate_hz))
            .filter(|h| h.is_finite() && *h > 0.0)
            .fold(base_hz, f64::min);
        let stride = (base_hz / rate_hz).round().max(1.0) as usize;
        let (mut t_ns, mut values) = (Vec::new(), Vec::new());
        for run in &r.runs {
            for k in run.clone().step_by(stride) {
                let row: Vec<f64> = fields.iter().map(|c| r.channels[c][k] * c.record_per_model()).collect();
                if row.iter().all(|v| v.is_finite()) {
                    // (in integers: an epoch in ns is past f64's exact range)
                    let since_origin_ns = (r.t_s[k] * 1e9).round() as i64;
                    t_ns.push(u64::try_from(r.clock_origin_ns.saturating_add(since_origin_ns)).unwrap_or(0));
                    values.push(row);
                }
            }
        }
        out.push(TopicStream { topic: topic.to_string(), fields, t_ns, values });
    }
    out
}

/// The channels of `topic` that `r` holds, in the convention's order.
fn topic_fields(r: &FlightRecord, topic: &str) -> Vec<Channel> {
    // (the map's order is the convention's, then the names beyond it)
    r.channels.keys().copied().filter(|c| c.topic() == topic).collect()
}

/// Streams of a uniformly sampled record: every channel group at every sample.
pub fn streams_of_record(r: &FlightRecord) -> Vec<TopicStream> {
    let mut out = Vec::new();
    for topic in Channel::TOPICS.into_iter().chain([Channel::Named("").topic()]) {
        let fields = topic_fields(r, topic);
        if fields.is_empty() {
            continue;
        }
        let t_ns = r.t_s.iter().map(|t| (t * 1e9).round().max(0.0) as u64).collect();
        let values =
            (0..r.len()).map(|i| fields.iter().map(|c| r.channels[c][i] * c.record_per_model()).collect()).collect();
        out.push(TopicStream { topic: topic.to_string(), fields, t_ns, values });
    }
    out
}

fn json_schema(fields: &[Channel]) -> String {
    let props: Vec<String> = fields.iter().map(|c| format!("\"{}\":{{\"type\":\"number\"}}", c.name())).collect();
    format!("{{\"type\":\"object\",\"properties\":{{{}}}}}", props.join(","))
}

/// The record as MCAP bytes (zstd chunks, all CRCs), messages in time order.
pub fn to_mcap(
    streams: &[TopicStream],
    metadata: &[(String, String)],
    markers: &[ManeuverMarker],
) -> Result<Vec<u8>, ExportError> {
    for s in streams {
        s.check()?;
    }
    let e = |e: mcap::McapError| ExportError::Mcap(e.to_string());
    let mut cursor = std::io::Cursor::new(Vec::new());
    {
        // The crate writes the summary's repeated schemas and channels, and the chunk
        // index, in hash-map order, which would make the same record come out in
        // different bytes from run to run.  Without them readers scan the file
        // linearly (the official Python reader does so when there is no chunk index).
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .repeat_schemas(false)
            .repeat_channels(false)
            .emit_chunk_indexes(false)
            .profile("")
            .library(format!("uh1h-fit {}", env!("CARGO_PKG_VERSION")))
            .create(&mut cursor)
            .map_err(e)?;
        let mut ids = Vec::new();
        for s in streams {
            let schema = w
                .add_schema(s.topic.trim_start_matches('/'), "jsonschema", json_schema(&s.fields).as_bytes())
                .map_err(e)?;
            ids.push(w.add_channel(schema, &s.topic, "json", &BTreeMap::new()).map_err(e)?);
        }
        let marker_channel = if markers.is_empty() {
            None
        } else {
            let schema = w
                .add_schema(
                    "maneuver",
                    "jsonschema",
                    br#"{"type":"object","properties":{"name":{"type":"string"},"condition":{"type":"string"},"axis":{"type":"string"},"start_s":{"type":"number"},"end_s":{"type":"number"}}}"#,
                )
                .map_err(e)?;
            Some(w.add_channel(schema, "/maneuver", "json", &BTreeMap::new()).map_err(e)?)
        };
        // Merge the streams in time order (ties: stream order).
        let mut next = vec![0usize; streams.len()];
        let mut sequence = vec![0u32; streams.len()];
        let mut buf = String::new();
        loop {
            let mut best: Option<(u64, usize)> = None;
            for (k, s) in streams.iter().enumerate() {
                if let Some(&t) = s.t_ns.get(next[k])
                    && best.is_none_or(|(bt, _)| t < bt)
                {
                    best = Some((t, k));
                }
            }
            let Some((t, k)) = best else { break };
            let s = &streams[k];
            buf.clear();
            buf.push('{');
            let mut first = true;
            for (c, v) in s.fields.iter().zip(&s.values[next[k]]) {
                if !v.is_finite() {
                    continue;
                }
                if !first {
                    buf.push(',');
                }
                first = false;
                let _ = write!(buf, "\"{}\":{}", c.name(), format_value(*c, *v));
            }
            buf.push('}');
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ids[k],
                    sequence: sequence[k],
                    log_time: t,
                    publish_time: t,
                },
                buf.as_bytes(),
            )
            .map_err(e)?;
            sequence[k] += 1;
            next[k] += 1;
        }
        if let Some(id) = marker_channel {
            for (i, m) in markers.iter().enumerate() {
                let mut body = serde_json::json!({
                    "name": m.name, "condition": m.condition, "axis": m.axis.name(), "start_s": m.start_s, "end_s": m.end_s,
                });
                if let Some(kt) = m.airspeed_kt {
                    body["airspeed_kt"] = serde_json::json!(kt);
                }
                let t = (m.start_s * 1e9).round().max(0.0) as u64;
                w.write_to_known_channel(
                    &mcap::records::MessageHeader { channel_id: id, sequence: i as u32, log_time: t, publish_time: t },
                    body.to_string().as_bytes(),
                )
                .map_err(e)?;
            }
        }
        if !metadata.is_empty() {
            let metadata: BTreeMap<String, String> = metadata.iter().cloned().collect();
            w.write_metadata(&mcap::records::Metadata { name: "aircraft".into(), metadata }).map_err(e)?;
        }
        w.finish().map_err(e)?;
    }
    Ok(cursor.into_inner())
}

/// The record as CSV: one row per distinct time stamp of any stream, an empty
/// cell where a channel has no sample at that instant.
pub fn to_csv(
    streams: &[TopicStream],
    metadata: &[(String, String)],
    markers: &[ManeuverMarker],
) -> Result<String, ExportError> {
    for s in streams {
        s.check()?;
    }
    let mut out = String::new();
    for (k, v) in metadata {
        let _ = writeln!(out, "# {k} = {v}");
    }
    for m in markers {
        out.push_str(&m.csv_line());
    }
    let mut channels: Vec<Channel> = streams.iter().flat_map(|s| s.fields.iter().copied()).collect();
    channels.sort();
    channels.dedup();
    let columns: Vec<(usize, usize, Channel)> = channels
        .iter()
        .filter_map(|c| {
            streams.iter().enumerate().find_map(|(si, s)| s.fields.iter().position(|f| f == c).map(|fi| (si, fi, *c)))
        })
        .collect();
    out.push_str("time_s");
    for (_, _, c) in &columns {
        out.push(',');
        out.push_str(c.name());
    }
    out.push('\n');
    let times: BTreeSet<u64> = streams.iter().flat_map(|s| s.t_ns.iter().copied()).collect();
    let mut next = vec![0usize; streams.len()];
    let mut row: Vec<Option<f64>> = vec![None; columns.len()];
    for t in times {
        for r in row.iter_mut() {
            *r = None;
        }
        for (si, s) in streams.iter().enumerate() {
            if s.t_ns.get(next[si]) == Some(&t) {
                for (col, (csi, fi, _)) in columns.iter().enumerate() {
                    if *csi == si {
                        row[col] = Some(s.values[next[si]][*fi]);
                    }
                }
                next[si] += 1;
            }
        }
        // The same f64 the MCAP reader makes of log_time.
        let _ = write!(out, "{}", t as f64 * 1e-9);
        for (cell, (_, _, c)) in row.iter().zip(&columns) {
            out.push(',');
            if let Some(v) = cell
                && v.is_finite()
            {
                out.push_str(&format_value(*c, *v));
            }
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_rounded_to_resolution() {
        assert_eq!(format_value(Channel::P, 0.012_345_678), "0.012346");
        assert_eq!(format_value(Channel::Altitude, 152.399), "152.40");
        assert_eq!(format_value(Channel::P, -0.000_000_1), "0.000000");
    }
}
