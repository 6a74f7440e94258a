//! Rerun recordings of fits, simulations and records.
//!
//! A fit's recording (`reports/<run>/fit.rrd`) holds, on the `flight_time`
//! timeline (the record's clock, s):
//!
//! | entity | what |
//! |---|---|
//! | `/responses/<channel>/<maneuver>/{flight,model_baseline,model_fitted}` | every output, display units |
//! | `/inputs/<control>/<maneuver>` | the pilot's inputs as recorded, in |
//! | `/residuals/<channel>/<maneuver>` | measured − fitted |
//! | `/world/model`, `/world/flight` | the fitted model's path with its attitude, and the recorded attitude on the same path, each with a simple body (`…/body`, `…/rotor`) |
//! | `/world/path` | the fitted model's path over the current maneuver |
//! | `/maneuvers` | a text entry at each maneuver's start |
//!
//! and on the `iteration` timeline (0 = the start), written while the fit runs
//! by [`FitProgress`]: `/fit/cost`, `/fit/coefficients/<name>` (file units) and
//! `/fit/change_percent/<name>`.  Static text documents hold the coefficient
//! table (`/fit/summary`) and the iterations (`/fit/iterations`).
//!
//! The default layout ([`fit_layout`], [`record_layout`]) is written into the
//! file before the recording, so that the viewer opens on it: a tab per
//! condition with each maneuver's defining output over its input, zoomed to its
//! window, then one view per output, the inputs, the residuals, and the 3-D view
//! beside the summary.  Every view shows data on the flight-time timeline the
//! time panel opens on (a view of the iteration timeline would carry an error
//! marker there), and `scripts/viewer-check.py` checks in the real viewer that
//! none is empty or in error.
//!
//! The recording goes to a temporary file beside its target and is renamed into
//! place when complete: a fit that fails leaves no recording behind.

use std::path::{Path, PathBuf};

use argmin::core::observers::Observe;
use argmin::core::{KV, State as _};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Grid, Horizontal, Spatial3DView, Tabs, TextDocumentView,
    TimeSeriesView, Vertical,
};
use rerun::log::LogMsg;
use rerun::{RecordingStream, RecordingStreamBuilder, StoreKind};

use super::ReviewError;
use crate::fit::observe::{FitObserver, ParamInfo};
use crate::fit::{FitResult, LmState};
use crate::record::channels::Channel;
use crate::record::maneuver::{Condition, Maneuver, defining_output};

/// The application id of every recording of the tool (a blueprint saved from
/// the viewer applies to all of them).
pub const APP_ID: &str = "uh1h-fit";
/// The record's clock, s.
pub const FLIGHT_TIME: &str = "flight_time";
/// Fit iterations, 0 = the starting point.
pub const ITERATION: &str = "iteration";

/// Colors: measured (light gray), baseline model (orange), fitted model (blue).
pub const MEASURED_RGB: [u8; 3] = [200, 200, 200];
pub const BASELINE_RGB: [u8; 3] = [240, 140, 40];
pub const FITTED_RGB: [u8; 3] = [70, 150, 255];

/// Where a recording goes, after rerun's own conventions: saved to a file (by
/// default the run folder's), and optionally also streamed to a viewer that is
/// spawned or already running.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sinks {
    /// Save to this .rrd file.
    pub save: Option<PathBuf>,
    /// Spawn a viewer (the `rerun` executable on the PATH) and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer at this URL (`rerun+http://host:port/proxy`).
    pub connect: Option<String>,
}

/// An open recording.  [`Recording::finish`] completes it; dropping it unfinished
/// removes the partial file.
pub struct Recording {
    rec: RecordingStream,
    tmp: Option<PathBuf>,
    target: Option<PathBuf>,
    /// The run folder, when this recording created it (removed again, if still
    /// empty, when the recording is dropped unfinished).
    created_dir: Option<PathBuf>,
}

fn rec_err(path: &Path, e: impl std::fmt::Display) -> ReviewError {
    ReviewError::Recording { path: path.display().to_string(), detail: e.to_string() }
}

