//! Whole-analysis timings: the default fit and its phases, the data
//! compatibility check's and the inputs' noise's shares of it, the trade-off
//! front, the structure and schedule searches, the frequency-domain and the
//! filter-error fits, each against a plain fit measured in the same run, a
//! derivative model's fit (a model file), and the ingest of an hour of 100 Hz data (time and peak memory, in a child
//! process).  Each figure against its target.
//!
//! `cargo bench --profile dev --bench analyses -- [--fit] [--pareto] [--freq]
//! [--filter] [--structure] [--schedule] [--ingest] [--linear] [--all] [--quick]
//! [--json]`
//! (no flag: `--fit`).  The hot paths' micro-benchmarks are `benches/hot_paths.rs`.

mod support;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use serde::Serialize;

use support::{build_profile, flightdata, read_checked};
use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::ingest::{IngestOptions, read_file};

/// One measured figure.
#[derive(Debug, Clone, Serialize)]
struct Figure {
    name: String,
    /// Median time of one operation, s.
    median_s: f64,
    /// Fastest batch's time per operation, s.
    min_s: f64,
    operations_per_batch: usize,
    batches: usize,
    /// A target, if the figure has one, s.
    target_s: Option<f64>,
}

impl Figure {
    /// One timed run as a figure.
    fn once(name: impl Into<String>, seconds: f64, target_s: Option<f64>) -> Figure {
        Figure { name: name.into(), median_s: seconds, min_s: seconds, operations_per_batch: 1, batches: 1, target_s }
    }

    fn meets_target(&self) -> Option<bool> {
        self.target_s.map(|t| self.median_s <= t)
    }
}

/// The default flight test (steps, doublets and 3-2-1-1s at hover and 60 kt)
/// flown with the sample truth, its maneuvers repeated (renamed) until the
/// record holds at least `seconds` of data: a time-domain record as long as
/// another, read back as the tool reads a file.
fn flight_test_as_long_as(seconds: f64) -> anyhow::Result<uh1h_fit::record::FlightRecord> {
    let truth = Coefficients::load(&flightdata("sample-truth.toml"))?;
    let mut plan = uh1h_fit::synth::Plan::default_plan()?;
    let once = plan.maneuver.clone();
    let mut record;
    let mut round = 1;
    loop {
        let s = uh1h_fit::synth::generate(&truth, &plan, &uh1h_fit::synth::SynthOptions::new(1))?;
        let bytes = uh1h_fit::record::export::to_mcap(&s.streams, &s.metadata, &s.markers)?;
        record = uh1h_fit::ingest::read_bytes(
            bytes,
            uh1h_fit::ingest::Format::Mcap,
            "the repeated flight test",
            &IngestOptions::default(),
        )?;
        if record.duration_s() >= seconds || round >= 8 {
            return Ok(record);
        }
        round += 1;
        plan.maneuver.extend(once.iter().cloned().map(|mut m| {
            m.name = format!("{}-{round}", m.name);
            m
        }));
    }
}

/// The frequency-domain fit of `record` as `fit --domain frequency` runs it
/// (its data compatibility checked, the sweeps analysed at the start, the
/// fit; no report): its seconds, its
/// iterations and the record's length (s).
fn freq_fit(record: &std::path::Path) -> anyhow::Result<(f64, u64, f64)> {
    let r = read_checked(record)?;
    let setup = uh1h_fit::fit::setup(&r, None, None, None, None)?;
    let start = Instant::now();
    let base = setup.spec.structured_start(&setup.base)?;
    let analysis = uh1h_fit::freq::analysis::analyse_record(&r, &setup.detection.maneuvers, &base)?;
    let fit = uh1h_fit::fit::frequency::fit_frequency(
        &analysis,
        &r,
        &setup.detection.maneuvers,
        &uh1h_fit::tm73254::Tm73254::default(),
        &base,
        &setup.spec,
    )?;
    Ok((start.elapsed().as_secs_f64(), fit.iterations, r.duration_s()))
}

/// Whole-analysis timings, each against its target.
#[derive(Debug, Parser)]
#[command(name = "analyses")]
struct Bench {
    /// Fewer repetitions (a smoke run).
    #[arg(long)]
    quick: bool,
    /// Every analysis below.
    #[arg(long)]
    all: bool,
    /// The default fit of the fit record, by phase, with the data
    /// compatibility check before it (the default when no analysis is named).
    #[arg(long)]
    fit: bool,
    /// The record of the fit (default: the shipped sample flight).
    #[arg(long, value_name = "FILE")]
    fit_record: Option<PathBuf>,
    /// The hover / forward-flight trade-off front of the fit record with 9
    /// points, against its plain fit.
    #[arg(long)]
    pareto: bool,
    /// The frequency-domain fit of the sweep record against the plain fit of a
    /// flight test as long (the default plan flown with the sample truth, its
    /// maneuvers repeated), one after the other.
    #[arg(long)]
    freq: bool,
    /// The record of the frequency-domain fit (default: the shipped sweeps).
    #[arg(long, value_name = "FILE")]
    freq_record: Option<PathBuf>,
    /// The filter-error fit of a record flown in turbulence against its
    /// output-error fit, one after the other.
    #[arg(long)]
    filter: bool,
    /// The record of the filter-error fit (default: the shipped turbulent flight).
    #[arg(long, value_name = "FILE")]
    filter_record: Option<PathBuf>,
    /// The structure search of the fit record against its plain fit.
    #[arg(long)]
    structure: bool,
    /// The schedule search of the schedule record: its plain fit, then the
    /// search from it (screened by the score test and refitting every candidate).
    #[arg(long)]
    schedule: bool,
    /// The shipped derivative model's fit (a model file, 15 derivatives) of the
    /// fit record's 60 kt longitudinal and collective maneuvers.
    #[arg(long)]
    linear: bool,
    /// The record of the schedule search (default: the shipped speed mismatch).
    #[arg(long, value_name = "FILE")]
    schedule_record: Option<PathBuf>,
    /// Ingest of one hour of every channel at 100 Hz, as MCAP, CSV and a ROS 2
    /// bag (writes ~0.5 GB of temporary files; peak memory measured in a child
    /// process).
    #[arg(long)]
    ingest: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// (passed by `cargo bench`)
    #[arg(long, hide = true)]
    bench: bool,
    /// A benchmark filter `cargo bench FILTER` gives every target: the
    /// criterion target's, ignored here.
    #[arg(hide = true)]
    criterion_filter: Vec<String>,
    /// Internal: read one record and print the time (the ingest figure's child).
    #[arg(long, hide = true, value_name = "FILE")]
    ingest_probe: Option<PathBuf>,
    /// The channel map of the probe's record.
    #[arg(long, hide = true, value_name = "FILE")]
    map: Option<PathBuf>,
}

