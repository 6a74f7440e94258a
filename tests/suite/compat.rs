//! The data compatibility check against known instrument errors: records
//! flown by `synth` with a `[sensors]` table (scale factors, topic delays, the
//! accelerometers' position, a flipped sign) and read back as the CLI reads
//! them.

use std::path::Path;

use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::compat::{self, ChannelEstimate, Compat, CompatError, Correction, Estimate, Status};
use uh1h_fit::fit::{self, FitResult};
use uh1h_fit::ingest::{self};
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::channels::{Channel, M_PER_FT};
use uh1h_fit::synth::{Plan, SynthOptions};
use uh1h_fit::turbulence::Level;

use super::common::{fly, root, run_cli, sample_truth};

/// The shipped flight-test plan with `sensors` (a TOML `[sensors]` table) added.
fn plan_with(sensors: &str) -> Plan {
    let path = root("flightdata/flight-test-plan.toml");
    let text = format!("{}\n{sensors}", std::fs::read_to_string(&path).unwrap());
    Plan::from_toml_str(&text, "test plan").unwrap()
}

/// The errors the suite's instruments have: two rates' scale factors, the
/// attitudes 80 ms late (an AHRS's filter), the air data 300 ms late
/// (pneumatic lag), the accelerometers 10 in aft of and 10 in right of the
/// c.g. and 5 in above it.
const SENSORS: &str = r#"
[sensors]
scale = { q_rad_s = 1.03, p_rad_s = 0.98 }
delay_s = { "/attitude" = 0.08, "/air_data" = 0.3 }
accel_station_in = 150.0
accel_butt_line_in = 10.0
accel_waterline_in = 60.0
"#;

/// The record of `plan` flown by `truth` with noise seed `noise_seed`.
fn flown(truth: &Coefficients, plan: &Plan, noise_seed: u64) -> FlightRecord {
    flown_with(truth, plan, &SynthOptions { noise_seed, ..SynthOptions::new(11519) })
}

fn flown_with(truth: &Coefficients, plan: &Plan, opts: &SynthOptions) -> FlightRecord {
    fly(truth, plan, opts)
}

fn channel(c: &Compat, ch: Channel) -> &ChannelEstimate {
    c.channels.iter().find(|e| e.channel == ch).unwrap_or_else(|| panic!("{} is checked", ch.name()))
}

/// (estimate − truth) / standard error, the estimate required significant.
#[track_caller]
fn z_of(what: &str, e: Estimate, truth: f64) -> f64 {
    assert_eq!(e.status, Status::Estimated, "{what}: {e:?}");
    assert!(e.significant, "{what} is found: {e:?}");
    (e.value - truth) / e.std_error
}

/// Each injected error comes back within its bounds, over four noise seeds:
/// every one within 3.5 standard errors, and their RMS like the bounds say;
/// the channels without an error get no correction.
#[test]
fn instrument_errors_are_recovered_within_their_bounds() {
    let truth = Coefficients::baseline().unwrap();
    let plan = plan_with(SENSORS);
    let mut zs = Vec::new();
    for seed in 0..4 {
        let r = flown(&truth, &plan, seed);
        let c = compat::check(&r).unwrap();
        assert!(c.signs_agree(), "{:?}", c.sign_errors);
        let z = [
            ("q scale", z_of("q scale", channel(&c, Channel::Q).scale, 1.03)),
            ("p scale", z_of("p scale", channel(&c, Channel::P).scale, 0.98)),
            ("attitude delay", z_of("attitude delay", channel(&c, Channel::Theta).delay, 0.08)),
            ("air data delay", z_of("air data delay", channel(&c, Channel::Airspeed).delay, 0.3)),
        ];
        eprintln!("seed {seed}: {z:?}");
        for (what, z) in z {
            assert!(z.abs() < 3.5, "seed {seed}: {what} {z:+.2} standard errors from the truth");
            zs.push(z);
        }
        // The lateral position of the accelerometers, where the record pins it.
        let lever = c.lever.expect("the record has specific forces");
        let y = lever.estimate[1];
        if y.status == Status::Estimated {
            let z = (y.value - 10.0 / 12.0) / y.std_error;
            assert!(z.abs() < 3.5, "seed {seed}: lever arm y {:.3} m, {z:+.2} s.e.", y.value * M_PER_FT);
        }
        // No correction where there is no error.
        for ch in [Channel::R, Channel::Az] {
            assert!(!channel(&c, ch).scale.significant, "seed {seed}: {}", ch.name());
        }
        for ch in [Channel::Ax, Channel::Az] {
            assert!(!channel(&c, ch).delay.significant, "seed {seed}: the specific forces have no delay");
        }
        // The corrections the fit would apply: the scale factors and delays.
        let applied: Vec<String> = c.corrections(false).iter().map(|c| c.describe()).collect();
        assert!(applied.iter().any(|d| d.starts_with("q_rad_s scale")), "{applied:?}");
        assert!(applied.iter().any(|d| d.starts_with("airspeed_m_s delay")), "{applied:?}");
    }
    let rms = (zs.iter().map(|z| z * z).sum::<f64>() / zs.len() as f64).sqrt();
    eprintln!("RMS z of the recovered errors over {} estimates: {rms:.2}", zs.len());
    assert!((0.3..1.6).contains(&rms), "RMS z {rms:.2}");
}

