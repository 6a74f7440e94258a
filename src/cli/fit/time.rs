//! `fit` in the time domain (and in both domains): the fit, the schedule
//! search, and what they write and print.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use uh1h_fit::fit::compat::CompatApplied;
use uh1h_fit::fit::joint::Sweeps;
use uh1h_fit::fit::observe::{FitObserver, Log, Progress};
use uh1h_fit::fit::schedule_search::{CandidateKind, ScheduleSearch, find_schedule};
use uh1h_fit::fit::spec::Domain;
use uh1h_fit::fit::structure_search::{StructureSearch, find_structure};
use uh1h_fit::fit::validate::{Holdout, validate};
use uh1h_fit::fit::{FitResult, Outcome, Setup};
use uh1h_fit::io::write_atomic;
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::maneuver::Maneuver;
use uh1h_fit::review::freq_report::write_both_review;
use uh1h_fit::review::recording::{FitProgress, Recording, fit_layout, log_fit};
use uh1h_fit::review::report::write_report_with;
use uh1h_fit::review::validate::{holdout_markdown, write_holdout_plots};

use super::FitCommand;
use super::summary::{print_holdout, print_search, print_structure_search, print_summary};

/// The time-domain fit of `record` (with the sweeps' responses when `domain`
/// is both) from `setup`, written to `out` as the set `name`; with `held`
/// (`--holdout`), the fitted set validated on those maneuvers.
#[allow(clippy::too_many_arguments)]
pub fn run(
    cmd: &FitCommand,
    record: &FlightRecord,
    setup: Setup,
    domain: Domain,
    name: &str,
    out: &Path,
    compat: Option<CompatApplied>,
    held: Vec<Maneuver>,
) -> anyhow::Result<ExitCode> {
    let sweeps = match domain {
        Domain::Both => {
            let sweeps_record = match &cmd.sweeps {
                Some(p) => {
                    let (r, c) = cmd.checked(cmd.record.read(p)?)?;
                    FitCommand::say_compat(&r, c.as_ref());
                    if let Some(c) = c.filter(|_| !cmd.json) {
                        println!("sweeps: {}", c.line());
                    }
                    r
                }
                None => record.clone(),
            };
            let (sweeps, warnings) =
                Sweeps::of(sweeps_record, &setup.base, cmd.setup.weight_lb, cmd.setup.cg_station_in)?;
            for w in &warnings {
                eprintln!("warning: {w}");
            }
            Some(sweeps)
        }
        _ => None,
    };
    let (mut spec, base, maneuvers) = (setup.spec, setup.base, setup.detection.maneuvers);
    // (the command line's domain and method over the spec's)
    spec.options.domain = domain;
    if let Some(m) = cmd.method {
        spec.options.method = m;
    }
    let run_dir = cmd.review.run_dir(name)?;
    let sinks = cmd.review.sinks(&run_dir, "fit", !cmd.dry_run);
    let recording = if sinks == Default::default() {
        None
    } else {
        let outputs: Vec<_> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        let layout = fit_layout(&outputs, &uh1h_fit::fit::windows(record, &maneuvers, &spec));
        Some(Recording::start(&format!("fit {name}"), &sinks, layout)?)
    };
    let mut observers: Vec<Box<dyn FitObserver>> = Vec::new();
    if let Some(rec) = &recording {
        observers.push(Box::new(FitProgress::new(rec.stream())));
    }
    observers.push(Box::new(Progress::new(spec.options.max_iterations, !cmd.json && !cmd.verbose)));
    if cmd.verbose {
        observers.push(Box::new(Log));
    }
    let mut result = match &sweeps {
        Some(s) => uh1h_fit::fit::run_both(record, &maneuvers, &base, &spec, observers, s)?,
        None => uh1h_fit::fit::run(record, &maneuvers, &base, &spec, observers)?,
    };
    result.channel_map = cmd.record.map.as_ref().map(|p| p.display().to_string());
    result.compat = compat;
    // A fit that diverged has no estimate to offer; one that ran out of
    // iterations or stalled has its best iterate, which is written marked
    // "not converged" (provenance, report, summary): conditions that no one
    // set can match are a finding, not a failure.
    if result.outcome == Outcome::Diverged {
        bail!(
            "the fit of {} did not converge ({} after {} iterations); nothing was written",
            cmd.file.display(),
            result.termination(),
            result.iterations
        );
    }
    let (search, scheduled) = if cmd.find_schedule {
        let (search, scheduled) = search_schedule(cmd, record, &maneuvers, &spec, &result, name)?;
        (Some(search), scheduled)
    } else {
        (None, None)
    };
    let (structure_search, extended) = if cmd.find_structure {
        let (search, extended) = search_structure(cmd, record, &maneuvers, &spec, &result, name, &held)?;
        (Some(search), extended)
    } else {
        (None, None)
    };
    // Cross-validation: the fitted set on the maneuvers the fit left out.
    let holdout = match (cmd.holdout, held.is_empty()) {
        (Some(shape), false) => {
            let mut v = validate(record, &held, &result.fitted, &spec, Vec::new())?;
            v.set = format!("{} (fitted without its {} maneuvers)", out.display(), shape.name());
            Some(Holdout::of(&result, shape, v))
        }
        _ => None,
    };
    let mut extra_md = holdout.as_ref().map(holdout_markdown).unwrap_or_default();
    if let Some(s) = &structure_search {
        extra_md.push_str(&uh1h_fit::review::report::structure_markdown(s));
    }
    // A signal during the fit's last phase: stop before anything is written.
    uh1h_fit::interrupt::check()?;
    let mut report = None;
    // The recording is logged and flushed on a thread of its own while the
    // fitted set and the report are written: its logging is serial, and the
    // two together took 7-10 % of the default fit's wall time one after the
    // other.  (A recording that fails still fails the run, after the set.)
    let rrd = std::thread::scope(|scope| -> anyhow::Result<Option<PathBuf>> {
        let job = recording.map(|rec| {
            let result = &result;
            scope.spawn(move || -> Result<Option<PathBuf>, uh1h_fit::review::ReviewError> {
                log_fit(rec.stream(), result)?;
                rec.finish()
            })
        });
        // The fitted set and the report (not for a dry run).
        let written = (|| -> anyhow::Result<()> {
            if cmd.dry_run {
                return Ok(());
            }
            super::warn_if_replacing_converged(out, result.converged());
            write_atomic(out, result.fitted_toml(name)?.as_bytes())?;
            if let Some((path, text)) = &scheduled {
                write_atomic(path, text.as_bytes())?;
            }
            if let Some((path, text)) = &extended {
                write_atomic(path, text.as_bytes())?;
            }
            report = Some(write_report_with(&run_dir, &result, search.as_ref(), Some(out), &extra_md)?);
            if let Some(h) = &holdout {
                write_holdout_plots(&run_dir, &h.validation)?;
            }
            if let (Some(s), Some(f)) = (&sweeps, &result.frequency) {
                write_both_review(&run_dir, s, &result.start, &result.fitted, f)?;
            }
            Ok(())
        })();
        let rrd = match job {
            Some(h) => h.join().map_err(|_| anyhow::anyhow!("the recording's thread panicked"))??,
            None => None,
        };
        written?;
        Ok(rrd)
    })?;
    let scheduled_path = scheduled.as_ref().filter(|_| !cmd.dry_run).map(|(p, _)| p.as_path());
    let extended_path = extended.as_ref().filter(|_| !cmd.dry_run).map(|(p, _)| p.as_path());
    if cmd.json {
        let mut v = result.to_json();
        v["fitted_set"] = serde_json::json!(if cmd.dry_run { None } else { Some(out.display().to_string()) });
        v["report"] = serde_json::json!(report.as_ref().map(|p| p.display().to_string()));
        v["recording"] = serde_json::json!(rrd.as_ref().map(|p| p.display().to_string()));
        v["schedule_candidates"] = search.as_ref().map_or(serde_json::Value::Null, |s| s.to_json());
        v["scheduled_set"] = serde_json::json!(scheduled_path.map(|p| p.display().to_string()));
        v["structure_candidates"] = structure_search.as_ref().map_or(serde_json::Value::Null, |s| s.to_json());
        v["structure_set"] = serde_json::json!(extended_path.map(|p| p.display().to_string()));
        v["holdout"] = holdout.as_ref().map_or(serde_json::Value::Null, |h| h.to_json());
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_summary(&result, if cmd.dry_run { None } else { Some(out) });
        if let Some(search) = &search {
            print_search(search, scheduled_path);
        }
        if let Some(search) = &structure_search {
            print_structure_search(search, extended_path);
        }
        if let Some(h) = &holdout {
            print_holdout(h);
        }
        if let Some(p) = &report {
            println!("report written to {}", p.display());
        }
        if let Some(p) = &rrd {
            println!("Rerun recording written to {} (open it with `rerun {}`)", p.display(), p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The search for the coefficient that must change with speed after the fit
/// `result`, and the set it requires (its path and text), if any.
fn search_schedule(
    cmd: &FitCommand,
    record: &FlightRecord,
    maneuvers: &[uh1h_fit::record::maneuver::Maneuver],
    spec: &uh1h_fit::fit::FitSpec,
    result: &FitResult,
    name: &str,
) -> anyhow::Result<(ScheduleSearch, Option<(PathBuf, String)>)> {
    let quiet = cmd.json;
    let search = find_schedule(record, maneuvers, spec, result, |k, n, name| {
        if quiet {
        } else if n == 0 {
            eprintln!("  schedule search: {name}");
        } else {
            eprintln!("  schedule candidate {}/{n}: {name}", k + 1);
        }
    })?;
    let mut scheduled = None;
    if let Some(best) = search.required()
        && let Some(fit) = &best.fit
    {
        let suffix = match best.kind {
            CandidateKind::Schedule => "scheduled",
            CandidateKind::Switch => "switched",
        };
        let sname = format!("{name}-{suffix}");
        let path = cmd.fits_dir.join(format!("{sname}.toml"));
        cmd.replaceable(&path)?;
        let mut fit = fit.as_ref().clone();
        fit.channel_map = result.channel_map.clone();
        scheduled = Some((path, fit.fitted_toml(&sname)?));
    }
    Ok((search, scheduled))
}

/// The search for the dynamics the fit's structure leaves out after the fit
/// `result` (each candidate validated on `held`), and the set it requires
/// (its path and text), if any.
fn search_structure(
    cmd: &FitCommand,
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    spec: &uh1h_fit::fit::FitSpec,
    result: &FitResult,
    name: &str,
    held: &[Maneuver],
) -> anyhow::Result<(StructureSearch, Option<(PathBuf, String)>)> {
    let quiet = cmd.json;
    let search = find_structure(record, maneuvers, spec, result, held, |k, n, name| {
        if quiet {
        } else if n == 0 {
            eprintln!("  structure search: {name}");
        } else {
            eprintln!("  structure candidate {}/{n}: {name}", k + 1);
        }
    })?;
    let mut extended = None;
    if let Some(best) = search.required()
        && let Some(fit) = &best.fit
    {
        let sname = format!("{name}-structure");
        let path = cmd.fits_dir.join(format!("{sname}.toml"));
        cmd.replaceable(&path)?;
        let mut fit = fit.as_ref().clone();
        fit.channel_map = result.channel_map.clone();
        extended = Some((path, fit.fitted_toml(&sname)?));
    }
    Ok((search, extended))
}
