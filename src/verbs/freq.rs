//! The `freq` verb: the frequency responses of a record's sweeps against the
//! model's, with their report and recording.

use std::path::PathBuf;

use crate::freq::analysis::{Analysis, analyse_record};
use crate::io::write_atomic;
use crate::review::freq_report::{markdown, plot_name};
use crate::review::plot::bode_svg;
use crate::review::recording::Sinks;

use super::{ReadRequest, ReviewPlace, Said, Say, VerbError};

/// A frequency analysis as `uh1h-fit freq` asks for it.
#[derive(Debug, Clone)]
pub struct FreqRequest {
    /// The flight record holding the sweeps.
    pub file: PathBuf,
    pub read: ReadRequest,
    /// The model's set (default: the report's baseline).
    pub coeffs: Option<PathBuf>,
    pub weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    /// The run folder (default `<record>-freq`) and the viewer; its `save`
    /// names the recording's file.
    pub review: ReviewPlace,
    /// Write reports/<RUN>/freq.md, its Bode plots and report.html.
    pub report: bool,
    /// Save the recording to reports/<RUN>/freq.rrd (or `review.save`).
    pub rrd: bool,
}

impl FreqRequest {
    /// The responses of `file`'s sweeps against the baseline, the report written.
    pub fn new(file: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            read: ReadRequest::default(),
            coeffs: None,
            weight_lb: None,
            cg_station_in: None,
            review: ReviewPlace::default(),
            report: true,
            rrd: false,
        }
    }
}

/// The responses and what was written.
#[derive(Debug)]
pub struct FreqRun {
    pub analysis: Analysis,
    pub report: Option<PathBuf>,
    pub recording: Option<PathBuf>,
}

impl FreqRun {
    /// The machine-readable responses' view (`freq --json`).
    pub fn json(&self) -> super::json::FreqRunJson {
        self.analysis.json()
    }

    /// The machine-readable responses (`freq --json`).
    pub fn to_json(&self) -> serde_json::Value {
        crate::json::value(&self.json())
    }
}

/// Run the analysis `req` asks for.
pub fn run(req: &FreqRequest, say: Say) -> Result<FreqRun, VerbError> {
    let record = req.read.read(&req.file)?;
    let setup = crate::fit::setup(&record, None, req.coeffs.as_deref(), req.weight_lb, req.cg_station_in)?;
    for w in &setup.detection.warnings {
        say(Said::Warning(w.clone()));
    }
    let analysis = analyse_record(&record, &setup.detection.maneuvers, &setup.base)?;
    for w in &analysis.warnings {
        say(Said::Warning(w.clone()));
    }
    let run = format!("{}-freq", super::stem(&req.file));
    let dir = || req.review.run_dir(&run);
    let save = match (&req.review.save, req.rrd) {
        (Some(p), _) => Some(p.clone()),
        (None, true) => Some(dir()?.file("freq.rrd")),
        (None, false) => None,
    };
    let sinks = Sinks { save, spawn: req.review.spawn, connect: req.review.connect.clone() };
    let mut recording = None;
    if sinks != Sinks::default() {
        use crate::review::recording::{Recording, freq_layout, log_freq};
        let rec = Recording::start(&format!("freq {}", analysis.record), &sinks, freq_layout(&analysis))?;
        let table = markdown(&analysis);
        // (the recording's document: the report without its plots)
        let table = table.split("\n## Bode plots").next().unwrap_or(&table);
        log_freq(rec.stream(), &analysis, table)?;
        recording = rec.finish()?;
    }
    let mut report = None;
    if req.report {
        let dir = dir()?;
        for p in &analysis.pairs {
            write_atomic(&dir.file(&plot_name(p)), bode_svg(p, None)?.as_bytes())?;
        }
        let path = dir.file("freq.md");
        let text = markdown(&analysis);
        write_atomic(&path, text.as_bytes())?;
        let title = format!("Frequency responses of {}", analysis.record);
        crate::review::html::write_page(&dir.path, "report.html", &title, &text)?;
        report = Some(path);
    }
    Ok(FreqRun { analysis, report, recording })
}