/// A record measured by instruments with only noise and biases gets no scale
/// factor or delay correction, on several seeds.
#[test]
fn a_clean_record_gets_no_correction() {
    let truth = Coefficients::baseline().unwrap();
    let plan = plan_with("");
    for seed in 0..3 {
        let r = flown(&truth, &plan, seed);
        let c = compat::check(&r).unwrap();
        assert!(c.signs_agree(), "{:?}", c.sign_errors);
        assert!(c.corrections(false).is_empty(), "seed {seed}: {}", compat::describe_all(&c.corrections(false)));
        // Every scale factor it estimated is 1 within its bounds.
        for e in &c.channels {
            if e.scale.status == Status::Estimated {
                let z = (e.scale.value - 1.0) / e.scale.std_error;
                assert!(z.abs() < 4.0, "seed {seed}: {} scale {:.4} ({z:+.1} s.e.)", e.channel.name(), e.scale.value);
            }
        }
    }
}

/// In moving air the airspeed is not the inertial speed: the check sees its
/// residual well above its noise, leaves it out, says so, and takes no gust
/// for a delay or scale factor.  Moderate turbulence, clean instruments and the
/// suite's instrument errors (the errors still found within their bounds).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn in_moving_air_the_airspeed_is_left_out_and_no_gust_is_a_correction() {
    let truth = sample_truth();
    for (sensors, seed) in [("", 2), (SENSORS, 5)] {
        let plan = plan_with(sensors);
        let opts = SynthOptions { noise_seed: seed, turbulence: Some(Level::Moderate), ..SynthOptions::new(seed) };
        let r = flown_with(&truth, &plan, &opts);
        let c = compat::check(&r).unwrap();
        assert!(!c.airspeed_compared, "seed {seed}: the airspeed is left out");
        assert!(
            c.warnings.iter().any(|w| w.contains("airspeed departs from the inertial speed")),
            "seed {seed}: {:?}",
            c.warnings
        );
        assert_eq!(channel(&c, Channel::Airspeed).scale.status, Status::NotEstimated);
        for (ch, k) in &c.fit_to_noise {
            assert!(*k < 1.3, "seed {seed}: {} residual {k:.2} times its noise", ch.name());
        }
        let applied = compat::describe_all(&c.corrections(false));
        if sensors.is_empty() {
            assert!(c.corrections(false).is_empty(), "seed {seed}: clean instruments, corrected {applied}");
        } else {
            let z = [
                z_of("q scale", channel(&c, Channel::Q).scale, 1.03),
                z_of("attitude delay", channel(&c, Channel::Theta).delay, 0.08),
                z_of("air data delay", channel(&c, Channel::ClimbRate).delay, 0.3),
            ];
            assert!(z.iter().all(|z| z.abs() < 3.5), "seed {seed}: {z:?} ({applied})");
            for ch in [Channel::Ax, Channel::Az] {
                assert!(!channel(&c, ch).delay.significant, "seed {seed}: {applied}");
            }
        }
    }
}

/// (estimate − truth) / std error of every coefficient the fit estimated.
fn fit_z(res: &FitResult, truth: &Coefficients) -> Vec<(String, f64)> {
    res.coefficients()
        .filter(|p| p.std_error.is_finite())
        .map(|p| (p.label.clone(), (p.estimate - truth.scalar(&p.label).unwrap()) / p.std_error))
        .collect()
}

