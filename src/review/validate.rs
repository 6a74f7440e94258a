//! A validation's report: `reports/<run>/report.md`, each maneuver's verdict
//! (its primary output's Theil coefficient, RMS error, Part 60 verdict and
//! residual whiteness) and its plot, the set flown against the flight.

use std::fmt::Write as _;
use std::path::PathBuf;

use super::{ReviewError, RunDir, plot};
use crate::study::validate::{Holdout, ManeuverValidation, THEIL_LIMIT, Validation};

/// The legends of a validation's model traces: the set with its nuisance
/// parameters (initial conditions, biases, control offsets) at their start,
/// and at their estimate.
pub const TRACE_NAMES: [&str; 2] = ["the set, no offsets", "the set"];

/// A maneuver's RMS error in the units engineers plot in (`0.113 deg/s`).
pub fn rms_display(m: &ManeuverValidation) -> String {
    let c = m.primary;
    let unit = c.label().rsplit_once('(').and_then(|(_, u)| u.strip_suffix(')')).unwrap_or(c.unit());
    format!("{:.3} {unit}", m.rms * c.display_per_record())
}

/// The plot file of maneuver `name`.
pub fn plot_name(name: &str) -> String {
    format!("plots/validate-{}.svg", super::plain_of(name))
}

/// The verdicts as Markdown: the summary line, then one row per maneuver.
pub fn summary_markdown<S>(v: &Validation<S>) -> String {
    let mut s = String::new();
    let (pass, of) = v.passed();
    let _ = writeln!(
        s,
        "`{}` flown against `{}` (gross weight {:.0} lb, c.g. station {:.2} in): **{pass} of {of} maneuvers pass** \
         (primary output's Theil coefficient at most {THEIL_LIMIT}, and Part 60 where the maneuver is a step); \
         mean Theil coefficient {:.3}.",
        v.set,
        v.record,
        v.loading.0,
        v.loading.1,
        v.mean_theil()
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| maneuver | condition | input | primary output | Theil | RMS error | RMS / noise | Part 60 | residuals | verdict |"
    );
    let _ = writeln!(s, "|---|---|---|---|---:|---:|---:|---|---|---|");
    for m in &v.maneuvers {
        if let Some(why) = &m.unflown {
            let _ = writeln!(
                s,
                "| {} | {} | {} {} | {} | - | - | - | - | - | **fail**: the set cannot fly it ({}) |",
                m.name,
                m.condition,
                m.axis.name(),
                m.shape.name(),
                m.primary.name(),
                why.replace('|', "/")
            );
            continue;
        }
        let p60 = match m.part60_pass() {
            None => "(no test)".to_string(),
            Some(_) => format!("{}/{} pass", m.part60_passed, m.part60_checks),
        };
        let white = if !m.whiteness.lag1.is_finite() {
            "too short".to_string()
        } else if m.whiteness.white {
            "white".to_string()
        } else {
            format!("colored (lag-1 {:.2})", m.whiteness.lag1)
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} {} | {} | {:.3} | {} | {} | {p60} | {white} | {} |",
            m.name,
            m.condition,
            m.axis.name(),
            m.shape.name(),
            m.primary.name(),
            m.theil,
            rms_display(m),
            if m.rms_over_noise.is_finite() { format!("{:.1}", m.rms_over_noise) } else { "-".into() },
            if m.pass() { "pass" } else { "**fail**" }
        );
    }
    let _ = writeln!(
        s,
        "RMS / noise: the primary output's RMS error over its sensor noise as the record shows it (about 1 where \
         the set explains the flight to the noise)."
    );
    let _ = writeln!(s);
    let colored = v.maneuvers.iter().filter(|m| m.whiteness.lag1.is_finite() && !m.whiteness.white).count();
    if colored * 2 > v.maneuvers.len() {
        let _ = writeln!(
            s,
            "The residuals of {colored} of {} maneuvers stay colored: what the set leaves unexplained is not noise \
             (its coefficients, a response its structure does not have, or turbulence).",
            v.maneuvers.len()
        );
        let _ = writeln!(s);
    }
    s
}

/// The whole report.
pub fn report_markdown<S>(v: &Validation<S>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Validation of {}", v.set);
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Proof of match: the set's coefficients held, each maneuver's initial conditions, control offsets and \
         measurement biases estimated (as the spec names them), and every maneuver of the record judged on the \
         response to its input."
    );
    let _ = writeln!(s);
    for w in &v.warnings {
        let _ = writeln!(s, "> warning: {w}");
        let _ = writeln!(s);
    }
    s.push_str(&summary_markdown(v));
    let _ = writeln!(s, "## Maneuvers");
    let _ = writeln!(s);
    for m in &v.flown.maneuvers {
        let _ = writeln!(s, "![{}]({})", m.maneuver.name, plot_name(&m.maneuver.name));
        let _ = writeln!(s);
    }
    s
}

/// Write `report.md` and its plots into the run folder (each file atomically).
pub fn write_validation_report<S: Sync>(dir: &RunDir, v: &Validation<S>) -> Result<PathBuf, ReviewError> {
    write_holdout_plots(dir, v)?;
    let path = dir.file("report.md");
    let text = report_markdown(v);
    crate::io::write_atomic(&path, text.as_bytes())?;
    super::html::write_page(&dir.path, "report.html", &format!("Validation of {}", v.set), &text)?;
    Ok(path)
}

/// The plot of each maneuver `v` flew (`plots/validate-<maneuver>.svg`).
pub fn write_holdout_plots<S: Sync>(dir: &RunDir, v: &Validation<S>) -> Result<(), ReviewError> {
    use rayon::prelude::*;
    v.flown.maneuvers.par_iter().try_for_each(|m| -> Result<(), ReviewError> {
        let svg = plot::maneuver_svg_as(m, &v.flown.outputs, false, TRACE_NAMES)?;
        crate::io::write_atomic(&dir.file(&plot_name(&m.maneuver.name)), svg.as_bytes())?;
        Ok(())
    })
}

/// A fit's section on its held-out maneuvers: the comparison with the fitted
/// ones, what it says in plain words, the verdicts and the plots.
pub fn holdout_markdown<S>(h: &Holdout<S>) -> String {
    let mut s = String::new();
    let shape = h.shape.name();
    let _ = writeln!(s, "## Held-out maneuvers ({shape})");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "The fit was made without the record's {} {shape} maneuvers; the fitted set is validated on them (its \
         coefficients held, their initial conditions and biases estimated). Mean Theil coefficient of the primary \
         outputs: **{:.3} held out** against {:.3} fitted ({:.1} times); white residuals in {} of {} held-out and \
         {} of {} fitted maneuvers.",
        h.validation.maneuvers.len(),
        h.validation.mean_theil(),
        h.fitted_mean_theil,
        h.ratio(),
        h.validation.maneuvers.iter().filter(|m| m.whiteness.white).count(),
        h.validation.maneuvers.len(),
        h.fitted_white,
        h.fitted
    );
    let _ = writeln!(s);
    let findings = h.findings();
    if findings.is_empty() {
        let _ = writeln!(s, "The fit carries over to the inputs it did not see.");
    }
    for f in findings {
        let _ = writeln!(s, "**{}.**", crate::text::capitalised(&f));
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
    s.push_str(&summary_markdown(&h.validation));
    for m in &h.validation.flown.maneuvers {
        let _ = writeln!(s, "![{} (held out)]({})", m.maneuver.name, plot_name(&m.maneuver.name));
        let _ = writeln!(s);
    }
    s
}
