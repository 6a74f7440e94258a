//! `uh1h-fit freq`: frequency responses of a record's sweeps against the model.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::freq::analysis::analyse_record;
use uh1h_fit::io::write_atomic;
use uh1h_fit::review::freq_report::{both_markdown, fit_markdown, markdown, plot_name};
use uh1h_fit::review::plot::bode_svg;

use super::common::{RecordArgs, RunFolderArgs, ViewerArgs, stem};

/// Frequency responses of the sweeps in a flight record, CIFER-style
/// (conditioned on the other controls that moved, composite of several windows,
/// with coherence and random error), against the model's: linearised at each
/// sweep's trim and flown through the recorded sweep.  Each pair gets its cost
/// J, a MUAD envelope check and, for attitude responses, the ADS-33 bandwidth
/// and phase delay.  Writes reports/<RUN>/freq.md with a Bode plot per response.
#[derive(Debug, Args)]
pub struct FreqCommand {
    /// Flight record (.mcap or .csv) holding frequency sweeps.
    file: PathBuf,
    #[command(flatten)]
    record: RecordArgs,
    /// Coefficient set of the model; default: the report's baseline.
    #[arg(long, value_name = "FILE")]
    coeffs: Option<PathBuf>,
    /// Gross weight, lb (default: the record's metadata, else the set's).
    #[arg(long, value_name = "W")]
    weight_lb: Option<f64>,
    /// c.g. station, in (default: the record's metadata, else the set's).
    #[arg(long, value_name = "STA")]
    cg_station_in: Option<f64>,
    /// Print the responses as JSON on stdout (`{"responses": [...]}`) instead of the table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    folder: RunFolderArgs,
    /// Write no report (reports/<RUN>/freq.md and its plots).
    #[arg(long)]
    no_report: bool,
    /// Save a Rerun recording of the responses to reports/<RUN>/freq.rrd (--save FILE for another path).
    #[arg(long)]
    rrd: bool,
    #[command(flatten)]
    viewer: ViewerArgs,
}

