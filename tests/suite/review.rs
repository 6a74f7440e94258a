//! The review of a fit: the Rerun recording read back with rerun's decoder, the
//! report against its committed snapshot, the plots.

use std::path::Path;

use uh1h_fit::fit::{self, FitResult, FitSpec};
use uh1h_fit::ingest::{IngestOptions, read_file};
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::channels::Channel;
use uh1h_fit::record::maneuver::detect;
use uh1h_fit::review::recording::{self, FitProgress, Recording, Sinks, read_rrd};
use uh1h_fit::review::{RunDir, report};

use super::common::start;

const SAMPLE: &str = "flightdata/sample-flight.mcap";

fn sample() -> FlightRecord {
    // Relative to the package root (the working directory of `cargo test`), as a
    // user would name it: the report quotes the path.
    read_file(Path::new(SAMPLE), &IngestOptions::default()).unwrap()
}

/// A fit of two 60 kt steps and two hover steps, three coefficients: quick.
fn small_fit(r: &FlightRecord, observers: Vec<Box<dyn uh1h_fit::lsq::observe::FitObserver>>) -> FitResult {
    let spec = small_spec();
    let res = fit::run(r, &detect(r), &uh1h_fit::tm73254::Tm73254::for_record(r), &start(r), &spec, observers).unwrap();
    assert!(res.converged(), "{}", res.termination());
    res
}

fn small_spec() -> FitSpec {
    FitSpec::from_toml_str(include_str!("../fixtures/quick-spec.toml"), "review test spec").unwrap()
}

#[test]
fn the_fit_recording_reads_back_with_every_entity_timeline_and_value() {
    let r = sample();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run/fit.rrd");
    let sinks = Sinks { save: Some(path.clone()), ..Default::default() };
    let layout =
        recording::fit_layout(&[Channel::P], &Channel::CONTROLS, &fit::windows(&r, &detect(&r), &small_spec()));
    let rec = Recording::start("fit test", &sinks, layout).unwrap();
    let res = small_fit(&r, vec![Box::new(FitProgress::new(rec.stream()))]);
    recording::log_fit(rec.stream(), &res).unwrap();
    assert_eq!(rec.finish().unwrap().as_deref(), Some(path.as_path()));
    // Only the finished file is left in the run folder.
    let names: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("fit.rrd")]);

    let got = read_rrd(&path).unwrap();
    assert!(got.application_ids.contains(recording::APP_ID), "{:?}", got.application_ids);
    // The default blueprint comes first, activation included, as the viewer needs
    // it to apply it; each maneuver's two views are zoomed to its window.
    let (activation, first) = (got.activation_at.unwrap(), got.first_recording_message_at.unwrap());
    assert!(activation < first, "blueprint activation at {activation}, recording from {first}");
    let zoomed = got.blueprint_entities.iter().filter(|e| e.ends_with("/VisibleTimeRanges")).count();
    assert_eq!(zoomed, 2 * res.maneuvers.len(), "{:?}", got.blueprint_entities);
    assert_eq!(got.blueprint_entities.iter().filter(|e| e.ends_with("/TimeAxis")).count(), zoomed);
    let entity = |p: &str| got.entities.get(p).unwrap_or_else(|| panic!("no entity {p}"));
    // Every output of every maneuver: flight, baseline and fitted model, on flight time.
    let m = &res.maneuvers[0];
    let name = &m.maneuver.name;
    for (oi, c) in res.outputs.iter().enumerate() {
        for (kind, values) in [
            ("flight", &m.trace.measured[oi]),
            ("model_baseline", &m.trace.start[oi]),
            ("model_fitted", &m.trace.fitted[oi]),
        ] {
            let e = entity(&format!("/responses/{}/{name}/{kind}", c.name()));
            assert!(e.timelines.contains(recording::FLIGHT_TIME), "{kind} {c}: {:?}", e.timelines);
            let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            assert_eq!(e.scalars.len(), finite.len(), "{kind} {c}");
            // In display units, at the record's clock.
            let (t0, v0) = e.scalars[0];
            assert!((t0 - m.trace.t_s[0]).abs() < 1e-6, "{t0} vs {}", m.trace.t_s[0]);
            assert!((v0 - c.display_of_model(finite[0])).abs() < 1e-9 * v0.abs().max(1.0), "{kind} {c}: {v0}");
        }
        assert!(got.entities.contains_key(&format!("/residuals/{}/{name}", c.name())));
    }
    for c in Channel::CONTROLS {
        assert!(!entity(&format!("/inputs/{}/{name}", c.name())).scalars.is_empty(), "{c}");
    }
    // The fit's progress on the iteration timeline: one cost per iteration, falling.
    let cost = entity("/fit/cost");
    assert!(cost.timelines.contains(recording::ITERATION));
    assert_eq!(cost.scalars.len() as u64, res.iterations + 1);
    // (Costs of different iterations carry different noise weights: only finite here.)
    assert!(cost.scalars.iter().all(|(_, c)| c.is_finite() && *c > 0.0));
    let t4 = entity("/fit/coefficients/tail_rotor.T4");
    let est = res.coefficients().find(|p| p.label == "tail_rotor.T4").unwrap();
    assert!((t4.scalars[0].1 - est.baseline).abs() < 1e-12);
    assert!((t4.scalars.last().unwrap().1 - est.estimate).abs() < 1e-9 * est.estimate);
    assert!(got.entities.contains_key("/fit/change_percent/stabilizer_bar.K_B"));
    // 3-D: the fitted model's transform over time, with a body and a rotor.
    let model = entity("/world/model");
    assert!(model.timelines.contains(recording::FLIGHT_TIME));
    // ... on flight time only: the iteration observer's timeline does not leak in.
    for e in ["/world/model", "/world/flight", "/maneuvers"] {
        assert!(!entity(e).timelines.contains(recording::ITERATION), "{e}: {:?}", entity(e).timelines);
    }
    assert!(model.components.iter().any(|c| c.contains("translation")), "{:?}", model.components);
    assert!(model.rows > 10 * res.maneuvers.len());
    assert!(entity("/world/model/body").is_static && entity("/world/model/rotor").is_static);
    assert!(got.entities.contains_key("/world/flight") && got.entities.contains_key("/world/path"));
    assert!(entity("/maneuvers").rows >= res.maneuvers.len());
    assert!(entity("/fit/summary").is_static);
    // The iterations also as a static table, which shows on any timeline.
    assert!(entity("/fit/iterations").is_static);
}

