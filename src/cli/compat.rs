//! `uh1h-fit compat`: the instruments' errors from the record alone.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use uh1h_fit::compat::{self, Compat, Status};
use uh1h_fit::io::write_atomic;
use uh1h_fit::record::export::{streams_in_layout, to_mcap};

use super::common::RecordArgs;

/// Check a flight record's data compatibility: the kinematics tie the measured
/// rates, attitudes, specific forces and air data together, so each channel's
/// bias, scale factor and delay (and the accelerometer's position) can be
/// estimated from the record alone, without the aerodynamic model, each with
/// its bound, where the record makes it identifiable.  A channel whose sign
/// disagrees with the kinematics is an error that names it (exit 2).
#[derive(Debug, Args)]
pub struct CompatCommand {
    /// The record (.mcap or .csv).
    file: PathBuf,
    #[command(flatten)]
    record: RecordArgs,
    /// Print a JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Write the record with its significant corrections applied (biases,
    /// scale factors, delays) to this MCAP file, in the convention's layout,
    /// with a metadata record that says what was corrected.
    #[arg(long, value_name = "CORRECTED.mcap")]
    out: Option<PathBuf>,
}

impl CompatCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        if let Some(out) = &self.out
            && out.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) != Some("mcap".into())
        {
            bail!("--out {}: the corrected record is written as MCAP (a .mcap file)", out.display());
        }
        let record = self.record.read(&self.file)?;
        let c = compat::check(&record)?;
        for e in &c.sign_errors {
            eprintln!("error: {}: {e}", record.source);
        }
        let note = compat::accelerometer_note(&record);
        for w in &c.warnings {
            eprintln!("{}: {}: {w}", if note.as_ref() == Some(w) { "note" } else { "warning" }, record.source);
        }
        let mut written = None;
        if let Some(out) = &self.out
            && c.signs_agree()
        {
            let corrections = c.corrections(true);
            let corrected = compat::apply(&record, &corrections);
            // (a record corrected before says so once: this check's word replaces it)
            let mut metadata: Vec<(String, String)> = corrected
                .metadata
                .to_pairs()
                .into_iter()
                .filter(|(k, _)| k != "compat_corrections" && k != "compat_source")
                .collect();
            metadata.push((
                "compat_corrections".into(),
                if corrections.is_empty() { "none".into() } else { compat::describe_all(&corrections) },
            ));
            metadata.push(("compat_source".into(), record.source.clone()));
            let bytes = to_mcap(&streams_in_layout(&corrected), &metadata, &corrected.markers)?;
            write_atomic(out, &bytes)?;
            written = Some(out.clone());
        }
        if self.json {
            let v = uh1h_fit::verbs::json::CompatRunJson {
                check: c.json(),
                corrected_record: written.as_ref().map(|p| p.display().to_string()),
            };
            println!("{}", serde_json::to_string_pretty(&uh1h_fit::json::value(&v))?);
        } else if c.signs_agree() {
            print_table(&c);
            if let Some(p) = &written {
                println!("corrected record written to {}", p.display());
            }
        }
        Ok(if c.signs_agree() { ExitCode::SUCCESS } else { ExitCode::from(2) })
    }
}

fn print_table(c: &Compat) {
    println!(
        "data compatibility of {}: {} segments, {} iterations{}",
        c.record,
        c.segments,
        c.iterations,
        match c.outcome {
            Some(o) if !o.converged() => format!(" ({})", o.text()),
            _ => String::new(),
        }
    );
    println!("  {:<16} {:<16} {:>24} {:>20} {:>22}", "channel", "topic", "bias (record units)", "scale", "delay (s)");
    // (the unmarked padded as the marked, so that the column stays aligned)
    let cell = |e: compat::Estimate, k: f64, digits: usize| {
        let t = e.cell(k, digits, " *");
        if e.status == Status::Estimated && !e.significant { format!("{t}  ") } else { t }
    };
    for ch in &c.channels {
        println!(
            "  {:<16} {:<16} {:>24} {:>20} {:>22}",
            ch.channel.name(),
            ch.topic,
            cell(ch.bias, ch.channel.record_per_model(), 5),
            cell(ch.scale, 1.0, 4),
            cell(ch.delay, 1.0, 4),
        );
    }
    if let Some(l) = &c.lever {
        let m = uh1h_fit::record::channels::M_PER_FT;
        let axes: Vec<String> =
            ["x", "y", "z"].iter().zip(l.estimate).map(|(a, e)| format!("{a} {}", cell(e, m, 3).trim_end())).collect();
        println!("  accelerometer position, m from the c.g. (body axes): {}", axes.join(", "));
    }
    let corrections = c.corrections(true);
    let pinned = c.channels.iter().filter(|e| e.identifiable()).count();
    if corrections.is_empty() && pinned == 0 {
        println!("  nothing checked: the record pins no channel's errors (too short or too quiet)");
    } else if corrections.is_empty() {
        println!("  no significant correction: the instruments agree with each other where the record pins them");
    } else {
        println!("  significant corrections (*): {}", compat::describe_all(&corrections));
    }
}
