//! What `fit` prints: the summary of a time-domain fit and the schedule and
//! structure searches' tables.

use std::path::Path;

use uh1h_fit::fit::FitResult;
use uh1h_fit::study::candidates::{CandidateKind, REQUIRED_P};
use uh1h_fit::study::schedule_search::ScheduleSearch;
use uh1h_fit::study::structure_search::StructureSearch;
use uh1h_fit::study::validate::Holdout;
use uh1h_fit::system::ParameterSet;
use uh1h_fit::text::sig;

/// The schedule search's table, best first, and its verdict.
pub fn print_search(search: &ScheduleSearch, written: Option<&Path>) {
    println!();
    println!(
        "schedule candidates (each screened by the score test at the one-set fit; refitted from it where the test \
         reaches p < {} and could beat the best refit; likelihood ratio corrected for colored residuals, p-value \
         adjusted for the {} candidates tried):",
        uh1h_fit::study::schedule_search::SCREEN_P,
        search.candidates.len()
    );
    println!(
        "  {:<30} {:>10} {:>10} {:>10} {:>6}  {:<34} residual variance fall",
        "candidate", "p-value", "score p", "dBIC", "k", "values"
    );
    if search.points_kt.len() < 2 {
        println!(
            "  (the record's maneuvers fly one condition: no coefficient can be scheduled; the structure switches are tried)"
        );
    }
    if let Some(e) = &search.score_error {
        println!("  (the score test could not be taken, so every candidate is refitted: {e})");
    }
    for c in &search.candidates {
        let Some(t) = c.test else {
            println!("  {:<30} failed: {}", c.name, c.error.as_deref().unwrap_or(&c.termination));
            continue;
        };
        let score_p = c.score.map_or("-".to_string(), |s| format!("{:.2e}", s.p_value));
        println!(
            "  {:<30} {:>10.2e} {:>10} {:>10.1} {:>6.1}  {:<34} {}{}",
            c.name,
            c.p_value(),
            score_p,
            t.delta_bic,
            t.correction,
            c.values_text(false),
            c.fall_text(),
            if !c.refitted {
                "  (score test; not refitted)"
            } else if c.converged {
                ""
            } else {
                "  (not converged)"
            }
        );
    }
    match search.required() {
        Some(c) => {
            println!();
            let what = match c.kind {
                CandidateKind::Schedule => "to change with speed",
                CandidateKind::Switch => "freed (a structure of the model)",
                CandidateKind::Extension(_) => "added",
            };
            println!(
                "the data require `{}` {what} (p {:.1e}, BIC {:+.0})",
                c.name,
                c.p_value(),
                c.test.map_or(f64::NAN, |t| t.delta_bic)
            );
            if let Some(p) = written {
                println!("scheduled set written to {}", p.display());
            }
        }
        None if !search.null_converged => {
            println!();
            println!(
                "no verdict: the one-set model's own refit did not converge, so the candidates' likelihood ratios are not comparable"
            );
        }
        None => {
            println!();
            println!(
                "no candidate is required (p < {:.0e}, a lower BIC and a condition's residual variance {:.0} % lower): one set serves every condition",
                REQUIRED_P,
                100.0 * uh1h_fit::fit::conditions::MATERIAL_SAVING
            );
            // (a candidate the tests pass but the variance does not: say so)
            if let Some(c) = search
                .candidates
                .first()
                .filter(|c| c.converged && c.p_adjusted < REQUIRED_P && c.test.is_some_and(|t| t.delta_bic < 0.0))
            {
                println!(
                    "  `{}` is significant (p {:.1e}, BIC {:+.0}) but lowers no condition's residual variance by {:.0} % \
                     ({}){}",
                    c.name,
                    c.p_value(),
                    c.test.map_or(f64::NAN, |t| t.delta_bic),
                    100.0 * uh1h_fit::fit::conditions::MATERIAL_SAVING,
                    c.fall_text(),
                    if c.fit.as_ref().is_some_and(|f| f.filter.is_some()) {
                        ": a filter-error fit's residuals are its innovations, which the filter holds near the \
                         noise whatever the model; judge the values instead"
                    } else {
                        ""
                    }
                );
            }
        }
    }
}

