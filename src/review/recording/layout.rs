//! A recording's default layout: its blueprint, the properties of its views the
//! blueprint builder does not set, and the tabs of maneuvers that several
//! products share.

use rerun::blueprint::{Blueprint, BlueprintActivation, ContainerLike, Grid, Spatial3DView, TimeSeriesView, Vertical};
use rerun::log::LogMsg;
use rerun::{RecordingStreamBuilder, StoreKind};

use super::ids::{APP_ID, FLIGHT_TIME};
use crate::record::channels::Channel;
use crate::record::maneuver::{Condition, Maneuver};

/// A recording's default layout: its blueprint, and the properties of some of
/// its views that the blueprint builder does not set (the flight-time window a
/// view is zoomed to, a hidden legend, the 3-D eye).
pub struct Layout {
    pub blueprint: Blueprint,
    /// (the view's blueprint path, the property's archetype name, its value).
    pub(super) properties: Vec<(rerun::EntityPath, &'static str, Box<dyn rerun::AsComponents>)>,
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
    pub(super) fn following(&mut self, view: Spatial3DView) -> ContainerLike {
        let view: ContainerLike = view.into();
        let eye = view_properties::EyeControls3D::new().with_tracking_entity("/world/model");
        self.set(&view, "EyeControls3D", eye);
        view
    }
}

pub(super) fn panels(blueprint: Blueprint) -> Blueprint {
    blueprint.with_time_panel(rerun::blueprint::TimePanel::new().with_timeline(FLIGHT_TIME)).with_selection_panel(
        rerun::blueprint::SelectionPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
    )
}

/// One maneuver as a tab of a layout shows it.
pub(super) struct ManeuverPane {
    pub(super) title: String,
    pub(super) condition: Condition,
    /// Origins of the output and the input views.
    pub(super) output_origin: String,
    pub(super) input_origin: String,
    pub(super) output: Channel,
    pub(super) input: Channel,
    pub(super) t0_s: f64,
    pub(super) t1_s: f64,
}

impl ManeuverPane {
    pub(super) fn new(
        m: &Maneuver,
        output: Channel,
        output_origin: String,
        input_origin: String,
        t0_s: f64,
        t1_s: f64,
    ) -> Self {
        // The tab names the condition: the view's title need not.
        let title = m.name.replace(&format!("-{}-", m.condition), "-");
        let input = Channel::of_axis(m.axis);
        Self { title, condition: m.condition, output_origin, input_origin, output, input, t0_s, t1_s }
    }
}

/// One tab per condition: each maneuver's defining output over its input, both
/// zoomed to its window.
pub(super) fn maneuver_tabs(layout: &mut Layout, panes: &[ManeuverPane]) -> Vec<ContainerLike> {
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
