//! The `fit` verb: a record read and checked, its maneuvers fitted in the time
//! domain (with the sweeps' responses when in both), or its sweeps in the
//! frequency domain; the searches and the cross-validation asked for; the
//! fitted set, the report and the recording written.

use std::path::{Path, PathBuf};

pub use super::fit_run::{FitRequest, FitRun, Fitted, FrequencyRun, Observers, TimeFit};
use crate::coeffs::{Coefficients, Extension, Provenance};
use crate::compat::CompatApplied;
use crate::fit::frequency::fit_frequency;
use crate::fit::joint::Sweeps;
use crate::fit::spec::Domain;
use crate::fit::{FitResult, Setup};
use crate::freq::analysis::analyse_record;
use crate::io::write_atomic;
use crate::lsq::Outcome;
use crate::lsq::observe::FitObserver;
use crate::record::FlightRecord;
use crate::record::maneuver::{Maneuver, Shape};
use crate::review::freq_report::{write_both_review, write_fit_review};
use crate::review::recording::{FitProgress, Recording, fit_layout};
use crate::review::report::write_report_with;
use crate::review::validate::{holdout_markdown, write_holdout_plots};
use crate::study::candidates::CandidateKind;
use crate::study::schedule_search::{Screening, find_schedule_with};
use crate::study::structure_search::find_structure;
use crate::study::validate::{Holdout, validate};
use crate::tm73254::Tm73254;

use super::{Said, Say, VerbError, say_compat};

/// Run the fit `req` asks for.  `observers` watch the time-domain fit's
/// iterations (a recording's progress is added when one is made); `say`
/// hears the warnings and the searches' progress as they come.
pub fn run(req: &FitRequest, observers: Observers, say: Say) -> Result<FitRun, VerbError> {
    if let Some(model) = &req.model {
        return super::model_fit::run(req, model, observers, say);
    }
    let (record, compat) = req.checked(req.read.read(&req.file)?)?;
    let mut setup =
        crate::fit::setup(&record, req.spec.as_deref(), req.coeffs.as_deref(), req.weight_lb, req.cg_station_in)?;
    for w in &setup.detection.warnings {
        say(Said::Warning(w.clone()));
    }
    let domain = req.domain.unwrap_or(setup.spec.options.domain);
    let refuse = |s: String| Err(VerbError::Request(s));
    // (the maneuvers held out of the fit, to validate the fitted set on)
    let mut held = Vec::new();
    if let Some(shape) = req.holdout {
        if domain == Domain::Frequency {
            return refuse(
                "--holdout validates a time-domain fit on the maneuvers it leaves out; --domain frequency fits sweeps"
                    .into(),
            );
        }
        let all = std::mem::take(&mut setup.detection.maneuvers);
        (held, setup.detection.maneuvers) = all.into_iter().partition(|m| m.shape == shape);
        if held.is_empty() {
            return refuse(format!(
                "--holdout {}: {} has no {} maneuver to hold out",
                shape.name(),
                record.source,
                shape.name()
            ));
        }
    }
    let name = req.set_name()?;
    let out = req.fits_dir.join(format!("{name}.toml"));
    req.replaceable(&out)?;
    if req.method.is_some() && domain == Domain::Frequency {
        return refuse("--method chooses the time-domain estimator; --domain frequency does not take it".into());
    }
    if req.sweeps.is_some() && domain != Domain::Both {
        return refuse("--sweeps gives the sweeps of a fit in both domains; it needs --domain both".into());
    }
    if req.find_schedule && domain != Domain::Time {
        return refuse(format!(
            "--find-schedule searches a time-domain fit; it does not combine with --domain {}",
            domain.name()
        ));
    }
    if req.find_structure && domain != Domain::Time {
        return refuse(format!(
            "--find-structure searches a time-domain fit; it does not combine with --domain {}",
            domain.name()
        ));
    }
    if let Some(list) = &req.structure {
        setup.spec = setup.spec.with_structure(list);
    }
    // (a fit with nothing to fit says only that, before the check's notes)
    if domain != Domain::Frequency && crate::fit::select(&setup.detection.maneuvers, &setup.spec).is_empty() {
        return Err(crate::fit::FitError::NoManeuvers { record: record.source.clone() }.into());
    }
    say_compat(&record, compat.as_ref(), say);
    match domain {
        Domain::Frequency => frequency(req, &record, &setup, name, out, compat, say),
        Domain::Time | Domain::Both => time(req, &record, setup, domain, name, out, compat, held, observers, say),
    }
}

