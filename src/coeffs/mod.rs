//! Coefficient sets: every constant of the TM-73254 model, loaded strictly from TOML.
//!
//! A coefficient set is a TOML file laid out like `fits/tm73254-baseline.toml`: one
//! table per component, each constant an inline table `{ value = ..., unit = "..." }`
//! with optional `metric`, `metric_unit`, `formula` and `alt` fields.  Every constant
//! has a stable dotted name, its TOML path (`tail_rotor.T4`, `geometry.x_cg`,
//! `lags.tau_control_axis`); fits free coefficients and reports print them by that
//! name, in the unit the file carries.
//!
//! Loading is strict (see [`SCHEMA`]): an unknown key, a missing key, a unit string
//! that differs from the schema's, a non-finite value or an array of the wrong
//! length is an error that names the key and the file.  Values are kept in the
//! file's units; the model converts them once when it is built
//! ([`crate::model::Uh1h::from_coeffs`]).
//!
//! Two optional top-level tables belong to other modules and are passed through
//! untouched: `[provenance]` (written by a fit) and `[acceptance]` (written by
//! `uh1h-fit accept`).  An optional `[[schedule]]` array gives coefficients their
//! own values at several airspeeds ([`schedule`]); such a set is taken at a
//! flight condition ([`Coefficients::at_airspeed`]) before a model is built.

/// The errors of coefficient sets.
pub mod error;
/// Gross weight and c.g. applied to a coefficient set.
pub mod loading;
/// Where a fitted set came from: its `[provenance]` table.
pub mod provenance;
/// Coefficients scheduled on airspeed (`[[schedule]]`).
pub mod schedule;
/// The schema: every key, its unit and kind.
pub mod schema;
/// The model's structure extensions (`[structure]`).
pub mod structure;
mod write;

pub use error::CoeffError;
pub use provenance::{CorrectionRecord, LoadingRecord, Provenance};
pub use schedule::Schedule;
use schema::schema_index;
pub use schema::{Entry, Kind, SCHEMA, array_names, entry, scalar_names, unit_of};
pub use structure::{Extension, Structure};

use std::fmt;
use std::path::Path;

use serde::Deserialize;

/// The baseline coefficient set of the report, as committed in `fits/`.
pub const BASELINE_TOML: &str = include_str!("../../fits/tm73254-baseline.toml");
/// The name under which the built-in baseline reports itself.
pub const BASELINE_ORIGIN: &str = "fits/tm73254-baseline.toml (built in)";

/// Top-level tables that other modules own; the coefficient loader keeps them as they are.
pub const EXTRA_TABLES: [&str; 2] = ["provenance", "acceptance"];

/// A numeric quantity as the file carries it.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity<T> {
    pub value: T,
    pub unit: String,
    /// The report's metric column, where transcribed.
    pub metric: Option<f64>,
    pub metric_unit: Option<String>,
    /// How the constant follows from physical parameters.
    pub formula: Option<String>,
    /// An alternative reading (see the spec's ambiguity list).
    pub alt: Option<toml::Value>,
}

