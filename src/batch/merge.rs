//! Merging a batch's results: one table of every job (CSV and Parquet, through
//! polars), the fleet report, and the Monte Carlo coverage of the estimator's
//! error bounds.
//!
//! The table has one row per job: `job`, `record`, `spec`, `seed`, `status`,
//! `error`, the record's `tail_number`, `test_date`, `gross_weight_lb` and
//! `cg_station_in`, the fit's `iterations`, `cost_before`, `cost_after` and
//! `seconds`, and `<coefficient>` and `<coefficient>.std_error` for every free
//! coefficient of any job (empty where a job did not estimate it).
//!
//! Fleet and coverage figures are taken per spec: two specs are two estimators,
//! and a record fitted by both is not two samples of one.  The fleet report
//! gives each coefficient's median, its pooled standard error sqrt(mean(s.e.²))
//! (each job's reported standard error, the Cramér-Rao bound corrected for
//! colored residuals) and the fleet's robust spread (1.4826 × the median absolute
//! deviation), and flags an estimate as an outlier when it lies more than 3 σ
//! from the median, σ² = its own s.e.² + the spread².

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use polars::prelude::*;
use serde::Serialize;

use super::BatchError;
use super::run::{Status, jobs_dir};

/// One job's row.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Row {
    pub job: String,
    pub record: String,
    pub spec: String,
    pub seed: Option<u64>,
    pub status: String,
    pub error: Option<String>,
    pub truth: Option<String>,
    pub tail_number: Option<String>,
    pub test_date: Option<String>,
    pub gross_weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    pub iterations: Option<u64>,
    pub cost_before: Option<f64>,
    pub cost_after: Option<f64>,
    /// The job's wall time (reading or flying the record, the fit, writing).
    pub seconds: Option<f64>,
    /// The fit's own wall time.
    pub fit_seconds: Option<f64>,
    /// Reading the record, or flying and reading a synthetic one.
    pub record_seconds: Option<f64>,
    /// Coefficient → (estimate, standard error).
    pub coefficients: BTreeMap<String, (f64, f64)>,
    /// The hash of the job's inputs when it ran.
    #[serde(skip)]
    pub inputs_sha256: Option<String>,
}

impl Row {
    pub fn converged(&self) -> bool {
        self.status == "converged"
    }
}

/// Read every committed job result under `out/jobs/`, in name order.
pub fn read_rows(out: &Path) -> Result<Vec<Row>, BatchError> {
    let dir = jobs_dir(out);
    let entries = std::fs::read_dir(&dir).map_err(|source| BatchError::Read {
        what: "job results".into(),
        path: dir.clone(),
        source,
    })?;
    let mut folders: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_dir() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    folders.sort();
    let mut rows = Vec::new();
    for f in folders {
        let path = f.join("summary.json");
        let text = std::fs::read_to_string(&path).map_err(|source| BatchError::Read {
            what: "job summary".into(),
            path: path.clone(),
            source,
        })?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| BatchError::Summary { path: path.clone(), detail: e.to_string() })?;
        rows.push(row_of(&v).ok_or_else(|| BatchError::Summary { path, detail: "no `job` table".into() })?);
    }
    Ok(rows)
}

fn row_of(v: &serde_json::Value) -> Option<Row> {
    let j = v.get("job")?;
    let s = |x: &serde_json::Value| x.as_str().map(str::to_string);
    let status: Status = serde_json::from_value(j["status"].clone()).ok()?;
    let status = serde_json::to_value(status).ok()?.as_str()?.to_string();
    let fit = &v["fit"];
    let meta = &fit["record_metadata"];
    let mut coefficients = BTreeMap::new();
    if let Some(map) = fit["coefficients"].as_object() {
        for (name, c) in map {
            if let (Some(e), Some(se)) = (c["estimate"].as_f64(), c["std_error"].as_f64()) {
                coefficients.insert(name.clone(), (e, se));
            }
        }
    }
    Some(Row {
        job: s(&j["name"])?,
        record: s(&j["record"]).unwrap_or_default(),
        spec: s(&j["spec"]).unwrap_or_default(),
        seed: j["seed"].as_u64(),
        status,
        error: s(&j["error"]),
        truth: s(&j["truth"]),
        tail_number: s(&meta["tail_number"]),
        test_date: s(&meta["test_date"]),
        gross_weight_lb: meta["gross_weight_lb"].as_f64(),
        cg_station_in: meta["cg_station_in"].as_f64(),
        iterations: fit["iterations"].as_u64(),
        cost_before: fit["cost_before"].as_f64(),
        cost_after: fit["cost_after"].as_f64(),
        seconds: j["seconds"].as_f64(),
        fit_seconds: fit["seconds"].as_f64(),
        record_seconds: meta["record_seconds"].as_f64(),
        coefficients,
        inputs_sha256: s(&j["inputs_sha256"]),
    })
}

