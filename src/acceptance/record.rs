//! Sets accepted against a flight record: re-fly the fit's maneuvers with the set's
//! coefficients and the fit's nuisance parameters, and score them as the fit did
//! ([`crate::fit::result::channel_fit`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::golden::{Golden, GoldenTrace};
use super::table::{
    AcceptOptions, Acceptance, AcceptanceError, CheckRow, GoldenRef, Kind, ManeuverMetrics, RecordRef,
    coefficients_sha256, set_dir,
};
use crate::coeffs::{Coefficients, Provenance};
use crate::fit::result::channel_fit;
use crate::fit::{FitSpec, OutputErrorProblem};

/// The responses of a set to its record, scored.
struct Flown {
    metrics: BTreeMap<String, ManeuverMetrics>,
    golden: Golden,
    /// Accepted maneuvers not found in the record now.
    missing: Vec<String>,
    /// Maneuvers found now that were not accepted.
    extra: Vec<String>,
}

/// Where the record may be: as written if absolute; else next to the set, in the
/// set's parent folder (a set in `fits/` naming `flightdata/...` from the project
/// root), then from the working folder.  Existing candidates, in that order.
fn candidates(set_path: &Path, record: &str) -> Vec<PathBuf> {
    let p = PathBuf::from(record);
    if p.is_absolute() {
        return vec![p].into_iter().filter(|q| q.is_file()).collect();
    }
    let dir = set_dir(set_path);
    let mut v: Vec<PathBuf> = [Some(dir.join(&p)), dir.parent().map(|d| d.join(&p)), Some(p.clone())]
        .into_iter()
        .flatten()
        .filter(|q| q.is_file())
        .collect();
    v.dedup_by(|a, b| std::fs::canonicalize(&*a).ok() == std::fs::canonicalize(&*b).ok());
    v
}

/// The first candidate whose content is the accepted one: (path, bytes); or the
/// error that says the record is missing or changed (naming where it looked).
fn find_record(set_path: &Path, r: &RecordRef) -> Result<(PathBuf, Vec<u8>), AcceptanceError> {
    let set = set_path.display().to_string();
    let found = candidates(set_path, &r.path);
    let mut first_changed = None;
    for path in &found {
        let bytes = std::fs::read(path).map_err(|e| AcceptanceError::Record {
            set: set.clone(),
            record: path.display().to_string(),
            source: e.into(),
        })?;
        let sha = crate::io::sha256_hex(&bytes);
        if sha == r.sha256 {
            return Ok((path.clone(), bytes));
        }
        first_changed.get_or_insert((path.clone(), sha));
    }
    match first_changed {
        Some((path, now)) => Err(AcceptanceError::RecordChanged {
            set,
            record: std::fs::canonicalize(&path).unwrap_or(path).display().to_string(),
            now,
            accepted: r.sha256.clone(),
        }),
        None => Err(AcceptanceError::RecordMissing { set, record: r.path.clone() }),
    }
}

/// The fit spec's text, from the set's `[provenance]`.
fn spec_text(set_path: &Path, set: &Coefficients) -> Result<String, AcceptanceError> {
    Provenance::of(set).transpose()?.and_then(|p| p.spec_text).ok_or_else(|| AcceptanceError::Malformed {
        set: set_path.display().to_string(),
        message: "[provenance] has no spec_text: the fit spec the set was accepted with is unknown".into(),
    })
}

