//! A fit's recording: its layout, its progress while it runs (on the
//! `iteration` timeline) and, after it, every maneuver's responses, inputs,
//! residuals, the 3-D view and the summary.

use argmin::core::observers::Observe;
use argmin::core::{KV, State as _};
use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial3DView, Tabs, TextDocumentView, TimeSeriesView, Vertical,
};

use super::draw::{log_body, part, quaternion, send_series, series_style};
use super::ids::{BASELINE_RGB, FITTED_RGB, FLIGHT_TIME, ITERATION, MEASURED_RGB};
use super::layout::{Layout, ManeuverPane, maneuver_tabs, panels};
use super::sink::log_err;
use crate::fit::FitResult;
use crate::lsq::LmState;
use crate::lsq::observe::{FitObserver, ParamInfo};
use crate::record::channels::Channel;
use crate::record::maneuver::{Maneuver, defining_output};
use crate::review::ReviewError;
use crate::system::ParameterSet;

/// The layout of a fit's recording: a tab per condition with each maneuver's
/// defining output (measured, baseline, fitted) over its input, zoomed to its
/// window; then one view per output over all maneuvers, the inputs, the
/// residuals, and the 3-D view beside the fit's cost and summary.
///
/// `outputs` are the fit's outputs, `windows` its maneuvers with their windows
/// ([`crate::fit::windows`]): the layout is written before the fit runs.
pub fn fit_layout(outputs: &[Channel], inputs: &[Channel], windows: &[(Maneuver, f64, f64)]) -> Layout {
    fit_layout_as(outputs, inputs, windows, &FIT_WORDS)
}

/// The names a fit-shaped recording gives its tabs and views.
#[derive(Debug, Clone, Copy)]
pub struct LayoutWords {
    pub responses: &'static str,
    pub residuals: &'static str,
    pub helicopter: &'static str,
    pub review: &'static str,
    pub summary: &'static str,
}

/// A fit's.
pub const FIT_WORDS: LayoutWords = LayoutWords {
    responses: "responses: measured, baseline, fitted",
    residuals: "residuals (measured - fitted)",
    helicopter: "helicopter: fitted model (blue), recorded attitude (gray)",
    review: "3-D and fit",
    summary: "fit summary",
};

/// A validation's (`uh1h-fit validate`): the set flown, nothing fitted.
pub const VALIDATION_WORDS: LayoutWords = LayoutWords {
    responses: "responses: measured, the set",
    residuals: "residuals (measured - the set)",
    helicopter: "helicopter: the set (blue), recorded attitude (gray)",
    review: "3-D and validation",
    summary: "validation summary",
};

/// [`fit_layout`] with the tabs and views named by `words`.
pub fn fit_layout_as(
    outputs: &[Channel],
    inputs: &[Channel],
    windows: &[(Maneuver, f64, f64)],
    words: &LayoutWords,
) -> Layout {
    let mut layout = Layout::new(Blueprint::new(Tabs::new(Vec::<ContainerLike>::new())));
    let panes: Vec<ManeuverPane> = windows
        .iter()
        .filter_map(|(m, t0_s, t1_s)| {
            let wanted = defining_output(m.axis);
            let output = if outputs.contains(&wanted) { wanted } else { *outputs.first()? };
            let name = part(&m.name);
            let control = Channel::of_axis(m.axis);
            let input = if inputs.contains(&control) { control } else { *inputs.first()? };
            Some(ManeuverPane::new(
                m,
                output,
                format!("/responses/{}/{name}", output.name()),
                format!("/inputs/{}/{name}", input.name()),
                *t0_s,
                *t1_s,
            ))
        })
        .collect();
    let mut tabs = maneuver_tabs(&mut layout, &panes);
    let grid = |name: &str, views: Vec<ContainerLike>| -> ContainerLike {
        Grid::new(views).with_name(name).with_grid_columns(3).into()
    };
    let responses = outputs
        .iter()
        .map(|c| TimeSeriesView::new(c.label()).with_origin(format!("/responses/{}", c.name())).into())
        .collect();
    let residuals = outputs
        .iter()
        .map(|c| {
            TimeSeriesView::new(format!("residual {}", c.label()))
                .with_origin(format!("/residuals/{}", c.name()))
                .into()
        })
        .collect();
    let inputs: Vec<ContainerLike> = inputs
        .iter()
        .map(|c| TimeSeriesView::new(c.label()).with_origin(format!("/inputs/{}", c.name())).into())
        .collect();
    let helicopter = layout.following(Spatial3DView::new(words.helicopter).with_origin("/world"));
    let review: ContainerLike = Horizontal::new([
        helicopter,
        Vertical::new([
            TextDocumentView::new(words.summary).with_origin("/fit/summary").into(),
            TextDocumentView::new("iterations").with_origin("/fit/iterations").into(),
        ])
        .into(),
    ])
    .with_name(words.review)
    .into();
    tabs.extend([
        grid(words.responses, responses),
        Grid::new(inputs).with_name("pilot inputs").with_grid_columns(2).into(),
        grid(words.residuals, residuals),
        review,
    ]);
    layout.blueprint = panels(Blueprint::new(Tabs::new(tabs)));
    layout
}

