//! `uh1h-fit fit` (and the bare `uh1h-fit FILE`): fit the model to a flight
//! record.  This file holds the verb's arguments and what every kind of fit
//! shares (the set's name and the guards before it is replaced); [`time`] the
//! time-domain fit (and the fit in both domains), [`frequency`] the
//! frequency-domain one, [`summary`] what a time-domain fit prints.

mod frequency;
mod summary;
mod time;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::lsq::observe::{FitObserver, Log, Progress};
use uh1h_fit::record::maneuver::Shape;
use uh1h_fit::verbs::Said;
use uh1h_fit::verbs::fit::{FitRequest, Fitted};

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
    /// After the fit, find the coefficient that must change with speed: try each
    /// free coefficient scheduled on airspeed in turn (and each structure switch
    /// freed), screened by the score test at the fit, refit those it does not
    /// rule out, rank them by the likelihood-ratio test (p-value, BIC), and write
    /// the one the data require, if any, to fits/<NAME>-scheduled.toml (a
    /// structure switch: fits/<NAME>-switched.toml).
    #[arg(long)]
    pub find_schedule: bool,
    /// With --find-schedule: refit every candidate, the score test's screening
    /// only reported beside (slower; the same verdict).
    #[arg(long, requires = "find_schedule")]
    pub refit_all: bool,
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
    /// `input-noise`): `input-noise` is output error whose bounds take in the
    /// measured controls' noise; `output-error` takes the controls as exact;
    /// `filter-error` corrects the model's prediction at every sample with a
    /// steady-state Kalman gain and estimates the turbulence's intensity per
    /// condition, for flight in turbulence.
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
    /// Fit a model you write instead of the TM-73254 UH-1H: a model file
    /// (TOML: a linear derivative model in state space, or a transfer
    /// function with an equivalent delay; docs/models.md) whose inputs and
    /// outputs are record channels, identified by the same estimators; the
    /// fitted model file is written to fits/models/<NAME>.toml (default NAME:
    /// <record>-<model name>).
    #[arg(long, value_name = "MODEL.toml")]
    pub model: Option<PathBuf>,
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

    /// The library's request for this fit.
    pub fn request(&self) -> anyhow::Result<FitRequest> {
        Ok(FitRequest {
            file: self.file.clone(),
            read: self.record.request()?,
            spec: self.setup.spec.clone(),
            coeffs: self.setup.coeffs.clone(),
            weight_lb: self.setup.weight_lb,
            cg_station_in: self.setup.cg_station_in,
            name: self.name.clone(),
            fits_dir: self.fits_dir.clone(),
            review: self.review.place(),
            write: !self.dry_run,
            force: self.force,
            domain: self.domain,
            method: self.method,
            no_compat: self.no_compat,
            structure: self.structure.as_ref().map(|Extensions(l)| l.clone()),
            sweeps: self.sweeps.clone(),
            holdout: self.holdout,
            find_schedule: self.find_schedule,
            refit_all: self.refit_all,
            find_structure: self.find_structure,
            model: self.model.clone(),
        })
    }

    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let req = self.request()?;
        let (json, verbose) = (self.json, self.verbose);
        // (the bar and the log watch a time-domain fit's iterations)
        let observers = |spec: &uh1h_fit::fit::FitSpec| {
            let mut o: Vec<Box<dyn FitObserver>> =
                vec![Box::new(Progress::new(spec.options.max_iterations, !json && !verbose))];
            if verbose {
                o.push(Box::new(Log));
            }
            o
        };
        let run = uh1h_fit::verbs::fit::run(&req, &observers, &mut |said| match said {
            Said::Progress(_) if json => {}
            said => eprintln!("{}", said.line()),
        })?;
        if run.replaced_converged {
            eprintln!(
                "warning: {} held a converged fit; it is replaced by this fit's best iterate, marked not converged",
                run.out.display()
            );
        }
        if self.json {
            println!("{}", serde_json::to_string_pretty(&run.to_json())?);
            return Ok(ExitCode::SUCCESS);
        }
        match &run.fitted {
            Fitted::Time(t) => time::print(&run, t),
            Fitted::Frequency(f) => frequency::print(&run, f),
            Fitted::Model(m) => time::print_model(&run, m),
        }
        Ok(ExitCode::SUCCESS)
    }
}
