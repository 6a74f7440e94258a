//! A trade-off front's recording (`reports/<run>/pareto.rrd`).

use rerun::RecordingStream;
use rerun::blueprint::{Blueprint, ContainerLike, Grid, Horizontal, TextDocumentView, TimeSeriesView};

use super::draw::series_style;
use super::ids::{BASELINE_RGB, FITTED_RGB};
use super::layout::Layout;
use super::sink::log_err;
use crate::review::ReviewError;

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
pub fn log_front(
    rec: &RecordingStream,
    front: &crate::study::pareto::Front,
    table_md: &str,
) -> Result<(), ReviewError> {
    rec.reset_time();
    series_style(rec, "/front/price/hover", "hover", BASELINE_RGB, 2.0)?;
    series_style(rec, &format!("/front/price/{}", front.forward_name), &front.forward_name, FITTED_RGB, 2.0)?;
    for (k, p) in front.points.iter().enumerate() {
        rec.set_time_sequence(FRONT_POINT, k as i64);
        // (a price a point cannot fly is not logged: the series has a gap there)
        if p.price_hover.is_finite() {
            rec.log("/front/price/hover", &rerun::Scalars::single(p.price_hover)).map_err(log_err)?;
        }
        if p.price_forward.is_finite() {
            rec.log(format!("/front/price/{}", front.forward_name), &rerun::Scalars::single(p.price_forward))
                .map_err(log_err)?;
        }
        for (name, v) in &p.coefficients {
            rec.log(format!("/front/coefficients/{name}"), &rerun::Scalars::single(*v)).map_err(log_err)?;
        }
    }
    rec.reset_time();
    rec.log_static("/front/summary", &rerun::TextDocument::from_markdown(table_md)).map_err(log_err)?;
    Ok(())
}
