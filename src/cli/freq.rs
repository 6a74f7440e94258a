//! `uh1h-fit freq`: frequency responses of a record's sweeps against the model.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::verbs::ReviewPlace;
use uh1h_fit::verbs::freq::FreqRequest;

use super::common::{RecordArgs, RunFolderArgs, ViewerArgs};

/// Frequency responses of the sweeps in a flight record, CIFER-style
/// (conditioned on the other controls that moved and that the output answers,
/// chosen by their partial coherence; composite of several windows,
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
        let req = FreqRequest {
            file: self.file.clone(),
            read: self.record.request()?,
            coeffs: self.coeffs.clone(),
            weight_lb: self.weight_lb,
            cg_station_in: self.cg_station_in,
            review: ReviewPlace {
                reports_dir: self.folder.reports_dir.clone(),
                run: self.folder.run.clone(),
                save: self.viewer.save.clone(),
                spawn: self.viewer.spawn,
                connect: self.viewer.connect.clone(),
                no_recording: false,
            },
            report: !self.no_report,
            rrd: self.rrd,
        };
        let run = uh1h_fit::verbs::freq::run(&req, &mut |s| eprintln!("{}", s.line()))?;
        if let Some(p) = &run.recording {
            eprintln!("recording: {}", p.display());
        }
        if let Some(p) = &run.report {
            eprintln!("report: {}", p.display());
        }
        let analysis = &run.analysis;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&run.to_json())?);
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
