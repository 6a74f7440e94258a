//! `freq.md`: the frequency responses of a record's sweeps against the model,
//! with their cost J, MUAD envelope check and ADS-33 bandwidth, and a Bode plot
//! of each response.

use std::fmt::Write as _;

use crate::freq::analysis::{Analysis, Pair};
use crate::freq::metrics::{Bandwidth, N_COST};

/// The file name of a pair's Bode plot.
pub fn plot_name(p: &Pair) -> String {
    format!("bode-{}-{}.svg", super::plain_of(&p.maneuver), p.output.name())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.filter(|x| x.is_finite()).map_or_else(|| "–".to_string(), |x| format!("{x:.digits$}"))
}

fn bw(b: &Option<Bandwidth>) -> (String, String) {
    match b {
        Some(b) => (opt(b.w_bw_rad_s, 2), opt(b.tau_p_s, 3)),
        None => ("–".into(), "–".into()),
    }
}

/// The "conditioned on" cell of a pair: each other control that moved, with
/// its mean partial coherence with the output over the coherent band, those
/// the response is conditioned on first, then those left out (below
/// [`crate::freq::sweep::SECONDARY_COHERENCE`]).
fn conditioning(p: &Pair) -> String {
    let name = |s: &crate::freq::sweep::Secondary| {
        crate::record::channels::Channel::of_axis(crate::state::Axis::ALL[s.input]).name()
    };
    let cell = |s: &crate::freq::sweep::Secondary| format!("{} ({})", name(s), opt(Some(s.mean_partial_coherence), 2));
    let on: Vec<String> = p.secondaries.iter().filter(|s| s.conditioned).map(cell).collect();
    let off: Vec<String> = p.secondaries.iter().filter(|s| !s.conditioned).map(cell).collect();
    match (on.is_empty(), off.is_empty()) {
        (true, true) => "–".to_string(),
        (false, true) => on.join(", "),
        (true, false) => format!("none; not {}", off.join(", ")),
        (false, false) => format!("{}; not {}", on.join(", "), off.join(", ")),
    }
}

/// The report of a frequency-domain fit: the estimates, each response's J from
/// the start to the fit (both flown), then the fitted set's responses.  Its Bode
/// plots draw the start and the fitted set, both flown.
pub fn fit_markdown(
    fit: &crate::fit::frequency::FrequencyFit,
    start: &crate::coeffs::Coefficients,
    after: &Analysis,
) -> String {
    let mut s = String::new();
    let (j0, j1): (f64, f64) = fit.costs.iter().fold((0.0, 0.0), |(a, b), c| (a + c.1, b + c.2));
    let _ = writeln!(
        s,
        "# Frequency-domain fit: {}
",
        after.record
    );
    let _ = writeln!(
        s,
        "{} from {}: the sum of the on-axis responses' cost J (the model {}) {:.0} → {:.0}, {} in {} iterations. \
         Standard errors from the frequency-domain information (the cost's frequencies are not independent: they \
         run narrow). The Bode plots below draw the start and the fitted set flown through each sweep.\n",
        if fit.converged() { "Converged" } else { "**Not converged**" },
        start.origin(),
        match fit.model {
            crate::fit::spec::FrequencyModel::Flown => "flown through each sweep and identified as the flight",
            crate::fit::spec::FrequencyModel::Linearised => "linearised at each sweep's trim",
        },
        j0,
        j1,
        fit.outcome.text(),
        fit.iterations
    );
    let _ = writeln!(s, "| coefficient | start | estimate | s.e. |\n|---|---:|---:|---:|");
    for e in &fit.estimates {
        let _ = writeln!(s, "| {} | {:.5} | {:.5} | {:.3e} |", e.label, e.baseline, e.estimate, e.std_error);
    }
    // (the fit conditions the flown responses on the flight's own inputs, fixed
    // for the whole fit, so its J may differ a little from the table below)
    let _ = writeln!(
        s,
        "\nJ as the fit measures it (the model's responses conditioned on the flight's inputs alone):\n\n\
         | response | J start | J fitted | frequencies fitted |\n|---|---:|---:|---:|"
    );
    for ((l, b, a), n) in fit.costs.iter().zip(&fit.fitted) {
        let _ = writeln!(s, "| {l} | {b:.0} | {a:.0} | {n} of {N_COST} |");
    }
    let _ = writeln!(
        s,
        "\nThe frequencies a response leaves out are those flagged (its inputs correlated) or beyond the model's \
         linear range at the sweep's amplitude; J is the mean over those fitted, times 20."
    );
    if !fit.left_out.is_empty() {
        let _ = writeln!(
            s,
            "\nLeft out whole (every frequency of the coherent band flagged or beyond the linear range): {}.",
            fit.left_out.join("; ")
        );
    }
    let _ = writeln!(s, "\n## The fitted set's responses\n");
    let body = markdown(after);
    // (its own title line dropped)
    s.push_str(body.split_once('\n').map_or(body.as_str(), |(_, rest)| rest));
    s
}

