//! Output error with the measured inputs' noise (the default estimator)
//! against truth: a small Monte Carlo of the sample's flight test, and records
//! whose control positions are exact.

use rayon::prelude::*;
use uh1h_fit::fit::{self, FitResult, FitSpec, ParamStatus};
use uh1h_fit::synth::SynthOptions;

use super::common::{flight_test_plan as plan, fly, sample_truth as truth};

/// The default fit of the plan flown by the truth with `opts`, as a Monte
/// Carlo job runs it (the record through MCAP, the compatibility check, the
/// default spec, or the default spec with `method`).
fn fit_flown(opts: &SynthOptions, method: Option<&str>) -> FitResult {
    let (r, _) = uh1h_fit::compat::prepare(fly(&truth(), &plan(), opts)).unwrap();
    let setup = fit::setup(&r, None, None, None, None).unwrap();
    let spec = match method {
        None => setup.spec,
        Some(m) => {
            let text = fit::spec::DEFAULT_SPEC.replacen("[fit]\n", &format!("[fit]\nmethod = \"{m}\"\n"), 1);
            FitSpec::from_toml_str(&text, "default spec, another method").unwrap()
        }
    };
    let res = fit::run(
        &r,
        &setup.detection.maneuvers,
        &uh1h_fit::tm73254::Tm73254::for_record(&r),
        &setup.base,
        &spec,
        Vec::new(),
    )
    .unwrap();
    assert!(res.converged(), "seed {}: {}", opts.seed, res.termination());
    res
}

/// (estimate − truth) / s.e. of every estimated coefficient, with the bound
/// `se` takes.
fn z_of(res: &FitResult, se: impl Fn(&fit::result::Estimate) -> f64) -> Vec<f64> {
    let truth = truth();
    res.coefficients()
        .filter(|p| p.status != ParamStatus::InsensitiveFixed)
        .map(|p| (p.estimate - truth.scalar(&p.label).unwrap()) / se(p))
        .collect()
}

struct Coverage {
    in_1: f64,
    in_1_96: f64,
    rms: f64,
}