#[derive(Debug, Clone, PartialEq)]
enum Item {
    Scalar(Quantity<f64>),
    Array(Quantity<Vec<f64>>),
    Text(String),
    TextArray(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawQuantity<T> {
    value: T,
    unit: String,
    metric: Option<f64>,
    metric_unit: Option<String>,
    formula: Option<String>,
    alt: Option<toml::Value>,
}

/// A complete, validated coefficient set.
#[derive(Debug, Clone)]
pub struct Coefficients {
    /// One item per [`SCHEMA`] entry, same order.
    items: Vec<Item>,
    /// Where the set came from (a path, or the built-in baseline), for messages.
    origin: String,
    /// The TOML text it was read from, kept so that a written set keeps its comments.
    source_text: String,
    /// `[provenance]`, `[acceptance]`, as read.
    extras: toml::Table,
    /// `[[schedule]]`: coefficients with their own values at several airspeeds.
    schedules: Vec<Schedule>,
    /// `[structure]`: the model's structure extensions (none: the report's).
    structure: Structure,
}

impl PartialEq for Coefficients {
    fn eq(&self, other: &Self) -> bool {
        self.items == other.items && self.schedules == other.schedules && self.structure == other.structure
    }
}

impl Coefficients {
    /// The report's baseline set (built into the binary; identical to `fits/tm73254-baseline.toml`).
    pub fn baseline() -> Result<Self, CoeffError> {
        Self::from_toml_str(BASELINE_TOML, BASELINE_ORIGIN)
    }

    /// Load and validate a coefficient file.
    pub fn load(path: &Path) -> Result<Self, CoeffError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| CoeffError::Io { path: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse and validate a coefficient set from TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, CoeffError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| CoeffError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim().replace('\n', " "),
        })?;
        let mut found: Vec<Option<Item>> = vec![None; SCHEMA.len()];
        let mut extras = toml::Table::new();
        let mut schedules = Vec::new();
        let mut structure = Structure::default();
        for (key, value) in &table {
            if key == "structure" {
                structure = Structure::parse(value, origin)?;
                continue;
            }
            if EXTRA_TABLES.contains(&key.as_str()) {
                extras.insert(key.clone(), value.clone());
                continue;
            }
            if key == "schedule" {
                schedules = schedule::parse(value, origin)?;
                continue;
            }
            walk(key, value, origin, &mut found)?;
        }
        let mut items = Vec::with_capacity(SCHEMA.len());
        for (entry, item) in SCHEMA.iter().zip(found) {
            match item {
                Some(item) => items.push(item),
                None => {
                    return Err(CoeffError::MissingKey { key: entry.name.to_string(), origin: origin.to_string() });
                }
            }
        }
        let mut set =
            Self { items, origin: origin.to_string(), source_text: text.to_string(), extras, schedules, structure };
        // A scheduled coefficient's own entry holds its first point's value
        // (whatever the file's text says there), so that what reads the scalar
        // (the loading's c.g. shift, a fit's bounds check) reads a flown value.
        for k in 0..set.schedules.len() {
            let (name, first) = (set.schedules[k].name.clone(), set.schedules[k].values[0]);
            set.set_scalar(&name, first)?;
        }
        set.validate()?;
        // Every point of every schedule is a valid set of its own.
        for s in &set.schedules {
            for &kt in &s.points_kt {
                set.at_airspeed(kt)?.validate().map_err(|e| CoeffError::Invalid {
                    key: format!("[[schedule]] {} at {} kt", s.name, schedule::fmt_kt(kt)),
                    origin: origin.to_string(),
                    message: e.to_string(),
                })?;
            }
        }
        Ok(set)
    }

    /// The coefficients' schedules (none for most sets).
    pub fn schedules(&self) -> &[Schedule] {
        &self.schedules
    }

    /// The schedule of coefficient `name`, if it has one.
    pub fn schedule(&self, name: &str) -> Option<&Schedule> {
        self.schedules.iter().find(|s| s.name == name)
    }

    /// Whether any coefficient is scheduled.
    pub fn is_scheduled(&self) -> bool {
        !self.schedules.is_empty()
    }

    /// The set with `s` as the schedule of its coefficient (replacing any it had);
    /// the scalar's own entry takes the schedule's first value.
    pub fn with_schedule(mut self, s: Schedule) -> Result<Self, CoeffError> {
        if schedule::NOT_SCHEDULABLE.contains(&s.name.as_str()) {
            return Err(CoeffError::Invalid {
                key: s.name.clone(),
                origin: self.origin.clone(),
                message: "is set by the flight's loading and cannot be scheduled".into(),
            });
        }
        self.set_scalar(&s.name, s.values[0])?;
        self.schedules.retain(|o| o.name != s.name);
        self.schedules.push(s);
        Ok(self)
    }

    /// The set without the schedule of `name` (its scalar keeps its value).
    pub fn without_schedule(mut self, name: &str) -> Self {
        self.schedules.retain(|o| o.name != name);
        self
    }

    /// The set at a flight condition of nominal airspeed `kt`: every scheduled
    /// coefficient takes its value there, and the result has no schedules.
    pub fn at_airspeed(&self, kt: f64) -> Result<Coefficients, CoeffError> {
        let mut out = self.clone();
        out.schedules.clear();
        for s in &self.schedules {
            out.set_scalar(&s.name, s.at(kt))?;
        }
        Ok(out)
    }

