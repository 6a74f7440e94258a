//! Measured speed of the hot paths, for `uh1h-fit bench`.  Each figure is the
//! median of several timed batches on one thread.

use std::hint::black_box;
use std::time::Instant;

use serde::Serialize;

use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::dynamics::sim::{SimOptions, Step, StepInputs, simulate, simulate_outputs};
use uh1h_fit::dynamics::trim::{TrimError, TrimRequest, trim};
use uh1h_fit::model::ModelError;
use uh1h_fit::model::Uh1h;
use uh1h_fit::state::Axis;

/// Errors of setting a benchmark up.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Trim(#[from] TrimError),
    #[error(transparent)]
    Fit(#[from] uh1h_fit::fit::FitError),
    #[error(transparent)]
    Review(#[from] uh1h_fit::review::ReviewError),
    #[error(transparent)]
    Compat(#[from] uh1h_fit::compat::CompatError),
    #[error("{0}")]
    Setup(String),
}

/// One measured figure.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    pub name: String,
    /// Median time of one operation, s.
    pub median_s: f64,
    /// Fastest batch's time per operation, s.
    pub min_s: f64,
    pub operations_per_batch: usize,
    pub batches: usize,
    /// A target, if the figure has one, s.
    pub target_s: Option<f64>,
}

impl Figure {
    /// One timed run as a figure.
    pub fn once(name: impl Into<String>, seconds: f64, target_s: Option<f64>) -> Figure {
        Figure { name: name.into(), median_s: seconds, min_s: seconds, operations_per_batch: 1, batches: 1, target_s }
    }

    pub fn meets_target(&self) -> Option<bool> {
        self.target_s.map(|t| self.median_s <= t)
    }
}

/// Time `op` in `batches` batches of `per_batch` calls.
pub fn measure<F: FnMut()>(name: &str, batches: usize, per_batch: usize, target_s: Option<f64>, mut op: F) -> Figure {
    op(); // warm up
    let mut per_op: Vec<f64> = (0..batches)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..per_batch {
                op();
            }
            start.elapsed().as_secs_f64() / per_batch as f64
        })
        .collect();
    per_op.sort_by(f64::total_cmp);
    Figure {
        name: name.to_string(),
        median_s: per_op[per_op.len() / 2],
        min_s: per_op[0],
        operations_per_batch: per_batch,
        batches,
        target_s,
    }
}

/// The model benchmarks: one evaluation, one 12 s maneuver at 0.01 s.
pub fn model_figures(c: &Coefficients, quick: bool) -> Result<Vec<Figure>, BenchError> {
    let scale = if quick { 10 } else { 1 };
    let mut figures = Vec::new();
    for (label, req) in [("60 kt", TrimRequest::level(101.27)), ("hover", TrimRequest::hover())] {
        let model = Uh1h::at_condition(c, req.airspeed_ft_s / uh1h_fit::record::channels::FT_S_PER_KT, 0.0)?;
        let t = trim(&model, &req)?;
        let lambda = t.evaluation.main_rotor.lambda;
        let env = t.environment;
        let mut x = t.state;
        x.p_rad_s = 0.05;
        x.q_rad_s = -0.03;
        figures.push(measure(&format!("model evaluation ({label})"), 9, 100_000 / scale, None, || {
            let e = model.evaluate(black_box(&x), black_box(&t.controls), &env, black_box(lambda));
            black_box(e.ok());
        }));
        let inputs = StepInputs::hold(t.controls).with_step(Step { axis: Axis::Lateral, amount_in: 1.0, t_s: 1.0 });
        let opts = SimOptions::default();
        let sys = uh1h_fit::tm73254::Uh1hSystem::new(model.clone(), env);
        let x0 = t.state.to_array();
        let mut out = uh1h_fit::system::Rows::default();
        figures.push(measure(
            &format!("12 s maneuver, dt 0.01 s, outputs only ({label})"),
            9,
            200 / scale,
            Some(1e-3),
            || {
                let r = simulate_outputs(&sys, black_box(&x0), lambda, &inputs, 0.0, 1200, &opts, &mut out);
                black_box(r.ok());
            },
        ));
        figures.push(measure(
            &format!("12 s maneuver, dt 0.01 s, full trajectory ({label})"),
            9,
            100 / scale,
            None,
            || {
                let r = simulate(&sys, black_box(&x0), lambda, &inputs, 0.0, 1200, &opts);
                black_box(r.ok());
            },
        ));
    }
    let req = TrimRequest::level(101.27);
    let model = Uh1h::at_condition(c, 60.0, 0.0)?;
    figures.push(measure("trim at 60 kt", 9, 20 / scale.min(2), None, || {
        black_box(trim(&model, black_box(&req)).ok());
    }));
    Ok(figures)
}

