//! The MCAP reader.
//!
//! The record framing (opcode, length, body) is walked here with checked
//! arithmetic; the `mcap` crate parses the bodies of the records we use (schema,
//! channel, message, chunk, metadata).  Chunks are decompressed here with a bound
//! on their size and checked against their CRC, and the data-section CRC is
//! checked where the writer recorded one, so a truncated or corrupted file is an
//! error that says where, never a panic or a hang.
//!
//! Messages: `json` (the convention, or any JSON through a channel map) and `cdr`
//! messages of any ROS 2 type, decoded from the `ros2msg` schema the file carries
//! ([`super::ros`]).  The marker topic (`/maneuver` unless the map says otherwise;
//! JSON, or a ROS 2 message whose string field holds the JSON marker) gives
//! maneuver markers; a metadata record named `aircraft` gives the record's
//! metadata.
//!
//! Time stamps are read in integer nanoseconds.  A record whose clock reads more
//! than [`super::EPOCH_CLOCK_NS`] (a recorder stamping from 1970) is counted from
//! its first stamp, subtracted in integers before the conversion to seconds;
//! other clocks are kept as they are.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Read;
use std::sync::Arc;

use mcap::records::{ChunkHeader, Record, op};

use super::channel_map::Stamp;
use super::json::{self, Field};
use super::ros::{Extractor, RosError, RosSchema};
use super::units::{Conversion, conversion};
use super::{IngestError, IngestOptions, RawChannel, RawRecord, check_times, clock_origin_ns, parse_marker_fields};
use crate::record::channels::Channel;

/// The MCAP magic bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Largest decompressed chunk accepted.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

struct Wanted {
    channel: Channel,
    path: super::ros::FieldPath,
    conversion: Conversion,
    scale: f64,
    offset: f64,
    values: Vec<f64>,
    dropouts: usize,
}

#[derive(Default)]
struct Topic {
    name: String,
    /// Sample times on the record's clock, ns.
    times_ns: Vec<i64>,
    stamp: Stamp,
    wanted: Vec<Wanted>,
    /// Scratch for the JSON scanner.
    fields: Vec<Field>,
    /// The dotted paths of the topic's fields, for JSON messages (`None`: a path
    /// has array steps, which only ROS 2 messages take).
    json_paths: Option<Vec<Vec<String>>>,
    /// Scratch for the ROS 2 extractor.
    numbers: Vec<f64>,
}

/// A schema as the file holds it.
struct SchemaRecord {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

/// A ROS 2 channel's schema, parsed, with the topic's paths compiled against it.
struct RosChannel {
    schema: RosSchema,
    extractor: Extractor,
}

/// Where a channel's messages go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    /// A topic of the map (index into the reader's topics).
    Topic(usize),
    /// The maneuver markers.
    Marker,
    /// No channel wants it.
    Ignored,
}

struct ChannelInfo {
    topic: String,
    encoding: String,
    schema_id: u16,
    route: Route,
    /// Parsed at the channel's first message (the error, if it cannot be).
    ros: Option<Result<Arc<RosChannel>, RosError>>,
}

struct Reader<'o> {
    path: String,
    opts: &'o IngestOptions,
    schemas: BTreeMap<u16, SchemaRecord>,
    channels: BTreeMap<u16, ChannelInfo>,
    /// The first message's log time, ns: times in messages are counted from it.
    first_log_ns: Option<u64>,
    topics: Vec<Topic>,
    metadata: BTreeMap<String, String>,
    markers: Vec<crate::record::ManeuverMarker>,
    warnings: Vec<String>,
    ignored_topics: BTreeMap<String, usize>,
}

fn mcap_err(path: &str, detail: impl Into<String>) -> IngestError {
    IngestError::Mcap { path: path.to_string(), detail: detail.into() }
}