#[test]
fn a_recording_that_is_not_finished_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fit.rrd");
    let rec = Recording::start(
        "dropped",
        &Sinks { save: Some(path.clone()), ..Default::default() },
        recording::fit_layout(&[], &Channel::CONTROLS, &[]),
    )
    .unwrap();
    rec.stream().log("/fit/cost", &rerun::Scalars::single(1.0)).unwrap();
    drop(rec);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    // A run folder the recording made for itself goes with it.
    let run = dir.path().join("run");
    let rec = Recording::start(
        "dropped",
        &Sinks { save: Some(run.join("fit.rrd")), ..Default::default() },
        recording::fit_layout(&[], &Channel::CONTROLS, &[]),
    )
    .unwrap();
    drop(rec);
    assert!(!run.exists());
}

/// The report of the default fit of the sample record is deterministic and
/// matches `tests/snapshots/sample-flight-fit.report.md` (rewrite it with
/// `UPDATE_SNAPSHOTS=1 cargo test` after a change that is meant to alter it, and
/// review the diff).  The plots are well-formed SVG with every series drawn.
#[test]
fn the_report_matches_its_snapshot() {
    let r = sample();
    let spec = FitSpec::default_spec().unwrap();
    let res =
        fit::run(&r, &detect(&r), &uh1h_fit::tm73254::Tm73254::for_record(&r), &start(&r), &spec, Vec::new()).unwrap();
    let text = report::report_markdown(&res, None, Some(Path::new("fits/sample-flight-fit.toml")));
    let snapshot = Path::new("tests/snapshots/sample-flight-fit.report.md");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(snapshot.parent().unwrap()).unwrap();
        std::fs::write(snapshot, &text).unwrap();
    }
    let want = std::fs::read_to_string(snapshot).expect("the committed snapshot");
    if text != want {
        let first = text.lines().zip(want.lines()).position(|(a, b)| a != b).unwrap_or(0);
        panic!(
            "the report differs from {} from line {}:\n  now:  {}\n  snapshot: {}",
            snapshot.display(),
            first + 1,
            text.lines().nth(first).unwrap_or(""),
            want.lines().nth(first).unwrap_or("")
        );
    }
    // Plots and report into a run folder.
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path(), "t").unwrap();
    let written = report::write_report(&run, &res, None, None).unwrap();
    assert_eq!(std::fs::read_to_string(written).unwrap(), report::report_markdown(&res, None, None));
    // Beside it, the same as one self-contained page: every plot inline.
    let html = std::fs::read_to_string(run.file("report.html")).unwrap();
    assert_eq!(html.matches("<figure").count(), res.maneuvers.len());
    assert!(html.contains("<table>") && html.contains("tail_rotor.T4"));
    assert!(!html.contains("<img") && !html.contains("<script") && !html.contains("src="), "self-contained");
    for m in &res.maneuvers {
        let svg = std::fs::read_to_string(run.file(&report::plot_name(m))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{}", m.maneuver.name);
        // Every output measured (gray), fitted (blue) and baseline (orange, dashed);
        // the four controls in their colors (line and legend).
        let strokes = |rgb: &str| svg.matches(&format!("stroke=\"#{rgb}\"")).count();
        assert_eq!(strokes("6E6E6E"), res.outputs.len(), "{}", m.maneuver.name);
        for control in ["783CA0", "141414", "008C8C", "965A28"] {
            assert_eq!(strokes(control), 2, "{} control {control}", m.maneuver.name);
        }
        assert_eq!(strokes("1964DC"), res.outputs.len(), "{}", m.maneuver.name);
        assert!(strokes("E67814") > res.outputs.len(), "{}", m.maneuver.name);
    }
}