/// Fit progress into a recording, as an argmin observer: the cost and every
/// coefficient at each iteration, on the `iteration` timeline.
pub struct FitProgress {
    rec: RecordingStream,
    params: Vec<ParamInfo>,
}

impl FitProgress {
    pub fn new(rec: &RecordingStream) -> Self {
        Self { rec: rec.clone(), params: Vec::new() }
    }

    fn log(&self, iteration: u64, state: &LmState) -> Result<(), argmin::core::Error> {
        let rec = &self.rec;
        rec.set_time_sequence(ITERATION, iteration as i64);
        rec.log("/fit/cost", &rerun::Scalars::single(state.get_cost()))?;
        if let Some(theta) = state.get_param() {
            for (p, v) in self.params.iter().zip(theta.iter()).filter(|(p, _)| p.coefficient) {
                let name = part(&p.label);
                rec.log(format!("/fit/coefficients/{name}"), &rerun::Scalars::single(*v))?;
                let pct = if p.start != 0.0 { 100.0 * (v - p.start) / p.start.abs() } else { f64::NAN };
                if pct.is_finite() {
                    rec.log(format!("/fit/change_percent/{name}"), &rerun::Scalars::single(pct))?;
                }
            }
        }
        Ok(())
    }
}

impl FitObserver for FitProgress {
    fn parameters(&mut self, params: &[ParamInfo]) {
        self.params = params.to_vec();
        for p in params.iter().filter(|p| p.coefficient) {
            let path = format!("/fit/change_percent/{}", part(&p.label));
            self.rec.log_static(path, &rerun::SeriesLines::new().with_names([p.label.as_str()])).ok();
        }
        self.rec.log_static("/fit/cost", &rerun::SeriesLines::new().with_names(["weighted cost"])).ok();
    }
}

impl Observe<LmState> for FitProgress {
    fn observe_init(&mut self, _name: &str, state: &LmState, _kv: &KV) -> Result<(), argmin::core::Error> {
        self.log(0, state)
    }
    fn observe_iter(&mut self, state: &LmState, _kv: &KV) -> Result<(), argmin::core::Error> {
        self.log(state.get_iter() + 1, state)
    }
}

/// Every maneuver of a fit: responses, inputs, residuals, the 3-D view, and the
/// summary document.
pub fn log_fit<S: ParameterSet>(rec: &RecordingStream, r: &FitResult<S>) -> Result<(), ReviewError> {
    // A filter-error fit's model traces are the filter's one-step predictions
    // (they follow the flight by construction), and its residuals innovations:
    // the legends say so.
    let names = if r.filter.is_some() {
        ["baseline, filtered", "fitted, filtered", "innovation"]
    } else {
        ["baseline", "fitted", "residual"]
    };
    log_fit_as(rec, r, names, None)
}