    /// Refuse a set whose schedules are not resolved (the model is built from one
    /// value per coefficient).
    pub fn unscheduled(&self) -> Result<&Self, CoeffError> {
        if self.schedules.is_empty() {
            Ok(self)
        } else {
            Err(CoeffError::Scheduled {
                origin: self.origin.clone(),
                names: self.schedules.iter().map(|s| format!("`{}`", s.name)).collect::<Vec<_>>().join(", "),
            })
        }
    }

    /// Shift a coefficient by `delta`, its schedule's values with it (the loading
    /// moves the c.g. and the tail arms of every condition alike).
    pub fn shift(&mut self, name: &str, delta: f64) -> Result<(), CoeffError> {
        let v = self.scalar(name)?;
        self.set_scalar(name, v + delta)?;
        if let Some(s) = self.schedules.iter_mut().find(|s| s.name == name) {
            for x in s.values.iter_mut() {
                *x += delta;
            }
        }
        Ok(())
    }

    /// Where this set came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Rename the origin (used for sets derived in memory, e.g. a fit's estimate).
    pub fn with_origin(mut self, origin: &str) -> Self {
        self.origin = origin.to_string();
        self
    }

    /// The set's structure extensions.
    pub fn structure(&self) -> &Structure {
        &self.structure
    }

    /// The set with other structure extensions (their parameters checked
    /// against their physical bounds).
    pub fn with_structure(mut self, structure: Structure) -> Result<Self, CoeffError> {
        if let Some(t) = structure.to_table() {
            Structure::parse(&toml::Value::Table(t), &self.origin)?;
        }
        self.structure = structure;
        Ok(self)
    }

    /// The value of a scalar coefficient, in the file's unit (a structure
    /// extension's parameter too, when the set carries the extension).
    pub fn scalar(&self, name: &str) -> Result<f64, CoeffError> {
        match schema_index().get(name).map(|&i| &self.items[i]) {
            Some(Item::Scalar(q)) => Ok(q.value),
            _ => self.structure.get(name)?.ok_or_else(|| CoeffError::NotAScalar { name: name.to_string() }),
        }
    }

    /// The full quantity (value, unit, metric column, formula, alternative) of a scalar.
    pub fn quantity(&self, name: &str) -> Result<&Quantity<f64>, CoeffError> {
        match schema_index().get(name).map(|&i| &self.items[i]) {
            Some(Item::Scalar(q)) => Ok(q),
            _ => Err(CoeffError::NotAScalar { name: name.to_string() }),
        }
    }

    /// Set a scalar coefficient (file unit).  The set is not re-validated here; the
    /// model checks its own physical constraints when it is built.
    pub fn set_scalar(&mut self, name: &str, value: f64) -> Result<(), CoeffError> {
        if !value.is_finite() {
            return Err(CoeffError::SetNonFinite { name: name.to_string(), value });
        }
        match schema_index().get(name).map(|&i| &mut self.items[i]) {
            Some(Item::Scalar(q)) => {
                q.value = value;
                Ok(())
            }
            _ if self.structure.set(name, value)? => Ok(()),
            _ => Err(CoeffError::NotAScalar { name: name.to_string() }),
        }
    }

    /// The values of an array coefficient.
    pub fn array(&self, name: &str) -> Result<&[f64], CoeffError> {
        match schema_index().get(name).map(|&i| &self.items[i]) {
            Some(Item::Array(q)) => Ok(&q.value),
            _ => Err(CoeffError::NotAnArray { name: name.to_string() }),
        }
    }

    /// A top-level table owned by another module (`provenance`, `acceptance`).
    pub fn extra(&self, table: &str) -> Option<&toml::Value> {
        self.extras.get(table)
    }

    /// Every scalar coefficient with its value, in file order.
    pub fn scalars(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        SCHEMA.iter().zip(&self.items).filter_map(|(e, item)| match item {
            Item::Scalar(q) => Some((e.name, q.value)),
            _ => None,
        })
    }

