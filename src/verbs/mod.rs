//! The verbs as library calls: a whole `fit`, `freq`, `validate` or `sim` of
//! the command line, from its request to what it wrote and found, without the
//! printing.  The CLI (`src/cli/`) and the Python package (`python/`) are two
//! faces of these calls; neither holds a verb's logic of its own.
//!
//! What a verb says along the way (the maneuver detection's warnings, the data
//! compatibility check's notes, a search's progress) goes to the caller's
//! [`Say`], in the order it happens: the CLI prints it to stderr, the Python
//! package keeps it as the result's `warnings`.

mod error;
pub mod fit;
pub mod fit_run;
pub mod freq;
pub mod json;
pub mod linearize;
pub mod model_fit;
pub mod simulate;
pub mod validate;

use std::path::PathBuf;

pub use error::VerbError;

use crate::compat::CompatApplied;
use crate::ingest::IngestOptions;
use crate::record::FlightRecord;
use crate::review::RunDir;
use crate::review::recording::Sinks;

/// What a verb says while it runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Said {
    /// Something the user should know about the result (a guess, a gap).
    Warning(String),
    /// Context that changes nothing (the accelerometers taken at the c.g.).
    Note(String),
    /// Where a long search stands (candidate k of n).
    Progress(String),
}

impl Said {
    /// The line as the CLI prints it (`warning: ...`, `note: ...`).
    pub fn line(&self) -> String {
        match self {
            Said::Warning(t) => format!("warning: {t}"),
            Said::Note(t) => format!("note: {t}"),
            Said::Progress(t) => t.clone(),
        }
    }

    /// The text without its kind.
    pub fn text(&self) -> &str {
        match self {
            Said::Warning(t) | Said::Note(t) | Said::Progress(t) => t,
        }
    }
}

/// The caller's ear.
pub type Say<'a> = &'a mut dyn FnMut(Said);

/// How a verb reads its record: the ingest options and the channel map's path
/// (kept in the provenance of what is fitted).
#[derive(Debug, Clone, Default)]
pub struct ReadRequest {
    pub options: IngestOptions,
    pub map: Option<PathBuf>,
}

impl ReadRequest {
    /// A request with the channel map `map` (TOML) loaded, at `rate_hz`.
    pub fn new(map: Option<PathBuf>, rate_hz: f64, salvage_truncated: bool) -> Result<Self, VerbError> {
        let mut options = IngestOptions { rate_hz, salvage_truncated, ..Default::default() };
        if let Some(m) = &map {
            options.channel_map = crate::ingest::ChannelMap::load(m)?;
        }
        Ok(Self { options, map })
    }

    /// The record at `path`.
    pub fn read(&self, path: &std::path::Path) -> Result<FlightRecord, VerbError> {
        Ok(crate::ingest::read_file(path, &self.options)?)
    }
}

/// Where a verb's review goes: the run folder `reports/<run>/` and the Rerun
/// recording's destinations.
#[derive(Debug, Clone)]
pub struct ReviewPlace {
    /// Folder of the run folders.
    pub reports_dir: PathBuf,
    /// The run folder's name (default: the verb's own, e.g. the fitted set's).
    pub run: Option<String>,
    /// The recording to this file instead of `reports/<run>/<verb>.rrd`.
    pub save: Option<PathBuf>,
    /// Spawn a Rerun viewer and stream the recording to it.
    pub spawn: bool,
    /// Stream the recording to a running viewer at this URL.
    pub connect: Option<String>,
    /// Write no recording file.
    pub no_recording: bool,
}

impl Default for ReviewPlace {
    fn default() -> Self {
        Self {
            reports_dir: PathBuf::from("reports"),
            run: None,
            save: None,
            spawn: false,
            connect: None,
            no_recording: false,
        }
    }
}

impl ReviewPlace {
    /// The run folder, `default_run` unless a run is named.
    pub fn run_dir(&self, default_run: &str) -> Result<RunDir, VerbError> {
        Ok(RunDir::new(&self.reports_dir, self.run.as_deref().unwrap_or(default_run))?)
    }

    /// The recording's sinks (`<kind>.rrd` in `dir` unless --save names
    /// another file); `write_files` false keeps everything off the disk.
    pub fn sinks(&self, dir: &RunDir, kind: &str, write_files: bool) -> Sinks {
        let save = self.save.clone().unwrap_or_else(|| dir.file(&format!("{kind}.rrd")));
        Sinks {
            save: (!self.no_recording && write_files).then_some(save),
            spawn: self.spawn,
            connect: self.connect.clone(),
        }
    }
}

/// `record` after the data compatibility check (unless `skip`): an error where
/// a channel's sign disagrees (`what` is refused), the scale factors and
/// delays corrected.
pub fn compat_checked(
    record: FlightRecord,
    skip: bool,
    what: &str,
) -> Result<(FlightRecord, Option<CompatApplied>), VerbError> {
    use crate::compat::{CompatError, prepare};
    if skip {
        return Ok((record, None));
    }
    match prepare(record) {
        Ok((r, c)) => Ok((r, Some(c))),
        Err(e @ CompatError::Signs { .. }) => Err(VerbError::Refused { why: e.to_string(), what: what.to_string() }),
        Err(e) => Err(e.into()),
    }
}

/// What the check said beyond its corrections (once a run is set up, so that
/// one that cannot start says only why): its warnings, and the note that the
/// accelerometers are taken at the c.g. (said with or without the check).
pub fn say_compat(record: &FlightRecord, compat: Option<&CompatApplied>, say: Say) {
    let note = crate::compat::accelerometer_note(record);
    let warnings = compat.map_or(&[][..], |c| c.check.warnings.as_slice());
    if let Some(n) = note.as_ref().filter(|n| !warnings.contains(n)) {
        say(Said::Note(format!("{}: {n}", record.source)));
    }
    for w in warnings {
        let text = format!("{}: data compatibility: {w}", record.source);
        say(if note.as_ref() == Some(w) { Said::Note(text) } else { Said::Warning(text) });
    }
}

/// The stem of a file name, for a default run name.
pub fn stem(path: &std::path::Path) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty() && !s.starts_with('.'))
        .unwrap_or("run")
        .to_string()
}
