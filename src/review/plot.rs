//! SVG plots of a fit (plotters, SVG backend: no fonts or system libraries).
//!
//! One figure per maneuver: the pilot's four inputs as changes from the trim
//! before the maneuver (the one that defines it drawn heavy, so that off-axis
//! inputs show), then every output channel, each panel with the measured record (gray), the baseline model
//! (orange, dashed) and the fitted model (blue), against time from the input's
//! onset.  Lines are thinned to at most [`MAX_POINTS`] points per series, which
//! is below what the figure resolves.

use plotters::prelude::*;

use super::ReviewError;
use crate::fit::result::ManeuverResult;
use crate::record::channels::Channel;

/// Points per series at most.
pub const MAX_POINTS: usize = 400;
/// Width of a maneuver figure, px; each row of panels is [`ROW_PX`] high.
pub const WIDTH_PX: u32 = 1100;
pub const ROW_PX: u32 = 210;

const MEASURED: RGBColor = RGBColor(110, 110, 110);
const BASELINE: RGBColor = RGBColor(230, 120, 20);
const FITTED: RGBColor = RGBColor(25, 100, 220);

/// One line of a panel.
struct Line {
    points: Vec<(f64, f64)>,
    color: RGBColor,
    dashed: bool,
    width: u32,
    label: Option<&'static str>,
}

impl Line {
    fn new(points: Vec<(f64, f64)>, color: RGBColor, dashed: bool) -> Self {
        Self { points, color, dashed, width: if dashed { 1 } else { 2 }, label: None }
    }
}

/// Colors of the four controls in the input panel.
const CONTROL_COLORS: [RGBColor; 4] =
    [RGBColor(120, 60, 160), RGBColor(20, 20, 20), RGBColor(0, 140, 140), RGBColor(150, 90, 40)];
const CONTROL_NAMES: [&str; 4] = ["collective", "longitudinal", "lateral", "pedal"];

/// Thin `(t, v)` to about `MAX_POINTS`, dropping non-finite values.
fn thin(t: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    let step = t.len().div_ceil(MAX_POINTS).max(1);
    t.iter().zip(v).step_by(step).filter(|(_, v)| v.is_finite()).map(|(t, v)| (*t, *v)).collect()
}

fn range(series: &[&[(f64, f64)]]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(_, v) in s.iter() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6 * hi.abs().max(1.0)).max(1e-9);
    (lo - pad, hi + pad)
}

/// The figure of one maneuver (`outputs` in the fit's order), as SVG text.
/// `filtered`: the model traces are a filter-error fit's one-step predictions.
pub fn maneuver_svg(m: &ManeuverResult, outputs: &[Channel], filtered: bool) -> Result<String, ReviewError> {
    maneuver_svg_as(m, outputs, filtered, ["baseline", "fitted"])
}

