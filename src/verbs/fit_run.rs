//! What a fit is asked and what it returns: the request of `uh1h-fit fit`
//! (the TM-73254 model's, or a model file's with `--model`), each kind of fit
//! it runs, and what the run wrote.

use std::path::{Path, PathBuf};

use super::json::{FitRunJson, FrequencyRunJson, TimeRunJson, path};
use super::{ReadRequest, ReviewPlace, VerbError, compat_checked};
use crate::coeffs::{Coefficients, Extension};
use crate::compat::CompatApplied;
use crate::fit::FitResult;
use crate::fit::frequency::FrequencyFit;
use crate::fit::spec::{Domain, Method};
use crate::linear::LinearSet;
use crate::lsq::observe::FitObserver;
use crate::record::FlightRecord;
use crate::record::maneuver::Shape;
use crate::study::schedule_search::ScheduleSearch;
use crate::study::structure_search::StructureSearch;
use crate::study::validate::Holdout;

/// A fit as the command line asks for it (`uh1h-fit fit --help` says what
/// each field does; `Default` is a bare `uh1h-fit fit FILE`).
#[derive(Debug, Clone)]
pub struct FitRequest {
    /// The flight record (.mcap or .csv).
    pub file: PathBuf,
    pub read: ReadRequest,
    /// The fit's spec (TOML; default fits/specs/default.toml).
    pub spec: Option<PathBuf>,
    /// The starting set (default: the report's baseline).
    pub coeffs: Option<PathBuf>,
    pub weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    /// The fitted set's name (default `<record>-fit`).
    pub name: Option<String>,
    /// Folder the fitted set is written to.
    pub fits_dir: PathBuf,
    pub review: ReviewPlace,
    /// Write the fitted set, the report and the recording file.
    pub write: bool,
    /// Replace an accepted set.
    pub force: bool,
    pub domain: Option<Domain>,
    pub method: Option<Method>,
    /// Skip the data compatibility check.
    pub no_compat: bool,
    /// The structure extensions the fit takes (over the spec's).
    pub structure: Option<Vec<Extension>>,
    /// With `Domain::Both`: the record holding the sweeps (default: `file`).
    pub sweeps: Option<PathBuf>,
    /// Fit without the maneuvers of this shape and validate on them.
    pub holdout: Option<Shape>,
    pub find_schedule: bool,
    /// With `find_schedule`: refit every candidate instead of screening them by
    /// the score test.
    pub refit_all: bool,
    pub find_structure: bool,
    /// A model the user writes (a model file), fitted instead of the
    /// TM-73254 UH-1H.
    pub model: Option<PathBuf>,
}

impl FitRequest {
    /// A bare fit of `file`, every option at its default.
    pub fn new(file: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            read: ReadRequest::default(),
            spec: None,
            coeffs: None,
            weight_lb: None,
            cg_station_in: None,
            name: None,
            fits_dir: PathBuf::from("fits"),
            review: ReviewPlace::default(),
            write: true,
            force: false,
            domain: None,
            method: None,
            no_compat: false,
            structure: None,
            sweeps: None,
            holdout: None,
            find_schedule: false,
            refit_all: false,
            find_structure: false,
            model: None,
        }
    }

    /// The fitted set's name: `--name`, else the record's stem with anything
    /// but letters, digits, `-`, `_`, `.` as `_`, and `-fit`.
    pub fn set_name(&self) -> Result<String, VerbError> {
        let name = match &self.name {
            Some(n) => n.clone(),
            None => format!("{}-fit", crate::review::plain_of(&super::stem(&self.file))),
        };
        if !crate::review::plain_name(&name) {
            return Err(VerbError::Request(format!(
                "--name `{name}` must be a plain name (letters, digits, `-`, `_`, `.`)"
            )));
        }
        Ok(name)
    }

    /// `record` after the data compatibility check (unless `--no-compat`).
    pub(super) fn checked(&self, record: FlightRecord) -> Result<(FlightRecord, Option<CompatApplied>), VerbError> {
        compat_checked(record, self.no_compat, "the fit")
    }

    /// An accepted set is signed off: a new fit does not replace it unasked.
    pub(super) fn replaceable(&self, out: &Path) -> Result<(), VerbError> {
        if self.write
            && !self.force
            && let Ok(existing) = Coefficients::load(out)
            && existing.extra("acceptance").is_some()
        {
            return Err(VerbError::Accepted(out.to_path_buf()));
        }
        Ok(())
    }
}

/// What a time-domain fit (or one in both domains) found beyond its result.
#[derive(Debug)]
pub struct TimeFit {
    pub result: FitResult,
    pub search: Option<ScheduleSearch>,
    /// The scheduled (or switched) set the search requires, where written.
    pub scheduled_set: Option<PathBuf>,
    pub structure_search: Option<StructureSearch>,
    pub structure_set: Option<PathBuf>,
    pub holdout: Option<Holdout>,
    /// The data compatibility check of a separate sweeps record (`--sweeps`).
    pub sweeps_compat: Option<CompatApplied>,
}