/// One hour of every channel at 100 Hz in the record convention, written to `dir`
/// as MCAP and CSV (the ingest benchmark's input).  Returns the two paths.
pub fn write_hour(dir: &std::path::Path) -> Result<(std::path::PathBuf, std::path::PathBuf), std::io::Error> {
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
pub fn write_ros2_hour(dir: &std::path::Path) -> Result<(std::path::PathBuf, std::path::PathBuf), std::io::Error> {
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

/// The fit benchmarks on a record (the shipped sample): the whole default fit
/// (wall time, every thread), and its parts: one maneuver's simulation (one
/// thread), one sensitivity matrix by forward differences and one by the
/// variational equations as the iterations use it (every thread), and the wall
/// time per iteration; the data compatibility check before it, and its share
/// (the check's time over the rest of the fit's).
pub fn fit_figures(
    record: &uh1h_fit::record::FlightRecord,
    spec: &uh1h_fit::fit::FitSpec,
    base: &Coefficients,
    quick: bool,
) -> Result<(Vec<Figure>, uh1h_fit::lsq::profile::Profile, f64, f64), BenchError> {
    use uh1h_fit::fit::OutputErrorProblem;
    use uh1h_fit::lsq::Difference;
    let maneuvers = uh1h_fit::record::maneuver::detect(record);
    let selected: Vec<_> = uh1h_fit::fit::select(&maneuvers, spec).into_iter().cloned().collect();
    if selected.is_empty() {
        return Err(BenchError::Setup(format!("no maneuvers of the spec in {}", record.source)));
    }
    let threads = rayon::current_num_threads();
    let tm = uh1h_fit::tm73254::Tm73254::for_record(record);
    let problem = OutputErrorProblem::new(record, &selected, tm, base.clone(), spec)?;
    let theta = problem.initial();
    let longest = (0..problem.maneuvers.len()).max_by_key(|&m| problem.maneuvers[m].n).unwrap_or(0);
    let n_samples = problem.maneuvers[longest].n;
    let model = problem.model_for(&theta, longest)?;
    let mut out = Vec::new();
    let mut err = None;
    out.push(measure(
        &format!("maneuver simulation with its trim ({n_samples} samples)"),
        if quick { 3 } else { 9 },
        if quick { 5 } else { 20 },
        None,
        || {
            if let Err(e) = problem.predict_maneuver(&model, &theta, longest) {
                err = Some(e);
            }
        },
    ));
    let before = problem.simulations.load(std::sync::atomic::Ordering::Relaxed);
    let mut jac_err = None;
    let mut jac = measure("", if quick { 1 } else { 3 }, 1, None, || {
        if let Err(e) = problem.jacobian_by_differences(&theta, Difference::Forward) {
            jac_err = Some(e);
        }
    });
    let sims = (problem.simulations.load(std::sync::atomic::Ordering::Relaxed) - before) / (jac.batches as u64 + 1);
    jac.name = format!("sensitivity matrix, forward ({sims} simulations, {threads} threads)");
    out.push(jac);
    let before = problem.simulations.load(std::sync::atomic::Ordering::Relaxed);
    let mut var = measure("", if quick { 1 } else { 3 }, 1, None, || {
        if let Err(e) = problem.jacobian_variational(&theta, Difference::Forward) {
            jac_err = Some(e);
        }
    });
    let passes = (problem.simulations.load(std::sync::atomic::Ordering::Relaxed) - before) / (var.batches as u64 + 1);
    var.name = format!("sensitivity matrix, variational ({passes} passes, {threads} threads)");
    out.push(var);
    if let Some(e) = err.or(jac_err) {
        return Err(e.into());
    }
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
        let layout =
            uh1h_fit::review::recording::fit_layout(&outputs, &uh1h_fit::fit::windows(record, &maneuvers, spec));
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
        logged.map_err(|_| BenchError::Setup("the recording's thread panicked".into()))??;
        reported?;
        res.profile.add("report", watch.stop(0));
        let wall = start.elapsed().as_secs_f64();
        std::fs::remove_dir_all(&dir).ok();
        // A fit that stopped early is no figure against the target.
        if !res.converged() {
            return Err(BenchError::Setup(format!(
                "the fit of {} did not converge ({}): no timing",
                record.source,
                res.termination()
            )));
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

/// `path` read and made ready as `fit` makes a record ready: its data
/// compatibility checked and its scale factors and delays corrected (a record
/// with instrument errors is otherwise fitted as no user would fit it).
pub fn read_checked(path: &std::path::Path) -> anyhow::Result<uh1h_fit::record::FlightRecord> {
    let record = uh1h_fit::ingest::read_file(path, &uh1h_fit::ingest::IngestOptions::default())?;
    Ok(uh1h_fit::compat::prepare(record)?.0)
}

/// The filter-error method on `record`: one plain simulation of its longest
/// maneuver, the same maneuver's filtered prediction with its gain kept, the
/// gain alone, and the default spec's filter-error fit (once).
/// The filter-error method on `record`: its parts, its fit, and the output-error
/// fit of the same record after it; with the fits' time ratio (filter error over
/// output error).
pub fn filter_figures(record: &std::path::Path, quick: bool) -> anyhow::Result<(Vec<Figure>, f64)> {
    use uh1h_fit::fit::{FilterErrorProblem, OutputErrorProblem};
    let record = read_checked(record)?;
    let mut spec = uh1h_fit::fit::FitSpec::default_spec()?;
    spec.options.method = uh1h_fit::fit::spec::Method::FilterError;
    let setup = uh1h_fit::fit::setup(&record, None, None, None, None)?;
    let selected: Vec<_> = uh1h_fit::fit::select(&setup.detection.maneuvers, &spec).into_iter().cloned().collect();
    let problem = FilterErrorProblem::new(OutputErrorProblem::new(
        &record,
        &selected,
        uh1h_fit::tm73254::Tm73254::for_record(&record),
        setup.base.clone(),
        &spec,
    )?)?;
    let oe = &problem.oe;
    let theta = oe.initial();
    let longest = (0..oe.maneuvers.len()).max_by_key(|&m| oe.maneuvers[m].n).unwrap_or(0);
    let model = oe.model_for(&theta, longest)?;
    let trim = oe.trim_maneuver(&model, longest)?;
    let n = oe.maneuvers[longest].n;
    let (batches, per) = if quick { (3, 5) } else { (9, 20) };
    let mut err = None;
    let mut out = Vec::new();
    // R at the record's own noise (any positive R gives the same work).
    let r: Vec<f64> = oe.noise_sigma.iter().map(|s| if s.is_finite() && *s > 0.0 { s * s } else { 1e-4 }).collect();
    problem.set_filter_noise(&r, false);
    out.push(measure(&format!("plain simulation of a maneuver ({n} samples)"), batches, per, None, || {
        if let Err(e) = problem.predict_trimmed(&model, &trim, &theta, longest) {
            err = Some(e);
        }
    }));
    problem.set_filter_noise(&r, true);
    out.push(measure("the same, filtered (the gain kept)", batches, per, None, || {
        if let Err(e) = problem.predict_trimmed(&model, &trim, &theta, longest) {
            err = Some(e);
        }
    }));
    out.push(measure("its steady-state gain (linearisation, Riccati by doubling)", batches, per, None, || {
        if let Err(e) = problem.solve_gain(&model, &trim, &theta, longest) {
            err = Some(e);
        }
    }));
    if let Some(e) = err {
        return Err(e.into());
    }
    // The target: twice the plain simulation.
    let with_gain = out[1].median_s + out[2].median_s;
    out.push(Figure {
        name: format!("filtered prediction with its gain ({:.2} x the plain one)", with_gain / out[0].median_s),
        median_s: with_gain,
        min_s: out[1].min_s + out[2].min_s,
        operations_per_batch: 1,
        batches: 1,
        target_s: Some(2.0 * out[0].median_s),
    });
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

/// The default flight test (steps, doublets and 3-2-1-1s at hover and 60 kt)
/// flown with the sample truth, its maneuvers repeated (renamed) until the
/// record holds at least `seconds` of data: a time-domain record as long as
/// another, read back as the tool reads a file.
pub fn flight_test_as_long_as(seconds: f64) -> anyhow::Result<uh1h_fit::record::FlightRecord> {
    let truth = uh1h_fit::coeffs::Coefficients::load(std::path::Path::new("flightdata/sample-truth.toml"))?;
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
            &uh1h_fit::ingest::IngestOptions::default(),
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
pub fn freq_fit(record: &std::path::Path) -> anyhow::Result<(f64, u64, f64)> {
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

/// The frequency responses of the first sweep of `record` (flight: spectral
/// matrices of 4 controls and its outputs over the composite windows, the
/// conditioned responses), and the linearised model's response at 100
/// frequencies.
pub fn freq_figures(record: &std::path::Path, quick: bool) -> anyhow::Result<Vec<Figure>> {
    use uh1h_fit::freq::sweep;
    let r = uh1h_fit::ingest::read_file(record, &uh1h_fit::ingest::IngestOptions::default())?;
    let setup = uh1h_fit::fit::setup(&r, None, None, None, None)?;
    let m = setup
        .detection
        .maneuvers
        .iter()
        .find(|m| m.shape == uh1h_fit::record::maneuver::Shape::Sweep)
        .ok_or_else(|| anyhow::anyhow!("{}: no frequency sweep to measure", record.display()))?;
    let data = sweep::prepare(&r, m)?;
    let f = sweep::grid();
    let batches = if quick { 3 } else { 9 };
    let span = data.controls[0].len() as f64 * data.dt_s;
    let mut out = vec![measure(
        &format!("frequency responses of a {span:.0} s sweep ({} outputs, {} freq.)", data.outputs.len(), f.len()),
        batches,
        1,
        Some(0.05),
        || {
            std::hint::black_box(sweep::flight_responses(&data, &f));
        },
    )];
    let model = uh1h_fit::model::Uh1h::at_condition(&setup.base, m.condition.nominal_kt().unwrap_or(0.0), 0.0)?;
    let t = uh1h_fit::dynamics::trim::trim(&model, &data.request)?;
    let ls = uh1h_fit::dynamics::linearize::linear_system(
        &uh1h_fit::tm73254::Uh1hSystem::new(model.clone(), t.environment),
        &t.state.to_array(),
        &t.controls.to_array(),
        t.evaluation.main_rotor.lambda,
    )?;
    let f100 = uh1h_fit::freq::log_grid(0.05, 5.0, 100);
    let output = sweep::outputs_of(m.axis)[0];
    out.push(measure("linearised model's response at 100 frequencies", batches, 10, Some(0.005), || {
        std::hint::black_box(sweep::linear_response(&ls, output, m.axis, &f100));
    }));
    Ok(out)
}