/// Walk records in `buf[pos..end]`; calls `f(opcode, body, offset)` for each.
/// Returns the offset after the last complete record and whether the walk stopped
/// at a footer.
fn walk<'a>(
    buf: &'a [u8],
    mut pos: usize,
    end: usize,
    mut f: impl FnMut(u8, &'a [u8], usize) -> Result<bool, IngestError>,
    path: &str,
    what: &str,
) -> Result<(usize, bool), IngestError> {
    while pos < end {
        if end - pos < 9 {
            return Err(truncated(path, what, pos, end));
        }
        let opcode = buf[pos];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&buf[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len_bytes);
        let body_start = pos + 9;
        let body_end = usize::try_from(len).ok().and_then(|l| body_start.checked_add(l)).filter(|e| *e <= end);
        let Some(body_end) = body_end else {
            return Err(truncated(path, what, pos, end));
        };
        let stop = f(opcode, &buf[body_start..body_end], pos)?;
        pos = body_end;
        if stop {
            return Ok((pos, true));
        }
    }
    Ok((pos, false))
}

fn truncated(path: &str, what: &str, pos: usize, end: usize) -> IngestError {
    mcap_err(
        path,
        format!("{what} is truncated: a record at byte {pos} runs past the end ({end} bytes); the file was cut off"),
    )
}

/// Decompress a chunk's records, bounded and CRC-checked.
fn decompress<'a>(header: &ChunkHeader, data: &'a [u8], path: &str, at: usize) -> Result<Cow<'a, [u8]>, IngestError> {
    let size = header.uncompressed_size;
    if size > MAX_CHUNK_BYTES {
        return Err(mcap_err(
            path,
            format!("chunk at byte {at} claims {size} uncompressed bytes (limit {MAX_CHUNK_BYTES})"),
        ));
    }
    let size = size as usize;
    let out: Cow<[u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => Cow::Owned(
            zstd::bulk::decompress(data, size)
                .map_err(|e| mcap_err(path, format!("chunk at byte {at}: zstd decompression failed: {e}")))?,
        ),
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            let decoder = lz4::Decoder::new(std::io::Cursor::new(data))
                .map_err(|e| mcap_err(path, format!("chunk at byte {at}: lz4: {e}")))?;
            decoder
                .take(size as u64 + 1)
                .read_to_end(&mut out)
                .map_err(|e| mcap_err(path, format!("chunk at byte {at}: lz4 decompression failed: {e}")))?;
            Cow::Owned(out)
        }
        other => return Err(mcap_err(path, format!("chunk at byte {at} uses unsupported compression `{other}`"))),
    };
    if out.len() != size {
        return Err(mcap_err(
            path,
            format!("chunk at byte {at} decompressed to {} bytes, its header says {size}", out.len()),
        ));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != header.uncompressed_crc {
            return Err(mcap_err(
                path,
                format!("chunk at byte {at} is corrupt (CRC {crc:08X}, recorded {:08X})", header.uncompressed_crc),
            ));
        }
    }
    Ok(out)
}

/// A cursor over a record body that checks every length prefix against what is
/// left.  The `mcap` crate reserves a string's or a byte array's claimed length
/// before reading it, so a corrupt length (0xFFFFFFFF) would ask for gigabytes;
/// checked here first, it is an error naming the field (found by fuzzing).
struct Lengths<'a> {
    body: &'a [u8],
    pos: usize,
}

/// A length prefix that does not fit its record.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum LengthError {
    #[error("{what} runs past the end of the record")]
    PastEnd { what: String },
    #[error("{what} is too long")]
    TooLong { what: String },
}

impl Lengths<'_> {
    fn skip(&mut self, n: usize, what: &str) -> Result<(), LengthError> {
        if self.body.len() - self.pos < n {
            return Err(LengthError::PastEnd { what: what.to_string() });
        }
        self.pos += n;
        Ok(())
    }

    fn prefixed(&mut self, prefix: usize, what: &str) -> Result<usize, LengthError> {
        let at = self.pos;
        self.skip(prefix, what)?;
        let mut b = [0u8; 8];
        b[..prefix].copy_from_slice(&self.body[at..at + prefix]);
        let n = usize::try_from(u64::from_le_bytes(b)).map_err(|_| LengthError::TooLong { what: what.to_string() })?;
        let start = self.pos;
        self.skip(n, &format!("{what} ({n} bytes)"))?;
        Ok(start)
    }

    fn string(&mut self, what: &str) -> Result<(), LengthError> {
        self.prefixed(4, what).map(|_| ())
    }

    /// A string-to-string map: a u32 byte length, then key and value strings.
    fn map(&mut self, what: &str) -> Result<(), LengthError> {
        let start = self.prefixed(4, what)?;
        let mut inner = Lengths { body: &self.body[start..self.pos], pos: 0 };
        while inner.pos < inner.body.len() {
            inner.string(&format!("a key of {what}"))?;
            inner.string(&format!("a value of {what}"))?;
        }
        Ok(())
    }
}

