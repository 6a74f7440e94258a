//! Source units a channel map may name, and their conversion into the model's units.
//!
//! A source value is first multiplied by the map's `scale` and offset by its
//! `offset`, then converted from its `unit` to the canonical channel's unit.  Units
//! of the wrong dimension for a channel (an acceleration given in deg/s) are refused.

use crate::record::channels::{Channel, G0_M_S2, M_PER_FT};

/// Physical dimension of a unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    Length,
    Angle,
    AngularRate,
    Speed,
    Acceleration,
    /// Percent of a control's full throw from its low stop (0 % = full down, aft,
    /// left; 100 % = full up, forward, right).
    ControlPercent,
    /// A number without a unit (a channel beyond the convention whose name
    /// carries none).
    Dimensionless,
}

/// (names, dimension, factor to SI: m, rad, rad/s, m/s, m/s²).
const UNITS: &[(&[&str], Dimension, f64)] = &[
    (&["in", "inch", "inches"], Dimension::Length, 0.0254),
    (&["cm"], Dimension::Length, 0.01),
    (&["mm"], Dimension::Length, 0.001),
    (&["m"], Dimension::Length, 1.0),
    (&["ft"], Dimension::Length, M_PER_FT),
    (&["rad"], Dimension::Angle, 1.0),
    (&["deg"], Dimension::Angle, std::f64::consts::PI / 180.0),
    (&["rad/s"], Dimension::AngularRate, 1.0),
    (&["deg/s"], Dimension::AngularRate, std::f64::consts::PI / 180.0),
    (&["m/s"], Dimension::Speed, 1.0),
    (&["ft/s", "fps"], Dimension::Speed, M_PER_FT),
    (&["kt", "kts", "knot", "knots"], Dimension::Speed, 1852.0 / 3600.0),
    (&["km/h"], Dimension::Speed, 1.0 / 3.6),
    (&["ft/min", "fpm"], Dimension::Speed, M_PER_FT / 60.0),
    (&["m/s^2", "m/s2"], Dimension::Acceleration, 1.0),
    (&["ft/s^2", "ft/s2"], Dimension::Acceleration, M_PER_FT),
    (&["g"], Dimension::Acceleration, G0_M_S2),
    (&["%", "percent", "pct"], Dimension::ControlPercent, 0.01),
    (&["1", "-", "none"], Dimension::Dimensionless, 1.0),
];

/// The dimension and factor to SI of a unit the table knows.
pub fn unit_entry(unit: &str) -> Option<(Dimension, f64)> {
    UNITS.iter().find(|(names, _, _)| names.iter().any(|n| n.eq_ignore_ascii_case(unit))).map(|&(_, d, f)| (d, f))
}

/// The dimension a channel's values have.
pub fn channel_dimension(ch: Channel) -> Dimension {
    match ch {
        Channel::CollectiveIn | Channel::LongCyclicIn | Channel::LatCyclicIn | Channel::PedalIn => Dimension::Length,
        Channel::P | Channel::Q | Channel::R => Dimension::AngularRate,
        Channel::Phi | Channel::Theta | Channel::Psi => Dimension::Angle,
        Channel::Ax | Channel::Ay | Channel::Az => Dimension::Acceleration,
        Channel::Airspeed | Channel::ClimbRate | Channel::U | Channel::V | Channel::W => Dimension::Speed,
        Channel::Altitude => Dimension::Length,
        Channel::Named(_) => unit_entry(ch.unit()).map_or(Dimension::Dimensionless, |(d, _)| d),
    }
}

/// SI per model unit of a channel (model value × this = SI value).
fn si_per_model(ch: Channel) -> f64 {
    match ch {
        Channel::CollectiveIn | Channel::LongCyclicIn | Channel::LatCyclicIn | Channel::PedalIn => 0.0254,
        Channel::Altitude => M_PER_FT,
        Channel::Ax | Channel::Ay | Channel::Az => M_PER_FT,
        Channel::Airspeed | Channel::ClimbRate | Channel::U | Channel::V | Channel::W => M_PER_FT,
        Channel::Named(_) => unit_entry(ch.unit()).map_or(1.0, |(_, f)| f),
        _ => 1.0,
    }
}

/// A conversion from a source unit into one channel's model unit:
/// model = (raw × scale + offset) × factor + bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversion {
    pub factor: f64,
    pub bias: f64,
}

impl Conversion {
    #[inline]
    pub fn apply(&self, value: f64) -> f64 {
        value * self.factor + self.bias
    }
}

/// Why a channel map's unit does not convert into a channel's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    #[error("unknown unit `{unit}` (known: {known})")]
    Unknown { unit: String, known: String },
    #[error("unit `{unit}` (percent of control travel) is only for control channels, not {channel}")]
    PercentOfNoControl { unit: String, channel: Channel },
    #[error(
        "`{channel}` is not a channel of the convention, and a channel beyond it carries its unit in its name \
         (`{channel}_rad`, `{channel}_m_s`): its values cannot be converted from `{unit}`"
    )]
    NameWithoutUnit { unit: String, channel: Channel },
    #[error("{channel} is in {own}, which is converted from no other unit: give its unit as `{own}`, not `{unit}`")]
    Foreign { unit: String, channel: Channel, own: &'static str },
    #[error("unit `{unit}` is a {dim:?}, but {channel} is a {want:?}")]
    Dimension { unit: String, dim: Dimension, channel: Channel, want: Dimension },
}

