//! `uh1h-fit accept`: re-fly a set, write it with its `[acceptance]` table and
//! its golden trace, and say what changed from the acceptance it replaces.

use std::path::{Path, PathBuf};

use super::golden::Golden;
use super::table::{AcceptOptions, Acceptance, AcceptanceError, GoldenRef, Kind, set_dir};
use super::{check_values, golden, record};
use crate::coeffs::{Coefficients, Provenance};

/// What an acceptance wrote and what changed from the previous one.
#[derive(Debug, Clone)]
pub struct Accepted {
    pub set: PathBuf,
    pub golden: PathBuf,
    pub acceptance: Acceptance,
    /// Differences from the previous acceptance (empty for a first one).
    pub changes: Vec<String>,
    pub first: bool,
}

/// Accept the set at `path` (re-flying it) and write it to `out` with its
/// `[acceptance]` table, and its golden trace to `<out dir>/golden/<name>-<hash>.trace.csv`.
/// Both are written atomically; on any error nothing is written.
pub fn accept(path: &Path, out: &Path, opts: &AcceptOptions) -> Result<Accepted, AcceptanceError> {
    opts.tolerances
        .validate()
        .map_err(|rule| AcceptanceError::Accept { set: path.display().to_string(), message: rule.to_string() })?;
    let set = Coefficients::load(path)?;
    let same_file = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    // A fit that stopped short of its optimum is a finding to look at, not a
    // known-good set.
    let provenance = Provenance::of(&set).transpose()?;
    if provenance.as_ref().is_some_and(|p| !p.converged) {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message:
                "its fit did not converge (provenance: converged = false): it is a best iterate, not a known-good set"
                    .into(),
        });
    }
    let in_place = same_file(path, out);
    if !in_place && out.exists() && !opts.force {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message: format!(
                "{} exists and is another set: give another name, or --force to replace it",
                out.display()
            ),
        });
    }
    let mut replaced = None;
    let previous = match Acceptance::of(&set) {
        Ok(a) => Some(a),
        Err(AcceptanceError::NotAccepted { .. }) => None,
        Err(e @ AcceptanceError::Malformed { .. }) => {
            replaced = Some(format!("the previous [acceptance] table could not be read and is replaced ({e})"));
            None
        }
        Err(e) => return Err(e),
    };
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("set").to_string();
    let kind = if opts.check_values {
        Kind::CheckValues
    } else if provenance.as_ref().is_some_and(|p| !p.record.is_empty()) {
        Kind::Record
    } else if previous.as_ref().is_some_and(|p| p.kind == Kind::CheckValues) {
        Kind::CheckValues
    } else {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message: "the set names no flight record in [provenance] (it was not written by a fit); \
                      accept it against the spec's check values with --check-values"
                .into(),
        });
    };
    let (mut acc, golden) = match kind {
        Kind::Record => record::accept(path, &set, opts)?,
        Kind::CheckValues => check_values::accept(path, &set, opts)?,
    };
    let csv = golden.to_csv(&format!("{stem}, {}", acc.against));
    let sha = crate::io::sha256_hex(csv.as_bytes());
    // Named by its content: writing it never touches the trace another
    // acceptance (this set's previous one, or the set accepted --as another
    // name) refers to, so a failure below leaves every set as it was.
    let golden_rel = format!("golden/{stem}-{}.trace.csv", &sha[..12]);
    acc.golden = GoldenRef { path: golden_rel.clone(), sha256: sha, rate_hz: opts.golden_rate_hz };
    let changes = match &previous {
        Some(p) => describe_changes(path, p, &acc, &golden),
        None => replaced.into_iter().collect(),
    };
    let table = acc
        .to_table()
        .map_err(|e| AcceptanceError::Accept { set: path.display().to_string(), message: e.to_string() })?;
    let mut extras = vec![("acceptance", table)];
    if let Some(prov) = set.extra("provenance").and_then(|p| p.as_table()) {
        extras.push(("provenance", prov.clone()));
    }
    let text = set.to_toml_string(&extras)?;
    // The written set must read back, with the acceptance it was given.
    let back = Coefficients::from_toml_str(&text, &out.display().to_string())?;
    if Acceptance::of(&back)? != acc {
        return Err(AcceptanceError::Accept {
            set: path.display().to_string(),
            message: "the acceptance table does not read back as written".into(),
        });
    }
    let out_dir = set_dir(out);
    let golden_path = out_dir.join(&golden_rel);
    let existed = golden_path.exists();
    crate::io::write_atomic(&golden_path, csv.as_bytes())?;
    if let Err(e) = crate::io::write_atomic(out, text.as_bytes()) {
        if !existed {
            std::fs::remove_file(&golden_path).ok();
        }
        return Err(e.into());
    }
    // The trace of the acceptance this one replaces in the same file.
    if in_place
        && let Some(p) = &previous
        && p.golden.path != golden_rel
    {
        std::fs::remove_file(out_dir.join(&p.golden.path)).ok();
    }
    Ok(Accepted {
        set: out.to_path_buf(),
        // As the user named the set's folder, for messages.
        golden: out.parent().map(|p| p.join(&golden_rel)).unwrap_or_else(|| PathBuf::from(&golden_rel)),
        acceptance: acc,
        first: previous.is_none() && changes.is_empty(),
        changes,
    })
}