/// The results of a batch checked against its expected jobs
/// ([`super::run::expected_path`], written by `batch`): the rows of the jobs the
/// manifest has, as it has them; and what was left out or is missing, each named.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Checked {
    pub rows: Vec<Row>,
    /// Results of jobs the manifest no longer has, or of other inputs (a record,
    /// spec or build since changed): left out of the tables.
    pub stale: Vec<String>,
    /// Jobs of the manifest with no result yet (a shard not run, or still running).
    pub missing: Vec<String>,
}

/// Check `rows` of the batch in `out` against its expected jobs; with no
/// expected-jobs file (a folder of an older batch) every row is kept.
pub fn check_expected(out: &Path, rows: Vec<Row>) -> Result<Checked, BatchError> {
    let path = super::run::expected_path(out);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Checked { rows, ..Checked::default() }),
        Err(source) => return Err(BatchError::Read { what: "expected jobs".into(), path, source }),
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| BatchError::Summary { path: path.clone(), detail: e.to_string() })?;
    let expected: BTreeMap<String, String> = v["jobs"]
        .as_array()
        .ok_or_else(|| BatchError::Summary { path: path.clone(), detail: "no `jobs` list".into() })?
        .iter()
        .filter_map(|j| Some((j["name"].as_str()?.to_string(), j["inputs_sha256"].as_str()?.to_string())))
        .collect();
    let mut out = Checked::default();
    for r in rows {
        match expected.get(&r.job) {
            Some(h) if r.inputs_sha256.as_deref() == Some(h.as_str()) => out.rows.push(r),
            _ => out.stale.push(r.job),
        }
    }
    out.missing = expected.keys().filter(|name| !out.rows.iter().any(|r| &r.job == *name)).cloned().collect();
    Ok(out)
}

/// Every coefficient any row estimated, sorted.
pub fn coefficient_names(rows: &[Row]) -> Vec<String> {
    let mut names: Vec<String> = rows.iter().flat_map(|r| r.coefficients.keys().cloned()).collect();
    names.sort();
    names.dedup();
    names
}

/// The merged table.
pub fn table(rows: &[Row]) -> Result<DataFrame, PolarsError> {
    let text = |name: &str, f: &dyn Fn(&Row) -> Option<String>| {
        Column::new(name.into(), rows.iter().map(f).collect::<Vec<Option<String>>>())
    };
    let num = |name: &str, f: &dyn Fn(&Row) -> Option<f64>| {
        Column::new(name.into(), rows.iter().map(f).collect::<Vec<Option<f64>>>())
    };
    let mut cols = vec![
        text("job", &|r| Some(r.job.clone())),
        text("record", &|r| Some(r.record.clone())),
        text("spec", &|r| Some(r.spec.clone())),
        Column::new("seed".into(), rows.iter().map(|r| r.seed).collect::<Vec<Option<u64>>>()),
        text("status", &|r| Some(r.status.clone())),
        text("error", &|r| r.error.clone()),
        text("tail_number", &|r| r.tail_number.clone()),
        text("test_date", &|r| r.test_date.clone()),
        num("gross_weight_lb", &|r| r.gross_weight_lb),
        num("cg_station_in", &|r| r.cg_station_in),
        Column::new("iterations".into(), rows.iter().map(|r| r.iterations).collect::<Vec<Option<u64>>>()),
        num("cost_before", &|r| r.cost_before),
        num("cost_after", &|r| r.cost_after),
        num("seconds", &|r| r.seconds),
        num("fit_seconds", &|r| r.fit_seconds),
        num("record_seconds", &|r| r.record_seconds),
    ];
    for name in coefficient_names(rows) {
        cols.push(num(&name, &|r| r.coefficients.get(&name).map(|c| c.0)));
        cols.push(num(&format!("{name}.std_error"), &|r| r.coefficients.get(&name).map(|c| c.1)));
    }
    DataFrame::new_infer_height(cols)
}

