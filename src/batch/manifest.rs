//! The batch manifest: which fits a batch runs.
//!
//! ```toml
//! # fleet.toml: every record × every spec is one job
//! records = ["fleet/*.mcap", "extra/tail-231.csv"]   # paths or globs, relative to this file
//! specs = ["fits/specs/default.toml"]                # default: the built-in default spec
//! map = "fleet/ros2.map.toml"                        # optional channel map for every record
//! coefficients = "fits/tm73254-baseline.toml"        # starting set (default: the baseline)
//!
//! # or, for a Monte Carlo of the estimator: every seed × every spec is one job
//! [montecarlo]
//! truth = "flightdata/sample-truth.toml"
//! plan = "flightdata/flight-test-plan.toml"           # default: the built-in plan
//! seeds = "1..200"                                    # a range (inclusive) or a list [1, 2, 3]
//! ```
//!
//! Jobs are listed in a fixed order (records as the globs expand them, sorted;
//! then specs), each with a name of its own that is also its result folder's,
//! and the SHA-256 of everything it reads, so that a job already done with the
//! same inputs is not run again.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::BatchError;
use crate::coeffs::Coefficients;
use crate::io::sha256_hex;

/// The manifest as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    #[serde(default)]
    records: Vec<String>,
    #[serde(default)]
    specs: Vec<String>,
    map: Option<String>,
    coefficients: Option<String>,
    montecarlo: Option<MonteCarloFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MonteCarloFile {
    truth: String,
    plan: Option<String>,
    seeds: Seeds,
}

/// Seeds: `"1..200"` (inclusive) or a list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Seeds {
    Range(String),
    List(Vec<u64>),
}

/// Parse `"a..b"` (inclusive) into its seeds.
pub fn parse_seeds(text: &str) -> Option<Vec<u64>> {
    let (a, b) = text.trim().split_once("..")?;
    let a: u64 = a.trim().parse().ok()?;
    let b: u64 = b.trim().trim_start_matches('=').parse().ok()?;
    (a <= b && b - a < 1_000_000).then(|| (a..=b).collect())
}

/// What a job fits.
#[derive(Debug, Clone, PartialEq)]
pub enum Subject {
    /// A flight record on disk.
    Record(PathBuf),
    /// A synthetic flight test: the plan flown with the truth at a seed.
    Synthetic { truth: PathBuf, plan: Option<PathBuf>, seed: u64 },
}

/// One fit of the batch.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Unique within the batch; the result folder's name.
    pub name: String,
    pub subject: Subject,
    /// The fit spec (`None`: the built-in default).
    pub spec: Option<PathBuf>,
    /// SHA-256 over every input the job reads (record or truth and plan, spec,
    /// starting set, channel map, the tool's version).
    pub inputs_sha256: String,
    /// The record (or `seed N`) and the spec as the manifest names them
    /// (relative to its folder), for tables.
    pub record_label: String,
    pub spec_label: String,
}

/// A parsed manifest with its jobs.
#[derive(Debug, Clone)]
pub struct Manifest {
    pub path: PathBuf,
    /// The folder paths in the manifest are relative to.
    pub base_dir: PathBuf,
    pub map: Option<PathBuf>,
    pub coefficients: Option<PathBuf>,
    /// The truth set of a Monte Carlo manifest.
    pub truth: Option<PathBuf>,
    pub jobs: Vec<Job>,
}

fn read(path: &Path, what: &str) -> Result<Vec<u8>, BatchError> {
    std::fs::read(path).map_err(|source| BatchError::Read { what: what.into(), path: path.to_path_buf(), source })
}

/// Read `path` (a `what` of the manifest at `manifest`) and check it parses with
/// `parse`, so that a bad spec, map, set or plan is one error before any job
/// runs, not one failed job per record; returns its bytes.
fn read_checked<T, E: std::error::Error + Send + Sync + 'static>(
    manifest: &Path,
    path: &Path,
    what: &str,
    parse: impl Fn(&str, &str) -> Result<T, E>,
) -> Result<Vec<u8>, BatchError> {
    let bytes = read(path, what)?;
    let input = |source: Box<dyn std::error::Error + Send + Sync>| BatchError::Input {
        manifest: manifest.to_path_buf(),
        what: format!("{what} {}", path.display()),
        source,
    };
    let text = std::str::from_utf8(&bytes).map_err(|e| input(Box::new(e)))?;
    parse(text, &path.display().to_string()).map_err(|e| input(Box::new(e)))?;
    Ok(bytes)
}

