//! The `validate` verb: a coefficient set flown against a record it was not
//! fitted to, with its report and recording.

use std::path::PathBuf;

use crate::coeffs::{Coefficients, Provenance};
use crate::fit::spec::FitSpec;
use crate::review::recording::{Recording, VALIDATION_WORDS, fit_layout_as, log_fit_as};
use crate::review::validate::{TRACE_NAMES, summary_markdown, write_validation_report};
use crate::study::validate::{Validation, set_at_loading, validate};

use super::{ReadRequest, ReviewPlace, Said, Say, VerbError, compat_checked, say_compat, stem};

/// A validation as `uh1h-fit validate` asks for it.
#[derive(Debug, Clone)]
pub struct ValidateRequest {
    /// The flight record.
    pub file: PathBuf,
    pub read: ReadRequest,
    /// The set to validate.
    pub coeffs: PathBuf,
    /// The spec whose outputs, weights, biases and initial conditions the
    /// flight uses (default: the spec the set was fitted with, else the
    /// default spec).
    pub spec: Option<PathBuf>,
    pub weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    pub review: ReviewPlace,
    /// Skip the data compatibility check.
    pub no_compat: bool,
    /// `coeffs` is a model file the user wrote (`validate --model`), its
    /// parameters at their values (a fitted model file's estimates).
    pub model: bool,
}

impl ValidateRequest {
    /// The set `coeffs` validated on `file`, every option at its default.
    pub fn new(file: impl Into<PathBuf>, coeffs: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            read: ReadRequest::default(),
            coeffs: coeffs.into(),
            spec: None,
            weight_lb: None,
            cg_station_in: None,
            review: ReviewPlace::default(),
            no_compat: false,
            model: false,
        }
    }
}

/// The validation and what was written.
#[derive(Debug)]
pub struct ValidateRun<S = Coefficients> {
    pub validation: Validation<S>,
    pub report: PathBuf,
    pub recording: Option<PathBuf>,
}

impl<S> ValidateRun<S> {
    /// The machine-readable result's view (`validate --json`).
    pub fn json(&self) -> super::json::ValidateRunJson {
        super::json::ValidateRunJson {
            validation: self.validation.json(),
            report: self.report.display().to_string(),
            recording: super::json::path(self.recording.as_deref()),
        }
    }

    /// The machine-readable result (`validate --json`).
    pub fn to_json(&self) -> serde_json::Value {
        crate::json::value(&self.json())
    }

    /// Every maneuver passed.
    pub fn passed(&self) -> bool {
        let (pass, of) = self.validation.passed();
        pass == of
    }
}

/// Run the validation `req` asks for.
pub fn run(req: &ValidateRequest, say: Say) -> Result<ValidateRun, VerbError> {
    if req.model {
        return Err(VerbError::Request(format!(
            "{} is to be validated as a model file: run_model validates it",
            req.coeffs.display()
        )));
    }
    let set = Coefficients::load(&req.coeffs)?;
    let spec = match &req.spec {
        Some(p) => FitSpec::load(p)?,
        None => match Provenance::of(&set).transpose()?.and_then(|p| p.spec_text.map(|t| (p.spec, t))) {
            Some((origin, text)) => {
                FitSpec::from_toml_str(&text, &format!("{origin} (as kept in {})", req.coeffs.display()))?
            }
            None => FitSpec::default_spec()?,
        },
    };
    let (record, compat) = compat_checked(req.read.read(&req.file)?, req.no_compat, "the validation")?;
    let set = set_at_loading(&set, &record, req.weight_lb, req.cg_station_in)?;
    let detection = crate::record::maneuver::detect_all(&record);
    for w in &detection.warnings {
        say(Said::Warning(w.clone()));
    }
    let vspec = crate::study::validate::validation_spec(&spec);
    if crate::fit::select(&detection.maneuvers, &vspec).is_empty() {
        return Err(crate::fit::FitError::NoManeuvers { record: record.source.clone() }.into());
    }
    say_compat(&record, compat.as_ref(), say);
    let model = crate::tm73254::Tm73254::for_record(&record);
    let inputs = crate::record::channels::Channel::CONTROLS;
    flown_and_reviewed(req, &record, &detection.maneuvers, &model, &set, &spec, &inputs, say)
}