/// A frequency-domain fit.
#[derive(Debug)]
pub struct FrequencyRun {
    pub fit: FrequencyFit,
}

/// A model file's fit and what it wrote.
#[derive(Debug)]
pub struct ModelFit {
    pub result: FitResult<LinearSet>,
    /// The model file the fit started from.
    pub model: PathBuf,
    pub holdout: Option<Holdout<LinearSet>>,
}

/// Which fit ran.
#[derive(Debug)]
pub enum Fitted {
    Time(Box<TimeFit>),
    Frequency(Box<FrequencyRun>),
    /// A model file's fit (`--model`).
    Model(Box<ModelFit>),
}

/// A finished fit and what it wrote.
#[derive(Debug)]
pub struct FitRun {
    /// The set's name and its path (written unless a dry run).
    pub name: String,
    pub out: PathBuf,
    pub fitted: Fitted,
    pub fitted_set: Option<PathBuf>,
    pub report: Option<PathBuf>,
    pub recording: Option<PathBuf>,
    /// A non-converged fit replaced a converged one in `out`.
    pub replaced_converged: bool,
}

impl FitRun {
    /// The fitted coefficients of the TM-73254 model (`None`: a model file's fit).
    pub fn coefficients(&self) -> Option<&Coefficients> {
        match &self.fitted {
            Fitted::Time(t) => Some(&t.result.fitted),
            Fitted::Frequency(f) => Some(&f.fit.coefficients),
            Fitted::Model(_) => None,
        }
    }

    /// Whether the fit converged.
    pub fn converged(&self) -> bool {
        match &self.fitted {
            Fitted::Time(t) => t.result.converged(),
            Fitted::Frequency(f) => f.fit.converged(),
            Fitted::Model(m) => m.result.converged(),
        }
    }

    /// The machine-readable summary's view (`fit --json`).
    pub fn json(&self) -> FitRunJson {
        match &self.fitted {
            Fitted::Time(t) => FitRunJson::Time(Box::new(TimeRunJson {
                fit: t.result.json(),
                fitted_set: path(self.fitted_set.as_deref()),
                report: path(self.report.as_deref()),
                recording: path(self.recording.as_deref()),
                schedule_candidates: t.search.as_ref().map(|s| s.json()),
                scheduled_set: path(t.scheduled_set.as_deref()),
                structure_candidates: t.structure_search.as_ref().map(|s| s.json()),
                structure_set: path(t.structure_set.as_deref()),
                holdout: t.holdout.as_ref().map(|h| h.json()),
                model: None,
                against_nonlinear: None,
            })),
            Fitted::Model(m) => FitRunJson::Time(Box::new(TimeRunJson {
                fit: m.result.json(),
                fitted_set: path(self.fitted_set.as_deref()),
                report: path(self.report.as_deref()),
                recording: path(self.recording.as_deref()),
                schedule_candidates: None,
                scheduled_set: None,
                structure_candidates: None,
                structure_set: None,
                holdout: m.holdout.as_ref().map(|h| h.json()),
                model: Some(m.model.display().to_string()),
                against_nonlinear: m
                    .result
                    .fitted
                    .file
                    .linearization
                    .as_ref()
                    .map(|_| crate::linear::write::against_nonlinear(&m.result)),
            })),
            Fitted::Frequency(f) => FitRunJson::Frequency(Box::new(FrequencyRunJson {
                fit: f.fit.json(),
                fitted_set: path(self.fitted_set.as_deref()),
                report: path(self.report.as_deref()),
            })),
        }
    }

    /// The machine-readable summary (`fit --json`).
    pub fn to_json(&self) -> serde_json::Value {
        crate::json::value(&self.json())
    }
}

/// The watchers of a time-domain fit's iterations, made for its spec.
pub type Observers<'a> = &'a dyn Fn(&crate::fit::FitSpec) -> Vec<Box<dyn FitObserver>>;

/// `write` (the fitted file and the report) run while `recording`, if any,
/// logs `result` and is flushed on a thread of its own: its logging is serial,
/// and the two together took 7-10 % of the default fit's wall time one after
/// the other.  A recording that fails still fails the run, after the files.
pub(super) fn written_with_recording<S: crate::system::ParameterSet>(
    recording: Option<crate::review::recording::Recording>,
    result: &FitResult<S>,
    write: impl FnOnce() -> Result<(), VerbError>,
) -> Result<Option<PathBuf>, VerbError> {
    std::thread::scope(|scope| -> Result<Option<PathBuf>, VerbError> {
        let job = recording.map(|rec| {
            scope.spawn(move || -> Result<Option<PathBuf>, crate::review::ReviewError> {
                crate::review::recording::log_fit(rec.stream(), result)?;
                rec.finish()
            })
        });
        let written = write();
        let rrd = match job {
            Some(h) => h.join().map_err(|_| VerbError::Request("the recording's thread panicked".into()))??,
            None => None,
        };
        written?;
        Ok(rrd)
    })
}
