//! The model's structure extensions: dynamics the report's quasi-static model
//! takes as instantaneous, each off by default (`[structure]` of a set).
//!
//! ```toml
//! [structure]
//! flapping = { tau_flap_s = 0.10 }     # tip-path plane through a first-order lag
//! inflow = { tau_inflow_s = 0.08 }     # induced inflow through a first-order lag
//! delay = { collective_s = 0.0, longitudinal_s = 0.06, lateral_s = 0.06, pedal_s = 0.0 }
//! ```
//!
//! | extension | parameter | unit | what it adds | source |
//! |---|---|---|---|---|
//! | `flapping` | `tau_flap_s` | s | the flapping of eqs. 6-7 reached through a lag (the regressing flapping mode of minimum-complexity rotor models) | Heffley & Mnich, NASA CR-177476 |
//! | `inflow` | `tau_inflow_s` | s | the induced part of the uniform inflow of eq. 10 reached through a lag (first-order dynamic inflow) | Pitt & Peters 1981; Carpenter & Fridovich, NACA TN-3044 |
//! | `delay` | `<axis>_s` | s | an equivalent time delay on each control (the low-order-equivalent-system practice) | ADS-33E-PRF §3.3; Tischler & Remple ch. 11 |
//!
//! Each parameter is a coefficient by its dotted name
//! (`structure.flapping.tau_flap_s`), which a fit can free; the delays are
//! estimated as the fit's input delays and written back here.  A time constant
//! of zero is the report's model exactly.

use super::CoeffError;
use crate::state::Axis;

/// One structure extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Extension {
    Flapping,
    Inflow,
    Delay,
}

impl Extension {
    /// Every extension, in the order a search tries them.
    pub const ALL: [Extension; 3] = [Extension::Flapping, Extension::Inflow, Extension::Delay];

    /// The name a set, a spec and `--structure` use.
    pub const fn name(self) -> &'static str {
        match self {
            Extension::Flapping => "flapping",
            Extension::Inflow => "inflow",
            Extension::Delay => "delay",
        }
    }

    /// The extension of a name.
    pub fn from_name(name: &str) -> Option<Extension> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }

    /// The names, for messages.
    pub fn names() -> String {
        Self::ALL.map(Extension::name).join(", ")
    }

    /// The value the extension starts from when a fit or a search switches it
    /// on: the report's flapping time constant R6 = 16/(γΩ) ≈ 0.14 s is the
    /// regressing mode's order; a uniform inflow settles in about 0.1 s
    /// (Pitt-Peters' 0.849/(4λΩ) at the UH-1H's hover λ); a delay starts at none.
    pub const fn start_s(self) -> f64 {
        match self {
            Extension::Flapping => 0.10,
            Extension::Inflow => 0.10,
            Extension::Delay => 0.0,
        }
    }

    /// Physical bounds of the parameter, s: a lag is not negative and the
    /// slowest plausible is a second (the bar's damper is slower, but it is a
    /// state of its own); an equivalent delay beyond 0.5 s is a pilot's, not the
    /// aircraft's.
    pub const fn bounds_s(self) -> (f64, f64) {
        match self {
            Extension::Flapping | Extension::Inflow => (0.0, 1.0),
            Extension::Delay => (0.0, 0.5),
        }
    }

    /// The bounds a fit frees the parameter in, s: above zero by a margin that
    /// the simulation's step can integrate (RK4 on a lag of τ needs τ ≳ dt/2.8).
    pub const fn fit_bounds_s(self) -> (f64, f64) {
        match self {
            Extension::Flapping | Extension::Inflow => (0.01, 1.0),
            Extension::Delay => (0.0, 0.5),
        }
    }

    /// The coefficient names of the extension's parameters.
    pub fn parameters(self) -> Vec<&'static str> {
        match self {
            Extension::Flapping => vec![TAU_FLAP],
            Extension::Inflow => vec![TAU_INFLOW],
            Extension::Delay => DELAY_NAMES.to_vec(),
        }
    }
}

impl std::fmt::Display for Extension {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The flapping lag's coefficient name.
pub const TAU_FLAP: &str = "structure.flapping.tau_flap_s";
/// The inflow lag's coefficient name.
pub const TAU_INFLOW: &str = "structure.inflow.tau_inflow_s";
/// The delays' coefficient names, in [`Axis::ALL`] order.
pub const DELAY_NAMES: [&str; 4] = [
    "structure.delay.collective_s",
    "structure.delay.longitudinal_s",
    "structure.delay.lateral_s",
    "structure.delay.pedal_s",
];

/// The delay key of an axis in the `delay` table.
fn delay_key(axis: Axis) -> &'static str {
    match axis {
        Axis::Collective => "collective_s",
        Axis::Longitudinal => "longitudinal_s",
        Axis::Lateral => "lateral_s",
        Axis::Pedal => "pedal_s",
    }
}

