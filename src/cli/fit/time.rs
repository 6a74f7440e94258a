//! What `fit` prints after a time-domain fit (and one in both domains).

use uh1h_fit::verbs::fit_run::{FitRun, ModelFit, TimeFit};

use super::summary::{print_holdout, print_search, print_structure_search, print_summary};

/// The summary, the searches' tables, the cross-validation and where things went.
pub fn print(run: &FitRun, t: &TimeFit) {
    if let Some(c) = &t.sweeps_compat {
        println!("sweeps: {}", c.line());
    }
    print_summary(&t.result, run.fitted_set.as_deref());
    let (caveat, negative) = (t.result.search_caveat(), t.result.search_negative_caveat());
    let but = |required: bool| {
        let c = if required { &caveat } else { &negative };
        if let Some(c) = c {
            println!("  but {c}");
        }
    };
    if let Some(search) = &t.search {
        print_search(search, t.scheduled_set.as_deref());
        but(search.required().is_some());
    }
    if let Some(search) = &t.structure_search {
        print_structure_search(search, t.structure_set.as_deref());
        but(search.required().is_some());
    }
    if let Some(h) = &t.holdout {
        print_holdout(h);
    }
    written(run);
}

/// A model file's fit: its summary, the cross-validation and where things went.
pub fn print_model(run: &FitRun, m: &ModelFit) {
    println!("model: {}", m.model.display());
    print_summary(&m.result, run.fitted_set.as_deref());
    let against = uh1h_fit::linear::write::against_nonlinear(&m.result);
    if let Some(l) = m.result.fitted.file.linearization.as_ref().filter(|_| !against.is_empty()) {
        println!("\n  beside the nonlinear model ({} at {}):", l.from, l.condition);
        println!("  {:<16} {:>12} {:>11} {:>12} {:>6}", "parameter", "identified", "std.err", "nonlinear", "z");
        for a in &against {
            println!(
                "  {:<16} {:>12} {:>11} {:>12} {:>+6.1}  {}",
                a.name,
                uh1h_fit::text::sig(a.identified.0),
                uh1h_fit::text::sig(a.std_error.0),
                uh1h_fit::text::sig(a.nonlinear),
                a.z.0,
                if a.outside { "the nonlinear model misses it" } else { "agrees" }
            );
        }
    }
    if let Some(h) = &m.holdout {
        print_holdout(h);
    }
    written(run);
}

/// Where the report and the recording went.
fn written(run: &FitRun) {
    if let Some(p) = &run.report {
        println!("report written to {}", p.display());
    }
    if let Some(p) = &run.recording {
        println!("Rerun recording written to {} (open it with `rerun {}`)", p.display(), p.display());
    }
}