fn fly(set_path: &Path, set: &Coefficients, r: &RecordRef, golden_rate_hz: f64) -> Result<Flown, AcceptanceError> {
    let name = set_path.display().to_string();
    let spec_text = spec_text(set_path, set)?;
    let (path, bytes) = find_record(set_path, r)?;
    let unreadable = |e: crate::ingest::IngestError| AcceptanceError::Record {
        set: name.clone(),
        record: path.display().to_string(),
        source: e.into(),
    };
    let mut opts = crate::ingest::IngestOptions { rate_hz: r.rate_hz, ..Default::default() };
    if let Some(m) = &r.channel_map {
        let map_path = candidates(set_path, m).into_iter().next().unwrap_or_else(|| PathBuf::from(m));
        opts.channel_map = crate::ingest::ChannelMap::load(&map_path).map_err(unreadable)?;
    }
    let format = crate::ingest::Format::of_path(&path).map_err(unreadable)?;
    let record = crate::ingest::read_bytes(bytes, format, &path.display().to_string(), &opts).map_err(unreadable)?;
    // (the record as the fit saw it: with the data compatibility corrections
    // it applied)
    let corrections = r
        .compat_corrections
        .iter()
        .map(|c| {
            crate::compat::Correction::from_record(c).ok_or_else(|| AcceptanceError::Malformed {
                set: name.clone(),
                message: format!(
                    "compat correction `{} {}` names no channel or kind this tool knows",
                    c.channel, c.kind
                ),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let record = crate::compat::apply(&record, &corrections);
    if crate::io::sha256_hex(spec_text.as_bytes()) != r.spec_sha256 {
        return Err(AcceptanceError::Malformed {
            set: name.clone(),
            message: "provenance.spec_text has changed since acceptance (its SHA-256 is not record.spec_sha256)".into(),
        });
    }
    let spec = FitSpec::from_toml_str(&spec_text, &r.spec)
        .map_err(|source| AcceptanceError::Spec { set: name.clone(), source: Box::new(source) })?;
    let detected = crate::record::maneuver::detect(&record);
    let selected = crate::fit::select(&detected, &spec);
    let flown: Vec<_> =
        r.maneuvers.iter().filter_map(|n| selected.iter().find(|m| &m.name == n).map(|m| (*m).clone())).collect();
    let missing: Vec<String> = r.maneuvers.iter().filter(|n| !flown.iter().any(|m| &&m.name == n)).cloned().collect();
    let extra: Vec<String> =
        selected.iter().filter(|m| !r.maneuvers.contains(&m.name)).map(|m| m.name.clone()).collect();
    let fail =
        |e: crate::fit::FitError| AcceptanceError::Flight { set: name.clone(), what: String::new(), source: e.into() };
    if flown.is_empty() {
        return Ok(Flown { metrics: BTreeMap::new(), golden: empty_golden(), missing, extra });
    }
    let model = crate::tm73254::Tm73254::for_record(&record);
    let problem = OutputErrorProblem::new(&record, &flown, model, set.clone(), &spec).map_err(fail)?;
    let mut theta = problem.initial();
    for (k, p) in problem.params.iter().enumerate() {
        if p.kind.is_coefficient() {
            continue;
        }
        theta[k] = *r
            .nuisance
            .get(&p.label)
            .ok_or_else(|| AcceptanceError::Nuisance { set: name.clone(), label: p.label.clone() })?;
    }
    let y = problem.predict_all(&theta).map_err(fail)?;
    let mut metrics = BTreeMap::new();
    let mut traces = Vec::new();
    for (mi, md) in problem.maneuvers.iter().enumerate() {
        let mut m = ManeuverMetrics { rms: BTreeMap::new(), theil: BTreeMap::new(), part60: BTreeMap::new() };
        for (oi, ch) in problem.outputs.iter().enumerate() {
            let f = channel_fit(md, oi, *ch, &y[mi][oi]);
            m.rms.insert(ch.name().to_string(), f.rms);
            m.theil.insert(ch.name().to_string(), f.theil);
            for c in f.part60 {
                m.part60.insert(format!("{} {}", c.test, ch.name()), c.pass);
            }
        }
        metrics.insert(md.maneuver.name.clone(), m);
        let stride = ((1.0 / (golden_rate_hz * md.dt_s)).round() as usize).max(1);
        traces.push(GoldenTrace {
            maneuver: md.maneuver.name.clone(),
            t_s: (0..md.n).step_by(stride).map(|k| md.t0_s + k as f64 * md.dt_s).collect(),
            values: problem
                .outputs
                .iter()
                .enumerate()
                .map(|(oi, ch)| y[mi][oi].iter().step_by(stride).map(|v| v * ch.record_per_model()).collect())
                .collect(),
        });
    }
    let golden = Golden {
        channels: problem.outputs.iter().map(|c| c.name().to_string()).collect(),
        units: problem.outputs.iter().map(|c| c.unit().to_string()).collect(),
        traces,
    };
    Ok(Flown { metrics, golden, missing, extra })
}

/// Six significant digits: what an acceptance table keeps of a metric.
fn sig6(v: f64) -> f64 {
    if v.is_finite() && v != 0.0 { format!("{v:.5e}").parse().unwrap_or(v) } else { v }
}

fn empty_golden() -> Golden {
    Golden { channels: Vec::new(), units: Vec::new(), traces: Vec::new() }
}

/// Check a record-kind set: rows for every accepted maneuver, channel and Part 60
/// test, and the responses for the golden comparison.
pub(super) fn check(
    set_path: &Path,
    set: &Coefficients,
    acc: &Acceptance,
) -> Result<(Vec<CheckRow>, Golden, Vec<String>), AcceptanceError> {
    let Some(r) = &acc.record else {
        return Err(AcceptanceError::Malformed { set: set_path.display().to_string(), message: "no record".into() });
    };
    let flown = fly(set_path, set, r, acc.golden.rate_hz)?;
    let tol = acc.tolerances;
    let mut rows = Vec::new();
    for m in &flown.missing {
        rows.push(CheckRow::missing(m, "flown", "accepted maneuver no longer found in the record"));
    }
    for (mname, a) in &acc.metrics {
        let Some(now) = flown.metrics.get(mname) else { continue };
        for (ch, acc_rms) in &a.rms {
            let Some(rms) = now.rms.get(ch) else {
                rows.push(CheckRow::missing(mname, "rms", &format!("channel {ch} not flown now")));
                continue;
            };
            let limit = acc_rms * (1.0 + tol.rms_relative) + 1e-12;
            rows.push(CheckRow {
                maneuver: mname.clone(),
                channel: ch.clone(),
                quantity: "rms".into(),
                accepted: *acc_rms,
                now: *rms,
                limit,
                tolerance: format!("<= accepted + {:.0}%", 100.0 * tol.rms_relative),
                pass: *rms <= limit || (acc_rms.is_nan() && rms.is_nan()),
                detail: crate::record::channels::Channel::from_name(ch)
                    .map(|c| c.unit().to_string())
                    .unwrap_or_default(),
            });
            let (acc_theil, theil) =
                (a.theil.get(ch).copied().unwrap_or(f64::NAN), now.theil.get(ch).copied().unwrap_or(f64::NAN));
            let limit = acc_theil + tol.theil_absolute;
            rows.push(CheckRow {
                maneuver: mname.clone(),
                channel: ch.clone(),
                quantity: "theil".into(),
                accepted: acc_theil,
                now: theil,
                limit,
                tolerance: format!("<= accepted + {}", tol.theil_absolute),
                pass: theil <= limit || (acc_theil.is_nan() && theil.is_nan()),
                detail: String::new(),
            });
        }
        for (test, was) in &a.part60 {
            let is = now.part60.get(test).copied();
            let ch = test.rsplit(' ').next().unwrap_or("-").to_string();
            rows.push(CheckRow {
                maneuver: mname.clone(),
                channel: ch,
                quantity: format!("part60 {}", test.rsplit_once(' ').map(|x| x.0).unwrap_or(test)),
                accepted: if *was { 1.0 } else { 0.0 },
                now: match is {
                    Some(true) => 1.0,
                    Some(false) => 0.0,
                    None => f64::NAN,
                },
                limit: 1.0,
                tolerance: if *was { "must still pass".into() } else { "failed at acceptance".into() },
                pass: !*was || is == Some(true),
                detail: String::new(),
            });
        }
    }
    let notes = if flown.extra.is_empty() {
        Vec::new()
    } else {
        vec![format!("maneuvers found in the record now but not accepted: {}", flown.extra.join(", "))]
    };
    Ok((rows, flown.golden, notes))
}

/// Accept a fitted set against the record named in its `[provenance]`.
pub(super) fn accept(
    set_path: &Path,
    set: &Coefficients,
    opts: &AcceptOptions,
) -> Result<(Acceptance, Golden), AcceptanceError> {
    let name = set_path.display().to_string();
    let bad = |message: String| AcceptanceError::Accept { set: name.clone(), message };
    let prov = Provenance::of(set).transpose()?.ok_or_else(|| bad("no [provenance] table".into()))?;
    let older = |key: &str| {
        bad(format!("[provenance] has no `{key}` (the set was written by an older uh1h-fit: fit it again)"))
    };
    let sha = prov.record_sha256.clone().ok_or_else(|| older("record_sha256"))?;
    if sha.is_empty() {
        return Err(bad("[provenance] record_sha256 is empty: the record's content is unknown".into()));
    }
    let nuisance: BTreeMap<String, f64> =
        prov.nuisance.clone().ok_or_else(|| bad("[provenance] has no `nuisance` table (fit it again)".into()))?;
    if prov.maneuvers.is_empty() {
        return Err(bad("[provenance] has no `maneuvers` list".into()));
    }
    if prov.record.is_empty() {
        return Err(older("record"));
    }
    if prov.spec.is_empty() {
        return Err(older("spec"));
    }
    let record = RecordRef {
        path: prov.record.clone(),
        sha256: sha,
        rate_hz: prov.record_rate_hz.unwrap_or(100.0),
        channel_map: prov.channel_map.clone(),
        compat_corrections: prov.compat_corrections.clone(),
        spec: prov.spec.clone(),
        spec_sha256: crate::io::sha256_hex(spec_text(set_path, set)?.as_bytes()),
        maneuvers: prov.maneuvers.clone(),
        nuisance,
    };
    let flown = fly(set_path, set, &record, opts.golden_rate_hz)?;
    if !flown.missing.is_empty() {
        return Err(bad(format!("maneuvers of the fit not found in the record now: {}", flown.missing.join(", "))));
    }
    let acc = Acceptance {
        kind: Kind::Record,
        model_version: crate::model::MODEL_VERSION.into(),
        tool: format!("uh1h-fit {}", env!("CARGO_PKG_VERSION")),
        date: crate::io::utc_now_rfc3339(),
        against: format!("flight record {} ({} maneuvers)", record.path, record.maneuvers.len()),
        coefficients_sha256: coefficients_sha256(set),
        tolerances: opts.tolerances,
        golden: GoldenRef { path: String::new(), sha256: String::new(), rate_hz: opts.golden_rate_hz },
        record: Some(record),
        metrics: flown
            .metrics
            .into_iter()
            .map(|(k, mut m)| {
                // A channel with no measurement in the window has no metric to keep.
                m.rms.retain(|_, v| v.is_finite());
                m.theil.retain(|_, v| v.is_finite());
                let rms = m.rms.clone();
                m.theil.retain(|c, _| rms.contains_key(c));
                let theil = m.theil.clone();
                m.rms.retain(|c, _| theil.contains_key(c));
                m.rms.values_mut().for_each(|v| *v = sig6(*v));
                m.theil.values_mut().for_each(|v| *v = sig6(*v));
                (k, m)
            })
            .collect(),
        values: BTreeMap::new(),
    };
    Ok((acc, flown.golden))
}
