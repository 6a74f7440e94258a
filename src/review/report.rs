//! The fit report: `reports/<run>/report.md` with one SVG figure per maneuver in
//! `reports/<run>/plots/`.
//!
//! What a reviewer reads first: the verdict, the coefficient table (baseline,
//! estimate, standard error, CR %, change, status with bound flags), the
//! correlations and insensitive directions that involve coefficients, the noise
//! estimates, the maneuver table with its Part 60 verdicts, then each maneuver's
//! figure and per-channel metrics.  The report holds no clock time or date, so
//! the same fit gives the same bytes (the fitted set's provenance has the date).

use crate::record::channels::FT_S_PER_KT;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{ReviewError, RunDir, plot};
use crate::fit::FitResult;
use crate::fit::result::ManeuverResult;
use crate::fit::spec::Method;
use crate::study::schedule_search::ScheduleSearch;
use crate::system::ParameterSet;
use crate::text::sig;

fn pct(v: f64) -> String {
    if v.is_finite() { format!("{v:+.1} %") } else { "-".into() }
}

/// Where the plots go, relative to the report.
pub fn plot_name(m: &ManeuverResult) -> String {
    let safe: String = m
        .maneuver
        .name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .collect();
    format!("plots/{safe}.svg")
}

fn part60_verdict(m: &ManeuverResult) -> String {
    if m.part60.is_empty() {
        return "n/a".into();
    }
    let pass = m.part60.iter().filter(|c| c.pass).count();
    let before = m.part60_before.iter().filter(|c| c.pass).count();
    format!("{pass}/{} pass (start {before}/{})", m.part60.len(), m.part60_before.len())
}

/// The fit in a few tables (also the recording's summary document).
pub fn summary_markdown<S: ParameterSet>(r: &FitResult<S>) -> String {
    let mut s = String::new();
    let n_hover = r.maneuvers.iter().filter(|m| m.maneuver.condition.is_hover()).count();
    let checks: usize = r.maneuvers.iter().map(|m| m.part60.len()).sum();
    let passed: usize = r.maneuvers.iter().map(|m| m.part60.iter().filter(|c| c.pass).count()).sum();
    let passed_before: usize = r.maneuvers.iter().map(|m| m.part60_before.iter().filter(|c| c.pass).count()).sum();
    let _ = writeln!(
        s,
        "**{}** in {} iterations over {} maneuvers ({} hover, {} forward flight) and {} outputs; \
         weighted cost {} → {} ({:.2} % of the start).  Part 60 step-response checks: {passed}/{checks} pass \
         (baseline: {passed_before}/{checks}).",
        if r.converged() { "Converged" } else { "NOT converged" },
        r.iterations,
        r.maneuvers.len(),
        n_hover,
        r.maneuvers.len() - n_hover,
        r.outputs.len(),
        sig(r.cost_before),
        sig(r.cost_after),
        100.0 * r.cost_after / r.cost_before
    );
    let _ = writeln!(s);
    let inputs = r.input_noise.is_some();
    if inputs {
        let _ = writeln!(
            s,
            "| coefficient | unit | baseline | estimate | std. error | CR % | from input noise (of it, the bar's gyros) | change | status |"
        );
        let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---|");
    } else {
        let _ = writeln!(s, "| coefficient | unit | baseline | estimate | std. error | CR % | change | status |");
        let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---|");
    }
    for p in r.coefficients() {
        let status = match p.at_bound {
            Some(b) => format!("{} ({b} bound)", p.status.text()),
            None => p.status.text().to_string(),
        };
        let share = if !inputs {
            String::new()
        } else if p.input_noise_share.is_finite() {
            let gyros = if p.input_noise_share_gyros.is_finite() {
                format!(" ({:.0} %)", 100.0 * p.input_noise_share_gyros)
            } else {
                String::new()
            };
            format!(" {:.0} %{gyros} |", 100.0 * p.input_noise_share)
        } else {
            " - |".into()
        };
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} | {} | {} |{share} {} | {} |",
            p.label,
            p.unit,
            sig(p.baseline),
            sig(p.estimate),
            sig(p.std_error),
            if p.cr_percent().is_finite() { format!("{:.2}", p.cr_percent()) } else { "-".into() },
            pct(p.percent_change()),
            status
        );
    }
    s
}