/// `sim` and `inspect` write recordings too (`--save`), with every channel of
/// the record and, for a simulation, the 3-D flight.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn sim_and_inspect_write_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rrd) = (dir.path().join("run.csv"), dir.path().join("sim.rrd"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uh1h-fit"))
        .args(["sim", "--condition", "60kt", "--step", "lat:1in@1s", "--duration", "4", "--out"])
        .arg(&csv)
        .arg("--save")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got = read_rrd(&rrd).unwrap();
    let p = &got.entities["/record/p_rad_s/run0"];
    assert_eq!(p.scalars.len(), 401);
    assert!(
        p.scalars.iter().map(|(_, v)| v.abs()).fold(0.0, f64::max) > 5.0,
        "a lateral step rolls the aircraft (deg/s)"
    );
    assert!(got.entities["/world/model"].rows >= 40);
    assert!(got.entities.contains_key("/record/lat_cyclic_in/run0"));

    let rrd = dir.path().join("inspect.rrd");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uh1h-fit"))
        .args(["inspect", SAMPLE, "--save"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got = read_rrd(&rrd).unwrap();
    assert!(got.entities.keys().filter(|k| k.starts_with("/record/")).count() >= 15, "{:?}", got.entities.keys());
    assert_eq!(got.entities["/maneuvers"].rows, 16);

    // `--rrd` saves to the run folder: reports/<file stem>/<command>.rrd.
    let reports = dir.path().join("reports");
    for args in [
        vec!["sim", "--condition", "hover", "--duration", "1", "--out", csv.to_str().unwrap(), "--rrd"],
        vec!["inspect", SAMPLE, "--rrd"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_uh1h-fit"))
            .args(&args)
            .arg("--reports-dir")
            .arg(&reports)
            .output()
            .unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    assert!(read_rrd(&reports.join("run/sim.rrd")).is_ok());
    assert!(read_rrd(&reports.join("sample-flight/inspect.rrd")).is_ok());
}
