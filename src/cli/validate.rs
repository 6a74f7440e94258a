//! `uh1h-fit validate`: a coefficient set flown against a record it was not
//! fitted to.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::coeffs::{Coefficients, Provenance};
use uh1h_fit::fit::spec::FitSpec;
use uh1h_fit::fit::validate::{THEIL_LIMIT, Validation, set_at_loading, validate};
use uh1h_fit::review::recording::{Recording, VALIDATION_WORDS, fit_layout_as, log_fit_as};
use uh1h_fit::review::validate::{TRACE_NAMES, rms_display, summary_markdown, write_validation_report};

use super::common::{RecordArgs, ReviewArgs, compat_checked, say_compat, stem};

/// Fly a coefficient set against a record it was not fitted to (proof of match):
/// the set's coefficients held, each maneuver's initial conditions, control
/// offsets and biases estimated, and every maneuver judged on the response to
/// its input (the Theil coefficient and RMS error of its primary output, its
/// Part 60 verdict where it is a step, the whiteness of its residuals).  Writes
/// reports/<RUN>/report.md with a plot per maneuver and validate.rrd.  Exit 0
/// when every maneuver passes, 1 when one does not.
#[derive(Debug, Args)]
pub struct ValidateCommand {
    /// The flight record (.mcap or .csv).
    file: PathBuf,
    /// The coefficient set to validate (a fitted set is moved from the loading
    /// its fit started at to the record's).
    #[arg(long, value_name = "SET")]
    coeffs: PathBuf,
    /// Fit specification whose outputs, weights, biases and initial conditions
    /// the flight uses (default: the spec the set was fitted with, else
    /// fits/specs/default.toml); its free coefficients are held.
    #[arg(long, value_name = "SPEC")]
    spec: Option<PathBuf>,
    /// Gross weight, lb (default: the record's metadata, else the set's).
    #[arg(long, value_name = "W")]
    weight_lb: Option<f64>,
    /// c.g. station, in (default: the record's metadata, else the set's).
    #[arg(long, value_name = "STA")]
    cg_station_in: Option<f64>,
    #[command(flatten)]
    record: RecordArgs,
    #[command(flatten)]
    review: ReviewArgs,
    /// Take the record as recorded, without the data compatibility check that
    /// otherwise runs first (as the fit's).
    #[arg(long)]
    no_compat: bool,
    /// Print the machine-readable result (JSON) instead of the table.
    #[arg(long)]
    json: bool,
}

impl ValidateCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let set = Coefficients::load(&self.coeffs)?;
        let spec = match &self.spec {
            Some(p) => FitSpec::load(p)?,
            None => match Provenance::of(&set).transpose()?.and_then(|p| p.spec_text.map(|t| (p.spec, t))) {
                Some((origin, text)) => {
                    FitSpec::from_toml_str(&text, &format!("{origin} (as kept in {})", self.coeffs.display()))?
                }
                None => FitSpec::default_spec()?,
            },
        };
        let (record, compat) = compat_checked(self.record.read(&self.file)?, self.no_compat, "the validation")?;
        let set = set_at_loading(&set, &record, self.weight_lb, self.cg_station_in)?;
        let detection = uh1h_fit::record::maneuver::detect_all(&record);
        for w in &detection.warnings {
            eprintln!("warning: {w}");
        }
        let vspec = uh1h_fit::fit::validate::validation_spec(&spec);
        if uh1h_fit::fit::select(&detection.maneuvers, &vspec).is_empty() {
            return Err(uh1h_fit::fit::FitError::NoManeuvers { record: record.source.clone() }.into());
        }
        say_compat(&record, compat.as_ref());
        let run = format!("{}-validate-{}", stem(&self.file), stem(&self.coeffs));
        let run_dir = self.review.run_dir(&uh1h_fit::review::plain_of(&run))?;
        let sinks = self.review.sinks(&run_dir, "validate", true);
        let recording = if sinks == Default::default() {
            None
        } else {
            let outputs: Vec<_> = vspec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
            let windows = uh1h_fit::fit::windows(&record, &detection.maneuvers, &vspec);
            let layout = fit_layout_as(&outputs, &windows, &VALIDATION_WORDS);
            Some(Recording::start(&format!("validate {run}"), &sinks, layout)?)
        };
        let v = validate(&record, &detection.maneuvers, &set, &spec, Vec::new())?;
        for w in &v.warnings {
            eprintln!("warning: {}: {w}", record.source);
        }
        let report = write_validation_report(&run_dir, &v)?;
        let rrd = match recording {
            Some(rec) => {
                let names = [TRACE_NAMES[0], TRACE_NAMES[1], "residual"];
                log_fit_as(rec.stream(), &v.flown, names, Some(summary_markdown(&v)))?;
                rec.finish()?
            }
            None => None,
        };
        if self.json {
            let mut j = v.to_json();
            j["report"] = serde_json::json!(report.display().to_string());
            j["recording"] = serde_json::json!(rrd.as_ref().map(|p| p.display().to_string()));
            println!("{}", serde_json::to_string_pretty(&j)?);
        } else {
            print_table(&v);
            println!("report: {}", report.display());
            if let Some(p) = &rrd {
                println!("recording: {}", p.display());
            }
        }
        let (pass, of) = v.passed();
        Ok(if pass == of { ExitCode::SUCCESS } else { ExitCode::from(1) })
    }
}

fn print_table(v: &Validation) {
    let (pass, of) = v.passed();
    println!(
        "validation of {} on {} (gross weight {:.0} lb, c.g. station {:.2} in): {pass} of {of} maneuvers pass \
         (Theil <= {THEIL_LIMIT}; Part 60 for steps)",
        v.set, v.record, v.loading.0, v.loading.1
    );
    println!(
        "  {:<32} {:<9} {:<22} {:<8} {:>7} {:>17} {:>7} {:<10} {:<9} verdict",
        "maneuver", "condition", "input", "primary", "Theil", "RMS error", "/noise", "Part 60", "residuals"
    );
    for m in &v.maneuvers {
        let p60 = match m.part60_pass() {
            None => "-".to_string(),
            Some(_) => format!("{}/{}", m.part60_passed, m.part60_checks),
        };
        println!(
            "  {:<32} {:<9} {:<22} {:<8} {:>7.3} {:>17} {:>7} {:<10} {:<9} {}",
            m.name,
            m.condition.to_string(),
            format!("{} {}", m.axis.name(), m.shape.name()),
            m.primary.name(),
            m.theil,
            rms_display(m),
            if m.rms_over_noise.is_finite() { format!("{:.1}", m.rms_over_noise) } else { "-".into() },
            p60,
            if m.whiteness.white { "white" } else { "colored" },
            if m.pass() { "pass" } else { "FAIL" }
        );
    }
}
