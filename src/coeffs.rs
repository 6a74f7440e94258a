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
//! `uh1h-fit accept`).

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::Deserialize;
use thiserror::Error;

/// The baseline coefficient set of the report, as committed in `fits/`.
pub const BASELINE_TOML: &str = include_str!("../fits/tm73254-baseline.toml");
/// The name under which the built-in baseline reports itself.
pub const BASELINE_ORIGIN: &str = "fits/tm73254-baseline.toml (built in)";

/// Top-level tables that other modules own; the coefficient loader keeps them as they are.
pub const EXTRA_TABLES: [&str; 2] = ["provenance", "acceptance"];

/// Errors of loading, querying and writing coefficient sets.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CoeffError {
    #[error("cannot read coefficient file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("coefficient file {origin} is not valid TOML: {message}")]
    Parse { origin: String, message: String },
    #[error("unknown key `{key}` in coefficient file {origin}")]
    UnknownKey { key: String, origin: String },
    #[error("missing key `{key}` in coefficient file {origin}")]
    MissingKey { key: String, origin: String },
    #[error("key `{key}` in coefficient file {origin}: unit is \"{found}\", expected \"{expected}\"")]
    UnitMismatch { key: String, origin: String, found: String, expected: String },
    #[error("key `{key}` in coefficient file {origin}: value {value} is not finite")]
    NonFinite { key: String, origin: String, value: f64 },
    #[error("key `{key}` in coefficient file {origin}: {message}")]
    Malformed { key: String, origin: String, message: String },
    #[error("key `{key}` in coefficient file {origin}: {message}")]
    Invalid { key: String, origin: String, message: String },
    #[error("`{name}` is not a scalar coefficient (see `uh1h-fit coeffs` for the list)")]
    NotAScalar { name: String },
    #[error("`{name}` is not an array coefficient")]
    NotAnArray { name: String },
    #[error("cannot set `{name}` to {value}: not finite")]
    SetNonFinite { name: String, value: f64 },
}

/// What kind of TOML item a schema entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `{ value = <number>, unit = "..." }`: a coefficient a fit can free.
    Scalar,
    /// `{ value = [<numbers>], unit = "..." }` of the given length, or any length if `None`.
    Array(Option<usize>),
    /// A plain string (metadata).
    Text,
    /// A plain array of strings (metadata).
    TextArray,
}

/// One entry of the coefficient schema.
#[derive(Debug, Clone, Copy)]
pub struct Entry {
    /// Dotted TOML path, the coefficient's stable name.
    pub name: &'static str,
    /// Unit string the file must carry (empty for text).
    pub unit: &'static str,
    pub kind: Kind,
}

macro_rules! schema {
    ($( $kind:ident $name:literal $($unit:literal)? $(; $len:literal)? ),* $(,)?) => {
        &[ $( schema!(@entry $kind $name $($unit)? $(; $len)?) ),* ]
    };
    (@entry s $name:literal $unit:literal) => { Entry { name: $name, unit: $unit, kind: Kind::Scalar } };
    (@entry a $name:literal $unit:literal ; $len:literal) => { Entry { name: $name, unit: $unit, kind: Kind::Array(Some($len)) } };
    (@entry v $name:literal $unit:literal) => { Entry { name: $name, unit: $unit, kind: Kind::Array(None) } };
    (@entry t $name:literal) => { Entry { name: $name, unit: "", kind: Kind::Text } };
    (@entry l $name:literal) => { Entry { name: $name, unit: "", kind: Kind::TextArray } };
}