impl Recording {
    /// Open a recording named `name` with the default layout `layout` on `sinks`.
    ///
    /// The layout's blueprint goes to every sink first, before the recording
    /// exists, as the Python SDK's `rr.save(path, default_blueprint=...)` writes
    /// it.  (Through `RecordingStreamBuilder::with_default_blueprint` it would
    /// follow the recording's first messages, and the viewer, which makes a
    /// heuristic layout for a recording as soon as it opens one and promotes a
    /// default blueprint only over an empty layout, would then not apply it.)
    pub fn start(name: &str, sinks: &Sinks, layout: Layout) -> Result<Self, ReviewError> {
        let mut out: Vec<Box<dyn rerun::sink::LogSink>> = Vec::new();
        let label = sinks.save.clone().unwrap_or_else(|| PathBuf::from("viewer"));
        let mut tmp = None;
        let mut created_dir = None;
        if let Some(path) = &sinks.save {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if !dir.exists() {
                created_dir = Some(dir.clone());
            }
            std::fs::create_dir_all(&dir).map_err(|e| rec_err(path, e))?;
            let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out.rrd".into());
            let t = dir.join(format!(".{file}.tmp-{}", std::process::id()));
            out.push(Box::new(rerun::sink::FileSink::new(&t).map_err(|e| rec_err(path, e))?));
            tmp = Some(t);
        }
        let url = if sinks.spawn {
            rerun::spawn(&rerun::SpawnOptions::default()).map_err(|e| rec_err(&label, e))?;
            Some(format!("rerun+http://127.0.0.1:{}/proxy", rerun::DEFAULT_SERVER_PORT))
        } else {
            sinks.connect.clone()
        };
        if let Some(url) = url {
            let uri = url.parse().map_err(|e| rec_err(&label, format!("`{url}`: {e}")))?;
            out.push(Box::new(rerun::sink::GrpcSink::new(uri)));
        }
        let blueprint = layout.messages().map_err(|e| rec_err(&label, e))?;
        for sink in &out {
            sink.send_all(blueprint.clone());
        }
        let rec =
            RecordingStreamBuilder::new(APP_ID).recording_name(name).set_sinks(out).map_err(|e| rec_err(&label, e))?;
        Ok(Self { rec, tmp, target: sinks.save.clone(), created_dir })
    }

    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Flush everything and move the file into place; returns its path.
    pub fn finish(mut self) -> Result<Option<PathBuf>, ReviewError> {
        let label = self.target.clone().unwrap_or_else(|| PathBuf::from("viewer"));
        self.rec.flush_blocking().map_err(|e| rec_err(&label, e))?;
        self.rec.disconnect();
        match (self.tmp.take(), self.target.clone()) {
            (Some(tmp), Some(target)) => {
                std::fs::rename(&tmp, &target).map_err(|e| {
                    std::fs::remove_file(&tmp).ok();
                    rec_err(&target, e)
                })?;
                Ok(Some(target))
            }
            _ => Ok(None),
        }
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(tmp) = self.tmp.take() {
            self.rec.disconnect();
            std::fs::remove_file(&tmp).ok();
            // The run folder this recording made, if it holds nothing else
            // (remove_dir leaves a folder with anything in it).
            if let Some(dir) = &self.created_dir {
                std::fs::remove_dir(dir).ok();
            }
        }
    }
}

fn log_err(e: impl std::fmt::Display) -> ReviewError {
    ReviewError::Recording { path: "stream".into(), detail: e.to_string() }
}

/// Entity-path-safe form of a name.
fn part(name: &str) -> String {
    super::plain_of(name)
}

fn series_style(rec: &RecordingStream, path: &str, name: &str, rgb: [u8; 3], width: f32) -> Result<(), ReviewError> {
    rec.log_static(
        path,
        &rerun::SeriesLines::new()
            .with_names([name])
            .with_colors([rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])])
            .with_widths([width]),
    )
    .map_err(log_err)
}

/// One scalar series on the flight-time timeline, in one call (NaN samples are left out).
fn send_series(rec: &RecordingStream, path: &str, t_s: &[f64], v: &[f64]) -> Result<(), ReviewError> {
    let (t, v): (Vec<f64>, Vec<f64>) = t_s.iter().zip(v).filter(|(_, v)| v.is_finite()).map(|(t, v)| (*t, *v)).unzip();
    if t.is_empty() {
        return Ok(());
    }
    rec.send_columns(
        path,
        [rerun::TimeColumn::new_duration_secs(FLIGHT_TIME, t)],
        rerun::Scalars::new(v).columns_of_unit_batches().map_err(log_err)?,
    )
    .map_err(log_err)
}

/// A recording's default layout: its blueprint, and the properties of some of
/// its views that the blueprint builder does not set (the flight-time window a
/// view is zoomed to, a hidden legend, the 3-D eye).
pub struct Layout {
    pub blueprint: Blueprint,
    /// (the view's blueprint path, the property's archetype name, its value).
    properties: Vec<(rerun::EntityPath, &'static str, Box<dyn rerun::AsComponents>)>,
}

use rerun::external::re_sdk_types::blueprint::archetypes as view_properties;

impl Layout {
    pub fn new(blueprint: Blueprint) -> Self {
        Self { blueprint, properties: Vec::new() }
    }

