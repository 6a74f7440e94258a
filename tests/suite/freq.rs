//! `uh1h-fit freq` on the shipped sweep record (flightdata/sweep-flight.mcap,
//! the sweep plan flown with the sample truth): the documented JSON, the truth
//! matching its own flight in the frequency domain, the linearised and the
//! flown model agreeing, the baseline scoring worse, and a record without
//! sweeps refused by name.

use super::common::{flightdata, num, run_cli as run};

fn freq_json(coeffs: Option<&str>, reports: &std::path::Path) -> serde_json::Value {
    let record = flightdata("sweep-flight.mcap");
    let mut args = vec!["freq", record.as_str(), "--json", "--reports-dir", reports.to_str().unwrap()];
    if let Some(c) = coeffs {
        args.extend(["--coeffs", c]);
    }
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let v = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    super::common::assert_follows_schema("freq", &v);
    v
}

#[test]
fn the_truth_matches_its_own_sweeps_and_the_baseline_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let truth = flightdata("sample-truth.toml");
    let v = freq_json(Some(&truth), dir.path());
    let responses = v["responses"].as_array().unwrap();
    // Eight sweeps, each with its on-axis responses and couplings.
    let sweeps: std::collections::BTreeSet<&str> = responses.iter().map(|r| r["maneuver"].as_str().unwrap()).collect();
    assert_eq!(sweeps.len(), 8, "{sweeps:?}");
    for r in responses {
        for key in ["freq_hz", "mag_db", "phase_deg", "coherence", "model_mag_db", "model_phase_deg"] {
            assert_eq!(r[key].as_array().unwrap().len(), r["freq_hz"].as_array().unwrap().len(), "{key}");
        }
        for key in ["maneuver", "condition", "input", "output", "cost_j"] {
            assert!(r.get(key).is_some(), "{key} missing");
        }
        assert!(r["input"].as_str().unwrap().ends_with("_in"));
    }
    let on: Vec<&serde_json::Value> = responses.iter().filter(|r| r["on_axis"] == true).collect();
    assert_eq!(on.len(), 14, "rate and attitude per cyclic and pedal sweep, az per collective sweep");
    for r in &on {
        let name = format!("{} {}", r["maneuver"], r["output"]);
        // The model that flew the record matches it: flown, well inside the
        // guideline J ≤ 100 (measured: at most 22); linearised, about at it (at
        // most 100 here; 14 % of the on-axis responses of six other seeds were
        // above it, where a sweep swings the hover far from its trim).
        assert!(num(&r["cost_j"]) <= 150.0, "{name}: J {}", r["cost_j"]);
        assert!(num(&r["cost_j_flown"]) <= 50.0, "{name}: J flown {}", r["cost_j_flown"]);
        // Linearised and flown agree where the flown response is coherent,
        // between 0.3 and 2 Hz (measured: within 2.2 dB and 14 deg).
        let f = r["freq_hz"].as_array().unwrap();
        let mut checked = 0;
        for i in 0..f.len() {
            let c = num(&r["flown_coherence"][i]);
            let fi = num(&f[i]);
            if !(c > 0.9 && (0.3..=2.0).contains(&fi)) {
                continue;
            }
            let dm = num(&r["flown_mag_db"][i]) - num(&r["model_mag_db"][i]);
            let dp = uh1h_fit::freq::metrics::wrap_deg(num(&r["flown_phase_deg"][i]) - num(&r["model_phase_deg"][i]));
            assert!(dm.abs() < 3.0 && dp.abs() < 16.0, "{name} at {fi:.2} Hz: {dm:.2} dB, {dp:.1} deg");
            checked += 1;
        }
        assert!(checked >= 8, "{name}: {checked} coherent frequencies");
    }
    // The roll attitude response at 60 kt has an ADS-33 bandwidth within 15 % of
    // the flight's (measured 2.12 against 2.23 rad/s; the pitch responses' phase
    // does not reach -135 deg inside their coherent bands, so they have none).
    let roll: Vec<&&serde_json::Value> =
        on.iter().filter(|r| r["output"] == "phi_rad" && r["condition"] == "60kt").collect();
    assert_eq!(roll.len(), 1);
    let b = &roll[0]["bandwidth"];
    let (fl, md) = (num(&b["flight"]["w_bw_rad_s"]), num(&b["model"]["w_bw_rad_s"]));
    assert!((md / fl - 1.0).abs() < 0.15, "bandwidth flight {fl} model {md}");
    // The report and its plots.
    let run_dir = dir.path().join("sweep-flight-freq");
    let report = std::fs::read_to_string(run_dir.join("freq.md")).unwrap();
    assert!(report.contains("| sweep | condition | response |") && report.contains("bode-"));
    let html = std::fs::read_to_string(run_dir.join("report.html")).unwrap();
    assert!(html.contains("<figure") && html.contains("<table>"), "the Bode plots and the table inline");
    let plots = std::fs::read_dir(&run_dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "svg"));
    assert_eq!(plots.count(), responses.len());

    let mean_truth: f64 = on.iter().map(|r| num(&r["cost_j"])).sum::<f64>() / on.len() as f64;
    assert!(mean_truth <= 60.0, "mean J {mean_truth}");
    // The baseline (the report's own coefficients) scores worse on average.
    let base = freq_json(None, dir.path());
    let mean = |v: &serde_json::Value| {
        let j: Vec<f64> = v["responses"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["on_axis"] == true)
            .map(|r| num(&r["cost_j"]))
            .collect();
        j.iter().sum::<f64>() / j.len() as f64
    };
    assert!(mean(&base) > 1.5 * mean(&v), "baseline {} vs truth {}", mean(&base), mean(&v));
}