/// The estimator, and why: a filter-error fit's turbulence estimates, or an
/// output-error fit's colored residuals and what to do about them.
pub fn method_markdown<S: ParameterSet>(r: &FitResult<S>) -> String {
    let mut s = String::new();
    let (white, channels) = r.white_channels();
    if let Some(f) = &r.filter {
        let _ = writeln!(s, "## Method: filter error\n");
        let _ = writeln!(
            s,
            "The model's prediction was corrected at every sample by a steady-state Kalman gain (one per \
             maneuver, from the model linearised at its trim with Dryden shaping states for the gusts), and the \
             innovations were fitted (see `crate::fit::filter`). R was estimated {} times; det R {} \
             (ln det R {:.3}). The largest diag(KC) was {:.2}{}. The model's traces in the plots below are the \
             filter's one-step predictions: their differences from the flight are the innovations, {white} of \
             {channels} channels of which pass the whiteness check.\n",
            f.updates,
            if r.converged() { "settled" } else { "had not settled" },
            f.ln_det_r.last().copied().unwrap_or(f64::NAN),
            f.max_kc,
            if f.bound_states > 0 { format!(" ({} states held at 1)", f.bound_states) } else { String::new() }
        );
        let _ = writeln!(
            s,
            "Turbulence intensity (the Dryden category nearest at the condition's altitude and airspeed):\n"
        );
        let _ = writeln!(s, "| condition | axis | σ (ft/s) | s.e. | category |\n|---|---|---:|---:|---|");
        for i in &f.intensities {
            let _ = writeln!(
                s,
                "| {} | {} | {:.2} | {:.2} | {} |",
                i.condition, i.axis, i.sigma_ft_s, i.std_error_ft_s, i.category
            );
        }
        let _ = writeln!(s);
        if let Some(note) = f.calm_air_note() {
            let _ = writeln!(s, "**Calm air.** {}\n", crate::text::capitalised(note));
        }
    } else {
        if let Some(i) = &r.input_noise {
            s.push_str(&input_noise_markdown(r, i));
        }
        if r.recommends_filter_error() {
            s.push_str(&not_white_markdown(r, white, channels));
        }
    }
    s
}

/// What output error with the inputs' noise flew, and where the bounds' width
/// comes from.
fn input_noise_markdown<S: ParameterSet>(r: &FitResult<S>, i: &crate::fit::summary::InputNoiseSummary) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Method: output error with the inputs' noise\n");
    let controls: Vec<String> = i
        .sensors
        .iter()
        .map(|c| {
            format!(
                "{} {} in{}",
                c.channel.name(),
                sig(c.sigma_in),
                match c.stride {
                    1 => String::new(),
                    2 => " (at half the time base's rate)".to_string(),
                    k => format!(" (at 1/{k} of the time base's rate)"),
                }
            )
        })
        .collect();
    let shares: Vec<f64> = r.coefficients().map(|p| p.input_noise_share).filter(|v| v.is_finite()).collect();
    let (lo, hi) = shares.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let _ = writeln!(
        s,
        "The model was flown through the controls as measured (output error), and the bounds take in their \
         sensors' noise: {}{}, and the roll and pitch gyros' ({}), whose last seconds the stabilizer bar flies \
         to its state at each maneuver's start. It was drawn {} times, flown through the model at the \
         estimate, and its effect on the estimates put into their covariance (uh1h-fit's docs/estimation.md, *Noisy control sensors*). \
         {}\n",
        if controls.is_empty() { "none the record shows".to_string() } else { controls.join(", ") },
        if i.sensors.is_empty() { "" } else { " (1 σ, from their samples as read)" },
        {
            let shown: Vec<String> = i
                .history
                .iter()
                .filter_map(|(c, s)| {
                    s.map(|s| format!("{} {} rad/s", c.name().split('_').next().unwrap_or(""), sig(s)))
                })
                .collect();
            if shown.is_empty() { "none the record shows".to_string() } else { shown.join(", ") }
        },
        i.draws,
        if shares.is_empty() {
            String::new()
        } else {
            format!(
                "It accounts for {:.0} to {:.0} % of the coefficients' variances (column *from input noise*; in \
                 brackets the part of the bar's gyros alone, the rest is the controls').",
                100.0 * lo,
                100.0 * hi
            )
        }
    );
    s
}

/// An output-error fit's colored residuals, and what to do about them.
fn not_white_markdown<S: ParameterSet>(r: &FitResult<S>, white: usize, channels: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Method: output error, residuals not white\n");
    let _ = writeln!(
        s,
        "**Only {white} of {channels} channels' residuals pass the whiteness check.** Output error takes every \
         deviation for measurement noise; residuals correlated in time are what flight in turbulence (or \
         dynamics the model lacks) leaves, and the estimates and bounds below are then poor. {}\n",
        next_step(r)
    );
    s
}

