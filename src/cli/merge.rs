//! `uh1h-fit merge`: one table and one report of a batch's results.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::batch::merge::{coverage, fleet, read_rows, table, write_fleet_report, write_table};
use uh1h_fit::coeffs::Coefficients;

/// Merge a batch's results into one table (CSV and Parquet) and the fleet report.
///
/// Gathers every job's result under DIR/jobs into DIR/merged.csv and
/// DIR/merged.parquet (one row per job: record, spec, status, costs, each free
/// coefficient and its standard error), and write the fleet report DIR/report.md
/// (each coefficient against weight, c.g., test date and tail number, outliers
/// beyond 3 σ of the fleet median flagged, σ² = the job's s.e.² + the fleet's
/// robust spread²) with its plots; for a Monte
/// Carlo, the coverage of the 68 % and 95 % intervals of every coefficient.
#[derive(Debug, Args)]
pub struct MergeCommand {
    /// The batch's output folder.
    pub dir: PathBuf,
    /// Print the fleet statistics and coverage as JSON.
    #[arg(long)]
    pub json: bool,
}

impl MergeCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let checked = uh1h_fit::batch::merge::check_expected(&self.dir, read_rows(&self.dir)?)?;
        let name_some = |names: &[String]| {
            let shown: Vec<&str> = names.iter().take(5).map(String::as_str).collect();
            let more = if names.len() > 5 { format!(" and {} more", names.len() - 5) } else { String::new() };
            format!("{}{more}", shown.join(", "))
        };
        if !checked.stale.is_empty() {
            eprintln!(
                "warning: {} result(s) in {} are not of the batch's current jobs or inputs (the manifest, a record, a \
                 spec or the tool changed since), left out: {}",
                checked.stale.len(),
                self.dir.join("jobs").display(),
                name_some(&checked.stale)
            );
        }
        if !checked.missing.is_empty() {
            eprintln!(
                "warning: {} job(s) of the batch have no result yet (a shard not run, or still running): {}",
                checked.missing.len(),
                name_some(&checked.missing)
            );
        }
        let uh1h_fit::batch::merge::Checked { rows, stale, missing } = checked;
        if rows.is_empty() {
            anyhow::bail!("no job results of the batch's current jobs in {}", self.dir.join("jobs").display());
        }
        let mut df = table(&rows)?;
        let (csv, parquet) = write_table(&self.dir, &mut df)?;
        let fleet = fleet(&rows);
        // A Monte Carlo's jobs name their truth set.
        let truths: Vec<String> = {
            let mut t: Vec<String> = rows.iter().filter_map(|r| r.truth.clone()).collect();
            t.sort();
            t.dedup();
            t
        };
        let cov = match truths.as_slice() {
            [one] => {
                let truth = Coefficients::load(std::path::Path::new(one))?;
                coverage(&rows, |name| truth_of(&truth, name))
            }
            [] => Vec::new(),
            _ => anyhow::bail!(
                "the jobs in {} were flown with {} truth sets; merge one study at a time",
                self.dir.display(),
                truths.len()
            ),
        };
        let report = write_fleet_report(&self.dir, &rows, &fleet, &cov)?;
        let over = uh1h_fit::batch::merge::overhead(&rows);
        if self.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&uh1h_fit::json::value(&uh1h_fit::verbs::json::MergeRunJson {
                    jobs: rows.len(),
                    converged: rows.iter().filter(|r| r.converged()).count(),
                    merged_csv: csv.display().to_string(),
                    merged_parquet: parquet.display().to_string(),
                    report: report.display().to_string(),
                    fleet,
                    coverage: cov,
                    overhead: over,
                    stale,
                    missing,
                }))?
            );
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "{} jobs ({} converged) merged into {} and {}",
            rows.len(),
            rows.iter().filter(|r| r.converged()).count(),
            csv.display(),
            parquet.display()
        );
        if !cov.is_empty() {
            println!();
            println!("  coverage of the error bounds ({} truth):", truths[0]);
            println!(
                "  {:<16} {:<28} {:>5} {:>8} {:>16} {:>16} {:>8}",
                "spec", "coefficient", "fits", "left out", "within 1 s.e.", "within 1.96 s.e.", "RMS z"
            );
            for c in &cov {
                let (one, two) = c.fractions();
                println!(
                    "  {:<16} {:<28} {:>5} {:>8} {one:>16} {two:>16} {:>8.2}",
                    c.spec, c.name, c.n, c.excluded, c.rms_normalized_error
                );
            }
            println!("  (nominal: 68.3 % and 95 %; RMS z = 1 when the bounds are right)");
        }
        let flagged: Vec<_> = fleet.iter().filter(|f| !f.outliers.is_empty()).collect();
        if !flagged.is_empty() {
            println!();
            println!("  outliers (beyond 3 σ of the fleet median, σ² = the job's s.e.² + the fleet's spread²):");
            for f in flagged {
                for (job, value, z) in f.outliers.iter().take(3) {
                    println!("    {} ({}): {job} = {value:.6} ({z:+.1} σ)", f.name, f.spec);
                }
                if f.outliers.len() > 3 {
                    println!("    {} ({}): and {} more (see the report)", f.name, f.spec, f.outliers.len() - 3);
                }
            }
        }
        if over.jobs > 0 {
            println!(
                "  time: {:.1} s in {} jobs: fits {:.1} s, records read or flown {:.1} s ({:.1} %), the batch's own \
                 per-job overhead {:.1} %",
                over.job_seconds,
                over.jobs,
                over.fit_seconds,
                over.record_seconds,
                100.0 * over.record_fraction,
                100.0 * over.fraction
            );
        }
        println!("report written to {}", report.display());
        Ok(ExitCode::SUCCESS)
    }
}

/// The truth of a coefficient's estimate labelled `name`: a scheduled truth's
/// value at the point of a scheduled estimate (`tail_rotor.T4@60kt`), none for
/// a one-set estimate of a coefficient the truth schedules (no single value is
/// true), else the truth's value.
fn truth_of(truth: &Coefficients, name: &str) -> Option<f64> {
    if let Some((coef, at)) = name.split_once('@') {
        let kt: f64 = at.strip_suffix("kt")?.parse().ok()?;
        return match truth.schedule(coef) {
            Some(s) => Some(s.at(kt)),
            None => truth.scalar(coef).ok(),
        };
    }
    if truth.schedule(name).is_some() {
        return None;
    }
    truth.scalar(name).ok()
}
