//! The flight-record channels (`../shared/flight-record.md`): names, units, MCAP
//! topics, and the one conversion between the record's SI units and the model's
//! English units.
//!
//! Inside the tool everything is in the model's units (ft, s, lb, slug, rad);
//! records are read and written in the channels' units (m, m/s, m/s², rad, in).
//! This module is the only place that knows both.

use serde::{Deserialize, Serialize};

use crate::state::Axis;

/// Feet to metres (exact).
pub const M_PER_FT: f64 = 0.3048;
/// Knots to feet per second (1 kt = 1852 m / 3600 s).
pub const FT_S_PER_KT: f64 = 1852.0 / 3600.0 / M_PER_FT;
/// Standard gravity, m/s² (for records given in g).
pub const G0_M_S2: f64 = 9.80665;

/// A canonical channel of a flight record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Channel {
    #[serde(rename = "collective_in")]
    CollectiveIn,
    #[serde(rename = "long_cyclic_in")]
    LongCyclicIn,
    #[serde(rename = "lat_cyclic_in")]
    LatCyclicIn,
    #[serde(rename = "pedal_in")]
    PedalIn,
    #[serde(rename = "p_rad_s")]
    P,
    #[serde(rename = "q_rad_s")]
    Q,
    #[serde(rename = "r_rad_s")]
    R,
    #[serde(rename = "phi_rad")]
    Phi,
    #[serde(rename = "theta_rad")]
    Theta,
    #[serde(rename = "psi_rad")]
    Psi,
    #[serde(rename = "ax_m_s2")]
    Ax,
    #[serde(rename = "ay_m_s2")]
    Ay,
    #[serde(rename = "az_m_s2")]
    Az,
    #[serde(rename = "airspeed_m_s")]
    Airspeed,
    #[serde(rename = "altitude_m")]
    Altitude,
    #[serde(rename = "climb_rate_m_s")]
    ClimbRate,
    #[serde(rename = "u_m_s")]
    U,
    #[serde(rename = "v_m_s")]
    V,
    #[serde(rename = "w_m_s")]
    W,
}

/// Number of output (non-control) channels.
pub const N_OUTPUTS: usize = 15;

impl Channel {
    /// Every channel, controls first, in the CSV column order the tool writes.
    pub const ALL: [Channel; 19] = [
        Channel::CollectiveIn,
        Channel::LongCyclicIn,
        Channel::LatCyclicIn,
        Channel::PedalIn,
        Channel::P,
        Channel::Q,
        Channel::R,
        Channel::Phi,
        Channel::Theta,
        Channel::Psi,
        Channel::Ax,
        Channel::Ay,
        Channel::Az,
        Channel::Airspeed,
        Channel::Altitude,
        Channel::ClimbRate,
        Channel::U,
        Channel::V,
        Channel::W,
    ];

    /// The four controls.
    pub const CONTROLS: [Channel; 4] =
        [Channel::CollectiveIn, Channel::LongCyclicIn, Channel::LatCyclicIn, Channel::PedalIn];

    /// The outputs a model produces, in [`Outputs`] order.
    pub const OUTPUTS: [Channel; N_OUTPUTS] = [
        Channel::P,
        Channel::Q,
        Channel::R,
        Channel::Phi,
        Channel::Theta,
        Channel::Psi,
        Channel::Ax,
        Channel::Ay,
        Channel::Az,
        Channel::Airspeed,
        Channel::Altitude,
        Channel::ClimbRate,
        Channel::U,
        Channel::V,
        Channel::W,
    ];

