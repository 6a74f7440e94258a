//! `uh1h-fit check`: re-fly an accepted set and compare it with what it was
//! accepted with; the verdict per set.

use std::path::{Path, PathBuf};

use super::table::{Acceptance, AcceptanceError, CheckRow, Kind, coefficients_sha256};
use super::{check_values, golden, record};
use crate::coeffs::Coefficients;

/// The verdict on one set.
#[derive(Debug, Clone, PartialEq)]
pub enum SetStatus {
    /// Every check within its tolerance.
    Holds,
    /// Some checks out of tolerance (see the rows).
    Fails,
    /// No `[acceptance]` table (skipped by `check` over a folder).
    NotAccepted,
    /// The set could not be checked: the error says why (missing or changed record,
    /// unreadable set, model version, ...).
    CannotCheck { kind: &'static str, message: String },
}

/// The check of one set.
#[derive(Debug, Clone)]
pub struct SetCheck {
    pub path: PathBuf,
    pub kind: Option<Kind>,
    pub status: SetStatus,
    pub rows: Vec<CheckRow>,
    /// Things worth knowing that do not fail the check.
    pub notes: Vec<String>,
}

impl SetCheck {
    pub fn failed_rows(&self) -> impl Iterator<Item = &CheckRow> {
        self.rows.iter().filter(|r| !r.pass)
    }

    /// One line: the verdict.
    pub fn verdict(&self) -> String {
        let name = self.path.display();
        match &self.status {
            SetStatus::Holds => format!("{name}: HOLDS ({} checks within tolerance)", self.rows.len()),
            SetStatus::Fails => {
                format!("{name}: FAILS ({} of {} checks out of tolerance)", self.failed_rows().count(), self.rows.len())
            }
            SetStatus::NotAccepted => format!("{name}: not accepted (no [acceptance] table), skipped"),
            SetStatus::CannotCheck { message, .. } => format!("{name}: CANNOT CHECK: {message}"),
        }
    }

    pub fn holds(&self) -> bool {
        matches!(self.status, SetStatus::Holds | SetStatus::NotAccepted)
    }
}

/// Check one set file.  Never fails: whatever goes wrong is the set's status.
pub fn check(path: &Path) -> SetCheck {
    let mut out = SetCheck {
        path: path.to_path_buf(),
        kind: None,
        status: SetStatus::Holds,
        rows: Vec::new(),
        notes: Vec::new(),
    };
    let result = (|| -> Result<(), AcceptanceError> {
        let set = Coefficients::load(path)?;
        let acc = match Acceptance::of(&set) {
            Err(AcceptanceError::NotAccepted { .. }) => {
                out.status = SetStatus::NotAccepted;
                return Ok(());
            }
            other => other?,
        };
        out.kind = Some(acc.kind);
        if acc.model_version != crate::model::MODEL_VERSION {
            return Err(AcceptanceError::ModelVersion {
                set: path.display().to_string(),
                accepted: acc.model_version.clone(),
                current: crate::model::MODEL_VERSION.into(),
            });
        }
        if coefficients_sha256(&set) != acc.coefficients_sha256 {
            out.notes.push("the coefficients have been edited since acceptance".into());
        }
        let accepted_golden = golden::read(path, &acc.golden)?;
        let (rows, now_golden, notes) = match acc.kind {
            Kind::Record => record::check(path, &set, &acc)?,
            Kind::CheckValues => check_values::check(path, &set, &acc)?,
        };
        out.rows = rows;
        out.notes.extend(notes);
        out.rows.extend(golden::compare(&accepted_golden, &now_golden, acc.tolerances.trace_fraction));
        out.status = if out.rows.iter().all(|r| r.pass) { SetStatus::Holds } else { SetStatus::Fails };
        Ok(())
    })();
    if let Err(e) = result {
        out.status = SetStatus::CannotCheck { kind: e.kind(), message: crate::io::error_chain(&e) };
    }
    out
}

/// The `*.toml` sets directly in `dir`, sorted.
pub fn sets_in(dir: &Path) -> Result<Vec<PathBuf>, AcceptanceError> {
    let rd = std::fs::read_dir(dir).map_err(|e| AcceptanceError::Accept {
        set: dir.display().to_string(),
        message: format!("cannot list the folder: {e}"),
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_verdict_counts_the_failed_rows() {
        let ok = CheckRow { pass: true, ..CheckRow::missing("m01", "rms", "") };
        let mut c = SetCheck {
            path: PathBuf::from("fits/x.toml"),
            kind: Some(Kind::Record),
            status: SetStatus::Fails,
            rows: vec![ok.clone(), CheckRow::missing("m02", "trace", "not flown")],
            notes: Vec::new(),
        };
        assert_eq!(c.failed_rows().count(), 1);
        assert_eq!(c.verdict(), "fits/x.toml: FAILS (1 of 2 checks out of tolerance)");
        assert!(!c.holds());
        c.status = SetStatus::Holds;
        c.rows = vec![ok];
        assert!(c.holds() && c.verdict().contains("HOLDS (1 checks"));
        assert_eq!(c.json().status, "holds");
    }

    #[test]
    fn a_set_that_cannot_be_read_cannot_be_checked_and_says_why() {
        let c = check(Path::new("/nonexistent/set.toml"));
        assert!(matches!(c.status, SetStatus::CannotCheck { .. }), "{:?}", c.status);
        assert!(!c.holds());
        assert!(
            c.verdict().contains("CANNOT CHECK") && c.verdict().contains("/nonexistent/set.toml"),
            "{}",
            c.verdict()
        );
        // Not accepted: skipped, which does not fail a check over a folder.
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.toml");
        let bare = Coefficients::baseline().unwrap().to_toml_string(&[]).unwrap();
        std::fs::write(&plain, bare).unwrap();
        let c = check(&plain);
        assert_eq!(c.status, SetStatus::NotAccepted);
        assert!(c.holds());
        assert_eq!(sets_in(dir.path()).unwrap(), vec![plain]);
    }
}
