//! Batches: a manifest's jobs run, skipped when done, sharded like an unsharded
//! run, a failing job recorded among the others, and an interrupt (SIGTERM,
//! SIGINT) that leaves nothing behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::common::{BIN, walk};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A command that does not see a scheduler's array variables the suite may run
/// under, with SIGINT and SIGTERM at their default dispositions: a suite started
/// with them ignored (under `nohup`, as a non-interactive background job, as
/// some schedulers and CI runners start processes) would pass the ignored
/// disposition on, and the signal tests would test nothing.
fn scheduler_free(c: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: between fork and exec only async-signal-safe calls (signal(2)).
    unsafe {
        c.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            Ok(())
        });
    }
    for k in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "JOB_COMPLETION_INDEX",
        "JOB_COMPLETIONS",
    ] {
        c.env_remove(k);
    }
    c
}

fn run(args: &[&str], cwd: &Path) -> (i32, String, String) {
    super::common::outcome(
        scheduler_free(Command::new(BIN).args(args).current_dir(cwd)).output().expect("the binary runs"),
    )
}

/// A quick spec: three coefficients, two hover and two 60 kt steps.
const SMALL_SPEC: &str = include_str!("../fixtures/quick-spec.toml");

/// A batch folder: the sample record twice (two "tails"), a record with no
/// maneuver the spec selects, and two specs.
fn fleet(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("records")).unwrap();
    std::fs::create_dir_all(dir.join("specs")).unwrap();
    let sample = Path::new(ROOT).join("flightdata/sample-flight.mcap");
    std::fs::copy(&sample, dir.join("records/tail-a.mcap")).unwrap();
    std::fs::copy(&sample, dir.join("records/tail-b.mcap")).unwrap();
    std::fs::copy(Path::new(ROOT).join("tests/fixtures/python-testpoint.mcap"), dir.join("records/no-steps.mcap"))
        .unwrap();
    std::fs::write(dir.join("specs/small.toml"), SMALL_SPEC).unwrap();
    // The same fit under another name (another spec file, another hash).
    std::fs::write(dir.join("specs/small-again.toml"), format!("# a second spec\n{SMALL_SPEC}")).unwrap();
    let manifest = dir.join("fleet.toml");
    std::fs::write(
        &manifest,
        "records = [\"records/*.mcap\"]\nspecs = [\"specs/small.toml\", \"specs/small-again.toml\"]\n",
    )
    .unwrap();
    manifest
}