/// The sweeps of `record` for a fit from `start`: the maneuvers found in it
/// and the flight's responses, the record's loading (the gross weight
/// `weight_lb` and c.g. `cg_station_in` given, else its metadata's); and what
/// detection and analysis had to say.  An error when the record holds no
/// sweep.  (The model's responses to them are taken at sea level, with the
/// accelerometers at the c.g., as the frequency analysis takes them.)
pub fn sweeps_of(
    record: FlightRecord,
    start: &Coefficients,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
) -> Result<(Sweeps<Tm73254>, Vec<String>), crate::fit::FitError> {
    use crate::fit::FitError;
    let detection = crate::record::maneuver::detect_all(&record);
    let mut warnings: Vec<String> = detection.warnings.iter().map(|w| format!("{}: {w}", record.source)).collect();
    if !detection.maneuvers.iter().any(|m| m.shape == Shape::Sweep) {
        return Err(FitError::Refused {
            what: "fit in both domains".into(),
            detail: format!(
                "{} holds no frequency sweep: a fit in both domains needs some (give the record that holds \
                 them with --sweeps)",
                record.source
            ),
        });
    }
    let md = &record.metadata;
    let base = crate::coeffs::loading::with_loading(
        start,
        weight_lb.or(md.gross_weight_lb),
        cg_station_in.or(md.cg_station_in),
    )?;
    let analysis = analyse_record(&record, &detection.maneuvers, &base)?;
    warnings.extend(analysis.warnings.iter().cloned());
    let sweeps = Sweeps {
        record,
        maneuvers: detection.maneuvers,
        analysis,
        weight_lb,
        cg_station_in,
        model: Tm73254::default(),
    };
    Ok((sweeps, warnings))
}

/// A fit that did not converge replaces a converged one only with a warning:
/// its best iterate is written, marked so.
fn replaces_converged(out: &Path, converged: bool) -> bool {
    !converged && Coefficients::load(out).is_ok_and(|existing| Provenance::converged_fit(&existing))
}

