//! `fit RECORD --model MODEL.toml`: a model the user writes (a linear
//! derivative model or a transfer function, [`crate::linear`]) identified
//! from a record by the same time-domain estimators as the TM-73254 UH-1H,
//! with the same statistics, report and recording; the fitted model file
//! written to `fits/models/<name>.toml`.

use std::path::Path;
use std::sync::Arc;

use super::fit_run::{FitRequest, FitRun, Fitted, ModelFit, Observers};
use super::{ReadRequest, Said, Say, VerbError, compat_checked, say_compat};
use crate::compat::CompatApplied;
use crate::fit::spec::{Domain, Method};
use crate::ingest::IngestError;
use crate::io::write_atomic;
use crate::linear::write::fitted_model_toml;
use crate::linear::{LinearModel, ModelFile};
use crate::lsq::Outcome;
use crate::lsq::observe::FitObserver;
use crate::record::FlightRecord;
use crate::record::condition::Condition;
use crate::record::maneuver::{Maneuver, Shape};
use crate::review::recording::{FitProgress, Recording, fit_layout};
use crate::review::report::write_report_with;
use crate::review::validate::{holdout_markdown, write_holdout_plots};
use crate::state::Axis;
use crate::study::validate::{Holdout, validate};

/// The model file at `path`, read and checked.
pub fn load_model(path: &Path) -> Result<Arc<ModelFile>, VerbError> {
    Ok(Arc::new(ModelFile::load(path)?))
}

/// The record at `path` for a fit of `file`'s model: the model's inputs and
/// outputs the channels it must carry (none of the UH-1H's beside them), and
/// the file's own plausibility limits on its channels.
pub fn read_for_model(read: &ReadRequest, path: &Path, file: &ModelFile) -> Result<FlightRecord, VerbError> {
    let mut read = read.clone();
    read.options.required = file.channels();
    // (the limits are the model file's: a research aircraft at 130 m/s is
    // not absurd)
    read.options.uh1h_limits = false;
    let record = read.read(path)?;
    for &(ch, lo, hi) in &file.limits {
        let Some(v) = record.channel(ch) else { continue };
        let f = ch.record_per_model();
        if let Some((k, x)) = v.iter().enumerate().find(|(_, x)| x.is_finite() && (**x * f < lo || **x * f > hi)) {
            return Err(IngestError::Absurd {
                path: path.display().to_string(),
                channel: ch,
                time_s: record.t_s[k],
                value: x * f,
                limit: if x * f < lo { lo } else { hi },
                unit: ch.unit(),
            }
            .into());
        }
    }
    Ok(record)
}

