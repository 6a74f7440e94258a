//! Where a recording goes: saved to a file (through a temporary file renamed
//! into place when complete), and optionally streamed to a viewer; the
//! recordings' identity (application id, timelines, colors).

use std::path::{Path, PathBuf};

use rerun::{RecordingStream, RecordingStreamBuilder};

use super::ids::APP_ID;
use super::layout::Layout;
use crate::review::ReviewError;

/// Where a recording goes, after rerun's own conventions: saved to a file (by
/// default the run folder's), and optionally also streamed to a viewer that is
/// spawned or already running.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sinks {
    /// Save to this .rrd file.
    pub save: Option<PathBuf>,
    /// Spawn a viewer (the `rerun` executable on the PATH) and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer at this URL (`rerun+http://host:port/proxy`).
    pub connect: Option<String>,
}

/// An open recording.  [`Recording::finish`] completes it; dropping it unfinished
/// removes the partial file.
pub struct Recording {
    rec: RecordingStream,
    tmp: Option<PathBuf>,
    target: Option<PathBuf>,
    /// The run folder, when this recording created it (removed again, if still
    /// empty, when the recording is dropped unfinished).
    created_dir: Option<PathBuf>,
}

pub(super) fn rec_err(path: &Path, e: impl std::fmt::Display) -> ReviewError {
    ReviewError::Recording { path: path.display().to_string(), detail: e.to_string() }
}

impl Recording {
    /// Open a recording named `name` with the default layout `layout` on `sinks`.
    ///
    /// The layout's blueprint goes to every sink first, before the recording
    /// exists, as the Python SDK's `rr.save(path, default_blueprint=...)` writes
    /// it.  (Through `RecordingStreamBuilder::with_default_blueprint` it would
    /// follow the recording's first messages, and the viewer, which makes a
    /// heuristic layout for a recording as soon as it opens one and promotes a
    /// default blueprint only over an empty layout, would then not apply it.)
    pub fn start(name: &str, sinks: &Sinks, layout: Layout) -> Result<Self, ReviewError> {
        let mut out: Vec<Box<dyn rerun::sink::LogSink>> = Vec::new();
        let label = sinks.save.clone().unwrap_or_else(|| PathBuf::from("viewer"));
        let mut tmp = None;
        let mut created_dir = None;
        if let Some(path) = &sinks.save {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if !dir.exists() {
                created_dir = Some(dir.clone());
            }
            std::fs::create_dir_all(&dir).map_err(|e| rec_err(path, e))?;
            let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out.rrd".into());
            let t = dir.join(format!(".{file}.tmp-{}", std::process::id()));
            out.push(Box::new(rerun::sink::FileSink::new(&t).map_err(|e| rec_err(path, e))?));
            tmp = Some(t);
        }
        let url = if sinks.spawn {
            rerun::spawn(&rerun::SpawnOptions::default()).map_err(|e| rec_err(&label, e))?;
            Some(format!("rerun+http://127.0.0.1:{}/proxy", rerun::DEFAULT_SERVER_PORT))
        } else {
            sinks.connect.clone()
        };
        if let Some(url) = url {
            let uri = url.parse().map_err(|e| rec_err(&label, format!("`{url}`: {e}")))?;
            out.push(Box::new(rerun::sink::GrpcSink::new(uri)));
        }
        let blueprint = layout.messages().map_err(|e| rec_err(&label, e))?;
        for sink in &out {
            sink.send_all(blueprint.clone());
        }
        let rec =
            RecordingStreamBuilder::new(APP_ID).recording_name(name).set_sinks(out).map_err(|e| rec_err(&label, e))?;
        Ok(Self { rec, tmp, target: sinks.save.clone(), created_dir })
    }

    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Flush everything and move the file into place; returns its path.
    pub fn finish(mut self) -> Result<Option<PathBuf>, ReviewError> {
        let label = self.target.clone().unwrap_or_else(|| PathBuf::from("viewer"));
        self.rec.flush_blocking().map_err(|e| rec_err(&label, e))?;
        self.rec.disconnect();
        match (self.tmp.take(), self.target.clone()) {
            (Some(tmp), Some(target)) => {
                std::fs::rename(&tmp, &target).map_err(|e| {
                    std::fs::remove_file(&tmp).ok();
                    rec_err(&target, e)
                })?;
                Ok(Some(target))
            }
            _ => Ok(None),
        }
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(tmp) = self.tmp.take() {
            self.rec.disconnect();
            std::fs::remove_file(&tmp).ok();
            // The run folder this recording made, if it holds nothing else
            // (remove_dir leaves a folder with anything in it).
            if let Some(dir) = &self.created_dir {
                std::fs::remove_dir(dir).ok();
            }
        }
    }
}

pub(super) fn log_err(e: impl std::fmt::Display) -> ReviewError {
    ReviewError::Recording { path: "stream".into(), detail: e.to_string() }
}
