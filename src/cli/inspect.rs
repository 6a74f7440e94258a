//! `uh1h-fit inspect`: what a flight record holds.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::record::channels::Channel;
use uh1h_fit::record::maneuver::detect_all;

use super::common::{RecordArgs, RunRecordingArgs, stem};

/// Read a flight record (MCAP or CSV), check it, put it on one time base, and print
/// its channels, rates, duration, gaps, metadata, warnings and the maneuvers found.
#[derive(Debug, Args)]
pub struct InspectCommand {
    /// The record (.mcap or .csv).
    file: PathBuf,
    #[command(flatten)]
    record: RecordArgs,
    /// Print a JSON object instead of a report.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    recording: RunRecordingArgs,
}

impl InspectCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let r = self.record.read(&self.file)?;
        let detection = detect_all(&r);
        let maneuvers = detection.maneuvers;
        let warnings: Vec<&String> = r.provenance.warnings.iter().chain(&detection.warnings).collect();
        let sinks = self.recording.sinks("inspect", &stem(&self.file))?;
        if sinks != Default::default() {
            let rec = uh1h_fit::review::recording::Recording::start(
                &format!("inspect {}", self.file.display()),
                &sinks,
                uh1h_fit::review::recording::record_layout(&r, &maneuvers, false),
            )?;
            uh1h_fit::review::recording::log_record(rec.stream(), &r, &maneuvers)?;
            if let Some(p) = rec.finish()? {
                eprintln!("Rerun recording written to {}", p.display());
            }
        }
        if self.json {
            let warnings = warnings.into_iter().cloned().collect();
            let out = uh1h_fit::json::value(&r.inspect_json(&self.file.display().to_string(), &maneuvers, warnings));
            println!("{}", serde_json::to_string_pretty(&out)?);
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "{} ({}, sha256 {})",
            self.file.display(),
            r.provenance.format,
            r.provenance.file_sha256.as_deref().unwrap_or("-")
        );
        println!(
            "  {:.1} s from {:.3} to {:.3} s, {} data run(s), time base {} Hz",
            r.duration_s(),
            r.t_s[0],
            r.t_s[r.len() - 1],
            r.runs.len(),
            1.0 / r.dt_s
        );
        if let Some(utc) = r.start_utc() {
            println!("  stamped from the epoch: starts {utc}; times are seconds of that UTC day");
        }
        println!("  metadata:");
        for (k, v) in r.metadata.to_pairs() {
            println!("    {k} = {v}");
        }
        println!("  channels:");
        for ch in Channel::ALL {
            if let Some(p) = r.provenance.channels.get(&ch) {
                let gaps = if p.gaps.is_empty() { String::new() } else { format!(", {} gap(s)", p.gaps.len()) };
                println!(
                    "    {:<16} {:>8} samples {:>7.1} Hz  from {}{gaps}",
                    ch.name(),
                    p.samples,
                    p.rate_hz,
                    p.source
                );
            }
        }
        if !warnings.is_empty() {
            println!("  warnings:");
            for w in &warnings {
                println!("    {w}");
            }
        }
        println!("  maneuvers ({}):", maneuvers.len());
        println!(
            "    {:<34} {:<12} {:<7} {:<7} {:>10} {:>10} {:>8} {:>6}",
            "name", "axis", "shape", "cond.", "start_s", "end_s", "ampl_in", "hold_s"
        );
        for m in &maneuvers {
            println!(
                "    {:<34} {:<12} {:<7} {:<7} {:>10.3} {:>10.3} {:>+8.3} {:>6.2}",
                m.name,
                m.axis.name(),
                m.shape.name(),
                m.condition,
                m.start_s,
                m.end_s,
                m.amplitude_in,
                m.hold_s
            );
        }
        Ok(ExitCode::SUCCESS)
    }
}