/// The time-domain fit of `record` (with the sweeps' responses when `domain`
/// is both) from `setup`; with `held` (`--holdout`), the fitted set validated
/// on those maneuvers.
// Long: The verb's steps in order (the fit, the studies asked for, the outputs), each needing the fit before it.
#[allow(clippy::too_many_lines)]
// Arguments: the verb's request and what `fit` prepared for it (setup, compat, held maneuvers, sinks), each moved in once.
#[allow(clippy::too_many_arguments)]
fn time(
    req: &FitRequest,
    record: &FlightRecord,
    setup: Setup,
    domain: Domain,
    name: String,
    out: PathBuf,
    compat: Option<CompatApplied>,
    held: Vec<Maneuver>,
    observers: Observers,
    say: Say,
) -> Result<FitRun, VerbError> {
    let mut sweeps_compat = None;
    let sweeps = match domain {
        Domain::Both => {
            let sweeps_record = match &req.sweeps {
                Some(p) => {
                    let (r, c) = req.checked(req.read.read(p)?)?;
                    say_compat(&r, c.as_ref(), say);
                    sweeps_compat = c;
                    r
                }
                None => record.clone(),
            };
            let (sweeps, warnings) = sweeps_of(sweeps_record, &setup.base, req.weight_lb, req.cg_station_in)?;
            for w in warnings {
                say(Said::Warning(w));
            }
            Some(sweeps)
        }
        _ => None,
    };
    let (mut spec, base, maneuvers) = (setup.spec, setup.base, setup.detection.maneuvers);
    // (the request's domain and method over the spec's)
    spec.options.domain = domain;
    if let Some(m) = req.method {
        spec.options.method = m;
    }
    let run_dir = req.review.run_dir(&name)?;
    let sinks = req.review.sinks(&run_dir, "fit", req.write);
    let recording = if sinks == Default::default() {
        None
    } else {
        let outputs: Vec<_> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        let layout = fit_layout(
            &outputs,
            &crate::record::channels::Channel::CONTROLS,
            &crate::fit::windows(record, &maneuvers, &spec),
        );
        Some(Recording::start(&format!("fit {name}"), &sinks, layout)?)
    };
    let mut observers = {
        let mut o: Vec<Box<dyn FitObserver>> = Vec::new();
        if let Some(rec) = &recording {
            o.push(Box::new(FitProgress::new(rec.stream())));
        }
        o.extend(observers(&spec));
        o
    };
    let model = Tm73254::for_record(record);
    let mut result = match &sweeps {
        Some(s) => crate::fit::run_both(record, &maneuvers, &model, &base, &spec, std::mem::take(&mut observers), s)?,
        None => crate::fit::run(record, &maneuvers, &model, &base, &spec, std::mem::take(&mut observers))?,
    };
    result.channel_map = req.read.map.as_ref().map(|p| p.display().to_string());
    result.compat = compat;
    // A fit that diverged has no estimate to offer; one that ran out of
    // iterations or stalled has its best iterate, which is written marked
    // "not converged" (provenance, report, summary): conditions that no one
    // set can match are a finding, not a failure.
    if result.outcome == Outcome::Diverged {
        return Err(VerbError::Diverged {
            what: "fit",
            record: req.file.display().to_string(),
            why: result.termination().to_string(),
            iterations: result.iterations,
        });
    }
    let (search, scheduled) = if req.find_schedule {
        let screening = if req.refit_all { Screening::RefitAll } else { Screening::Score };
        let search = find_schedule_with(record, &maneuvers, &model, &spec, &result, screening, |k, n, c| {
            say(Said::Progress(if n == 0 {
                format!("  schedule search: {c}")
            } else {
                format!("  schedule candidate refitted {} (of at most {n}): {c}", k + 1)
            }));
        })?;
        let required = search.required().and_then(|best| {
            let suffix = match best.kind {
                CandidateKind::Schedule => "scheduled",
                CandidateKind::Switch => "switched",
                CandidateKind::Extension(_) => "extended",
            };
            best.fit.as_ref().map(|f| (format!("{name}-{suffix}"), f.as_ref().clone()))
        });
        let scheduled = derived_set(req, &result, required)?;
        (Some(search), scheduled)
    } else {
        (None, None)
    };
    let (structure_search, extended) = if req.find_structure {
        let search = find_structure(record, &maneuvers, &model, &spec, &result, &held, |k, n, c| {
            say(Said::Progress(if n == 0 {
                format!("  structure search: {c}")
            } else {
                format!("  structure candidate {}/{n}: {c}", k + 1)
            }));
        })?;
        let required = search
            .required()
            .and_then(|best| best.fit.as_ref().map(|f| (format!("{name}-structure"), f.as_ref().clone())));
        let extended = derived_set(req, &result, required)?;
        (Some(search), extended)
    } else {
        (None, None)
    };
    // Cross-validation: the fitted set on the maneuvers the fit left out.
    let holdout = match (req.holdout, held.is_empty()) {
        (Some(shape), false) => {
            let mut v = validate(record, &held, &model, &result.fitted, &spec, Vec::new())?;
            v.set = format!("{} (fitted without its {} maneuvers)", out.display(), shape.name());
            Some(Holdout::of(&result, shape, v))
        }
        _ => None,
    };
    let mut extra_md = holdout.as_ref().map(holdout_markdown).unwrap_or_default();
    if let Some(s) = &structure_search {
        extra_md.push_str(&crate::review::report::structure_markdown(s));
        let caveat = if s.required().is_some() { result.search_caveat() } else { result.search_negative_caveat() };
        if let Some(c) = caveat {
            extra_md.push_str(&format!("**Caution:** {c}.\n\n"));
        }
    }
    // A signal during the fit's last phase: stop before anything is written.
    crate::interrupt::check()?;
    let mut report = None;
    let mut replaced_converged = false;
    // (the fitted set and the report, not for a dry run, while the recording is logged)
    let rrd = super::fit_run::written_with_recording(recording, &result, || {
        if !req.write {
            return Ok(());
        }
        replaced_converged = replaces_converged(&out, result.converged());
        write_atomic(&out, result.fitted_toml(&name)?.as_bytes())?;
        for (path, text) in scheduled.iter().chain(&extended) {
            write_atomic(path, text.as_bytes())?;
        }
        report = Some(write_report_with(&run_dir, &result, search.as_ref(), Some(&out), &extra_md)?);
        if let Some(h) = &holdout {
            write_holdout_plots(&run_dir, &h.validation)?;
        }
        if let (Some(s), Some(f)) = (&sweeps, &result.frequency) {
            write_both_review(&run_dir, s, &result.start, &result.fitted, f)?;
        }
        Ok(())
    })?;
    let written = |s: Option<(PathBuf, String)>| s.filter(|_| req.write).map(|(p, _)| p);
    Ok(FitRun {
        fitted_set: req.write.then(|| out.clone()),
        name,
        out,
        report,
        recording: rrd,
        replaced_converged,
        fitted: Fitted::Time(Box::new(TimeFit {
            result,
            search,
            scheduled_set: written(scheduled),
            structure_search,
            structure_set: written(extended),
            holdout,
            sweeps_compat,
        })),
    })
}