impl FreqCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let record = self.record.read(&self.file)?;
        let setup = uh1h_fit::fit::setup(&record, None, self.coeffs.as_deref(), self.weight_lb, self.cg_station_in)?;
        for w in &setup.detection.warnings {
            eprintln!("warning: {w}");
        }
        let analysis = analyse_record(&record, &setup.detection.maneuvers, &setup.base)?;
        for w in &analysis.warnings {
            eprintln!("warning: {w}");
        }
        let run = format!("{}-freq", stem(&self.file));
        let dir = || self.folder.dir(&run);
        let sinks = self.viewer.sinks(if self.rrd { Some(dir()?.file("freq.rrd")) } else { None });
        if sinks.save.is_some() || sinks.spawn || sinks.connect.is_some() {
            use uh1h_fit::review::recording::{Recording, freq_layout, log_freq};
            let rec = Recording::start(&format!("freq {}", analysis.record), &sinks, freq_layout(&analysis))?;
            let table = markdown(&analysis);
            // (the recording's document: the report without its plots)
            let table = table.split("\n## Bode plots").next().unwrap_or(&table);
            log_freq(rec.stream(), &analysis, table)?;
            if let Some(path) = rec.finish()? {
                eprintln!("recording: {}", path.display());
            }
        }
        if !self.no_report {
            let dir = dir()?;
            for p in &analysis.pairs {
                write_atomic(&dir.file(&plot_name(p)), bode_svg(p, None)?.as_bytes())?;
            }
            let report = dir.file("freq.md");
            write_atomic(&report, markdown(&analysis).as_bytes())?;
            eprintln!("report: {}", report.display());
        }
        if self.json {
            println!("{}", serde_json::to_string_pretty(&analysis.to_json())?);
            return Ok(ExitCode::SUCCESS);
        }
        println!("{} responses of {} against {}", analysis.pairs.len(), analysis.record, analysis.coefficients);
        let w = analysis.pairs.iter().map(|p| p.maneuver.len()).max().unwrap_or(5).max(5);
        println!(
            "  {:<w$} {:<6} {:<30} {:>11} {:>8} {:>8} {:>6} {:>14}",
            "sweep", "cond.", "response", "band Hz", "J lin", "J flown", "MUAD", "w_BW fl/model"
        );
        for p in &analysis.pairs {
            let opt = |v: Option<f64>, d: usize| v.filter(|x| x.is_finite()).map_or("-".into(), |x| format!("{x:.d$}"));
            println!(
                "  {:<w$} {:<6} {:<30} {:>11} {:>8} {:>8} {:>6} {:>14}",
                p.maneuver,
                p.condition.to_string(),
                format!("{}/{}", p.output.name(), p.input.name()),
                p.cost_j.map_or("-".into(), |c| format!("{:.2}-{:.2}", c.f_lo_hz, c.f_hi_hz)),
                opt(p.cost_j.map(|c| c.j), 0),
                opt(p.cost_j_flown.map(|c| c.j), 0),
                p.envelope.map_or("-".into(), |e| format!("{:.0}%", 100.0 * e.inside_fraction)),
                p.bandwidth.as_ref().map_or(String::new(), |(f, m)| format!(
                    "{}/{}",
                    opt(f.and_then(|b| b.w_bw_rad_s), 2),
                    opt(m.and_then(|b| b.w_bw_rad_s), 2)
                )),
            );
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// The frequency review of a fit in both domains: each sweep response's Bode plot
/// (flight, start and fitted set, both flown) and `freq.md` in `dir`.
pub fn write_both_review(
    dir: &uh1h_fit::review::RunDir,
    sweeps: &uh1h_fit::fit::both::Sweeps,
    start: &uh1h_fit::coeffs::Coefficients,
    fitted: &uh1h_fit::coeffs::Coefficients,
    rows: &uh1h_fit::fit::both::FrequencyRows,
) -> anyhow::Result<()> {
    let md = &sweeps.record.metadata;
    let at = |c: &uh1h_fit::coeffs::Coefficients| {
        uh1h_fit::coeffs::loading::with_loading(
            c,
            sweeps.weight_lb.or(md.gross_weight_lb),
            sweeps.cg_station_in.or(md.cg_station_in),
        )
    };
    let before = analyse_record(&sweeps.record, &sweeps.maneuvers, &at(start)?)?;
    let after = analyse_record(&sweeps.record, &sweeps.maneuvers, &at(fitted)?)?;
    for p in &after.pairs {
        let s = before.pairs.iter().find(|s| s.maneuver == p.maneuver && s.output == p.output);
        write_atomic(&dir.file(&plot_name(p)), bode_svg(p, s)?.as_bytes())?;
    }
    write_atomic(&dir.file("freq.md"), both_markdown(rows, start, &after).as_bytes())?;
    Ok(())
}

/// `fit FILE --domain frequency`: the spec's free coefficients fitted to the
/// record's sweeps (the sum of the on-axis cost J), written to fits/<NAME>.toml
/// with the frequency responses of the fitted set in reports/<NAME>/freq.md.
pub fn fit_in_frequency(
    cmd: &super::fit::FitCommand,
    record: &uh1h_fit::record::FlightRecord,
    setup: &uh1h_fit::fit::Setup,
    name: &str,
    out: &std::path::Path,
) -> anyhow::Result<ExitCode> {
    use uh1h_fit::freq::fit::fit_frequency;
    let start = analyse_record(record, &setup.detection.maneuvers, &setup.base)?;
    for w in &start.warnings {
        eprintln!("warning: {w}");
    }
    let fit = fit_frequency(&start, record, &setup.detection.maneuvers, &setup.base, &setup.spec)?;
    if fit.outcome == uh1h_fit::fit::Outcome::Diverged {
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
    let (j0, j1): (f64, f64) = fit.costs.iter().fold((0.0, 0.0), |(a, b), c| (a + c.1, b + c.2));
    // The set, with where it came from.
    let mut prov = toml::Table::new();
    let s = |v: &str| toml::Value::String(v.to_string());
    prov.insert("name".into(), s(name));
    prov.insert("tool".into(), s(&format!("uh1h-fit {}", env!("CARGO_PKG_VERSION"))));
    prov.insert("model_version".into(), s(uh1h_fit::model::MODEL_VERSION));
    prov.insert("domain".into(), s("frequency"));
    prov.insert(
        "frequency_model".into(),
        s(match setup.spec.options.frequency_model {
            uh1h_fit::fit::spec::FrequencyModel::Flown => "flown",
            uh1h_fit::fit::spec::FrequencyModel::Linearised => "linearised",
        }),
    );
    prov.insert("record".into(), s(&record.source));
    prov.insert("spec".into(), s(&setup.spec.origin));
    prov.insert("start".into(), s(setup.base.origin()));
    prov.insert("cost_j_before".into(), toml::Value::Float(j0));
    prov.insert("cost_j_after".into(), toml::Value::Float(j1));
    prov.insert("iterations".into(), toml::Value::Integer(fit.iterations as i64));
    prov.insert("converged".into(), toml::Value::Boolean(fit.converged()));
    let mut est = toml::Table::new();
    for k in 0..fit.names.len() {
        let mut t = toml::Table::new();
        t.insert("start".into(), toml::Value::Float(fit.initial[k]));
        t.insert("estimate".into(), toml::Value::Float(fit.estimate[k]));
        if fit.std_error[k].is_finite() {
            t.insert("std_error".into(), toml::Value::Float(fit.std_error[k]));
        }
        est.insert(fit.names[k].clone(), toml::Value::Table(t));
    }
    prov.insert("estimates".into(), toml::Value::Table(est));
    let text = fitted.to_toml_string(&[("provenance", prov)])?;
    let mut report = None;
    if !cmd.dry_run {
        if !fit.converged()
            && let Ok(existing) = uh1h_fit::coeffs::Coefficients::load(out)
            && existing.extra("provenance").and_then(|p| p.get("converged")).and_then(|v| v.as_bool()) == Some(true)
        {
            eprintln!(
                "warning: {} held a converged fit; it is replaced by this fit's best iterate, marked not converged",
                out.display()
            );
        }
        write_atomic(out, text.as_bytes())?;
        let dir = cmd.review.run_dir(name)?;
        for p in &after.pairs {
            let s = start.pairs.iter().find(|s| s.maneuver == p.maneuver && s.output == p.output);
            write_atomic(&dir.file(&plot_name(p)), bode_svg(p, s)?.as_bytes())?;
        }
        let path = dir.file("freq.md");
        write_atomic(&path, fit_markdown(&fit, &setup.base, &after).as_bytes())?;
        report = Some(path);
    }
    if cmd.json {
        let v = serde_json::json!({
            "domain": "frequency",
            "converged": fit.converged(),
            "iterations": fit.iterations,
            "cost_j_before": j0,
            "cost_j_after": j1,
            "coefficients": (0..fit.names.len()).map(|k| serde_json::json!({
                "name": fit.names[k], "start": fit.initial[k], "estimate": fit.estimate[k],
                "std_error": fit.std_error[k],
            })).collect::<Vec<_>>(),
            "responses": fit.costs.iter().map(|(l, b, a)| serde_json::json!({
                "response": l, "cost_j_before": b, "cost_j_after": a,
            })).collect::<Vec<_>>(),
            "fitted_set": (!cmd.dry_run).then(|| out.display().to_string()),
            "report": report.as_ref().map(|p| p.display().to_string()),
        });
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
