//! Arguments shared by several subcommands.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::dynamics::trim::TrimRequest;
use uh1h_fit::model::Uh1h;

/// The coefficient set and the aircraft's loading.
#[derive(Debug, Args, Clone)]
pub struct ModelArgs {
    /// Coefficient set (TOML); default: the report's baseline, fits/tm73254-baseline.toml.
    #[arg(long, value_name = "FILE")]
    pub coeffs: Option<PathBuf>,
    /// Gross weight, lb (default: the set's mass.weight).
    #[arg(long, value_name = "W")]
    pub weight_lb: Option<f64>,
    /// Longitudinal c.g. station, in (default: the set's, 139.74 in for the baseline).
    #[arg(long, value_name = "STA")]
    pub cg_station_in: Option<f64>,
    /// Density altitude, ft: rescales the density-proportional constants (default 0).
    #[arg(long, value_name = "FT", default_value_t = 0.0)]
    pub density_altitude_ft: f64,
}

impl ModelArgs {
    /// The library's choice of set and loading.
    pub fn choice(&self) -> uh1h_fit::verbs::simulate::ModelChoice {
        uh1h_fit::verbs::simulate::ModelChoice {
            coeffs: self.coeffs.clone(),
            weight_lb: self.weight_lb,
            cg_station_in: self.cg_station_in,
            density_altitude_ft: self.density_altitude_ft,
        }
    }

    /// The coefficient set with the loading applied.
    pub fn coefficients(&self) -> anyhow::Result<Coefficients> {
        self.choice().coefficients().context("the coefficient set")
    }

    /// The model of set `c` at the condition of `request` (a scheduled set takes
    /// its values at the request's airspeed).
    pub fn model(&self, c: &Coefficients, request: &TrimRequest) -> anyhow::Result<Uh1h> {
        self.choice().model(c, request).with_context(|| format!("building the model from {}", c.origin()))
    }
}

/// The flight condition to trim at.
#[derive(Debug, Args, Clone)]
pub struct ConditionArgs {
    /// Flight condition: `hover`, or level flight at an airspeed such as `60kt` (or `60`).
    #[arg(long, value_name = "COND", default_value = "hover")]
    pub condition: String,
    /// Rate of climb, ft/min.
    #[arg(long, value_name = "FPM", default_value_t = 0.0)]
    pub climb_fpm: f64,
    /// Sideslip angle, deg (+ wind from the right); forward flight only.
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub sideslip_deg: f64,
    /// Hub height above the ground, ft (in ground effect); default: out of ground effect.
    #[arg(long, value_name = "FT")]
    pub hub_height_ft: Option<f64>,
}

impl ConditionArgs {
    /// The library's condition.
    pub fn choice(&self) -> uh1h_fit::verbs::simulate::ConditionChoice {
        uh1h_fit::verbs::simulate::ConditionChoice {
            condition: self.condition.clone(),
            climb_fpm: self.climb_fpm,
            sideslip_deg: self.sideslip_deg,
            hub_height_ft: self.hub_height_ft,
        }
    }

    pub fn request(&self) -> anyhow::Result<TrimRequest> {
        Ok(self.choice().request()?)
    }
}

/// How to read a flight record.
#[derive(Debug, Args, Clone)]
pub struct RecordArgs {
    /// Channel map (TOML) for records that do not follow the convention (ROS 2 bags, DAQ exports).
    #[arg(long, value_name = "MAP")]
    pub map: Option<PathBuf>,
    /// Rate of the uniform time base the record is resampled to, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub rate_hz: f64,
    /// Read a truncated MCAP up to the cut instead of failing.
    #[arg(long)]
    pub salvage: bool,
}

impl RecordArgs {
    /// The library's read request.
    pub fn request(&self) -> anyhow::Result<uh1h_fit::verbs::ReadRequest> {
        Ok(uh1h_fit::verbs::ReadRequest::new(self.map.clone(), self.rate_hz, self.salvage)?)
    }

    pub fn read(&self, path: &std::path::Path) -> anyhow::Result<uh1h_fit::record::FlightRecord> {
        Ok(self.request()?.read(path)?)
    }
}

/// A Rerun recording's destinations, after rerun's own flags.
#[derive(Debug, Args, Clone, Default)]
pub struct ViewerArgs {
    /// Save the Rerun recording to this .rrd file.
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
    /// Spawn a Rerun viewer (the `rerun` executable, 0.36.3) and stream the recording to it.
    #[arg(long)]
    pub spawn: bool,
    /// Stream the recording to a running Rerun viewer (default rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub connect: Option<String>,
}

impl ViewerArgs {
    /// The sinks, saving to `default_save` when no --save is given (None: no file).
    pub fn sinks(&self, default_save: Option<PathBuf>) -> uh1h_fit::review::recording::Sinks {
        uh1h_fit::review::recording::Sinks {
            save: self.save.clone().or(default_save),
            spawn: self.spawn,
            connect: self.connect.clone(),
        }
    }
}

