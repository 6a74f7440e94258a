//! A steady flight condition as a record shows it, which a model is trimmed
//! at.

use serde::Serialize;

/// Knots to feet per second (1 kt = 1852 m / 3600 s; the record's own
/// conversion, `crate::record::channels::FT_S_PER_KT`, is the same).
const FT_S_PER_KT: f64 = 1852.0 / 3600.0 / 0.3048;

/// A requested steady flight condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrimRequest {
    /// True airspeed, ft/s (0 = hover).
    pub airspeed_ft_s: f64,
    /// Rate of climb, ft/s (+ up).
    pub climb_rate_ft_s: f64,
    /// Sideslip angle, rad (+ wind from the right, v_B > 0); forward flight only.
    pub sideslip_rad: f64,
    /// Hub height above the ground plane for the ground effect; `None` = out of ground effect.
    pub hub_height_ft: Option<f64>,
    /// Altitude of the c.g. written into the trimmed state when out of ground effect, ft.
    pub altitude_ft: f64,
    /// Heading of the flight path, rad.
    pub track_rad: f64,
}

impl TrimRequest {
    /// Hover out of ground effect.
    pub fn hover() -> Self {
        Self {
            airspeed_ft_s: 0.0,
            climb_rate_ft_s: 0.0,
            sideslip_rad: 0.0,
            hub_height_ft: None,
            altitude_ft: 0.0,
            track_rad: 0.0,
        }
    }

    /// Level flight at a true airspeed, out of ground effect.
    pub fn level(airspeed_ft_s: f64) -> Self {
        Self { airspeed_ft_s, ..Self::hover() }
    }

    /// Describe the condition in words, for messages.
    pub fn describe(&self) -> String {
        let kt = self.airspeed_ft_s / FT_S_PER_KT;
        let mut s = if self.airspeed_ft_s < FORWARD_FLIGHT_FT_S { "hover".to_string() } else { format!("{kt:.1} kt") };
        if self.climb_rate_ft_s != 0.0 {
            s += &format!(", climb {:.0} ft/min", self.climb_rate_ft_s * 60.0);
        }
        if self.sideslip_rad != 0.0 {
            s += &format!(", sideslip {:.1} deg", self.sideslip_rad.to_degrees());
        }
        match self.hub_height_ft {
            Some(h) => s += &format!(", hub {h:.1} ft above ground"),
            None => s += ", out of ground effect",
        }
        s
    }
}

/// Below this airspeed the trim is a hover (no sideslip unknown).
pub const FORWARD_FLIGHT_FT_S: f64 = 0.5;