    /// Scalars whose values differ from those of `other`.
    pub fn differences(&self, other: &Coefficients) -> Vec<(&'static str, f64, f64)> {
        self.scalars()
            .zip(other.scalars())
            .filter(|((_, a), (_, b))| a != b)
            .map(|((n, a), (_, b))| (n, b, a))
            .collect()
    }

    /// Physical and structural checks that the model relies on.
    fn validate(&self) -> Result<(), CoeffError> {
        let invalid = |key: &str, message: String| CoeffError::Invalid {
            key: key.to_string(),
            origin: self.origin.clone(),
            message,
        };
        for key in [
            "mass.weight",
            "mass.ixx",
            "mass.iyy",
            "mass.izz",
            "atmosphere.rho",
            "atmosphere.g",
            "main_rotor.omega",
            "main_rotor.constants.R1",
            "main_rotor.constants.R7",
            "lags.tau_control_axis",
            "lags.tau_collective",
            "lags.tau_tail_collective",
            "stabilizer_bar.tau_B",
            "inflow.G1",
            "inflow.diameter",
            "inflow.hover_speed_guard",
            "tail_rotor.theta2_floor",
        ] {
            let v = self.scalar(key)?;
            if v <= 0.0 {
                return Err(invalid(key, format!("must be positive, is {v}")));
            }
        }
        let weight = self.scalar("mass.weight")?;
        let g = self.scalar("atmosphere.g")?;
        let mass = self.scalar("mass.mass")?;
        if ((weight / g) / mass - 1.0).abs() > 5e-4 {
            return Err(invalid(
                "mass.mass",
                format!(
                    "{mass} slug disagrees with mass.weight / atmosphere.g = {:.3} slug; the model uses weight / g",
                    weight / g
                ),
            ));
        }
        let ixx = self.scalar("mass.ixx")?;
        let izz = self.scalar("mass.izz")?;
        let ixz = self.scalar("mass.ixz")?;
        if ixx * izz - ixz * ixz <= 0.0 {
            return Err(invalid(
                "mass.ixz",
                format!("Ixx*Izz - Ixz^2 must be positive (Ixx {ixx}, Izz {izz}, Ixz {ixz})"),
            ));
        }
        for key in ["main_rotor.h_force_k_lm2", "main_rotor.torque_rate_terms"] {
            let v = self.scalar(key)?;
            if !(0.0..=1.0).contains(&v) {
                return Err(invalid(key, format!("is a switch/multiplier in [0, 1], got {v}")));
            }
        }
        for key in ["fin.alpha_bands", "stabilizer.alpha_bands"] {
            let b = self.array(key)?;
            let a = b[0];
            let symmetric = (b[1] - (180.0 - a)).abs() < 1e-9
                && (b[2] - (180.0 + a)).abs() < 1e-9
                && (b[3] - (360.0 - a)).abs() < 1e-9;
            if !(a > 0.0 && a < 90.0 && symmetric) {
                return Err(invalid(
                    key,
                    format!("bands must be [a, 180-a, 180+a, 360-a] with 0 < a < 90 deg, got {b:?}"),
                ));
            }
        }
        let x = self.array("stabilizer.incidence_schedule.long_stick")?;
        let y = self.array("stabilizer.incidence_schedule.incidence")?;
        if x.len() != y.len() || x.len() < 2 {
            return Err(invalid(
                "stabilizer.incidence_schedule.incidence",
                format!(
                    "needs one value per long_stick breakpoint (at least 2): {} breakpoints, {} values",
                    x.len(),
                    y.len()
                ),
            ));
        }
        if x.windows(2).any(|w| w[1] <= w[0]) {
            return Err(invalid(
                "stabilizer.incidence_schedule.long_stick",
                "breakpoints must increase strictly".into(),
            ));
        }
        Ok(())
    }
}

fn walk(path: &str, value: &toml::Value, origin: &str, found: &mut [Option<Item>]) -> Result<(), CoeffError> {
    if let Some(&index) = schema_index().get(path) {
        found[index] = Some(parse_item(&SCHEMA[index], value, origin)?);
        return Ok(());
    }
    let prefix = format!("{path}.");
    let is_section = SCHEMA.iter().any(|e| e.name.starts_with(&prefix));
    match value {
        toml::Value::Table(table) if is_section => {
            for (key, sub) in table {
                walk(&format!("{path}.{key}"), sub, origin, found)?;
            }
            Ok(())
        }
        _ => Err(CoeffError::UnknownKey { key: path.to_string(), origin: origin.to_string() }),
    }
}