fn fitted(r: &FlightRecord) -> FitResult {
    let setup = fit::setup(r, None, None, None, None).unwrap();
    let res = fit::run(
        r,
        &setup.detection.maneuvers,
        &uh1h_fit::tm73254::Tm73254::for_record(r),
        &setup.base,
        &setup.spec,
        Vec::new(),
    )
    .unwrap();
    assert!(res.converged(), "{}", res.termination());
    res
}

/// The fit of a record with instrument errors, with the check's corrections,
/// recovers the truth as the fit of the clean record does; without them it
/// does not.  (The controls are measured exactly here, output error's premise,
/// so that the clean fit's errors scatter as its bounds say.)
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_fit_with_the_corrections_recovers_the_truth_and_without_them_does_not() {
    let truth = sample_truth();
    let rms = |z: &[(String, f64)]| (z.iter().map(|(_, z)| z * z).sum::<f64>() / z.len() as f64).sqrt();
    let worst = |z: &[(String, f64)]| z.iter().map(|(_, z)| z.abs()).fold(0.0, f64::max);
    let opts = SynthOptions { exact_inputs: true, ..SynthOptions::new(11519) };
    let clean = fit_z(&fitted(&flown_with(&truth, &plan_with(""), &opts)), &truth);
    let raw = flown_with(&truth, &plan_with(SENSORS), &opts);
    let (corrected, applied) = compat::prepare(raw.clone()).unwrap();
    assert!(!applied.applied.is_empty());
    let with = fit_z(&fitted(&corrected), &truth);
    let without = fit_z(&fitted(&raw), &truth);
    eprintln!(
        "RMS z / worst |z|: clean {:.2} / {:.1}, corrected {:.2} / {:.1}, as recorded {:.2} / {:.1}",
        rms(&clean),
        worst(&clean),
        rms(&with),
        worst(&with),
        rms(&without),
        worst(&without)
    );
    assert!(rms(&with) < rms(&clean) + 0.5 && worst(&with) < 3.5, "corrected: {with:?}");
    assert!(rms(&without) > rms(&clean) + 1.0 && worst(&without) > 5.0, "as recorded: {without:?}");
}

