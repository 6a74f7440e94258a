//! One model for hover and forward flight: a truth that differs between the
//! conditions in one coefficient, found and answered; a truth that does not,
//! left alone.
//!
//! The records are flown by `synth` through flight-test sensors with exact control
//! positions (output error's premise; control sensors' noise biases each
//! condition's own estimate, which the one-set fit reads as a disagreement of a
//! few per cent, see docs/estimation.md) and with the report's baseline moved in the quick spec's
//! three free coefficients (`tail_rotor.T4` 17.5, `stabilizer_bar.K_B` 0.46,
//! `lags.tau_control_axis` 0.16), once as it is and once with `tail_rotor.T4`
//! scheduled on airspeed (14.9 in hover, 17.5 at 60 kt: the tail rotor's damping
//! is the coefficient TM-73254's authors tuned by hand).  The fits take the quick
//! spec's four steps (a longitudinal and a pedal step in each condition); every
//! coefficient they do not free is the truth's, so a disagreement between the
//! conditions is the schedule's alone.

use uh1h_fit::coeffs::{Coefficients, Schedule};
use uh1h_fit::fit::conditions::DISAGREE_P;
use uh1h_fit::fit::{self, FitResult, FitSpec};
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::maneuver::{self, Maneuver};
use uh1h_fit::study::schedule_search::{REQUIRED_P, ScheduleSearch, Screening, find_schedule, find_schedule_with};
use uh1h_fit::synth::SynthOptions;

use super::common::{flight_test_plan, fly, start};

const HOVER_T4: f64 = 14.9;
const SIXTY_T4: f64 = 17.5;

fn truth(scheduled: bool) -> Coefficients {
    let mut t = Coefficients::baseline().unwrap();
    for (name, v) in [("tail_rotor.T4", SIXTY_T4), ("stabilizer_bar.K_B", 0.46), ("lags.tau_control_axis", 0.16)] {
        t.set_scalar(name, v).unwrap();
    }
    if scheduled {
        t.with_schedule(Schedule::new("tail_rotor.T4", vec![0.0, 60.0], vec![HOVER_T4, SIXTY_T4]).unwrap()).unwrap()
    } else {
        t
    }
}

fn record(truth: &Coefficients, opts: &SynthOptions) -> (FlightRecord, Vec<Maneuver>) {
    let r = fly(truth, &flight_test_plan(), opts);
    let m = maneuver::detect(&r);
    (r, m)
}