/// The maneuvers of `record` a model's fit takes: those the detector finds
/// (on the UH-1H's controls, at its markers); else, on a record of another
/// aircraft's controls, its markers as marked; else each data run as one
/// maneuver (a record cut to one maneuver a file, as the textbooks' are), its
/// first second its trim.
pub fn maneuvers_for_model(record: &FlightRecord, say: Say) -> Vec<Maneuver> {
    let detection = crate::record::maneuver::detect_all(record);
    if !detection.maneuvers.is_empty() {
        for w in &detection.warnings {
            say(Said::Warning(w.clone()));
        }
        return detection.maneuvers;
    }
    let airspeed = record.channel(crate::record::channels::Channel::Airspeed);
    let mean_airspeed = |range: std::ops::Range<usize>| {
        airspeed.map_or(f64::NAN, |a| {
            let s: Vec<f64> = a[range].iter().copied().filter(|x| x.is_finite()).collect();
            if s.is_empty() { f64::NAN } else { s.iter().sum::<f64>() / s.len() as f64 }
        })
    };
    // Markers on a record whose controls are not the UH-1H's (the detector
    // finds inputs on those): each marker is a maneuver as the recorder
    // marked it, the second before it (or its own first second) its trim.
    if !record.markers.is_empty() {
        let idx = |t: f64| record.t_s.partition_point(|&x| x < t - 1e-9);
        let mut out = Vec::new();
        for m in &record.markers {
            let i0 = idx(m.start_s);
            let Some(run) = record.runs.iter().position(|r| r.contains(&i0)) else {
                say(Said::Warning(format!(
                    "{}: maneuver marker `{}` ({:.2}-{:.2} s) is outside every data run; skipped",
                    record.source, m.name, m.start_s, m.end_s
                )));
                continue;
            };
            let range = &record.runs[run];
            let t_run0 = record.t_s[range.start];
            let (trim_start, trim_end, start) = if m.start_s - t_run0 >= 1.0 {
                (m.start_s - 1.0, m.start_s, m.start_s)
            } else {
                (m.start_s, m.start_s + 1.0, m.start_s + 1.0)
            };
            let i1 = idx(m.end_s).min(range.end).max(i0 + 1);
            let v = m
                .airspeed_kt
                .map(|kt| kt * crate::record::channels::FT_S_PER_KT)
                .unwrap_or_else(|| mean_airspeed(i0..i1));
            let condition = match m.condition {
                Condition::Unknown if v.is_finite() => Condition::of_airspeed(v),
                c => c,
            };
            out.push(Maneuver {
                name: m.name.clone(),
                axis: m.axis,
                shape: Shape::Other,
                condition,
                airspeed_ft_s: if v.is_finite() {
                    v
                } else {
                    condition.nominal_kt().unwrap_or(0.0) * crate::record::channels::FT_S_PER_KT
                },
                start_s: start,
                end_s: m.end_s,
                amplitude_in: f64::NAN,
                hold_s: f64::NAN,
                trim_start_s: trim_start,
                trim_end_s: trim_end,
                run,
                marked: true,
            });
        }
        return out;
    }
    record
        .runs
        .iter()
        .enumerate()
        .filter(|(_, run)| run.len() > 3 && record.dt_s > 0.0)
        .map(|(k, run)| {
            let t0 = record.t_s[run.start];
            let t1 = record.t_s[run.end - 1];
            let trim_end = (t0 + 1.0).min(t1);
            let v = mean_airspeed(run.clone());
            let condition = if v.is_finite() { Condition::of_airspeed(v) } else { Condition::Unknown };
            say(Said::Note(format!(
                "{}: no maneuver marked or found; data run {} ({t0:.2}-{t1:.2} s) is fitted as one maneuver, its \
                 first second its trim",
                record.source,
                k + 1
            )));
            Maneuver {
                name: format!("run{:02}", k + 1),
                axis: Axis::Longitudinal,
                shape: Shape::Other,
                condition,
                airspeed_ft_s: if v.is_finite() { v } else { 0.0 },
                start_s: trim_end,
                end_s: t1,
                amplitude_in: f64::NAN,
                hold_s: f64::NAN,
                trim_start_s: t0,
                trim_end_s: trim_end,
                run: k,
                marked: false,
            }
        })
        .collect()
}

/// `record` after the data compatibility check, where the record carries
/// what the check needs (the kinematics of a rigid body: rates, attitudes,
/// accelerations); a record that does not is fitted as it is, and says so.
fn checked(
    req: &FitRequest,
    record: FlightRecord,
    say: Say,
) -> Result<(FlightRecord, Option<CompatApplied>), VerbError> {
    if req.no_compat {
        return Ok((record, None));
    }
    let copy = record.clone();
    match compat_checked(record, false, "the fit") {
        Ok(r) => Ok(r),
        Err(e @ VerbError::Refused { .. }) => Err(e),
        Err(e) => {
            say(Said::Note(format!(
                "{}: the data compatibility check did not run ({e}); the record is fitted as recorded",
                copy.source
            )));
            Ok((copy, None))
        }
    }
}

