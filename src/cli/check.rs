//! `uh1h-fit check`: do the known-good sets still hold?

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::acceptance::{CheckRow, SetCheck, SetStatus, check, sets_in};

/// Re-trim and re-fly every accepted coefficient set and compare with what it was
/// accepted for: metrics per maneuver and channel, Part 60 verdicts, check values
/// and golden traces.  Exit code 0 only if every set holds; 1 if a set fails its
/// tolerances; 3 if a set cannot be checked (record missing or changed, set
/// unreadable, model version changed).
#[derive(Debug, Args)]
pub struct CheckCommand {
    /// Sets to check (default: every *.toml in --fits-dir).
    pub sets: Vec<PathBuf>,
    /// Folder of the sets checked by default.
    #[arg(long, value_name = "DIR", default_value = "fits")]
    pub fits_dir: PathBuf,
    /// Print every check, not only the failing ones.
    #[arg(long)]
    pub all: bool,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
}

fn num(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else if v.is_infinite() {
        "inf".into()
    } else if v != 0.0 && !(1e-3..1e5).contains(&v.abs()) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn print_rows<'a>(rows: impl Iterator<Item = &'a CheckRow>) {
    println!(
        "  {:<40} {:<7} {:<30} {:>11} {:>11} {:>11}  result",
        "maneuver / value", "channel", "quantity", "accepted", "now", "limit"
    );
    for r in rows {
        println!(
            "  {:<40} {:<7} {:<30} {:>11} {:>11} {:>11}  {}{}",
            r.maneuver,
            r.channel,
            r.quantity,
            num(r.accepted),
            num(r.now),
            num(r.limit),
            if r.pass { "pass" } else { "FAIL" },
            if r.detail.is_empty() { String::new() } else { format!("  ({})", r.detail) }
        );
    }
    println!(
        "  (trace: accepted = the channel's excursion in the golden trace, now = the largest deviation from it, \
         limit = the deviation allowed; part60: 1 pass, 0 fail)"
    );
}

/// One line per maneuver: how close to its tolerances it is.
fn print_summary(c: &SetCheck) {
    let mut names: Vec<&str> = Vec::new();
    for r in &c.rows {
        if !names.contains(&r.maneuver.as_str()) {
            names.push(&r.maneuver);
        }
    }
    println!("  {:<40} {:>7} {:>15}  result", "maneuver / value", "checks", "tolerance used");
    for n in names {
        let rows: Vec<&CheckRow> = c.rows.iter().filter(|r| r.maneuver == n).collect();
        let worst = rows
            .iter()
            .map(|r| match r.quantity.as_str() {
                "trace" => r.now / r.limit,
                "rms" | "theil" => (r.now - r.accepted).max(0.0) / (r.limit - r.accepted),
                "value" => (r.now - r.accepted).abs() / r.limit,
                _ => 0.0,
            })
            .filter(|x| x.is_finite())
            .fold(0.0f64, f64::max);
        let pass = rows.iter().all(|r| r.pass);
        println!("  {:<40} {:>7} {:>14.1}%  {}", n, rows.len(), 100.0 * worst, if pass { "pass" } else { "FAIL" });
    }
    println!(
        "  (the largest share of a tolerance used: growth of RMS or Theil, a golden-trace deviation, a check value's offset)"
    );
}

impl CheckCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let paths = if self.sets.is_empty() { sets_in(&self.fits_dir)? } else { self.sets.clone() };
        if paths.is_empty() {
            anyhow::bail!("no coefficient sets (*.toml) in {}", self.fits_dir.display());
        }
        let checks: Vec<SetCheck> = paths.iter().map(|p| check(p)).collect();
        let explicit = !self.sets.is_empty();
        let fails = checks.iter().any(|c| c.status == SetStatus::Fails);
        let cannot = checks.iter().any(|c| {
            matches!(c.status, SetStatus::CannotCheck { .. }) || (explicit && c.status == SetStatus::NotAccepted)
        });
        let accepted = checks.iter().filter(|c| c.status != SetStatus::NotAccepted).count();
        if self.json {
            let v = uh1h_fit::verbs::json::CheckRunJson {
                all_hold: !fails && !cannot && accepted > 0,
                sets: checks.iter().map(SetCheck::json).collect(),
            };
            println!("{}", serde_json::to_string_pretty(&uh1h_fit::json::value(&v))?);
        } else {
            for c in &checks {
                if c.status == SetStatus::NotAccepted && !explicit {
                    continue;
                }
                println!("{}", c.path.display());
                for n in &c.notes {
                    println!("  note: {n}");
                }
                if self.all {
                    print_rows(c.rows.iter());
                } else if c.failed_rows().next().is_some() {
                    print_rows(c.failed_rows());
                } else if !c.rows.is_empty() {
                    print_summary(c);
                }
                println!();
            }
            for c in &checks {
                if explicit && c.status == SetStatus::NotAccepted {
                    println!("{}: NOT ACCEPTED (no [acceptance] table; see `uh1h-fit accept`)", c.path.display());
                } else {
                    println!("{}", c.verdict());
                }
            }
            if accepted == 0 && !explicit {
                println!("no accepted sets in {}: nothing was checked", self.fits_dir.display());
            }
        }
        // A folder with nothing accepted in it holds nothing: a guard that
        // checks nothing must not pass.
        Ok(if cannot || accepted == 0 {
            ExitCode::from(3)
        } else if fails {
            ExitCode::from(1)
        } else {
            ExitCode::SUCCESS
        })
    }
}
