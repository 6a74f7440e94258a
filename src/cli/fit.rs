//! `uh1h-fit fit` (and the bare `uh1h-fit FILE`): fit the model to a flight record.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use uh1h_fit::fit::FitResult;
use uh1h_fit::fit::observe::{FitObserver, Log, Progress};
use uh1h_fit::io::write_atomic;
use uh1h_fit::review::recording::{FitProgress, Recording, fit_layout, log_fit};
use uh1h_fit::review::report::{sig, write_report};

use super::common::{RecordArgs, ReviewArgs, SetupArgs};

/// Fit the model's coefficients to every maneuver of a flight record at once, and
/// write the fitted set to `fits/<name>.toml`.
#[derive(Debug, Args, Clone)]
pub struct FitCommand {
    /// The flight record (.mcap or .csv).
    pub file: PathBuf,
    #[command(flatten)]
    pub setup: SetupArgs,
    /// Name of the fitted set: writes fits/<NAME>.toml (default: <record>-fit).
    #[arg(long, value_name = "NAME")]
    pub name: Option<String>,
    /// Folder the fitted set is written to.
    #[arg(long, value_name = "DIR", default_value = "fits")]
    pub fits_dir: PathBuf,
    #[command(flatten)]
    pub record: RecordArgs,
    #[command(flatten)]
    pub review: ReviewArgs,
    /// Write nothing: no fitted set, report or recording file (a viewer given by
    /// --spawn or --connect still gets the recording).
    #[arg(long)]
    pub dry_run: bool,
    /// Replace fits/<NAME>.toml even when it is an accepted set.
    #[arg(long)]
    pub force: bool,
    /// Print one line per iteration.
    #[arg(long)]
    pub verbose: bool,
    /// After the fit, find the coefficient that must change with speed: refit with
    /// each free coefficient scheduled on airspeed in turn (and each structure
    /// switch freed), rank them by the likelihood-ratio test (p-value, BIC), and
    /// write the one the data require, if any, to fits/<NAME>-scheduled.toml (a
    /// structure switch: fits/<NAME>-switched.toml).
    #[arg(long)]
    pub find_schedule: bool,
    /// Print the machine-readable summary (JSON) instead of the report.
    #[arg(long)]
    pub json: bool,
    /// What the fit matches (default: the spec's `[fit] domain`, else `time`):
    /// `time` the steps' and multisteps' time histories; `frequency` the sweeps'
    /// frequency responses (the sum of the on-axis cost J; the model flown through
    /// each sweep, or linearised with `frequency_model = "linearised"`; of the
    /// spec it takes the free coefficients, bounds and ties only, and writes no
    /// recording); `both` the two in one cost, the sweeps' responses carrying the
    /// share `frequency_weight` of the spec (default 0.5), with the time-domain
    /// fit's statistics, report and recording, and the Bode plots in freq.md.
    #[arg(long, value_enum)]
    pub domain: Option<uh1h_fit::fit::spec::Domain>,
    /// The time-domain estimator (default: the spec's `[fit] method`, else
    /// `output-error`): `filter-error` corrects the model's prediction at every
    /// sample with a steady-state Kalman gain and estimates the turbulence's
    /// intensity per condition, for flight in turbulence.
    #[arg(long, value_enum)]
    pub method: Option<uh1h_fit::fit::spec::Method>,
    /// With `--domain both`: the record that holds the sweeps, read with the same
    /// channel map (default: FILE itself).
    #[arg(long, value_name = "FILE")]
    pub sweeps: Option<PathBuf>,
}

