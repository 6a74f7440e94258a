//! The CSV reader (polars).
//!
//! Layout: `# key = value` metadata lines (and `# maneuver = name, condition, axis,
//! start_s, end_s` markers) before a header row; the time column (`time_s` by
//! default); one row per sample; an empty cell is a missing sample.

use std::collections::BTreeMap;
use std::sync::Arc;

use polars::prelude::*;

use super::units::conversion;
use super::{IngestError, IngestOptions, RawChannel, RawRecord, check_order, check_times, parse_marker_fields};
use crate::record::channels::Channel;

fn csv_err(path: &str, detail: impl Into<String>) -> IngestError {
    IngestError::Csv { path: path.to_string(), detail: detail.into() }
}

/// What the leading `#` lines hold: metadata, markers, and the offset of the header.
type Preamble = (BTreeMap<String, String>, Vec<crate::record::ManeuverMarker>, usize);

/// Split off the leading `#` lines.
fn preamble(bytes: &[u8], path: &str) -> Result<Preamble, IngestError> {
    let mut metadata = BTreeMap::new();
    let mut markers = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map(|i| pos + i + 1).unwrap_or(bytes.len());
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| csv_err(path, format!("metadata line at byte {pos} is not UTF-8")))?;
        let trimmed = line.trim();
        if trimmed.is_empty() {
            pos = end;
            continue;
        }
        let Some(comment) = trimmed.strip_prefix('#') else {
            break;
        };
        if let Some((k, v)) = comment.split_once('=') {
            let (k, v) = (k.trim(), v.trim());
            if k == "maneuver" {
                let f: Vec<&str> = v.split(',').map(str::trim).collect();
                if !(5..=6).contains(&f.len()) {
                    return Err(IngestError::Marker {
                        path: path.to_string(),
                        detail: format!(
                            "`# maneuver = {v}` needs 5 fields: name, condition, axis, start_s, end_s (and \
                             optionally airspeed_kt)"
                        ),
                    });
                }
                markers.push(parse_marker_fields(f[0], f[1], f[2], f[3], f[4], f.get(5).copied(), path)?);
            } else if !k.is_empty() {
                metadata.insert(k.to_string(), v.to_string());
            }
        }
        pos = end;
    }
    Ok((metadata, markers, pos))
}

/// A time written in decimal (`1702468800.010000`, `-0.5`, `1.5e3`) in a unit of
/// `ns_per_unit` nanoseconds, as integer nanoseconds: exactly for plain decimals
/// (to the nanosecond), through `f64` for exponent notation.
pub fn time_ns(text: &str, ns_per_unit: i64) -> Option<i64> {
    let t = text.trim();
    if t.contains(['e', 'E']) {
        let v: f64 = t.parse().ok()?;
        let ns = v * ns_per_unit as f64;
        return (ns.is_finite() && ns.abs() < 9.0e18).then(|| ns.round() as i64);
    }
    let (negative, digits) = match t.as_bytes().first()? {
        b'-' => (true, &t[1..]),
        b'+' => (false, &t[1..]),
        _ => (false, t),
    };
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    if (int.is_empty() && frac.is_empty())
        || !int.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
        || int.len() > 19
    {
        return None;
    }
    let unit = i128::from(ns_per_unit);
    let whole: i128 = if int.is_empty() { 0 } else { int.parse().ok()? };
    // The fraction to 18 digits is plenty for any unit down to the nanosecond.
    let frac = &frac[..frac.len().min(18)];
    let scale = 10i128.pow(frac.len() as u32);
    let part: i128 = if frac.is_empty() { 0 } else { frac.parse().ok()? };
    let ns = whole.checked_mul(unit)? + (part * unit + scale / 2) / scale;
    let ns = if negative { -ns } else { ns };
    i64::try_from(ns).ok()
}

/// A header cell as its column's name: trimmed, and without the double quotes
/// some writers put round every name (pyarrow, R's `write.csv`), a doubled
/// quote inside as one.
fn column_name(cell: &str) -> String {
    let cell = cell.trim();
    match cell.strip_prefix('"').and_then(|c| c.strip_suffix('"')) {
        Some(inner) => inner.replace("\"\"", "\""),
        None => cell.to_string(),
    }
}