/// Every key a coefficient file must carry, with its unit.  The layout and units are
/// those of `../shared/model/tm73254-baseline.toml` (English units as in the report).
pub static SCHEMA: &[Entry] = schema![
    t "meta.model", t "meta.units", t "meta.body_axes", t "meta.spec",
    s "atmosphere.rho" "slug/ft^3",
    s "atmosphere.g" "ft/s^2",
    s "mass.weight" "lb",
    s "mass.weight_vstoland_sim" "lb",
    s "mass.mass" "slug",
    s "mass.ixx" "slug*ft^2",
    s "mass.iyy" "slug*ft^2",
    s "mass.izz" "slug*ft^2",
    s "mass.ixz" "slug*ft^2",
    s "geometry.mast_tilt" "deg",
    s "geometry.hub_station" "in",
    s "geometry.hub_waterline" "in",
    s "geometry.tr_station" "in",
    s "geometry.tr_waterline" "in",
    s "geometry.hs_station" "in",
    s "geometry.vf_station" "in",
    s "geometry.vf_waterline" "in",
    s "geometry.cg_station_fwd_limit" "in",
    s "geometry.cg_station_aft_limit" "in",
    s "geometry.cg_waterline" "in",
    s "geometry.x_cg" "ft",
    s "geometry.l_H" "ft",
    s "geometry.l_TR" "ft",
    s "geometry.h_TR" "ft",
    s "geometry.l_HS" "ft",
    s "geometry.l_VF" "ft",
    s "main_rotor.blades" "-",
    s "main_rotor.radius" "ft",
    s "main_rotor.chord" "ft",
    s "main_rotor.solidity" "-",
    s "main_rotor.disc_area" "ft^2",
    s "main_rotor.lift_slope" "1/rad",
    s "main_rotor.omega" "rad/s",
    s "main_rotor.tip_speed_table2" "ft/s",
    s "main_rotor.precone" "deg",
    s "main_rotor.a0" "rad",
    s "main_rotor.lock_number" "-",
    s "main_rotor.teeter_stop" "deg",
    s "main_rotor.h_force_k_lm2" "-",
    s "main_rotor.torque_rate_terms" "-",
    s "main_rotor.constants.R1" "lb",
    s "main_rotor.constants.R2" "s",
    s "main_rotor.constants.R3" "-",
    s "main_rotor.constants.R4" "s",
    s "main_rotor.constants.R5" "-",
    s "main_rotor.constants.R6" "s",
    s "main_rotor.constants.R7" "s/ft",
    s "main_rotor.constants.R8" "1/lb",
    s "main_rotor.constants.R9" "ft*lb",
    s "main_rotor.drag.delta0" "-",
    s "main_rotor.drag.delta2" "1/lb^2",
    s "inflow.G1" "-",
    s "inflow.diameter" "ft",
    s "inflow.hover_speed_guard" "ft/s",
    s "tail_rotor.radius" "ft",
    s "tail_rotor.chord" "ft",
    s "tail_rotor.solidity" "-",
    s "tail_rotor.tip_speed" "ft/s",
    s "tail_rotor.T1" "s/ft",
    s "tail_rotor.T2" "lb^0.5",
    s "tail_rotor.T3" "lb/rad",
    s "tail_rotor.T4" "lb/(ft/s)",
    s "tail_rotor.T5" "lb/(ft/s)^2",
    s "tail_rotor.theta2_floor" "rad",
    s "fuselage.D1" "lb/(ft/s)^2",
    s "fuselage.D2" "lb/(ft/s)^2",
    s "fuselage.D3" "lb/(ft/s)^2",
    s "fuselage.L1" "lb/(ft/s)^2",
    s "fuselage.Y1" "lb/(ft/s)^2",
    s "fuselage.M1" "ft*lb/(ft/s)^2",
    s "fuselage.N1" "ft*lb/(ft/s)^2",
    s "fuselage.fe1" "ft^2",
    s "fuselage.CL_alpha_with_stab" "1/deg",
    s "fuselage.Cm_alpha_with_stab" "1/deg",
    s "fuselage.CL_alpha_no_stab" "1/deg",
    s "fuselage.Cm_alpha_no_stab" "1/deg",
    s "fuselage.S_ref" "ft^2",
    s "fuselage.l_ref" "ft",
    s "fin.area" "ft^2",
    s "fin.span" "ft",
    s "fin.F1" "lb/(ft/s)^2",
    s "fin.k1" "lb/(ft/s)^2",
    s "fin.k2" "lb/(ft/s)^2",
    a "fin.alpha_bands" "deg"; 4,
    s "stabilizer.area" "ft^2",
    s "stabilizer.span" "ft",
    s "stabilizer.H1" "lb/(ft/s)^2",
    s "stabilizer.H2" "lb/(ft/s)^2",
    s "stabilizer.H4" "lb/(ft/s)^2",
    a "stabilizer.alpha_bands" "deg"; 4,
    v "stabilizer.incidence_schedule.long_stick" "in",
    v "stabilizer.incidence_schedule.incidence" "rad",
    s "controls.C1" "rad/in",
    s "controls.C4" "rad/in",
    s "controls.C5" "rad/in",
    s "controls.C6" "rad/in",
    s "controls.C7" "rad",
    s "controls.A1CL" "rad",
    s "controls.B1CL" "rad",
    s "controls.phi_p" "deg",
    s "controls.phi_p_aircraft" "deg",
    s "controls.collective_travel" "in",
    s "controls.long_stick_travel" "in",
    s "controls.lat_stick_travel" "in",
    s "controls.pedal_travel" "in",
    a "controls.long_cyclic_range" "deg"; 2,
    a "controls.lat_cyclic_range" "deg"; 2,
    a "controls.tr_pitch_range" "deg"; 2,
    s "lags.tau_control_axis" "s",
    s "lags.tau_collective" "s",
    s "lags.tau_tail_collective" "s",
    s "stabilizer_bar.K_mix" "-",
    s "stabilizer_bar.tau_B" "s",
    s "stabilizer_bar.K_B" "s",
    s "stabilizer_bar.output_limit" "rad",
    t "flight_test.aircraft",
    t "flight_test.date",
    l "flight_test.conditions",
    a "flight_test.step_amplitude" "in"; 2,
    s "flight_test.airspeed_level" "ft/s",
    s "flight_test.cg_station" "in",
    a "check_values.hover_controls" "in (dc, de, da, dp)"; 4,
    a "check_values.hover_theta_phi" "deg"; 2,
    a "check_values.hover_thrust_torque" "lb, ft*lb"; 2,
    a "check_values.level60_controls" "in (dc, de, da, dp)"; 4,
    a "check_values.level60_theta_phi" "deg"; 2,
    a "check_values.level60_thrust_torque" "lb, ft*lb"; 2,
];