/// Check the length prefixes of the records we parse (see [`Lengths`]).
fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), LengthError> {
    let mut c = Lengths { body, pos: 0 };
    match opcode {
        op::SCHEMA => {
            c.skip(2, "the schema id")?;
            c.string("the schema name")?;
            c.string("the schema encoding")?;
            c.prefixed(4, "the schema data")?;
        }
        op::CHANNEL => {
            c.skip(4, "the channel and schema ids")?;
            c.string("the channel topic")?;
            c.string("the message encoding")?;
            c.map("the channel metadata")?;
        }
        op::MESSAGE => c.skip(22, "the message header")?,
        op::CHUNK => {
            c.skip(28, "the chunk header")?;
            c.string("the chunk compression")?;
            c.prefixed(8, "the chunk records")?;
        }
        op::METADATA => {
            c.string("the metadata name")?;
            c.map("the metadata")?;
        }
        _ => {}
    }
    Ok(())
}

impl Reader<'_> {
    fn record(&mut self, opcode: u8, body: &[u8], at: usize, in_chunk: bool) -> Result<bool, IngestError> {
        if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::METADATA | op::FOOTER) {
            return Ok(false);
        }
        if opcode == op::FOOTER {
            return Ok(!in_chunk);
        }
        check_lengths(opcode, body)
            .map_err(|e| mcap_err(&self.path, format!("record at byte {at} is malformed: {e}")))?;
        let parsed = mcap::parse_record(opcode, body)
            .map_err(|e| mcap_err(&self.path, format!("record at byte {at} cannot be parsed: {e}")))?;
        match parsed {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    SchemaRecord { name: header.name, encoding: header.encoding, data: data.into_owned() },
                );
            }
            Record::Channel(c) => {
                let route = if c.topic == self.opts.channel_map.markers.topic {
                    Route::Marker
                } else {
                    self.topics.iter().position(|t| t.name == c.topic).map(Route::Topic).unwrap_or(Route::Ignored)
                };
                self.channels.insert(
                    c.id,
                    ChannelInfo {
                        topic: c.topic,
                        encoding: c.message_encoding,
                        schema_id: c.schema_id,
                        route,
                        ros: None,
                    },
                );
            }
            Record::Message { header, data } => self.message(header.channel_id, header.log_time, &data)?,
            Record::Chunk { header, data } => {
                if in_chunk {
                    return Err(mcap_err(&self.path, format!("chunk nested in a chunk at byte {at}")));
                }
                let inner = decompress(&header, &data, &self.path, at)?;
                let inner: &[u8] = &inner;
                let path = self.path.clone();
                let what = format!("chunk at byte {at}");
                walk(inner, 0, inner.len(), |op, b, _| self.record(op, b, at, true), &path, &what)?;
            }
            Record::Metadata(m) => {
                if m.name == "aircraft" {
                    self.metadata.extend(m.metadata);
                } else {
                    for (k, v) in m.metadata {
                        self.metadata.insert(format!("{}.{k}", m.name), v);
                    }
                }
            }
            _ => {}
        }
        Ok(false)
    }

    /// Seconds of a log time for messages: counted from the first message when
    /// the clock is an epoch clock.
    fn seconds(&self, log_time_ns: u64) -> f64 {
        let ns = |t: u64| i64::try_from(t).unwrap_or(i64::MAX);
        let origin = clock_origin_ns(ns(self.first_log_ns.unwrap_or(log_time_ns)));
        ns(log_time_ns).saturating_sub(origin) as f64 * 1e-9
    }

    /// The parsed schema of a ROS 2 channel, with its topic's paths compiled
    /// against it (once, at the channel's first message).
    fn ros_channel(&mut self, channel_id: u16) -> Result<Arc<RosChannel>, RosError> {
        let info = self.channels.get_mut(&channel_id).ok_or_else(|| RosError::Schema("unknown channel".into()))?;
        if let Some(done) = &info.ros {
            return done.clone();
        }
        let (paths, stamp) = match info.route {
            Route::Topic(i) => (
                self.topics[i].wanted.iter().map(|w| w.path.clone()).collect::<Vec<_>>(),
                self.topics[i].stamp == Stamp::Header,
            ),
            _ => (Vec::new(), false),
        };
        let parsed = (|| {
            let sr = self.schemas.get(&info.schema_id).ok_or_else(|| {
                RosError::Schema(format!(
                    "its schema (id {}) is not in the file, so its messages cannot be decoded",
                    info.schema_id
                ))
            })?;
            if sr.encoding != "ros2msg" {
                return Err(RosError::Schema(format!(
                    "its schema `{}` is encoded as `{}`; CDR messages are read from `ros2msg` schemas",
                    sr.name, sr.encoding
                )));
            }
            let text = std::str::from_utf8(&sr.data)
                .map_err(|_| RosError::Schema(format!("schema `{}` is not UTF-8 text", sr.name)))?;
            let schema = RosSchema::parse(&sr.name, text)?;
            let extractor = Extractor::new(&schema, &paths, stamp)?;
            Ok(Arc::new(RosChannel { schema, extractor }))
        })();
        info.ros = Some(parsed.clone());
        parsed
    }

    fn message(&mut self, channel_id: u16, log_time_ns: u64, data: &[u8]) -> Result<(), IngestError> {
        self.first_log_ns.get_or_insert(log_time_ns);
        let time_s = self.seconds(log_time_ns);
        let Some(info) = self.channels.get(&channel_id) else {
            return Err(mcap_err(
                &self.path,
                format!("message at t = {time_s:.3} s refers to unknown channel id {channel_id}"),
            ));
        };
        let ti = match info.route {
            Route::Ignored => {
                *self.ignored_topics.entry(info.topic.clone()).or_default() += 1;
                return Ok(());
            }
            Route::Marker => {
                let encoding = info.encoding.clone();
                return self.marker(channel_id, &encoding, data, time_s);
            }
            Route::Topic(i) => i,
        };
        let bad = |path: &str, topic: &str, detail: String| bad_message(path, topic, time_s, detail);
        let mut stamp_ns = i64::try_from(log_time_ns).map_err(|_| {
            bad(&self.path, &info.topic, format!("log time {log_time_ns} ns is beyond any clock (more than 2^63 ns)"))
        })?;
        let encoding = match info.encoding.as_str() {
            "json" => "json",
            "cdr" => "cdr",
            other => {
                return Err(IngestError::UnknownEncoding {
                    path: self.path.clone(),
                    topic: info.topic.clone(),
                    encoding: other.to_string(),
                });
            }
        };
        match encoding {
            "json" => {
                let topic = &mut self.topics[ti];
                if topic.stamp == Stamp::Header {
                    return Err(bad(
                        &self.path,
                        &topic.name,
                        "`time = \"header\"` needs ROS 2 messages; this topic is JSON".into(),
                    ));
                }
                let Some(paths) = &topic.json_paths else {
                    let w = topic.wanted.iter().find(|w| w.path.dotted().is_none()).map(|w| w.path.text.clone());
                    return Err(bad(
                        &self.path,
                        &topic.name,
                        format!(
                            "field `{}` has array steps, which JSON messages do not take (dotted fields only)",
                            w.unwrap_or_default()
                        ),
                    ));
                };
                json::extract(data, paths, &mut topic.fields)
                    .map_err(|d| bad(&self.path, &topic.name, d.to_string()))?;
            }
            _ => {
                let ros = match self.channels.get(&channel_id).and_then(|c| c.ros.clone()) {
                    Some(done) => done,
                    None => self.ros_channel(channel_id),
                }
                .map_err(|e| IngestError::UnsupportedSchema {
                    path: self.path.clone(),
                    topic: self.topics[ti].name.clone(),
                    detail: e.to_string(),
                })?;
                let topic = &mut self.topics[ti];
                let stamp = ros
                    .extractor
                    .read(&ros.schema, data, &mut topic.numbers)
                    .map_err(|d| bad(&self.path, &topic.name, d.to_string()))?;
                if topic.stamp == Stamp::Header {
                    stamp_ns =
                        stamp.ok_or_else(|| bad(&self.path, &topic.name, "the message has no header.stamp".into()))?;
                }
                for (f, v) in topic.fields.iter_mut().zip(&topic.numbers) {
                    *f = if v.is_finite() { Field::Number(*v) } else { Field::NotNumber(format!("{v}")) };
                }
            }
        }
        let topic = &mut self.topics[ti];
        topic.times_ns.push(stamp_ns);
        for (w, f) in topic.wanted.iter_mut().zip(&topic.fields) {
            match f {
                Field::Number(v) => w.values.push(w.conversion.apply(v * w.scale + w.offset)),
                Field::Absent => {
                    w.values.push(f64::NAN);
                    w.dropouts += 1;
                }
                Field::NotNumber(text) => {
                    let source_name = format!("{} field {}", topic.name, w.path.text);
                    let non_finite =
                        matches!(text.as_str(), "NaN" | "Infinity" | "-Infinity" | "inf" | "-inf" | "NaN ");
                    let path = self.path.clone();
                    return Err(if non_finite {
                        IngestError::NonFinite { path, channel: w.channel, source_name, time_s, value: text.clone() }
                    } else {
                        IngestError::NotNumeric { path, channel: w.channel, source_name, time_s, value: text.clone() }
                    });
                }
            }
        }
        Ok(())
    }

    /// A maneuver marker: a JSON message, or a ROS 2 message whose string field
    /// (`markers.field` of the map, `data` by default) holds the JSON marker.
    fn marker(&mut self, channel_id: u16, encoding: &str, data: &[u8], time_s: f64) -> Result<(), IngestError> {
        let topic = self.opts.channel_map.markers.topic.clone();
        let file = self.path.clone();
        let bad = |detail: String| IngestError::BadMessage { path: file.clone(), topic: topic.clone(), time_s, detail };
        let text: Vec<u8> = match encoding {
            "json" => data.to_vec(),
            "cdr" => {
                let ros = self.ros_channel(channel_id).map_err(|e| IngestError::UnsupportedSchema {
                    path: self.path.clone(),
                    topic: topic.clone(),
                    detail: e.to_string(),
                })?;
                let value = ros.schema.decode(data).map_err(|e| bad(e.to_string()))?;
                let field = &self.opts.channel_map.markers.field;
                super::ros::string_field(&value, field)
                    .ok_or_else(|| bad(format!("the marker message has no string field `{field}`")))?
                    .as_bytes()
                    .to_vec()
            }
            other => {
                return Err(IngestError::UnknownEncoding {
                    path: self.path.clone(),
                    topic: topic.clone(),
                    encoding: other.to_string(),
                });
            }
        };
        let v: serde_json::Value =
            serde_json::from_slice(&text).map_err(|e| bad(format!("the marker is not JSON: {e}")))?;
        let text = |k: &str| -> Result<String, IngestError> {
            match v.get(k) {
                Some(serde_json::Value::String(s)) => Ok(s.clone()),
                Some(serde_json::Value::Number(n)) => Ok(n.to_string()),
                _ => Err(bad(format!("missing `{k}`"))),
            }
        };
        // (optional: absent or null is none)
        let airspeed = v.get("airspeed_kt").filter(|a| !a.is_null()).map(|a| match a {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        });
        let m = parse_marker_fields(
            &text("name")?,
            &text("condition")?,
            &text("axis")?,
            &text("start_s")?,
            &text("end_s")?,
            airspeed.as_deref(),
            &self.path,
        )?;
        self.markers.push(m);
        Ok(())
    }
}