impl FitCommand {
    /// The sweeps of a fit in both domains: `--sweeps`, else the record itself,
    /// found and analysed (the flight's responses).
    fn sweeps_of(
        &self,
        record: &uh1h_fit::record::FlightRecord,
        setup: &uh1h_fit::fit::Setup,
    ) -> anyhow::Result<uh1h_fit::fit::both::Sweeps> {
        let record = match &self.sweeps {
            Some(p) => self.record.read(p)?,
            None => record.clone(),
        };
        let detection = uh1h_fit::record::maneuver::detect_all(&record);
        for w in &detection.warnings {
            eprintln!("warning: {}: {w}", record.source);
        }
        if !detection.maneuvers.iter().any(|m| m.shape == uh1h_fit::record::maneuver::Shape::Sweep) {
            bail!(
                "{} holds no frequency sweep: a fit in both domains needs some (give the record that holds them \
                 with --sweeps)",
                record.source
            );
        }
        let md = &record.metadata;
        let base = uh1h_fit::coeffs::loading::with_loading(
            &setup.base,
            self.setup.weight_lb.or(md.gross_weight_lb),
            self.setup.cg_station_in.or(md.cg_station_in),
        )?;
        let analysis = uh1h_fit::freq::analysis::analyse_record(&record, &detection.maneuvers, &base)?;
        for w in &analysis.warnings {
            eprintln!("warning: {w}");
        }
        Ok(uh1h_fit::fit::both::Sweeps {
            record,
            maneuvers: detection.maneuvers,
            analysis,
            weight_lb: self.setup.weight_lb,
            cg_station_in: self.setup.cg_station_in,
        })
    }