/// [`log_fit`] with the legends `names` (the start's model, the end's, the
/// residual) and, where given, `summary` (Markdown) in place of the fit's: a
/// validation's flight of a set is logged as a fit's.
pub fn log_fit_as<S: ParameterSet>(
    rec: &RecordingStream,
    r: &FitResult<S>,
    names: [&str; 3],
    summary: Option<String>,
) -> Result<(), ReviewError> {
    // The iteration observer leaves its timeline set on this thread: what follows
    // lives on flight time only.
    rec.reset_time();
    let [baseline, fitted, residual] = names;
    for c in &r.outputs {
        for m in &r.maneuvers {
            let base = format!("/responses/{}/{}", c.name(), part(&m.maneuver.name));
            // Drawn in name order: the flight first, the fitted model on top.
            series_style(rec, &format!("{base}/flight"), "measured", MEASURED_RGB, 1.5)?;
            series_style(rec, &format!("{base}/model_baseline"), baseline, BASELINE_RGB, 1.5)?;
            series_style(rec, &format!("{base}/model_fitted"), fitted, FITTED_RGB, 2.0)?;
            series_style(
                rec,
                &format!("/residuals/{}/{}", c.name(), part(&m.maneuver.name)),
                residual,
                FITTED_RGB,
                1.5,
            )?;
        }
    }
    let input_channels = r.maneuvers.first().map(|m| m.trace.input_channels.clone()).unwrap_or_default();
    for c in input_channels {
        for m in &r.maneuvers {
            series_style(
                rec,
                &format!("/inputs/{}/{}", c.name(), part(&m.maneuver.name)),
                c.name(),
                MEASURED_RGB,
                1.5,
            )?;
        }
    }
    rec.log_static("/world", &rerun::ViewCoordinates::FRD()).map_err(log_err)?;
    log_body(rec, "/world/model", FITTED_RGB)?;
    log_body(rec, "/world/flight", [150, 150, 150])?;
    for m in &r.maneuvers {
        let name = part(&m.maneuver.name);
        let tr = &m.trace;
        for (oi, c) in r.outputs.iter().enumerate() {
            let show = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| c.display_of_model(*x)).collect() };
            let base = format!("/responses/{}/{name}", c.name());
            let (z, ys, yf) = (show(&tr.measured[oi]), show(&tr.start[oi]), show(&tr.fitted[oi]));
            send_series(rec, &format!("{base}/flight"), &tr.t_s, &z)?;
            send_series(rec, &format!("{base}/model_baseline"), &tr.t_s, &ys)?;
            send_series(rec, &format!("{base}/model_fitted"), &tr.t_s, &yf)?;
            let res: Vec<f64> = z.iter().zip(&yf).map(|(a, b)| a - b).collect();
            send_series(rec, &format!("/residuals/{}/{name}", c.name()), &tr.t_s, &res)?;
        }
        for (k, c) in tr.input_channels.iter().enumerate() {
            let v: Vec<f64> = tr.inputs.column(k);
            send_series(rec, &format!("/inputs/{}/{name}", c.name()), &tr.t_s, &v)?;
        }
        // 3-D at 10 Hz: the fitted model on its path, and the recorded attitude on it.
        let (phi_i, theta_i, psi_i) = (
            r.outputs.iter().position(|c| *c == Channel::Phi),
            r.outputs.iter().position(|c| *c == Channel::Theta),
            r.outputs.iter().position(|c| *c == Channel::Psi),
        );
        let stride = ((0.1 / tr.t_s.get(1).map(|t| t - tr.t_s[0]).unwrap_or(0.1)).round() as usize).max(1);
        let Some(t0) = tr.t_s.first().copied() else { continue };
        rec.set_duration_secs(FLIGHT_TIME, t0);
        rec.log(
            "/maneuvers",
            &rerun::TextLog::new(format!("{}: input starts at {:.2} s", m.maneuver.name, m.maneuver.start_s)),
        )
        .map_err(log_err)?;
        let path: Vec<[f32; 3]> = tr.pose.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]).collect();
        rec.log("/world/path", &rerun::LineStrips3D::new([path]).with_colors([rerun::Color::from_rgb(70, 150, 255)]))
            .map_err(log_err)?;
        for (k, p) in tr.pose.iter().enumerate().step_by(stride) {
            rec.set_duration_secs(FLIGHT_TIME, tr.t_s[k]);
            let at = [p[0] as f32, p[1] as f32, p[2] as f32];
            rec.log("/world/model", &rerun::Transform3D::from_translation_rotation(at, quaternion(p[3], p[4], p[5])))
                .map_err(log_err)?;
            let measured = |i: Option<usize>, fallback: f64| {
                i.and_then(|i| tr.measured[i].get(k).copied()).filter(|v| v.is_finite()).unwrap_or(fallback)
            };
            let q = quaternion(measured(phi_i, p[3]), measured(theta_i, p[4]), measured(psi_i, p[5]));
            rec.log("/world/flight", &rerun::Transform3D::from_translation_rotation(at, q)).map_err(log_err)?;
        }
    }
    let summary = summary.unwrap_or_else(|| {
        format!("{}{}", crate::review::report::method_markdown(r), crate::review::report::summary_markdown(r))
    });
    rec.log_static("/fit/summary", &rerun::TextDocument::from_markdown(summary)).map_err(log_err)?;
    // The iterations as a table, static so that it shows on any timeline (the
    // iteration timeline holds the cost and every coefficient too).
    rec.log_static("/fit/iterations", &rerun::TextDocument::from_markdown(iterations_markdown(r))).map_err(log_err)?;
    Ok(())
}

/// The fit's iterations as a markdown table: the weighted cost (each with the
/// noise weights of its iteration), the damping, the step halvings, and the
/// coefficient that moved most from the start.
fn iterations_markdown<S: ParameterSet>(r: &FitResult<S>) -> String {
    use std::fmt::Write as _;
    let coefficients: Vec<usize> =
        r.parameters.iter().enumerate().filter(|(_, p)| p.kind == "coefficient").map(|(i, _)| i).collect();
    let mut s = String::from(
        "Cost and coefficients per iteration are also on the `iteration` timeline (choose it in the time panel).\n\n\
         | iteration | weighted cost | damping | halvings | largest change from the start |\n|---:|---:|---:|---:|---|\n",
    );
    for it in &r.history {
        let most = coefficients
            .iter()
            .filter_map(|&i| {
                let (start, v) = (r.parameters[i].baseline, *it.params.get(i)?);
                (start != 0.0).then(|| (i, 100.0 * (v - start) / start.abs()))
            })
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        let most = most.map(|(i, pct)| format!("`{}` {pct:+.1} %", r.parameters[i].label)).unwrap_or_default();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {most} |",
            it.iteration,
            crate::text::sig(it.cost),
            crate::text::sig(it.lambda),
            it.halvings
        );
    }
    s
}
