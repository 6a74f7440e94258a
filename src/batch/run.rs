//! Running a batch's jobs: one shard of them, each fit written atomically to its
//! own result folder, jobs already done skipped, a failing job recorded and the
//! rest run.
//!
//! A job's folder is `OUT/jobs/<job>/`: `summary.json` (the job, its status, its
//! inputs' hash and, when it ran, the fit's summary) and, when the fit
//! converged, `fitted.toml`.  It is built as `OUT/jobs/.<job>.tmp-<host>-<pid>/`
//! and renamed into place when complete, so that a folder without its summary
//! never exists; an interrupted job leaves nothing.  Workers sharing the folder
//! claim each job before they run it ([`super::claim`]), and a killed worker's
//! temporaries are cleared by the next run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::json;

use super::BatchError;
use super::manifest::{Job, Manifest, Subject};
use crate::coeffs::Coefficients;
use crate::ingest::{ChannelMap, Format, IngestOptions, read_bytes, read_file};
use crate::interrupt;
use crate::io::error_chain;

/// Which part of the jobs this process runs: job `k` belongs to shard
/// `k mod count` (round robin, so that shards get jobs of every kind).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Every job.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// `I/N`, 0 ≤ I < N.
    pub fn parse(text: &str) -> Result<Shard, BatchError> {
        let bad = || BatchError::Shard(format!("`{text}` is not I/N with 0 <= I < N"));
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        (count > 0 && index < count).then_some(Shard { index, count }).ok_or_else(bad)
    }

    /// The shard a scheduler gives through the environment: a Slurm job array
    /// (`SLURM_ARRAY_TASK_ID` counted from `SLURM_ARRAY_TASK_MIN`, of
    /// `SLURM_ARRAY_TASK_COUNT`), or a Kubernetes Indexed Job
    /// (`JOB_COMPLETION_INDEX`, of `JOB_COMPLETIONS`, which the Job's manifest
    /// sets to its `completions`).  `None` outside an array.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, BatchError> {
        let num = |k: &str| -> Result<Option<usize>, BatchError> {
            match get(k) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| BatchError::Shard(format!("{k}={v} is not a non-negative integer"))),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
                BatchError::Shard("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not".into())
            })?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| {
                BatchError::Shard(format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"))
            })?;
            if count == 0 {
                return Err(BatchError::Shard("SLURM_ARRAY_TASK_COUNT is 0: an array has at least one task".into()));
            }
            if index >= count {
                return Err(BatchError::Shard(format!(
                    "array task {id} (from {min}) is beyond the array's {count} tasks: give the array as \
                     --array=0-{} (no step), or --shard I/N",
                    count - 1
                )));
            }
            return Ok(Some(Shard { index, count }));
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("JOB_COMPLETIONS")?.ok_or_else(|| {
                BatchError::Shard(
                    "JOB_COMPLETION_INDEX is set but JOB_COMPLETIONS is not: set it to the Job's completions".into(),
                )
            })?;
            if count == 0 || index >= count {
                return Err(BatchError::Shard(format!(
                    "JOB_COMPLETION_INDEX {index} is not below JOB_COMPLETIONS {count}"
                )));
            }
            return Ok(Some(Shard { index, count }));
        }
        Ok(None)
    }

    pub fn takes(&self, job_index: usize) -> bool {
        job_index % self.count == self.index
    }
}

/// How a job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The fit converged; `fitted.toml` holds the set.
    Converged,
    /// The fit ran and stopped without converging (its summary is kept, no set).
    NotConverged,
    /// The job failed (its error is in the summary).
    Failed,
}

/// What happened to one job in this run.
#[derive(Debug, Clone, PartialEq)]
pub enum JobRun {
    /// Done before with the same inputs: not run again.
    Skipped(Status),
    /// Run now.
    Ran { status: Status, seconds: f64, detail: String },
    /// Claimed by another live worker (its `<host>-<pid>`): not run here.
    Claimed(String),
}