fn parse_item(entry: &Entry, value: &toml::Value, origin: &str) -> Result<Item, CoeffError> {
    let malformed =
        |message: String| CoeffError::Malformed { key: entry.name.to_string(), origin: origin.to_string(), message };
    let check_unit = |unit: &str| {
        if unit == entry.unit {
            Ok(())
        } else {
            Err(CoeffError::UnitMismatch {
                key: entry.name.to_string(),
                origin: origin.to_string(),
                found: unit.to_string(),
                expected: entry.unit.to_string(),
            })
        }
    };
    let check_finite = |v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(CoeffError::NonFinite { key: entry.name.to_string(), origin: origin.to_string(), value: v })
        }
    };
    let describe = |e: toml::de::Error| malformed(e.message().to_string());
    match entry.kind {
        Kind::Scalar => {
            if !value.is_table() {
                return Err(malformed("expected an inline table { value = <number>, unit = \"...\" }".into()));
            }
            let raw: RawQuantity<f64> = value.clone().try_into().map_err(describe)?;
            check_unit(&raw.unit)?;
            check_finite(raw.value)?;
            if let Some(m) = raw.metric {
                check_finite(m)?;
            }
            Ok(Item::Scalar(Quantity {
                value: raw.value,
                unit: raw.unit,
                metric: raw.metric,
                metric_unit: raw.metric_unit,
                formula: raw.formula,
                alt: raw.alt,
            }))
        }
        Kind::Array(len) => {
            if !value.is_table() {
                return Err(malformed("expected an inline table { value = [<numbers>], unit = \"...\" }".into()));
            }
            let raw: RawQuantity<Vec<f64>> = value.clone().try_into().map_err(describe)?;
            check_unit(&raw.unit)?;
            for &v in &raw.value {
                check_finite(v)?;
            }
            if let Some(n) = len
                && raw.value.len() != n
            {
                return Err(malformed(format!("expected {n} values, found {}", raw.value.len())));
            }
            Ok(Item::Array(Quantity {
                value: raw.value,
                unit: raw.unit,
                metric: raw.metric,
                metric_unit: raw.metric_unit,
                formula: raw.formula,
                alt: raw.alt,
            }))
        }
        Kind::Text => {
            value.as_str().map(|s| Item::Text(s.to_string())).ok_or_else(|| malformed("expected a string".into()))
        }
        Kind::TextArray => {
            let list = value.as_array().ok_or_else(|| malformed("expected an array of strings".into()))?;
            list.iter()
                .map(|v| v.as_str().map(str::to_string).ok_or_else(|| malformed("expected an array of strings".into())))
                .collect::<Result<Vec<_>, _>>()
                .map(Item::TextArray)
        }
    }
}

impl fmt::Display for Coefficients {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "coefficient set {}", self.origin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn baseline() -> Coefficients {
        Coefficients::baseline().expect("baseline loads")
    }

    #[test]
    fn baseline_loads_and_has_every_key() {
        let c = baseline();
        assert_eq!(c.scalar("tail_rotor.T4").unwrap(), 14.897);
        assert_eq!(c.scalar("geometry.x_cg").unwrap(), -0.520);
        assert_eq!(c.scalar("lags.tau_control_axis").unwrap(), 0.20);
        assert_eq!(c.scalar("main_rotor.blades").unwrap(), 2.0);
        assert_eq!(c.array("fin.alpha_bands").unwrap(), &[20.0, 160.0, 200.0, 340.0]);
        assert_eq!(scalar_names().count(), c.scalars().count());
    }

    /// Keys where the shipped baseline departs from the spec's file, on purpose
    /// (each explained in a comment of fits/tm73254-baseline.toml).
    const DEPARTURES: [&str; 1] = ["inflow.hover_speed_guard"];