/// The frequency part of the report of a fit in both domains: each response's J
/// from the start to the fit, then the fitted set's responses (Bode plots of the
/// start and the fitted set, both flown).
pub fn both_markdown(
    rows: &crate::fit::summary::FrequencyRows,
    start: &crate::coeffs::Coefficients,
    after: &Analysis,
) -> String {
    let mut s = String::new();
    let (j0, j1) = rows.totals();
    let _ = writeln!(s, "# Fit in both domains: the sweeps of {}\n", after.record);
    let _ = writeln!(
        s,
        "From {}: the time histories (see [report.md](report.md)) and these responses in one cost, the \
         responses' share {:.0} %. Sum of the on-axis J {:.0} → {:.0}.\n",
        start.origin(),
        100.0 * rows.share,
        j0,
        j1
    );
    let _ = writeln!(
        s,
        "J as the fit measures it (the model's responses conditioned on the flight's inputs alone):\n\n\
         | response | J start | J fitted | frequencies fitted |\n|---|---:|---:|---:|"
    );
    for ((l, b, a), n) in rows.costs.iter().zip(&rows.fitted) {
        let _ = writeln!(s, "| {l} | {b:.0} | {a:.0} | {n} of {N_COST} |");
    }
    if !rows.left_out.is_empty() {
        let _ = writeln!(
            s,
            "\nLeft out whole (every frequency of the coherent band flagged or beyond the linear range): {}.",
            rows.left_out.join("; ")
        );
    }
    let _ = writeln!(s, "\n## The fitted set's responses\n");
    let body = markdown(after);
    s.push_str(body.split_once('\n').map_or(body.as_str(), |(_, rest)| rest));
    s
}