/// A file or folder name from any text: letters, digits, `-`, `_`, `.`.
fn plain(text: &str) -> String {
    let s: String =
        text.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' }).collect();
    s.trim_start_matches('.').to_string()
}

impl Manifest {
    /// Read and expand a manifest file.
    pub fn load(path: &Path) -> Result<Self, BatchError> {
        let bytes = read(path, "manifest")?;
        let text = String::from_utf8(bytes)
            .map_err(|_| BatchError::Manifest { path: path.to_path_buf(), detail: "not UTF-8 text".into() })?;
        let file: ManifestFile = toml::from_str(&text).map_err(|e| BatchError::Manifest {
            path: path.to_path_buf(),
            detail: crate::io::toml_message(&text, &e),
        })?;
        let base_dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        // Absolute, so that a job's result names its truth set wherever `merge` runs.
        let base_dir = std::path::absolute(base_dir).map_err(|source| BatchError::Read {
            what: "manifest folder".into(),
            path: base_dir.to_path_buf(),
            source,
        })?;
        Self::expand(path, base_dir, file)
    }

    /// A Monte Carlo manifest in memory (the `montecarlo` command writes it).
    pub fn montecarlo_text(truth: &Path, plan: Option<&Path>, seeds: &[u64], specs: &[PathBuf]) -> String {
        let q = |p: &Path| toml::Value::String(p.display().to_string()).to_string();
        let mut s = String::from("# Written by `uh1h-fit montecarlo`: every seed x every spec is one job.\n");
        if !specs.is_empty() {
            let list: Vec<String> = specs.iter().map(|p| q(p)).collect();
            s.push_str(&format!("specs = [{}]\n", list.join(", ")));
        }
        s.push_str("\n[montecarlo]\n");
        s.push_str(&format!("truth = {}\n", q(truth)));
        if let Some(p) = plan {
            s.push_str(&format!("plan = {}\n", q(p)));
        }
        let list: Vec<String> = seeds.iter().map(|x| x.to_string()).collect();
        s.push_str(&format!("seeds = [{}]\n", list.join(", ")));
        s
    }