fn main() -> ExitCode {
    // The allocator's tunables as the CLI's `main` sets them (freed memory kept
    // for reuse), so that the figures are the CLI's.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt before any thread starts; it only sets two tunables.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
    // `cargo test --benches` runs every bench target without `--bench` (and
    // with the test harness's own flags): the timings are not tests.
    let args: Vec<String> = std::env::args().collect();
    if !args.iter().any(|a| a == "--bench" || a == "--ingest-probe") {
        println!("analyses: timings, run by `cargo bench --bench analyses`; nothing to test");
        return ExitCode::SUCCESS;
    }
    let mut bench = Bench::parse();
    if let Some(file) = bench.ingest_probe.take() {
        return report(ingest_probe(&file, bench.map.as_deref()));
    }
    if bench.all {
        (
            bench.fit,
            bench.pareto,
            bench.freq,
            bench.filter,
            bench.structure,
            bench.schedule,
            bench.ingest,
            bench.linear,
        ) = (true, true, true, true, true, true, true, true);
    }
    if !(bench.fit
        || bench.pareto
        || bench.freq
        || bench.filter
        || bench.structure
        || bench.schedule
        || bench.ingest
        || bench.linear)
    {
        bench.fit = true;
    }
    report(bench.run())
}

/// The exit code of a run, its error (with its causes) on stderr.
fn report(r: anyhow::Result<()>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The probe: read `file` and print the seconds it took and its samples.
fn ingest_probe(file: &std::path::Path, map: Option<&std::path::Path>) -> anyhow::Result<()> {
    let start = Instant::now();
    let mut opts = IngestOptions::default();
    if let Some(m) = map {
        opts.channel_map = uh1h_fit::ingest::ChannelMap::load(m)?;
    }
    let r = read_file(file, &opts)?;
    let seconds = start.elapsed().as_secs_f64();
    std::hint::black_box(&r);
    println!("{seconds} {}", peak_resident_bytes()?);
    Ok(())
}

/// The JSON of a run (`--json`).
#[derive(Serialize)]
struct BenchJson<'a> {
    profile: &'static str,
    figures: &'a [Figure],
    ingest_memory: Vec<MemoryJson>,
    fit_phases: Option<&'a uh1h_fit::lsq::profile::Profile>,
    compat_share_of_fit: Option<f64>,
    compat_share_target: f64,
    input_noise_share_of_fit: Option<f64>,
    input_noise_share_target: f64,
    structure_search_over_fit: Option<f64>,
    structure_search_target: f64,
    find_schedule_over_fit: Option<f64>,
    find_schedule_target: f64,
    pareto_over_fit: Option<f64>,
    pareto_target: f64,
    filter_error_over_output_error: Option<f64>,
    filter_error_target: f64,
    frequency_fit_over_fit: Option<f64>,
    frequency_fit_target: f64,
}

/// The peak resident memory of one ingest.
#[derive(Serialize)]
struct MemoryJson {
    format: &'static str,
    peak_rss_bytes: u64,
    target_bytes: u64,
}