fn schema_index() -> &'static HashMap<&'static str, usize> {
    static INDEX: OnceLock<HashMap<&'static str, usize>> = OnceLock::new();
    INDEX.get_or_init(|| SCHEMA.iter().enumerate().map(|(i, e)| (e.name, i)).collect())
}

/// The schema entry of a dotted name, if there is one.
pub fn entry(name: &str) -> Option<&'static Entry> {
    schema_index().get(name).map(|&i| &SCHEMA[i])
}

/// The unit of a scalar or array coefficient, as the files carry it.
pub fn unit_of(name: &str) -> Option<&'static str> {
    entry(name).map(|e| e.unit)
}

/// Names of every scalar coefficient, in file order.
pub fn scalar_names() -> impl Iterator<Item = &'static str> {
    SCHEMA.iter().filter(|e| e.kind == Kind::Scalar).map(|e| e.name)
}

/// Names of every array coefficient, in file order.
pub fn array_names() -> impl Iterator<Item = &'static str> {
    SCHEMA.iter().filter(|e| matches!(e.kind, Kind::Array(_))).map(|e| e.name)
}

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

/// The largest document position of a table in `t` (or in it).
fn max_position(t: &toml_edit::Table) -> isize {
    let mut m = t.position().unwrap_or(0);
    for (_, item) in t.iter() {
        match item {
            toml_edit::Item::Table(sub) => m = m.max(max_position(sub)),
            toml_edit::Item::ArrayOfTables(a) => {
                for sub in a.iter() {
                    m = m.max(max_position(sub));
                }
            }
            _ => {}
        }
    }
    m
}

/// Give `t` and its tables consecutive document positions from `next`.
fn renumber(t: &mut toml_edit::Table, next: &mut isize) {
    t.set_position(Some(*next));
    *next += 1;
    for (_, item) in t.iter_mut() {
        match item {
            toml_edit::Item::Table(sub) => renumber(sub, next),
            toml_edit::Item::ArrayOfTables(a) => {
                for sub in a.iter_mut() {
                    renumber(sub, next);
                }
            }
            _ => {}
        }
    }
}

/// Write the small tables two or more levels down an extra table
/// (`[provenance.estimates]` entries, `[acceptance.metrics.<maneuver>]` channel
/// tables) inline, one line each, so a set with hundreds of them stays readable.
fn inline_leaf_tables(table: &mut toml_edit::Table, depth: usize) {
    for (mut key, item) in table.iter_mut() {
        let Some(sub) = item.as_table_mut() else { continue };
        let leaf = sub.iter().all(|(_, v)| v.is_value());
        if leaf && depth >= 1 {
            key.leaf_decor_mut().clear();
            let inline = std::mem::take(sub).into_inline_table();
            *item = toml_edit::Item::Value(toml_edit::Value::InlineTable(inline));
        } else {
            inline_leaf_tables(sub, depth + 1);
        }
    }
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
}