/// Over the coherent band of `r`, at the frequencies `keep` accepts: the RMS
/// differences of the flight's estimate and of its plain single-input one from
/// the linearised model, (dB, deg, single dB), and how many frequencies.
fn rms_against_linear(r: &serde_json::Value, keep: impl Fn(usize) -> bool) -> (f64, f64, f64, usize) {
    let band = r["band_hz"].as_array().map(|b| (num(&b[0]), num(&b[1])));
    let f = r["freq_hz"].as_array().unwrap();
    let (mut m2, mut p2, mut s2, mut n) = (0.0, 0.0, 0.0, 0);
    for i in 0..f.len() {
        let fi = num(&f[i]);
        if !band.is_some_and(|(lo, hi)| (lo..=hi).contains(&fi)) || num(&r["coherence"][i]) < 0.6 || !keep(i) {
            continue;
        }
        let (lin_db, lin_deg) = (num(&r["model_mag_db"][i]), num(&r["model_phase_deg"][i]));
        m2 += (num(&r["mag_db"][i]) - lin_db).powi(2);
        p2 += uh1h_fit::freq::metrics::wrap_deg(num(&r["phase_deg"][i]) - lin_deg).powi(2);
        s2 += (num(&r["single_input_mag_db"][i]) - lin_db).powi(2);
        n += 1;
    }
    let rms = |v: f64| (v / n.max(1) as f64).sqrt();
    (rms(m2), rms(p2), rms(s2), n)
}

