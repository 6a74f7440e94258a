//! The flight-record channels (`../shared/flight-record.md`): names, units, MCAP
//! topics, and the one conversion between the record's SI units and the model's
//! English units.
//!
//! Inside the tool everything is in the model's units (ft, s, lb, slug, rad);
//! records are read and written in the channels' units (m, m/s, m/s², rad, in).
//! This module is the only place that knows both.

use std::collections::BTreeSet;
use std::sync::{Mutex, PoisonError};

use serde::{Deserialize, Serialize};

use crate::state::Axis;

/// Feet to metres (exact).
pub const M_PER_FT: f64 = 0.3048;
/// Knots to feet per second (1 kt = 1852 m / 3600 s).
pub const FT_S_PER_KT: f64 = 1852.0 / 3600.0 / M_PER_FT;
/// Standard gravity, m/s² (for records given in g).
pub const G0_M_S2: f64 = 9.80665;

/// A channel of a flight record: one of the convention's, or any other the
/// record carries ([`Channel::Named`]), which a model the user writes may take
/// as an input or compare as an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    CollectiveIn,
    LongCyclicIn,
    LatCyclicIn,
    PedalIn,
    P,
    Q,
    R,
    Phi,
    Theta,
    Psi,
    Ax,
    Ay,
    Az,
    Airspeed,
    Altitude,
    ClimbRate,
    U,
    V,
    W,
    /// A channel beyond the convention (`alpha_rad`, `elevator_rad`), held in
    /// the unit its name carries, as read: no conversion.
    Named(&'static str),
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
            Channel::Named(name) => name,
        }
    }

    /// The convention's channel of this name.
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The channel of this name: the convention's, else a channel beyond it
    /// (`None` where the name is not one: lower-case letters, digits and `_`,
    /// starting with a letter, at most 64 characters).
    pub fn of_name(name: &str) -> Option<Channel> {
        if let Some(c) = Channel::from_name(name) {
            return Some(c);
        }
        let mut chars = name.chars();
        let first = chars.next()?;
        let plain =
            first.is_ascii_alphabetic() && chars.all(|c| c.is_ascii_alphanumeric() || c == '_') && name.len() <= 64;
        plain.then(|| Channel::Named(intern(name)))
    }

    /// Whether the channel is one of the convention's.
    pub fn is_named(self) -> bool {
        matches!(self, Channel::Named(_))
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
            Channel::Named(name) => unit_of_name(name),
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
            Channel::Named(_) => "/channels",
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
            Channel::Named(name) => intern(&display_label(name)),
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
            Channel::Named(name) => intern(&display_label(name).replace(['(', ')'], "")),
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
            Channel::Named(name) if name.ends_with("_rad") || name.ends_with("_rad_s") => 180.0 / std::f64::consts::PI,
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

/// The one copy of each name beyond the convention: a record holds a few,
/// and a [`Channel`] stays `Copy`.
fn intern(name: &str) -> &'static str {
    static NAMES: Mutex<BTreeSet<&'static str>> = Mutex::new(BTreeSet::new());
    let mut names = NAMES.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(n) = names.get(name) {
        return n;
    }
    let n: &'static str = Box::leak(name.to_string().into_boxed_str());
    names.insert(n);
    n
}

/// The unit suffixes a name beyond the convention may end with, longest
/// first, and the unit each names.
const UNIT_SUFFIXES: [(&str, &str); 16] = [
    ("_rad_s2", "rad/s^2"),
    ("_deg_s", "deg/s"),
    ("_rad_s", "rad/s"),
    ("_m_s2", "m/s^2"),
    ("_ft_s2", "ft/s^2"),
    ("_m_s", "m/s"),
    ("_ft_s", "ft/s"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_kt", "kt"),
    ("_pa", "Pa"),
    ("_ft", "ft"),
    ("_in", "in"),
    ("_m", "m"),
    ("_g", "g"),
    ("_n", "N"),
];

/// A signal's name split into its stem and the unit its suffix names
/// (`w_ft_s`: `w`, `ft/s`); the whole name and "" where it ends in no unit
/// the house knows.
pub fn split_unit(name: &str) -> (&str, &'static str) {
    match UNIT_SUFFIXES.iter().find(|(suffix, _)| name.ends_with(suffix) && name.len() > suffix.len()) {
        Some((suffix, unit)) => (&name[..name.len() - suffix.len()], unit),
        None => (name, ""),
    }
}

/// The unit a name beyond the convention carries (`alpha_rad`: rad), or ""
/// where it ends in none the house knows.
fn unit_of_name(name: &str) -> &'static str {
    UNIT_SUFFIXES.iter().find(|(suffix, _)| name.ends_with(suffix)).map_or("", |(_, unit)| unit)
}

/// A name beyond the convention as a plot labels it: its stem and its display
/// unit (`alpha_rad`: `alpha (deg)`).
fn display_label(name: &str) -> String {
    match UNIT_SUFFIXES.iter().find(|(suffix, _)| name.ends_with(suffix)) {
        Some((suffix, unit)) => {
            let stem = &name[..name.len() - suffix.len()];
            let shown = match *unit {
                "rad" => "deg",
                "rad/s" => "deg/s",
                "rad/s^2" => "deg/s^2",
                u => u,
            };
            format!("{stem} ({shown})")
        }
        None => name.to_string(),
    }
}

impl Serialize for Channel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Channel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Channel::of_name(&name).ok_or_else(|| serde::de::Error::custom(format!("`{name}` is not a channel name")))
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
    fn names_beyond_the_convention_are_channels_in_their_own_units() {
        let alpha = Channel::of_name("alpha_rad").unwrap();
        assert_eq!(alpha, Channel::of_name("alpha_rad").unwrap(), "one copy of each name");
        assert_eq!((alpha.name(), alpha.unit(), alpha.record_per_model()), ("alpha_rad", "rad", 1.0));
        assert_eq!(alpha.label(), "alpha (deg)");
        assert!((alpha.display_of_record(1.0) - 57.2958).abs() < 1e-3);
        assert_eq!(Channel::of_name("q_rad_s"), Some(Channel::Q), "the convention's names stay its own");
        assert_eq!(Channel::of_name("V_tas"), Channel::of_name("V_tas"));
        for bad in ["", "1x", "a b", "alpha-rad"] {
            assert_eq!(Channel::of_name(bad), None, "{bad:?}");
        }
        let json = serde_json::to_string(&[alpha, Channel::Q]).unwrap();
        assert_eq!(json, r#"["alpha_rad","q_rad_s"]"#);
        let back: Vec<Channel> = serde_json::from_str(&json).unwrap();
        assert_eq!(back, vec![alpha, Channel::Q]);
    }

    #[test]
    fn knot_conversion() {
        assert!((60.0 * FT_S_PER_KT - 101.2685).abs() < 1e-3);
    }
}