/// Which extensions a set carries, with their parameters; all `None` is the
/// report's model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Structure {
    /// `flapping`: the tip-path plane's lag, s.
    pub tau_flap_s: Option<f64>,
    /// `inflow`: the induced inflow's lag, s.
    pub tau_inflow_s: Option<f64>,
    /// `delay`: the equivalent delay of each control, s ([`Axis::ALL`] order).
    pub delay_s: Option<[f64; 4]>,
}

impl Structure {
    /// The report's structure: no extension.
    pub fn is_report(&self) -> bool {
        self.extensions().is_empty()
    }

    /// The extensions switched on, in [`Extension::ALL`] order.
    pub fn extensions(&self) -> Vec<Extension> {
        Extension::ALL.into_iter().filter(|e| self.has(*e)).collect()
    }

    /// Whether an extension is on.
    pub fn has(&self, e: Extension) -> bool {
        match e {
            Extension::Flapping => self.tau_flap_s.is_some(),
            Extension::Inflow => self.tau_inflow_s.is_some(),
            Extension::Delay => self.delay_s.is_some(),
        }
    }

    /// Switch an extension on at its starting value (kept if already on).
    pub fn with(mut self, e: Extension) -> Structure {
        match e {
            Extension::Flapping => self.tau_flap_s = self.tau_flap_s.or(Some(e.start_s())),
            Extension::Inflow => self.tau_inflow_s = self.tau_inflow_s.or(Some(e.start_s())),
            Extension::Delay => self.delay_s = self.delay_s.or(Some([e.start_s(); 4])),
        }
        self
    }