    /// The blueprint as the messages of its own store: its store info, its
    /// chunks, the views' properties, and last the activation command that makes
    /// it the recording's default.
    pub fn messages(&self) -> Result<Vec<LogMsg>, Box<dyn std::error::Error + Send + Sync>> {
        // `Blueprint` writes its messages only into a stream: take them from a
        // throw-away one in memory.
        let (mem, storage) = RecordingStreamBuilder::new(APP_ID).send_properties(false).memory()?;
        self.blueprint.send(&mem, BlueprintActivation { make_active: false, make_default: true })?;
        let mut msgs: Vec<LogMsg> =
            storage.take().into_iter().filter(|m| m.store_id().kind() == StoreKind::Blueprint).collect();
        let activation = match msgs.pop() {
            Some(m @ LogMsg::BlueprintActivationCommand(_)) => m,
            _ => return Err("the blueprint stream does not end with its activation command".into()),
        };
        let store = activation.store_id().clone();
        for (view, name, arch) in &self.properties {
            // On the blueprint timeline, as the SDK writes its own blueprint
            // chunks (static ones would override what the user changes).
            let chunk = rerun::log::Chunk::builder(format!("{view}/{name}"))
                .with_archetype(
                    rerun::log::RowId::new(),
                    [(rerun::Timeline::new_sequence("blueprint"), 0)],
                    arch.as_ref(),
                )
                .build()?;
            msgs.push(LogMsg::ArrowMsg(store.clone(), chunk.to_arrow_msg()?));
        }
        msgs.push(activation);
        Ok(msgs)
    }

    /// Give the view `view` a property (an archetype of
    /// `re_sdk_types::blueprint::archetypes`, named as its type).
    fn set(&mut self, view: &ContainerLike, name: &'static str, property: impl rerun::AsComponents + 'static) {
        if let ContainerLike::View(v) = view {
            self.properties.push((v.blueprint_path(), name, Box::new(property)));
        }
    }

    /// A time-series view showing `[t0_s, t1_s]` of flight time: its query range
    /// and its x-axis range.
    fn zoomed(&mut self, view: TimeSeriesView, t0_s: f64, t1_s: f64) -> ContainerLike {
        let view: ContainerLike = view.into();
        let at =
            |s: f64| rerun::datatypes::TimeRangeBoundary::Absolute(rerun::datatypes::TimeInt((s * 1e9).round() as i64));
        let range = rerun::datatypes::TimeRange { start: at(t0_s), end: at(t1_s) };
        let visible = view_properties::VisibleTimeRanges::new([rerun::datatypes::VisibleTimeRange {
            timeline: FLIGHT_TIME.into(),
            range,
        }]);
        self.set(&view, "VisibleTimeRanges", visible);
        self.set(&view, "TimeAxis", view_properties::TimeAxis::new().with_view_range(range));
        view
    }

    /// A view without its legend (a single series the title names).
    fn without_legend(&mut self, view: ContainerLike) -> ContainerLike {
        self.set(&view, "PlotLegend", view_properties::PlotLegend::new().with_visible(false));
        view
    }