/// The structure search's table, best first, and its verdict.
pub fn print_structure_search(search: &StructureSearch, written: Option<&Path>) {
    println!();
    let base = if search.base.is_empty() {
        "the report's structure".to_string()
    } else {
        search.base.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ")
    };
    println!(
        "structure candidates (each refitted from the fit ({base}) with one extension more; likelihood ratio \
         corrected for colored residuals, p-value adjusted for the {} candidates tried):",
        search.candidates.len()
    );
    let held = search.null_holdout_theil.is_some();
    println!(
        "  {:<10} {:>10} {:>10} {:>6}  {:<46} {}residual variance fall",
        "candidate",
        "p-value",
        "dBIC",
        "k",
        "parameters",
        if held { "held-out Theil  " } else { "" }
    );
    if search.candidates.is_empty() {
        println!("  (the fit takes every extension already)");
    }
    for c in &search.candidates {
        let Some(t) = c.test else {
            println!("  {:<10} failed: {}", c.name, c.error.as_deref().unwrap_or(&c.termination));
            continue;
        };
        let holdout = match (c.holdout_theil, search.null_holdout_theil) {
            (Some(a), Some(b)) => format!("{:.4} ({:.4}) ", a, b),
            _ if held => "-               ".into(),
            _ => String::new(),
        };
        println!(
            "  {:<10} {:>10.2e} {:>10.1} {:>6.1}  {:<46} {holdout}{}{}{}",
            c.name,
            c.p_adjusted,
            t.delta_bic,
            t.correction,
            c.values_text(true),
            c.fall_text(),
            if c.converged { "" } else { "  (not converged)" },
            if search.overfits(c) { "  (flies the held-out maneuvers worse: overfits)" } else { "" }
        );
    }
    println!();
    match search.required() {
        Some(c) => {
            println!(
                "the data require the `{}` extension (p {:.1e}, BIC {:+.0}): {}",
                c.name,
                c.p_adjusted,
                c.test.map_or(f64::NAN, |t| t.delta_bic),
                c.values_text(true)
            );
            if search.overfits(c) {
                println!("  but its set flies the held-out maneuvers worse than the fit's: check it on other data");
            }
            if !c.converged {
                println!(
                    "  its fit did not converge ({}): the parameters are its best iterate's, and a structure still short \
                     of the record (another extension beside it) is the likely cause",
                    c.termination
                );
            }
            if !search.null_converged {
                println!(
                    "  (the refit of the fit's own structure did not converge: ten more of its last iterations would gain a \
                     likelihood ratio of {:.0}, against the candidate's {:.0})",
                    search.null_slack,
                    c.test.map_or(f64::NAN, |t| t.statistic)
                );
            }
            if let Some(p) = written {
                println!("extended set written to {}", p.display());
            }
            if search.candidates.len() > 1 {
                let mut with: Vec<&str> = search.base.iter().map(|e| e.name()).collect();
                with.push(&c.name);
                println!(
                    "  (the search adds one extension; to look for another beside it: fit {} --structure {} --find-structure)",
                    search.record,
                    with.join(",")
                );
            }
        }
        None if !search.candidates.first().is_some_and(|c| search.comparable(c)) => println!(
            "no verdict: the refit of the fit's own structure did not converge and could still fall by as much as the \
             best candidate's likelihood ratio, so the two are not comparable"
        ),
        None => println!(
            "no extension is required (p < {:.0e}, a lower BIC and a condition's residual variance {:.0} % lower): the \
             fit's structure does as well as any candidate",
            REQUIRED_P,
            100.0 * uh1h_fit::fit::conditions::MATERIAL_SAVING
        ),
    }
    if !held {
        println!("  (give --holdout SHAPE to validate each candidate on maneuvers its fit leaves out)");
    }
}

/// The estimator's lines of the summary: a filter-error fit's turbulence, or
/// an output-error fit's colored residuals.
fn print_method<S: ParameterSet>(r: &FitResult<S>) {
    let (white, channels) = r.white_channels();
    if let Some(f) = &r.filter {
        println!(
            "  filter error: R estimated {} times; innovations white in {white} of {channels} channels; turbulence:",
            f.updates
        );
        for i in &f.intensities {
            println!(
                "    {:<6} sigma_{} {:>6.2} ± {:.2} ft/s ({})",
                i.condition, i.axis, i.sigma_ft_s, i.std_error_ft_s, i.category
            );
        }
        if let Some(note) = f.calm_air_note() {
            println!("  note: {note}");
        }
        println!();
    } else if r.recommends_filter_error() {
        if r.input_noise.is_some() {
            print_input_noise(r);
        }
        if r.start.extensions_offered().is_empty() {
            println!(
                "  warning: the residuals are white in only {white} of {channels} channels (turbulence, or dynamics \
                 the model lacks): if the air was still, the model file's structure is short of the record's dynamics"
            );
        } else {
            println!(
                "  warning: the residuals are white in only {white} of {channels} channels (turbulence, or dynamics \
                 the model lacks): refit with --method filter-error, or find the structure the data need with \
                 --find-structure"
            );
        }
        println!();
    } else if r.input_noise.is_some() {
        print_input_noise(r);
    }
}

