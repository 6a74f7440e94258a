//! Batches of fits: fleets of records and Monte Carlo studies of the estimator,
//! sharded onto the schedulers the field already runs (Slurm job arrays,
//! Kubernetes Indexed Jobs) rather than a scheduler of ours.
//!
//! A [`manifest::Manifest`] lists the jobs (records × specs, or synthetic flights
//! × seeds); [`run::run_shard`] runs one shard of them, each into its own
//! result folder, atomically, skipping those already done with the same inputs;
//! [`merge`] gathers every result into one table, the fleet report and the
//! coverage of the error bounds.  Workers that share a folder claim each job
//! ([`claim`]) so that none runs twice.

pub mod claim;
pub mod manifest;
pub mod merge;
pub mod run;

use std::path::PathBuf;

use thiserror::Error;

pub use manifest::{Job, Manifest, Subject};
pub use run::{JobRun, RunOptions, Shard, Status};

/// Errors of a batch.  A job's own failure is not one: it is recorded in the
/// job's result, and the other jobs run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BatchError {
    #[error("manifest {path}: {detail}")]
    Manifest { path: PathBuf, detail: String },
    #[error("cannot read {what} {path}")]
    Read {
        what: String,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("manifest {manifest}: its {what} cannot be used")]
    Input {
        manifest: PathBuf,
        what: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("job summary {path}: {detail}")]
    Summary { path: PathBuf, detail: String },
    #[error("shard: {0}")]
    Shard(String),
    #[error(transparent)]
    Interrupted(#[from] crate::interrupt::Interrupted),
}
