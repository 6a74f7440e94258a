//! `uh1h-fit accept`: sign off a reviewed coefficient set.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use uh1h_fit::acceptance::{AcceptOptions, Kind, Tolerances, accept};

/// Accept a reviewed coefficient set: re-fly it against the flight record it was
/// fitted to (or, with --check-values, against the spec's §14 check values) and
/// write its [acceptance] table (metrics, tolerances, model version, record hash)
/// and its golden trace (fits/golden/<name>-<hash>.trace.csv).  Accepting again updates
/// both and lists what changed.
#[derive(Debug, Args)]
pub struct AcceptCommand {
    /// The set to accept (for example fits/sample-flight-fit.toml).
    pub set: PathBuf,
    /// Write the accepted set as <DIR of SET>/<NAME>.toml instead of updating SET.
    #[arg(long = "as", value_name = "NAME")]
    pub as_name: Option<String>,
    /// Accept against the check values of spec §14 (the report's baseline).
    #[arg(long)]
    pub check_values: bool,
    /// Allowed growth of a channel's RMS error, fraction of its accepted value.
    #[arg(long, value_name = "FRACTION", default_value_t = Tolerances::default().rms_relative)]
    pub rms_relative: f64,
    /// Allowed growth of a channel's Theil coefficient.
    #[arg(long, value_name = "DELTA", default_value_t = Tolerances::default().theil_absolute)]
    pub theil_absolute: f64,
    /// Allowed move of a golden-trace sample, fraction of its channel's excursion.
    #[arg(long, value_name = "FRACTION", default_value_t = Tolerances::default().trace_fraction)]
    pub trace_fraction: f64,
    /// Golden trace rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub golden_rate_hz: f64,
    /// With --as: replace the set of that name if there is one.
    #[arg(long)]
    pub force: bool,
}

impl AcceptCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let out = match &self.as_name {
            Some(n) => {
                let stem = n.strip_suffix(".toml").unwrap_or(n);
                if !uh1h_fit::review::plain_name(stem) {
                    bail!("--as `{n}` must be a plain name (letters, digits, `-`, `_`, `.`)");
                }
                self.set.with_file_name(format!("{stem}.toml"))
            }
            None => self.set.clone(),
        };
        if !(self.golden_rate_hz.is_finite() && (0.1..=100.0).contains(&self.golden_rate_hz)) {
            bail!("--golden-rate-hz {} is outside 0.1..100", self.golden_rate_hz);
        }
        let opts = AcceptOptions {
            tolerances: Tolerances {
                rms_relative: self.rms_relative,
                theil_absolute: self.theil_absolute,
                trace_fraction: self.trace_fraction,
            },
            check_values: self.check_values,
            golden_rate_hz: self.golden_rate_hz,
            force: self.force,
        };
        let a = accept(&self.set, &out, &opts)?;
        let acc = &a.acceptance;
        let what = match acc.kind {
            Kind::Record => format!(
                "{} channel metrics over {} maneuvers",
                acc.metrics.values().map(|m| m.rms.len()).sum::<usize>(),
                acc.metrics.len()
            ),
            Kind::CheckValues => format!("{} check values", acc.values.len()),
        };
        println!("accepted {} against {}: {what}, model version {}", a.set.display(), acc.against, acc.model_version);
        println!("golden trace written to {}", a.golden.display());
        if !a.first {
            if a.changes.is_empty() {
                println!("no change from the previous acceptance");
            } else {
                println!("changed from the previous acceptance:");
                for c in &a.changes {
                    println!("  {c}");
                }
            }
        }
        Ok(ExitCode::SUCCESS)
    }
}
