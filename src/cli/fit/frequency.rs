//! What `fit FILE --domain frequency` prints: the responses' costs before and
//! after, the estimates, and where the fitted set and its review went.

use uh1h_fit::verbs::fit::{FitRun, FrequencyRun};

pub fn print(run: &FitRun, f: &FrequencyRun) {
    let fit = &f.fit;
    let (j0, j1) = fit.totals();
    println!(
        "frequency-domain fit of {} ({} responses): sum of J {:.0} -> {:.0}, {} in {} iterations",
        fit.record,
        fit.costs.len(),
        j0,
        j1,
        fit.outcome.text(),
        fit.iterations
    );
    if let Some(c) = &fit.compat {
        println!("  {}", c.line());
    }
    println!("  {:<34} {:>12} {:>12} {:>10}", "coefficient", "start", "estimate", "s.e.");
    for e in &fit.estimates {
        println!("  {:<34} {:>12.5} {:>12.5} {:>10.3e}", e.label, e.baseline, e.estimate, e.std_error);
    }
    let w = fit.costs.iter().map(|c| c.0.len()).max().unwrap_or(8);
    println!("  {:<w$} {:>8} {:>8}", "response", "J start", "J fit");
    for (l, b, a) in &fit.costs {
        println!("  {l:<w$} {b:>8.0} {a:>8.0}");
    }
    if let Some(p) = &run.fitted_set {
        println!("fitted set: {}", p.display());
    }
    if let Some(r) = &run.report {
        println!("report: {}", r.display());
    }
    if !fit.converged() {
        eprintln!("warning: the fit did not converge ({}); its best iterate is written, marked so", fit.outcome.text());
    }
}