/// The merged table without the columns that vary from run to run.
fn merged_without_timing(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("merged.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| !header[i].ends_with("seconds")).collect();
    std::iter::once(header.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        .chain(lines.map(|l| l.split(',').map(str::to_string).collect()))
        .map(|row: Vec<String>| keep.iter().map(|&i| row.get(i).cloned().unwrap_or_default()).collect())
        .collect()
}

fn no_temporaries(dir: &Path) {
    for e in walk(dir) {
        let name = e.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            !name.contains(".tmp-") && !name.contains(".old-") && !name.ends_with(".lock"),
            "left behind: {}",
            e.display()
        );
    }
}

#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_sharded_batch_merges_to_the_unsharded_table_and_a_rerun_does_only_what_is_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = fleet(tmp.path());
    let whole = tmp.path().join("whole");
    let (code, out, err) = run(&["batch", manifest.to_str().unwrap(), "--out", whole.to_str().unwrap()], tmp.path());
    // The record without steps fails; the batch goes on and says so.
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("no-steps.mcap__small: FAILED"), "{out}");
    assert_eq!(out.matches(": converged in").count(), 4, "{out}");
    let (code, out, err) = run(&["merge", whole.to_str().unwrap()], tmp.path());
    assert_eq!(code, 0, "{out}{err}");
    assert!(whole.join("merged.parquet").is_file() && whole.join("report.md").is_file());
    assert!(std::fs::read_to_string(whole.join("report.html")).unwrap().contains("<svg"), "the fleet's plots inline");
    let (code, out, err) = run(&["merge", whole.to_str().unwrap(), "--json"], tmp.path());
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    super::common::assert_follows_schema("merge", &v);
    // Two shards, the second from a Slurm array's environment.
    let sharded = tmp.path().join("sharded");
    let s = sharded.to_str().unwrap();
    let (code, out, _) = run(&["batch", manifest.to_str().unwrap(), "--out", s, "--shard", "0/2"], tmp.path());
    assert!(out.contains("shard 0/2 runs 3 of them"), "{out} ({code})");
    // Merged with one shard of two done, the rest is named as missing.
    let (_, _, err) = run(&["merge", s], tmp.path());
    assert!(err.contains("3 job(s) of the batch have no result yet"), "{err}");
    let task = Command::new(BIN)
        .args(["batch", manifest.to_str().unwrap(), "--out", s])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .env("SLURM_ARRAY_TASK_MIN", "0")
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let task_out = String::from_utf8_lossy(&task.stdout);
    assert!(task_out.contains("shard 1/2 runs 3 of them"), "{task_out}");
    let (_, _, err) = run(&["merge", s], tmp.path());
    assert!(!err.contains("warning"), "{err}");
    assert_eq!(merged_without_timing(&whole), merged_without_timing(&sharded));
    // The table: one row per job, a value and a bound column per coefficient.
    let table = merged_without_timing(&whole);
    assert_eq!(table.len(), 1 + 6);
    for col in ["record", "spec", "status", "tail_rotor.T4", "tail_rotor.T4.std_error"] {
        assert!(table[0].iter().any(|c| c == col), "no column {col}: {:?}", table[0]);
    }
    // A re-run skips what is done; a changed spec re-runs its jobs only.
    let (_, out, _) = run(&["batch", manifest.to_str().unwrap(), "--out", whole.to_str().unwrap()], tmp.path());
    assert_eq!(out.matches("done before").count(), 6, "{out}");
    std::fs::write(tmp.path().join("specs/small-again.toml"), format!("# the second spec, edited\n{SMALL_SPEC}"))
        .unwrap();
    let (_, out, _) = run(&["batch", manifest.to_str().unwrap(), "--out", whole.to_str().unwrap()], tmp.path());
    assert_eq!(out.matches("__small: done before").count(), 3, "{out}");
    assert_eq!(out.matches("__small-again: done before").count(), 0, "{out}");
    no_temporaries(tmp.path());
}

#[test]
fn manifest_errors_name_the_file_and_the_thing() {
    let tmp = tempfile::tempdir().unwrap();
    let m = tmp.path().join("bad.toml");
    std::fs::write(&m, "records = [\"nothing-*.mcap\"]\n").unwrap();
    let (code, _, err) = run(&["batch", m.to_str().unwrap()], tmp.path());
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml") && err.contains("nothing-*.mcap") && err.contains("matches no file"), "{err}");
    std::fs::write(&m, "record = [\"x.mcap\"]\n").unwrap();
    let (code, _, err) = run(&["batch", m.to_str().unwrap()], tmp.path());
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml") && err.contains("record"), "{err}");
    // A spec with a misspelt key: one error before any job, naming the manifest,
    // the spec and the key, not one failed job per record.
    let good = fleet(tmp.path());
    let spec = tmp.path().join("specs/small.toml");
    let text = std::fs::read_to_string(&spec).unwrap();
    std::fs::write(&spec, text.replacen("[fit]", "[fit]\nmax_iteration = 3", 1)).unwrap();
    let (code, _, err) = run(&["batch", good.to_str().unwrap()], tmp.path());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("fleet.toml") && err.contains("small.toml") && err.contains("max_iteration"), "{err}");
    assert!(!tmp.path().join("reports").exists() && !tmp.path().join("batch").exists());
    std::fs::write(&spec, text).unwrap();
    // A shard beyond the count, on a valid manifest: the shard is what is refused.
    let (code, _, err) = run(&["batch", good.to_str().unwrap(), "--shard", "2/2"], tmp.path());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("2/2"), "{err}");
}

/// Start `args`, wait until `ready` holds (or 60 s), send `signal`, and return
/// the exit code.
fn interrupt(args: &[&str], cwd: &Path, ready: impl Fn() -> bool, signal: i32) -> i32 {
    let mut child = scheduler_free(Command::new(BIN).args(args).current_dir(cwd))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !ready() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(ready(), "the command never reached the point to interrupt");
    // SAFETY: kill with a valid pid and signal.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
    let status = child.wait().unwrap();
    status.code().unwrap_or(-1)
}

