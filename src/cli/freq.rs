//! `uh1h-fit freq`: frequency responses of a record's sweeps against the model.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::freq::analysis::analyse_record;
use uh1h_fit::io::write_atomic;
use uh1h_fit::review::freq_report::{markdown, plot_name};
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
            let text = markdown(&analysis);
            write_atomic(&report, text.as_bytes())?;
            let title = format!("Frequency responses of {}", analysis.record);
            uh1h_fit::review::html::write_page(&dir.path, "report.html", &title, &text)?;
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