/// Write `merged.csv` and `merged.parquet` into `out` (each atomically).
pub fn write_table(out: &Path, df: &mut DataFrame) -> Result<(PathBuf, PathBuf), BatchError> {
    let csv = out.join("merged.csv");
    let parquet = out.join("merged.parquet");
    let polars_err = |path: &Path| {
        let path = path.to_path_buf();
        move |e: PolarsError| BatchError::Write { path, source: std::io::Error::other(e.to_string()) }
    };
    let mut buf = Vec::new();
    CsvWriter::new(&mut buf).include_header(true).finish(df).map_err(polars_err(&csv))?;
    crate::io::write_atomic(&csv, &buf).map_err(|e| BatchError::Write { path: csv.clone(), source: e.source })?;
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf).finish(df).map_err(polars_err(&parquet))?;
    crate::io::write_atomic(&parquet, &buf)
        .map_err(|e| BatchError::Write { path: parquet.clone(), source: e.source })?;
    Ok((csv, parquet))
}

/// Where the jobs' time went, summed over the jobs that ran a fit: the fits,
/// the records (read, or flown and read), and the rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Overhead {
    pub jobs: usize,
    #[schemars(with = "crate::json::Num")]
    pub job_seconds: f64,
    #[schemars(with = "crate::json::Num")]
    pub fit_seconds: f64,
    #[schemars(with = "crate::json::Num")]
    pub record_seconds: f64,
    /// (job − fit − record) / job: the batch's own cost per job (loading the
    /// spec, detection, the summary, writing).
    #[schemars(with = "crate::json::Num")]
    pub fraction: f64,
    /// record / job.
    #[schemars(with = "crate::json::Num")]
    pub record_fraction: f64,
}

pub fn overhead(rows: &[Row]) -> Overhead {
    let ran: Vec<(f64, f64, f64)> =
        rows.iter().filter_map(|r| Some((r.seconds?, r.fit_seconds?, r.record_seconds.unwrap_or(0.0)))).collect();
    let job: f64 = ran.iter().map(|r| r.0).sum();
    let fit: f64 = ran.iter().map(|r| r.1).sum();
    let rec: f64 = ran.iter().map(|r| r.2).sum();
    let frac = |x: f64| if job > 0.0 { x / job } else { f64::NAN };
    Overhead {
        jobs: ran.len(),
        job_seconds: job,
        fit_seconds: fit,
        record_seconds: rec,
        fraction: frac(job - fit - rec),
        record_fraction: frac(rec),
    }
}

/// One coefficient across the fleet, under one spec.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct FleetCoefficient {
    pub spec: String,
    pub name: String,
    pub jobs: usize,
    #[schemars(with = "crate::json::Num")]
    pub median: f64,
    /// sqrt(mean(s.e.²)).
    #[schemars(with = "crate::json::Num")]
    pub pooled_std: f64,
    /// The fleet's spread: 1.4826 × the median absolute deviation from the median.
    #[schemars(with = "crate::json::Num")]
    pub fleet_spread: f64,
    /// Jobs whose estimate lies more than 3 σ from the median, σ² being the job's
    /// own s.e.² plus the fleet's spread²: (job, estimate, deviation in σ;
    /// null where both are zero).
    #[schemars(with = "Vec<(String, crate::json::Num, crate::json::Num)>")]
    pub outliers: Vec<(String, f64, f64)>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The specs of the rows, in the order they first appear.
fn specs(rows: &[Row]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in rows {
        if !out.contains(&r.spec) {
            out.push(r.spec.clone());
        }
    }
    out
}