fn coverage(z: &[f64]) -> Coverage {
    let n = z.len() as f64;
    Coverage {
        in_1: z.iter().filter(|v| v.abs() <= 1.0).count() as f64 / n,
        in_1_96: z.iter().filter(|v| v.abs() <= 1.96).count() as f64 / n,
        rms: (z.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
    }
}

/// Thirty seeds of the sample's flight test (new pilot, airspeeds, sensor
/// biases and noise each), noisy control sensors as shipped, fitted by the
/// default estimator: pooled over the thirteen coefficients, the intervals
/// hold the truth as often as they say.  The limits are wide for 390
/// estimates correlated within each fit (the 200-seed figures are in
/// docs/estimation.md: 95.0 % and 70.7 %).  The Cramér-Rao bounds of the same
/// fits, which take the controls as exact and the residuals as white, fail
/// the same test: it can tell.
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn a_monte_carlo_of_the_flight_test_finds_the_bounds_honest_with_noisy_controls() {
    let results: Vec<FitResult> =
        (1..=30u64).into_par_iter().map(|seed| fit_flown(&SynthOptions::new(seed), None)).collect();
    let z: Vec<f64> = results.iter().flat_map(|r| z_of(r, |p| p.std_error)).collect();
    let z_cr: Vec<f64> = results.iter().flat_map(|r| z_of(r, |p| p.std_error_cramer_rao)).collect();
    assert_eq!(z.len(), 30 * 13, "every coefficient estimated in every fit");
    let (c, cr) = (coverage(&z), coverage(&z_cr));
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    eprintln!(
        "30 seeds: within 1 s.e. {:.3}, within 1.96 s.e. {:.3}, RMS z {:.2}, mean z {mean:+.2}; \
         Cramér-Rao: {:.3}, {:.3}, {:.2}",
        c.in_1, c.in_1_96, c.rms, cr.in_1, cr.in_1_96, cr.rms
    );
    assert!((0.90..=0.99).contains(&c.in_1_96), "95 % intervals hold the truth {:.3} of the time", c.in_1_96);
    assert!((0.58..=0.80).contains(&c.in_1), "68 % intervals hold the truth {:.3} of the time", c.in_1);
    assert!((0.85..=1.2).contains(&c.rms), "RMS z {:.2}", c.rms);
    assert!(mean.abs() < 0.2, "mean z {mean:+.2}");
    assert!(cr.in_1_96 < 0.85 && cr.rms > 1.4, "the Cramér-Rao bounds: {:.3}, RMS z {:.2}", cr.in_1_96, cr.rms);
    // Every bound says how much of it is the inputs' noise.
    for r in &results {
        assert_eq!(r.method, fit::spec::Method::InputNoise);
        assert!(r.input_noise.is_some(), "the inputs' noise is in the bounds");
        for p in r.coefficients() {
            assert!((0.0..=1.0).contains(&p.input_noise_share), "{}: share {}", p.label, p.input_noise_share);
        }
    }
}

/// Controls measured exactly: output error's premise.  The default estimator
/// reads their sensors' noise off the record (next to nothing), and keeps
/// output error's estimates; its bounds widen only by what the rate gyros'
/// noise does to the stabilizer bar's state at each window's start (the bar
/// flies the measured rates of the seconds before it): up to about 1.5 times
/// on the pitch-moment terms, which a Monte Carlo of noise realisations of one
/// flight with exact controls asks for (output error's RMS z there: 1.74 on
/// `fuselage.M1`, 1.20 with the bar's history in the bounds; docs/estimation.md).
/// With the same flight's noisy control sensors every bound widens further.
/// The bounds say which is which: with exact controls the controls' part of
/// every variance is next to nothing and the bar's gyros' part is the rest of
/// the inputs' share, so that without the gyros' part the bounds are output
/// error's to within 5 % (measured on seed 3: 0.996 to 1.006).
#[test]
#[ignore = "slow: in the full run, `cargo test -- --include-ignored`"]
fn with_exact_controls_only_the_bars_history_widens_the_bounds() {
    let exact = SynthOptions { exact_inputs: true, ..SynthOptions::new(11519) };
    let noisy = SynthOptions::new(11519);
    let ((with, without), (noisy_with, noisy_without)) = rayon::join(
        || rayon::join(|| fit_flown(&exact, None), || fit_flown(&exact, Some("output_error"))),
        || rayon::join(|| fit_flown(&noisy, None), || fit_flown(&noisy, Some("output_error"))),
    );
    assert_eq!((with.method, without.method), (fit::spec::Method::InputNoise, fit::spec::Method::OutputError));
    assert!(with.input_noise.is_some() && without.input_noise.is_none());
    let controls = |r: &FitResult| -> Vec<f64> { r.control_noise.iter().map(|c| c.sigma_in).collect() };
    for (e, n) in controls(&with).iter().zip(controls(&noisy_with)) {
        assert!(*e < 0.05 * n, "exact controls read as {e:.2e} in against {n:.2e} in");
    }
    let ratios = |a: &FitResult, b: &FitResult| -> Vec<(String, f64)> {
        a.coefficients().zip(b.coefficients()).map(|(p, q)| (p.label.clone(), p.std_error / q.std_error)).collect()
    };
    for (a, b) in with.coefficients().zip(without.coefficients()) {
        assert_eq!(a.estimate, b.estimate, "{}: one estimator's estimate", a.label);
    }
    let (exact_ratio, noisy_ratio) = (ratios(&with, &without), ratios(&noisy_with, &noisy_without));
    eprintln!("s.e. over output error's, exact controls: {exact_ratio:.2?}\nnoisy controls: {noisy_ratio:.2?}");
    for ((name, e), (_, n)) in exact_ratio.iter().zip(&noisy_ratio) {
        assert!((0.999..=1.7).contains(e), "{name}: exact controls widen the bound {e:.2} times");
        assert!(*n > *e, "{name}: noisy controls widen it {n:.2} times, exact ones {e:.2}");
    }
    assert!(noisy_ratio.iter().all(|(_, r)| *r >= 1.0) && noisy_ratio.iter().any(|(_, r)| *r > 1.3));
    for (p, q) in with.coefficients().zip(without.coefficients()) {
        let controls = p.input_noise_share - p.input_noise_share_gyros;
        assert!(controls.abs() < 0.02, "{}: exact controls give {controls:.3} of its variance", p.label);
        let without_gyros = p.std_error * (1.0 - p.input_noise_share_gyros).sqrt() / q.std_error;
        assert!(
            (0.98..=1.05).contains(&without_gyros),
            "{}: without the bar's gyros the bound is {without_gyros:.3} times output error's",
            p.label
        );
    }
    // With noisy controls, the controls' part is most of the inputs' share.
    let controls_part: f64 =
        noisy_with.coefficients().map(|p| p.input_noise_share - p.input_noise_share_gyros).sum::<f64>() / 13.0;
    assert!(controls_part > 0.3, "the controls' mean share of the variances {controls_part:.2}");
    for p in noisy_with.coefficients() {
        assert!(p.input_noise_share > 0.2, "{}: {:.2} of its variance from the inputs", p.label, p.input_noise_share);
    }
}