fn human(s: f64) -> String {
    if s < 1e-6 {
        format!("{:.0} ns", s * 1e9)
    } else if s < 1e-3 {
        format!("{:.1} us", s * 1e6)
    } else if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

/// Run the probe on `file` (read with the channel map `map`) in a child
/// process: (seconds, peak resident memory in bytes).
fn probe(file: &std::path::Path, map: Option<&std::path::Path>) -> anyhow::Result<(f64, u64)> {
    let exe = std::env::current_exe().context("locating the benchmark's executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("--ingest-probe").arg(file);
    if let Some(m) = map {
        cmd.arg("--map").arg(m);
    }
    let out = cmd.stderr(std::process::Stdio::inherit()).output().context("running the ingest probe")?;
    anyhow::ensure!(out.status.success(), "the ingest probe failed on {}", file.display());
    let text = String::from_utf8_lossy(&out.stdout);
    let mut words = text.split_whitespace();
    let secs: f64 = words.next().and_then(|s| s.parse().ok()).context("the probe's seconds")?;
    let peak: u64 = words.next().and_then(|s| s.parse().ok()).context("the probe's peak memory")?;
    Ok((secs, peak))
}

/// This process's peak resident memory, bytes (`VmHWM`: its own address
/// space's high-water mark; the `ru_maxrss` of a child started by a large
/// parent carries the parent's).
fn peak_resident_bytes() -> anyhow::Result<u64> {
    let status = std::fs::read_to_string("/proc/self/status").context("reading /proc/self/status")?;
    let kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .context("no VmHWM in /proc/self/status")?;
    Ok(kib * 1024)
}

impl Bench {
    // Long: One block per analysis named on the command line, in the order its figures print; each times its own reference fit beside it.
    #[allow(clippy::too_many_lines)]
    fn run(&self) -> anyhow::Result<()> {
        let fit_record = self.fit_record.clone().unwrap_or_else(|| flightdata("sample-flight.mcap"));
        let freq_record = self.freq_record.clone().unwrap_or_else(|| flightdata("sweep-flight.mcap"));
        let filter_record = self.filter_record.clone().unwrap_or_else(|| flightdata("turbulent-flight.mcap"));
        let schedule_record = self.schedule_record.clone().unwrap_or_else(|| flightdata("speed-mismatch.mcap"));
        let mut figures: Vec<Figure> = Vec::new();
        let mut memory = Vec::new();
        let mut profile = None;
        // (the data compatibility check's time over the rest of the default fit's)
        let mut compat_share = None;
        // (the inputs' noise's time over the rest of the default fit's)
        let mut input_noise_share = None;
        if self.fit {
            let record = read_file(&fit_record, &IngestOptions::default())?;
            let spec = uh1h_fit::fit::FitSpec::default_spec()?;
            let base = uh1h_fit::coeffs::loading::with_loading(
                &Coefficients::baseline()?,
                record.metadata.gross_weight_lb,
                record.metadata.cg_station_in,
            )?;
            let (f, p, share, inputs) = fit_figures(&record, &spec, &base, self.quick)?;
            figures.extend(f);
            profile = Some(p);
            compat_share = Some(share);
            input_noise_share = Some(inputs);
        }
        if self.linear {
            figures.push(linear_fit(&fit_record, if self.quick { 1 } else { 5 })?);
        }
        let mut pareto_ratio = None;
        if self.pareto {
            // The plain fit of the same record, the front's reference.
            let (record, setup, _, plain_s) = plain_fit(&fit_record)?;
            figures.push(Figure::once("plain fit of the fit record (the front's reference)", plain_s, None));
            let start = Instant::now();
            let front = uh1h_fit::study::pareto::front(
                &record,
                &setup.detection.maneuvers,
                &uh1h_fit::tm73254::Tm73254::for_record(&record),
                &setup.base,
                &setup.spec,
                9,
                |_| {},
            )?;
            let s = start.elapsed().as_secs_f64();
            let converged = front.points.iter().filter(|p| p.converged).count();
            // (an end whose coefficients cannot fly the other condition is not a fit)
            let unflown = front.points.iter().filter(|p| p.unflown.is_some()).count();
            let ends = match unflown {
                0 => String::new(),
                1 => ", 1 end unflown".into(),
                n => format!(", {n} ends unflown"),
            };
            figures.push(Figure::once(
                format!(
                    "trade-off front, 9 points + {} refined ({converged} converged{ends})",
                    front.points.len().saturating_sub(9)
                ),
                s,
                Some(60.0),
            ));
            pareto_ratio = Some(s / plain_s);
        }
        let mut structure_ratio = None;
        if self.structure {
            let (record, setup, fit, plain_s) = plain_fit(&fit_record)?;
            let maneuvers = &setup.detection.maneuvers;
            let start = Instant::now();
            let search = uh1h_fit::study::structure_search::find_structure(
                &record,
                maneuvers,
                &uh1h_fit::tm73254::Tm73254::for_record(&record),
                &setup.spec,
                &fit,
                &[],
                |_, _, _| {},
            )?;
            let search_s = start.elapsed().as_secs_f64();
            let required = search.required().map_or("none".to_string(), |c| c.name.to_string());
            figures.push(Figure::once("plain fit of the fit record (the search's reference)", plain_s, None));
            figures.push(Figure::once(
                format!("structure search, {} candidates (required: {required})", search.candidates.len()),
                search_s,
                Some(STRUCTURE_RATIO_TARGET * plain_s),
            ));
            structure_ratio = Some(search_s / plain_s);
        }
        let mut schedule_ratio = None;
        if self.schedule {
            let (record, setup, fit, plain_s) = plain_fit(&schedule_record)?;
            let maneuvers = &setup.detection.maneuvers;
            let start = Instant::now();
            let search = uh1h_fit::study::schedule_search::find_schedule(
                &record,
                maneuvers,
                &uh1h_fit::tm73254::Tm73254::for_record(&record),
                &setup.spec,
                &fit,
                |_, _, _| {},
            )?;
            let search_s = start.elapsed().as_secs_f64();
            let required = search.required().map_or("none".to_string(), |c| c.name.clone());
            let refitted = search.candidates.iter().filter(|c| c.refitted).count();
            // The same search refitting every candidate (no score-test
            // screening): its time, and whether it agrees.
            let start = Instant::now();
            let all = uh1h_fit::study::schedule_search::find_schedule_with(
                &record,
                maneuvers,
                &uh1h_fit::tm73254::Tm73254::for_record(&record),
                &setup.spec,
                &fit,
                uh1h_fit::study::schedule_search::Screening::RefitAll,
                |_, _, _| {},
            )?;
            let all_s = start.elapsed().as_secs_f64();
            let all_required = all.required().map_or("none".to_string(), |c| c.name.clone());
            figures.push(Figure::once("plain fit of the schedule record (the search's reference)", plain_s, None));
            figures.push(Figure::once(
                format!(
                    "schedule search, {} candidates, {refitted} refitted (required: {required})",
                    search.candidates.len()
                ),
                search_s,
                Some((SCHEDULE_RATIO_TARGET - 1.0) * plain_s),
            ));
            figures.push(Figure::once(
                format!("schedule search refitting all {} (required: {all_required})", all.candidates.len()),
                all_s,
                None,
            ));
            schedule_ratio = Some((plain_s + search_s) / plain_s);
        }
        let mut freq_fit_ratio = None;
        if self.freq {
            // The frequency-domain fit of the sweep record against the plain
            // time-domain fit of a record of the same length (the default flight
            // test flown with the sample truth until it is as long), one after
            // the other.
            let (fit_s, iterations, sweep_s) = freq_fit(&freq_record)?;
            let long = flight_test_as_long_as(sweep_s)?;
            let (_, plain_s) = plain_fit_of(&long)?;
            figures.push(Figure::once(
                format!(
                    "plain fit of the flight test flown to the sweeps' length ({:.0} s of data; the reference)",
                    long.duration_s()
                ),
                plain_s,
                None,
            ));
            figures.push(Figure::once(
                format!("frequency-domain fit of the sweep record ({sweep_s:.0} s of data, {iterations} iterations)"),
                fit_s,
                Some(FREQ_FIT_RATIO_TARGET * plain_s),
            ));
            freq_fit_ratio = Some(fit_s / plain_s);
        }
        let mut filter_ratio = None;
        if self.filter {
            let (f, ratio) = filter_fits(&filter_record)?;
            figures.extend(f);
            filter_ratio = Some(ratio);
        }
        if self.ingest {
            let dir = tempfile_dir()?;
            let (mcap, csv) = write_hour(&dir).context("writing the benchmark's hour of data")?;
            let (bag, map) = write_ros2_hour(&dir).context("writing the benchmark's hour of ROS 2 data")?;
            let inputs = [
                ("MCAP", "1 h x 19 channels at 100 Hz", &mcap, None),
                ("CSV", "1 h x 19 channels at 100 Hz", &csv, None),
                ("ROS 2 bag", "1 h of Imu 100 Hz, JointState 50 Hz, String markers", &bag, Some(map.as_path())),
            ];
            for (label, what, path, map) in inputs {
                let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
                let runs: Vec<(f64, u64)> = (0..3).map(|_| probe(path, map)).collect::<anyhow::Result<_>>()?;
                let mut times: Vec<f64> = runs.iter().map(|r| r.0).collect();
                times.sort_by(f64::total_cmp);
                let peak = runs.iter().map(|r| r.1).max().unwrap_or(0);
                figures.push(Figure {
                    name: format!("ingest {what}, {label} ({:.0} MB)", size as f64 / 1e6),
                    median_s: times[1],
                    min_s: times[0],
                    operations_per_batch: 1,
                    batches: 3,
                    target_s: Some(2.0),
                });
                memory.push((label, peak));
            }
            std::fs::remove_dir_all(&dir).ok();
        }
        if self.json {
            let view = BenchJson {
                profile: build_profile(),
                figures: &figures,
                ingest_memory: memory
                    .iter()
                    .map(|&(format, peak_rss_bytes)| MemoryJson { format, peak_rss_bytes, target_bytes: 200_000_000 })
                    .collect(),
                fit_phases: profile.as_ref(),
                compat_share_of_fit: compat_share,
                compat_share_target: COMPAT_SHARE_TARGET,
                input_noise_share_of_fit: input_noise_share,
                input_noise_share_target: INPUT_NOISE_SHARE_TARGET,
                structure_search_over_fit: structure_ratio,
                structure_search_target: STRUCTURE_RATIO_TARGET,
                find_schedule_over_fit: schedule_ratio,
                find_schedule_target: SCHEDULE_RATIO_TARGET,
                pareto_over_fit: pareto_ratio,
                pareto_target: PARETO_RATIO_TARGET,
                filter_error_over_output_error: filter_ratio,
                filter_error_target: FILTER_RATIO_TARGET,
                frequency_fit_over_fit: freq_fit_ratio,
                frequency_fit_target: FREQ_FIT_RATIO_TARGET,
            };
            println!("{}", serde_json::to_string_pretty(&view)?);
            return Ok(());
        }
        println!("uh1h-fit {} analyses ({})", env!("CARGO_PKG_VERSION"), build_profile());
        for f in &figures {
            let verdict = match (f.target_s, f.meets_target()) {
                (Some(t), Some(true)) => format!("  target < {}: met", human(t)),
                (Some(t), _) => format!("  target < {}: MISSED", human(t)),
                _ => String::new(),
            };
            println!("  {:<62} {:>10}  (min {}){verdict}", f.name, human(f.median_s), human(f.min_s));
        }
        if let Some(share) = compat_share {
            println!(
                "  {:<62} {:>9.1}%  target <= {:.0} %: {}",
                "the fit's time added by the data compatibility check",
                100.0 * share,
                100.0 * COMPAT_SHARE_TARGET,
                if share <= COMPAT_SHARE_TARGET { "met" } else { "MISSED" }
            );
        }
        if let Some(share) = input_noise_share {
            println!(
                "  {:<62} {:>9.1}%  target <= {:.0} %: {}",
                "the fit's time added by the inputs' noise (--method input-noise)",
                100.0 * share,
                100.0 * INPUT_NOISE_SHARE_TARGET,
                if share <= INPUT_NOISE_SHARE_TARGET { "met" } else { "MISSED" }
            );
        }
        if let Some(r) = structure_ratio {
            print_ratio("the structure search's time over the plain fit's", r, STRUCTURE_RATIO_TARGET);
        }
        if let Some(r) = pareto_ratio {
            print_ratio("the trade-off front over the plain fit", r, PARETO_RATIO_TARGET);
        }
        if let Some(r) = freq_fit_ratio {
            print_ratio("the frequency-domain fit over the plain time-domain fit", r, FREQ_FIT_RATIO_TARGET);
        }
        if let Some(r) = filter_ratio {
            print_ratio("the filter-error fit over the output-error fit of its record", r, FILTER_RATIO_TARGET);
        }
        if let Some(r) = schedule_ratio {
            print_ratio("fit --find-schedule (the fit and its search) over the plain fit", r, SCHEDULE_RATIO_TARGET);
        }
        if let Some(p) = &profile {
            print_profile(p);
        }
        for (label, bytes) in &memory {
            let mb = *bytes as f64 / 1e6;
            println!(
                "  {:<62} {:>7.0} MB  target < 200 MB: {}",
                format!("ingest 1 h, {label}: peak resident memory"),
                mb,
                if mb < 200.0 { "met" } else { "MISSED" }
            );
        }
        Ok(())
    }
}

/// Read `path`, check its data compatibility and correct it as `fit` and
/// `pareto` do, set it up for the default fit and fit it: the record, its
/// setup, the fit and the fit's seconds (a search's or the front's reference).
fn plain_fit(
    path: &std::path::Path,
) -> anyhow::Result<(uh1h_fit::record::FlightRecord, uh1h_fit::fit::Setup, uh1h_fit::fit::FitResult, f64)> {
    let record = read_checked(path)?;
    let ((setup, fit), s) = plain_fit_of(&record)?;
    Ok((record, setup, fit, s))
}

/// [`plain_fit`] of a record in hand.
fn plain_fit_of(
    record: &uh1h_fit::record::FlightRecord,
) -> anyhow::Result<((uh1h_fit::fit::Setup, uh1h_fit::fit::FitResult), f64)> {
    let setup = uh1h_fit::fit::setup(record, None, None, None, None)?;
    let start = Instant::now();
    let fit = uh1h_fit::fit::run(
        record,
        &setup.detection.maneuvers,
        &uh1h_fit::tm73254::Tm73254::for_record(record),
        &setup.base,
        &setup.spec,
        Vec::new(),
    )?;
    Ok(((setup, fit), start.elapsed().as_secs_f64()))
}

/// A time ratio against its target.
fn print_ratio(what: &str, r: f64, target: f64) {
    println!("  {what:<62} {r:>9.2}x  target <= {target:.0}x: {}", if r <= target { "met" } else { "MISSED" });
}

/// The structure search may take this many times the plain fit at most.
const STRUCTURE_RATIO_TARGET: f64 = 4.0;

/// The filter-error fit may take this many times the output-error fit of the
/// same record at most.
const FILTER_RATIO_TARGET: f64 = 3.0;

/// The frequency-domain fit may take this many times a plain time-domain fit
/// at most.
const FREQ_FIT_RATIO_TARGET: f64 = 2.0;

/// The trade-off front may take this many times the plain fit at most.
const PARETO_RATIO_TARGET: f64 = 6.0;

/// `fit --find-schedule` (the fit and its search) may take this many times the
/// plain fit at most.
const SCHEDULE_RATIO_TARGET: f64 = 4.0;

/// The data compatibility check may slow the default fit by this much at most.
const COMPAT_SHARE_TARGET: f64 = 0.2;
/// The default fit (output error with the inputs' noise) against output error
/// alone: at most 25 % slower.
const INPUT_NOISE_SHARE_TARGET: f64 = 0.25;

/// The phases of one default fit: wall and CPU time, simulations and parallel
/// efficiency, and each phase's share of the wall time.
fn print_profile(p: &uh1h_fit::lsq::profile::Profile) {
    let wall = p.wall_s();
    println!(
        "  default fit by phase ({} threads; {} simulations, {:.2} s wall, {:.2} s CPU, parallel efficiency {:.0}%):",
        p.threads,
        p.simulations(),
        wall,
        p.cpu_s(),
        100.0 * p.efficiency()
    );
    println!(
        "    {:<18} {:>6} {:>9} {:>9} {:>7} {:>11} {:>10}",
        "phase", "runs", "wall", "CPU", "share", "simulations", "efficiency"
    );
    for ph in &p.phases {
        println!(
            "    {:<18} {:>6} {:>9} {:>9} {:>6.1}% {:>11} {:>9.0}%",
            ph.name,
            ph.count,
            human(ph.wall_s),
            human(ph.cpu_s),
            100.0 * ph.wall_s / wall,
            ph.simulations,
            100.0 * ph.efficiency(p.threads)
        );
    }
}

fn tempfile_dir() -> anyhow::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("uh1h-fit-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// The default fit of a record as `uh1h-fit FILE` runs it (wall time, every
/// thread; its report and recording written), the wall time per iteration,
/// the data compatibility check before it and its share (the check's time over
/// the rest of the fit's), and the inputs' noise's share.
fn fit_figures(
    record: &uh1h_fit::record::FlightRecord,
    spec: &uh1h_fit::fit::FitSpec,
    base: &Coefficients,
    quick: bool,
) -> anyhow::Result<(Vec<Figure>, uh1h_fit::lsq::profile::Profile, f64, f64)> {
    let maneuvers = uh1h_fit::record::maneuver::detect(record);
    let selected: Vec<_> = uh1h_fit::fit::select(&maneuvers, spec).into_iter().cloned().collect();
    if selected.is_empty() {
        anyhow::bail!("no maneuvers of the spec in {}", record.source);
    }
    let threads = rayon::current_num_threads();
    let mut out = Vec::new();
    // The whole fit, as `uh1h-fit FILE` runs it.
    let runs = if quick { 1 } else { 3 };
    let mut walls = Vec::new();
    let mut per_iteration = Vec::new();
    let mut label = String::new();
    let mut profiles = Vec::new();
    let dir = std::env::temp_dir().join(format!("uh1h-fit-bench-report-{}", std::process::id()));
    let mut checks = Vec::new();
    let mut shares = Vec::new();
    let mut input_shares = Vec::new();
    let mut check_label = String::new();
    for _ in 0..runs {
        let start = Instant::now();
        // The data compatibility check first, as `fit` runs it.
        let watch = uh1h_fit::lsq::profile::Stopwatch::start(0);
        let (checked, compat) = uh1h_fit::compat::prepare(record.clone())?;
        let check_span = watch.stop(0);
        check_label = format!(
            "data compatibility check ({} segments, {} iterations, {threads} threads)",
            compat.check.segments, compat.check.iterations
        );
        let record = &checked;
        let tm = uh1h_fit::tm73254::Tm73254::for_record(record);
        let mut res = uh1h_fit::fit::run(record, &maneuvers, &tm, base, spec, Vec::new())?;
        res.profile.phases.insert(0, uh1h_fit::lsq::profile::Phase::of("data compatibility", check_span));
        // The review as `uh1h-fit FILE` writes it: the report and the recording.
        let watch = uh1h_fit::lsq::profile::Stopwatch::start(0);
        let run_dir = uh1h_fit::review::RunDir::new(&dir, "bench")?;
        let outputs: Vec<_> = spec.outputs.iter().copied().filter(|c| record.channels.contains_key(c)).collect();
        let layout = uh1h_fit::review::recording::fit_layout(
            &outputs,
            &uh1h_fit::record::channels::Channel::CONTROLS,
            &uh1h_fit::fit::windows(record, &maneuvers, spec),
        );
        let sinks = uh1h_fit::review::recording::Sinks { save: Some(dir.join("bench.rrd")), ..Default::default() };
        let rec = uh1h_fit::review::recording::Recording::start("bench", &sinks, layout)?;
        // (the recording on a thread of its own beside the report, as `fit` does)
        let res_ref = &res;
        let (logged, reported) = std::thread::scope(|scope| {
            let job = scope.spawn(move || -> Result<_, uh1h_fit::review::ReviewError> {
                uh1h_fit::review::recording::log_fit(rec.stream(), res_ref)?;
                rec.finish()
            });
            let reported = uh1h_fit::review::report::write_report(&run_dir, res_ref, None, None);
            (job.join(), reported)
        });
        logged.map_err(|_| anyhow::anyhow!("the recording's thread panicked"))??;
        reported?;
        res.profile.add("report", watch.stop(0));
        let wall = start.elapsed().as_secs_f64();
        std::fs::remove_dir_all(&dir).ok();
        // A fit that stopped early is no figure against the target.
        if !res.converged() {
            anyhow::bail!("the fit of {} did not converge ({}): no timing", record.source, res.termination());
        }
        walls.push(wall);
        checks.push(check_span.0);
        shares.push(check_span.0 / (wall - check_span.0));
        let inputs = res.profile.phases.iter().filter(|p| p.name == "input noise").map(|p| p.wall_s).sum::<f64>();
        input_shares.push(inputs / (wall - inputs));
        profiles.push((wall, res.profile.clone()));
        // The iterations' own phases over their number.
        let iterating: f64 = res
            .profile
            .phases
            .iter()
            .filter(|p| matches!(p.name, "sensitivities" | "steps" | "normal equations" | "noise update"))
            .map(|p| p.wall_s)
            .sum();
        per_iteration.push(iterating / res.iterations.max(1) as f64);
        label = format!(
            "default fit with the check, {} maneuvers x {} coefficients ({} iterations, {threads} threads)",
            res.maneuvers.len(),
            res.coefficients().count(),
            res.iterations
        );
    }
    let fig = |name: String, mut v: Vec<f64>, target_s: Option<f64>| {
        v.sort_by(f64::total_cmp);
        Figure { name, median_s: v[v.len() / 2], min_s: v[0], operations_per_batch: 1, batches: v.len(), target_s }
    };
    out.push(fig(
        "one fit iteration (sensitivities, steps, normal equations, noise)".into(),
        per_iteration,
        Some(0.15),
    ));
    out.push(fig(check_label, checks, Some(1.0)));
    out.push(fig(label, walls, Some(2.0)));
    // The phases of the median run.
    profiles.sort_by(|a, b| a.0.total_cmp(&b.0));
    let profile = profiles.swap_remove(profiles.len() / 2).1;
    shares.sort_by(f64::total_cmp);
    input_shares.sort_by(f64::total_cmp);
    Ok((out, profile, shares[shares.len() / 2], input_shares[input_shares.len() / 2]))
}

/// The filter-error fit of `record` and the output-error fit of the same
/// record after it, once each: their figures and the time ratio (filter error
/// over output error).
fn filter_fits(record: &std::path::Path) -> anyhow::Result<(Vec<Figure>, f64)> {
    let record = read_checked(record)?;
    let mut spec = uh1h_fit::fit::FitSpec::default_spec()?;
    spec.options.method = uh1h_fit::fit::spec::Method::FilterError;
    let setup = uh1h_fit::fit::setup(&record, None, None, None, None)?;
    let mut out = Vec::new();
    let start = Instant::now();
    let res = uh1h_fit::fit::run(
        &record,
        &setup.detection.maneuvers,
        &uh1h_fit::tm73254::Tm73254::for_record(&record),
        &setup.base,
        &spec,
        Vec::new(),
    )?;
    let s = start.elapsed().as_secs_f64();
    out.push(Figure::once(
        format!(
            "filter-error fit, {} maneuvers ({} iterations, {} estimates of R{})",
            res.maneuvers.len(),
            res.iterations,
            res.filter.as_ref().map_or(0, |f| f.updates),
            if res.converged() { "" } else { ", NOT converged" }
        ),
        s,
        Some(30.0),
    ));
    // The output-error fit of the same record, one after the other.
    let mut oe_spec = spec.clone();
    oe_spec.options.method = uh1h_fit::fit::spec::Method::OutputError;
    let start = Instant::now();
    let oe_res = uh1h_fit::fit::run(
        &record,
        &setup.detection.maneuvers,
        &uh1h_fit::tm73254::Tm73254::for_record(&record),
        &setup.base,
        &oe_spec,
        Vec::new(),
    )?;
    let oe_s = start.elapsed().as_secs_f64();
    out.push(Figure::once(
        format!(
            "output-error fit of the same record ({} iterations{})",
            oe_res.iterations,
            if oe_res.converged() { "" } else { ", NOT converged" }
        ),
        oe_s,
        None,
    ));
    Ok((out, s / oe_s))
}

fn write_hour(dir: &std::path::Path) -> Result<(PathBuf, PathBuf), std::io::Error> {
    use std::io::Write as _;
    use uh1h_fit::record::channels::Channel;
    use uh1h_fit::record::export::format_value;
    let err = |e: mcap::McapError| std::io::Error::other(e.to_string());
    let mcap_path = dir.join("hour.mcap");
    let csv_path = dir.join("hour.csv");
    let n = 360_000usize;
    let value = |ch: Channel, t: f64| -> f64 {
        let k = Channel::ALL.iter().position(|c| *c == ch).unwrap_or(0) as f64;
        let base = match ch {
            Channel::CollectiveIn => 4.0,
            Channel::Az => -9.8,
            Channel::Airspeed => 30.0,
            Channel::Altitude => 300.0,
            _ => 0.0,
        };
        base + 0.05 * (0.3 * t + k).sin() + 0.01 * (7.1 * t + 2.0 * k).sin()
    };
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .emit_chunk_indexes(false)
        .create(std::io::BufWriter::new(std::fs::File::create(&mcap_path)?))
        .map_err(err)?;
    let mut ids = Vec::new();
    for topic in Channel::TOPICS {
        let s = w.add_schema(topic.trim_start_matches('/'), "jsonschema", b"{}").map_err(err)?;
        ids.push(w.add_channel(s, topic, "json", &Default::default()).map_err(err)?);
    }
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path)?);
    write!(csv, "time_s")?;
    for c in Channel::ALL {
        write!(csv, ",{}", c.name())?;
    }
    writeln!(csv)?;
    let mut buf = String::new();
    for i in 0..n {
        let t_ns = 1_000_000_000_000u64 + i as u64 * 10_000_000;
        let t = t_ns as f64 * 1e-9;
        for (k, topic) in Channel::TOPICS.iter().enumerate() {
            buf.clear();
            buf.push('{');
            for (j, c) in Channel::ALL.iter().filter(|c| c.topic() == *topic).enumerate() {
                if j > 0 {
                    buf.push(',');
                }
                buf.push_str(&format!("\"{}\":{}", c.name(), format_value(*c, value(*c, t))));
            }
            buf.push('}');
            let header = mcap::records::MessageHeader {
                channel_id: ids[k],
                sequence: i as u32,
                log_time: t_ns,
                publish_time: t_ns,
            };
            w.write_to_known_channel(&header, buf.as_bytes()).map_err(err)?;
        }
        write!(csv, "{t}")?;
        for c in Channel::ALL {
            write!(csv, ",{}", format_value(c, value(c, t)))?;
        }
        writeln!(csv)?;
    }
    w.finish().map_err(err)?;
    csv.flush()?;
    Ok((mcap_path, csv_path))
}

/// One hour of a ROS 2 bag stamped from the epoch, as a robot's recorder writes
/// it: `sensor_msgs/msg/Imu` at 100 Hz, the controls as
/// `sensor_msgs/msg/JointState` positions (metres) at 50 Hz, and a
/// `std_msgs/msg/String` marker a minute; written to `dir` with the channel map
/// that reads it.  Returns (bag, map).
fn write_ros2_hour(dir: &std::path::Path) -> Result<(PathBuf, PathBuf), std::io::Error> {
    use re_cdr::{CdrWriter, LittleEndian};
    use uh1h_fit::ingest::ros::IMU_SCHEMA_TEXT;
    let err = |e: mcap::McapError| std::io::Error::other(e.to_string());
    let bag = dir.join("hour-ros2.mcap");
    let map = dir.join("hour-ros2.map.toml");
    const HEADER: &str = "================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
    let joint_state = format!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{HEADER}"
    );
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .emit_chunk_indexes(false)
        .create(std::io::BufWriter::new(std::fs::File::create(&bag)?))
        .map_err(err)?;
    let s_imu = w.add_schema("sensor_msgs/msg/Imu", "ros2msg", IMU_SCHEMA_TEXT.as_bytes()).map_err(err)?;
    let s_js = w.add_schema("sensor_msgs/msg/JointState", "ros2msg", joint_state.as_bytes()).map_err(err)?;
    let s_str = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data\n").map_err(err)?;
    let c_imu = w.add_channel(s_imu, "/imu/data", "cdr", &Default::default()).map_err(err)?;
    let c_js = w.add_channel(s_js, "/controls/joints", "cdr", &Default::default()).map_err(err)?;
    let c_str = w.add_channel(s_str, "/maneuver", "cdr", &Default::default()).map_err(err)?;
    let t0_ns: u64 = 1_797_033_600_000_000_000;
    let joints = ["collective", "longitudinal", "lateral", "pedal"];
    let mut buf = Vec::new();
    let mut sequence = 0u32;
    let mut write =
        |w: &mut mcap::Writer<_>, channel_id: u16, t_ns: u64, body: &dyn Fn(&mut CdrWriter<'_, LittleEndian>)| {
            buf.clear();
            let mut c = CdrWriter::<LittleEndian>::new(&mut buf);
            body(&mut c);
            let data = [&[0u8, 1, 0, 0][..], &buf].concat();
            sequence += 1;
            let header = mcap::records::MessageHeader { channel_id, sequence, log_time: t_ns, publish_time: t_ns };
            w.write_to_known_channel(&header, &data).map_err(err)
        };
    let header = |c: &mut CdrWriter<'_, LittleEndian>, t_ns: u64| {
        c.write_i32((t_ns / 1_000_000_000) as i32);
        c.write_u32((t_ns % 1_000_000_000) as u32);
        c.write_string("imu_link");
    };
    for i in 0..360_000u64 {
        let t_ns = t0_ns + i * 10_000_000;
        let t = i as f64 * 0.01;
        let wave = |k: f64| 0.05 * (0.3 * t + k).sin() + 0.01 * (7.1 * t + 2.0 * k).sin();
        write(&mut w, c_imu, t_ns, &|c| {
            header(c, t_ns);
            for v in [0.0, 0.0, wave(5.0), 1.0] {
                c.write_f64(v);
            }
            for _ in 0..9 {
                c.write_f64(0.0);
            }
            for v in [wave(1.0), wave(2.0), wave(3.0)] {
                c.write_f64(v);
            }
            for _ in 0..9 {
                c.write_f64(0.0);
            }
            for v in [wave(4.0), wave(6.0), -9.8 + wave(7.0)] {
                c.write_f64(v);
            }
            for _ in 0..9 {
                c.write_f64(0.0);
            }
        })?;
        if i % 2 == 0 {
            write(&mut w, c_js, t_ns, &|c| {
                header(c, t_ns);
                c.write_sequence_length(4);
                for j in joints {
                    c.write_string(j);
                }
                c.write_sequence_length(4);
                for (k, base) in [4.0, 0.0, 0.0, 0.0].iter().enumerate() {
                    c.write_f64((base + wave(8.0 + k as f64)) * 0.0254);
                }
                c.write_sequence_length(0);
                c.write_sequence_length(0);
            })?;
        }
        if i % 6000 == 3000 {
            let start = (t_ns - t0_ns) as f64 * 1e-9 + t0_ns as f64 * 1e-9;
            let marker = format!(
                r#"{{"name":"tp{:03}","condition":"hover","axis":"lateral","start_s":{start},"end_s":{}}}"#,
                i / 6000,
                start + 20.0
            );
            write(&mut w, c_str, t_ns, &|c| c.write_string(&marker))?;
        }
    }
    w.finish().map_err(err)?;
    let mut text = String::from("# The channel map of the ROS 2 benchmark bag.\n");
    for (name, field, unit, scale) in [
        ("p_rad_s", "angular_velocity.x", "rad/s", 1.0),
        ("q_rad_s", "angular_velocity.y", "rad/s", -1.0),
        ("r_rad_s", "angular_velocity.z", "rad/s", -1.0),
        ("ax_m_s2", "linear_acceleration.x", "m/s^2", 1.0),
        ("ay_m_s2", "linear_acceleration.y", "m/s^2", -1.0),
        ("az_m_s2", "linear_acceleration.z", "m/s^2", -1.0),
        ("phi_rad", "orientation.roll", "rad", 1.0),
        ("theta_rad", "orientation.pitch", "rad", -1.0),
    ] {
        text.push_str(&format!(
            "[[channel]]\nname = \"{name}\"\ntopic = \"/imu/data\"\nfield = \"{field}\"\nunit = \"{unit}\"\nscale = {scale:?}\ntime = \"header\"\n"
        ));
    }
    for (name, joint) in [
        ("collective_in", "collective"),
        ("long_cyclic_in", "longitudinal"),
        ("lat_cyclic_in", "lateral"),
        ("pedal_in", "pedal"),
    ] {
        text.push_str(&format!(
            "[[channel]]\nname = \"{name}\"\ntopic = \"/controls/joints\"\nfield = \"position[name == '{joint}']\"\nunit = \"m\"\n"
        ));
    }
    std::fs::write(&map, text)?;
    Ok((bag, map))
}