/// The set a search requires (`required`: its name and fit), as its path and
/// text, after the guard on accepted sets.
fn derived_set(
    req: &FitRequest,
    result: &FitResult,
    required: Option<(String, FitResult)>,
) -> Result<Option<(PathBuf, String)>, VerbError> {
    let Some((sname, mut fit)) = required else { return Ok(None) };
    let path = req.fits_dir.join(format!("{sname}.toml"));
    req.replaceable(&path)?;
    fit.channel_map = result.channel_map.clone();
    let text = fit.fitted_toml(&sname)?;
    Ok(Some((path, text)))
}

/// The frequency-domain fit: the spec's free coefficients fitted to the
/// record's sweeps (the sum of the on-axis cost J), with the frequency
/// responses of the fitted set in reports/<NAME>/freq.md.
fn frequency(
    req: &FitRequest,
    record: &FlightRecord,
    setup: &Setup,
    name: String,
    out: PathBuf,
    compat: Option<CompatApplied>,
    say: Say,
) -> Result<FitRun, VerbError> {
    if setup.spec.structure.as_ref().is_some_and(|l| l.contains(&Extension::Delay)) {
        return Err(VerbError::Request(
            "the frequency-domain fit estimates coefficients, not input delays: the `delay` structure extension is \
             fitted in the time domain (--domain time or both)"
                .into(),
        ));
    }
    // (the spec's structure extensions switched on in the starting set)
    let base = setup.spec.structured_start(&setup.base)?;
    let start = analyse_record(record, &setup.detection.maneuvers, &base)?;
    for w in &start.warnings {
        say(Said::Warning(w.clone()));
    }
    // (the model's responses at sea level, the accelerometers at the c.g., as
    // the frequency analysis takes them)
    let mut fit = fit_frequency(&start, record, &setup.detection.maneuvers, &Tm73254::default(), &base, &setup.spec)?;
    fit.compat = compat;
    if fit.outcome == Outcome::Diverged {
        return Err(VerbError::Diverged {
            what: "frequency-domain fit",
            record: record.source.clone(),
            why: fit.outcome.text().to_string(),
            iterations: fit.iterations,
        });
    }
    // A signal during the fit: stop before anything is written.
    crate::interrupt::check()?;
    let mut report = None;
    let mut replaced_converged = false;
    if req.write {
        let fitted = fit.coefficients.clone().with_origin(&out.display().to_string());
        let after = analyse_record(record, &setup.detection.maneuvers, &fitted)?;
        let text = fit.fitted_toml(&name)?;
        replaced_converged = replaces_converged(&out, fit.converged());
        write_atomic(&out, text.as_bytes())?;
        let dir = req.review.run_dir(&name)?;
        report = Some(write_fit_review(&dir, &fit, &base, &start, &after)?);
    }
    Ok(FitRun {
        fitted_set: req.write.then(|| out.clone()),
        name,
        out,
        report,
        recording: None,
        replaced_converged,
        fitted: Fitted::Frequency(Box::new(FrequencyRun { fit })),
    })
}