/// Build the conversion of `unit` into the model unit of `ch`.  For control
/// percentages, `travel_in` is the control's full throw and `centred` tells whether
/// the channel is measured from the centre (cyclic, pedal) or from the low stop
/// (collective).
pub fn conversion(unit: &str, ch: Channel, travel_in: f64) -> Result<Conversion, UnitError> {
    let unit_norm = unit.trim();
    // (a channel beyond the convention whose unit the table does not know
    // takes its own unit, or a plain number, as it is)
    if ch.is_named() && unit_entry(ch.unit()).is_none() {
        if unit_norm.eq_ignore_ascii_case(ch.unit())
            || unit_entry(unit_norm).is_some_and(|(d, _)| d == Dimension::Dimensionless)
        {
            return Ok(Conversion { factor: 1.0, bias: 0.0 });
        }
        return Err(if ch.unit().is_empty() {
            UnitError::NameWithoutUnit { unit: unit.to_string(), channel: ch }
        } else {
            UnitError::Foreign { unit: unit.to_string(), channel: ch, own: ch.unit() }
        });
    }
    let Some(&(_, dim, si)) =
        UNITS.iter().find(|(names, _, _)| names.iter().any(|n| n.eq_ignore_ascii_case(unit_norm)))
    else {
        let known: Vec<&str> = UNITS.iter().map(|(n, _, _)| n[0]).collect();
        return Err(UnitError::Unknown { unit: unit.to_string(), known: known.join(", ") });
    };
    let want = channel_dimension(ch);
    if dim == Dimension::ControlPercent {
        if !ch.is_control() {
            return Err(UnitError::PercentOfNoControl { unit: unit.to_string(), channel: ch });
        }
        let centred = ch != Channel::CollectiveIn;
        return Ok(Conversion { factor: si * travel_in, bias: if centred { -0.5 * travel_in } else { 0.0 } });
    }
    if dim != want {
        return Err(UnitError::Dimension { unit: unit.to_string(), dim, channel: ch, want });
    }
    Ok(Conversion { factor: si / si_per_model(ch), bias: 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn common_units_convert() {
        let c = conversion("deg/s", Channel::P, 0.0).unwrap();
        assert!((c.apply(180.0) - std::f64::consts::PI).abs() < 1e-12);
        let c = conversion("kt", Channel::Airspeed, 0.0).unwrap();
        assert!((c.apply(60.0) - 101.268_591).abs() < 1e-5, "{}", c.apply(60.0));
        let c = conversion("g", Channel::Az, 0.0).unwrap();
        assert!((c.apply(-1.0) + 32.174_05).abs() < 1e-4);
        let c = conversion("ft/min", Channel::ClimbRate, 0.0).unwrap();
        assert!((c.apply(600.0) - 10.0).abs() < 1e-12);
        let c = conversion("m", Channel::Altitude, 0.0).unwrap();
        assert!((c.apply(0.3048) - 1.0).abs() < 1e-12);
        let c = conversion("cm", Channel::PedalIn, 0.0).unwrap();
        assert!((c.apply(2.54) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn control_percent_uses_travel_and_centre() {
        let coll = conversion("%", Channel::CollectiveIn, 11.0).unwrap();
        assert!((coll.apply(50.0) - 5.5).abs() < 1e-12);
        let lat = conversion("percent", Channel::LatCyclicIn, 12.6).unwrap();
        assert!((lat.apply(50.0)).abs() < 1e-12);
        assert!((lat.apply(100.0) - 6.3).abs() < 1e-12);
        assert!(conversion("%", Channel::P, 1.0).is_err());
    }

    #[test]
    fn wrong_dimension_and_unknown_units_are_refused() {
        assert!(conversion("deg/s", Channel::Ax, 0.0).unwrap_err().to_string().contains("AngularRate"));
        assert!(conversion("furlong", Channel::Ax, 0.0).unwrap_err().to_string().contains("unknown unit"));
    }

    #[test]
    fn channels_beyond_the_convention_convert_into_the_unit_their_name_carries() {
        let alpha = Channel::of_name("alpha_rad").unwrap();
        let c = conversion("deg", alpha, 0.0).unwrap();
        assert!((c.apply(180.0) - std::f64::consts::PI).abs() < 1e-12);
        let v = Channel::of_name("tas_kt").unwrap();
        assert!((conversion("m/s", v, 0.0).unwrap().apply(1852.0 / 3600.0) - 1.0).abs() < 1e-12);
        assert!(conversion("deg/s", alpha, 0.0).is_err(), "a rate is no angle");
        let flag = Channel::of_name("gear_state").unwrap();
        assert_eq!(conversion("1", flag, 0.0).unwrap().factor, 1.0);
        assert!(conversion("m", flag, 0.0).is_err());
    }
}