/// A recording of a simulation or an inspection: rerun's flags, plus `--rrd` to
/// save it to the run folder `reports/<run>/<kind>.rrd`.
#[derive(Debug, Args, Clone)]
pub struct RunRecordingArgs {
    /// Save a Rerun recording to reports/<RUN>/<command>.rrd (--save FILE for another path).
    #[arg(long)]
    pub rrd: bool,
    #[command(flatten)]
    pub folder: RunFolderArgs,
    #[command(flatten)]
    pub viewer: ViewerArgs,
}

/// The run folder `reports/<run>/` a command writes its review into.
#[derive(Debug, Args, Clone)]
pub struct RunFolderArgs {
    /// Folder of the run folders.
    #[arg(long, value_name = "DIR", default_value = "reports")]
    pub reports_dir: PathBuf,
    /// Name of the run folder, reports/<RUN>/ (default: the fitted set's name, or the file's stem).
    #[arg(long, value_name = "RUN")]
    pub run: Option<String>,
}

impl Default for RunFolderArgs {
    fn default() -> Self {
        Self { reports_dir: PathBuf::from("reports"), run: None }
    }
}

impl RunFolderArgs {
    pub fn dir(&self, default_run: &str) -> anyhow::Result<uh1h_fit::review::RunDir> {
        Ok(uh1h_fit::review::RunDir::new(&self.reports_dir, self.run.as_deref().unwrap_or(default_run))?)
    }
}

impl RunRecordingArgs {
    /// The sinks: `kind` names the file, `default_run` the run folder.
    pub fn sinks(&self, kind: &str, default_run: &str) -> anyhow::Result<uh1h_fit::review::recording::Sinks> {
        let default_save =
            if self.rrd { Some(self.folder.dir(default_run)?.file(&format!("{kind}.rrd"))) } else { None };
        Ok(self.viewer.sinks(default_save))
    }
}

pub use uh1h_fit::verbs::stem;

/// Where a fit's review goes: `reports/<run>/` (report, plots, `fit.rrd`).
#[derive(Debug, Args, Clone)]
pub struct ReviewArgs {
    #[command(flatten)]
    pub folder: RunFolderArgs,
    /// (--save: instead of reports/<RUN>/fit.rrd.)
    #[command(flatten)]
    pub viewer: ViewerArgs,
    /// Write no Rerun recording file.
    #[arg(long)]
    pub no_recording: bool,
}

impl ReviewArgs {
    /// The library's review place.
    pub fn place(&self) -> uh1h_fit::verbs::ReviewPlace {
        uh1h_fit::verbs::ReviewPlace {
            reports_dir: self.folder.reports_dir.clone(),
            run: self.folder.run.clone(),
            save: self.viewer.save.clone(),
            spawn: self.viewer.spawn,
            connect: self.viewer.connect.clone(),
            no_recording: self.no_recording,
        }
    }

    pub fn run_dir(&self, default_run: &str) -> anyhow::Result<uh1h_fit::review::RunDir> {
        Ok(self.place().run_dir(default_run)?)
    }

    /// The recording's sinks; `write_files` false keeps everything off the disk.
    pub fn sinks(
        &self,
        dir: &uh1h_fit::review::RunDir,
        kind: &str,
        write_files: bool,
    ) -> uh1h_fit::review::recording::Sinks {
        self.place().sinks(dir, kind, write_files)
    }
}

/// What a fit of a record starts from: its spec, its starting set, the loading.
#[derive(Debug, Args, Clone)]
pub struct SetupArgs {
    /// Fit specification (TOML); default: fits/specs/default.toml.
    #[arg(long, value_name = "SPEC")]
    pub spec: Option<PathBuf>,
    /// Starting coefficient set; default: the report's baseline.
    #[arg(long, value_name = "FILE")]
    pub coeffs: Option<PathBuf>,
    /// Gross weight, lb (default: the record's metadata, else the set's).
    #[arg(long, value_name = "W")]
    pub weight_lb: Option<f64>,
    /// c.g. station, in (default: the record's metadata, else the set's).
    #[arg(long, value_name = "STA")]
    pub cg_station_in: Option<f64>,
}

impl SetupArgs {
    /// The fit's setup for `record`, warnings of the maneuver detection printed.
    pub fn setup(&self, record: &uh1h_fit::record::FlightRecord) -> anyhow::Result<uh1h_fit::fit::Setup> {
        let setup = uh1h_fit::fit::setup(
            record,
            self.spec.as_deref(),
            self.coeffs.as_deref(),
            self.weight_lb,
            self.cg_station_in,
        )?;
        for w in &setup.detection.warnings {
            eprintln!("warning: {w}");
        }
        Ok(setup)
    }
}
