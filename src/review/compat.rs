//! The data compatibility check in a fit's report: what the check estimated
//! for each channel, what the fit applied, and one figure per corrected scale
//! factor or delay ([`super::plot::compat_svg`]).

use std::fmt::Write as _;

use super::ReviewError;
use crate::compat::{CompatApplied, Estimate, LeverSource, Trace, describe_all};
use crate::record::channels::M_PER_FT;

/// The figure of a correction's trace, relative to the run folder.
pub fn plot_name(t: &Trace) -> String {
    let what = match t.correction {
        crate::compat::Correction::Scale { .. } => "scale",
        crate::compat::Correction::Delay { .. } => "delay",
        crate::compat::Correction::Bias { .. } => "bias",
    };
    format!("plots/compat-{}-{what}.svg", t.correction.channel().name())
}

/// One estimate as a table cell (record units by `k`).
fn cell(e: Estimate, k: f64, digits: usize) -> String {
    e.cell(k, digits, " **(significant)**")
}

/// The report's section on the check.
pub fn compat_markdown(c: &CompatApplied) -> String {
    let mut s = String::new();
    let check = &c.check;
    let _ = writeln!(s, "## Data compatibility");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Before the fit the record's channels were checked against each other by the kinematics alone (`uh1h-fit \
         compat`: the attitudes, airspeed, climb rate and height reconstructed from the measured rates and specific \
         forces over {} segments, {} iterations), each channel's bias, scale factor and delay estimated where the \
         record pins it.  A correction is significant beyond {} standard errors and beyond what would matter; the \
         fit applies the significant scale factors and delays and estimates the biases itself.",
        check.segments,
        check.iterations,
        crate::compat::SIGNIFICANT_Z
    );
    let _ = writeln!(s);
    if c.applied.is_empty() {
        let _ = writeln!(s, "**Applied: nothing**: no scale factor or delay is significant.");
    } else {
        let _ = writeln!(s, "**Applied to the record before the fit:** {}.", describe_all(&c.applied));
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "| channel | topic | bias | scale | delay (s) |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|");
    for ch in &check.channels {
        let _ = writeln!(
            s,
            "| {} | `{}` | {} | {} | {} |",
            ch.channel.name(),
            ch.topic,
            cell(ch.bias, ch.channel.record_per_model(), 5),
            cell(ch.scale, 1.0, 4),
            cell(ch.delay, 1.0, 4)
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Biases in the channel's record unit; ± one standard error (the larger of the Cramér-Rao bound and the colored-residual one)."
    );
    if let Some(l) = &check.lever {
        let _ = writeln!(s);
        let axes: Vec<String> =
            ["x", "y", "z"].iter().zip(l.estimate).map(|(a, e)| format!("{a} {}", cell(e, M_PER_FT, 3))).collect();
        let _ = writeln!(
            s,
            "Accelerometer position from the c.g., body axes (m): {} ({}).",
            axes.join(", "),
            match l.source {
                LeverSource::Metadata => "started from the record's metadata",
                LeverSource::AssumedAtCg => "the record's metadata gives none: started at the c.g.",
            }
        );
    }
    for w in &check.warnings {
        let _ = writeln!(s);
        let _ = writeln!(s, "Warning: {w}");
    }
    if !check.traces.is_empty() {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "Each significant correction on the segment where it shows most: the output it shows in as measured \
             (gray), as the kinematics reconstruct it from the record as it came (orange, dashed) and with the \
             estimated errors (blue)."
        );
        for t in &check.traces {
            let _ = writeln!(s);
            let _ = writeln!(s, "![{}]({})", t.correction.describe(), plot_name(t));
        }
    }
    let _ = writeln!(s);
    s
}

/// Write the figure of each of the check's traces into the run folder.
pub fn write_compat_plots(dir: &super::RunDir, c: &CompatApplied) -> Result<(), ReviewError> {
    for t in &c.check.traces {
        let svg = super::plot::compat_svg(t)?;
        crate::io::write_atomic(&dir.file(&plot_name(t)), svg.as_bytes())?;
    }
    Ok(())
}