/// What to do about colored residuals: for the TM-73254 model, the
/// filter-error method or the structure search; for a model file (which
/// offers no structure extension), its own structure.
pub fn next_step<S: ParameterSet>(r: &FitResult<S>) -> String {
    if r.start.extensions_offered().is_empty() {
        "If the air was still, the model file's structure is short of the record's dynamics (a state it leaves \
         out, a lag, a coupling): add them to the model file and refit, and compare the fits by their likelihood. \
         (The filter-error method for a model file, which would tell turbulence from missing dynamics, is not \
         built yet.)"
            .to_string()
    } else {
        format!(
            "Refit with the filter-error method: `uh1h-fit fit {} --method filter-error`; if the air was still, find \
             the dynamics the model's structure lacks: `uh1h-fit fit {} --find-structure`.",
            r.record, r.record
        )
    }
}

/// The whole report text.
/// A set's or spec's origin as Markdown: the path in code, a note after it.
fn origin_md(origin: &str) -> String {
    match origin.split_once(" (") {
        Some((path, note)) => format!("`{path}` ({note}"),
        None => format!("`{origin}`"),
    }
}

// Long: The report's sections in reading order, each a few writes over the same result.
#[allow(clippy::too_many_lines)]
pub fn report_markdown<S: ParameterSet>(
    r: &FitResult<S>,
    search: Option<&ScheduleSearch>,
    fitted_set: Option<&Path>,
) -> String {
    let mut s = String::new();
    let record = Path::new(&r.record).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or(r.record.clone());
    let _ = writeln!(s, "# Fit of `{record}`");
    let _ = writeln!(s);
    let _ = writeln!(s, "| run | |");
    let _ = writeln!(s, "|---|---|");
    let _ = writeln!(s, "| record | `{}` |", r.record);
    if let Some(h) = &r.record_sha256 {
        let _ = writeln!(s, "| record SHA-256 | `{h}` |");
    }
    let _ = writeln!(s, "| fit spec | {} |", origin_md(&r.spec_origin));
    let _ = writeln!(s, "| fit spec SHA-256 | `{}` |", r.spec_sha256);
    let _ = writeln!(s, "| starting {} | {} |", r.start.noun(), origin_md(r.start.origin()));
    if let Some((w, cg)) = r.start.loading().filter(|(w, cg)| w.is_finite() && cg.is_finite()) {
        let _ = writeln!(s, "| loading (record, at the start) | {w:.0} lb, c.g. at station {cg:.2} in |");
    }
    if let Some(f) = fitted_set {
        let _ = writeln!(s, "| fitted {} | `{}` |", r.fitted.noun(), f.display());
    }
    let _ = writeln!(s, "| model structure | {} |", r.fitted.structure_text());
    let _ = writeln!(
        s,
        "| estimator | {} |",
        match r.method {
            Method::FilterError => "filter error (Kalman-corrected predictions, turbulence estimated)",
            Method::InputNoise => "output error with the inputs' noise in its bounds (`input_noise`)",
            Method::OutputError => "output error",
        }
    );
    let _ = writeln!(s, "| tool | uh1h-fit {} |", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "| termination | {} |", r.termination());
    let _ = writeln!(s);
    if !r.converged() {
        let _ = writeln!(
            s,
            "**Not converged.** The estimate below is the fit's best iterate ({} after {} iterations): \
             its cost is the lowest the fit reached, but its steps had not settled. The fitted set's \
             provenance says so (`converged = false`).",
            r.termination(),
            r.iterations
        );
        let _ = writeln!(s);
    }
    s.push_str(&method_markdown(r));
    if let Some(c) = &r.compat {
        s.push_str(&super::compat::compat_markdown(c));
    }
    let _ = writeln!(s, "## Coefficients");
    let _ = writeln!(s);
    s.push_str(&summary_markdown(r));
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Standard errors are Cramer-Rao bounds corrected for residuals colored in time and across \
         channels (Newey-West over {} s){}.  Status: *estimated*; *correlated* (|r| > {} with another \
         parameter); *poorly determined* (CR % > 20); *insensitive* (the record pins it to worse than {} %; \
         *fixed* when it was held at its start); *at bound*.  {}",
        r.colored_lag_s,
        if r.input_noise.is_some() { ", with the measured inputs' noise propagated through the model" } else { "" },
        r.correlation_limit,
        r.insensitivity_limit_percent,
        if r.input_noise.is_some() {
            "*From input noise*: the share of the coefficient's variance (its standard error squared) that \
             the noise of the measured controls and rates accounts for; in brackets the part of the roll and \
             pitch rates' alone, which the stabilizer bar flies into each maneuver's starting state (it stays \
             with exact control sensors).  How well such bounds hold was measured \
             on synthetic flight tests, not on this record: flown again at 200 seeds, the sample's 95 % \
             intervals held the truth 95.0 % of the time, its 68 % intervals 70.7 % (docs/estimation.md)."
        } else {
            "This estimator takes the measured controls as exact: with noisy control-position sensors the \
             errors scatter about 1.5 times the bounds (the default, `--method input-noise`, accounts for them)."
        }
    );
    let _ = writeln!(s);
    let is_coef = |label: &str| r.coefficients().any(|p| p.label == label);
    let mine: Vec<_> = r.high_correlations.iter().filter(|(a, b, _)| is_coef(a) || is_coef(b)).collect();
    let lines = r.condition_lines();
    if let Some((first, _)) = lines.split_first() {
        let _ = writeln!(s, "## Conditions");
        let _ = writeln!(s);
        let _ = writeln!(s, "{first}");
        let _ = writeln!(s);
        for l in &lines[1..] {
            let _ = writeln!(s, "- {}", l.trim_start());
        }
        if lines.len() > 1 {
            let _ = writeln!(s);
        }
    }
    let scales = r.scale_effect_lines();
    if let Some((head, rest)) = scales.split_first() {
        let _ = writeln!(s, "## Scale factors not verified");
        let _ = writeln!(s);
        let _ = writeln!(s, "{head}");
        let _ = writeln!(s);
        for l in rest {
            let _ = writeln!(s, "- {}", l.trim_start());
        }
        let _ = writeln!(s);
    }
    if let Some(f) = &r.frequency {
        let (j0, j1) = f.totals();
        let _ = writeln!(s, "## Frequency responses (a fit in both domains)");
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "The fit matched the time histories above and the on-axis frequency responses of the sweeps in \
             `{}` (the model {}) in one cost, the responses carrying {:.0} % of it (`frequency_weight`; their \
             rows' maximum-likelihood weight times {:.2}; {:.0} % at the estimate). Standard errors are the sandwich form for that \
             weighting (uh1h-fit's docs/frequency.md, *Both domains*). Sum of J {:.0} → {:.0}; Bode plots in [freq.md](freq.md).",
            f.record,
            match f.model {
                crate::fit::spec::FrequencyModel::Flown => "flown through each sweep",
                crate::fit::spec::FrequencyModel::Linearised => "linearised at each sweep's trim",
            },
            100.0 * f.share,
            f.emphasis,
            100.0 * f.share_at_estimate,
            j0,
            j1
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "| response | J start | J fitted | frequencies fitted |\n|---|---:|---:|---:|");
        for ((l, b, a), n) in f.costs.iter().zip(&f.fitted) {
            let _ = writeln!(s, "| {l} | {b:.0} | {a:.0} | {n} of {} |", crate::freq::metrics::N_COST);
        }
        let _ = writeln!(s);
    }
    if let Some(search) = search {
        s.push_str(&search_markdown(search));
        let caveat = if search.required().is_some() { r.search_caveat() } else { r.search_negative_caveat() };
        if let Some(c) = caveat {
            let _ = writeln!(s, "**Caution:** {c}.");
            let _ = writeln!(s);
        }
    }
    let _ = writeln!(s, "## Correlations above {} that involve coefficients", r.correlation_limit);
    let _ = writeln!(s);
    if mine.is_empty() {
        let _ = writeln!(s, "None.");
    } else {
        let _ = writeln!(s, "| parameter | parameter | correlation |");
        let _ = writeln!(s, "|---|---|---:|");
        for (a, b, rho) in &mine {
            let _ = writeln!(s, "| `{a}` | `{b}` | {rho:+.3} |");
        }
    }
    let others = r.high_correlations.len() - mine.len();
    if others > 0 {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{others} more pairs among nuisance parameters only (initial conditions, control offsets, biases)."
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "## Insensitive directions");
    let _ = writeln!(s);
    for (label, dirs) in [("Before the fit", &r.directions_before), ("After the fit", &r.directions_after)] {
        if dirs.is_empty() {
            let _ = writeln!(
                s,
                "{label}: none; every combination of coefficients is pinned to better than {} %.",
                r.insensitivity_limit_percent
            );
        } else {
            let _ = writeln!(s, "{label}:");
            let _ = writeln!(s);
            for d in dirs {
                let parts: Vec<String> = d.components.iter().map(|(n, c)| format!("{c:+.2} `{n}`")).collect();
                let se = if d.std_error_percent.is_finite() {
                    format!("{:.0} %", d.std_error_percent)
                } else {
                    "unbounded".into()
                };
                let _ = writeln!(s, "- std. error {se}: {}", parts.join(", "));
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Measurement noise (estimated)");
    let _ = writeln!(s);
    let _ = writeln!(s, "| channel | 1 sigma |");
    let _ = writeln!(s, "|---|---:|");
    for (c, n) in r.outputs.iter().zip(&r.noise_sigma) {
        let _ = writeln!(s, "| {} | {} |", c.label(), sig(c.display_of_record(*n)));
    }
    let _ = writeln!(s);
    if !r.control_noise.is_empty() {
        let _ = writeln!(
            s,
            "The control sensors' noise, from their samples as read{}: {}.",
            if r.input_noise.is_some() {
                " (in the bounds: see the method)"
            } else {
                " (this estimator takes the measured controls as exact)"
            },
            r.control_noise
                .iter()
                .map(|n| format!("{} {} ± {} in", n.channel.name(), sig(n.sigma_in), sig(n.std_error_in)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Maneuvers");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "RMS error and Theil inequality coefficient (0 perfect, 1 no match) of the primary response, \
         baseline → fitted; Part 60 step-response tolerances where they apply.  Inputs are inches of control \
         travel, positive collective up, longitudinal cyclic forward (nose down), lateral cyclic right and \
         pedal right; body axes x forward, y right, z down."
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "| maneuver | condition | trim airspeed (kt) | input | primary | RMS | Theil U | Part 60 |");
    let _ = writeln!(s, "|---|---|---:|---|---|---:|---:|---|");
    for m in &r.maneuvers {
        let primary = primary_channel(m);
        let c = m.channels.iter().find(|c| c.channel == primary).or(m.channels.first());
        let (rms, theil) = match c {
            Some(c) => (
                format!(
                    "{} → {}",
                    sig(c.channel.display_of_record(c.rms_before)),
                    sig(c.channel.display_of_record(c.rms_after))
                ),
                format!("{:.3} → {:.3}", c.theil_before, c.theil_after),
            ),
            None => ("-".into(), "-".into()),
        };
        let _ = writeln!(
            s,
            "| [{}](#{}) | {} | {} | {} {} {:+.2} in | {} | {rms} | {theil} | {} |",
            m.maneuver.name,
            m.maneuver.name.to_lowercase(),
            m.maneuver.condition,
            if m.maneuver.airspeed_ft_s.is_finite() {
                format!("{:.1}", m.maneuver.airspeed_ft_s / FT_S_PER_KT)
            } else {
                "-".into()
            },
            m.maneuver.axis.name(),
            m.maneuver.shape.name(),
            m.maneuver.amplitude_in,
            c.map(|c| c.channel.label()).unwrap_or("-"),
            part60_verdict(m)
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Per maneuver below: every output channel; the residual (flight - fitted model) autocorrelation at lag 1 \
         and over lags 1-{} of the sensor's own rate, *white* when at most 10 % of those lags fall outside the 95 % \
         band ±1.96/√N; the Part 60 checks compare the model's change from trim with the flight's over the first \
         {} s after the input onset.",
        r.maneuvers.iter().flat_map(|m| m.channels.iter().map(|c| c.whiteness.lags)).max().unwrap_or(50),
        crate::fit::part60::PART60_WINDOW_S
    );
    let _ = writeln!(s);
    for m in &r.maneuvers {
        let _ = writeln!(s, "### {}", m.maneuver.name);
        let _ = writeln!(s);
        let _ = writeln!(s, "![{}]({})", m.maneuver.name, plot_name(m));
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "| channel | RMS baseline | RMS fitted | Theil baseline | Theil fitted | residual autocorr. lag 1 | lags outside 95 % | white |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---|");
        for c in &m.channels {
            let w = &c.whiteness;
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.3} | {:.3} | {:.2} | {} of {} | {} |",
                c.channel.label(),
                sig(c.channel.display_of_record(c.rms_before)),
                sig(c.channel.display_of_record(c.rms_after)),
                c.theil_before,
                c.theil_after,
                w.lag1,
                (w.fraction_outside * w.lags as f64).round() as usize,
                w.lags,
                if w.white { "yes" } else { "no" }
            );
        }
        if !m.part60.is_empty() {
            let _ = writeln!(s);
            let _ = writeln!(
                s,
                "| Part 60 test | channel | tolerance on | window (s) | worst / tolerance | at (s) | verdict | baseline |"
            );
            let _ = writeln!(s, "|---|---|---|---:|---:|---:|---|---|");
            for (c, b) in m.part60.iter().zip(&m.part60_before) {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.1} | {:.2} | {:.2} | {} | {} ({:.2}) |",
                    c.test,
                    c.channel.name(),
                    c.what,
                    c.window_s,
                    c.worst_ratio,
                    c.worst_at_s,
                    if c.pass { "pass" } else { "**fail**" },
                    if b.pass { "pass" } else { "fail" },
                    b.worst_ratio
                );
            }
        }
        let _ = writeln!(s);
    }
    s
}

/// The channel a maneuver is judged on first: the response to its input.
pub fn primary_channel(m: &ManeuverResult) -> crate::record::channels::Channel {
    crate::record::maneuver::defining_output(m.maneuver.axis)
}

/// The search for a coefficient that must change with speed (`fit
/// --find-schedule`): its candidates, best first, and its verdict.
pub fn search_markdown(search: &ScheduleSearch) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Schedule candidates");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Each candidate screened by the score (Lagrange-multiplier) test at the one-set model's refitted \
         optimum; refitted from the one-set estimate where it reaches p < {} and, doubled, could beat the best \
         refit (only the best can be required), their likelihood ratio against the \
         one-set model refitted the same way; either statistic divided by the colored-residual variance ratio \
         of the added direction (k), p-value adjusted for the {} candidates tried (Holm). A candidate not \
         refitted shows its score test and the values one Gauss-Newton step from the one-set fit gives.",
        crate::study::schedule_search::SCREEN_P,
        search.candidates.len()
    );
    let _ = writeln!(s);
    if search.points_kt.len() < 2 {
        let _ = writeln!(
            s,
            "The record's maneuvers fly one condition: no coefficient can be scheduled; the structure switches are tried."
        );
        let _ = writeln!(s);
    }
    if let Some(e) = &search.score_error {
        let _ = writeln!(s, "The score test could not be taken, so every candidate was refitted: {e}");
        let _ = writeln!(s);
    }
    let _ =
        writeln!(s, "| candidate | p-value | score test's p (one test) | ΔBIC | k | values | residual variance fall |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---|---|");
    for c in &search.candidates {
        let Some(t) = c.test else {
            let _ =
                writeln!(s, "| `{}` | failed: {} | | | | | |", c.name, c.error.as_deref().unwrap_or(&c.termination));
            continue;
        };
        let score_p = c.score.map_or(String::new(), |t| format!("{:.2e}", t.p_value));
        let _ = writeln!(
            s,
            "| `{}` | {:.2e} | {score_p} | {:.1} | {:.1} | {} | {}{} |",
            c.name,
            c.p_value(),
            t.delta_bic,
            t.correction,
            c.values_text(true),
            c.fall_text(),
            if !c.refitted {
                " (score test; not refitted)"
            } else if c.converged {
                ""
            } else {
                " (not converged)"
            }
        );
    }
    let _ = writeln!(s);
    match search.required() {
        Some(c) => {
            let _ = writeln!(s, "The data require `{}` to change with speed.", c.name);
        }
        None => {
            let _ = writeln!(s, "No candidate is required: one set serves every condition.");
        }
    }
    let _ = writeln!(s);
    s
}