#[test]
fn a_signal_mid_fit_leaves_nothing_behind() {
    for (signal, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let tmp = tempfile::tempdir().unwrap();
        let reports = tmp.path().join("reports");
        let fits = tmp.path().join("fits");
        std::fs::create_dir_all(&fits).unwrap();
        let sample = Path::new(ROOT).join("flightdata/sample-flight.mcap");
        let r = reports.clone();
        // The recording's temporary file exists from the fit's start.
        let ready = move || walk(&r).iter().any(|p| p.to_string_lossy().contains(".tmp-"));
        let got = interrupt(
            &[
                "fit",
                sample.to_str().unwrap(),
                "--reports-dir",
                reports.to_str().unwrap(),
                "--fits-dir",
                fits.to_str().unwrap(),
            ],
            tmp.path(),
            ready,
            signal,
        );
        assert_eq!(got, code, "exit code after signal {signal}");
        assert!(walk(&reports).is_empty(), "left in reports/: {:?}", walk(&reports));
        assert!(walk(&fits).is_empty(), "left in fits/: {:?}", walk(&fits));
    }
}

/// A command that has no safe point to stop at (it writes nothing, or writes
/// atomically) keeps the default disposition: Ctrl-C ends it at once.
#[test]
fn a_command_without_safe_points_stops_at_once_on_a_signal() {
    use std::os::unix::process::ExitStatusExt;
    let tmp = tempfile::tempdir().unwrap();
    // (`compat` writes nothing; the turbulent record's check takes over a second)
    let record = super::common::flightdata("turbulent-flight.mcap");
    let mut child = scheduler_free(Command::new(BIN).args(["compat", &record, "--json"]).current_dir(tmp.path()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill with a valid pid and signal.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let t0 = Instant::now();
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(libc::SIGINT), "{status:?}");
    assert!(t0.elapsed() < Duration::from_secs(5));
}

#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_signal_mid_batch_keeps_the_finished_jobs_and_nothing_else() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = fleet(tmp.path());
    let out = tmp.path().join("out");
    let jobs = out.join("jobs");
    let j = jobs.clone();
    // Interrupt once the first job is in place and the second is under way.
    let ready = move || {
        let entries: Vec<String> = std::fs::read_dir(&j)
            .map(|rd| rd.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        entries.iter().any(|n| !n.starts_with('.')) && entries.iter().any(|n| n.contains(".tmp-"))
    };
    let got = interrupt(
        &["batch", manifest.to_str().unwrap(), "--out", out.to_str().unwrap()],
        tmp.path(),
        ready,
        libc::SIGTERM,
    );
    assert_eq!(got, 143);
    no_temporaries(tmp.path());
    let done: Vec<PathBuf> = std::fs::read_dir(&jobs).unwrap().flatten().map(|e| e.path()).collect();
    assert!(!done.is_empty() && done.len() < 6, "{done:?}");
    for d in &done {
        assert!(d.join("summary.json").is_file(), "{} has no summary", d.display());
    }
    // The re-run does the rest.
    let (_, stdout, _) = run(&["batch", manifest.to_str().unwrap(), "--out", out.to_str().unwrap()], tmp.path());
    assert_eq!(stdout.matches("done before").count(), done.len(), "{stdout}");
}

#[test]
fn a_monte_carlo_flies_each_seed_and_reports_the_coverage_of_the_bounds() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = tmp.path().join("small.toml");
    std::fs::write(&spec, SMALL_SPEC).unwrap();
    let out = tmp.path().join("mc");
    let truth = Path::new(ROOT).join("flightdata/sample-truth.toml");
    let args = ["montecarlo", "--truth", truth.to_str().unwrap(), "--seeds", "1..2", "--spec", spec.to_str().unwrap()];
    let (code, stdout, stderr) = run(&[&args[..], &["--out", out.to_str().unwrap()]].concat(), tmp.path());
    assert!(code == 0 || code == 1, "{stdout}{stderr}");
    assert!(stdout.contains("coverage of the error bounds"), "{stdout}");
    assert!(stdout.contains("tail_rotor.T4"), "{stdout}");
    let table = merged_without_timing(&out);
    assert_eq!(table.len(), 1 + 2, "{table:?}");
    let seed = table[0].iter().position(|c| c == "seed").unwrap();
    assert_eq!((table[1][seed].as_str(), table[2][seed].as_str()), ("1", "2"));
    assert!(out.join("montecarlo.toml").is_file());
    // The same study again: every job done; another study in the same folder: refused.
    let (_, stdout, _) = run(&[&args[..], &["--out", out.to_str().unwrap()]].concat(), tmp.path());
    assert_eq!(stdout.matches("done before").count(), 2, "{stdout}");
    let (code, _, stderr) = run(
        &["montecarlo", "--truth", truth.to_str().unwrap(), "--seeds", "1..3", "--out", out.to_str().unwrap()],
        tmp.path(),
    );
    assert_eq!(code, 2);
    assert!(stderr.contains("montecarlo.toml") && stderr.contains("another study"), "{stderr}");
}