    /// The 3-D view with its eye following the helicopter `/world/model` (the
    /// path of a maneuver is hundreds of feet long: a fixed eye loses it).
    fn following(&mut self, view: Spatial3DView) -> ContainerLike {
        let view: ContainerLike = view.into();
        let eye = view_properties::EyeControls3D::new().with_tracking_entity("/world/model");
        self.set(&view, "EyeControls3D", eye);
        view
    }
}

fn panels(blueprint: Blueprint) -> Blueprint {
    blueprint.with_time_panel(rerun::blueprint::TimePanel::new().with_timeline(FLIGHT_TIME)).with_selection_panel(
        rerun::blueprint::SelectionPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
    )
}

/// One maneuver as a tab of a layout shows it.
struct ManeuverPane {
    title: String,
    condition: Condition,
    /// Origins of the output and the input views.
    output_origin: String,
    input_origin: String,
    output: Channel,
    input: Channel,
    t0_s: f64,
    t1_s: f64,
}

impl ManeuverPane {
    fn new(m: &Maneuver, output: Channel, output_origin: String, input_origin: String, t0_s: f64, t1_s: f64) -> Self {
        // The tab names the condition: the view's title need not.
        let title = m.name.replace(&format!("-{}-", m.condition), "-");
        let input = Channel::of_axis(m.axis);
        Self { title, condition: m.condition, output_origin, input_origin, output, input, t0_s, t1_s }
    }
}

/// One tab per condition: each maneuver's defining output over its input, both
/// zoomed to its window.
fn maneuver_tabs(layout: &mut Layout, panes: &[ManeuverPane]) -> Vec<ContainerLike> {
    let mut conditions: Vec<Condition> = panes.iter().map(|p| p.condition).collect();
    conditions.sort();
    conditions.dedup();
    let mut tabs = Vec::new();
    for c in conditions {
        let cells: Vec<ContainerLike> = panes
            .iter()
            .filter(|p| p.condition == c)
            .map(|p| {
                let out = TimeSeriesView::new(format!("{}: {}", p.title, p.output.short_label()))
                    .with_origin(p.output_origin.clone());
                let out = layout.zoomed(out, p.t0_s, p.t1_s);
                let inp = TimeSeriesView::new(format!("input: {}", p.input.short_label()))
                    .with_origin(p.input_origin.clone());
                let inp = layout.zoomed(inp, p.t0_s, p.t1_s);
                let inp = layout.without_legend(inp);
                Vertical::new([out, inp]).with_row_shares([2.0, 1.0]).into()
            })
            .collect();
        let columns = cells.len().clamp(1, 4) as u32;
        tabs.push(Grid::new(cells).with_name(format!("maneuvers: {c}")).with_grid_columns(columns).into());
    }
    tabs
}

/// The layout of a fit's recording: a tab per condition with each maneuver's
/// defining output (measured, baseline, fitted) over its input, zoomed to its
/// window; then one view per output over all maneuvers, the inputs, the
/// residuals, and the 3-D view beside the fit's cost and summary.
///
/// `outputs` are the fit's outputs, `windows` its maneuvers with their windows
/// ([`crate::fit::windows`]): the layout is written before the fit runs.
pub fn fit_layout(outputs: &[Channel], windows: &[(Maneuver, f64, f64)]) -> Layout {
    let mut layout = Layout::new(Blueprint::new(Tabs::new(Vec::<ContainerLike>::new())));
    let panes: Vec<ManeuverPane> = windows
        .iter()
        .filter_map(|(m, t0_s, t1_s)| {
            let wanted = defining_output(m.axis);
            let output = if outputs.contains(&wanted) { wanted } else { *outputs.first()? };
            let name = part(&m.name);
            Some(ManeuverPane::new(
                m,
                output,
                format!("/responses/{}/{name}", output.name()),
                format!("/inputs/{}/{name}", Channel::of_axis(m.axis).name()),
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
    let inputs: Vec<ContainerLike> = Channel::CONTROLS
        .iter()
        .map(|c| TimeSeriesView::new(c.label()).with_origin(format!("/inputs/{}", c.name())).into())
        .collect();
    let helicopter = layout.following(
        Spatial3DView::new("helicopter: fitted model (blue), recorded attitude (gray)").with_origin("/world"),
    );
    let review: ContainerLike = Horizontal::new([
        helicopter,
        Vertical::new([
            TextDocumentView::new("fit summary").with_origin("/fit/summary").into(),
            TextDocumentView::new("iterations").with_origin("/fit/iterations").into(),
        ])
        .into(),
    ])
    .with_name("3-D and fit")
    .into();
    tabs.extend([
        grid("responses: measured, baseline, fitted", responses),
        Grid::new(inputs).with_name("pilot inputs").with_grid_columns(2).into(),
        grid("residuals (measured - fitted)", residuals),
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

/// Rotation body -> NED of Euler angles (3-2-1), as a rerun quaternion.
fn quaternion(phi: f64, theta: f64, psi: f64) -> rerun::Quaternion {
    let q = crate::frames::Quaternion::from_euler_zyx(phi, theta, psi);
    rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
}

/// A simple UH-1H in body axes (x forward, y right, z down; ft): cabin, tail
/// boom, fin and the 48 ft rotor disk.
fn log_body(rec: &RecordingStream, path: &str, rgb: [u8; 3]) -> Result<(), ReviewError> {
    let color = rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2]);
    rec.log_static(
        format!("{path}/body"),
        &rerun::Boxes3D::from_centers_and_half_sizes(
            [[0.0, 0.0, 0.0], [-17.0, 0.0, -1.5], [-27.5, 0.0, -4.0]],
            [[6.5, 2.6, 3.2], [10.5, 0.8, 0.9], [1.2, 0.25, 3.0]],
        )
        .with_colors([color]),
    )
    .map_err(log_err)?;
    rec.log_static(
        format!("{path}/rotor"),
        &rerun::Cylinders3D::from_lengths_and_radii([0.25f32], [24.0f32])
            .with_centers([[0.0f32, 0.0, -6.0]])
            .with_colors([color]),
    )
    .map_err(log_err)
}

/// The timeline of a trade-off front's recording: the point's index, from
/// all-forward (0) to all-hover.
pub const FRONT_POINT: &str = "front_point";

/// The layout of a front's recording (`reports/<run>/pareto.rrd`): the two
/// prices and every coefficient against the point, beside the front's table.
pub fn front_layout(coefficients: &[String]) -> Layout {
    let mut views: Vec<ContainerLike> =
        vec![TimeSeriesView::new("price of one model (1 = fitted alone)").with_origin("/front/price").into()];
    for c in coefficients {
        views.push(TimeSeriesView::new(c.as_str()).with_origin(format!("/front/coefficients/{c}")).into());
    }
    let grid: ContainerLike =
        Grid::new(views).with_name("prices and coefficients along the front").with_grid_columns(3).into();
    let doc: ContainerLike = TextDocumentView::new("front").with_origin("/front/summary").into();
    let blueprint = Blueprint::new(Horizontal::new([grid, doc]).with_column_shares([3.0, 1.0]))
        .with_time_panel(rerun::blueprint::TimePanel::new().with_timeline(FRONT_POINT))
        .with_selection_panel(
            rerun::blueprint::SelectionPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
        );
    Layout::new(blueprint)
}

/// A front into its recording: each point's prices and coefficients on the
/// [`FRONT_POINT`] timeline, and the table as a text document.
pub fn log_front(rec: &RecordingStream, front: &crate::fit::pareto::Front, table_md: &str) -> Result<(), ReviewError> {
    rec.reset_time();
    series_style(rec, "/front/price/hover", "hover", BASELINE_RGB, 2.0)?;
    series_style(rec, &format!("/front/price/{}", front.forward_name), &front.forward_name, FITTED_RGB, 2.0)?;
    for (k, p) in front.points.iter().enumerate() {
        rec.set_time_sequence(FRONT_POINT, k as i64);
        rec.log("/front/price/hover", &rerun::Scalars::single(p.price_hover)).map_err(log_err)?;
        rec.log(format!("/front/price/{}", front.forward_name), &rerun::Scalars::single(p.price_forward))
            .map_err(log_err)?;
        for (name, v) in &p.coefficients {
            rec.log(format!("/front/coefficients/{name}"), &rerun::Scalars::single(*v)).map_err(log_err)?;
        }
    }
    rec.reset_time();
    rec.log_static("/front/summary", &rerun::TextDocument::from_markdown(table_md)).map_err(log_err)?;
    Ok(())
}

/// The frequency axis of a `freq` recording: log₁₀ of the frequency in Hz, in
/// thousandths (−1000 is 0.1 Hz, 0 is 1 Hz, 398 is 2.5 Hz): a time-series view
/// draws its x axis on a timeline, and a Bode plot wants log frequency.
pub const LOG_FREQ: &str = "log10_freq_hz_x1000";

/// The layout of a `freq` recording: a tab per sweep, in it a column per
/// response (magnitude, phase, coherence), and the summary table.
pub fn freq_layout(a: &crate::freq::analysis::Analysis) -> Layout {
    let mut tabs: Vec<ContainerLike> = Vec::new();
    let mut sweeps: Vec<&str> = a.pairs.iter().map(|p| p.maneuver.as_str()).collect();
    sweeps.dedup();
    for m in sweeps {
        let columns: Vec<ContainerLike> = a
            .pairs
            .iter()
            .filter(|p| p.maneuver == m)
            .map(|p| {
                let base = format!("/freq/{}/{}", part(m), p.output.name());
                let title = format!("{} / {}", p.output.short_label(), p.input.short_label());
                Vertical::new([
                    ContainerLike::from(
                        TimeSeriesView::new(format!("{title}: magnitude (dB)"))
                            .with_origin(format!("{base}/magnitude_db")),
                    ),
                    TimeSeriesView::new(format!("{title}: phase (deg)"))
                        .with_origin(format!("{base}/phase_deg"))
                        .into(),
                    TimeSeriesView::new(format!("{title}: coherence")).with_origin(format!("{base}/coherence")).into(),
                ])
                .into()
            })
            .collect();
        tabs.push(Horizontal::new(columns).with_name(m).into());
    }
    tabs.push(TextDocumentView::new("summary").with_origin("/freq/summary").into());
    let blueprint = Blueprint::new(Tabs::new(tabs))
        .with_time_panel(rerun::blueprint::TimePanel::new().with_timeline(LOG_FREQ))
        .with_selection_panel(
            rerun::blueprint::SelectionPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
        );
    Layout::new(blueprint)
}

/// A `freq` analysis into its recording: each response's magnitude, phase and
/// coherence (flight gray, linearised model blue, flown model orange) on the
/// [`LOG_FREQ`] timeline, and the summary table as a text document.
pub fn log_freq(rec: &RecordingStream, a: &crate::freq::analysis::Analysis, table_md: &str) -> Result<(), ReviewError> {
    rec.reset_time();
    for p in &a.pairs {
        let base = format!("/freq/{}/{}", part(&p.maneuver), p.output.name());
        let x: Vec<i64> = p.f_hz.iter().map(|f| (1000.0 * f.log10()).round() as i64).collect();
        let send = |path: String, v: &[f64], name: &str, rgb: [u8; 3], width: f32| -> Result<(), ReviewError> {
            series_style(rec, &path, name, rgb, width)?;
            let (t, v): (Vec<i64>, Vec<f64>) =
                x.iter().zip(v).filter(|(_, v)| v.is_finite()).map(|(t, v)| (*t, *v)).unzip();
            if t.is_empty() {
                return Ok(());
            }
            rec.send_columns(
                path.as_str(),
                [rerun::TimeColumn::new_sequence(LOG_FREQ, t)],
                rerun::Scalars::new(v).columns_of_unit_batches().map_err(log_err)?,
            )
            .map_err(log_err)
        };
        for (kind, flight, model, flown) in [
            ("magnitude_db", &p.mag_db, &p.model_mag_db, &p.flown_mag_db),
            ("phase_deg", &p.phase_deg, &p.model_phase_deg, &p.flown_phase_deg),
        ] {
            send(format!("{base}/{kind}/flight"), flight, "flight", MEASURED_RGB, 1.5)?;
            send(format!("{base}/{kind}/model_flown"), flown, "model flown", BASELINE_RGB, 1.5)?;
            send(format!("{base}/{kind}/model_linearised"), model, "model linearised", FITTED_RGB, 2.0)?;
        }
        send(format!("{base}/coherence/flight"), &p.coherence, "flight", MEASURED_RGB, 1.5)?;
        send(format!("{base}/coherence/model_flown"), &p.flown_coherence, "model flown", BASELINE_RGB, 1.5)?;
    }
    rec.log_static("/freq/summary", &rerun::TextDocument::from_markdown(table_md)).map_err(log_err)?;
    Ok(())
}

/// Every maneuver of a fit: responses, inputs, residuals, the 3-D view, and the
/// summary document.
pub fn log_fit(rec: &RecordingStream, r: &FitResult) -> Result<(), ReviewError> {
    // The iteration observer leaves its timeline set on this thread: what follows
    // lives on flight time only.
    rec.reset_time();
    // A filter-error fit's model traces are the filter's one-step predictions
    // (they follow the flight by construction), and its residuals innovations:
    // the legends say so.
    let (baseline, fitted, residual) = if r.filter.is_some() {
        ("baseline, filtered", "fitted, filtered", "innovation")
    } else {
        ("baseline", "fitted", "residual")
    };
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
    for c in Channel::CONTROLS {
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
        for (k, c) in Channel::CONTROLS.iter().enumerate() {
            let v: Vec<f64> = tr.inputs.iter().map(|u| u.to_array()[k]).collect();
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
    let summary = format!("{}{}", super::report::method_markdown(r), super::report::summary_markdown(r));
    rec.log_static("/fit/summary", &rerun::TextDocument::from_markdown(summary)).map_err(log_err)?;
    // The iterations as a table, static so that it shows on any timeline (the
    // iteration timeline holds the cost and every coefficient too).
    rec.log_static("/fit/iterations", &rerun::TextDocument::from_markdown(iterations_markdown(r))).map_err(log_err)?;
    Ok(())
}

/// The fit's iterations as a markdown table: the weighted cost (each with the
/// noise weights of its iteration), the damping, the step halvings, and the
/// coefficient that moved most from the start.
fn iterations_markdown(r: &FitResult) -> String {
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

/// The groups of a record's recording: (title, channels).
const GROUPS: [(&str, &[Channel]); 6] = [
    ("pilot inputs", &Channel::CONTROLS),
    ("body rates", &[Channel::P, Channel::Q, Channel::R]),
    ("attitude", &[Channel::Phi, Channel::Theta, Channel::Psi]),
    ("specific force", &[Channel::Ax, Channel::Ay, Channel::Az]),
    ("air data", &[Channel::Airspeed, Channel::Altitude, Channel::ClimbRate]),
    ("body velocity", &[Channel::U, Channel::V, Channel::W]),
];

/// The layout of a record's (or a simulation's) recording: a tab per condition
/// with each maneuver's defining output over its input, zoomed to its window;
/// then one view per channel, grouped in tabs; and the 3-D view when there is a
/// trajectory.
pub fn record_layout(record: &crate::record::FlightRecord, maneuvers: &[Maneuver], with_3d: bool) -> Layout {
    let mut layout = Layout::new(Blueprint::new(Tabs::new(Vec::<ContainerLike>::new())));
    let panes: Vec<ManeuverPane> = maneuvers
        .iter()
        .filter_map(|m| {
            let wanted = defining_output(m.axis);
            let output = if record.channels.contains_key(&wanted) {
                wanted
            } else {
                GROUPS.iter().flat_map(|(_, c)| c.iter()).skip(4).copied().find(|c| record.channels.contains_key(c))?
            };
            // The window as a fit takes it: a second of trim before the input.
            Some(ManeuverPane::new(
                m,
                output,
                format!("/record/{}", output.name()),
                format!("/record/{}", Channel::of_axis(m.axis).name()),
                (m.start_s - 1.0).max(m.trim_start_s),
                m.end_s,
            ))
        })
        .collect();
    let mut tabs = maneuver_tabs(&mut layout, &panes);
    for (title, chans) in GROUPS {
        let views: Vec<ContainerLike> = chans
            .iter()
            .filter(|c| record.channels.contains_key(c))
            .map(|c| TimeSeriesView::new(c.label()).with_origin(format!("/record/{}", c.name())).into())
            .collect();
        if !views.is_empty() {
            tabs.push(Grid::new(views).with_name(title).with_grid_columns(2).into());
        }
    }
    if with_3d {
        tabs.push(layout.following(Spatial3DView::new("helicopter").with_origin("/world")));
    }
    layout.blueprint = panels(Blueprint::new(Tabs::new(tabs)));
    layout
}

/// Every channel of a record (display units) on the flight-time timeline, and a
/// text entry at each maneuver's start.
pub fn log_record(
    rec: &RecordingStream,
    record: &crate::record::FlightRecord,
    maneuvers: &[crate::record::maneuver::Maneuver],
) -> Result<(), ReviewError> {
    for (ch, v) in &record.channels {
        let shown: Vec<f64> = v.iter().map(|x| ch.display_of_model(*x)).collect();
        // One series per data run, so that gaps between runs are not drawn over.
        for (k, run) in record.runs.iter().enumerate() {
            let p = format!("/record/{}/run{k}", ch.name());
            series_style(rec, &p, ch.name(), MEASURED_RGB, 1.5)?;
            send_series(rec, &p, &record.t_s[run.start..run.end], &shown[run.start..run.end])?;
        }
    }
    for m in maneuvers {
        rec.set_duration_secs(FLIGHT_TIME, m.start_s);
        rec.log(
            "/maneuvers",
            &rerun::TextLog::new(format!(
                "{}: {} {} {:+.2} in, {} ({:.1}-{:.1} s)",
                m.name,
                m.axis.name(),
                m.shape.name(),
                m.amplitude_in,
                m.condition,
                m.start_s,
                m.end_s
            )),
        )
        .map_err(log_err)?;
    }
    Ok(())
}

/// A simulated trajectory in 3-D: the model's path and attitude, 10 Hz.
pub fn log_trajectory(rec: &RecordingStream, traj: &crate::dynamics::sim::Trajectory) -> Result<(), ReviewError> {
    let Some(first) = traj.states.first() else { return Ok(()) };
    rec.log_static("/world", &rerun::ViewCoordinates::FRD()).map_err(log_err)?;
    log_body(rec, "/world/model", FITTED_RGB)?;
    let at = |x: &crate::state::State| {
        [
            (x.x_north_ft - first.x_north_ft) as f32,
            (x.y_east_ft - first.y_east_ft) as f32,
            -(x.h_ft - first.h_ft) as f32,
        ]
    };
    let path: Vec<[f32; 3]> = traj.states.iter().map(at).collect();
    rec.log_static(
        "/world/path",
        &rerun::LineStrips3D::new([path]).with_colors([rerun::Color::from_rgb(70, 150, 255)]),
    )
    .map_err(log_err)?;
    let dt = traj.t_s.get(1).map(|t| t - traj.t_s[0]).unwrap_or(0.1);
    let stride = ((0.1 / dt).round() as usize).max(1);
    for (t, x) in traj.t_s.iter().zip(&traj.states).step_by(stride) {
        rec.set_duration_secs(FLIGHT_TIME, *t);
        rec.log(
            "/world/model",
            &rerun::Transform3D::from_translation_rotation(at(x), quaternion(x.phi_rad, x.theta_rad, x.psi_rad)),
        )
        .map_err(log_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_quaternion_matches_the_rotation_matrix() {
        // Body x axis rotated by psi = 90 deg points east; theta = 90 deg points down... up.
        let q = quaternion(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let [x, y, z, w] = [q.0[0], q.0[1], q.0[2], q.0[3]];
        assert!(
            (w - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6 && (z - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6
        );
        assert!(x.abs() < 1e-7 && y.abs() < 1e-7);
        // Unit norm for any angles.
        let q = quaternion(0.3, -0.2, 2.0);
        let n: f32 = q.0.iter().map(|c| c * c).sum();
        assert!((n - 1.0).abs() < 1e-6);
    }

    #[test]
    fn entity_parts_are_safe() {
        assert_eq!(part("tail_rotor.T4"), "tail_rotor.T4");
        assert_eq!(part("m01 60kt/step"), "m01_60kt_step");
    }
}

/// What a recording holds, read back with rerun's own decoder (for tests and
/// checks of the files the tool writes).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RrdContents {
    /// Application id of the recording's store(s).
    pub application_ids: std::collections::BTreeSet<String>,
    /// Position in the file of the blueprint's activation command, and of the
    /// recording's first message: a default blueprint is applied when the first
    /// comes first.
    pub activation_at: Option<usize>,
    pub first_recording_message_at: Option<usize>,
    /// Entity paths of the blueprint store (`view/<id>/VisibleTimeRanges`, ...).
    pub blueprint_entities: std::collections::BTreeSet<String>,
    /// By entity path: what was logged there.
    pub entities: std::collections::BTreeMap<String, EntityContents>,
}

/// One entity of a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EntityContents {
    pub timelines: std::collections::BTreeSet<String>,
    /// Rows logged (over all chunks).
    pub rows: usize,
    /// Logged statically (no timeline) at least once.
    pub is_static: bool,
    /// Component names seen (`Scalars:scalars`, `Transform3D:translation`, ...).
    pub components: std::collections::BTreeSet<String>,
    /// Scalars with their time: flight time in s, or the iteration number.
    pub scalars: Vec<(f64, f64)>,
}

/// Read an .rrd file back.
pub fn read_rrd(path: &Path) -> Result<RrdContents, ReviewError> {
    use rerun::external::re_log_encoding::DecoderApp;
    let file = std::fs::File::open(path).map_err(|e| rec_err(path, e))?;
    let mut out = RrdContents::default();
    let scalars_id = rerun::Scalars::descriptor_scalars().component;
    for (at, msg) in DecoderApp::decode_lazy(std::io::BufReader::new(file)).enumerate() {
        let msg = msg.map_err(|e| rec_err(path, e))?;
        if msg.store_id().is_recording() {
            out.first_recording_message_at.get_or_insert(at);
        }
        if matches!(msg, LogMsg::BlueprintActivationCommand(_)) {
            out.activation_at.get_or_insert(at);
        }
        let rerun::log::LogMsg::ArrowMsg(store, arrow) = &msg else { continue };
        if store.is_recording() {
            out.application_ids.insert(store.application_id().to_string());
        } else {
            let chunk = rerun::log::Chunk::from_arrow_msg(arrow).map_err(|e| rec_err(path, e))?;
            out.blueprint_entities.insert(chunk.entity_path().to_string());
            continue;
        }
        let chunk = rerun::log::Chunk::from_arrow_msg(arrow).map_err(|e| rec_err(path, e))?;
        let e = out.entities.entry(chunk.entity_path().to_string()).or_default();
        e.rows += chunk.num_rows();
        e.is_static |= chunk.is_static();
        for d in chunk.component_descriptors() {
            e.components.insert(d.component.to_string());
        }
        let mut time: Option<(Vec<i64>, f64)> = None;
        for (name, col) in chunk.timelines() {
            e.timelines.insert(name.to_string());
            let scale = if name.as_str() == FLIGHT_TIME { 1e-9 } else { 1.0 };
            if time.is_none() || name.as_str() == FLIGHT_TIME {
                time = Some((col.times_raw().to_vec(), scale));
            }
        }
        for (row, values) in chunk.iter_slices::<f64>(scalars_id).enumerate() {
            let t = time.as_ref().and_then(|(t, s)| t.get(row).map(|v| *v as f64 * s)).unwrap_or(f64::NAN);
            e.scalars.extend(values.iter().map(|v| (t, *v)));
        }
    }
    Ok(out)
}