/// A linear model's fit of a few maneuvers takes well under a second.
const LINEAR_FIT_TARGET_S: f64 = 1.0;

/// The shipped derivative model (`fits/models/uh1h-longitudinal-60kt.toml`)
/// fitted `runs` times to `record`'s 60 kt longitudinal and collective
/// maneuvers by output error: the median time of one fit, the record read and
/// its maneuvers found once before.
fn linear_fit(record: &std::path::Path, runs: usize) -> anyhow::Result<Figure> {
    use std::sync::Arc;
    use uh1h_fit::linear::{LinearModel, ModelFile};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/models/uh1h-longitudinal-60kt.toml");
    let file = Arc::new(ModelFile::load(&path)?);
    let options = IngestOptions { required: file.channels(), uh1h_limits: false, ..IngestOptions::default() };
    let record = read_file(record, &options)?;
    let maneuvers = uh1h_fit::record::maneuver::detect_all(&record).maneuvers;
    let spec = uh1h_fit::linear::spec::fit_spec(&file)?;
    let model = LinearModel::for_record(file, &record, &maneuvers);
    let mut times = Vec::new();
    let mut n = 0;
    for _ in 0..runs.max(1) {
        let start = Instant::now();
        let r = uh1h_fit::fit::run(&record, &maneuvers, &model, &model.start(), &spec, Vec::new())?;
        times.push(start.elapsed().as_secs_f64());
        n = r.maneuvers.len();
        anyhow::ensure!(r.converged(), "the derivative model's fit did not converge: {}", r.termination());
    }
    times.sort_by(f64::total_cmp);
    let mut f = Figure::once(
        format!("derivative model fit (model file, 15 derivatives, {n} maneuvers)"),
        times[times.len() / 2],
        Some(LINEAR_FIT_TARGET_S),
    );
    f.min_s = times[0];
    f.batches = times.len();
    Ok(f)
}
