//! `uh1h-fit fit` (and the bare `uh1h-fit FILE`): fit the model to a flight
//! record.  This file holds the verb's arguments and what every kind of fit
//! shares (the set's name and the guards before it is replaced); [`time`] the
//! time-domain fit (and the fit in both domains), [`frequency`] the
//! frequency-domain one, [`summary`] what a time-domain fit prints.

mod frequency;
mod summary;
mod time;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use uh1h_fit::coeffs::{Coefficients, Provenance};
use uh1h_fit::fit::compat::CompatApplied;
use uh1h_fit::fit::spec::Domain;
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::maneuver::Shape;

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
    /// The model's structure extensions the fit takes, each switched on in the
    /// starting set and its parameters freed: `flapping` (the tip-path plane
    /// through a lag, tau_flap_s), `inflow` (the induced inflow through a lag,
    /// tau_inflow_s), `delay` (an equivalent time delay on each control);
    /// comma-separated.  Replaces the spec's `[structure]`.
    #[arg(long, value_name = "NAME[,NAME]", value_parser = parse_structure)]
    pub structure: Option<Extensions>,
    /// After the fit, find the dynamics the model's structure leaves out: refit
    /// with each structure extension the fit does not take, rank them by the
    /// likelihood-ratio test (p-value, BIC), with --holdout validate each on the
    /// held-out maneuvers, and write the one the data require, if any, to
    /// fits/<NAME>-structure.toml.
    #[arg(long)]
    pub find_structure: bool,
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
    /// Fit the record as recorded, without the data compatibility check that
    /// otherwise runs first (`uh1h-fit compat`: a record whose channel signs
    /// disagree with the kinematics is refused, and the significant scale
    /// factors and delays are corrected; the biases stay the fit's own).
    #[arg(long)]
    pub no_compat: bool,
    /// With `--domain both`: the record that holds the sweeps, read with the same
    /// channel map (default: FILE itself).
    #[arg(long, value_name = "FILE")]
    pub sweeps: Option<PathBuf>,
    /// Cross-validation: fit without the maneuvers of this shape (`step`,
    /// `doublet`, `3211`, `other`), then validate the fitted set on them as
    /// `uh1h-fit validate` does, and report their figures beside the fitted
    /// ones (a held-out error much larger than the fitted one, or residuals
    /// that stay colored, say the model's structure limits the match).
    #[arg(long, value_name = "SHAPE", value_parser = parse_shape)]
    pub holdout: Option<Shape>,
}

/// The structure extensions `--structure` names (one value: a list).
#[derive(Debug, Clone)]
pub struct Extensions(pub Vec<uh1h_fit::coeffs::Extension>);

/// A list of structure extensions as `--structure` takes it.
fn parse_structure(s: &str) -> Result<Extensions, String> {
    uh1h_fit::coeffs::Structure::parse_names(s).map(Extensions)
}

/// A maneuver shape as `--holdout` takes it.
fn parse_shape(s: &str) -> Result<Shape, String> {
    [Shape::Step, Shape::Doublet, Shape::Multistep3211, Shape::Other]
        .into_iter()
        .find(|k| k.name().eq_ignore_ascii_case(s.trim()))
        .ok_or_else(|| format!("`{s}` is not a maneuver shape a time-domain fit takes (step, doublet, 3211, other)"))
}

impl FitCommand {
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
        let (record, compat) = self.checked(self.record.read(&self.file)?)?;
        let mut setup = self.setup.setup(&record)?;
        let domain = self.domain.unwrap_or(setup.spec.options.domain);
        // (the maneuvers held out of the fit, to validate the fitted set on)
        let mut held = Vec::new();
        if let Some(shape) = self.holdout {
            if domain == Domain::Frequency {
                bail!(
                    "--holdout validates a time-domain fit on the maneuvers it leaves out; --domain frequency fits sweeps"
                );
            }
            let all = std::mem::take(&mut setup.detection.maneuvers);
            (held, setup.detection.maneuvers) = all.into_iter().partition(|m| m.shape == shape);
            if held.is_empty() {
                bail!("--holdout {}: {} has no {} maneuver to hold out", shape.name(), record.source, shape.name());
            }
        }
        let name = match &self.name {
            Some(n) => n.clone(),
            // The record's stem, with anything but letters, digits, `-`, `_`, `.` as `_`.
            None => format!("{}-fit", uh1h_fit::review::plain_of(&super::common::stem(&self.file))),
        };
        if !uh1h_fit::review::plain_name(&name) {
            bail!("--name `{name}` must be a plain name (letters, digits, `-`, `_`, `.`)");
        }
        let out = self.fits_dir.join(format!("{name}.toml"));
        self.replaceable(&out)?;
        if self.method.is_some() && domain == Domain::Frequency {
            bail!("--method chooses the time-domain estimator; --domain frequency does not take it");
        }
        if self.sweeps.is_some() && domain != Domain::Both {
            bail!("--sweeps gives the sweeps of a fit in both domains; it needs --domain both");
        }
        if self.find_schedule && domain != Domain::Time {
            bail!("--find-schedule searches a time-domain fit; it does not combine with --domain {}", domain.name());
        }
        if self.find_structure && domain != Domain::Time {
            bail!("--find-structure searches a time-domain fit; it does not combine with --domain {}", domain.name());
        }
        if let Some(Extensions(list)) = &self.structure {
            setup.spec = setup.spec.with_structure(list);
        }
        // (a fit with nothing to fit says only that, before the check's notes)
        if domain != Domain::Frequency && uh1h_fit::fit::select(&setup.detection.maneuvers, &setup.spec).is_empty() {
            return Err(uh1h_fit::fit::FitError::NoManeuvers { record: record.source.clone() }.into());
        }
        Self::say_compat(&record, compat.as_ref());
        match domain {
            Domain::Frequency => frequency::run(self, &record, &setup, &name, &out, compat),
            Domain::Time | Domain::Both => time::run(self, &record, setup, domain, &name, &out, compat, held),
        }
    }

    /// `record` after the data compatibility check (unless `--no-compat`):
    /// [`super::common::compat_checked`].
    fn checked(&self, record: FlightRecord) -> anyhow::Result<(FlightRecord, Option<CompatApplied>)> {
        super::common::compat_checked(record, self.no_compat, "the fit")
    }

    /// [`super::common::say_compat`].
    fn say_compat(record: &FlightRecord, compat: Option<&CompatApplied>) {
        super::common::say_compat(record, compat)
    }

    /// An accepted set is signed off: a new fit does not replace it unasked.
    fn replaceable(&self, out: &Path) -> anyhow::Result<()> {
        if !self.dry_run
            && !self.force
            && let Ok(existing) = Coefficients::load(out)
            && existing.extra("acceptance").is_some()
        {
            bail!("{} is an accepted set; fit under another --name, or give --force to replace it", out.display());
        }
        Ok(())
    }
}

/// A fit that did not converge replaces a converged one only with a warning:
/// its best iterate is written, marked so.
fn warn_if_replacing_converged(out: &Path, converged: bool) {
    if !converged && Coefficients::load(out).is_ok_and(|existing| Provenance::converged_fit(&existing)) {
        eprintln!(
            "warning: {} held a converged fit; it is replaced by this fit's best iterate, marked not converged",
            out.display()
        );
    }
}
