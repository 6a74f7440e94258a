//! `fit FILE --domain frequency`: the spec's free coefficients fitted to the
//! record's sweeps (the sum of the on-axis cost J), written to fits/<NAME>.toml
//! with the frequency responses of the fitted set in reports/<NAME>/freq.md.

use std::path::Path;
use std::process::ExitCode;

use uh1h_fit::fit::compat::CompatApplied;
use uh1h_fit::fit::frequency::fit_frequency;
use uh1h_fit::fit::{Outcome, Setup};
use uh1h_fit::freq::analysis::analyse_record;
use uh1h_fit::io::write_atomic;
use uh1h_fit::record::FlightRecord;
use uh1h_fit::review::freq_report::write_fit_review;

use super::FitCommand;

pub fn run(
    cmd: &FitCommand,
    record: &FlightRecord,
    setup: &Setup,
    name: &str,
    out: &Path,
    compat: Option<CompatApplied>,
) -> anyhow::Result<ExitCode> {
    if setup.spec.structure.as_ref().is_some_and(|l| l.contains(&uh1h_fit::coeffs::Extension::Delay)) {
        anyhow::bail!(
            "the frequency-domain fit estimates coefficients, not input delays: the `delay` structure extension is fitted \
             in the time domain (--domain time or both)"
        );
    }
    // (the spec's structure extensions switched on in the starting set)
    let base = setup.spec.structured_start(&setup.base)?;
    let start = analyse_record(record, &setup.detection.maneuvers, &base)?;
    for w in &start.warnings {
        eprintln!("warning: {w}");
    }
    let mut fit = fit_frequency(&start, record, &setup.detection.maneuvers, &base, &setup.spec)?;
    fit.compat = compat;
    if fit.outcome == Outcome::Diverged {
        anyhow::bail!(
            "the frequency-domain fit of {} did not converge ({} after {} iterations); nothing was written",
            record.source,
            fit.outcome.text(),
            fit.iterations
        );
    }
    // A signal during the fit: stop before anything is written.
    uh1h_fit::interrupt::check()?;
    let fitted = fit.coefficients.clone().with_origin(&out.display().to_string());
    let after = analyse_record(record, &setup.detection.maneuvers, &fitted)?;
    let (j0, j1) = fit.totals();
    let text = fit.fitted_toml(name)?;
    let mut report = None;
    if !cmd.dry_run {
        super::warn_if_replacing_converged(out, fit.converged());
        write_atomic(out, text.as_bytes())?;
        let dir = cmd.review.run_dir(name)?;
        report = Some(write_fit_review(&dir, &fit, &base, &start, &after)?);
    }
    if cmd.json {
        let mut v = fit.to_json();
        v["fitted_set"] = serde_json::json!((!cmd.dry_run).then(|| out.display().to_string()));
        v["report"] = serde_json::json!(report.as_ref().map(|p| p.display().to_string()));
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "frequency-domain fit of {} ({} responses): sum of J {:.0} -> {:.0}, {} in {} iterations",
        record.source,
        fit.costs.len(),
        j0,
        j1,
        fit.outcome.text(),
        fit.iterations
    );
    if let Some(c) = &fit.compat {
        println!("  {}", c.line());
    }
    println!("  {:<34} {:>12} {:>12} {:>10}", "coefficient", "start", "estimate", "s.e.");
    for k in 0..fit.names.len() {
        println!(
            "  {:<34} {:>12.5} {:>12.5} {:>10.3e}",
            fit.names[k], fit.initial[k], fit.estimate[k], fit.std_error[k]
        );
    }
    let w = fit.costs.iter().map(|c| c.0.len()).max().unwrap_or(8);
    println!("  {:<w$} {:>8} {:>8}", "response", "J start", "J fit");
    for (l, b, a) in &fit.costs {
        println!("  {l:<w$} {b:>8.0} {a:>8.0}");
    }
    if !cmd.dry_run {
        println!("fitted set: {}", out.display());
        if let Some(r) = &report {
            println!("report: {}", r.display());
        }
    }
    if !fit.converged() {
        eprintln!("warning: the fit did not converge ({}); its best iterate is written, marked so", fit.outcome.text());
    }
    Ok(ExitCode::SUCCESS)
}