/// The report's text.
pub fn markdown(a: &Analysis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Frequency responses: {}\n", a.record);
    let _ = writeln!(
        s,
        "Model: {} (linearised at each sweep's trim, and flown through the recorded sweep with the simulated \
         pilot's stabilising feedback). Responses are conditioned on the other controls that moved whose partial \
         coherence with the output averages at least {} over its coherent band (MISO; the column gives each \
         control's), composite of the {} s windows a sweep supports (at most half its length); magnitudes in dB of deg/s, \
         deg or m/s² per inch.\n",
        a.coefficients,
        crate::freq::sweep::SECONDARY_COHERENCE,
        crate::freq::sweep::WINDOWS_S.map(|w| format!("{w:.0}")).join(", ")
    );
    let _ = writeln!(
        s,
        "Cost J (Tischler & Remple; W_g 1.0, W_p 0.01745, W_γ = [1.58(1 − e^(−γ²))]², 20 frequencies over the \
         band where γ² ≥ 0.6): J ≤ 100 is the usual guideline for an acceptable match, J ≤ 50 for one a pilot \
         could hardly tell apart; the \
         band: the longest run of grid frequencies where γ² ≥ 0.6. MUAD: the share of the band where the \
         mismatch model/flight stays inside the envelopes. Bandwidth (ADS-33, rad/s) and phase delay τ_p (s) of \
         the attitude responses, flight / model, over the band (– where a crossing lies outside it).\n"
    );
    let _ = writeln!(
        s,
        "| sweep | condition | response | conditioned on | band (Hz) | J linear | J flown | MUAD inside | \
         ω_BW flight / model | τ_p flight / model |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---:|---:|---:|---:|---:|");
    for p in &a.pairs {
        let band =
            p.cost_j.map_or_else(|| "no coherent band".to_string(), |c| format!("{:.2}–{:.2}", c.f_lo_hz, c.f_hi_hz));
        let (bwf, bwm, tpf, tpm) = match &p.bandwidth {
            Some((f, m)) => {
                let (a, b) = bw(f);
                let (c, d) = bw(m);
                (a, c, b, d)
            }
            None => ("".into(), "".into(), "".into(), "".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} / {}{} | {} | {} | {} | {} | {} | {} | {} |",
            p.maneuver,
            p.condition,
            p.output.name(),
            p.input.name(),
            if p.on_axis { "" } else { " (coupling)" },
            conditioning(p),
            band,
            opt(p.cost_j.map(|c| c.j), 0),
            opt(p.cost_j_flown.map(|c| c.j), 0),
            p.envelope.map_or_else(|| "–".to_string(), |e| format!("{:.0} %", 100.0 * e.inside_fraction)),
            if bwf.is_empty() { String::new() } else { format!("{bwf} / {bwm}") },
            if tpf.is_empty() { String::new() } else { format!("{tpf} / {tpm}") },
        );
    }
    let on: Vec<f64> = a.pairs.iter().filter(|p| p.on_axis).filter_map(|p| p.cost_j.map(|c| c.j)).collect();
    if !on.is_empty() {
        let _ = writeln!(
            s,
            "\nOn-axis responses: mean J {:.0}, largest {:.0} ({} responses).",
            on.iter().sum::<f64>() / on.len() as f64,
            on.iter().copied().fold(0.0, f64::max),
            on.len()
        );
    }
    if !a.warnings.is_empty() {
        // (sweeps left out, and bands where the conditioning is not to be trusted)
        let _ = writeln!(s, "\n## Warnings\n");
        for w in &a.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    let _ = writeln!(s, "\n## Bode plots\n");
    let _ = writeln!(
        s,
        "The cost's coherent band is shaded blue. In the magnitude and phase panels an amber strip along the top \
         marks the frequencies whose estimate is flagged (the swept control moves with another control that \
         moved), a red strip along the bottom those where the model flown through the sweep departs from its \
         linearisation by more than {} dB or {}° (`flagged` and `nonlinear` in --json).\n",
        crate::freq::analysis::LINEAR_RANGE_DB,
        crate::freq::analysis::LINEAR_RANGE_DEG
    );
    for p in &a.pairs {
        let _ = writeln!(s, "![{} {} / {}]({})\n", p.maneuver, p.output.name(), p.input.name(), plot_name(p));
    }
    s
}

/// Each response's Bode plot (`after`, with `before` drawn beside it where it
/// has the same response) into `dir`, each file atomically.
fn write_plots(dir: &super::RunDir, before: &Analysis, after: &Analysis) -> Result<(), super::ReviewError> {
    for p in &after.pairs {
        let s = before.pairs.iter().find(|s| s.maneuver == p.maneuver && s.output == p.output);
        crate::io::write_atomic(&dir.file(&plot_name(p)), super::plot::bode_svg(p, s)?.as_bytes())?;
    }
    Ok(())
}

/// The frequency review of a fit in both domains: each sweep response's Bode
/// plot (flight, start and fitted set, both flown) and `freq.md` in `dir`.
pub fn write_both_review(
    dir: &super::RunDir,
    sweeps: &crate::fit::joint::Sweeps<crate::tm73254::Tm73254>,
    start: &crate::coeffs::Coefficients,
    fitted: &crate::coeffs::Coefficients,
    rows: &crate::fit::summary::FrequencyRows,
) -> Result<std::path::PathBuf, super::ReviewError> {
    let analyse = |c: &crate::coeffs::Coefficients| -> Result<Analysis, super::ReviewError> {
        let at = sweeps.at_loading(c).map_err(|e| super::ReviewError::Fit(Box::new(e)))?;
        crate::freq::analysis::analyse_record(&sweeps.record, &sweeps.maneuvers, &at)
            .map_err(|e| super::ReviewError::Fit(Box::new(e.into())))
    };
    let (before, after) = (analyse(start)?, analyse(fitted)?);
    write_plots(dir, &before, &after)?;
    let path = dir.file("freq.md");
    let text = both_markdown(rows, start, &after);
    crate::io::write_atomic(&path, text.as_bytes())?;
    super::html::write_page(&dir.path, "freq.html", "Frequency responses of the fit", &text)?;
    Ok(path)
}

/// The review of a frequency-domain fit: each response's Bode plot (flight,
/// start `before` and fitted set `after`, both flown) and `freq.md` in `dir`.
pub fn write_fit_review(
    dir: &super::RunDir,
    fit: &crate::fit::frequency::FrequencyFit,
    start: &crate::coeffs::Coefficients,
    before: &Analysis,
    after: &Analysis,
) -> Result<std::path::PathBuf, super::ReviewError> {
    write_plots(dir, before, after)?;
    let path = dir.file("freq.md");
    let text = fit_markdown(fit, start, after);
    crate::io::write_atomic(&path, text.as_bytes())?;
    super::html::write_page(&dir.path, "report.html", &format!("Frequency-domain fit of {}", fit.record), &text)?;
    Ok(path)
}