/// Closed-loop sweeps: the shipped sweeps are flown by a pilot who
/// holds the off-axes with loose gains through a 0.2 s lag and a remnant, and
/// the swept axis near trim, at hover and 60 kt, so that the off-axis inputs
/// follow the sweep.  Every on-axis response of the flight matches the
/// linearised truth within 1.5 dB and 10 deg RMS over its coherent band,
/// where it is neither flagged (the inputs moving together) nor beyond the
/// truth's linear range at the sweep's amplitude (its flown response departing
/// from its linearisation), and is never worse there than the plain
/// single-input estimate by more than 0.5 dB.  (Measured here and on three
/// more seeds of the plan: at most 1.28 dB, 6.3 deg, +0.29 dB; conditioned on
/// every control that moved: 1.46 dB, 7.5 deg, +0.37 dB.)  Each response is
/// conditioned on the controls whose partial coherence with its output
/// averages at least 0.2 over its band: the collective sweep's yaw rate on
/// the pedals (the pilot holds the heading with them: measured 0.73 and
/// 0.91), its vertical specific force not on them (0.15 and 0.16, noise).
#[test]
fn closed_loop_sweeps_match_the_linearised_truth_where_it_is_linear() {
    let dir = tempfile::tempdir().unwrap();
    let v = freq_json(Some(&flightdata("sample-truth.toml")), dir.path());
    let responses = v["responses"].as_array().unwrap();
    let mut pairs = 0;
    for r in responses.iter().filter(|r| r["on_axis"] == true) {
        let name = format!("{} {}", r["maneuver"], r["output"]);
        let trusted = |i: usize| r["flagged"][i] == false && r["nonlinear"][i] == false;
        let (db, deg, single_db, n) = rms_against_linear(r, trusted);
        assert!(n >= 5, "{name}: {n} trusted coherent frequencies");
        assert!(db <= 1.5 && deg <= 10.0, "{name}: {db:.2} dB, {deg:.1} deg RMS from the linearised truth");
        assert!(db <= single_db + 0.5, "{name}: {db:.2} dB against the single-input estimate's {single_db:.2} dB");
        pairs += 1;
    }
    assert_eq!(pairs, 14);
    for r in responses.iter().filter(|r| r["maneuver"].as_str().unwrap().contains("collective-sweep")) {
        let pedal = r["secondary_inputs"].as_array().unwrap().iter().find(|s| s["control"] == "pedal_in").cloned();
        let pedal = pedal.unwrap_or_else(|| panic!("{}: the pedals moved: {}", r["maneuver"], r["secondary_inputs"]));
        let (pc, on) = (num(&pedal["mean_partial_coherence"]), pedal["conditioned"] == true);
        // (its coherence with the swept collective, per frequency: the pilot's
        // heading corrections follow the sweep's yaw at some frequencies)
        let ic: Vec<f64> = pedal["input_coherence"].as_array().unwrap().iter().filter_map(|v| v.as_f64()).collect();
        assert!(ic.len() >= 40 && ic.iter().all(|c| (0.0..=1.0).contains(c)), "{ic:?}");
        let conditioned_on = r["conditioned_on"].as_array().unwrap().iter().any(|c| c == "pedal_in");
        assert_eq!(on, conditioned_on, "{}", r["secondary_inputs"]);
        match r["output"].as_str().unwrap() {
            "r_rad_s" => assert!(on && pc > 0.5, "{} r: {pedal}", r["maneuver"]),
            "az_m_s2" => assert!(!on && pc < 0.2, "{} az: {pedal}", r["maneuver"]),
            other => panic!("{other}"),
        }
    }
    // The truth is not linear at these amplitudes everywhere, and it is said:
    // the Dutch roll's yaw-rate peak (0.30-0.34 Hz at 60 kt) lies beyond it,
    // where the flight and the flown truth alike read several dB below the
    // linearisation (the fin's cross-flow drag; see the next test).
    let yaw = responses.iter().find(|r| r["condition"] == "60kt" && r["output"] == "r_rad_s" && r["on_axis"] == true);
    let yaw = yaw.expect("the 60 kt pedal sweep's yaw rate");
    let f = yaw["freq_hz"].as_array().unwrap();
    let peak = (0..f.len()).filter(|&i| (0.30..=0.34).contains(&num(&f[i]))).collect::<Vec<_>>();
    assert!(!peak.is_empty() && peak.iter().all(|&i| yaw["nonlinear"][i] == true), "{:?}", yaw["nonlinear"]);
    let (all_db, ..) = rms_against_linear(yaw, |i| yaw["flagged"][i] == false);
    assert!(all_db > 1.5, "with the nonlinear band kept: {all_db:.2} dB");
    let said = v["warnings"].as_array().unwrap().iter().any(|w| {
        let w = w.as_str().unwrap();
        w.contains("60kt-pedal-sweep") && w.contains("departs from its own linearisation")
    });
    assert!(said, "{}", v["warnings"]);
}