/// Each coefficient's fleet median, pooled standard error, spread and outliers, over
/// the converged jobs of each spec.
pub fn fleet(rows: &[Row]) -> Vec<FleetCoefficient> {
    let names = coefficient_names(rows);
    specs(rows)
        .into_iter()
        .flat_map(|spec| names.iter().map(move |name| (spec.clone(), name.clone())))
        .filter_map(|(spec, name)| {
            let est: Vec<(&Row, f64, f64)> = rows
                .iter()
                .filter(|r| r.converged() && r.spec == spec)
                .filter_map(|r| r.coefficients.get(&name).map(|c| (r, c.0, c.1)))
                .collect();
            if est.is_empty() {
                return None;
            }
            let mut values: Vec<f64> = est.iter().map(|e| e.1).collect();
            let med = median(&mut values);
            let pooled = if est.is_empty() {
                f64::NAN
            } else {
                (est.iter().map(|e| e.2 * e.2).sum::<f64>() / est.len() as f64).sqrt()
            };
            // The fleet's own spread, robustly (1.4826 × the median absolute
            // deviation: the standard deviation of a normal sample), besides each
            // job's bound: the bounds alone are too tight to judge by (the Monte
            // Carlo finds them 1.4-1.7 times too small), and aircraft differ.
            let mut dev: Vec<f64> = est.iter().map(|e| (e.1 - med).abs()).collect();
            let spread = 1.4826 * median(&mut dev);
            let z = |e: &(&Row, f64, f64)| (e.1 - med) / (e.2 * e.2 + spread * spread).sqrt();
            let outliers = est.iter().filter(|e| z(e).abs() > 3.0).map(|e| (e.0.job.clone(), e.1, z(e))).collect();
            Some(FleetCoefficient {
                spec,
                name,
                jobs: est.len(),
                median: med,
                pooled_std: pooled,
                fleet_spread: spread,
                outliers,
            })
        })
        .collect()
}

/// The coverage of one coefficient's error bounds in a Monte Carlo, under one
/// spec.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Coverage {
    pub spec: String,
    pub name: String,
    #[schemars(with = "crate::json::Num")]
    pub truth: f64,
    /// Converged fits that estimated it with a finite standard error.
    pub n: usize,
    /// The spec's jobs left out: not converged, failed, or without a finite
    /// standard error of the coefficient (at a bound, insensitive).
    pub excluded: usize,
    /// Fraction of |estimate − truth| ≤ 1 s.e. (nominal 68.3 %), with the
    /// binomial standard error of a fraction of n at the nominal rate,
    /// sqrt(p₀(1−p₀)/n) (so that 100 % of 4 fits is not "± 0").
    #[schemars(with = "crate::json::Num")]
    pub within_1se: f64,
    #[schemars(with = "crate::json::Num")]
    pub within_1se_error: f64,
    /// Fraction of |estimate − truth| ≤ 1.96 s.e. (nominal 95 %).
    #[schemars(with = "crate::json::Num")]
    pub within_1_96se: f64,
    #[schemars(with = "crate::json::Num")]
    pub within_1_96se_error: f64,
    /// RMS of (estimate − truth)/s.e. (1 when the bounds are right).
    #[schemars(with = "crate::json::Num")]
    pub rms_normalized_error: f64,
    #[schemars(with = "crate::json::Num")]
    pub mean_normalized_error: f64,
}

impl Coverage {
    /// The two interval fractions as printed: `68.2 ± 4.1 %`, `95.0 ± 2.2 %`.
    pub fn fractions(&self) -> (String, String) {
        let cell = |p: f64, e: f64| format!("{:.1} ± {:.1} %", 100.0 * p, 100.0 * e);
        (cell(self.within_1se, self.within_1se_error), cell(self.within_1_96se, self.within_1_96se_error))
    }
}

