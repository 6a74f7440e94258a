//! A record's (or a simulation's) recording: every channel, its maneuvers'
//! tabs, and a simulated trajectory in 3-D.

use rerun::RecordingStream;
use rerun::blueprint::{Blueprint, ContainerLike, Grid, Spatial3DView, Tabs, TimeSeriesView};

use super::draw::{log_body, quaternion, send_series, series_style};
use super::ids::{FITTED_RGB, FLIGHT_TIME, MEASURED_RGB};
use super::layout::{Layout, ManeuverPane, maneuver_tabs, panels};
use super::sink::log_err;
use crate::record::channels::Channel;
use crate::record::maneuver::{Maneuver, defining_output};
use crate::review::ReviewError;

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
    maneuvers: &[Maneuver],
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

/// A simulated trajectory of the UH-1H in 3-D: the model's path and
/// attitude, 10 Hz.
pub fn log_trajectory(rec: &RecordingStream, traj: &crate::dynamics::sim::Trajectory) -> Result<(), ReviewError> {
    let states: Vec<crate::state::State> = traj.states.iter().map(crate::tm73254::state_from).collect();
    let Some(first) = states.first().copied() else { return Ok(()) };
    rec.log_static("/world", &rerun::ViewCoordinates::FRD()).map_err(log_err)?;
    log_body(rec, "/world/model", FITTED_RGB)?;
    let at = |x: &crate::state::State| {
        [
            (x.x_north_ft - first.x_north_ft) as f32,
            (x.y_east_ft - first.y_east_ft) as f32,
            -(x.h_ft - first.h_ft) as f32,
        ]
    };
    let path: Vec<[f32; 3]> = states.iter().map(at).collect();
    rec.log_static(
        "/world/path",
        &rerun::LineStrips3D::new([path]).with_colors([rerun::Color::from_rgb(70, 150, 255)]),
    )
    .map_err(log_err)?;
    let dt = traj.t_s.get(1).map(|t| t - traj.t_s[0]).unwrap_or(0.1);
    let stride = ((0.1 / dt).round() as usize).max(1);
    for (t, x) in traj.t_s.iter().zip(&states).step_by(stride) {
        rec.set_duration_secs(FLIGHT_TIME, *t);
        rec.log(
            "/world/model",
            &rerun::Transform3D::from_translation_rotation(at(x), quaternion(x.phi_rad, x.theta_rad, x.psi_rad)),
        )
        .map_err(log_err)?;
    }
    Ok(())
}