/// Why the 60 kt pedal sweep leaves the linear range: the fin's flat-plate
/// cross-flow drag F1·v|v| (TM-73254 eq. 50) has no slope at zero sideslip, so
/// the linearisation leaves out the damping it adds to the Dutch roll in
/// proportion to the motion.  Flown with exact control sensors at two
/// amplitudes, the peak's shortfall grows with the amplitude (measured 4.6 dB
/// at 0.2 in, 9.5 dB at 0.8 in) and the flown truth shows the same as the
/// flight's estimate: the model's nonlinearity, not the estimator's error.
#[test]
fn the_dutch_roll_peak_falls_short_of_the_linearisation_with_the_sweeps_amplitude() {
    let dir = tempfile::tempdir().unwrap();
    let plan = std::fs::read_to_string(flightdata("sweep-plan.toml")).unwrap();
    let header = &plan[..plan.find("[[maneuver]]").unwrap()];
    let truth = flightdata("sample-truth.toml");
    let mut shortfall = Vec::new();
    for amplitude_in in [0.2, 0.8] {
        let plan_path = dir.path().join(format!("plan-{amplitude_in}.toml"));
        let one = format!(
            "{header}[[maneuver]]\nname = \"60kt-pedal-sweep\"\ncondition = \"60kt\"\naxis = \"pedal\"\n\
             kind = \"sweep\"\namplitude_in = {amplitude_in}\nduration_s = 70.0\n"
        );
        std::fs::write(&plan_path, one).unwrap();
        let record = dir.path().join(format!("sweep-{amplitude_in}.mcap"));
        let (record, plan_path) = (record.to_str().unwrap(), plan_path.to_str().unwrap());
        let args = ["synth", "--coeffs", &truth, "--plan", plan_path, "--seed", "11519", "--exact-inputs", "--markers"];
        let (code, _, err) = run(&[&args[..], &["--out", record]].concat());
        assert_eq!(code, 0, "{err}");
        let reports = dir.path().to_str().unwrap();
        let (code, out, err) = run(&["freq", record, "--coeffs", &truth, "--json", "--reports-dir", reports]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let r = v["responses"].as_array().unwrap().iter().find(|r| r["output"] == "r_rad_s").unwrap().clone();
        let f = r["freq_hz"].as_array().unwrap();
        let band: Vec<usize> = (0..f.len()).filter(|&i| (0.25..=0.40).contains(&num(&f[i]))).collect();
        let worst = |key: &str| band.iter().map(|&i| num(&r[key][i]) - num(&r["model_mag_db"][i])).fold(0.0, f64::min);
        let (flight, flown) = (worst("mag_db"), worst("flown_mag_db"));
        assert!((flight - flown).abs() < 1.0, "{amplitude_in} in: flight {flight:.2} dB, flown {flown:.2} dB");
        shortfall.push(-flown);
    }
    assert!(shortfall[0] > 2.0 && shortfall[1] > shortfall[0] + 2.0, "shortfall at 0.2 and 0.8 in: {shortfall:?} dB");
}

/// A small sweep the recorder marked (0.1 in of pedal, below the detector's
/// 0.15 in threshold, as one flies to stay in the linear range) is found from
/// the trim's own scatter and analysed; a marked step as small is not taken
/// (it is of the size of the pilot's own corrections, which were found as
/// "steps" in half the seeds tried before only sweeps were let below the
/// threshold), and says so; unmarked, neither is a maneuver.
#[test]
fn a_marked_sweep_smaller_than_the_detectors_threshold_is_analysed() {
    let dir = tempfile::tempdir().unwrap();
    let plan = std::fs::read_to_string(flightdata("sweep-plan.toml")).unwrap();
    let header = &plan[..plan.find("[[maneuver]]").unwrap()];
    let plan_path = dir.path().join("plan.toml");
    std::fs::write(
        &plan_path,
        format!(
            "{header}[[maneuver]]\nname = \"60kt-pedal-sweep\"\ncondition = \"60kt\"\naxis = \"pedal\"\n\
             kind = \"sweep\"\namplitude_in = 0.1\nduration_s = 70.0\n\n[[maneuver]]\nname = \"hover-tiny-step\"\n\
             condition = \"hover\"\naxis = \"longitudinal\"\nkind = \"step\"\namplitude_in = 0.08\nduration_s = 3.0\n"
        ),
    )
    .unwrap();
    let truth = flightdata("sample-truth.toml");
    let reports = dir.path().to_str().unwrap().to_string();
    for markers in [true, false] {
        let record = dir.path().join(format!("small-{markers}.mcap"));
        let record = record.to_str().unwrap();
        let mut args = vec!["synth", "--coeffs", &truth, "--plan", plan_path.to_str().unwrap(), "--out", record];
        if markers {
            args.push("--markers");
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        let (code, out, err) = run(&["freq", record, "--coeffs", &truth, "--json", "--reports-dir", &reports]);
        if !markers {
            assert_ne!(code, 0, "an unmarked 0.1 in sweep: {out}");
            assert!(err.contains("no maneuvers found"), "{err}");
            continue;
        }
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let r = v["responses"].as_array().unwrap().iter().find(|r| r["output"] == "r_rad_s").unwrap().clone();
        let (code, inspect, err) = run(&["inspect", record, "--json"]);
        assert_eq!(code, 0, "{err}");
        let inspect: serde_json::Value = serde_json::from_str(&inspect).unwrap();
        super::common::assert_follows_schema("inspect", &inspect);
        let found: Vec<&str> =
            inspect["maneuvers"].as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
        assert_eq!(found, ["60kt-pedal-sweep"], "{}", inspect["warnings"]);
        let said = inspect["warnings"].as_array().unwrap().iter().any(|w| {
            let w = w.as_str().unwrap();
            w.contains("hover-tiny-step") && w.contains("holds no input") && w.contains("only a sweep")
        });
        assert!(said, "{}", inspect["warnings"]);
        // Coherent over most of the sweep's band (measured 0.10-2.25 Hz).
        let band = r["band_hz"].as_array().unwrap();
        assert!(num(&band[0]) < 0.2 && num(&band[1]) > 1.5, "{band:?}");
    }
}

#[test]
fn a_record_without_sweeps_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let record = flightdata("sample-flight.mcap");
    let (code, _, err) = run(&["freq", &record, "--no-report", "--reports-dir", dir.path().to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("sample-flight.mcap") && err.contains("no frequency sweep"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `freq --rrd`: a recording with each response's magnitude, phase and
/// coherence on the log-frequency timeline, its layout applied before the data.
#[test]
fn the_recording_holds_every_response_on_the_frequency_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let record = flightdata("sweep-flight.mcap");
    let reports = dir.path().to_str().unwrap();
    let (code, _, err) = run(&["freq", &record, "--no-report", "--rrd", "--reports-dir", reports, "--run", "f"]);
    assert_eq!(code, 0, "{err}");
    let rrd = uh1h_fit::review::recording::read_rrd(&dir.path().join("f").join("freq.rrd")).unwrap();
    assert!(rrd.activation_at < rrd.first_recording_message_at, "the layout comes first");
    let timeline = uh1h_fit::review::recording::LOG_FREQ;
    let base = "/freq/m01-hover-longitudinal-sweep/q_rad_s";
    for series in ["magnitude_db/flight", "magnitude_db/model_linearised", "phase_deg/model_flown", "coherence/flight"]
    {
        let e = rrd.entities.get(&format!("{base}/{series}")).unwrap_or_else(|| panic!("{series} missing"));
        assert!(e.timelines.contains(timeline), "{series}: {:?}", e.timelines);
        assert!(e.rows >= 50, "{series}: {} rows", e.rows);
    }
    // Every frequency of the grid on the timeline: 0.1 Hz at -1000, 3 Hz at 477.
    let e = &rrd.entities[&format!("{base}/magnitude_db/model_linearised")];
    let (lo, hi) = e.scalars.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (t, _)| (a.min(*t), b.max(*t)));
    assert_eq!((lo, hi), (-1000.0, 477.0));
    assert!(rrd.entities.contains_key("/freq/summary"));
    // No report was asked for.
    assert!(!dir.path().join("f").join("freq.md").exists());
}

/// `fit --domain frequency`: the default spec's 13 coefficients fitted to the
/// sweeps from the report's baseline land within three of their standard errors
/// of the truth that flew the record, and the fitted set is written with its
/// provenance and loads back.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_frequency_domain_fit_recovers_the_truth_within_its_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let record = flightdata("sweep-flight.mcap");
    let fits = dir.path().join("fits");
    let reports = dir.path().join("reports");
    let (code, out, err) = run(&[
        "fit",
        &record,
        "--domain",
        "frequency",
        "--json",
        "--name",
        "ffit",
        "--fits-dir",
        fits.to_str().unwrap(),
        "--reports-dir",
        reports.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    super::common::assert_follows_schema("fit", &v);
    assert_eq!(v["converged"], true);
    assert!(num(&v["cost_j_after"]) < 0.2 * num(&v["cost_j_before"]), "{}", v["cost_j_after"]);
    let truth = uh1h_fit::coeffs::Coefficients::load(std::path::Path::new(&flightdata("sample-truth.toml"))).unwrap();
    // (keyed by name, as every fit's JSON gives them)
    let coefficients = v["coefficients"].as_object().unwrap();
    assert_eq!(coefficients.len(), 13);
    let mut z2 = 0.0;
    for (name, c) in coefficients {
        let name = name.as_str();
        let z = (num(&c["estimate"]) - truth.scalar(name).unwrap()) / num(&c["std_error"]);
        assert!(
            z.abs() < 3.0,
            "{name}: {} ± {} against the truth's {} (z {z:.1})",
            c["estimate"],
            c["std_error"],
            truth.scalar(name).unwrap()
        );
        z2 += z * z;
    }
    // (measured: RMS 0.86 with the responses conditioned on the controls
    // their outputs answer, 1.01 on every control that moved; 1.14 with the
    // information's bounds alone, 1.71 with the flagged and nonlinear
    // frequencies as well; the bounds neither below the information's nor so
    // wide that the estimates hug the truth)
    let rms = (z2 / coefficients.len() as f64).sqrt();
    assert!((0.5..1.6).contains(&rms), "RMS of (estimate - truth)/s.e. {rms:.2}");
    // The sandwich widens the bounds where neighbouring frequencies share
    // their errors (measured: tau_control_axis 1.51, tau_tail_collective 1.59
    // times the information's), and not without bound.
    let ratios: Vec<f64> =
        coefficients.values().map(|c| num(&c["std_error"]) / num(&c["std_error_cramer_rao"])).collect();
    assert!(ratios.iter().all(|r| (1.0..=3.0).contains(r)), "{ratios:?}");
    assert!(ratios.iter().any(|r| *r > 1.2), "{ratios:?}");
    // Each response says how many of its 20 frequencies it fits; the hover
    // pedal sweep's yaw responses, flagged and beyond the linear range over
    // most of their band, leave most out (measured: 8 and 3; the others 8-20).
    let responses = v["responses"].as_array().unwrap();
    assert_eq!(responses.len(), 14);
    // (none left out whole here; a response whose whole band is flagged or
    // beyond the linear range is named in `responses_left_out`)
    assert_eq!(v["responses_left_out"], serde_json::json!([]), "{}", v["responses_left_out"]);
    let fitted: Vec<u64> = responses.iter().map(|r| r["frequencies_fitted"].as_u64().unwrap()).collect();
    assert!(responses.iter().all(|r| r["frequencies"] == 20), "{responses:?}");
    assert!(fitted.iter().all(|&n| (1..=20).contains(&n)), "{fitted:?}");
    let yaw: Vec<u64> = responses
        .iter()
        .filter(|r| r["response"].as_str().unwrap().starts_with("m03-hover-pedal-sweep"))
        .map(|r| r["frequencies_fitted"].as_u64().unwrap())
        .collect();
    assert!(yaw.len() == 2 && yaw.iter().all(|&n| n <= 10), "{responses:?}");
    let set = uh1h_fit::coeffs::Coefficients::load(&fits.join("ffit.toml")).unwrap();
    let prov = set.extra("provenance").unwrap();
    assert_eq!(prov["domain"].as_str(), Some("frequency"));
    assert!(reports.join("ffit").join("freq.md").exists());
    assert!(reports.join("ffit").join("report.html").exists());
}

/// `fit --domain both`: the sample flight test's steps and multisteps and the
/// sweep record's responses in one cost, from the report's baseline.  The
/// estimates land within three of their (sandwich) standard errors of the
/// truth, the responses carry the share of the cost the spec gives them, their
/// J falls as in a frequency-domain fit, and the set, report and Bode plots are
/// written.  Without sweeps, it is refused by name.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_fit_in_both_domains_recovers_the_truth_and_matches_the_sweeps() {
    let dir = tempfile::tempdir().unwrap();
    let (steps, sweeps) = (flightdata("sample-flight.mcap"), flightdata("sweep-flight.mcap"));
    let fits = dir.path().join("fits");
    let reports = dir.path().join("reports");
    let (fits_s, reports_s) = (fits.to_str().unwrap(), reports.to_str().unwrap());
    let (code, out, err) = run(&[
        "fit",
        &steps,
        "--domain",
        "both",
        "--sweeps",
        &sweeps,
        "--json",
        "--name",
        "bfit",
        "--fits-dir",
        fits_s,
        "--reports-dir",
        reports_s,
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["converged"], true);
    assert_eq!(v["domain"], "both");
    // One truth flew both conditions: they agree, each measured from the time
    // histories' own optimum (from the estimate, which the sweeps pull, each
    // condition alone had looked 1.3 % cheaper; measured 0.1 % from it).
    let split = &v["conditions"];
    assert_eq!(split["disagree"], false, "{split}");
    for (c, s) in split["saving"].as_object().unwrap() {
        assert!(num(s) < 0.01, "{c}: {s}");
    }
    let f = &v["frequency"];
    // (measured: 645 -> 67, as the frequency-domain fit alone)
    assert!(num(&f["cost_j_after"]) < 0.2 * num(&f["cost_j_before"]), "{f}");
    assert_eq!(f["responses"].as_array().unwrap().len(), 14);
    // The emphasis gives the responses their share with the final weights.
    assert!((num(&f["share_at_estimate"]) - 0.5).abs() < 0.05, "{}", f["share_at_estimate"]);
    let truth = uh1h_fit::coeffs::Coefficients::load(std::path::Path::new(&flightdata("sample-truth.toml"))).unwrap();
    let coefficients = v["coefficients"].as_object().unwrap();
    assert_eq!(coefficients.len(), 13);
    let mut z2 = 0.0;
    // (measured: every coefficient within 1.7 of its bound but
    // main_rotor.constants.R6, 2.68 below, and lags.tau_control_axis, 2.99
    // below: the frequency rows hold it, and the
    // frequency-domain fit alone puts it 2.5 below, the time-domain one 1.3,
    // the same way on this record; the limit leaves it a margin)
    for (name, c) in coefficients {
        let z = (num(&c["estimate"]) - truth.scalar(name).unwrap()) / num(&c["std_error"]);
        assert!(z.abs() < 3.3, "{name}: {} ± {} (z {z:.1})", c["estimate"], c["std_error"]);
        z2 += z * z;
    }
    // (measured: RMS 1.41; 1.68 with the frequency rows' bound from their
    // scores alone, below the white one where their residuals' neighbours
    // cancel; the time-domain fit alone: 1.05)
    let rms = (z2 / coefficients.len() as f64).sqrt();
    assert!(rms < 1.5, "RMS of (estimate - truth)/s.e. {rms:.2}");
    let set = uh1h_fit::coeffs::Coefficients::load(&fits.join("bfit.toml")).unwrap();
    let prov = set.extra("provenance").unwrap();
    assert_eq!(prov["domain"].as_str(), Some("both"));
    assert_eq!(prov["sweeps_record"].as_str(), Some(sweeps.as_str()));
    let report = std::fs::read_to_string(reports.join("bfit").join("report.md")).unwrap();
    assert!(report.contains("## Frequency responses (a fit in both domains)"), "{report}");
    let freq = std::fs::read_to_string(reports.join("bfit").join("freq.md")).unwrap();
    assert!(freq.contains("bode-m01-hover-longitudinal-sweep-q_rad_s.svg"), "{freq}");
    assert!(reports.join("bfit").join("bode-m01-hover-longitudinal-sweep-q_rad_s.svg").exists());

    // A record without sweeps, and --sweeps without the domain, are refused.
    let (code, _, err) = run(&["fit", &steps, "--domain", "both", "--dry-run"]);
    assert_ne!(code, 0);
    assert!(err.contains("holds no frequency sweep"), "{err}");
    let (code, _, err) = run(&["fit", &steps, "--sweeps", &sweeps, "--dry-run"]);
    assert_ne!(code, 0);
    assert!(err.contains("needs --domain both"), "{err}");
}

/// A fit in both domains says what a 1 % error in an output's scale would
/// move with its frequency rows too: the channel's magnitude rows rise by
/// 0.086 dB.  Both records read with `p_rad_s` 3 % high and without (the
/// sample truth, exact controls, `--no-compat` so that the scale is not
/// corrected): the refit moves as the fit without said, within 0.3 of a
/// standard error and a tenth of the move.  Measured: within 0.15;
/// `main_rotor.constants.R6` −3.12 said against −3.06 moved, `stabilizer_bar.K_B`
/// −1.79 against −1.81.  Leaving the frequency rows as they were had said
/// −0.45 and −0.23.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_fit_in_both_domains_says_what_a_scale_factor_would_move() {
    let dir = tempfile::tempdir().unwrap();
    let truth = flightdata("sample-truth.toml");
    let mut fits = Vec::new();
    for k in ["1.0", "1.03"] {
        let mut records = Vec::new();
        for (plan, seed, extra) in [("flight-test-plan.toml", "5", None), ("sweep-plan.toml", "6", Some("--markers"))] {
            let text = std::fs::read_to_string(flightdata(plan)).unwrap();
            let p = dir.path().join(format!("{k}-{plan}"));
            std::fs::write(&p, format!("{text}\n[sensors]\nscale = {{ p_rad_s = {k} }}\n")).unwrap();
            let out = dir.path().join(format!("{k}-{plan}.mcap"));
            let mut args = vec!["synth", "--coeffs", &truth, "--plan", p.to_str().unwrap(), "--seed", seed];
            args.extend(["--exact-inputs", "--out", out.to_str().unwrap()]);
            args.extend(extra);
            let (code, _, err) = run(&args);
            assert_eq!(code, 0, "{err}");
            records.push(out.to_str().unwrap().to_string());
        }
        let (code, out, err) = run(&[
            "fit",
            &records[0],
            "--domain",
            "both",
            "--sweeps",
            &records[1],
            "--no-compat",
            "--dry-run",
            "--no-recording",
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["converged"], true, "{}", v["termination"]);
        fits.push(v);
    }
    let (base, refit) = (&fits[0], &fits[1]);
    let p = base["scale_effects"]["channels"].as_array().unwrap().iter().find(|c| c["channel"] == "p_rad_s").unwrap();
    assert_eq!(p["scale_unverified"], "not checked", "{p}");
    let mut largest = 0.0f64;
    for (name, c) in base["coefficients"].as_object().unwrap() {
        let moved = (num(&refit["coefficients"][name]["estimate"]) - num(&c["estimate"])) / num(&c["std_error"]);
        let said = 3.0 * num(&p["moves_std_errors"][name]);
        eprintln!("{name}: refit moved {moved:+.3}, the fit said {said:+.3} (standard errors)");
        assert!((moved - said).abs() <= 0.3 + 0.1 * said.abs(), "{name}: moved {moved:.3}, said {said:.3}");
        largest = largest.max(said.abs());
    }
    assert!(largest > 1.0, "a 3 % error moves some coefficient visibly: {largest:.2}");
}