/// Options of a batch run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run jobs again that failed or did not converge with the same inputs.
    pub retry_failed: bool,
}

/// The folder of job results under a batch's output folder.
pub fn jobs_dir(out: &Path) -> PathBuf {
    out.join("jobs")
}

/// The status and inputs' hash of a job's committed result, if any.
pub fn done(out: &Path, job: &Job) -> Option<(Status, String)> {
    let text = std::fs::read_to_string(jobs_dir(out).join(&job.name).join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let status: Status = serde_json::from_value(v["job"]["status"].clone()).ok()?;
    let hash = v["job"]["inputs_sha256"].as_str()?.to_string();
    Some((status, hash))
}

/// A job's folder under construction: removed unless committed.
struct Building {
    tmp: PathBuf,
    committed: bool,
}

impl Drop for Building {
    fn drop(&mut self) {
        if !self.committed {
            std::fs::remove_dir_all(&self.tmp).ok();
        }
    }
}

/// Run the shard's jobs of `manifest` into `out`.  `report` hears of each job
/// as it ends.  Stops at the first interrupt (SIGINT, SIGTERM) with
/// [`BatchError::Interrupted`], the job it was running left undone.
pub fn run_shard(
    manifest: &Manifest,
    out: &Path,
    shard: Shard,
    opts: &RunOptions,
    mut report: impl FnMut(&Job, &JobRun),
) -> Result<Vec<(Job, JobRun)>, BatchError> {
    let dir = jobs_dir(out);
    std::fs::create_dir_all(&dir).map_err(|source| BatchError::Write { path: dir.clone(), source })?;
    // (what workers killed on this host left: their folders under
    // construction and their claims)
    super::claim::clear_stale(&dir);
    write_expected(manifest, out)?;
    let mut results = Vec::new();
    let skip = |job: &Job| -> Option<Status> {
        let (status, hash) = done(out, job)?;
        (hash == job.inputs_sha256 && (status == Status::Converged || !opts.retry_failed)).then_some(status)
    };
    for (k, job) in manifest.jobs.iter().enumerate() {
        if !shard.takes(k) {
            continue;
        }
        interrupt::check()?;
        if let Some(status) = skip(job) {
            let r = JobRun::Skipped(status);
            report(job, &r);
            results.push((job.clone(), r));
            continue;
        }
        let claim = match super::claim::Claim::take(&dir, &job.name)? {
            super::claim::Taken::Ours(c) => c,
            super::claim::Taken::Theirs(by) => {
                let r = JobRun::Claimed(by);
                report(job, &r);
                results.push((job.clone(), r));
                continue;
            }
        };
        // (another worker may have finished it since the look above)
        let r = match skip(job) {
            Some(status) => JobRun::Skipped(status),
            None => run_job(manifest, job, &dir)?,
        };
        drop(claim);
        report(job, &r);
        results.push((job.clone(), r));
    }
    Ok(results)
}

/// The file of a batch's expected jobs, `out/expected.json`: every job of the
/// manifest (all shards') with the hash of its inputs, for `merge` to check the
/// results against.
pub fn expected_path(out: &Path) -> PathBuf {
    out.join("expected.json")
}

/// Write [`expected_path`] (atomically; every shard writes the same content).
fn write_expected(manifest: &Manifest, out: &Path) -> Result<(), BatchError> {
    let jobs: Vec<serde_json::Value> =
        manifest.jobs.iter().map(|j| json!({ "name": j.name, "inputs_sha256": j.inputs_sha256 })).collect();
    let v = json!({ "manifest": manifest.path.display().to_string(), "jobs": jobs });
    let path = expected_path(out);
    let text = serde_json::to_string_pretty(&v)
        .map_err(|e| BatchError::Write { path: path.clone(), source: std::io::Error::other(e) })?;
    crate::io::write_atomic(&path, text.as_bytes())
        .map_err(|e| BatchError::Write { path: path.clone(), source: e.source })
}

/// Run one job into `dir/<job>/`.  A fit that fails is a result (status
/// `failed`); only an interrupt or a folder that cannot be written is an error.
pub fn run_job(manifest: &Manifest, job: &Job, dir: &Path) -> Result<JobRun, BatchError> {
    let final_dir = dir.join(&job.name);
    let tmp = dir.join(format!(".{}.tmp-{}", job.name, super::claim::owner_tag()));
    let werr = |path: &Path| {
        let path = path.to_path_buf();
        move |source| BatchError::Write { path, source }
    };
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(werr(&tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(werr(&tmp))?;
    let mut building = Building { tmp: tmp.clone(), committed: false };
    let started = Instant::now();
    let outcome = fit_job(manifest, job);
    let seconds = started.elapsed().as_secs_f64();
    let (status, fit_json, fitted, error) = match outcome {
        Ok((res, record_meta)) => {
            let status = if res.converged() { Status::Converged } else { Status::NotConverged };
            let fitted = if res.converged() { Some(res.fitted_toml(&job.name)) } else { None };
            let mut v = crate::json::value(&res.json());
            v["record_metadata"] = record_meta;
            match fitted {
                Some(Ok(t)) => (status, Some(v), Some(t), None),
                Some(Err(e)) => (Status::Failed, Some(v), None, Some(error_chain(&e))),
                None => (status, Some(v), None, Some(format!("did not converge: {}", res.termination()))),
            }
        }
        Err(JobError::Interrupted(i)) => return Err(BatchError::Interrupted(i)),
        Err(JobError::Failed(e)) => (Status::Failed, None, None, Some(e)),
    };
    let (truth, seed, plan) = match &job.subject {
        Subject::Record(_) => (None, None, None),
        Subject::Synthetic { truth, plan, seed } => {
            (Some(truth.display().to_string()), Some(*seed), plan.as_ref().map(|p| p.display().to_string()))
        }
    };
    let summary = json!({
        "job": {
            "name": job.name,
            "record": job.record_label,
            "spec": job.spec_label,
            "truth": truth,
            "plan": plan,
            "seed": seed,
            "status": status,
            "error": error,
            "inputs_sha256": job.inputs_sha256,
            "seconds": seconds,
            "finished_utc": crate::io::utc_now_rfc3339(),
            "tool": format!("uh1h-fit {}", env!("CARGO_PKG_VERSION")),
        },
        "fit": fit_json,
    });
    if let Some(text) = &fitted {
        let p = tmp.join("fitted.toml");
        std::fs::write(&p, text).map_err(werr(&p))?;
    }
    let p = tmp.join("summary.json");
    let body = serde_json::to_string_pretty(&summary)
        .map_err(|e| BatchError::Write { path: p.clone(), source: std::io::Error::other(e) })?;
    std::fs::write(&p, body).map_err(werr(&p))?;
    // Everything on disk before it is put in place (the folder's files, then the
    // folder itself).
    for f in ["summary.json", "fitted.toml"] {
        if let Ok(file) = std::fs::File::open(tmp.join(f)) {
            file.sync_all().ok();
        }
    }
    // Replace an earlier result (other inputs, or a retried failure) in two
    // renames: the old one aside, the new one in.
    let old = dir.join(format!(".{}.old-{}", job.name, super::claim::owner_tag()));
    let had_old = final_dir.exists();
    if had_old {
        std::fs::rename(&final_dir, &old).map_err(werr(&final_dir))?;
    }
    std::fs::rename(&tmp, &final_dir).map_err(werr(&final_dir))?;
    building.committed = true;
    if had_old {
        std::fs::remove_dir_all(&old).ok();
    }
    let detail = match (&status, &error) {
        (Status::Converged, _) => String::new(),
        (_, Some(e)) => e.clone(),
        _ => String::new(),
    };
    Ok(JobRun::Ran { status, seconds, detail })
}

enum JobError {
    Interrupted(interrupt::Interrupted),
    Failed(String),
}

impl<E: std::error::Error + 'static> From<E> for JobError {
    fn from(e: E) -> Self {
        // A job that fails once a signal has arrived was stopped by it.
        match interrupt::requested() {
            Some(signal) => JobError::Interrupted(interrupt::Interrupted { signal }),
            None => JobError::Failed(error_chain(&e)),
        }
    }
}

/// The fit of one job: its record (read, or flown by `synth`), its spec and
/// starting set with the record's loading, every maneuver found.
fn fit_job(manifest: &Manifest, job: &Job) -> Result<(crate::fit::FitResult, serde_json::Value), JobError> {
    let mut opts = IngestOptions::default();
    if let Some(m) = &manifest.map {
        opts.channel_map = ChannelMap::load(m)?;
    }
    let started = Instant::now();
    let record = match &job.subject {
        Subject::Record(p) => read_file(p, &opts)?,
        Subject::Synthetic { truth, plan, seed } => {
            let truth = Coefficients::load(truth)?;
            let plan = match plan {
                Some(p) => {
                    let text = std::fs::read_to_string(p).map_err(|source| BatchError::Read {
                        what: "test plan".into(),
                        path: p.clone(),
                        source,
                    })?;
                    crate::synth::Plan::from_toml_str(&text, &p.display().to_string())?
                }
                None => crate::synth::Plan::default_plan()?,
            };
            let s = crate::synth::generate(&truth, &plan, &crate::synth::SynthOptions::new(*seed))?;
            let bytes = crate::record::export::to_mcap(&s.streams, &s.metadata, &s.markers)?;
            read_bytes(bytes, Format::Mcap, &format!("synth seed {seed}"), &IngestOptions::default())?
        }
    };
    // (the data compatibility check a fit runs by default: a flipped sign
    // fails the job, scale factors and delays are corrected)
    let (record, compat) = crate::compat::prepare(record)?;
    let crate::fit::Setup { spec, base, detection } =
        crate::fit::setup(&record, job.spec.as_deref(), manifest.coefficients.as_deref(), None, None)?;
    let record_seconds = started.elapsed().as_secs_f64();
    let m = &record.metadata;
    let meta = json!({
        "record_seconds": record_seconds,
        "tail_number": m.tail_number,
        "test_date": m.test_date,
        "gross_weight_lb": m.gross_weight_lb,
        "cg_station_in": m.cg_station_in,
        "density_altitude_ft": m.density_altitude_ft,
        "detection_warnings": detection.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
    });
    let model = crate::tm73254::Tm73254::for_record(&record);
    let mut res = crate::fit::run(&record, &detection.maneuvers, &model, &base, &spec, Vec::new())?;
    res.compat = Some(compat);
    Ok((res, meta))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| pairs.iter().find(|(a, _)| *a == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn shards_come_from_the_flag_or_the_scheduler() {
        assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("x").is_err());
        let slurm = [("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "0")];
        assert_eq!(Shard::from_env(env(&slurm)).unwrap(), Some(Shard { index: 3, count: 4 }));
        // An array counted from 1.
        let slurm1 = [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "1")];
        assert_eq!(Shard::from_env(env(&slurm1)).unwrap(), Some(Shard { index: 0, count: 4 }));
        let empty = [("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "0")];
        assert!(Shard::from_env(env(&empty)).unwrap_err().to_string().contains("COUNT is 0"));
        let k8s = [("JOB_COMPLETION_INDEX", "1"), ("JOB_COMPLETIONS", "3")];
        assert_eq!(Shard::from_env(env(&k8s)).unwrap(), Some(Shard { index: 1, count: 3 }));
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "1")])).is_err());
        assert_eq!(Shard::from_env(env(&[])).unwrap(), None);
        // Round robin: every job in exactly one shard.
        for k in 0..10 {
            assert_eq!((0..3).filter(|&i| Shard { index: i, count: 3 }.takes(k)).count(), 1);
        }
    }
}