    fn expand(path: &Path, base_dir: PathBuf, file: ManifestFile) -> Result<Self, BatchError> {
        let bad = |detail: String| BatchError::Manifest { path: path.to_path_buf(), detail };
        let resolve = |p: &str| base_dir.join(p);
        let version = env!("CARGO_PKG_VERSION");
        let map = file.map.as_deref().map(resolve);
        let coefficients = file.coefficients.as_deref().map(resolve);
        let specs: Vec<Option<PathBuf>> =
            if file.specs.is_empty() { vec![None] } else { file.specs.iter().map(|s| Some(resolve(s))).collect() };
        // Hashes of what every job shares.
        // The model's version, the tool's source (build.rs) and the built-in
        // baseline too: a job fitted by another model or estimator is not done.
        let mut shared = format!(
            "uh1h-fit {version}\nmodel {}\nsource {}\n",
            crate::model::MODEL_VERSION,
            env!("UH1H_SOURCE_SHA256")
        );
        if let Some(p) = &map {
            let bytes = read_checked(path, p, "channel map", crate::ingest::channel_map::ChannelMap::from_toml_str)?;
            shared.push_str(&format!("channel map {}\n", sha256_hex(&bytes)));
        }
        let start_set = match &coefficients {
            Some(p) => sha256_hex(&read_checked(path, p, "coefficient set", Coefficients::from_toml_str)?),
            None => sha256_hex(crate::coeffs::BASELINE_TOML.as_bytes()),
        };
        shared.push_str(&format!("coefficient set {start_set}\n"));
        let mut spec_hashes = Vec::new();
        for s in &specs {
            spec_hashes.push(match s {
                Some(p) => sha256_hex(&read_checked(path, p, "fit spec", crate::fit::FitSpec::from_toml_str)?),
                None => sha256_hex(crate::fit::spec::DEFAULT_SPEC.as_bytes()),
            });
        }
        let relative = |p: &Path| p.strip_prefix(&base_dir).unwrap_or(p).display().to_string();
        let spec_labels: Vec<String> =
            specs.iter().map(|s| s.as_ref().map_or_else(|| "default".to_string(), |p| relative(p))).collect();
        let spec_names: Vec<String> = specs
            .iter()
            .map(|s| {
                s.as_ref().map_or_else(
                    || "default".into(),
                    |p| plain(&p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
                )
            })
            .collect();
        let mut jobs = Vec::new();
        let mut truth = None;
        match (&file.montecarlo, file.records.is_empty()) {
            (Some(_), false) => {
                return Err(bad("lists both `records` and `[montecarlo]`: one kind of job per manifest".into()));
            }
            (None, true) => {
                return Err(bad("lists no `records` and no `[montecarlo]`: there is nothing to run".into()));
            }
            (None, false) => {
                let mut records = Vec::new();
                for pattern in &file.records {
                    let found = glob_files(&base_dir, pattern).map_err(|e| bad(crate::io::error_chain(&e)))?;
                    if found.is_empty() {
                        return Err(bad(format!("`{pattern}` matches no file")));
                    }
                    for f in found {
                        if !records.contains(&f) {
                            records.push(f);
                        }
                    }
                }
                let names = unique_names(&records);
                for (rec, rec_name) in records.iter().zip(&names) {
                    let rec_hash = sha256_hex(&read(rec, "record")?);
                    for (((spec, spec_hash), spec_name), spec_label) in
                        specs.iter().zip(&spec_hashes).zip(&spec_names).zip(&spec_labels)
                    {
                        jobs.push(Job {
                            record_label: relative(rec),
                            spec_label: spec_label.clone(),
                            name: format!("{rec_name}__{spec_name}"),
                            subject: Subject::Record(rec.clone()),
                            spec: spec.clone(),
                            inputs_sha256: sha256_hex(
                                format!("{shared}record {rec_hash}\nspec {spec_hash}\n").as_bytes(),
                            ),
                        });
                    }
                }
            }
            (Some(mc), true) => {
                let seeds = match &mc.seeds {
                    Seeds::List(v) => v.clone(),
                    Seeds::Range(t) => parse_seeds(t)
                        .ok_or_else(|| bad(format!("seeds `{t}` is not a range like \"1..200\" (inclusive)")))?,
                };
                if seeds.is_empty() {
                    return Err(bad("`seeds` is empty".into()));
                }
                let t = resolve(&mc.truth);
                let plan = mc.plan.as_deref().map(resolve);
                let truth_hash = sha256_hex(&read_checked(path, &t, "truth set", Coefficients::from_toml_str)?);
                let plan_hash = match &plan {
                    Some(p) => sha256_hex(&read_checked(path, p, "test plan", crate::synth::Plan::from_toml_str)?),
                    None => sha256_hex(crate::synth::plan::DEFAULT_PLAN.as_bytes()),
                };
                let width = seeds.iter().max().map_or(1, |m| m.to_string().len()).max(4);
                for seed in seeds {
                    for (((spec, spec_hash), spec_name), spec_label) in
                        specs.iter().zip(&spec_hashes).zip(&spec_names).zip(&spec_labels)
                    {
                        jobs.push(Job {
                            record_label: format!("seed {seed}"),
                            spec_label: spec_label.clone(),
                            name: format!("seed-{seed:0width$}__{spec_name}"),
                            subject: Subject::Synthetic { truth: t.clone(), plan: plan.clone(), seed },
                            spec: spec.clone(),
                            inputs_sha256: sha256_hex(
                                format!(
                                    "{shared}truth {truth_hash}\nplan {plan_hash}\nseed {seed}\nspec {spec_hash}\n"
                                )
                                .as_bytes(),
                            ),
                        });
                    }
                }
                truth = Some(t);
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        for j in &jobs {
            if !seen.insert(j.name.clone()) {
                return Err(bad(format!("two jobs would be named `{}` (two specs with the same file name?)", j.name)));
            }
        }
        Ok(Manifest { path: path.to_path_buf(), base_dir, map, coefficients, truth, jobs })
    }
}

/// Names for records: their file stems, with as many parent folders as it takes
/// to tell them apart.
fn unique_names(paths: &[PathBuf]) -> Vec<String> {
    let parts: Vec<Vec<String>> = paths
        .iter()
        .map(|p| {
            let mut v: Vec<String> = p
                .parent()
                .map(|d| d.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect())
                .unwrap_or_default();
            v.retain(|c| c != "." && c != "/");
            v.push(p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
            v
        })
        .collect();
    let name = |v: &Vec<String>, depth: usize| {
        let start = v.len().saturating_sub(depth);
        plain(&v[start..].join("_"))
    };
    let mut depth = vec![1usize; paths.len()];
    loop {
        let names: Vec<String> = parts.iter().zip(&depth).map(|(v, &d)| name(v, d)).collect();
        let mut changed = false;
        for i in 0..names.len() {
            if names.iter().filter(|n| **n == names[i]).count() > 1 && depth[i] < parts[i].len() {
                depth[i] += 1;
                changed = true;
            }
        }
        if !changed {
            return names;
        }
    }
}

/// Why a manifest's file pattern names no files it can list.
#[derive(Debug, thiserror::Error)]
enum GlobError {
    #[error("`{0}`: wildcards only in the file name, not in folders")]
    WildFolder(String),
    #[error("`{pattern}`: cannot list {dir}")]
    List {
        pattern: String,
        dir: String,
        #[source]
        source: std::io::Error,
    },
}

/// The files a pattern names: a path, or a glob with `*` and `?` in its last
/// component (`fleet/*.mcap`), relative to `base`; sorted.
fn glob_files(base: &Path, pattern: &str) -> Result<Vec<PathBuf>, GlobError> {
    let full = base.join(pattern);
    let name = full.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let dir = full.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    if dir.to_string_lossy().contains(['*', '?']) {
        return Err(GlobError::WildFolder(pattern.to_string()));
    }
    if !name.contains(['*', '?']) {
        return Ok(if full.is_file() { vec![full] } else { Vec::new() });
    }
    let entries = std::fs::read_dir(&dir).map_err(|source| GlobError::List {
        pattern: pattern.to_string(),
        dir: dir.display().to_string(),
        source,
    })?;
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .filter(|p| p.file_name().is_some_and(|n| crate::fit::spec::glob(&name, &n.to_string_lossy())))
        .collect();
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_are_inclusive() {
        assert_eq!(parse_seeds("1..4"), Some(vec![1, 2, 3, 4]));
        assert_eq!(parse_seeds(" 7..=7 "), Some(vec![7]));
        assert_eq!(parse_seeds("4..1"), None);
        assert_eq!(parse_seeds("a..b"), None);
    }

    #[test]
    fn a_job_hash_follows_every_input_it_reads() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("a.csv"), "t\n").unwrap();
        // (the built-in baseline with a comment: another file, a valid set)
        std::fs::write(d.join("start.toml"), format!("{}\n# a copy\n", crate::coeffs::BASELINE_TOML)).unwrap();
        let manifest = d.join("m.toml");
        let hash = |text: &str| {
            std::fs::write(&manifest, text).unwrap();
            Manifest::load(&manifest).unwrap().jobs[0].inputs_sha256.clone()
        };
        let plain = hash("records = [\"*.csv\"]\n");
        assert_eq!(plain, hash("records = [\"*.csv\"]\n"));
        let with_set = hash("records = [\"a.csv\"]\ncoefficients = \"start.toml\"\n");
        assert_ne!(plain, with_set);
        std::fs::write(d.join("start.toml"), format!("{}\n# edited\n", crate::coeffs::BASELINE_TOML)).unwrap();
        assert_ne!(with_set, hash("records = [\"a.csv\"]\ncoefficients = \"start.toml\"\n"));
        // A set that does not parse is refused when the manifest is loaded.
        std::fs::write(d.join("start.toml"), "x").unwrap();
        std::fs::write(&manifest, "records = [\"a.csv\"]\ncoefficients = \"start.toml\"\n").unwrap();
        let err = Manifest::load(&manifest).unwrap_err();
        assert!(err.to_string().contains("coefficient set") && err.to_string().contains("start.toml"), "{err}");
        std::fs::write(d.join("a.csv"), "t,u\n").unwrap();
        assert_ne!(plain, hash("records = [\"*.csv\"]\n"));
        let err = Manifest::load(&{
            std::fs::write(&manifest, "records = [\"a.csv\"]\nspecs = [\"missing.toml\"]\n").unwrap();
            manifest.clone()
        })
        .unwrap_err();
        assert!(err.to_string().contains("fit spec") && err.to_string().contains("missing.toml"), "{err}");
    }

    #[test]
    fn record_names_take_parent_folders_only_to_tell_files_apart() {
        let p = |s: &str| PathBuf::from(s);
        assert_eq!(unique_names(&[p("a/x.mcap"), p("a/y.mcap")]), vec!["x.mcap", "y.mcap"]);
        assert_eq!(unique_names(&[p("d1/x.mcap"), p("d2/x.mcap")]), vec!["d1_x.mcap", "d2_x.mcap"]);
    }
}