    /// Channel name, which carries its unit.
    pub fn name(self) -> &'static str {
        match self {
            Channel::CollectiveIn => "collective_in",
            Channel::LongCyclicIn => "long_cyclic_in",
            Channel::LatCyclicIn => "lat_cyclic_in",
            Channel::PedalIn => "pedal_in",
            Channel::P => "p_rad_s",
            Channel::Q => "q_rad_s",
            Channel::R => "r_rad_s",
            Channel::Phi => "phi_rad",
            Channel::Theta => "theta_rad",
            Channel::Psi => "psi_rad",
            Channel::Ax => "ax_m_s2",
            Channel::Ay => "ay_m_s2",
            Channel::Az => "az_m_s2",
            Channel::Airspeed => "airspeed_m_s",
            Channel::Altitude => "altitude_m",
            Channel::ClimbRate => "climb_rate_m_s",
            Channel::U => "u_m_s",
            Channel::V => "v_m_s",
            Channel::W => "w_m_s",
        }
    }

    /// Parse a channel from its name.
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The record's unit.
    pub fn unit(self) -> &'static str {
        match self {
            Channel::CollectiveIn | Channel::LongCyclicIn | Channel::LatCyclicIn | Channel::PedalIn => "in",
            Channel::P | Channel::Q | Channel::R => "rad/s",
            Channel::Phi | Channel::Theta | Channel::Psi => "rad",
            Channel::Ax | Channel::Ay | Channel::Az => "m/s^2",
            Channel::Airspeed | Channel::ClimbRate | Channel::U | Channel::V | Channel::W => "m/s",
            Channel::Altitude => "m",
        }
    }

    /// The MCAP topic (channel group) of the convention.
    pub fn topic(self) -> &'static str {
        match self {
            Channel::CollectiveIn | Channel::LongCyclicIn | Channel::LatCyclicIn | Channel::PedalIn => "/controls",
            Channel::P | Channel::Q | Channel::R => "/rates",
            Channel::Phi | Channel::Theta | Channel::Psi => "/attitude",
            Channel::Ax | Channel::Ay | Channel::Az => "/accelerations",
            Channel::Airspeed | Channel::Altitude | Channel::ClimbRate => "/air_data",
            Channel::U | Channel::V | Channel::W => "/velocity",
        }
    }

    /// The groups (topics) of the convention, in order.
    pub const TOPICS: [&'static str; 6] =
        ["/controls", "/rates", "/attitude", "/accelerations", "/air_data", "/velocity"];

    /// Record unit per model unit: record value = model value × this.
    pub fn record_per_model(self) -> f64 {
        match self {
            Channel::Ax
            | Channel::Ay
            | Channel::Az
            | Channel::Airspeed
            | Channel::Altitude
            | Channel::ClimbRate
            | Channel::U
            | Channel::V
            | Channel::W => M_PER_FT,
            _ => 1.0,
        }
    }

    /// The model's unit of this channel.
    pub fn model_unit(self) -> &'static str {
        match self {
            Channel::Ax | Channel::Ay | Channel::Az => "ft/s^2",
            Channel::Airspeed | Channel::ClimbRate | Channel::U | Channel::V | Channel::W => "ft/s",
            Channel::Altitude => "ft",
            other => other.unit(),
        }
    }

    /// True for the four pilot controls.
    pub fn is_control(self) -> bool {
        Channel::CONTROLS.contains(&self)
    }

    /// The control axis of a control channel.
    pub fn control_axis(self) -> Option<Axis> {
        match self {
            Channel::CollectiveIn => Some(Axis::Collective),
            Channel::LongCyclicIn => Some(Axis::Longitudinal),
            Channel::LatCyclicIn => Some(Axis::Lateral),
            Channel::PedalIn => Some(Axis::Pedal),
            _ => None,
        }
    }

    /// The channel of a control axis.
    pub fn of_axis(axis: Axis) -> Channel {
        match axis {
            Axis::Collective => Channel::CollectiveIn,
            Axis::Longitudinal => Channel::LongCyclicIn,
            Axis::Lateral => Channel::LatCyclicIn,
            Axis::Pedal => Channel::PedalIn,
        }
    }

    /// Index in [`Channel::OUTPUTS`], for output channels.
    pub fn output_index(self) -> Option<usize> {
        Channel::OUTPUTS.iter().position(|&c| c == self)
    }

    /// True for angles that wrap (heading).
    pub fn wraps(self) -> bool {
        self == Channel::Psi
    }

    /// A readable label with the unit engineers plot in.
    pub fn label(self) -> &'static str {
        match self {
            Channel::CollectiveIn => "collective (in)",
            Channel::LongCyclicIn => "longitudinal cyclic (in)",
            Channel::LatCyclicIn => "lateral cyclic (in)",
            Channel::PedalIn => "pedal (in)",
            Channel::P => "roll rate p (deg/s)",
            Channel::Q => "pitch rate q (deg/s)",
            Channel::R => "yaw rate r (deg/s)",
            Channel::Phi => "roll attitude phi (deg)",
            Channel::Theta => "pitch attitude theta (deg)",
            Channel::Psi => "heading psi (deg)",
            Channel::Ax => "specific force ax (m/s^2)",
            Channel::Ay => "specific force ay (m/s^2)",
            Channel::Az => "specific force az (m/s^2)",
            Channel::Airspeed => "airspeed (kt)",
            Channel::Altitude => "altitude (ft)",
            Channel::ClimbRate => "climb rate (ft/min)",
            Channel::U => "u (ft/s)",
            Channel::V => "v (ft/s)",
            Channel::W => "w (ft/s)",
        }
    }

    /// The label in few characters: symbol and display unit (`q deg/s`).
    pub fn short_label(self) -> &'static str {
        match self {
            Channel::CollectiveIn => "collective in",
            Channel::LongCyclicIn => "long. cyclic in",
            Channel::LatCyclicIn => "lat. cyclic in",
            Channel::PedalIn => "pedal in",
            Channel::P => "p deg/s",
            Channel::Q => "q deg/s",
            Channel::R => "r deg/s",
            Channel::Phi => "phi deg",
            Channel::Theta => "theta deg",
            Channel::Psi => "psi deg",
            Channel::Ax => "ax m/s^2",
            Channel::Ay => "ay m/s^2",
            Channel::Az => "az m/s^2",
            Channel::Airspeed => "airspeed kt",
            Channel::Altitude => "altitude ft",
            Channel::ClimbRate => "climb ft/min",
            Channel::U => "u ft/s",
            Channel::V => "v ft/s",
            Channel::W => "w ft/s",
        }
    }

    /// A model-unit value of this channel in its display unit ([`Channel::label`]).
    pub fn display_of_model(self, model_value: f64) -> f64 {
        model_value * self.record_per_model() * self.display_per_record()
    }

    /// A record-unit value of this channel in its display unit.
    pub fn display_of_record(self, record_value: f64) -> f64 {
        record_value * self.display_per_record()
    }

    /// Factor from the record unit to the display unit of [`Channel::label`].
    pub fn display_per_record(self) -> f64 {
        match self {
            Channel::P | Channel::Q | Channel::R | Channel::Phi | Channel::Theta | Channel::Psi => {
                180.0 / std::f64::consts::PI
            }
            Channel::Airspeed => 3600.0 / 1852.0,
            Channel::Altitude | Channel::U | Channel::V | Channel::W => 1.0 / M_PER_FT,
            Channel::ClimbRate => 60.0 / M_PER_FT,
            _ => 1.0,
        }
    }
}

impl std::fmt::Display for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One sample of every output channel, in the model's units, [`Channel::OUTPUTS`] order.
pub type Outputs = [f64; N_OUTPUTS];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_units_are_in_names() {
        for c in Channel::ALL {
            assert_eq!(Channel::from_name(c.name()), Some(c));
            let suffix = c.unit().replace("/", "_").replace("^2", "2");
            assert!(c.name().ends_with(&suffix), "{} / {}", c.name(), c.unit());
        }
        assert_eq!(Channel::OUTPUTS.len() + Channel::CONTROLS.len(), Channel::ALL.len());
    }

    #[test]
    fn knot_conversion() {
        assert!((60.0 * FT_S_PER_KT - 101.2685).abs() < 1e-3);
    }
}
