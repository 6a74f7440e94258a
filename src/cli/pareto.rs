//! `uh1h-fit pareto`: the hover / forward-flight trade-off front.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use clap::Args;
use uh1h_fit::review::recording::{Recording, front_layout, log_front};
use uh1h_fit::review::report::{front_markdown, write_front_report};
use uh1h_fit::study::pareto::{Front, front};
use uh1h_fit::text::sig;

use super::common::{RecordArgs, ReviewArgs, SetupArgs};

/// The trade-off front between hover and forward flight: each condition's price of one model.
///
/// Fit each condition alone, then the spec's free coefficients with the two conditions' costs
/// weighted from all-forward to all-hover (with ε-constraint points where the
/// front is not convex), and report each point's price of one model per
/// condition, coefficients and Part 60 verdicts (reports/<run>/pareto.md,
/// pareto.svg, pareto.rrd).
#[derive(Debug, Args, Clone)]
pub struct ParetoCommand {
    /// The flight record (.mcap or .csv).
    pub file: PathBuf,
    /// Points of the weight sweep (3 or more), ε-constraint points besides.
    #[arg(long, value_name = "N", default_value_t = 9)]
    pub points: usize,
    #[command(flatten)]
    pub setup: SetupArgs,
    #[command(flatten)]
    pub record: RecordArgs,
    #[command(flatten)]
    pub review: ReviewArgs,
    /// Take the record as recorded: no data compatibility check (by default the
    /// instruments' scale factors and delays are checked and corrected first, as
    /// `fit` does, so that the front is that of the data the fit fits).
    #[arg(long)]
    pub no_compat: bool,
    /// Write nothing: no report or recording file.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the front as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl ParetoCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        if !(3..=101).contains(&self.points) {
            bail!("--points {} must be in 3..=101", self.points);
        }
        let record = self.record.read(&self.file)?;
        // A front needs both conditions: said before the record's compatibility
        // is checked (a check that refuses the record would hide it).
        let raw = self.setup.setup(&record)?;
        uh1h_fit::study::pareto::forward_conditions(&record, &raw.detection.maneuvers, &raw.spec)?;
        let (record, compat) = uh1h_fit::verbs::compat_checked(record, self.no_compat, "the trade-off front")?;
        let setup =
            if compat.as_ref().is_some_and(|c| !c.applied.is_empty()) { self.setup.setup(&record)? } else { raw };
        let stem = super::common::stem(&self.file);
        let run_dir = self.review.run_dir(&format!("{stem}-pareto"))?;
        let quiet = self.json;
        uh1h_fit::verbs::say_compat(&record, compat.as_ref(), &mut |said| eprintln!("{}", said.line()));
        let model = uh1h_fit::tm73254::Tm73254::for_record(&record);
        let f = front(&record, &setup.detection.maneuvers, &model, &setup.base, &setup.spec, self.points, |what| {
            if !quiet {
                eprintln!("  front: {what}");
            }
        })?;
        uh1h_fit::interrupt::check()?;
        let record_name = self.file.display().to_string();
        let mut report = None;
        let mut rrd = None;
        let compat_line = compat.as_ref().map(|c| c.line());
        if !self.dry_run {
            report = Some(write_front_report(&run_dir, &f, &record_name, compat_line.as_deref())?);
        }
        let sinks = self.review.sinks(&run_dir, "pareto", !self.dry_run);
        if sinks != Default::default() {
            let names: Vec<String> =
                f.points.first().map(|p| p.coefficients.iter().map(|c| c.0.clone()).collect()).unwrap_or_default();
            let rec = Recording::start(&format!("pareto {stem}"), &sinks, front_layout(&names))?;
            // The report's text without its plot (an image file the viewer cannot see).
            let text: String = front_markdown(&f, &record_name, compat_line.as_deref())
                .lines()
                .filter(|l| !l.starts_with("!["))
                .map(|l| format!("{l}\n"))
                .collect();
            log_front(rec.stream(), &f, &text)?;
            rrd = rec.finish()?;
        }
        if self.json {
            let v = uh1h_fit::verbs::json::ParetoRunJson {
                front: f.json(),
                compat: compat.as_ref().map(|c| c.json()),
                report: report.as_ref().map(|p| p.display().to_string()),
                recording: rrd.as_ref().map(|p| p.display().to_string()),
            };
            println!("{}", serde_json::to_string_pretty(&uh1h_fit::json::value(&v))?);
        } else {
            if let Some(c) = &compat_line {
                println!("{c}");
            }
            print_front(&f);
            if let Some(p) = &report {
                println!("report written to {}", p.display());
            }
            if let Some(p) = &rrd {
                println!("Rerun recording written to {} (open it with `rerun {}`)", p.display(), p.display());
            }
        }
        Ok(ExitCode::SUCCESS)
    }
}

fn print_front(f: &Front) {
    let fwd = &f.forward_name;
    println!("trade-off front, hover against {fwd}: price of one model per condition (1 = the condition fitted alone)");
    println!(
        "  {:>5} {:>22} {:>12} {:>12} {:>10} {:>10}  converged",
        "point",
        "w (hover)",
        "hover",
        fwd,
        "P60 hover",
        format!("P60 {fwd}")
    );
    for (k, p) in f.points.iter().enumerate() {
        let w = match p.epsilon {
            Some(e) => format!("ε: {fwd} ≤ {e:.3}"),
            None => format!("{:.3}", p.weight_hover),
        };
        let price = |v: f64| if v.is_finite() { format!("{v:.4}") } else { "cannot fly".to_string() };
        let checks = |(pass, of): (usize, usize)| if of > 0 { format!("{pass}/{of}") } else { "-".to_string() };
        println!(
            "  {:>5} {:>22} {:>12} {:>12} {:>10} {:>10}  {}{}",
            k,
            w,
            price(p.price_hover),
            price(p.price_forward),
            checks(p.part60_hover),
            checks(p.part60_forward),
            if p.converged { "yes" } else { p.termination },
            if k == f.knee {
                "  (knee)"
            } else if p.unflown.is_some() {
                ""
            } else if p.dominated {
                "  (dominated: another point is as good for both)"
            } else {
                ""
            }
        );
    }
    for (k, p) in f.points.iter().enumerate() {
        if let (Some(why), Some(c)) = (&p.unflown, p.unflown_condition(fwd)) {
            println!("  point {k}: its coefficients cannot fly the {c} maneuvers ({why})");
        }
    }
    let contested = f.contested();
    if contested.is_empty() {
        println!("  no coefficient moves along the front by more than three standard errors");
    } else {
        println!("  coefficients the conditions fight over (move along the front, in standard errors):");
        for (l, z) in contested {
            let vals: Vec<String> =
                f.points.iter().filter_map(|p| p.coefficients.iter().find(|c| c.0 == l).map(|c| sig(c.1))).collect();
            println!("    {l:<30} {z:>8.0}   {}", vals.join(" "));
        }
    }
}