/// Output error with the inputs' noise: what it flew.
fn print_input_noise<S: ParameterSet>(r: &FitResult<S>) {
    let Some(i) = &r.input_noise else { return };
    let controls: Vec<String> =
        i.sensors.iter().map(|c| format!("{}={} in", c.channel.name(), sig(c.sigma_in))).collect();
    let rates: Vec<String> = i
        .history
        .iter()
        .filter_map(|(c, s)| s.map(|s| format!("{}={} rad/s", c.name().split('_').next().unwrap_or(""), sig(s))))
        .collect();
    println!(
        "  input noise in the bounds ({} draws through the model): controls {}; gyros of the bar's history {}",
        i.draws,
        if controls.is_empty() { "none shown".to_string() } else { controls.join(" ") },
        if rates.is_empty() { "none shown".to_string() } else { rates.join(" ") }
    );
    println!();
}

// Long: The summary's lines in the order they print, each a few lines of formatting over the same result.
#[allow(clippy::too_many_lines)]
pub fn print_summary<S: ParameterSet>(r: &FitResult<S>, written: Option<&Path>) {
    let n_hover = r.maneuvers.iter().filter(|m| m.maneuver.condition.is_hover()).count();
    let turbulence = r.parameters.iter().filter(|p| p.kind == "turbulence").count();
    let nuisance = r.parameters.iter().filter(|p| p.kind != "coefficient" && p.kind != "turbulence").count();
    println!(
        "fit of {}: {} maneuvers ({} hover, {} forward flight), {} outputs, {} coefficients + {}{} nuisance parameters",
        r.record,
        r.maneuvers.len(),
        n_hover,
        r.maneuvers.len() - n_hover,
        r.outputs.len(),
        r.coefficients().count(),
        if turbulence > 0 { format!("{turbulence} turbulence intensities + ") } else { String::new() },
        nuisance
    );
    println!(
        "{} in {} iterations ({:.1} s, {} simulations); cost {:.4e} -> {:.4e}",
        r.termination(),
        r.iterations,
        r.seconds,
        r.simulations,
        r.cost_before,
        r.cost_after
    );
    if let Some(c) = &r.compat {
        println!("{}", c.line());
    }
    println!();
    print_method(r);
    println!(
        "  {:<28} {:>11} {:>11} {:>10} {:>6} {:>7} {:>6} {:>8}  status",
        "coefficient", "start", "estimate", "std.err", "CR%", "inputs", "gyros", "change"
    );
    for p in r.coefficients() {
        println!(
            "  {:<28} {:>11} {:>11} {:>10} {:>6} {:>7} {:>6} {:>8}  {}{}",
            p.label,
            sig(p.baseline),
            sig(p.estimate),
            sig(p.std_error),
            if p.cr_percent().is_finite() { format!("{:.1}", p.cr_percent()) } else { "-".into() },
            if p.input_noise_share.is_finite() { format!("{:.0}%", 100.0 * p.input_noise_share) } else { "-".into() },
            if p.input_noise_share_gyros.is_finite() {
                format!("{:.0}%", 100.0 * p.input_noise_share_gyros)
            } else {
                "-".into()
            },
            if p.percent_change().is_finite() { format!("{:+.1}%", p.percent_change()) } else { "-".into() },
            p.status.text(),
            p.at_bound.map(|b| format!(" ({b} bound)")).unwrap_or_default()
        );
    }
    // Pairs with a coefficient in them; those among nuisance parameters only (an
    // initial velocity against a control offset, say) are counted, not listed.
    let is_coef = |label: &str| r.coefficients().any(|p| p.label == label);
    let (mine, nuisance): (Vec<_>, Vec<_>) = r.high_correlations.iter().partition(|(a, b, _)| is_coef(a) || is_coef(b));
    if !mine.is_empty() || !nuisance.is_empty() {
        println!();
        println!("  correlations above {} involving coefficients:", r.correlation_limit);
        for (a, b, rho) in &mine {
            println!("    {a} ~ {b}: {rho:+.3}");
        }
        if mine.is_empty() {
            println!("    none");
        }
        if !nuisance.is_empty() {
            println!("    (and {} among nuisance parameters only: see --json)", nuisance.len());
        }
    }
    for (label, dirs) in [("before the fit", &r.directions_before), ("after the fit", &r.directions_after)] {
        println!();
        if dirs.is_empty() {
            println!(
                "  insensitive directions {label}: none (every combination of coefficients pinned to better than {}%)",
                r.insensitivity_limit_percent
            );
            continue;
        }
        println!("  insensitive directions {label} (combinations of coefficients the record cannot pin):");
        for d in dirs {
            let parts: Vec<String> = d.components.iter().take(4).map(|(n, c)| format!("{c:+.2} {n}")).collect();
            let se = if d.std_error_percent.is_finite() {
                format!("{:.0}%", d.std_error_percent)
            } else {
                "unbounded".into()
            };
            println!("    std. error {se}: {}", parts.join(", "));
        }
    }
    let conditions = r.condition_lines();
    if !conditions.is_empty() {
        println!();
        for line in conditions {
            println!("  {line}");
        }
    }
    let scales = r.scale_effect_lines();
    if !scales.is_empty() {
        println!();
        for line in scales {
            println!("  {line}");
        }
    }
    println!();
    println!(
        "  noise (ML): {}",
        r.outputs
            .iter()
            .zip(&r.noise_sigma)
            .map(|(c, s)| format!("{}={}", c.name(), sig(*s)))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "  control sensor noise (from its samples, 1 sigma): {}",
        r.control_noise
            .iter()
            .map(|n| format!("{}={} ± {} in", n.channel.name(), sig(n.sigma_in), sig(n.std_error_in)))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!();
    println!("  {:<32} {:>22} {:>22}  Part 60", "maneuver", "primary RMS start/fit", "Theil start/fit");
    for m in &r.maneuvers {
        let primary = uh1h_fit::review::report::primary_channel(m);
        let c = m.channels.iter().find(|c| c.channel == primary).or(m.channels.first());
        let p60 = if m.part60.is_empty() {
            "n/a".to_string()
        } else {
            let pass = m.part60.iter().filter(|c| c.pass).count();
            let before = m.part60_before.iter().filter(|c| c.pass).count();
            format!("{pass}/{} pass (start {before}/{})", m.part60.len(), m.part60_before.len())
        };
        if let Some(c) = c {
            let d = c.channel.display_per_record();
            println!(
                "  {:<32} {:>10.3} / {:<9.3} {:>10.3} / {:<9.3}  {p60}   [{}]",
                m.maneuver.name,
                c.rms_before * d,
                c.rms_after * d,
                c.theil_before,
                c.theil_after,
                c.channel.label()
            );
        }
    }
    if let Some(p) = written {
        println!();
        if r.converged() {
            println!("fitted {} written to {}", r.fitted.noun(), p.display());
        } else {
            println!("best iterate written, marked not converged, to {}", p.display());
        }
    }
}

/// The held-out maneuvers' figures beside the fitted ones, and what they say.
pub fn print_holdout<S>(h: &Holdout<S>) {
    let v = &h.validation;
    let (pass, of) = v.passed();
    println!();
    println!(
        "held out: {of} {} maneuvers, mean Theil {:.3} against {:.3} fitted ({:.1} times); {pass} of {of} pass",
        h.shape.name(),
        v.mean_theil(),
        h.fitted_mean_theil,
        h.ratio()
    );
    for m in &v.maneuvers {
        if let Some(why) = &m.unflown {
            println!("  {:<32} FAIL: the fitted set cannot fly it ({why})", m.name);
            continue;
        }
        let p60 = match m.part60_pass() {
            None => "-".to_string(),
            Some(_) => format!("{}/{}", m.part60_passed, m.part60_checks),
        };
        println!(
            "  {:<32} {:<8} Theil {:.3}  RMS {} ({} x noise)  Part 60 {p60}  residuals {}  {}",
            m.name,
            m.primary.name(),
            m.theil,
            uh1h_fit::review::validate::rms_display(m),
            if m.rms_over_noise.is_finite() { format!("{:.1}", m.rms_over_noise) } else { "-".into() },
            if m.whiteness.white { "white" } else { "colored" },
            if m.pass() { "pass" } else { "FAIL" }
        );
    }
    for f in h.findings() {
        println!("  warning: {f}");
    }
}
