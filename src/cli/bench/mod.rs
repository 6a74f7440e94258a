//! `uh1h-fit bench`: measure the speed of the hot paths and print the figures.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
mod figures;

use figures::{Figure, model_figures, write_hour};
use uh1h_fit::ingest::{IngestOptions, read_file};

use super::common::ModelArgs;

/// Measure the model evaluation, a 12 s maneuver, the trim, the ingest of an hour
/// of 100 Hz data, the default fit of the sample record, its trade-off front and
/// the searches,
/// the frequency responses of a sweep, and print the figures (median of repeated batches, one thread unless said)
/// against their targets.
#[derive(Debug, Args)]
pub struct BenchCommand {
    #[command(flatten)]
    model: ModelArgs,
    /// Fewer repetitions (a smoke run).
    #[arg(long)]
    quick: bool,
    /// Also measure ingest of one hour of every channel at 100 Hz, as MCAP, CSV and
    /// a ROS 2 bag (writes ~0.5 GB of temporary files; peak memory measured in a
    /// child process).
    #[arg(long)]
    ingest: bool,
    /// Also measure the default fit of a flight record and its parts (a maneuver's
    /// simulation, a sensitivity matrix, an iteration).
    #[arg(long)]
    fit: bool,
    /// The record of the fit benchmark.
    #[arg(long, value_name = "FILE", default_value = "flightdata/sample-flight.mcap")]
    fit_record: PathBuf,
    /// Also trace the hover / forward-flight trade-off front of the fit record
    /// with 9 points (`uh1h-fit pareto`), once.
    #[arg(long)]
    pareto: bool,
    /// Also measure the frequency responses of a sweep and of the linearised
    /// model (`uh1h-fit freq`), and the frequency-domain fit of the sweep record
    /// against the plain fit of a flight test as long (the default plan flown
    /// with the sample truth, its maneuvers repeated), one after the other.
    #[arg(long)]
    freq: bool,
    /// The record of the frequency-response benchmark.
    #[arg(long, value_name = "FILE", default_value = "flightdata/sweep-flight.mcap")]
    freq_record: PathBuf,
    /// Also measure the filter-error method: a filtered prediction (with and
    /// without its gain) against a plain simulation, and the filter-error fit of
    /// a record flown in turbulence against its output-error fit, one after the
    /// other.
    #[arg(long)]
    filter: bool,
    /// The record of the filter-error benchmark.
    #[arg(long, value_name = "FILE", default_value = "flightdata/turbulent-flight.mcap")]
    filter_record: PathBuf,
    /// Also measure the structure search (`fit --find-structure`) of the fit
    /// record against its plain fit, one after the other, once each.
    #[arg(long)]
    structure: bool,
    /// Also measure the schedule search (`fit --find-schedule`) of the schedule
    /// record: its plain fit, then the search from it, once each.
    #[arg(long)]
    schedule: bool,
    /// The record of the schedule-search benchmark.
    #[arg(long, value_name = "FILE", default_value = "flightdata/speed-mismatch.mcap")]
    schedule_record: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Internal: read one record and report the time (the ingest benchmark's child).
#[derive(Debug, Args)]
pub struct IngestProbeCommand {
    file: PathBuf,
    /// The channel map to read it with.
    #[arg(long)]
    map: Option<PathBuf>,
}

impl IngestProbeCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let start = Instant::now();
        let mut opts = IngestOptions::default();
        if let Some(m) = &self.map {
            opts.channel_map = uh1h_fit::ingest::ChannelMap::load(m)?;
        }
        let r = read_file(&self.file, &opts)?;
        println!("{} {}", start.elapsed().as_secs_f64(), r.len());
        Ok(ExitCode::SUCCESS)
    }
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
    let exe = std::env::current_exe().context("locating the uh1h-fit executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("ingest-probe").arg(file);
    if let Some(m) = map {
        cmd.arg("--map").arg(m);
    }
    let child = cmd.stdout(std::process::Stdio::piped()).spawn().context("starting the ingest probe")?;
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value to be filled in by wait4.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waiting for our own child, with valid pointers.
    let rc = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    anyhow::ensure!(rc == pid, "waiting for the ingest probe failed");
    anyhow::ensure!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "the ingest probe failed on {}",
        file.display()
    );
    let mut out = String::new();
    use std::io::Read as _;
    if let Some(mut s) = child.stdout {
        s.read_to_string(&mut out).ok();
    }
    let secs: f64 = out.split_whitespace().next().and_then(|s| s.parse().ok()).context("the probe's output")?;
    Ok((secs, usage.ru_maxrss as u64 * 1024))
}