/// What moved between two acceptances of one set.
fn describe_changes(path: &Path, old: &Acceptance, new: &Acceptance, golden: &Golden) -> Vec<String> {
    let mut v = Vec::new();
    for (what, a, b) in [
        ("model version", &old.model_version, &new.model_version),
        ("coefficients (SHA-256)", &old.coefficients_sha256, &new.coefficients_sha256),
        ("tool", &old.tool, &new.tool),
    ] {
        if a != b {
            v.push(format!("{what}: {a} -> {b}"));
        }
    }
    if let (Some(a), Some(b)) = (&old.record, &new.record) {
        if a.sha256 != b.sha256 || a.path != b.path {
            v.push(format!(
                "record: {} ({}) -> {} ({})",
                a.path,
                &a.sha256[..a.sha256.len().min(12)],
                b.path,
                &b.sha256[..b.sha256.len().min(12)]
            ));
        }
        if a.spec_sha256 != b.spec_sha256 {
            v.push(format!("fit spec: {} -> {}", a.spec, b.spec));
        }
    }
    if old.tolerances != new.tolerances {
        v.push(format!("tolerances: {:?} -> {:?}", old.tolerances, new.tolerances));
    }
    let same_rate = old.golden.rate_hz == new.golden.rate_hz;
    if !same_rate {
        v.push(format!("golden trace rate: {} Hz -> {} Hz", old.golden.rate_hz, new.golden.rate_hz));
    }
    for (m, a) in &old.metrics {
        let Some(b) = new.metrics.get(m) else {
            v.push(format!("{m}: no longer flown"));
            continue;
        };
        for (ch, x) in &a.rms {
            if let Some(y) = b.rms.get(ch)
                && (x - y).abs() > 1e-9 * x.abs().max(1e-12)
            {
                v.push(format!("{m} {ch}: RMS {x:.5} -> {y:.5}"));
            }
        }
        for (ch, x) in &a.theil {
            if let Some(y) = b.theil.get(ch)
                && (x - y).abs() > 1e-6
            {
                v.push(format!("{m} {ch}: Theil {x:.4} -> {y:.4}"));
            }
        }
        for (test, x) in &a.part60 {
            if let Some(y) = b.part60.get(test)
                && x != y
            {
                v.push(format!("{m} Part 60 {test}: {} -> {}", pass_text(*x), pass_text(*y)));
            }
        }
    }
    for m in new.metrics.keys().filter(|m| !old.metrics.contains_key(*m)) {
        v.push(format!("{m}: newly flown"));
    }
    for (name, a) in &old.values {
        if let Some(b) = new.values.get(name)
            && a != b
        {
            v.push(format!("{name}: {} -> {} {}", a.accepted, b.accepted, b.unit));
        }
    }
    // The response shape, against the previous golden trace (at the same rate).
    if !same_rate {
        return v;
    }
    match golden::read(path, &old.golden) {
        Ok(g) => {
            let moved: Vec<_> = golden::compare(&g, golden, 0.0).into_iter().filter(|r| !r.pass).collect();
            if let Some(worst) =
                moved.iter().max_by(|a, b| (a.now / a.accepted.max(1e-12)).total_cmp(&(b.now / b.accepted.max(1e-12))))
            {
                v.push(format!(
                    "golden trace: {} of {} channel traces moved; most: {} {} by {:.3} ({:.2}% of its excursion)",
                    moved.len(),
                    g.traces.len() * g.channels.len(),
                    worst.maneuver,
                    worst.channel,
                    worst.now,
                    100.0 * worst.now / worst.accepted.max(1e-12)
                ));
            }
        }
        Err(e) => v.push(format!("previous golden trace not compared: {e}")),
    }
    v
}

fn pass_text(p: bool) -> &'static str {
    if p { "pass" } else { "fail" }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acceptance::table::tests::sample_set;

    #[test]
    fn what_changed_from_the_previous_acceptance_is_said() {
        let (path, set) = sample_set();
        let old = Acceptance::of(&set).unwrap();
        let golden = golden::read(&path, &old.golden).unwrap();
        assert!(describe_changes(&path, &old, &old, &golden).is_empty());
        let mut new = old.clone();
        new.tolerances.rms_relative *= 2.0;
        new.model_version = "next".into();
        let said = describe_changes(&path, &old, &new, &golden);
        assert!(said.iter().any(|l| l.starts_with("tolerances:")), "{said:?}");
        assert!(said.iter().any(|l| l.starts_with("model version:") && l.ends_with("-> next")), "{said:?}");
    }

    #[test]
    fn a_best_iterate_is_not_accepted_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let set = Coefficients::baseline().unwrap();
        let p = Provenance { name: "x".into(), record: "r.mcap".into(), converged: false, ..Default::default() };
        let path = dir.path().join("x.toml");
        std::fs::write(&path, p.write(&set).unwrap()).unwrap();
        let out = dir.path().join("y.toml");
        let e = accept(&path, &out, &AcceptOptions::default()).unwrap_err().to_string();
        assert!(e.contains("did not converge"), "{e}");
        assert!(!out.exists() && !dir.path().join("golden").exists());
    }
}
