//! The verbs' errors: the layers' own, and the requests a verb refuses.

use std::path::PathBuf;

/// Why a verb stopped.
#[derive(Debug, thiserror::Error)]
pub enum VerbError {
    #[error(transparent)]
    Ingest(#[from] crate::ingest::IngestError),
    #[error(transparent)]
    Coeff(#[from] crate::coeffs::CoeffError),
    #[error(transparent)]
    Loading(#[from] crate::coeffs::loading::LoadingError),
    #[error(transparent)]
    Spec(#[from] crate::fit::spec::SpecError),
    #[error(transparent)]
    Fit(#[from] crate::fit::FitError),
    #[error(transparent)]
    Compat(#[from] crate::compat::CompatError),
    #[error(transparent)]
    Freq(#[from] crate::freq::sweep::FreqError),
    #[error(transparent)]
    Review(#[from] crate::review::ReviewError),
    #[error(transparent)]
    Write(#[from] crate::io::WriteError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error(transparent)]
    Trim(#[from] crate::dynamics::trim::TrimError),
    #[error(transparent)]
    Sim(#[from] crate::dynamics::sim::SimError),
    #[error(transparent)]
    Export(#[from] crate::record::export::ExportError),
    #[error(transparent)]
    ModelFile(#[from] crate::linear::ModelFileError),
    #[error(transparent)]
    Interrupted(#[from] crate::interrupt::Interrupted),
    /// The record's instruments disagree with the kinematics.
    #[error("{why}; {what} is refused (--no-compat takes the record as recorded)")]
    Refused { why: String, what: String },
    /// Options that do not go together, or a value out of its range.
    #[error("{0}")]
    Request(String),
    /// An accepted set is signed off: a new fit does not replace it unasked.
    #[error("{} is an accepted set; fit under another --name, or give --force to replace it", .0.display())]
    Accepted(PathBuf),
    /// A fit that diverged has no estimate to offer.
    #[error("the {what} of {record} did not converge ({why} after {iterations} iterations); nothing was written")]
    Diverged { what: &'static str, record: String, why: String, iterations: u64 },
}
