//! `uh1h-fit validate`: a coefficient set flown against a record it was not
//! fitted to.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::review::validate::rms_display;
use uh1h_fit::study::validate::{THEIL_LIMIT, Validation};
use uh1h_fit::verbs::validate::ValidateRequest;

use super::common::{RecordArgs, ReviewArgs};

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
    #[arg(long, value_name = "SET", required_unless_present = "model", conflicts_with = "model")]
    coeffs: Option<PathBuf>,
    /// A model file to validate instead of a coefficient set (a fitted model
    /// file, `fits/models/<NAME>.toml`, at its estimates; docs/models.md):
    /// its parameters held, each maneuver's output biases and initial states
    /// estimated as its fit takes them.
    #[arg(long, value_name = "MODEL.toml")]
    model: Option<PathBuf>,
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
        let req = ValidateRequest {
            file: self.file.clone(),
            read: self.record.request()?,
            coeffs: self.coeffs.clone().or_else(|| self.model.clone()).unwrap_or_default(),
            spec: self.spec.clone(),
            weight_lb: self.weight_lb,
            cg_station_in: self.cg_station_in,
            review: self.review.place(),
            no_compat: self.no_compat,
            model: self.model.is_some(),
        };
        let say = &mut |s: uh1h_fit::verbs::Said| eprintln!("{}", s.line());
        if req.model {
            return self.show(&uh1h_fit::verbs::validate::run_model(&req, say)?);
        }
        self.show(&uh1h_fit::verbs::validate::run(&req, say)?)
    }

    /// The run's table (or JSON), and its exit code: 0 when every maneuver passes.
    fn show<S>(&self, run: &uh1h_fit::verbs::validate::ValidateRun<S>) -> anyhow::Result<ExitCode> {
        if self.json {
            println!("{}", serde_json::to_string_pretty(&run.to_json())?);
        } else {
            print_table(&run.validation);
            println!("report: {}", run.report.display());
            if let Some(p) = &run.recording {
                println!("recording: {}", p.display());
            }
        }
        Ok(if run.passed() { ExitCode::SUCCESS } else { ExitCode::from(1) })
    }
}

fn print_table<S>(v: &Validation<S>) {
    let (pass, of) = v.passed();
    // (a model file's set has no loading)
    let loading = if v.loading.0.is_finite() && v.loading.1.is_finite() {
        format!(" (gross weight {:.0} lb, c.g. station {:.2} in)", v.loading.0, v.loading.1)
    } else {
        String::new()
    };
    println!(
        "validation of {} on {}{loading}: {pass} of {of} maneuvers pass (Theil <= {THEIL_LIMIT}; Part 60 for steps)",
        v.set, v.record
    );
    println!(
        "  {:<32} {:<9} {:<22} {:<8} {:>7} {:>17} {:>7} {:<10} {:<9} verdict",
        "maneuver", "condition", "input", "primary", "Theil", "RMS error", "/noise", "Part 60", "residuals"
    );
    for m in &v.maneuvers {
        if let Some(why) = &m.unflown {
            println!(
                "  {:<32} {:<9} {:<22} FAIL: the set cannot fly it ({why})",
                m.name,
                m.condition.to_string(),
                format!("{} {}", m.axis.name(), m.shape.name()),
            );
            continue;
        }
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