impl BenchCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let c = self.model.coefficients()?;
        let mut figures: Vec<Figure> = model_figures(&c, self.quick)?;
        let mut memory = Vec::new();
        let mut profile = None;
        // (the data compatibility check's time over the rest of the default fit's)
        let mut compat_share = None;
        // (the inputs' noise's time over the rest of the default fit's)
        let mut input_noise_share = None;
        if self.fit {
            let record = read_file(&self.fit_record, &IngestOptions::default())?;
            let spec = uh1h_fit::fit::FitSpec::default_spec()?;
            let base = uh1h_fit::coeffs::loading::with_loading(
                &uh1h_fit::coeffs::Coefficients::baseline()?,
                record.metadata.gross_weight_lb,
                record.metadata.cg_station_in,
            )?;
            let (f, p, share, inputs) = figures::fit_figures(&record, &spec, &base, self.quick)?;
            figures.extend(f);
            profile = Some(p);
            compat_share = Some(share);
            input_noise_share = Some(inputs);
        }
        let mut pareto_ratio = None;
        if self.pareto {
            // The plain fit of the same record, the front's reference.
            let (record, setup, _, plain_s) = plain_fit(&self.fit_record)?;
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
            let (record, setup, fit, plain_s) = plain_fit(&self.fit_record)?;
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
            let (record, setup, fit, plain_s) = plain_fit(&self.schedule_record)?;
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
            // The same search refitting every candidate, as it did before the
            // score test screened them: its time, and whether it agrees.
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
            figures.extend(figures::freq_figures(&self.freq_record, self.quick)?);
            // The frequency-domain fit of the sweep record against the plain
            // time-domain fit of a record of the same length (the default flight
            // test flown with the sample truth until it is as long), one after
            // the other.
            let (fit_s, iterations, sweep_s) = figures::freq_fit(&self.freq_record)?;
            let long = figures::flight_test_as_long_as(sweep_s)?;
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
            let (f, ratio) = figures::filter_figures(&self.filter_record, self.quick)?;
            figures.extend(f);
            filter_ratio = Some(ratio);
        }
        if self.ingest {
            let dir = tempfile_dir()?;
            let (mcap, csv) = write_hour(&dir).context("writing the benchmark's hour of data")?;
            let (bag, map) = figures::write_ros2_hour(&dir).context("writing the benchmark's hour of ROS 2 data")?;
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
            let mem: Vec<_> = memory
                .iter()
                .map(|(l, b)| serde_json::json!({"format": l, "peak_rss_bytes": b, "target_bytes": 200_000_000}))
                .collect();
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({
                    "figures": figures, "ingest_memory": mem, "fit_phases": profile,
                    "compat_share_of_fit": compat_share, "compat_share_target": COMPAT_SHARE_TARGET,
                    "input_noise_share_of_fit": input_noise_share, "input_noise_share_target": INPUT_NOISE_SHARE_TARGET,
                    "structure_search_over_fit": structure_ratio, "structure_search_target": STRUCTURE_RATIO_TARGET,
                    "find_schedule_over_fit": schedule_ratio, "find_schedule_target": SCHEDULE_RATIO_TARGET,
                    "pareto_over_fit": pareto_ratio, "pareto_target": PARETO_RATIO_TARGET,
                    "filter_error_over_output_error": filter_ratio, "filter_error_target": FILTER_RATIO_TARGET,
                    "frequency_fit_over_fit": freq_fit_ratio, "frequency_fit_target": FREQ_FIT_RATIO_TARGET,
                }))?
            );
            return Ok(ExitCode::SUCCESS);
        }
        println!("uh1h-fit {} bench ({})", env!("CARGO_PKG_VERSION"), build_profile());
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
        Ok(ExitCode::SUCCESS)
    }
}

/// Read `path`, check its data compatibility and correct it as `fit` and
/// `pareto` do, set it up for the default fit and fit it: the record, its
/// setup, the fit and the fit's seconds (a search's or the front's reference).
fn plain_fit(
    path: &std::path::Path,
) -> anyhow::Result<(uh1h_fit::record::FlightRecord, uh1h_fit::fit::Setup, uh1h_fit::fit::FitResult, f64)> {
    let record = figures::read_checked(path)?;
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

/// The build the figures come from: the release profile, or the dev profile
/// (which optimises this crate but not its dependencies).
fn build_profile() -> &'static str {
    let exe = std::env::current_exe().unwrap_or_default();
    if exe.components().any(|c| c.as_os_str() == "release") {
        "release build"
    } else {
        "dev build: this crate optimised, its dependencies not; figures from `cargo build --release` are the ones to compare"
    }
}

fn tempfile_dir() -> anyhow::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("uh1h-fit-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}