/// Coverage of every coefficient against `truth` (a coefficient set's scalar by
/// name), per spec.
pub fn coverage(rows: &[Row], truth: impl Fn(&str) -> Option<f64>) -> Vec<Coverage> {
    let names = coefficient_names(rows);
    let mut out = Vec::new();
    for spec in specs(rows) {
        let of_spec: Vec<&Row> = rows.iter().filter(|r| r.spec == spec).collect();
        for name in &names {
            let Some(t) = truth(name) else { continue };
            let z: Vec<f64> = of_spec
                .iter()
                .filter(|r| r.converged())
                .filter_map(|r| r.coefficients.get(name))
                .filter(|c| c.1 > 0.0 && c.1.is_finite())
                .map(|c| (c.0 - t) / c.1)
                .collect();
            let n = z.len();
            if n == 0 {
                continue;
            }
            let frac = |k: f64| z.iter().filter(|v| v.abs() <= k).count() as f64 / n as f64;
            let binom = |p0: f64| (p0 * (1.0 - p0) / n as f64).sqrt();
            out.push(Coverage {
                spec: spec.clone(),
                name: name.clone(),
                truth: t,
                n,
                excluded: of_spec.len() - n,
                within_1se: frac(1.0),
                within_1se_error: binom(0.6827),
                within_1_96se: frac(1.96),
                within_1_96se_error: binom(0.95),
                rms_normalized_error: (z.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt(),
                mean_normalized_error: z.iter().sum::<f64>() / n as f64,
            });
        }
    }
    out
}

/// The fleet report: a Markdown page and one SVG per coefficient (against
/// weight, c.g., test date and tail number), written into `out`.
pub fn write_fleet_report(
    out: &Path,
    rows: &[Row],
    fleet: &[FleetCoefficient],
    coverage: &[Coverage],
) -> Result<PathBuf, BatchError> {
    let mut md = String::new();
    let n_ok = rows.iter().filter(|r| r.converged()).count();
    md.push_str("# Batch report\n\n");
    md.push_str(&format!(
        "{} jobs: {} converged, {} did not converge, {} failed.\n\n",
        rows.len(),
        n_ok,
        rows.iter().filter(|r| r.status == "not_converged").count(),
        rows.iter().filter(|r| r.status == "failed").count()
    ));
    let failed: Vec<&Row> = rows.iter().filter(|r| !r.converged()).collect();
    if !failed.is_empty() {
        md.push_str("| job | status | error |\n|---|---|---|\n");
        for r in failed {
            md.push_str(&format!(
                "| {} | {} | {} |\n",
                r.job,
                r.status,
                r.error.clone().unwrap_or_default().replace('|', "/")
            ));
        }
        md.push('\n');
    }
    if !coverage.is_empty() {
        md.push_str("## Coverage of the error bounds (Monte Carlo)\n\n");
        md.push_str("Fraction of the fits whose interval holds the truth, ± the binomial standard error of such a fraction at the nominal rate; nominal 68.3 % and 95 %. Left out: the spec's jobs that did not converge, or gave the coefficient no finite standard error.\n\n");
        md.push_str("| spec | coefficient | truth | fits | left out | within 1 s.e. | within 1.96 s.e. | RMS (est − truth)/s.e. | mean |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
        for c in coverage {
            let (one, two) = c.fractions();
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {one} | {two} | {:.2} | {:+.2} |\n",
                c.spec, c.name, c.truth, c.n, c.excluded, c.rms_normalized_error, c.mean_normalized_error
            ));
        }
        md.push('\n');
    }
    md.push_str("## Coefficients across the fleet\n\n");
    md.push_str("Median of the converged fits, pooled standard error sqrt(mean(s.e.²)), the fleet's spread (1.4826 × the median absolute deviation), and the jobs more than 3 σ from the median, σ² being the job's own s.e.² plus the spread².\n\n");
    md.push_str("| spec | coefficient | fits | median | pooled s.e. | fleet spread | outliers |\n|---|---|---:|---:|---:|---:|---|\n");
    for f in fleet {
        let outl: Vec<String> = f.outliers.iter().map(|(j, _, z)| format!("{j} ({z:+.1} σ)")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {:.6} | {:.3e} | {:.3e} | {} |\n",
            f.spec,
            f.name,
            f.jobs,
            f.median,
            f.pooled_std,
            f.fleet_spread,
            if outl.is_empty() { "none".into() } else { outl.join(", ") }
        ));
    }
    md.push('\n');
    let plots = out.join("plots");
    let one_spec = specs(rows).len() <= 1;
    for f in fleet {
        let svg = fleet_svg(rows, f)
            .map_err(|e| BatchError::Write { path: plots.clone(), source: std::io::Error::other(e.to_string()) })?;
        let stem = if one_spec { f.name.clone() } else { format!("{}.{}", f.spec, f.name) };
        let file = plots.join(format!("{stem}.svg"));
        crate::io::write_atomic(&file, svg.as_bytes())
            .map_err(|e| BatchError::Write { path: file.clone(), source: e.source })?;
        md.push_str(&format!("![{stem}](plots/{stem}.svg)\n\n"));
    }
    let path = out.join("report.md");
    crate::io::write_atomic(&path, md.as_bytes())
        .map_err(|e| BatchError::Write { path: path.clone(), source: e.source })?;
    let html = out.join("report.html");
    crate::review::html::write_page(out, "report.html", "Fleet report", &md).map_err(|e| BatchError::Write {
        path: html.clone(),
        source: std::io::Error::other(crate::io::error_chain(&e)),
    })?;
    Ok(path)
}

/// A plot that plotters could not draw.
#[derive(Debug, thiserror::Error)]
#[error("drawing the plot: {0}")]
struct PlotError(String);