/// The quick spec with the default spec's sensor biases (the test day's, shared
/// by every maneuver) and the stabilizer bar's state at each window's start
/// estimated too (else it is flown from the measured, noisy rates): errors the
/// conditions would share unequally.
fn spec() -> FitSpec {
    let biases = r#"p_rad_s = "global"
q_rad_s = "global"
r_rad_s = "global"
phi_rad = "global"
theta_rad = "global"
psi_rad = "per_maneuver"
ax_m_s2 = "global"
ay_m_s2 = "global"
az_m_s2 = "global""#;
    let text = include_str!("../fixtures/quick-spec.toml")
        .replace(r#""theta_rad"]"#, r#""theta_rad", "a1cb_rad", "b1cb_rad"]"#)
        .replace(r#"psi_rad = "per_maneuver""#, biases);
    assert!(text.contains("a1cb_rad") && text.contains(r#"az_m_s2 = "global""#));
    FitSpec::from_toml_str(&text, "quick spec").unwrap()
}

fn joint(r: &FlightRecord, m: &[Maneuver], spec: &FitSpec) -> FitResult {
    fit::run(r, m, &uh1h_fit::tm73254::Tm73254::for_record(r), &start(r), spec, Vec::new()).unwrap()
}

/// The search that screens its candidates by the score test against the one
/// that refits every one: the same verdict; every candidate it
/// refitted as refitting all gives it (its estimates within 0.01 of their
/// standard errors); every one it did not, one that the refit finds far from
/// significant or behind the best; its one-step values near the refit's.
fn same_verdict_as_refitting_all(screened: &ScheduleSearch, all: &ScheduleSearch) {
    assert_eq!(screened.required().map(|c| &c.name), all.required().map(|c| &c.name));
    assert_eq!(screened.candidates.len(), all.candidates.len());
    for c in &all.candidates {
        let s = screened.candidates.iter().find(|x| x.name == c.name).unwrap();
        let (score, lr) = (c.score.expect("a score test"), c.test.expect("a refit"));
        eprintln!(
            "{}: score {:.3} (corrected {:.3}, k {:.2}), likelihood ratio {:.3} (corrected {:.3}, k {:.2}); refitted: {}",
            c.name,
            score.statistic,
            score.corrected,
            score.correction,
            lr.statistic,
            lr.corrected,
            lr.correction,
            s.refitted
        );
        if s.refitted {
            for ((_, a, se), (_, b, _)) in c.values.iter().zip(&s.values) {
                assert!((a - b).abs() <= 0.01 * se, "{}: {a} vs {b} ± {se}", c.name);
            }
            assert_eq!(s.test, c.test, "{}", c.name);
        } else {
            // Left out: far from significant, or (significant, say) unable to
            // beat the best, the only one that can be required.
            let first = &all.candidates[0];
            assert!(
                c.p_single() > 100.0 * REQUIRED_P || (first.name != c.name && first.refitted),
                "{}: p {} left out",
                c.name,
                c.p_single()
            );
            // One Gauss-Newton step lands near the refit's values.
            for ((_, a, se), (_, b, _)) in c.values.iter().zip(&s.values) {
                assert!((a - b).abs() <= 0.5 * se, "{}: refit {a} vs one step {b} ± {se}", c.name);
            }
        }
    }
}

#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_coefficient_that_differs_between_conditions_is_found_and_scheduled() {
    let (r, m) = record(&truth(true), &SynthOptions { exact_inputs: true, ..SynthOptions::new(4242) });
    let spec = spec();
    let one = joint(&r, &m, &spec);
    // The one-set fit ends with its compromise, between the two truths, and says
    // that the conditions disagree, where, and what to run.
    let t4 = one.coefficients().find(|p| p.label == "tail_rotor.T4").unwrap().estimate;
    assert!(t4 > HOVER_T4 && t4 < SIXTY_T4, "the one set's T4 {t4} is a compromise");
    let split = one.split.as_ref().expect("two conditions give a split");
    assert!(split.disagree(), "{:?}", split.lines("r"));
    let lines = split.lines("rec.mcap").join("\n");
    assert!(lines.contains("tail_rotor.T4") && lines.contains("--find-schedule"), "{lines}");
    assert!(
        split.carriers.first().is_some_and(|c| c.maneuver.contains("pedal")),
        "the pedal steps carry the disagreement: {:?}",
        split.carriers
    );

    let search = find_schedule(&r, &m, &uh1h_fit::tm73254::Tm73254::for_record(&r), &spec, &one, |_, _, _| {}).unwrap();
    same_verdict_as_refitting_all(
        &search,
        &find_schedule_with(
            &r,
            &m,
            &uh1h_fit::tm73254::Tm73254::for_record(&r),
            &spec,
            &one,
            Screening::RefitAll,
            |_, _, _| {},
        )
        .unwrap(),
    );
    let names: Vec<(String, f64)> = search.candidates.iter().map(|c| (c.name.clone(), c.p_value())).collect();
    let best = &search.candidates[0];
    assert_eq!(best.name, "tail_rotor.T4", "{names:?}");
    assert!(best.p_value() < 1e-3 && best.required(), "{names:?}");
    assert!(search.required().is_some());
    // Every condition's fit improves, the forward flight's most (T4 moved most there).
    assert!(best.variance_fall.iter().all(|(_, f)| *f > 0.0), "{:?}", best.variance_fall);
    // The scheduled fit recovers both values within three of their standard errors.
    for (cond, v, se) in &best.values {
        let want = if cond == "hover" { HOVER_T4 } else { SIXTY_T4 };
        assert!((v - want).abs() < 3.0 * se, "{cond}: T4 {v} ± {se}, truth {want}");
    }
    // The scheduled set written is a valid set everywhere: it carries its schedule.
    let fitted = &best.fit.as_ref().unwrap().fitted;
    let text = best.fit.as_ref().unwrap().fitted_toml("scheduled").unwrap();
    let back = Coefficients::from_toml_str(&text, "scheduled.toml").unwrap();
    assert!(back == *fitted && back.schedule("tail_rotor.T4").is_some());
}

#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn one_truth_for_both_conditions_needs_no_schedule() {
    let (r, m) = record(&truth(false), &SynthOptions { exact_inputs: true, ..SynthOptions::new(4242) });
    let spec = spec();
    let one = joint(&r, &m, &spec);
    assert!(one.converged(), "{}", one.termination());
    let split = one.split.as_ref().unwrap();
    assert!(!split.disagree(), "{:?}", split.lines("r"));
    let search = find_schedule(&r, &m, &uh1h_fit::tm73254::Tm73254::for_record(&r), &spec, &one, |_, _, _| {}).unwrap();
    same_verdict_as_refitting_all(
        &search,
        &find_schedule_with(
            &r,
            &m,
            &uh1h_fit::tm73254::Tm73254::for_record(&r),
            &spec,
            &one,
            Screening::RefitAll,
            |_, _, _| {},
        )
        .unwrap(),
    );
    assert!(search.required().is_none());
    for c in &search.candidates {
        assert!(c.test.is_some(), "{}: {:?}", c.name, c.error);
        assert!(c.p_value() > 0.01, "{}: p {} (single test {})", c.name, c.p_value(), c.p_single());
    }
}

/// The trade-off front of the record whose conditions disagree: more than one
/// point, every point a converged fit, each end as good for its own condition as
/// that condition fitted alone, the price of one model above 1 for both
/// conditions in between, and `tail_rotor.T4` the coefficient they fight over.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_front_of_a_record_whose_conditions_disagree_shows_the_price_of_one_model() {
    let (r, m) = record(&truth(true), &SynthOptions { exact_inputs: true, ..SynthOptions::new(4242) });
    let front = uh1h_fit::study::pareto::front(
        &r,
        &m,
        &uh1h_fit::tm73254::Tm73254::for_record(&r),
        &start(&r),
        &spec(),
        5,
        |_| {},
    )
    .unwrap();
    assert!(front.points.len() >= 5);
    for p in &front.points {
        assert!(p.converged, "w = {}: {}", p.weight_hover, p.termination);
    }
    let (first, last) = (&front.points[0], front.points.last().unwrap());
    // The ends are the separate fits: each exactly as good as its condition alone.
    assert!((first.price_forward - 1.0).abs() < 1e-6 && first.price_hover > 1.2, "all forward: {first:?}");
    assert!((last.price_hover - 1.0).abs() < 1e-6 && last.price_forward > 1.2, "all hover: {last:?}");
    let knee = &front.points[front.knee];
    assert!(knee.price_hover > 1.0 && knee.price_forward > 1.0, "{knee:?}");
    // Along the front the hover price falls as its weight grows, the forward price rises.
    for w in front.points.windows(2) {
        assert!(w[1].price_hover <= w[0].price_hover * 1.001 && w[1].price_forward >= w[0].price_forward * 0.999);
    }
    let contested = front.contested();
    assert_eq!(contested.first().map(|c| c.0.as_str()), Some("tail_rotor.T4"), "{contested:?}");
    let t4 =
        |p: &uh1h_fit::study::pareto::ParetoPoint| p.coefficients.iter().find(|c| c.0 == "tail_rotor.T4").unwrap().1;
    assert!((t4(first) - SIXTY_T4).abs() < 0.2 && (t4(last) - HOVER_T4).abs() < 0.2, "{} .. {}", t4(first), t4(last));
    // The JSON the command prints.
    let v = uh1h_fit::json::value(&front.json());
    let p0 = &v["points"][0];
    for key in ["weight_hover", "cost_hover", "cost_60kt", "price_hover", "price_60kt"] {
        assert!(p0[key].is_number(), "{key}: {p0}");
    }
    assert!(p0["coefficients"]["tail_rotor.T4"].is_number());
}

/// A schedule point that no maneuver flies (100 kt here) has nothing to fit: it
/// gets no parameter and keeps its starting value, while the points that are
/// flown are estimated with finite bounds.
#[test]
fn a_schedule_point_no_maneuver_flies_keeps_its_starting_value() {
    let (r, m) = record(&truth(true), &SynthOptions { exact_inputs: true, ..SynthOptions::new(4242) });
    let spec = spec().with_schedule("tail_rotor.T4", &[0.0, 60.0, 100.0]).unwrap();
    let res = fit::run(&r, &m, &uh1h_fit::tm73254::Tm73254::for_record(&r), &start(&r), &spec, Vec::new()).unwrap();
    let labels: Vec<&str> = res.coefficients().map(|p| p.label.as_str()).collect();
    assert!(labels.contains(&"tail_rotor.T4@0kt") && labels.contains(&"tail_rotor.T4@60kt"), "{labels:?}");
    assert!(!labels.iter().any(|l| l.contains("@100kt")), "{labels:?}");
    for p in res.coefficients() {
        assert!(p.std_error.is_finite() && p.std_error > 0.0, "{}: {}", p.label, p.std_error);
    }
    let s = res.fitted.schedule("tail_rotor.T4").expect("the fitted set is scheduled");
    assert_eq!(s.points_kt, vec![0.0, 60.0, 100.0]);
    assert_eq!(s.values[2], start(&r).scalar("tail_rotor.T4").unwrap());
}

/// The shipped records, fitted by the default spec with their noisy control
/// sensors: `flightdata/speed-mismatch.mcap`, whose truth's `tail_rotor.T4` is
/// 15.8 in hover and 17.5 at 60 kt, is told to disagree, T4 first, each
/// condition's own T4 on its side of the compromise; the sample record, one
/// truth, is told to agree.  (Each condition's variance had been widened by the
/// joint fit's colored-residual ratio, in which a compromise's residuals carry
/// the disagreement itself: once the inputs' noise was in the bounds too, the
/// speed-mismatch record read p = 1.7e-3, "within chance".)
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn the_shipped_records_are_told_apart_with_noisy_control_sensors() {
    let conditions = |name: &str| {
        let (code, out, err) =
            super::common::run_cli(&["fit", &super::common::flightdata(name), "--json", "--dry-run", "--no-recording"]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["conditions"].clone()
    };
    let num = super::common::num;
    let mismatch = conditions("speed-mismatch.mcap");
    assert_eq!(mismatch["disagree"], true, "{mismatch}");
    assert!(num(&mismatch["p_value"]) < 1e-6, "{mismatch}");
    let params = mismatch["parameters"].as_array().unwrap();
    let first = params.iter().max_by(|a, b| num(&a["z"]).total_cmp(&num(&b["z"]))).unwrap();
    assert_eq!(first["label"], "tail_rotor.T4", "{mismatch}");
    let own = |c: &str| num(&first["own"][c]["estimate"]);
    let joint = num(&first["joint"]);
    assert!(own("hover") < joint && joint < own("60kt"), "{first}");
    assert!((own("hover") - 15.8).abs() < 0.1 && (own("60kt") - 17.5).abs() < 0.1, "{first}");
    let sample = conditions("sample-flight.mcap");
    assert_eq!(sample["disagree"], false, "{sample}");
    assert!(num(&sample["p_value"]) > DISAGREE_P, "{sample}");
}

/// By the filter-error method the search cannot take output error's score
/// test (output error's residuals and sensitivities at a filter-error estimate
/// hold the gusts the filter took out: on a record in light turbulence every
/// candidate read p = 1, none was refitted, and the verdict was "no candidate
/// is required"): it refits every candidate, says why, and ranks first the
/// coefficient the truth schedules, significant and its values near the
/// truth's.  (It is not "required": the filter holds the innovations near the
/// noise whatever the model, so no condition's variance falls by 1 %.)
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_filter_error_search_refits_every_candidate_and_finds_the_schedule() {
    let opts = SynthOptions { turbulence: Some(uh1h_fit::turbulence::Level::Light), ..SynthOptions::new(77) };
    let (r, m) = record(&truth(true), &opts);
    let mut spec = spec();
    spec.options.method = fit::spec::Method::FilterError;
    let one = joint(&r, &m, &spec);
    assert!(one.converged(), "{}", one.termination());
    let search = find_schedule(&r, &m, &uh1h_fit::tm73254::Tm73254::for_record(&r), &spec, &one, |_, _, _| {}).unwrap();
    assert!(search.score_error.as_deref().is_some_and(|e| e.contains("filter-error")), "{:?}", search.score_error);
    for c in &search.candidates {
        assert!(c.refitted && c.test.is_some(), "{}: {:?}", c.name, c.error);
    }
    let best = &search.candidates[0];
    assert_eq!(best.name, "tail_rotor.T4", "{:#?}", search.candidates.iter().map(|c| &c.name).collect::<Vec<_>>());
    assert!(best.converged && best.p_adjusted < REQUIRED_P && best.test.is_some_and(|t| t.delta_bic < 0.0));
    for ((_, v, se), truth) in best.values.iter().zip([HOVER_T4, SIXTY_T4]) {
        assert!((v - truth).abs() < 3.0 * se, "T4 {v} ± {se} against {truth}");
    }
}
