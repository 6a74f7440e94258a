//! A `freq` analysis's recording: Bode plots on a log-frequency timeline.

use rerun::RecordingStream;
use rerun::blueprint::{Blueprint, ContainerLike, Horizontal, Tabs, TextDocumentView, TimeSeriesView, Vertical};

use super::draw::{part, series_style};
use super::ids::{BASELINE_RGB, FITTED_RGB, MEASURED_RGB};
use super::layout::Layout;
use super::sink::log_err;
use crate::review::ReviewError;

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