/// The search for the structure extension the data need (`fit
/// --find-structure`): its candidates, best first, and its verdict.
pub fn structure_markdown(search: &crate::study::structure_search::StructureSearch) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Structure candidates");
    let _ = writeln!(s);
    let base = if search.base.is_empty() {
        "TM-73254's structure".to_string()
    } else {
        search.base.iter().map(|e| format!("`{}`", e.name())).collect::<Vec<_>>().join(", ")
    };
    let _ = writeln!(
        s,
        "Each candidate adds one structure extension to the fit's ({base}), its parameters freed, refitted \
         from the fit's estimate; likelihood ratio against the fit's structure refitted the same way, divided \
         by the colored-residual variance ratio of the added parameters (k), p-value adjusted for the {} \
         candidates tried (Holm).",
        search.candidates.len()
    );
    let _ = writeln!(s);
    let held = search.null_holdout_theil.is_some();
    if held {
        let _ = writeln!(
            s,
            "| candidate | p-value | ΔBIC | k | parameters | held-out Theil (without) | residual variance fall |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---|---:|---|");
    } else {
        let _ = writeln!(s, "| candidate | p-value | ΔBIC | k | parameters | residual variance fall |");
        let _ = writeln!(s, "|---|---:|---:|---:|---|---|");
    }
    for c in &search.candidates {
        let Some(t) = c.test else {
            let _ = writeln!(
                s,
                "| `{}` | failed: {} | | | |{} |",
                c.name,
                c.error.as_deref().unwrap_or(&c.termination),
                if held { " |" } else { "" }
            );
            continue;
        };
        let holdout = match (c.holdout_theil, search.null_holdout_theil) {
            (Some(a), Some(b)) => format!(" {a:.4} ({b:.4}){} |", if search.overfits(c) { ", overfits" } else { "" }),
            _ if held => " |".into(),
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "| `{}` | {:.2e} | {:.1} | {:.1} | {} |{holdout} {}{} |",
            c.name,
            c.p_adjusted,
            t.delta_bic,
            t.correction,
            c.values_text(true),
            c.fall_text(),
            if c.converged { "" } else { " (not converged)" }
        );
    }
    let _ = writeln!(s);
    match search.required() {
        Some(c) => {
            let _ = writeln!(s, "The data require the `{}` extension: {}.", c.name, c.values_text(true));
            if !c.converged {
                let _ = writeln!(
                    s,
                    "\nIts fit did not converge ({}): the parameters are its best iterate's, and a structure still \
                     short of the record (another extension beside it) is the likely cause.",
                    c.termination
                );
            }
        }
        None if !search.candidates.first().is_some_and(|c| search.comparable(c)) => {
            let _ = writeln!(
                s,
                "No verdict: the refit of the fit's own structure did not converge and could still fall as far as \
                 the best candidate's likelihood ratio."
            );
        }
        None => {
            let _ = writeln!(s, "No extension is required: the fit's structure does as well as any candidate.");
        }
    }
    let _ = writeln!(s);
    s
}