    #[test]
    fn committed_baseline_matches_shared_spec_file() {
        // The shipped set must stay the spec's baseline, key for key, but for the
        // documented departures.
        let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/model/tm73254-baseline.toml");
        if let Ok(text) = std::fs::read_to_string(&shared) {
            let spec = Coefficients::from_toml_str(&text, "shared").unwrap();
            let diff: Vec<&str> = baseline().differences(&spec).into_iter().map(|d| d.0).collect();
            assert_eq!(diff, DEPARTURES, "fits/tm73254-baseline.toml differs from the spec's");
        }
    }

    fn edited(from: &str, to: &str) -> Result<Coefficients, CoeffError> {
        assert!(BASELINE_TOML.contains(from), "fixture text not found: {from}");
        Coefficients::from_toml_str(&BASELINE_TOML.replacen(from, to, 1), "edited.toml")
    }

    #[test]
    fn unknown_key_is_named() {
        let err = edited("T5 = {", "T6 = { value = 1.0, unit = \"-\" }\nT5 = {").unwrap_err();
        assert!(matches!(&err, CoeffError::UnknownKey { key, .. } if key == "tail_rotor.T6"));
        assert!(err.to_string().contains("edited.toml"));
    }

    #[test]
    fn misspelt_field_inside_entry_is_rejected() {
        let err = edited("T5 = { value = 0.0,", "T5 = { valu = 0.0,").unwrap_err();
        assert!(err.to_string().contains("tail_rotor.T5"), "{err}");
    }

    #[test]
    fn missing_key_is_named() {
        let text: String = BASELINE_TOML.lines().filter(|l| !l.starts_with("T4 = ")).collect::<Vec<_>>().join("\n");
        let err = Coefficients::from_toml_str(&text, "gap.toml").unwrap_err();
        assert!(matches!(&err, CoeffError::MissingKey { key, .. } if key == "tail_rotor.T4"));
    }

    #[test]
    fn unit_mismatch_is_named() {
        let err = edited("R6 = { value = 0.144, unit = \"s\"", "R6 = { value = 0.144, unit = \"ms\"").unwrap_err();
        assert!(
            matches!(&err, CoeffError::UnitMismatch { key, found, .. } if key == "main_rotor.constants.R6" && found == "ms")
        );
    }

    #[test]
    fn non_finite_value_is_rejected() {
        let err = edited("T5 = { value = 0.0,", "T5 = { value = nan,").unwrap_err();
        assert!(matches!(&err, CoeffError::NonFinite { key, .. } if key == "tail_rotor.T5"));
        let err = edited("T5 = { value = 0.0,", "T5 = { value = inf,").unwrap_err();
        assert!(matches!(&err, CoeffError::NonFinite { .. }));
    }

    #[test]
    fn inconsistent_mass_is_rejected() {
        let err = edited("weight = { value = 6158.0,", "weight = { value = 7000.0,").unwrap_err();
        assert!(matches!(&err, CoeffError::Invalid { key, .. } if key == "mass.mass"), "{err}");
    }

    #[test]
    fn garbage_is_a_parse_error() {
        let err = Coefficients::from_toml_str("this is [ not toml", "junk.toml").unwrap_err();
        assert!(matches!(err, CoeffError::Parse { .. }));
    }

    #[test]
    fn written_set_round_trips_and_keeps_comments() {
        let mut c = baseline();
        c.set_scalar("tail_rotor.T4", 17.25).unwrap();
        c.set_scalar("geometry.x_cg", -0.61).unwrap();
        let mut prov = toml::Table::new();
        prov.insert("tool".into(), toml::Value::String("uh1h-fit test".into()));
        let text = c.to_toml_string(&[("provenance", prov)]).unwrap();
        assert!(text.contains("# [RWS code value][HS] T4 = 217.4 N/(m/s)"));
        let back = Coefficients::from_toml_str(&text, "written").unwrap();
        assert_eq!(back.scalar("tail_rotor.T4").unwrap(), 17.25);
        assert_eq!(back.scalar("geometry.x_cg").unwrap(), -0.61);
        assert!(back == c);
        let tool = back.extra("provenance").and_then(|p| p.get("tool")).and_then(|v| v.as_str());
        assert_eq!(tool, Some("uh1h-fit test"));
        assert_eq!(back.differences(&baseline()).len(), 2);
    }