impl PlotError {
    /// plotters' drawing errors are generic over the backend: kept as their text.
    fn of(e: impl std::fmt::Display) -> PlotError {
        PlotError(e.to_string())
    }
}

/// One coefficient against weight, c.g., test date and tail number: the
/// estimates with ±1 s.e., outliers in red, the median dashed.
fn fleet_svg(rows: &[Row], f: &FleetCoefficient) -> Result<String, PlotError> {
    use plotters::prelude::*;
    let pts: Vec<(&Row, f64, f64)> = rows
        .iter()
        .filter(|r| r.converged() && r.spec == f.spec)
        .filter_map(|r| r.coefficients.get(&f.name).map(|c| (r, c.0, c.1)))
        .collect();
    let is_out = |r: &Row| f.outliers.iter().any(|o| o.0 == r.job);
    let (lo, hi) =
        pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1 - p.2), b.max(p.1 + p.2)));
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    } else {
        (f.median - 1.0, f.median + 1.0)
    };
    // Category axes: dates and tails in sorted order.
    let mut dates: Vec<String> = pts.iter().filter_map(|p| p.0.test_date.clone()).collect();
    dates.sort();
    dates.dedup();
    let mut tails: Vec<String> = pts.iter().filter_map(|p| p.0.tail_number.clone()).collect();
    tails.sort();
    tails.dedup();
    type Key = fn(&Row, &[String], &[String]) -> Option<f64>;
    let panels: [(&str, Key); 4] = [
        ("gross weight, lb", |r, _, _| r.gross_weight_lb),
        ("c.g. station, in", |r, _, _| r.cg_station_in),
        ("test date (in order)", |r, d, _| {
            r.test_date.as_ref().and_then(|x| d.iter().position(|y| y == x)).map(|i| i as f64)
        }),
        ("tail number (in order)", |r, _, t| {
            r.tail_number.as_ref().and_then(|x| t.iter().position(|y| y == x)).map(|i| i as f64)
        }),
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 320)).into_drawing_area();
        root.fill(&WHITE).map_err(PlotError::of)?;
        let areas = root.split_evenly((1, 4));
        for (area, (label, key)) in areas.iter().zip(panels) {
            let xs: Vec<(f64, f64, f64, bool)> =
                pts.iter().filter_map(|p| key(p.0, &dates, &tails).map(|x| (x, p.1, p.2, is_out(p.0)))).collect();
            let (xlo, xhi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (xlo, xhi) = if xlo.is_finite() {
                if xhi > xlo { (xlo - 0.1 * (xhi - xlo), xhi + 0.1 * (xhi - xlo)) } else { (xlo - 1.0, xhi + 1.0) }
            } else {
                (0.0, 1.0)
            };
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{} vs {label}", f.name), ("sans-serif", 13))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(xlo..xhi, lo..hi)
                .map_err(PlotError::of)?;
            chart.configure_mesh().x_labels(5).y_labels(6).draw().map_err(PlotError::of)?;
            chart
                .draw_series(DashedLineSeries::new([(xlo, f.median), (xhi, f.median)], 4, 3, BLACK.stroke_width(1)))
                .map_err(PlotError::of)?;
            for (x, y, se, out) in xs {
                let color = if out { RGBColor(220, 30, 30) } else { RGBColor(25, 100, 220) };
                chart
                    .draw_series(LineSeries::new([(x, y - se), (x, y + se)], color.stroke_width(1)))
                    .map_err(PlotError::of)?;
                chart.draw_series(std::iter::once(Circle::new((x, y), 3, color.filled()))).map_err(PlotError::of)?;
            }
        }
        root.present().map_err(PlotError::of)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(job: &str, est: f64, se: f64) -> Row {
        let mut r = Row { job: job.into(), status: "converged".into(), ..Row::default() };
        r.coefficients.insert("a".into(), (est, se));
        r
    }

    #[test]
    fn coverage_counts_intervals_that_hold_the_truth() {
        let rows = vec![row("1", 1.05, 0.1), row("2", 0.85, 0.1), row("3", 1.3, 0.1), row("4", 1.0, 0.1)];
        let c = coverage(&rows, |_| Some(1.0));
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].n, 4);
        assert!((c[0].within_1se - 0.5).abs() < 1e-12);
        assert!((c[0].within_1_96se - 0.75).abs() < 1e-12);
        // The binomial error at the nominal rate, not the observed one.
        assert!((c[0].within_1se_error - (0.6827f64 * 0.3173 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(c[0].excluded, 0);
        let rms = ((0.25 + 2.25 + 9.0 + 0.0) / 4.0f64).sqrt();
        assert!((c[0].rms_normalized_error - rms).abs() < 1e-9);
    }

    #[test]
    fn results_are_checked_against_the_expected_jobs() {
        let tmp = tempfile::tempdir().unwrap();
        let expected = serde_json::json!({ "manifest": "m.toml", "jobs": [
            { "name": "a", "inputs_sha256": "h-a" },
            { "name": "b", "inputs_sha256": "h-b" },
            { "name": "c", "inputs_sha256": "h-c" },
        ]});
        std::fs::write(tmp.path().join("expected.json"), expected.to_string()).unwrap();
        let with = |job: &str, h: &str| Row { inputs_sha256: Some(h.into()), ..row(job, 1.0, 0.1) };
        // `b` ran with other inputs, `old` is of a job the manifest no longer has.
        let rows = vec![with("a", "h-a"), with("b", "h-b-before"), with("old", "h-old")];
        let c = check_expected(tmp.path(), rows.clone()).unwrap();
        assert_eq!(c.rows.iter().map(|r| r.job.as_str()).collect::<Vec<_>>(), ["a"]);
        assert_eq!(c.stale, ["b", "old"]);
        assert_eq!(c.missing, ["b", "c"]);
        // A folder without the file (an older batch): every row is kept.
        let c = check_expected(&tmp.path().join("elsewhere"), rows).unwrap();
        assert_eq!((c.rows.len(), c.stale.len(), c.missing.len()), (3, 0, 0));
    }

    #[test]
    fn two_specs_are_two_estimators() {
        // The same four fits under two specs, and one failed job of the second:
        // two coverage lines of four fits each, not one of eight.
        let mut rows = Vec::new();
        for spec in ["a", "b"] {
            for (j, est) in [1.05, 0.85, 1.3, 1.0].into_iter().enumerate() {
                rows.push(Row { spec: spec.into(), ..row(&format!("{spec}{j}"), est, 0.1) });
            }
        }
        rows.push(Row { job: "b-failed".into(), spec: "b".into(), status: "failed".into(), ..Row::default() });
        let c = coverage(&rows, |_| Some(1.0));
        assert_eq!(
            c.iter().map(|c| (c.spec.as_str(), c.n, c.excluded)).collect::<Vec<_>>(),
            [("a", 4, 0), ("b", 4, 1)]
        );
        let f = fleet(&rows);
        assert_eq!(f.iter().map(|f| (f.spec.as_str(), f.jobs)).collect::<Vec<_>>(), [("a", 4), ("b", 4)]);
    }

    #[test]
    fn an_estimate_beyond_three_sigma_of_bound_and_spread_is_an_outlier() {
        let mut rows: Vec<Row> = (0..8).map(|i| row(&format!("j{i}"), 1.0 + 0.01 * i as f64, 0.05)).collect();
        rows.push(row("odd", 1.5, 0.05));
        let f = fleet(&rows);
        assert_eq!(f[0].outliers.len(), 1);
        assert_eq!(f[0].outliers[0].0, "odd");
        assert!((f[0].pooled_std - 0.05).abs() < 1e-12);
        // A fleet that spreads far beyond its bounds (aircraft differ, or the
        // bounds are too small) flags only what stands out of the spread.
        let rows: Vec<Row> = (0..9).map(|i| row(&format!("k{i}"), 1.0 + 0.1 * i as f64, 0.01)).collect();
        let f = fleet(&rows);
        assert!(f[0].outliers.is_empty(), "{:?}", f[0].outliers);
        assert!((f[0].fleet_spread - 1.4826 * 0.2).abs() < 1e-9, "{}", f[0].fleet_spread);
    }

    #[test]
    fn the_table_has_a_value_and_a_bound_column_per_coefficient() {
        let rows = vec![row("1", 1.05, 0.1), Row { job: "2".into(), status: "failed".into(), ..Row::default() }];
        let df = table(&rows).unwrap();
        assert_eq!(df.height(), 2);
        let names: Vec<String> = df.get_column_names().iter().map(|s| s.to_string()).collect();
        assert!(names.contains(&"a".to_string()) && names.contains(&"a.std_error".to_string()), "{names:?}");
    }
}
