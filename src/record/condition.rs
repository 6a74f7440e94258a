//! The flight condition of a maneuver (hover, or forward flight at a nominal
//! airspeed), and the one reader of condition names (`hover`, `60kt`).

use serde::Serialize;

use crate::record::channels::FT_S_PER_KT;

/// Below this airspeed a maneuver is flown in hover, kt.
pub const HOVER_BELOW_KT: f64 = 20.0;

/// The flight condition of a maneuver: hover, or forward flight at a nominal
/// airspeed (the trim uses the airspeed the record shows).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Condition {
    Hover,
    /// Forward flight, nominally at `kt` knots (`60kt`).
    Forward {
        kt: u32,
    },
    /// No airspeed to tell.
    Unknown,
}

impl Condition {
    /// The condition of a measured airspeed: below 20 kt a hover, else the speed
    /// rounded to 10 kt.
    pub fn of_airspeed(airspeed_ft_s: f64) -> Condition {
        if !airspeed_ft_s.is_finite() {
            return Condition::Unknown;
        }
        let kt = airspeed_ft_s / FT_S_PER_KT;
        if kt < HOVER_BELOW_KT {
            Condition::Hover
        } else {
            Condition::Forward { kt: ((kt / 10.0).round() * 10.0).clamp(0.0, 1000.0) as u32 }
        }
    }

    /// The condition of a label a record gives (a marker's): its condition
    /// where [`Condition::parse`] reads it, else unknown (to be read off the
    /// airspeed).
    pub fn of_label(label: &str) -> Condition {
        Condition::parse(label).unwrap_or(Condition::Unknown)
    }

    /// The condition of its name as records write it: `hover`, `60kt` (also
    /// `60 kt`, `60KT`, `60 kts`, `60`).
    pub fn parse(name: &str) -> Option<Condition> {
        let kt = nominal_airspeed_ft_s(name)? / FT_S_PER_KT;
        Some(if kt < HOVER_BELOW_KT { Condition::Hover } else { Condition::Forward { kt: kt.round() as u32 } })
    }

    pub fn is_hover(self) -> bool {
        self == Condition::Hover
    }

    /// The condition's nominal airspeed, kt (hover 0), where it has one.
    pub fn nominal_kt(self) -> Option<f64> {
        match self {
            Condition::Hover => Some(0.0),
            Condition::Forward { kt } => Some(f64::from(kt)),
            Condition::Unknown => None,
        }
    }

    pub fn is_forward(self) -> bool {
        matches!(self, Condition::Forward { .. })
    }
}

/// The nominal airspeed a condition name gives, ft/s: 0 for `hover`, N kt for
/// `Nkt` (`N kt`, `N kts`, `N`; 0-150 kt).  The one reader of condition names:
/// [`Condition::parse`] and the command line's `--condition` take it.
pub fn nominal_airspeed_ft_s(name: &str) -> Option<f64> {
    let c = name.trim().to_ascii_lowercase();
    if c == "hover" {
        return Some(0.0);
    }
    let number = c.strip_suffix("kts").or_else(|| c.strip_suffix("kt")).unwrap_or(&c);
    let kt: f64 = number.trim().parse().ok()?;
    (kt.is_finite() && (0.0..=150.0).contains(&kt)).then_some(kt * FT_S_PER_KT)
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Condition::Hover => f.write_str("hover"),
            Condition::Forward { kt } => write!(f, "{kt}kt"),
            Condition::Unknown => f.write_str("unknown"),
        }
    }
}

impl Serialize for Condition {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl schemars::JsonSchema for Condition {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Condition".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "pattern": "^(hover|unknown|[0-9]+kt)$",
            "description": "The flight condition: `hover`, forward flight at a nominal airspeed (`60kt`), or `unknown`."
        })
    }
}

/// A condition in a spec or a plan: `hover`, `60kt` (as [`Condition::parse`]
/// reads it) or `unknown`; anything else is an error that names it.
impl<'de> serde::Deserialize<'de> for Condition {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        if name.trim().eq_ignore_ascii_case("unknown") {
            return Ok(Condition::Unknown);
        }
        Condition::parse(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("`{name}` is not `hover` or an airspeed like `60kt`")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conditions() {
        assert_eq!(Condition::of_airspeed(0.0), Condition::Hover);
        assert_eq!(Condition::of_airspeed(60.7 * FT_S_PER_KT).to_string(), "60kt");
        assert_eq!(Condition::of_airspeed(f64::NAN).to_string(), "unknown");
        assert_eq!(Condition::parse("60kt"), Some(Condition::Forward { kt: 60 }));
        assert_eq!(Condition::parse(" 60 KT"), Some(Condition::Forward { kt: 60 }));
        assert_eq!(Condition::parse("hover"), Some(Condition::Hover));
        assert_eq!(Condition::parse("cruise"), None);
        assert_eq!(Condition::parse("60"), Some(Condition::Forward { kt: 60 }));
        assert_eq!(Condition::parse("90 kts"), Some(Condition::Forward { kt: 90 }));
        assert_eq!(Condition::parse("200kt"), None);
        assert_eq!(Condition::of_label("approach"), Condition::Unknown);
        assert_eq!(serde_json::to_string(&Condition::Forward { kt: 80 }).unwrap(), "\"80kt\"");
        // As a spec or a plan names them: strict.
        let read = |s: &str| serde_json::from_str::<Condition>(s);
        assert_eq!(read("\"60kt\"").unwrap(), Condition::Forward { kt: 60 });
        assert_eq!(read("\"unknown\"").unwrap(), Condition::Unknown);
        let e = read("\"cruise\"").unwrap_err().to_string();
        assert!(e.contains("`cruise` is not `hover`"), "{e}");
    }
}
