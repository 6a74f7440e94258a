//! `uh1h-fit batch`: run one shard of a batch manifest's fits.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use uh1h_fit::batch::run::{RunOptions, run_shard};
use uh1h_fit::batch::{JobRun, Manifest, Shard, Status};

/// Run the fits a manifest lists (records × specs, or a Monte Carlo's seeds ×
/// specs), one shard of them.
///
/// Each job's fitted set and JSON summary go atomically to `OUT/jobs/<job>/`.
/// A job done before with the same inputs (by
/// their SHA-256) is skipped, so a re-run after a failure or a preemption does
/// only what is missing; a job that fails records its error and the others go
/// on.  Without --shard the shard comes from a Slurm job array
/// (SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT) or a Kubernetes Indexed Job
/// (JOB_COMPLETION_INDEX of JOB_COMPLETIONS), else every job runs.  SIGTERM or
/// SIGINT stops it between iterations of the running fit, leaving that job
/// undone and nothing of it on disk.  Exits 1 when a job of the shard failed or
/// did not converge.
#[derive(Debug, Args)]
pub struct BatchCommand {
    /// The manifest (TOML): `records` and `specs`, or `[montecarlo]`.
    pub manifest: PathBuf,
    /// Run shard I of N (0 <= I < N): the jobs k with k mod N = I.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Output folder (default: reports/batch-<manifest name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run again the jobs that failed or did not converge with the same inputs.
    #[arg(long)]
    pub retry_failed: bool,
}

/// The output folder of a manifest when none is given.
pub fn default_out(manifest: &std::path::Path) -> PathBuf {
    let stem = manifest.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "batch".into());
    PathBuf::from("reports").join(format!("batch-{stem}"))
}

/// The shard from the flag, else the scheduler's environment, else every job.
pub fn shard_of(flag: Option<&str>) -> anyhow::Result<Shard> {
    Ok(match flag {
        Some(s) => Shard::parse(s)?,
        None => Shard::from_env(|k| std::env::var(k).ok())?.unwrap_or(Shard::ALL),
    })
}

/// Run a shard and print one line per job; true when every job converged.
pub fn run_and_print(
    manifest: &Manifest,
    out: &std::path::Path,
    shard: Shard,
    opts: &RunOptions,
) -> anyhow::Result<bool> {
    let total = (0..manifest.jobs.len()).filter(|&k| shard.takes(k)).count();
    println!(
        "batch {}: {} jobs, shard {}/{} runs {} of them, into {}",
        manifest.path.display(),
        manifest.jobs.len(),
        shard.index,
        shard.count,
        total,
        out.display()
    );
    let mut n = 0;
    let mut all_ok = true;
    run_shard(manifest, out, shard, opts, |job, r| {
        n += 1;
        let line = match r {
            JobRun::Skipped(s) => format!("done before ({})", status_text(*s)),
            JobRun::Claimed(by) => format!("run by another worker ({by})"),
            JobRun::Ran { status, seconds, detail } => {
                if detail.is_empty() {
                    format!("{} in {seconds:.1} s", status_text(*status))
                } else {
                    format!("{} in {seconds:.1} s: {detail}", status_text(*status))
                }
            }
        };
        // (a job another worker runs is that worker's to report)
        if let JobRun::Skipped(s) | JobRun::Ran { status: s, .. } = r {
            all_ok &= *s == Status::Converged;
        }
        println!("  [{n}/{total}] {}: {line}", job.name);
    })
    .with_context(|| format!("batch {}", manifest.path.display()))?;
    Ok(all_ok)
}

fn status_text(s: Status) -> &'static str {
    match s {
        Status::Converged => "converged",
        Status::NotConverged => "NOT CONVERGED",
        Status::Failed => "FAILED",
    }
}

impl BatchCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let manifest = Manifest::load(&self.manifest)?;
        let out = self.out.clone().unwrap_or_else(|| default_out(&self.manifest));
        let shard = shard_of(self.shard.as_deref())?;
        let ok = run_and_print(&manifest, &out, shard, &RunOptions { retry_failed: self.retry_failed })?;
        println!("merge the shards' results with `uh1h-fit merge {}`", out.display());
        Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
    }
}
