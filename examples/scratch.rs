use uh1h_fit::coeffs::Coefficients;
use uh1h_fit::export::to_mcap;
use uh1h_fit::fit::FitSpec;
use uh1h_fit::synth::{Plan, SynthOptions, generate};
fn main() {
    let clean = std::env::args().nth(1).as_deref() == Some("clean");
    let truth = Coefficients::load(std::path::Path::new("flightdata/sample-truth.toml")).unwrap();
    let plan = Plan::from_toml_str(
        &std::fs::read_to_string(std::env::var("PLAN").unwrap_or("flightdata/flight-test-plan.toml".into())).unwrap(),
        "p",
    )
    .unwrap();
    let s = generate(
        &truth,
        &plan,
        &SynthOptions {
            seed: std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(11519),
            markers: false,
            clean,
        },
    )
    .unwrap();
    let bytes = to_mcap(&s.streams, &s.metadata, &s.markers).unwrap();
    let r = uh1h_fit::ingest::read_bytes(bytes, uh1h_fit::ingest::Format::Mcap, "x.mcap", &Default::default()).unwrap();
    let ms = uh1h_fit::maneuver::detect(&r);
    let spec = match std::env::var("SPEC") {
        Ok(p) => FitSpec::load(std::path::Path::new(&p)).unwrap(),
        Err(_) => FitSpec::default_spec().unwrap(),
    };
    let base = uh1h_fit::loading::with_loading(&Coefficients::baseline().unwrap(), Some(6158.0), Some(139.74)).unwrap();
    let res = uh1h_fit::fit::run(&r, &ms, &base, &spec, vec![Box::new(uh1h_fit::fit::observe::Log)]).unwrap();
    println!(
        "{} iters {} cost {:.4e}->{:.4e} {:.1}s",
        res.termination, res.iterations, res.cost_before, res.cost_after, res.seconds
    );
    for p in res.coefficients() {
        let t = truth.scalar(&p.label).unwrap();
        println!(
            "{:<28} est {:>10.5} truth {:>10.5}  se {:.2e} se_cr {:.2e}  z {:+.1}",
            p.label,
            p.estimate,
            t,
            p.std_error,
            p.std_error_cramer_rao,
            (p.estimate - t) / p.std_error
        );
    }
    println!("noise {:?}", res.noise_sigma);
    // which parameters move most in the last iterations, in units of their std error
    let se: Vec<f64> = res
        .parameters
        .iter()
        .filter(|p| p.status != uh1h_fit::fit::ParamStatus::InsensitiveFixed)
        .map(|p| p.std_error)
        .collect();
    let labels: Vec<&str> = res
        .parameters
        .iter()
        .filter(|p| p.status != uh1h_fit::fit::ParamStatus::InsensitiveFixed)
        .map(|p| p.label.as_str())
        .collect();
    for w in res.history.windows(2).skip(3) {
        let mut moves: Vec<(f64, &str)> = w[1]
            .params
            .iter()
            .zip(&w[0].params)
            .zip(&se)
            .zip(&labels)
            .map(|(((a, b), s), l)| ((a - b).abs() / s, *l))
            .collect();
        moves.sort_by(|a, b| b.0.total_cmp(&a.0));
        println!("it {}: {:?}", w[1].iteration, &moves[..4]);
    }
}
