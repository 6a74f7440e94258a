//! FAA 14 CFR Part 60, Appendix C (helicopter FFS), Table C2A control-response
//! tolerances applied to step responses.
//!
//! | test | condition | channel | tolerance |
//! |---|---|---|---|
//! | 2.b.3.a | hover, longitudinal | pitch rate; pitch attitude change | ±10 % or ±2 °/s; ±10 % or ±1.5 ° |
//! | 2.b.3.b | hover, lateral | roll rate; roll attitude change | ±10 % or ±3 °/s; ±10 % or ±3 ° |
//! | 2.b.3.c | hover, directional | yaw rate; heading change | ±10 % or ±2 °/s; ±10 % or ±2 ° |
//! | 2.b.3.d | hover, vertical | normal acceleration | ±0.1 g |
//! | 2.c.1 | cruise, longitudinal | pitch rate; pitch attitude change | ±10 % or ±2 °/s; ±10 % or ±1.5 ° |
//! | 2.d.1.a | cruise, lateral | roll rate; roll attitude change | ±10 % or ±3 °/s; ±10 % or ±3 ° |
//! | 2.d.1.b | cruise, directional | yaw rate; heading change | ±10 % or ±2 °/s; ±10 % or ±2 ° |
//!
//! How the "X % or Y units" pairs combine is not verbatim in our sources; the
//! industry reading, whichever is larger, is used: at every sample of the
//! evaluation window (from the input onset, `PART60_WINDOW_S` long) the model's
//! change from its trim must lie within max(10 % of the flight's change from trim,
//! the absolute tolerance) of the flight's.  A check passes when every sample does.
//! Only step inputs are scored (the tests are step tests).

use serde::Serialize;

use crate::record::channels::Channel;
use crate::record::maneuver::{Maneuver, Shape};
use crate::state::Axis;

/// Evaluation window from the input onset, s ("short time" response).
pub const PART60_WINDOW_S: f64 = 3.0;

/// One Part 60 check of one channel of one maneuver.
#[derive(Debug, Clone, Serialize)]
pub struct Part60Check {
    pub test: &'static str,
    pub channel: Channel,
    pub what: &'static str,
    pub percent: f64,
    /// Absolute tolerance in model units.
    pub absolute: f64,
    pub window_s: f64,
    pub pass: bool,
    /// Largest |error| / tolerance over the window (< 1 passes).
    pub worst_ratio: f64,
    /// Time of the worst sample from the onset, s.
    pub worst_at_s: f64,
}

const DEG: f64 = std::f64::consts::PI / 180.0;
const G_FT_S2: f64 = 32.174;

/// The checks that apply to a maneuver: (test, channel, what, percent, absolute).
pub fn checks_for(m: &Maneuver) -> Vec<(&'static str, Channel, &'static str, f64, f64)> {
    if m.shape != Shape::Step {
        return Vec::new();
    }
    let hover = m.condition.is_hover();
    match (m.axis, hover) {
        (Axis::Longitudinal, true) => vec![
            ("2.b.3.a hover longitudinal", Channel::Q, "pitch rate", 10.0, 2.0 * DEG),
            ("2.b.3.a hover longitudinal", Channel::Theta, "pitch attitude change", 10.0, 1.5 * DEG),
        ],
        (Axis::Lateral, true) => vec![
            ("2.b.3.b hover lateral", Channel::P, "roll rate", 10.0, 3.0 * DEG),
            ("2.b.3.b hover lateral", Channel::Phi, "roll attitude change", 10.0, 3.0 * DEG),
        ],
        (Axis::Pedal, true) => vec![
            ("2.b.3.c hover directional", Channel::R, "yaw rate", 10.0, 2.0 * DEG),
            ("2.b.3.c hover directional", Channel::Psi, "heading change", 10.0, 2.0 * DEG),
        ],
        (Axis::Collective, true) => {
            vec![("2.b.3.d hover vertical", Channel::Az, "normal acceleration", 0.0, 0.1 * G_FT_S2)]
        }
        (Axis::Longitudinal, false) => vec![
            ("2.c.1 cruise longitudinal", Channel::Q, "pitch rate", 10.0, 2.0 * DEG),
            ("2.c.1 cruise longitudinal", Channel::Theta, "pitch attitude change", 10.0, 1.5 * DEG),
        ],
        (Axis::Lateral, false) => vec![
            ("2.d.1.a cruise lateral", Channel::P, "roll rate", 10.0, 3.0 * DEG),
            ("2.d.1.a cruise lateral", Channel::Phi, "roll attitude change", 10.0, 3.0 * DEG),
        ],
        (Axis::Pedal, false) => vec![
            ("2.d.1.b cruise directional", Channel::R, "yaw rate", 10.0, 2.0 * DEG),
            ("2.d.1.b cruise directional", Channel::Psi, "heading change", 10.0, 2.0 * DEG),
        ],
        (Axis::Collective, false) => Vec::new(),
    }
}

/// Score one channel: `z`, `y` over the maneuver's window (model units), their trim
/// values, the onset index and the sample step.
// Arguments: one pure check of two series against the Part 60 tolerance, its every input a number or a slice the caller holds.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    test: &'static str,
    channel: Channel,
    what: &'static str,
    percent: f64,
    absolute: f64,
    z: &[f64],
    y: &[f64],
    z_trim: f64,
    y_trim: f64,
    onset: usize,
    dt_s: f64,
) -> Part60Check {
    let n = ((PART60_WINDOW_S / dt_s).round() as usize).min(z.len().saturating_sub(onset));
    let mut worst: f64 = 0.0;
    let mut worst_at = 0.0;
    for k in onset..onset + n {
        let (dz, dy) = (z[k] - z_trim, y[k] - y_trim);
        if !(dz.is_finite() && dy.is_finite()) {
            continue;
        }
        let tol = (0.01 * percent * dz.abs()).max(absolute);
        let ratio = (dy - dz).abs() / tol;
        if ratio > worst {
            worst = ratio;
            worst_at = (k - onset) as f64 * dt_s;
        }
    }
    Part60Check {
        test,
        channel,
        what,
        percent,
        absolute,
        window_s: n as f64 * dt_s,
        pass: n > 0 && worst <= 1.0,
        worst_ratio: worst,
        worst_at_s: worst_at,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_is_the_larger_of_percent_and_absolute() {
        let z: Vec<f64> = (0..400).map(|k| if k >= 100 { 0.2 } else { 0.0 }).collect();
        // 5 % off a 0.2 rad/s step: inside 10 %.
        let y: Vec<f64> = z.iter().map(|v| v * 1.05).collect();
        let c = evaluate("t", Channel::Q, "pitch rate", 10.0, 2.0 * DEG, &z, &y, 0.0, 0.0, 100, 0.01);
        assert!(c.pass, "{c:?}");
        // 20 % off: outside both 10 % (0.02) and 2 deg/s (0.035).
        let y: Vec<f64> = z.iter().map(|v| v * 1.2).collect();
        let c = evaluate("t", Channel::Q, "pitch rate", 10.0, 2.0 * DEG, &z, &y, 0.0, 0.0, 100, 0.01);
        assert!(!c.pass && (c.worst_ratio - 0.04 / (2.0 * DEG)).abs() < 1e-9);
    }
}