    /// The extensions' names joined (`flapping, inflow`), or `none`.
    pub fn names(&self) -> String {
        let e = self.extensions();
        if e.is_empty() { "none".into() } else { e.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ") }
    }

    /// A parameter by its coefficient name: `Ok(None)` for a name that is not a
    /// structure parameter, an error for one whose extension is off.
    pub fn get(&self, name: &str) -> Result<Option<f64>, CoeffError> {
        let off = |e: Extension| CoeffError::StructureOff { name: name.to_string(), extension: e.name() };
        if name == TAU_FLAP {
            return self.tau_flap_s.map(Some).ok_or_else(|| off(Extension::Flapping));
        }
        if name == TAU_INFLOW {
            return self.tau_inflow_s.map(Some).ok_or_else(|| off(Extension::Inflow));
        }
        if let Some(k) = DELAY_NAMES.iter().position(|n| *n == name) {
            return self.delay_s.map(|d| Some(d[k])).ok_or_else(|| off(Extension::Delay));
        }
        Ok(None)
    }

    /// Set a parameter by its coefficient name: `Ok(false)` for a name that is
    /// not a structure parameter.
    pub fn set(&mut self, name: &str, value: f64) -> Result<bool, CoeffError> {
        let off = |e: Extension| CoeffError::StructureOff { name: name.to_string(), extension: e.name() };
        if name == TAU_FLAP {
            *self.tau_flap_s.as_mut().ok_or_else(|| off(Extension::Flapping))? = value;
        } else if name == TAU_INFLOW {
            *self.tau_inflow_s.as_mut().ok_or_else(|| off(Extension::Inflow))? = value;
        } else if let Some(k) = DELAY_NAMES.iter().position(|n| *n == name) {
            self.delay_s.as_mut().ok_or_else(|| off(Extension::Delay))?[k] = value;
        } else {
            return Ok(false);
        }
        Ok(true)
    }

    /// Every parameter of the extensions that are on, with its value.
    pub fn parameters(&self) -> Vec<(&'static str, f64)> {
        let mut v = Vec::new();
        if let Some(t) = self.tau_flap_s {
            v.push((TAU_FLAP, t));
        }
        if let Some(t) = self.tau_inflow_s {
            v.push((TAU_INFLOW, t));
        }
        if let Some(d) = self.delay_s {
            v.extend(DELAY_NAMES.iter().copied().zip(d));
        }
        v
    }

    /// The `[structure]` table of a set, checked: an unknown extension or key,
    /// a value that is not a number, or one outside its physical bounds is an
    /// error naming it and the file.
    pub fn parse(value: &toml::Value, origin: &str) -> Result<Structure, CoeffError> {
        let bad = |key: &str, message: String| CoeffError::Invalid {
            key: key.to_string(),
            origin: origin.to_string(),
            message,
        };
        let table = value.as_table().ok_or_else(|| bad("structure", "must be a table".into()))?;
        let mut s = Structure::default();
        for (name, sub) in table {
            let key = format!("structure.{name}");
            let e = Extension::from_name(name).ok_or_else(|| CoeffError::UnknownKey {
                key: format!("{key} (the structure extensions are {})", Extension::names()),
                origin: origin.to_string(),
            })?;
            let sub = sub.as_table().ok_or_else(|| {
                bad(&key, format!("must be a table of its parameters ({})", e.parameters().join(", ")))
            })?;
            let number = |k: &str| -> Result<f64, CoeffError> {
                let full = format!("{key}.{k}");
                let v = sub
                    .get(k)
                    .ok_or_else(|| CoeffError::MissingKey { key: full.clone(), origin: origin.to_string() })?;
                let x = v
                    .as_float()
                    .or_else(|| v.as_integer().map(|i| i as f64))
                    .ok_or_else(|| bad(&full, format!("must be a number of seconds, is {v}")))?;
                let (lo, hi) = e.bounds_s();
                if !x.is_finite() || x < lo || x > hi {
                    return Err(bad(&full, format!("{x} s is outside its physical bounds [{lo}, {hi}] s")));
                }
                Ok(x)
            };
            let keys: Vec<&str> = match e {
                Extension::Flapping => vec!["tau_flap_s"],
                Extension::Inflow => vec!["tau_inflow_s"],
                Extension::Delay => Axis::ALL.iter().map(|a| delay_key(*a)).collect(),
            };
            if let Some(k) = sub.keys().find(|k| !keys.contains(&k.as_str())) {
                return Err(CoeffError::UnknownKey {
                    key: format!("{key}.{k} (its parameters are {})", keys.join(", ")),
                    origin: origin.to_string(),
                });
            }
            match e {
                Extension::Flapping => s.tau_flap_s = Some(number("tau_flap_s")?),
                Extension::Inflow => s.tau_inflow_s = Some(number("tau_inflow_s")?),
                Extension::Delay => {
                    let mut d = [0.0; 4];
                    for (k, axis) in Axis::ALL.iter().enumerate() {
                        d[k] = number(delay_key(*axis))?;
                    }
                    s.delay_s = Some(d);
                }
            }
        }
        Ok(s)
    }

    /// The `[structure]` table as a set writes it (`None` for the report's).
    pub fn to_table(&self) -> Option<toml::Table> {
        if self.is_report() {
            return None;
        }
        let mut t = toml::Table::new();
        let one = |k: &str, v: f64| {
            let mut s = toml::Table::new();
            s.insert(k.into(), toml::Value::Float(v));
            toml::Value::Table(s)
        };
        if let Some(v) = self.tau_flap_s {
            t.insert("flapping".into(), one("tau_flap_s", v));
        }
        if let Some(v) = self.tau_inflow_s {
            t.insert("inflow".into(), one("tau_inflow_s", v));
        }
        if let Some(d) = self.delay_s {
            let mut s = toml::Table::new();
            for (axis, v) in Axis::ALL.iter().zip(d) {
                s.insert(delay_key(*axis).into(), toml::Value::Float(v));
            }
            t.insert("delay".into(), toml::Value::Table(s));
        }
        Some(t)
    }

    /// Parse `--structure NAME[,NAME]`.
    pub fn parse_names(list: &str) -> Result<Vec<Extension>, String> {
        let mut v = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let e = Extension::from_name(name).ok_or_else(|| {
                format!("unknown structure extension `{name}` (the extensions are {})", Extension::names())
            })?;
            if !v.contains(&e) {
                v.push(e);
            }
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Structure, CoeffError> {
        let t: toml::Table = toml::from_str(text).unwrap();
        Structure::parse(&t["structure"], "x.toml")
    }

    #[test]
    fn a_structure_table_round_trips_and_bad_ones_are_named() {
        let s = parse(
            "[structure]\nflapping = { tau_flap_s = 0.12 }\ndelay = { collective_s = 0, longitudinal_s = 0.05, \
             lateral_s = 0.04, pedal_s = 0.0 }\n",
        )
        .unwrap();
        assert_eq!(s.tau_flap_s, Some(0.12));
        assert_eq!(s.tau_inflow_s, None);
        assert_eq!(s.delay_s, Some([0.0, 0.05, 0.04, 0.0]));
        assert_eq!(s.names(), "flapping, delay");
        let back = Structure::parse(&toml::Value::Table(s.to_table().unwrap()), "y").unwrap();
        assert_eq!(back, s);
        assert_eq!(s.get(TAU_FLAP).unwrap(), Some(0.12));
        assert_eq!(s.get("tail_rotor.T4").unwrap(), None);
        assert!(s.get(TAU_INFLOW).unwrap_err().to_string().contains("inflow"));
        for (text, want) in [
            ("[structure]\nflaping = { tau_flap_s = 0.1 }\n", "structure.flaping"),
            ("[structure]\nflapping = { tau_flap_s = -0.1 }\n", "outside its physical bounds"),
            ("[structure]\ninflow = { tau_s = 0.1 }\n", "structure.inflow.tau_s"),
            ("[structure]\ninflow = {}\n", "structure.inflow.tau_inflow_s"),
            ("[structure]\ndelay = { collective_s = 0.9, longitudinal_s = 0, lateral_s = 0, pedal_s = 0 }\n", "0.9"),
            ("[structure]\nflapping = 0.1\n", "must be a table"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("x.toml"), "{text}: {e}");
        }
        assert_eq!(
            Structure::parse_names("inflow, flapping,inflow").unwrap(),
            [Extension::Inflow, Extension::Flapping]
        );
        assert!(Structure::parse_names("flap").unwrap_err().contains("flapping, inflow, delay"));
    }
}