/// A flipped sign is named with the channel it disagrees with; the fit refuses
/// the record, and `compat` exits 2 saying which sign fits.
#[test]
fn a_flipped_sign_is_named() {
    let truth = Coefficients::baseline().unwrap();
    for (ch, against) in [
        (Channel::P, "phi_rad"),
        (Channel::Q, "theta_rad"),
        (Channel::R, "psi_rad"),
        (Channel::Az, "gravity"),
        (Channel::Ax, "pitch attitude"),
    ] {
        let r = flown(&truth, &plan_with(&format!("[sensors]\nflip = [\"{}\"]\n", ch.name())), 0);
        let c = compat::check(&r).unwrap();
        assert_eq!(c.sign_errors.len(), 1, "{}: {:?}", ch.name(), c.sign_errors);
        let e = &c.sign_errors[0];
        assert_eq!(e.channel, ch);
        let text = e.to_string();
        assert!(text.starts_with(&format!("{}: sign disagrees with", ch.name())) && text.contains(against), "{text}");
        assert!(text.contains("× −1") && text.contains("scale = -1"), "{text}");
        match compat::prepare(r) {
            Err(e @ CompatError::Signs { .. }) => assert!(e.to_string().contains(ch.name()), "{e}"),
            other => panic!("{}: {other:?}", ch.name()),
        }
    }
    // On the command line.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flipped.mcap");
    let plan = dir.path().join("plan.toml");
    let text = std::fs::read_to_string(root("flightdata/flight-test-plan.toml")).unwrap();
    std::fs::write(&plan, format!("{text}\n[sensors]\nflip = [\"q_rad_s\"]\n")).unwrap();
    let (code, _, err) =
        run_cli(&["synth", "--plan", plan.to_str().unwrap(), "--out", path.to_str().unwrap(), "--seed", "3"]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run_cli(&["compat", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("q_rad_s: sign disagrees with theta_rad") && !err.contains("panicked"), "{err}");
    let (code, out, err) = run_cli(&["compat", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("compat", &v);
    assert!(v["sign_errors"][0].as_str().unwrap().starts_with("q_rad_s: sign disagrees with theta_rad"), "{v}");
    let fits = dir.path().join("fits");
    let (code, _, err) =
        run_cli(&["fit", path.to_str().unwrap(), "--fits-dir", fits.to_str().unwrap(), "--no-recording", "--dry-run"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("q_rad_s: sign disagrees") && err.contains("--no-compat") && !err.contains("panicked"),
        "{err}"
    );
}

/// `record` cut to its samples `range`.
fn cut(record: &FlightRecord, range: std::ops::Range<usize>) -> FlightRecord {
    let mut r = record.clone();
    r.t_s = r.t_s[range.clone()].to_vec();
    for v in r.channels.values_mut() {
        *v = v[range.clone()].to_vec();
    }
    r.runs = record
        .runs
        .iter()
        .filter_map(|run| {
            let (a, b) = (run.start.max(range.start), run.end.min(range.end));
            (a < b).then(|| a - range.start..b - range.start)
        })
        .collect();
    r.markers.clear();
    r
}

/// A record too short and too quiet to pin a scale factor or a delay (three
/// seconds of trim) says so per channel, and nothing is corrected.
#[test]
fn a_quiet_record_is_not_identifiable() {
    let plan = plan_with(SENSORS);
    let r = flown(&Coefficients::baseline().unwrap(), &plan, 0);
    let first = r.runs[0].start;
    let quiet = cut(&r, first..first + (3.0 / r.dt_s) as usize);
    let c = compat::check(&quiet).unwrap();
    assert!(c.corrections(false).is_empty(), "{}", compat::describe_all(&c.corrections(false)));
    for ch in [Channel::P, Channel::Q, Channel::R] {
        assert_eq!(channel(&c, ch).scale.status, Status::NotIdentifiable, "{}", ch.name());
    }
    assert_eq!(channel(&c, Channel::Theta).delay.status, Status::NotIdentifiable);
    let v = uh1h_fit::json::value(&c.json());
    assert_eq!(v["channels"]["q_rad_s"]["scale_status"], "not_identifiable", "{v}");
    assert_eq!(v["channels"]["q_rad_s"]["scale"], 1.0);
    // Nothing at all to tie together: every channel not identifiable.
    let mut bare = quiet.clone();
    bare.channels.retain(|c, _| !matches!(c, Channel::Phi | Channel::Theta | Channel::Psi));
    let c = compat::check(&bare).unwrap();
    assert!(c.channels.iter().all(|e| !e.identifiable()) && !c.warnings.is_empty(), "{c:?}");
}

/// A topic more than a second behind the rates is no instrument's lag: the
/// check refuses it and names the topic and its channels.
#[test]
fn a_delay_beyond_a_second_is_refused() {
    let mut r = flown(&Coefficients::baseline().unwrap(), &plan_with(""), 0);
    let shift = (1.3 / r.dt_s).round() as usize;
    for ch in [Channel::Phi, Channel::Theta, Channel::Psi] {
        let v = r.channels.get_mut(&ch).unwrap();
        let late: Vec<f64> = (0..v.len()).map(|k| if k >= shift { v[k - shift] } else { v[0] }).collect();
        *v = late;
    }
    match compat::check(&r) {
        Err(e @ CompatError::ImplausibleDelay { .. }) => {
            let text = e.to_string();
            assert!(text.contains("/attitude") && text.contains("theta_rad") && text.contains("1 s"), "{text}");
        }
        other => panic!("{other:?}"),
    }
}

/// `errors.mcap` in `dir`: the shipped plan with the suite's instrument errors
/// ([`SENSORS`]), flown by `uh1h-fit synth`.
fn synth_with_errors(dir: &Path) -> std::path::PathBuf {
    let plan = dir.join("plan.toml");
    let text = std::fs::read_to_string(root("flightdata/flight-test-plan.toml")).unwrap();
    std::fs::write(&plan, format!("{text}\n{SENSORS}")).unwrap();
    let rec = dir.join("errors.mcap");
    let (code, _, err) = run_cli(&["synth", "--plan", plan.to_str().unwrap(), "--out", rec.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    rec
}

/// `compat --out` writes the corrected record (atomically, with a metadata
/// record of what was corrected), which the check then finds clean; a fit of
/// the corrected record with its corrections in the provenance is accepted and
/// then holds (`check` flies it with the corrections applied again).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_corrected_record_is_written_and_a_corrected_fit_holds() {
    let dir = tempfile::tempdir().unwrap();
    let rec = synth_with_errors(dir.path());
    // --out elsewhere than an .mcap: refused, nothing written.
    let csv = dir.path().join("x.csv");
    let (code, _, err) = run_cli(&["compat", rec.to_str().unwrap(), "--out", csv.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("MCAP") && !err.contains("panicked") && !csv.exists(), "{err}");
    // A record that cannot be read leaves the file at --out as it was.
    let out = dir.path().join("corrected.mcap");
    std::fs::write(&out, b"an earlier file").unwrap();
    let truncated = dir.path().join("truncated.mcap");
    let bytes = std::fs::read(&rec).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let (code, _, err) = run_cli(&["compat", truncated.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("truncated.mcap") && !err.contains("panicked"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"an earlier file");
    let (code, stdout, err) = run_cli(&["compat", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["corrected_record"], out.display().to_string());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "no temporary file is left: {leftovers:?}");
    let corrected = ingest::read_file(&out, &Default::default()).unwrap();
    let said = corrected.metadata.extra.get("compat_corrections").cloned().unwrap_or_default();
    assert!(said.contains("q_rad_s scale") && said.contains("delay"), "{said}");
    let again = compat::check(&corrected).unwrap();
    assert!(again.corrections(false).is_empty(), "{}", compat::describe_all(&again.corrections(false)));
    assert_eq!(corrected.metadata.accelerometer_in, Some([150.0, 10.0, 60.0]));
    // The fit of the record with errors: corrected, recorded, accepted, held.
    let fits = dir.path().join("fits");
    let reports = dir.path().join("reports");
    let args = |name: &str, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["fit", rec.to_str().unwrap(), "--name", name, "--fits-dir", fits.to_str().unwrap()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--reports-dir".to_string(), reports.to_str().unwrap().to_string(), "--no-recording".into()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let a = args("errors", &["--json"]);
    let (code, stdout, err) = run_cli(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let applied: Vec<&str> = v["compat"]["applied"].as_array().unwrap().iter().filter_map(|a| a.as_str()).collect();
    assert!(applied.iter().any(|a| a.starts_with("q_rad_s scale 1.03")), "{applied:?}");
    let report = std::fs::read_to_string(reports.join("errors/report.md")).unwrap();
    assert!(report.contains("## Data compatibility") && report.contains("plots/compat-q_rad_s-scale.svg"), "{report}");
    assert!(reports.join("errors/plots/compat-q_rad_s-scale.svg").is_file());
    let set = fits.join("errors.toml");
    let written = std::fs::read_to_string(&set).unwrap();
    assert!(written.contains("compat_corrections") && written.contains("compat_checked = true"), "{written}");
    let (code, _, err) = run_cli(&["accept", set.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = run_cli(&["check", set.to_str().unwrap()]);
    assert_eq!(code, 0, "the accepted set holds, flown with its corrections: {out}{err}");
    // The record as recorded (--no-compat): no corrections in the provenance.
    let a = args("raw", &["--no-compat", "--dry-run"]);
    let (code, stdout, err) = run_cli(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    assert!(!stdout.contains("data compatibility"), "{stdout}");
}

/// A correction recorded in a set's provenance reads back as itself.
#[test]
fn a_correction_round_trips_through_the_provenance() {
    for c in [
        Correction::Scale { channel: Channel::Q, value: 1.0291 },
        Correction::Delay { channel: Channel::Airspeed, delay_s: 0.281 },
        Correction::Bias { channel: Channel::Ax, value: 0.12 },
    ] {
        let back = Correction::from_record(&c.to_record()).unwrap();
        match (c, back) {
            (Correction::Bias { value: a, .. }, Correction::Bias { value: b, .. }) => assert!((a - b).abs() < 1e-12),
            _ => assert_eq!(c, back),
        }
    }
    let bad = uh1h_fit::coeffs::CorrectionRecord { channel: "q_rad_s".into(), kind: "gain".into(), value: 1.0 };
    assert!(Correction::from_record(&bad).is_none());
}

/// An accelerometer scale factor the check cannot pin: the fit says what a
/// 1 % error in it would do to each coefficient (`FitResult::scale_effects`),
/// names the channel as unverified, and the refit of the same flight read with
/// a 3 % error moves as it said.  Measured (seed 9090, exact controls): every
/// coefficient within 0.04 of its standard error of the refit's move (+0.80
/// said against +0.78 moved on `stabilizer.H1`, the largest; +0.60 against
/// +0.56 on `geometry.x_cg`).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn an_unverified_scale_factor_moves_the_estimates_as_the_fit_says() {
    let truth = sample_truth();
    let opts = SynthOptions { exact_inputs: true, ..SynthOptions::new(9090) };
    let plan = |k: f64| plan_with(&format!("[sensors]\nscale = {{ ax_m_s2 = {k} }}\n"));
    let (clean, check) = compat::prepare(flown_with(&truth, &plan(1.0), &opts)).unwrap();
    let (scaled, check_scaled) = compat::prepare(flown_with(&truth, &plan(0.97), &opts)).unwrap();
    for c in [&check, &check_scaled] {
        assert_ne!(
            channel(&c.check, Channel::Ax).scale.status,
            Status::Estimated,
            "ax's scale is not identifiable here"
        );
    }
    let mut base = fitted(&clean);
    let refit = fitted(&scaled);
    base.compat = Some(check);
    assert!(base.unverified_scales().iter().any(|(c, why)| *c == Channel::Ax && *why == "not identifiable"));
    assert!(base.scale_effect_lines().iter().any(|l| l.contains("ax_m_s2 (not identifiable)")));
    let effect = base.scale_effects.iter().find(|e| e.channel == Channel::Ax).expect("ax's effect");
    let mut largest = 0.0f64;
    for p in base.coefficients() {
        let per = effect.moves.iter().find(|(l, _)| *l == p.label).map(|m| m.1).unwrap();
        let q = refit.coefficients().find(|q| q.label == p.label).unwrap();
        let moved = (q.estimate - p.estimate) / p.std_error;
        let said = -3.0 * per;
        eprintln!("{}: refit moved {moved:+.3}, the fit said {said:+.3} (standard errors)", p.label);
        assert!((moved - said).abs() <= 0.1 + 0.1 * said.abs(), "{}: moved {moved:.3}, said {said:.3}", p.label);
        largest = largest.max(said.abs());
    }
    assert!(largest > 0.5, "a 3 % error moves some coefficient visibly: {largest:.2}");
}

/// The trade-off front is traced on the data the fit fits: `pareto` checks the
/// record's compatibility and corrects its scale factors and delays first, as
/// `fit` does (it took the record as recorded, so that on a record with
/// instrument errors the front and the fit disagreed), and says what it
/// corrected, in its JSON and its report; `--no-compat` takes the record as
/// recorded.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_front_is_traced_on_the_corrected_record() {
    let dir = tempfile::tempdir().unwrap();
    let rec = synth_with_errors(dir.path());
    let front = |extra: &[&str]| -> serde_json::Value {
        let mut a = vec!["pareto", rec.to_str().unwrap(), "--points", "3", "--no-recording", "--json"];
        a.extend_from_slice(extra);
        let (code, stdout, err) = run_cli(&a);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str(&stdout).unwrap()
    };
    let reports = dir.path().join("reports");
    let v = front(&["--reports-dir", reports.to_str().unwrap()]);
    let report = std::fs::read_to_string(v["report"].as_str().expect("a report written")).unwrap();
    assert!(
        report.contains("Data compatibility (")
            && report.contains("corrected ")
            && report.contains("q_rad_s scale 1.03"),
        "{report}"
    );
    let applied: Vec<&str> = v["compat"]["applied"].as_array().unwrap().iter().filter_map(|a| a.as_str()).collect();
    assert!(applied.iter().any(|a| a.starts_with("q_rad_s scale 1.03")), "{applied:?}");
    assert!(applied.iter().any(|a| a.contains("delay")), "{applied:?}");
    assert!(v["points"].as_array().is_some_and(|p| p.len() >= 3), "{v}");
    let raw = front(&["--no-compat", "--dry-run"]);
    assert!(raw["compat"].is_null(), "{}", raw["compat"]);
}