/// Write `report.md` and its plots into the run folder (each file atomically),
/// with the schedule search where one was run.
pub fn write_report<S: ParameterSet>(
    dir: &RunDir,
    r: &FitResult<S>,
    search: Option<&ScheduleSearch>,
    fitted_set: Option<&Path>,
) -> Result<PathBuf, ReviewError> {
    write_report_with(dir, r, search, fitted_set, "")
}

/// [`write_report`] with the Markdown `extra` (a holdout's section) at the end.
pub fn write_report_with<S: ParameterSet>(
    dir: &RunDir,
    r: &FitResult<S>,
    search: Option<&ScheduleSearch>,
    fitted_set: Option<&Path>,
    extra: &str,
) -> Result<PathBuf, ReviewError> {
    use rayon::prelude::*;
    // One figure per maneuver, drawn in parallel (the report is otherwise the
    // longest serial phase of a fit).
    r.maneuvers.par_iter().try_for_each(|m| -> Result<(), ReviewError> {
        let svg = plot::maneuver_svg(m, &r.outputs, r.filter.is_some())?;
        crate::io::write_atomic(&dir.file(&plot_name(m)), svg.as_bytes())?;
        Ok(())
    })?;
    if let Some(c) = &r.compat {
        super::compat::write_compat_plots(dir, c)?;
    }
    let path = dir.file("report.md");
    let text = format!("{}{extra}", report_markdown(r, search, fitted_set));
    crate::io::write_atomic(&path, text.as_bytes())?;
    super::html::write_page(&dir.path, "report.html", &format!("Fit of {}", r.record), &text)?;
    Ok(path)
}