/// [`maneuver_svg`] with the model traces named `names` (the start's, the
/// end's: "baseline" and "fitted" for a fit).
pub fn maneuver_svg_as(
    m: &ManeuverResult,
    outputs: &[Channel],
    filtered: bool,
    names: [&str; 2],
) -> Result<String, ReviewError> {
    let err = |e: &dyn std::fmt::Display| ReviewError::Plot { path: m.maneuver.name.clone(), detail: e.to_string() };
    let tr = &m.trace;
    let t: Vec<f64> = tr.t_s.iter().map(|t| t - m.maneuver.start_s).collect();
    let k_control = m.maneuver.axis.index();
    // Changes from the mean over the window's part before the onset.
    let pre = t.iter().take_while(|x| **x < 0.0).count().max(1).min(tr.inputs.len().max(1));
    let inputs: Vec<Vec<f64>> = (0..tr.inputs.width())
        .map(|k| {
            let trim = tr.inputs.iter().take(pre).map(|u| u[k]).sum::<f64>() / pre as f64;
            tr.inputs.iter().map(|u| u[k] - trim).collect()
        })
        .collect();
    let panels = 1 + outputs.len();
    let cols = 2usize;
    let rows = panels.div_ceil(cols);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH_PX, 40 + rows as u32 * ROW_PX)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let title = format!(
            "{}: {} {} {}; measured (gray), {} (orange, dashed), {} (blue){} against time from the input (s)",
            m.maneuver.name,
            m.maneuver.axis.name(),
            m.maneuver.shape.name(),
            if m.maneuver.condition.is_hover() {
                "in hover".to_string()
            } else {
                format!("at {:.1} kt", m.maneuver.airspeed_ft_s / crate::record::channels::FT_S_PER_KT)
            },
            names[0],
            names[1],
            if filtered { ", the model filtered (one-step predictions)" } else { "" },
        );
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(title, (12, 12), ("sans-serif", 17).into_font())).map_err(|e| err(&e))?;
        let areas = body.split_evenly((rows, cols));
        for (i, area) in areas.iter().enumerate().take(panels) {
            let (label, series): (&str, Vec<Line>) = if i == 0 {
                // (the UH-1H's four controls by their axes; a model's other
                // inputs by their channels)
                let lines = tr
                    .input_channels
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k < inputs.len())
                    .map(|(k, c)| {
                        let axis = c.control_axis().map(|a| a.index());
                        Line {
                            points: thin(&t, &inputs[k]),
                            color: CONTROL_COLORS[axis.unwrap_or(k) % CONTROL_COLORS.len()],
                            dashed: false,
                            width: if axis == Some(k_control) { 3 } else { 1 },
                            label: Some(axis.map_or(c.name(), |a| CONTROL_NAMES[a])),
                        }
                    })
                    .collect();
                let unit = if tr.input_channels.iter().all(|c| c.is_control()) {
                    "pilot inputs, change from trim (in)"
                } else {
                    "inputs, change from trim (their units)"
                };
                (unit, lines)
            } else {
                let (oi, c) = (i - 1, outputs[i - 1]);
                let show = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| c.display_of_model(*x)).collect() };
                (
                    c.label(),
                    vec![
                        Line::new(thin(&t, &show(&tr.measured[oi])), MEASURED, false),
                        Line::new(thin(&t, &show(&tr.start[oi])), BASELINE, true),
                        Line::new(thin(&t, &show(&tr.fitted[oi])), FITTED, false),
                    ],
                )
            };
            let refs: Vec<&[(f64, f64)]> = series.iter().map(|l| l.points.as_slice()).collect();
            let (y0, y1) = range(&refs);
            let (x0, x1) = (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0).max(1e-3));
            let mut chart = ChartBuilder::on(area)
                .caption(label, ("sans-serif", 14))
                .margin(6)
                .x_label_area_size(22)
                .y_label_area_size(52)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .light_line_style(RGBColor(246, 246, 246))
                .bold_line_style(RGBColor(222, 222, 222))
                .label_style(("sans-serif", 11))
                .x_labels(8)
                .y_labels(5)
                .draw()
                .map_err(|e| err(&e))?;
            let labelled = series.iter().any(|l| l.label.is_some());
            for l in series {
                let style = ShapeStyle { color: l.color.to_rgba(), filled: false, stroke_width: l.width };
                if l.dashed {
                    chart.draw_series(DashedLineSeries::new(l.points, 6, 4, style)).map_err(|e| err(&e))?;
                } else {
                    let drawn = chart.draw_series(LineSeries::new(l.points, style)).map_err(|e| err(&e))?;
                    if let Some(name) = l.label {
                        let color = l.color;
                        drawn.label(name).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 16, y)], ShapeStyle::from(color).stroke_width(2))
                        });
                    }
                }
            }
            if labelled {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font(("sans-serif", 10))
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(200, 200, 200))
                    .draw()
                    .map_err(|e| err(&e))?;
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// A data compatibility correction's figure: the output it shows in, measured
/// (gray), reconstructed without the correction (orange, dashed) and with it
/// (blue), against time from the segment's start.
pub fn compat_svg(t: &crate::compat::Trace) -> Result<String, ReviewError> {
    let name = t.correction.describe();
    let err = |e: &dyn std::fmt::Display| ReviewError::Plot { path: format!("compat {name}"), detail: e.to_string() };
    let t0 = t.t_s.first().copied().unwrap_or(0.0);
    let x: Vec<f64> = t.t_s.iter().map(|v| v - t0).collect();
    let c = t.shown;
    let show = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| c.display_of_model(*x)).collect() };
    let measured = show(&t.measured);
    let lines = [
        Line::new(thin(&x, &measured), MEASURED, false),
        Line::new(thin(&x, &show(&t.uncorrected)), BASELINE, true),
        Line::new(thin(&x, &show(&t.corrected)), FITTED, false),
    ];
    let refs: Vec<&[(f64, f64)]> = lines.iter().map(|l| l.points.as_slice()).collect();
    let (y0, y1) = range(&refs);
    let (x0, x1) = (0.0, x.last().copied().unwrap_or(1.0).max(1e-3));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH_PX, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "{name}: {} measured (gray), reconstructed from the record as recorded (orange, dashed) and corrected (blue)",
                    c.label()
                ),
                ("sans-serif", 15),
            )
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("time from the segment's start (s)")
            .y_desc(c.label())
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(222, 222, 222))
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(|e| err(&e))?;
        for l in lines {
            let style = ShapeStyle { color: l.color.to_rgba(), filled: false, stroke_width: l.width };
            if l.dashed {
                chart.draw_series(DashedLineSeries::new(l.points, 6, 4, style)).map_err(|e| err(&e))?;
            } else {
                chart.draw_series(LineSeries::new(l.points, style)).map_err(|e| err(&e))?;
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// The trade-off front as SVG: each point's hover price against its forward
/// price (1 = that condition fitted alone), weighted-sum points joined in order,
/// ε-constraint points hollow, the knee ringed, each labelled by its hover weight.
pub fn front_svg(front: &crate::study::pareto::Front) -> Result<String, ReviewError> {
    let err = |e: &dyn std::fmt::Display| ReviewError::Plot { path: "pareto front".into(), detail: e.to_string() };
    // (a point that cannot fly a condition has no place on the plane)
    let flown = |p: &&crate::study::pareto::ParetoPoint| p.price_hover.is_finite() && p.price_forward.is_finite();
    let pts: Vec<(f64, f64)> = front.points.iter().filter(flown).map(|p| (p.price_hover, p.price_forward)).collect();
    let xs: Vec<(f64, f64)> = pts.iter().map(|p| (0.0, p.0)).chain([(0.0, 1.0)]).collect();
    let ys: Vec<(f64, f64)> = pts.iter().map(|p| (0.0, p.1)).chain([(0.0, 1.0)]).collect();
    let (x0, x1) = range(&[&xs]);
    let (y0, y1) = range(&[&ys]);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("price of one model, hover against {} (1 = the condition fitted alone)", front.forward_name),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("hover price")
            .y_desc(format!("{} price", front.forward_name))
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(222, 222, 222))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| err(&e))?;
        let swept: Vec<(f64, f64)> = front
            .points
            .iter()
            .filter(flown)
            .filter(|p| p.epsilon.is_none())
            .map(|p| (p.price_hover, p.price_forward))
            .collect();
        chart
            .draw_series(LineSeries::new(swept.clone(), ShapeStyle::from(FITTED).stroke_width(2)))
            .map_err(|e| err(&e))?;
        chart.draw_series(swept.iter().map(|&p| Circle::new(p, 4, FITTED.filled()))).map_err(|e| err(&e))?;
        chart
            .draw_series(
                front.points.iter().filter(|p| p.epsilon.is_some()).map(|p| {
                    Circle::new((p.price_hover, p.price_forward), 5, ShapeStyle::from(BASELINE).stroke_width(2))
                }),
            )
            .map_err(|e| err(&e))?;
        if let Some(k) = front.points.get(front.knee).filter(flown) {
            chart
                .draw_series([Circle::new(
                    (k.price_hover, k.price_forward),
                    9,
                    ShapeStyle::from(BLACK).stroke_width(1),
                )])
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series([Cross::new((1.0, 1.0), 6, ShapeStyle::from(MEASURED).stroke_width(2))])
            .map_err(|e| err(&e))?;
        // The points that cannot fly a condition, named where the plot has room.
        let unflown: Vec<String> = front
            .points
            .iter()
            .filter_map(|p| {
                p.unflown_condition(&front.forward_name)
                    .map(|c| format!("w={:.2}: cannot fly the {c} maneuvers (not drawn)", p.weight_hover))
            })
            .collect();
        for (i, t) in unflown.iter().enumerate() {
            let y = y1 - (y1 - y0) * (0.03 + 0.04 * i as f64);
            chart
                .draw_series([Text::new(t.clone(), (x1 - (x1 - x0) * 0.55, y), ("sans-serif", 12).into_font())])
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series(front.points.iter().filter(flown).filter(|p| p.epsilon.is_none()).map(|p| {
                Text::new(
                    format!("w={:.2}", p.weight_hover),
                    (p.price_hover, p.price_forward),
                    ("sans-serif", 11).into_font(),
                )
            }))
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// The Bode plot of one response pair as SVG: magnitude, phase and coherence
/// against frequency (log scale, Hz): the flight (gray), the linearised model
/// (blue), the model flown through the sweep (orange, dashed); the coherent band
/// the cost is taken over shaded, the coherence floor 0.6 drawn; in the
/// magnitude and phase panels, a strip along the top marks the frequencies
/// whose estimate is flagged (amber: the swept control moves with another
/// control that moved) and a strip along the bottom those beyond the model's
/// linear range at the sweep's amplitude (red: flown and linearised model
/// apart by more than 1.5 dB or 10°).  With the
/// `start` set's pair (a frequency-domain fit's report), the models drawn are
/// both sets flown: the start (orange, dashed) and the fitted (blue).
pub fn bode_svg(
    p: &crate::freq::analysis::Pair,
    start: Option<&crate::freq::analysis::Pair>,
) -> Result<String, ReviewError> {
    let name = format!("{} {}/{}", p.maneuver, p.output.name(), p.input.name());
    let err = |e: &dyn std::fmt::Display| ReviewError::Plot { path: name.clone(), detail: e.to_string() };
    let lf: Vec<f64> = p.f_hz.iter().map(|f| f.log10()).collect();
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        lf.iter().zip(v).filter(|(_, v)| v.is_finite()).map(|(f, v)| (*f, *v)).collect()
    };
    let (x0, x1) = (lf.first().copied().unwrap_or(-1.0), lf.last().copied().unwrap_or(0.5));
    let band = crate::freq::metrics::coherent_band(&p.coherence).map(|(a, b)| (lf[a], lf[b]));
    // Each marked grid frequency as a strip reaching half-way to its
    // neighbours (in log frequency).
    let strips = |marks: &[bool]| -> Vec<(f64, f64)> {
        (0..lf.len())
            .filter(|&i| marks.get(i).copied().unwrap_or(false))
            .map(|i| {
                let lo = if i > 0 { 0.5 * (lf[i - 1] + lf[i]) } else { lf[i] };
                let hi = if i + 1 < lf.len() { 0.5 * (lf[i] + lf[i + 1]) } else { lf[i] };
                (lo, hi)
            })
            .collect()
    };
    let (flagged, nonlinear) = (strips(&p.flagged), strips(&p.nonlinear));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 40 + 3 * 230)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let title = match start {
            None => format!(
                "{}: {} / {}{}\nflight (gray), model linearised (blue), model flown (orange, dashed); flagged \
                 (amber), nonlinear (red)",
                p.maneuver,
                p.output.short_label(),
                p.input.short_label(),
                match p.cost_j {
                    Some(c) => format!(", J = {:.0}", c.j),
                    None => String::new(),
                }
            ),
            Some(s) => format!(
                "{}: {} / {}{}\nflight (gray), start (orange, dashed), fitted (blue), both flown; flagged (amber), \
                 nonlinear (red)",
                p.maneuver,
                p.output.short_label(),
                p.input.short_label(),
                match (s.cost_j_flown, p.cost_j_flown) {
                    (Some(a), Some(b)) => format!(", J {:.0} -> {:.0}", a.j, b.j),
                    _ => String::new(),
                }
            ),
        };
        // (model, second model) per panel: linearised and flown of one set, or
        // the start and the fitted set, both flown.
        let (m_db, m_deg, o_db, o_deg, o_coh) = match start {
            None => (&p.model_mag_db, &p.model_phase_deg, &p.flown_mag_db, &p.flown_phase_deg, &p.flown_coherence),
            Some(s) => (&p.flown_mag_db, &p.flown_phase_deg, &s.flown_mag_db, &s.flown_phase_deg, &s.flown_coherence),
        };
        let (top, body) = root.split_vertically(40);
        for (line, text) in title.lines().enumerate() {
            let size = if line == 0 { 14 } else { 12 };
            top.draw(&Text::new(text.to_string(), (12, 6 + 17 * line as i32), ("sans-serif", size).into_font()))
                .map_err(|e| err(&e))?;
        }
        let areas = body.split_evenly((3, 1));
        let panels: [(String, Vec<Line>); 3] = [
            (
                format!("magnitude (dB of {} per in)", p.output.short_label()),
                vec![
                    Line::new(pts(&p.mag_db), MEASURED, false),
                    Line::new(pts(m_db), FITTED, false),
                    Line::new(pts(o_db), BASELINE, true),
                ],
            ),
            (
                "phase (deg)".to_string(),
                vec![
                    Line::new(pts(&p.phase_deg), MEASURED, false),
                    Line::new(pts(m_deg), FITTED, false),
                    Line::new(pts(o_deg), BASELINE, true),
                ],
            ),
            (
                "coherence".to_string(),
                vec![
                    Line::new(pts(&p.coherence), MEASURED, false),
                    Line::new(pts(o_coh), BASELINE, true),
                    Line::new(
                        vec![(x0, crate::freq::metrics::COHERENT), (x1, crate::freq::metrics::COHERENT)],
                        BLACK,
                        true,
                    ),
                ],
            ),
        ];
        for (k, (area, (label, series))) in areas.iter().zip(panels).enumerate() {
            let refs: Vec<&[(f64, f64)]> = series.iter().map(|l| l.points.as_slice()).collect();
            let (y0, y1) = if k == 2 { (0.0, 1.02) } else { range(&refs) };
            let mut chart = ChartBuilder::on(area)
                .caption(label, ("sans-serif", 13))
                .margin(6)
                .x_label_area_size(38)
                .y_label_area_size(52)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .light_line_style(RGBColor(246, 246, 246))
                .bold_line_style(RGBColor(222, 222, 222))
                .label_style(("sans-serif", 11))
                .x_desc("frequency (Hz)")
                .x_label_formatter(&|v| {
                    let f = 10f64.powf(*v);
                    if f < 1.0 { format!("{f:.2}") } else { format!("{f:.1}") }
                })
                .x_labels(8)
                .y_labels(5)
                .draw()
                .map_err(|e| err(&e))?;
            if let Some((a, b)) = band {
                chart
                    .draw_series([Rectangle::new([(a, y0), (b, y1)], RGBColor(25, 100, 220).mix(0.06).filled())])
                    .map_err(|e| err(&e))?;
            }
            if k < 2 {
                let h = 0.04 * (y1 - y0);
                let marks = flagged
                    .iter()
                    .map(|&(a, b)| Rectangle::new([(a, y1 - h), (b, y1)], RGBColor(230, 160, 0).mix(0.75).filled()))
                    .chain(nonlinear.iter().map(|&(a, b)| {
                        Rectangle::new([(a, y0), (b, y0 + h)], RGBColor(210, 40, 40).mix(0.65).filled())
                    }));
                chart.draw_series(marks).map_err(|e| err(&e))?;
            }
            for l in series {
                let style = ShapeStyle { color: l.color.to_rgba(), filled: false, stroke_width: l.width };
                if l.dashed {
                    chart.draw_series(DashedLineSeries::new(l.points, 6, 4, style)).map_err(|e| err(&e))?;
                } else {
                    chart.draw_series(LineSeries::new(l.points, style)).map_err(|e| err(&e))?;
                }
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_ends_and_drops_nan() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64).collect();
        let mut v = t.clone();
        v[4] = f64::NAN;
        let p = thin(&t, &v);
        assert!(p.len() <= MAX_POINTS && p.len() > MAX_POINTS / 2);
        assert_eq!(p[0], (0.0, 0.0));
        assert!(p.iter().all(|(_, v)| v.is_finite()));
    }

    #[test]
    fn ranges_are_padded_and_never_empty() {
        let (lo, hi) = range(&[&[(0.0, 1.0), (1.0, 1.0)]]);
        assert!(lo < 1.0 && hi > 1.0);
        assert_eq!(range(&[&[]]), (-1.0, 1.0));
    }
}