/// The fit of the model file at `path` to `req`'s record.
// Long: The verb's steps in order (the refusals, the record, the fit, the holdout, the outputs), each needing the one before it.
#[allow(clippy::too_many_lines)]
pub fn run(req: &FitRequest, path: &Path, observers: Observers, say: Say) -> Result<FitRun, VerbError> {
    let refuse = |s: &str| Err(VerbError::Request(format!("--model {}: {s}", path.display())));
    if req.spec.is_some() || req.coeffs.is_some() || req.weight_lb.is_some() || req.cg_station_in.is_some() {
        return refuse(
            "the model file is the model and its fit; --spec, --coeffs, --weight-lb and --cg-station-in are the \
             TM-73254 model's",
        );
    }
    if req.find_schedule || req.find_structure || req.structure.is_some() {
        return refuse(
            "the structure and schedule searches are the TM-73254 model's; a model file is its own structure",
        );
    }
    if req.sweeps.is_some() || req.domain.is_some_and(|d| d != Domain::Time) {
        return refuse(
            "a model file is fitted in the time domain (--domain time): its frequency-domain fit is not built yet",
        );
    }
    if req.method == Some(Method::FilterError) {
        return refuse(
            "the filter-error method needs the model's process noise, which a model file does not declare yet: use \
             --method output-error or input-noise",
        );
    }
    let file = load_model(path)?;
    let record = read_for_model(&req.read, &req.file, &file)?;
    let (record, compat) = checked(req, record, say)?;
    let mut maneuvers = maneuvers_for_model(&record, say);
    let mut held = Vec::new();
    if let Some(shape) = req.holdout {
        (held, maneuvers) = std::mem::take(&mut maneuvers).into_iter().partition(|m| m.shape == shape);
        if held.is_empty() {
            return Err(VerbError::Request(format!(
                "--holdout {}: {} has no {} maneuver to hold out",
                shape.name(),
                record.source,
                shape.name()
            )));
        }
    }
    let mut spec = crate::linear::spec::fit_spec(&file)?;
    if let Some(m) = req.method {
        spec.options.method = m;
    }
    if crate::fit::select(&maneuvers, &spec).is_empty() {
        return Err(crate::fit::FitError::NoManeuvers { record: record.source.clone() }.into());
    }
    say_compat(&record, compat.as_ref(), say);
    let name = match &req.name {
        Some(_) => req.set_name()?,
        None => format!("{}-{}", crate::review::plain_of(&super::stem(&req.file)), crate::review::plain_of(&file.name)),
    };
    if !crate::review::plain_name(&name) {
        return Err(VerbError::Request(format!("the fitted model's name `{name}` must be a plain name")));
    }
    let out = req.fits_dir.join("models").join(format!("{name}.toml"));
    let run_dir = req.review.run_dir(&name)?;
    let sinks = req.review.sinks(&run_dir, "fit", req.write);
    let recording = if sinks == Default::default() {
        None
    } else {
        let outputs: Vec<_> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        let layout = fit_layout(&outputs, &file.inputs, &crate::fit::windows(&record, &maneuvers, &spec));
        Some(Recording::start(&format!("fit {name}"), &sinks, layout)?)
    };
    let mut watch: Vec<Box<dyn FitObserver>> = Vec::new();
    if let Some(rec) = &recording {
        watch.push(Box::new(FitProgress::new(rec.stream())));
    }
    watch.extend(observers(&spec));
    let all: Vec<Maneuver> = maneuvers.iter().chain(&held).cloned().collect();
    let model = LinearModel::for_record(file.clone(), &record, &all);
    let mut result = crate::fit::run(&record, &maneuvers, &model, &model.start(), &spec, watch)?;
    result.channel_map = req.read.map.as_ref().map(|p| p.display().to_string());
    result.compat = compat;
    if result.outcome == Outcome::Diverged {
        return Err(VerbError::Diverged {
            what: "fit",
            record: req.file.display().to_string(),
            why: result.termination().to_string(),
            iterations: result.iterations,
        });
    }
    let holdout = match (req.holdout, held.is_empty()) {
        (Some(shape), false) => {
            let mut v = validate(&record, &held, &model, &result.fitted, &spec, Vec::new())?;
            v.set = format!("{} (fitted without its {} maneuvers)", out.display(), shape.name());
            Some(Holdout::of(&result, shape, v))
        }
        _ => None,
    };
    let mut extra_md = crate::linear::write::against_nonlinear_markdown(&result);
    extra_md.push_str(&holdout.as_ref().map(holdout_markdown).unwrap_or_default());
    crate::interrupt::check()?;
    let mut report = None;
    let rrd = super::fit_run::written_with_recording(recording, &result, || {
        if !req.write {
            return Ok(());
        }
        let text = fitted_model_toml(&result, &name).map_err(|e| VerbError::Request(e.to_string()))?;
        write_atomic(&out, text.as_bytes())?;
        report = Some(write_report_with(&run_dir, &result, None, Some(&out), &extra_md)?);
        if let Some(h) = &holdout {
            write_holdout_plots(&run_dir, &h.validation)?;
        }
        Ok(())
    })?;
    Ok(FitRun {
        fitted_set: req.write.then(|| out.clone()),
        name,
        out,
        report,
        recording: rrd,
        replaced_converged: false,
        fitted: Fitted::Model(Box::new(ModelFit { result, model: path.to_path_buf(), holdout })),
    })
}