/// A worker killed with SIGKILL (a scheduler's hard limit) leaves its job's
/// folder under construction and its claim; the next run clears them and does
/// the job.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_killed_workers_temporaries_are_cleared_by_the_next_run() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = fleet(tmp.path());
    let out = tmp.path().join("out");
    let jobs = out.join("jobs");
    let j = jobs.clone();
    let ready = move || walk(&j).iter().any(|p| p.to_string_lossy().contains(".tmp-"));
    let got = interrupt(
        &["batch", manifest.to_str().unwrap(), "--out", out.to_str().unwrap()],
        tmp.path(),
        ready,
        libc::SIGKILL,
    );
    assert_eq!(got, -1, "killed: no exit code");
    let left: Vec<PathBuf> =
        walk(&jobs).into_iter().filter(|p| p.file_name().unwrap().to_string_lossy().starts_with('.')).collect();
    assert!(left.iter().any(|p| p.to_string_lossy().contains(".tmp-")), "SIGKILL leaves its temporaries: {left:?}");
    assert!(left.iter().any(|p| p.to_string_lossy().ends_with(".lock")), "and its claim: {left:?}");
    let (_, stdout, _) = run(&["batch", manifest.to_str().unwrap(), "--out", out.to_str().unwrap()], tmp.path());
    assert!(!stdout.contains("another worker"), "a dead worker's claim is taken over: {stdout}");
    no_temporaries(tmp.path());
    let summaries = std::fs::read_dir(&jobs).unwrap().flatten().filter(|e| e.path().join("summary.json").is_file());
    assert_eq!(summaries.count(), 6, "every job done");
}

/// Two workers started on the same batch at once share its jobs: each job is
/// run by one of them, the other says so, and nothing is left behind.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn two_workers_on_one_batch_run_each_job_once() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = fleet(tmp.path());
    let out = tmp.path().join("out");
    let args = ["batch", manifest.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let spawn = || {
        scheduler_free(Command::new(BIN).args(args).current_dir(tmp.path()))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let outs: Vec<String> = [a, b]
        .into_iter()
        .map(|c| String::from_utf8_lossy(&c.wait_with_output().unwrap().stdout).into_owned())
        .collect();
    // A job line: `  [k/n] <job>: <what happened>`.
    let ran = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| l.trim_start().starts_with('[') && l.contains(" in ") && !l.contains("another worker"))
            .filter_map(|l| l.split_once("] ").and_then(|(_, rest)| rest.split_once(':')).map(|(j, _)| j.to_string()))
            .collect()
    };
    let (ra, rb) = (ran(&outs[0]), ran(&outs[1]));
    eprintln!("worker a ran {ra:?}, worker b ran {rb:?}");
    let mut all: Vec<&String> = ra.iter().chain(&rb).collect();
    all.sort();
    let n = all.len();
    all.dedup();
    assert_eq!(all.len(), n, "a job ran twice: {ra:?} {rb:?}\n{}\n{}", outs[0], outs[1]);
    // (one per line: a claim whose owner is not yet written reads "run by
    // another worker (another worker)")
    let seen_done_or_claimed =
        outs.iter().map(|o| o.lines().filter(|l| l.contains("done before") || l.contains("another worker")).count());
    assert_eq!(n + seen_done_or_claimed.sum::<usize>(), 12, "each worker saw every job:\n{}\n{}", outs[0], outs[1]);
    assert_eq!(n, 6, "every job ran once: {ra:?} {rb:?}");
    no_temporaries(tmp.path());
}