/// Find the first cell of `column` that is not a number, for a precise message.
fn first_bad_cell(body: &[u8], column: &str, time_column: &str) -> Option<(usize, String, String)> {
    let text = std::str::from_utf8(body).ok()?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next()?.split(',').map(column_name).collect();
    let ci = header.iter().position(|h| h == column)?;
    let ti = header.iter().position(|h| h == time_column);
    for (row, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let cell = cells.get(ci).map(|c| c.trim()).unwrap_or("");
        if !cell.is_empty() && cell.parse::<f64>().is_err() {
            let t = ti.and_then(|i| cells.get(i)).map(|c| c.trim().to_string()).unwrap_or_default();
            return Some((row + 1, t, cell.to_string()));
        }
    }
    None
}

/// Read a CSV flight record.
// Long: The reader's passes over the bytes (header, columns, units, time base) share the parser's buffers on the ingest's hot path.
#[allow(clippy::too_many_lines)]
pub fn read(bytes: Vec<u8>, path: &str, opts: &IngestOptions) -> Result<RawRecord, IngestError> {
    let (metadata, markers, header_at) = preamble(&bytes, path)?;
    if header_at >= bytes.len() {
        return Err(csv_err(path, "no header row after the metadata lines"));
    }
    let body = &bytes[header_at..];
    let header_line = body.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let header: Vec<String> = String::from_utf8_lossy(header_line).trim().split(',').map(column_name).collect();
    let map = &opts.channel_map;
    let time_col = map.time.column.clone();
    if !header.contains(&time_col) {
        return Err(csv_err(path, format!("no time column `{time_col}` in the header ({})", header.join(", "))));
    }
    {
        let mut seen = std::collections::BTreeSet::new();
        if let Some(dup) = header.iter().find(|h| !seen.insert(h.as_str())) {
            return Err(csv_err(path, format!("column `{dup}` appears twice in the header")));
        }
    }
    // A column beyond the map whose header is a channel name is a channel of
    // its own, in the unit its name carries (a model the user writes may take it).
    // (read as text and kept only where every cell is a number: a column of
    // notes is no channel)
    let mut sources = map.sources.clone();
    let mut beyond: std::collections::BTreeSet<String> = std::collections::BTreeSet::new();
    for h in &header {
        let used = *h == time_col || sources.values().any(|s| s.column == *h);
        if let Some(ch) = Channel::of_name(h).filter(|c| c.is_named() && !used) {
            sources.entry(ch).or_insert_with(|| super::channel_map::Source::of(ch));
            beyond.insert(h.clone());
        }
    }
    let map = &super::channel_map::ChannelMap { sources, ..map.clone() };
    // Columns to read as numbers: the time and every channel's source column present.
    let mut wanted = vec![time_col.clone()];
    for (ch, src) in &map.sources {
        if header.contains(&src.column) {
            if !wanted.contains(&src.column) {
                wanted.push(src.column.clone());
            }
        } else if src.mapped {
            return Err(csv_err(
                path,
                format!("the channel map names column `{}` for {ch}, which the file does not have", src.column),
            ));
        }
    }
    // The time column as text, read to the nanosecond (an epoch time in seconds
    // has more digits than an f64 keeps); the channels as numbers.
    let schema = Schema::from_iter(wanted.iter().map(|c| {
        let text = *c == time_col || beyond.contains(c);
        Field::new(c.as_str().into(), if text { DataType::String } else { DataType::Float64 })
    }));
    let mut df = CsvReadOptions::default()
        .with_has_header(true)
        .with_infer_schema_length(Some(0))
        .with_schema_overwrite(Some(Arc::new(schema)))
        .into_reader_with_file_handle(std::io::Cursor::new(body))
        .finish()
        .map_err(|e| {
            let text = e.to_string();
            // Find which column failed and where, to name the channel and the time.
            for c in &wanted {
                if let Some((row, t, cell)) = first_bad_cell(body, c, &time_col) {
                    return csv_err(
                        path,
                        format!("column `{c}`: `{cell}` at data row {row} (time {t}) is not a number"),
                    );
                }
            }
            csv_err(path, text.replace('\n', " "))
        })?;
    // The text is parsed; free it before the columns are converted.
    let header_set: std::collections::BTreeSet<String> = header.iter().cloned().collect();
    drop(bytes);
    // Each column is taken out of the frame when converted, so that the frame and
    // the converted channels never both hold the whole record.
    let ns_per_unit = map.time.ns_per_unit().unwrap_or(1_000_000_000);
    let time = df.drop_in_place(&time_col).map_err(|e| csv_err(path, e.to_string()))?;
    let time = time.str().map_err(|e| csv_err(path, e.to_string()))?.clone();
    let mut t_ns = Vec::with_capacity(time.len());
    for (row, t) in time.iter().enumerate() {
        match t {
            Some(t) => match time_ns(t, ns_per_unit) {
                Some(ns) => t_ns.push(ns),
                None => {
                    return Err(csv_err(path, format!("time `{t}` at data row {} is not a finite number", row + 1)));
                }
            },
            None => return Err(csv_err(path, format!("time is missing at data row {}", row + 1))),
        }
    }
    drop(time);
    if t_ns.is_empty() {
        return Err(IngestError::Empty { path: path.to_string() });
    }
    // An epoch clock is counted from the first stamp, in integers (see EPOCH_CLOCK_NS).
    let origin_ns = super::clock_origin_ns(t_ns.iter().copied().min().unwrap_or(0));
    let t_s: Vec<f64> = t_ns.iter().map(|&ns| ns.saturating_sub(origin_ns) as f64 * 1e-9).collect();
    drop(t_ns);
    let mut markers = markers;
    let origin_s = origin_ns as f64 * 1e-9;
    for m in markers.iter_mut() {
        m.start_s -= origin_s;
        m.end_s -= origin_s;
    }
    // Rows may share a stamp when they hold different channels (a multi-rate
    // table merged by another program); each channel's own samples must still
    // be strictly increasing, checked below.
    check_order(&t_s, &format!("column `{time_col}`"), path)?;
    let times = Arc::new(t_s);
    // (each column as numbers, and how many of its cells were empty before
    // the cast: a text cell casts to none)
    let mut take = |name: &str| -> Result<(Float64Chunked, usize), IngestError> {
        let c = df.drop_in_place(name).map_err(|e| csv_err(path, e.to_string()))?;
        let empty = c.null_count();
        let c = c.cast(&DataType::Float64).map_err(|e| csv_err(path, e.to_string()))?;
        Ok((c.f64().map_err(|e| csv_err(path, e.to_string()))?.clone(), empty))
    };

    // Channels by source column (a column may feed more than one channel).
    let mut by_column: BTreeMap<&str, Vec<Channel>> = BTreeMap::new();
    for (&ch, src) in &map.sources {
        if header_set.contains(&src.column) {
            by_column.entry(src.column.as_str()).or_default().push(ch);
        }
    }
    let mut channels = BTreeMap::new();
    let mut skipped = Vec::new();
    for (column, chans) in by_column {
        let (raw, empty) = take(column)?;
        if beyond.contains(column) && raw.null_count() > empty {
            skipped.push(format!(
                "{path}: column `{column}` holds cells that are not numbers; it is no channel and was ignored"
            ));
            continue;
        }
        let complete = raw.null_count() == 0;
        for ch in chans {
            let src = &map.sources[&ch];
            let conv = conversion(&src.unit, ch, opts.throws.of(ch)).map_err(|m| IngestError::ChannelMap {
                path: map.origin.clone().unwrap_or_default(),
                detail: format!("{ch}: {m}"),
            })?;
            // An empty cell is no sample at that instant (multi-rate records leave the
            // cells of slower channels empty), so each column keeps its own instants.
            let mut v = Vec::with_capacity(raw.len() - raw.null_count());
            let mut t = Vec::new();
            for (k, x) in raw.iter().enumerate() {
                match x {
                    Some(x) if x.is_finite() => {
                        v.push(conv.apply(x * src.scale + src.offset));
                        if !complete {
                            t.push(times[k]);
                        }
                    }
                    Some(x) => {
                        return Err(IngestError::NonFinite {
                            path: path.to_string(),
                            channel: ch,
                            source_name: format!("column `{column}`"),
                            time_s: times[k],
                            value: format!("{x}"),
                        });
                    }
                    None => {}
                }
            }
            if v.is_empty() {
                continue;
            }
            let t_s = if complete { times.clone() } else { Arc::new(t) };
            check_times(&t_s, &format!("column `{column}`"), path)?;
            channels.insert(ch, RawChannel { source: format!("column `{column}`"), t_s, v, dropouts: 0 });
        }
    }
    let used: Vec<&str> = map.sources.values().map(|s| s.column.as_str()).chain([time_col.as_str()]).collect();
    let warnings = header
        .iter()
        .filter(|h| !used.contains(&h.as_str()))
        .map(|h| format!("{path}: column `{h}` is not mapped to any channel and was ignored"))
        .chain(skipped)
        .collect();
    Ok(RawRecord { channels, metadata, markers, warnings, format: super::Format::Csv, clock_origin_ns: origin_ns })
}