    /// A fit of `file` with every default: the flags as clap parses them when
    /// none is given.
    pub fn defaults(file: PathBuf) -> anyhow::Result<Self> {
        #[derive(clap::Parser)]
        struct Bare {
            #[command(flatten)]
            fit: FitCommand,
        }
        use clap::Parser as _;
        Ok(Bare::try_parse_from([std::ffi::OsString::from("fit"), "--".into(), file.into_os_string()])?.fit)
    }

    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let record = self.record.read(&self.file)?;
        let setup = self.setup.setup(&record)?;
        let domain = self.domain.unwrap_or(setup.spec.options.domain);
        let name = match &self.name {
            Some(n) => n.clone(),
            // The record's stem, with anything but letters, digits, `-`, `_`, `.` as `_`.
            None => format!("{}-fit", uh1h_fit::review::plain_of(&super::common::stem(&self.file))),
        };
        if !uh1h_fit::review::plain_name(&name) {
            bail!("--name `{name}` must be a plain name (letters, digits, `-`, `_`, `.`)");
        }
        let out = self.fits_dir.join(format!("{name}.toml"));
        // An accepted set is signed off: a new fit does not replace it unasked.
        if !self.dry_run
            && !self.force
            && let Ok(existing) = uh1h_fit::coeffs::Coefficients::load(&out)
            && existing.extra("acceptance").is_some()
        {
            bail!("{} is an accepted set; fit under another --name, or give --force to replace it", out.display());
        }
        if self.method.is_some() && domain == uh1h_fit::fit::spec::Domain::Frequency {
            bail!("--method chooses the time-domain estimator; --domain frequency does not take it");
        }
        if self.sweeps.is_some() && domain != uh1h_fit::fit::spec::Domain::Both {
            bail!("--sweeps gives the sweeps of a fit in both domains; it needs --domain both");
        }
        let sweeps = match domain {
            uh1h_fit::fit::spec::Domain::Time => None,
            uh1h_fit::fit::spec::Domain::Frequency => {
                if self.find_schedule {
                    bail!("--find-schedule searches a time-domain fit; it does not combine with --domain frequency");
                }
                return super::freq::fit_in_frequency(self, &record, &setup, &name, &out);
            }
            uh1h_fit::fit::spec::Domain::Both => {
                if self.find_schedule {
                    bail!("--find-schedule searches a time-domain fit; it does not combine with --domain both");
                }
                Some(self.sweeps_of(&record, &setup)?)
            }
        };
        let (mut spec, base, maneuvers) = (setup.spec, setup.base, setup.detection.maneuvers);
        // (the command line's domain and method over the spec's)
        spec.options.domain = domain;
        if let Some(m) = self.method {
            spec.options.method = m;
        }
        let run_dir = self.review.run_dir(&name)?;
        let sinks = self.review.sinks(&run_dir, "fit", !self.dry_run);
        let recording = if sinks == Default::default() {
            None
        } else {
            let outputs: Vec<_> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
            let layout = fit_layout(&outputs, &uh1h_fit::fit::windows(&record, &maneuvers, &spec));
            Some(Recording::start(&format!("fit {name}"), &sinks, layout)?)
        };
        let mut observers: Vec<Box<dyn FitObserver>> = Vec::new();
        if let Some(rec) = &recording {
            observers.push(Box::new(FitProgress::new(rec.stream())));
        }
        observers.push(Box::new(Progress::new(spec.options.max_iterations, !self.json && !self.verbose)));
        if self.verbose {
            observers.push(Box::new(Log));
        }
        let mut result = match &sweeps {
            Some(s) => uh1h_fit::fit::run_both(&record, &maneuvers, &base, &spec, observers, s)?,
            None => uh1h_fit::fit::run(&record, &maneuvers, &base, &spec, observers)?,
        };
        result.channel_map = self.record.map.as_ref().map(|p| p.display().to_string());
        // A fit that diverged has no estimate to offer; one that ran out of
        // iterations or stalled has its best iterate, which is written marked
        // "not converged" (provenance, report, summary): conditions that no one
        // set can match are a finding, not a failure.
        if result.outcome == uh1h_fit::fit::Outcome::Diverged {
            bail!(
                "the fit of {} did not converge ({} after {} iterations); nothing was written",
                self.file.display(),
                result.termination(),
                result.iterations
            );
        }
        let mut scheduled = None;
        if self.find_schedule {
            let quiet = self.json;
            let search =
                uh1h_fit::fit::schedule_search::find_schedule(&record, &maneuvers, &spec, &result, |k, n, name| {
                    if quiet {
                    } else if n == 0 {
                        eprintln!("  schedule search: {name}");
                    } else {
                        eprintln!("  schedule candidate {}/{n}: {name}", k + 1);
                    }
                })?;
            if let Some(best) = search.required()
                && let Some(fit) = &best.fit
            {
                let suffix = match best.kind {
                    uh1h_fit::fit::schedule_search::CandidateKind::Schedule => "scheduled",
                    uh1h_fit::fit::schedule_search::CandidateKind::Switch => "switched",
                };
                let sname = format!("{name}-{suffix}");
                let path = self.fits_dir.join(format!("{sname}.toml"));
                if !self.dry_run
                    && !self.force
                    && let Ok(existing) = uh1h_fit::coeffs::Coefficients::load(&path)
                    && existing.extra("acceptance").is_some()
                {
                    bail!(
                        "{} is an accepted set; fit under another --name, or give --force to replace it",
                        path.display()
                    );
                }
                let mut fit = fit.as_ref().clone();
                fit.channel_map = result.channel_map.clone();
                scheduled = Some((path, fit.fitted_toml(&sname)?));
            }
            result.schedule_search = Some(search);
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
                if self.dry_run {
                    return Ok(());
                }
                if !result.converged()
                    && let Ok(existing) = uh1h_fit::coeffs::Coefficients::load(&out)
                    && existing.extra("provenance").and_then(|p| p.get("converged")).and_then(|v| v.as_bool())
                        == Some(true)
                {
                    eprintln!(
                        "warning: {} held a converged fit; it is replaced by this fit's best iterate, marked not converged",
                        out.display()
                    );
                }
                let text = result.fitted_toml(&name)?;
                write_atomic(&out, text.as_bytes())?;
                if let Some((path, text)) = &scheduled {
                    write_atomic(path, text.as_bytes())?;
                }
                report = Some(write_report(&run_dir, &result, Some(&out))?);
                if let (Some(s), Some(f)) = (&sweeps, &result.frequency) {
                    super::freq::write_both_review(&run_dir, s, &result.start, &result.fitted, f)?;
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
        if self.json {
            let mut v = result.to_json();
            v["fitted_set"] = serde_json::json!(if self.dry_run { None } else { Some(out.display().to_string()) });
            v["report"] = serde_json::json!(report.as_ref().map(|p| p.display().to_string()));
            v["recording"] = serde_json::json!(rrd.as_ref().map(|p| p.display().to_string()));
            v["scheduled_set"] =
                serde_json::json!(scheduled.as_ref().filter(|_| !self.dry_run).map(|(p, _)| p.display().to_string()));
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            print_summary(&result, if self.dry_run { None } else { Some(&out) });
            if let Some(search) = &result.schedule_search {
                print_search(search, scheduled.as_ref().filter(|_| !self.dry_run).map(|(p, _)| p.as_path()));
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
}

/// The schedule search's table, best first, and its verdict.
pub fn print_search(search: &uh1h_fit::fit::schedule_search::ScheduleSearch, written: Option<&Path>) {
    println!();
    println!(
        "schedule candidates (each refitted from the one-set fit; likelihood ratio corrected for colored residuals, \
         p-value adjusted for the {} candidates tried):",
        search.candidates.len()
    );
    println!(
        "  {:<30} {:>10} {:>10} {:>6}  {:<34} residual variance fall",
        "candidate", "p-value", "dBIC", "k", "values"
    );
    if search.points_kt.len() < 2 {
        println!(
            "  (the record's maneuvers fly one condition: no coefficient can be scheduled; the structure switches are tried)"
        );
    }
    for c in &search.candidates {
        let Some(t) = c.test else {
            println!("  {:<30} failed: {}", c.name, c.error.as_deref().unwrap_or(&c.termination));
            continue;
        };
        println!(
            "  {:<30} {:>10.2e} {:>10.1} {:>6.1}  {:<34} {}{}",
            c.name,
            c.p_value(),
            t.delta_bic,
            t.correction,
            c.values_text(false),
            c.fall_text(),
            if c.converged { "" } else { "  (not converged)" }
        );
    }
    match search.required() {
        Some(c) => {
            println!();
            let what = match c.kind {
                uh1h_fit::fit::schedule_search::CandidateKind::Schedule => "to change with speed",
                uh1h_fit::fit::schedule_search::CandidateKind::Switch => "freed (a structure of the model)",
            };
            println!(
                "the data require `{}` {what} (p {:.1e}, BIC {:+.0})",
                c.name,
                c.p_value(),
                c.test.map_or(f64::NAN, |t| t.delta_bic)
            );
            if let Some(p) = written {
                println!("scheduled set written to {}", p.display());
            }
        }
        None if !search.null_converged => {
            println!();
            println!(
                "no verdict: the one-set model's own refit did not converge, so the candidates' likelihood ratios are not comparable"
            );
        }
        None => {
            println!();
            println!(
                "no candidate is required (p < {:.0e}, a lower BIC and a condition's residual variance {:.0} % lower): one set serves every condition",
                uh1h_fit::fit::schedule_search::REQUIRED_P,
                100.0 * uh1h_fit::fit::conditions::MATERIAL_SAVING
            );
        }
    }
}

/// The estimator's lines of the summary: a filter-error fit's turbulence, or
/// an output-error fit's colored residuals.
fn print_method(r: &FitResult) {
    let (white, channels) = r.white_channels();
    if let Some(f) = &r.filter {
        println!(
            "  filter error: R estimated {} times; innovations white in {white} of {channels} channels; turbulence:",
            f.updates
        );
        for i in &f.intensities {
            println!(
                "    {:<6} sigma_{} {:>6.2} ± {:.2} ft/s ({})",
                i.condition, i.axis, i.sigma_ft_s, i.std_error_ft_s, i.category
            );
        }
        println!();
    } else if r.recommends_filter_error() {
        println!(
            "  warning: the residuals are white in only {white} of {channels} channels (turbulence, or dynamics the \
             model lacks): refit with --method filter-error"
        );
        println!();
    }
}

pub fn print_summary(r: &FitResult, written: Option<&Path>) {
    let n_hover = r.maneuvers.iter().filter(|m| m.maneuver.condition.is_hover()).count();
    let turbulence = r.parameters.iter().filter(|p| p.kind == "turbulence").count();
    let nuisance = r.parameters.iter().filter(|p| p.kind != "coefficient" && p.kind != "turbulence").count();
    println!(
        "fit of {}: {} maneuvers ({} hover, {} forward flight), {} outputs, {} coefficients + {}{} nuisance parameters",
        r.record,
        r.maneuvers.len(),
        n_hover,
        r.maneuvers.len() - n_hover,
        r.outputs.len(),
        r.coefficients().count(),
        if turbulence > 0 { format!("{turbulence} turbulence intensities + ") } else { String::new() },
        nuisance
    );
    println!(
        "{} in {} iterations ({:.1} s, {} simulations); cost {:.4e} -> {:.4e}",
        r.termination(),
        r.iterations,
        r.seconds,
        r.simulations,
        r.cost_before,
        r.cost_after
    );
    println!();
    print_method(r);
    println!(
        "  {:<28} {:>11} {:>11} {:>10} {:>6} {:>8}  status",
        "coefficient", "start", "estimate", "std.err", "CR%", "change"
    );
    for p in r.coefficients() {
        println!(
            "  {:<28} {:>11} {:>11} {:>10} {:>6} {:>8}  {}{}",
            p.label,
            sig(p.baseline),
            sig(p.estimate),
            sig(p.std_error),
            if p.cr_percent().is_finite() { format!("{:.1}", p.cr_percent()) } else { "-".into() },
            if p.percent_change().is_finite() { format!("{:+.1}%", p.percent_change()) } else { "-".into() },
            p.status.text(),
            p.at_bound.map(|b| format!(" ({b} bound)")).unwrap_or_default()
        );
    }
    // Pairs with a coefficient in them; those among nuisance parameters only (an
    // initial velocity against a control offset, say) are counted, not listed.
    let is_coef = |label: &str| r.coefficients().any(|p| p.label == label);
    let (mine, nuisance): (Vec<_>, Vec<_>) = r.high_correlations.iter().partition(|(a, b, _)| is_coef(a) || is_coef(b));
    if !mine.is_empty() || !nuisance.is_empty() {
        println!();
        println!("  correlations above {} involving coefficients:", r.correlation_limit);
        for (a, b, rho) in &mine {
            println!("    {a} ~ {b}: {rho:+.3}");
        }
        if mine.is_empty() {
            println!("    none");
        }
        if !nuisance.is_empty() {
            println!("    (and {} among nuisance parameters only: see --json)", nuisance.len());
        }
    }
    for (label, dirs) in [("before the fit", &r.directions_before), ("after the fit", &r.directions_after)] {
        println!();
        if dirs.is_empty() {
            println!(
                "  insensitive directions {label}: none (every combination of coefficients pinned to better than {}%)",
                r.insensitivity_limit_percent
            );
            continue;
        }
        println!("  insensitive directions {label} (combinations of coefficients the record cannot pin):");
        for d in dirs {
            let parts: Vec<String> = d.components.iter().take(4).map(|(n, c)| format!("{c:+.2} {n}")).collect();
            let se = if d.std_error_percent.is_finite() {
                format!("{:.0}%", d.std_error_percent)
            } else {
                "unbounded".into()
            };
            println!("    std. error {se}: {}", parts.join(", "));
        }
    }
    if let Some(split) = &r.split {
        println!();
        for line in split.lines(&r.record) {
            println!("  {line}");
        }
    }
    println!();
    println!(
        "  noise (ML): {}",
        r.outputs
            .iter()
            .zip(&r.noise_sigma)
            .map(|(c, s)| format!("{}={}", c.name(), sig(*s)))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!();
    println!("  {:<32} {:>22} {:>22}  Part 60", "maneuver", "primary RMS start/fit", "Theil start/fit");
    for m in &r.maneuvers {
        let primary = uh1h_fit::review::report::primary_channel(m);
        let c = m.channels.iter().find(|c| c.channel == primary).or(m.channels.first());
        let p60 = if m.part60.is_empty() {
            "n/a".to_string()
        } else {
            let pass = m.part60.iter().filter(|c| c.pass).count();
            let before = m.part60_before.iter().filter(|c| c.pass).count();
            format!("{pass}/{} pass (start {before}/{})", m.part60.len(), m.part60_before.len())
        };
        if let Some(c) = c {
            let d = c.channel.display_per_record();
            println!(
                "  {:<32} {:>10.3} / {:<9.3} {:>10.3} / {:<9.3}  {p60}   [{}]",
                m.maneuver.name,
                c.rms_before * d,
                c.rms_after * d,
                c.theil_before,
                c.theil_after,
                c.channel.label()
            );
        }
    }
    if let Some(p) = written {
        println!();
        if r.converged() {
            println!("fitted set written to {}", p.display());
        } else {
            println!("best iterate written, marked not converged, to {}", p.display());
        }
    }
}
