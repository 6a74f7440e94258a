//! Review of a run: a Rerun recording (`.rrd`) and a report with plots, in
//! `reports/<run>/`.
//!
//! - [`recording`]: what the Rerun viewer shows of a fit, a simulation or a
//!   record (entities, timelines, blueprint), and the sinks (file, spawned or
//!   connected viewer);
//! - [`report`]: `report.md` with the coefficient table, correlations, metrics
//!   and Part 60 verdicts, and its plots;
//! - [`compat`]: the report's section on the data compatibility check;
//! - [`html`]: every report also as one self-contained HTML page;
//! - [`validate`]: a validation's report (`uh1h-fit validate`);
//! - [`plot`]: the SVG plots (plotters): each maneuver's measured, baseline and
//!   fitted time histories.
//!
//! Values are shown in the units engineers plot in ([`Channel::label`]): angles
//! and rates in degrees, specific force in m/s², controls in inches.

pub mod compat;
pub mod freq_report;
pub mod html;
pub mod plot;
pub mod recording;
pub mod report;
pub mod validate;

use std::path::{Path, PathBuf};

use thiserror::Error;

/// Errors of writing a review.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReviewError {
    #[error("the Rerun recording {path}: {detail}")]
    Recording { path: String, detail: String },
    #[error("the plot {path}: {detail}")]
    Plot { path: String, detail: String },
    #[error(transparent)]
    Write(#[from] crate::io::WriteError),
    #[error("run name `{0}` must be a plain name (letters, digits, `-`, `_`, `.`)")]
    RunName(String),
    /// The analysis a review draws failed (the frequency responses of a set).
    #[error("the review's analysis")]
    Fit(#[source] Box<crate::fit::FitError>),
}

/// A run's folder, `reports/<run>/`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunDir {
    pub path: PathBuf,
}

/// A name fit for a file or folder of ours (a run folder, a set's file stem):
/// letters, digits, `-`, `_` and `.`, not starting with `.`.
pub fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// `name` made plain (see [`plain_name`]): anything but letters, digits, `-`,
/// `_` and `.` becomes `_`.
pub fn plain_of(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' }).collect()
}

impl RunDir {
    /// `<reports>/<run>/` (created when the first file is written).
    pub fn new(reports: &Path, run: &str) -> Result<Self, ReviewError> {
        if !plain_name(run) {
            return Err(ReviewError::RunName(run.to_string()));
        }
        Ok(Self { path: reports.join(run) })
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }
}