/// The trade-off front as Markdown: how it was traced (on the record as
/// `compat`, the data compatibility check's line, says it was corrected, when
/// it was checked), its points (prices, Part 60 verdicts, coefficients) and the
/// coefficients the conditions fight over.
pub fn front_markdown(front: &crate::study::pareto::Front, record: &str, compat: Option<&str>) -> String {
    let fwd = &front.forward_name;
    let mut s = String::new();
    let _ = writeln!(s, "# Hover against {fwd}: the trade-off front of `{record}`");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Each condition fitted alone first (hover: {} in {} iterations; {fwd}: {} in {} iterations); \
         its noise estimate measures its price from then on: the mean of (residual / its noise)², \
         1 at its own best fit. The front minimises w·price(hover) + (1 − w)·price({fwd}) from w = 0 \
         (all {fwd}) to w = 1 (all hover), each point warm-started from its neighbour; ε-constraint \
         points (hover price minimised with the {fwd} price bounded) fill the gaps a weighted sum jumps.",
        front.hover_alone.termination(),
        front.hover_alone.iterations,
        front.forward_alone.termination(),
        front.forward_alone.iterations,
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{}",
        compat.map_or("The record as recorded: its data compatibility was not checked (`--no-compat`).".into(), |c| {
            format!("{}.", crate::text::capitalised(c))
        })
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "![front](pareto.svg)");
    let _ = writeln!(s);
    let names: Vec<String> =
        front.points.first().map(|p| p.coefficients.iter().map(|c| c.0.clone()).collect()).unwrap_or_default();
    let _ = write!(s, "| point | w (hover) | price hover | price {fwd} | Part 60 hover | Part 60 {fwd} | converged |");
    for n in &names {
        let _ = write!(s, " `{n}` |");
    }
    let _ = writeln!(s);
    let _ = write!(s, "|---:|---:|---:|---:|---:|---:|---|");
    for _ in &names {
        let _ = write!(s, "---:|");
    }
    let _ = writeln!(s);
    for (k, p) in front.points.iter().enumerate() {
        let w = match p.epsilon {
            Some(e) => format!("ε: {fwd} ≤ {e:.3}"),
            None => format!("{:.3}", p.weight_hover),
        };
        let knee = if k == front.knee {
            " (knee)"
        } else if p.dominated && p.unflown.is_none() {
            " (dominated)"
        } else {
            ""
        };
        let price = |v: f64| if v.is_finite() { format!("{v:.4}") } else { "cannot fly".to_string() };
        let checks = |(pass, of): (usize, usize)| if of > 0 { format!("{pass}/{of}") } else { "-".to_string() };
        let _ = write!(
            s,
            "| {k}{knee} | {w} | {} | {} | {} | {} | {} |",
            price(p.price_hover),
            price(p.price_forward),
            checks(p.part60_hover),
            checks(p.part60_forward),
            if p.converged { "yes".to_string() } else { format!("no: {}", p.termination) }
        );
        for (_, v) in &p.coefficients {
            let _ = write!(s, " {} |", sig(*v));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
    for (k, p) in front.points.iter().enumerate() {
        if let (Some(why), Some(c)) = (&p.unflown, p.unflown_condition(fwd)) {
            let _ = writeln!(
                s,
                "Point {k}'s coefficients cannot fly the {c} maneuvers ({why}): its {c} price is infinite. \
                 A condition fitted alone leaves the coefficients only the other condition sees to a record that \
                 cannot see them; the model that results may not trim or fly there.",
            );
            let _ = writeln!(s);
        }
    }
    let contested = front.contested();
    if contested.is_empty() {
        let _ = writeln!(
            s,
            "No coefficient moves along the front by more than three standard errors: the conditions do not fight over any."
        );
    } else {
        let list: Vec<String> = contested.iter().map(|(l, z)| format!("`{l}` ({z:.0} s.e.)")).collect();
        let _ = writeln!(
            s,
            "Coefficients the conditions fight over (moving along the front by more than three standard errors of the separate fits): {}. \
             A schedule on airspeed lets each condition have its own value: `uh1h-fit fit {record} --find-schedule`.",
            list.join(", ")
        );
    }
    s
}

/// Write `pareto.md` and `pareto.svg` into the run folder (each atomically).
pub fn write_front_report(
    dir: &RunDir,
    front: &crate::study::pareto::Front,
    record: &str,
    compat: Option<&str>,
) -> Result<PathBuf, ReviewError> {
    crate::io::write_atomic(&dir.file("pareto.svg"), plot::front_svg(front)?.as_bytes())?;
    let path = dir.file("pareto.md");
    let text = front_markdown(front, record, compat);
    crate::io::write_atomic(&path, text.as_bytes())?;
    super::html::write_page(&dir.path, "report.html", &format!("Trade-off front of {record}"), &text)?;
    Ok(path)
}