impl PartialEq for Coefficients {
    fn eq(&self, other: &Self) -> bool {
        self.items == other.items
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
        for (key, value) in &table {
            if EXTRA_TABLES.contains(&key.as_str()) {
                extras.insert(key.clone(), value.clone());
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
        let set = Self { items, origin: origin.to_string(), source_text: text.to_string(), extras };
        set.validate()?;
        Ok(set)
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

    /// The value of a scalar coefficient, in the file's unit.
    pub fn scalar(&self, name: &str) -> Result<f64, CoeffError> {
        match schema_index().get(name).map(|&i| &self.items[i]) {
            Some(Item::Scalar(q)) => Ok(q.value),
            _ => Err(CoeffError::NotAScalar { name: name.to_string() }),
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

    /// The set as TOML: the text it was read from, with every changed value
    /// replaced and the extra tables (`provenance`, `acceptance`) replaced by
    /// `extras`: an extra table not given is dropped (a fitted set does not inherit
    /// its starting set's acceptance).  Comments and layout of the source are kept.
    pub fn to_toml_string(&self, extras: &[(&str, toml::Table)]) -> Result<String, CoeffError> {
        let malformed = |key: &str, message: String| CoeffError::Malformed {
            key: key.to_string(),
            origin: self.origin.clone(),
            message,
        };
        let mut doc: toml_edit::DocumentMut =
            self.source_text.parse().map_err(|e: toml_edit::TomlError| malformed("", e.to_string()))?;
        let original = Self::from_toml_str(&self.source_text, &self.origin)?;
        for (name, _, new) in self.differences(&original) {
            let mut parts = name.split('.').peekable();
            let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
            let mut leaf = None;
            while let Some(part) = parts.next() {
                if parts.peek().is_none() {
                    leaf = Some(part);
                    break;
                }
                table = table
                    .get_mut(part)
                    .and_then(|item| item.as_table_like_mut())
                    .ok_or_else(|| malformed(name, "table not found while writing".into()))?;
            }
            let leaf = leaf.ok_or_else(|| malformed(name, "empty name".into()))?;
            let quantity = table
                .get_mut(leaf)
                .and_then(|item| item.as_table_like_mut())
                .ok_or_else(|| malformed(name, "entry not found while writing".into()))?;
            let mut formatted = toml_edit::Value::from(new);
            if let Some(old) = quantity.get("value").and_then(|v| v.as_value()) {
                *formatted.decor_mut() = old.decor().clone();
            }
            quantity.insert("value", toml_edit::Item::Value(formatted));
        }
        for name in EXTRA_TABLES {
            if !extras.iter().any(|(n, _)| *n == name) {
                doc.remove(name);
            }
        }
        for (table_name, table) in extras {
            let text = toml::to_string(&toml::Value::Table(table.clone()))
                .map_err(|e| malformed(table_name, e.to_string()))?;
            let sub: toml_edit::DocumentMut =
                text.parse().map_err(|e: toml_edit::TomlError| malformed(table_name, e.to_string()))?;
            let mut table = sub.as_table().clone();
            inline_leaf_tables(&mut table, 0);
            // After every table already in the document, in the order written.
            let mut next = max_position(doc.as_table()) + 1;
            renumber(&mut table, &mut next);
            let mut item = toml_edit::Item::Table(table);
            if let Some(t) = item.as_table_mut() {
                t.set_implicit(false);
            }
            doc.insert(table_name, item);
        }
        Ok(doc.to_string())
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
        let shared = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/model/tm73254-baseline.toml");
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

    #[test]
    fn set_rejects_unknown_and_non_finite() {
        let mut c = baseline();
        assert!(c.set_scalar("tail_rotor.T9", 1.0).is_err());
        assert!(c.set_scalar("tail_rotor.T4", f64::NAN).is_err());
        assert!(c.set_scalar("fin.alpha_bands", 1.0).is_err());
    }
}
