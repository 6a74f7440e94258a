//! A recording read back with rerun's own decoder (for tests and for checks of
//! the files the tool writes).

use std::path::Path;

use rerun::log::LogMsg;

use super::ids::FLIGHT_TIME;
use super::sink::rec_err;
use crate::review::ReviewError;

/// What a recording holds, read back with rerun's own decoder (for tests and
/// checks of the files the tool writes).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RrdContents {
    /// Application id of the recording's store(s).
    pub application_ids: std::collections::BTreeSet<String>,
    /// Position in the file of the blueprint's activation command, and of the
    /// recording's first message: a default blueprint is applied when the first
    /// comes first.
    pub activation_at: Option<usize>,
    pub first_recording_message_at: Option<usize>,
    /// Entity paths of the blueprint store (`view/<id>/VisibleTimeRanges`, ...).
    pub blueprint_entities: std::collections::BTreeSet<String>,
    /// By entity path: what was logged there.
    pub entities: std::collections::BTreeMap<String, EntityContents>,
}

/// One entity of a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EntityContents {
    pub timelines: std::collections::BTreeSet<String>,
    /// Rows logged (over all chunks).
    pub rows: usize,
    /// Logged statically (no timeline) at least once.
    pub is_static: bool,
    /// Component names seen (`Scalars:scalars`, `Transform3D:translation`, ...).
    pub components: std::collections::BTreeSet<String>,
    /// Scalars with their time: flight time in s, or the iteration number.
    pub scalars: Vec<(f64, f64)>,
}

/// Read an .rrd file back.
pub fn read_rrd(path: &Path) -> Result<RrdContents, ReviewError> {
    use rerun::external::re_log_encoding::DecoderApp;
    let file = std::fs::File::open(path).map_err(|e| rec_err(path, e))?;
    let mut out = RrdContents::default();
    let scalars_id = rerun::Scalars::descriptor_scalars().component;
    for (at, msg) in DecoderApp::decode_lazy(std::io::BufReader::new(file)).enumerate() {
        let msg = msg.map_err(|e| rec_err(path, e))?;
        if msg.store_id().is_recording() {
            out.first_recording_message_at.get_or_insert(at);
        }
        if matches!(msg, LogMsg::BlueprintActivationCommand(_)) {
            out.activation_at.get_or_insert(at);
        }
        let LogMsg::ArrowMsg(store, arrow) = &msg else { continue };
        if store.is_recording() {
            out.application_ids.insert(store.application_id().to_string());
        } else {
            let chunk = rerun::log::Chunk::from_arrow_msg(arrow).map_err(|e| rec_err(path, e))?;
            out.blueprint_entities.insert(chunk.entity_path().to_string());
            continue;
        }
        let chunk = rerun::log::Chunk::from_arrow_msg(arrow).map_err(|e| rec_err(path, e))?;
        let e = out.entities.entry(chunk.entity_path().to_string()).or_default();
        e.rows += chunk.num_rows();
        e.is_static |= chunk.is_static();
        for d in chunk.component_descriptors() {
            e.components.insert(d.component.to_string());
        }
        let mut time: Option<(Vec<i64>, f64)> = None;
        for (name, col) in chunk.timelines() {
            e.timelines.insert(name.to_string());
            let scale = if name.as_str() == FLIGHT_TIME { 1e-9 } else { 1.0 };
            if time.is_none() || name.as_str() == FLIGHT_TIME {
                time = Some((col.times_raw().to_vec(), scale));
            }
        }
        for (row, values) in chunk.iter_slices::<f64>(scalars_id).enumerate() {
            let t = time.as_ref().and_then(|(t, s)| t.get(row).map(|v| *v as f64 * s)).unwrap_or(f64::NAN);
            e.scalars.extend(values.iter().map(|v| (t, *v)));
        }
    }
    Ok(out)
}