    const T4_SCHEDULE: &str =
        "\n[[schedule]]\nname = \"tail_rotor.T4\"\non = \"airspeed_kt\"\npoints = [0, 60]\nvalues = [13.5, 17.5]\n";

    #[test]
    fn a_scheduled_set_resolves_at_each_airspeed_and_round_trips() {
        let text = format!("{BASELINE_TOML}{T4_SCHEDULE}");
        let c = Coefficients::from_toml_str(&text, "scheduled.toml").unwrap();
        assert!(c.is_scheduled());
        assert_eq!(c.at_airspeed(0.0).unwrap().scalar("tail_rotor.T4").unwrap(), 13.5);
        assert_eq!(c.at_airspeed(30.0).unwrap().scalar("tail_rotor.T4").unwrap(), 15.5);
        assert_eq!(c.at_airspeed(90.0).unwrap().scalar("tail_rotor.T4").unwrap(), 17.5);
        assert!(!c.at_airspeed(60.0).unwrap().is_scheduled());
        // Every other coefficient is the baseline's.
        assert_eq!(c.at_airspeed(60.0).unwrap().differences(&baseline()).len(), 1);
        // Written and read back: the same set, schedule and all; and replaced.
        let moved = c
            .clone()
            .with_schedule(Schedule::new("tail_rotor.T4", vec![0.0, 60.0], vec![14.0, 18.0]).unwrap())
            .unwrap();
        let back = Coefficients::from_toml_str(&moved.to_toml_string(&[]).unwrap(), "written").unwrap();
        assert!(back == moved);
        assert_eq!(back.schedules().len(), 1);
        assert_eq!(back.scalar("tail_rotor.T4").unwrap(), 14.0);
        let plain =
            Coefficients::from_toml_str(&c.clone().without_schedule("tail_rotor.T4").to_toml_string(&[]).unwrap(), "w")
                .unwrap();
        assert!(!plain.is_scheduled());
    }

    #[test]
    fn bad_schedules_are_named() {
        let with = |s: &str| {
            Coefficients::from_toml_str(
                &format!("{BASELINE_TOML}{}", T4_SCHEDULE.replace("points = [0, 60]", s)),
                "s.toml",
            )
        };
        let cases = [
            ("points = [60, 0]", "increase"),
            ("points = [0]", "two or more points"),
            ("points = [0, 60]\nspeed = 1", "speed"),
        ];
        for (edit, says) in cases {
            let err = with(edit).unwrap_err().to_string();
            assert!(err.contains("s.toml") && err.contains(says), "{edit}: {err}");
        }
        let err = Coefficients::from_toml_str(
            &format!("{BASELINE_TOML}{}", T4_SCHEDULE.replace("tail_rotor.T4", "tail_rotor.T9")),
            "s.toml",
        )
        .unwrap_err();
        assert!(matches!(&err, CoeffError::UnknownKey { key, .. } if key.contains("tail_rotor.T9")), "{err}");
        let err = Coefficients::from_toml_str(
            &format!("{BASELINE_TOML}{}", T4_SCHEDULE.replace("airspeed_kt", "altitude_ft")),
            "s.toml",
        )
        .unwrap_err();
        assert!(err.to_string().contains("airspeed_kt"), "{err}");
        let twice = format!("{BASELINE_TOML}{T4_SCHEDULE}{T4_SCHEDULE}");
        assert!(Coefficients::from_toml_str(&twice, "s.toml").unwrap_err().to_string().contains("twice"));
        // A point at which the set is not valid (a lag constant of zero).
        let bad = T4_SCHEDULE.replace("tail_rotor.T4", "lags.tau_collective").replace("[13.5, 17.5]", "[0.2, 0.0]");
        let err = Coefficients::from_toml_str(&format!("{BASELINE_TOML}{bad}"), "s.toml").unwrap_err().to_string();
        assert!(err.contains("60 kt") && err.contains("lags.tau_collective"), "{err}");
    }

    #[test]
    fn set_rejects_unknown_and_non_finite() {
        let mut c = baseline();
        assert!(c.set_scalar("tail_rotor.T9", 1.0).is_err());
        assert!(c.set_scalar("tail_rotor.T4", f64::NAN).is_err());
        assert!(c.set_scalar("fin.alpha_bands", 1.0).is_err());
    }
}