/// The validation of the model file `req.coeffs` (`validate --model`): its
/// model flown, at its parameters' values, through the record's maneuvers,
/// each with its own output biases and initial states, as the model file's fit
/// takes them.
pub fn run_model(req: &ValidateRequest, say: Say) -> Result<ValidateRun<crate::linear::LinearSet>, VerbError> {
    use super::model_fit::{load_model, maneuvers_for_model, read_for_model};
    if req.spec.is_some() || req.weight_lb.is_some() || req.cg_station_in.is_some() {
        return Err(VerbError::Request(
            "--model: the model file is the model and its fit; --spec, --weight-lb and --cg-station-in are the \
             TM-73254 model's"
                .into(),
        ));
    }
    let file = load_model(&req.coeffs)?;
    let record = read_for_model(&req.read, &req.file, &file)?;
    let (record, compat) = if req.no_compat {
        (record, None)
    } else {
        let copy = record.clone();
        match compat_checked(record, false, "the validation") {
            Ok(r) => r,
            Err(e @ VerbError::Refused { .. }) => return Err(e),
            Err(e) => {
                say(Said::Note(format!(
                    "{}: the data compatibility check did not run ({e}); the record is flown as recorded",
                    copy.source
                )));
                (copy, None)
            }
        }
    };
    let maneuvers = maneuvers_for_model(&record, say);
    let spec = crate::linear::spec::fit_spec(&file)?;
    let vspec = crate::study::validate::validation_spec(&spec);
    if crate::fit::select(&maneuvers, &vspec).is_empty() {
        return Err(crate::fit::FitError::NoManeuvers { record: record.source.clone() }.into());
    }
    say_compat(&record, compat.as_ref(), say);
    let model = crate::linear::LinearModel::for_record(file.clone(), &record, &maneuvers);
    flown_and_reviewed(req, &record, &maneuvers, &model, &model.start(), &spec, &file.inputs, say)
}

/// `set` of `model` flown through `maneuvers` of `record` by the validation
/// spec of `spec` (the maneuvers' biases and initial states estimated), its
/// warnings said, its report and recording (the model's `inputs` in its
/// layout) written.
// Arguments: the record, the model at its set and its spec, and the caller's sinks, each needed once.
#[allow(clippy::too_many_arguments)]
fn flown_and_reviewed<M: crate::system::Model>(
    req: &ValidateRequest,
    record: &crate::record::FlightRecord,
    maneuvers: &[crate::record::maneuver::Maneuver],
    model: &M,
    set: &M::Set,
    spec: &FitSpec,
    inputs: &[crate::record::channels::Channel],
    say: Say,
) -> Result<ValidateRun<M::Set>, VerbError> {
    let vspec = crate::study::validate::validation_spec(spec);
    let run = format!("{}-validate-{}", stem(&req.file), stem(&req.coeffs));
    let run_dir = req.review.run_dir(&crate::review::plain_of(&run))?;
    let sinks = req.review.sinks(&run_dir, "validate", true);
    let recording = if sinks == Default::default() {
        None
    } else {
        let outputs: Vec<_> = vspec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        let windows = crate::fit::windows(record, maneuvers, &vspec);
        let layout = fit_layout_as(&outputs, inputs, &windows, &VALIDATION_WORDS);
        Some(Recording::start(&format!("validate {run}"), &sinks, layout)?)
    };
    let v = validate(record, maneuvers, model, set, spec, Vec::new())?;
    for w in &v.warnings {
        say(Said::Warning(format!("{}: {w}", record.source)));
    }
    let report = write_validation_report(&run_dir, &v)?;
    let recording = match recording {
        Some(rec) => {
            let names = [TRACE_NAMES[0], TRACE_NAMES[1], "residual"];
            log_fit_as(rec.stream(), &v.flown, names, Some(summary_markdown(&v)))?;
            rec.finish()?
        }
        None => None,
    };
    Ok(ValidateRun { validation: v, report, recording })
}