/// Read an MCAP file held in memory.
pub fn read(buf: &[u8], path: &str, opts: &IngestOptions) -> Result<RawRecord, IngestError> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(mcap_err(path, "not an MCAP file (bad magic bytes at the start)"));
    }
    // Topics and fields wanted, from the channel map.
    let mut topics: Vec<Topic> = Vec::new();
    for (&ch, src) in &opts.channel_map.sources {
        let conv = conversion(&src.unit, ch, opts.throws.of(ch)).map_err(|m| IngestError::ChannelMap {
            path: opts.channel_map.origin.clone().unwrap_or_default(),
            detail: format!("{ch}: {m}"),
        })?;
        let i = match topics.iter().position(|t| t.name == src.topic) {
            Some(i) => i,
            None => {
                topics.push(Topic { name: src.topic.clone(), json_paths: Some(Vec::new()), ..Topic::default() });
                topics.len() - 1
            }
        };
        let t = &mut topics[i];
        t.stamp = src.time;
        t.json_paths = match (t.json_paths.take(), src.field.dotted()) {
            (Some(mut v), Some(p)) => {
                v.push(p);
                Some(v)
            }
            _ => None,
        };
        t.fields.push(Field::Absent);
        t.wanted.push(Wanted {
            channel: ch,
            path: src.field.clone(),
            conversion: conv,
            scale: src.scale,
            offset: src.offset,
            values: Vec::new(),
            dropouts: 0,
        });
    }
    let mut r = Reader {
        path: path.to_string(),
        opts,
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        first_log_ns: None,
        topics,
        metadata: BTreeMap::new(),
        markers: Vec::new(),
        warnings: Vec::new(),
        ignored_topics: BTreeMap::new(),
    };
    let mut data_end: Option<(usize, u32)> = None;
    let walked = walk(
        buf,
        MAGIC.len(),
        buf.len(),
        |opcode, body, at| {
            if opcode == op::DATA_END && body.len() >= 4 {
                data_end = Some((at, u32::from_le_bytes([body[0], body[1], body[2], body[3]])));
                return Ok(false);
            }
            r.record(opcode, body, at, false)
        },
        path,
        "file",
    );
    match walked {
        Ok((end, true)) => {
            if buf.len() - end < MAGIC.len() || &buf[end..end + MAGIC.len()] != MAGIC {
                return Err(mcap_err(path, "the footer is not followed by the closing magic bytes"));
            }
        }
        Ok((_, false)) => {
            let msg = "file ends without a footer: the recording was not closed";
            if r.opts.salvage_truncated {
                r.warnings.push(format!("{path}: {msg}; read up to the end"));
            } else {
                return Err(mcap_err(path, format!("{msg} (read it anyway with --salvage)")));
            }
        }
        Err(IngestError::Mcap { detail, .. }) if r.opts.salvage_truncated && detail.contains("truncated") => {
            r.warnings.push(format!("{path}: {detail}; the data before the cut were kept"));
        }
        Err(e) => return Err(e),
    }
    if let Some((at, crc)) = data_end
        && crc != 0
    {
        let calc = crc32fast::hash(&buf[..at]);
        if calc != crc {
            return Err(mcap_err(path, format!("data section is corrupt (CRC {calc:08X}, recorded {crc:08X})")));
        }
    }
    for (topic, n) in &r.ignored_topics {
        r.warnings.push(format!("{path}: topic {topic} ({n} messages) is not mapped to any channel and was ignored"));
    }

    // The record's clock: counted from its first stamp when it is an epoch clock.
    let first = r.topics.iter().filter_map(|t| t.times_ns.iter().min().copied()).min();
    let origin_ns = first.map(clock_origin_ns).unwrap_or(0);
    let origin_s = origin_ns as f64 * 1e-9;
    for m in r.markers.iter_mut() {
        m.start_s -= origin_s;
        m.end_s -= origin_s;
    }
    let mut channels = BTreeMap::new();
    for t in r.topics {
        let name = t.name;
        if t.times_ns.is_empty() {
            continue;
        }
        let times: Vec<f64> = t.times_ns.iter().map(|&ns| ns.saturating_sub(origin_ns) as f64 * 1e-9).collect();
        check_times(&times, &name, path)?;
        let times = Arc::new(times);
        for w in t.wanted {
            if w.values.iter().all(|v| v.is_nan()) {
                continue;
            }
            channels.insert(
                w.channel,
                RawChannel {
                    source: format!("{name} field {}", w.path.text),
                    t_s: times.clone(),
                    v: w.values,
                    dropouts: w.dropouts,
                },
            );
        }
    }
    Ok(RawRecord {
        channels,
        metadata: r.metadata,
        markers: r.markers,
        warnings: r.warnings,
        format: super::Format::Mcap,
        clock_origin_ns: origin_ns,
    })
}
/// A message that cannot be read: the file, its topic, its time and what is wrong.
fn bad_message(path: &str, topic: &str, time_s: f64, detail: String) -> IngestError {
    IngestError::BadMessage { path: path.to_string(), topic: topic.to_string(), time_s, detail }
}
