//! Coefficient schedules: a scalar coefficient that takes its own value at each of
//! a few airspeeds, linear between them and held outside them.
//!
//! A set schedules a coefficient with a `[[schedule]]` table:
//!
//! ```toml
//! [[schedule]]
//! name = "tail_rotor.T4"      # a scalar coefficient of the set
//! on = "airspeed_kt"          # the only schedule variable
//! points = [0.0, 60.0]        # airspeeds, kt, strictly increasing (two or more)
//! values = [15.9, 17.5]       # the coefficient's value at each, in its file unit
//! ```
//!
//! A schedule is taken at a *flight condition*: the condition's nominal airspeed
//! (hover 0 kt, `60kt` 60 kt) selects the value, which holds for the whole of a
//! maneuver flown there, as the coefficients of a family of linear models do in
//! model stitching. The model is never built from a set with its schedules
//! unresolved ([`super::Coefficients::at_airspeed`] resolves them), so a scheduled
//! set cannot be flown by mistake as if it had one value.  The scalar's own entry
//! stays in the file (the schema is complete in every set); when the set is read
//! it takes the schedule's first value, whatever the file's text says there.

use serde::Deserialize;

use super::CoeffError;

/// The variable a schedule is taken on.
pub const SCHEDULE_ON: &str = "airspeed_kt";

/// Coefficients that the loading of a flight sets (a weight sheet has one weight
/// and one c.g. per flight): they cannot be scheduled.
pub const NOT_SCHEDULABLE: [&str; 2] = ["mass.weight", "mass.mass"];

/// One scheduled coefficient.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// The coefficient's dotted name.
    pub name: String,
    /// Airspeeds of the points, kt, strictly increasing.
    pub points_kt: Vec<f64>,
    /// The coefficient's value at each point (file unit).
    pub values: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSchedule {
    name: String,
    on: String,
    points: Vec<f64>,
    values: Vec<f64>,
}

/// The weight of each point at airspeed `kt`: linear between neighbouring
/// points, the end point's alone outside them.
pub fn point_weights(points_kt: &[f64], kt: f64) -> Vec<f64> {
    let n = points_kt.len();
    let mut w = vec![0.0; n];
    if n == 0 {
        return w;
    }
    if kt <= points_kt[0] {
        w[0] = 1.0;
    } else if kt >= points_kt[n - 1] {
        w[n - 1] = 1.0;
    } else {
        let i = points_kt.windows(2).position(|p| kt >= p[0] && kt < p[1]).unwrap_or(0);
        let f = (kt - points_kt[i]) / (points_kt[i + 1] - points_kt[i]);
        w[i] = 1.0 - f;
        w[i + 1] = f;
    }
    w
}

/// Why a schedule's shape is not one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    #[error("needs two or more points, has {0}")]
    TooFewPoints(usize),
    #[error("has {points} points and {values} values")]
    Mismatch { points: usize, values: usize },
    #[error("{0} is not finite")]
    NotFinite(f64),
    #[error("points {0:?} must increase strictly")]
    NotIncreasing(Vec<f64>),
    #[error("airspeed {0} kt is negative")]
    Negative(f64),
}

impl Schedule {
    /// Check a schedule's shape: two or more strictly increasing finite points,
    /// one finite value per point.
    pub fn new(name: &str, points_kt: Vec<f64>, values: Vec<f64>) -> Result<Schedule, ScheduleError> {
        if points_kt.len() < 2 {
            return Err(ScheduleError::TooFewPoints(points_kt.len()));
        }
        if points_kt.len() != values.len() {
            return Err(ScheduleError::Mismatch { points: points_kt.len(), values: values.len() });
        }
        if let Some(v) = points_kt.iter().chain(&values).find(|v| !v.is_finite()) {
            return Err(ScheduleError::NotFinite(*v));
        }
        if points_kt.windows(2).any(|w| w[1] <= w[0]) {
            return Err(ScheduleError::NotIncreasing(points_kt));
        }
        if points_kt[0] < 0.0 {
            return Err(ScheduleError::Negative(points_kt[0]));
        }
        Ok(Schedule { name: name.to_string(), points_kt, values })
    }

    /// The value at airspeed `kt`.
    pub fn at(&self, kt: f64) -> f64 {
        point_weights(&self.points_kt, kt).iter().zip(&self.values).map(|(w, v)| w * v).sum()
    }

    /// The label of point `i` in reports: `tail_rotor.T4@60kt`.
    pub fn point_label(name: &str, kt: f64) -> String {
        format!("{name}@{}kt", fmt_kt(kt))
    }

    /// As a TOML table (`[[schedule]]` entry).
    pub(super) fn to_table(&self) -> toml::Table {
        let mut t = toml::Table::new();
        t.insert("name".into(), toml::Value::String(self.name.clone()));
        t.insert("on".into(), toml::Value::String(SCHEDULE_ON.into()));
        let arr = |v: &[f64]| toml::Value::Array(v.iter().map(|&x| toml::Value::Float(x)).collect());
        t.insert("points".into(), arr(&self.points_kt));
        t.insert("values".into(), arr(&self.values));
        t
    }
}

/// An airspeed as a label writes it: `0`, `60`, `42.5`.
pub fn fmt_kt(kt: f64) -> String {
    if kt.fract() == 0.0 { format!("{kt:.0}") } else { format!("{kt}") }
}

/// Parse the `schedule` key of a coefficient file: an array of tables, each naming
/// a scalar coefficient at most once.
pub(super) fn parse(value: &toml::Value, origin: &str) -> Result<Vec<Schedule>, CoeffError> {
    let malformed = |key: String, message: String| CoeffError::Malformed { key, origin: origin.to_string(), message };
    let list = value
        .as_array()
        .ok_or_else(|| malformed("schedule".into(), "expected an array of tables ([[schedule]])".into()))?;
    let mut out: Vec<Schedule> = Vec::new();
    for (i, item) in list.iter().enumerate() {
        let at = format!("[[schedule]] number {}", i + 1);
        if !item.is_table() {
            return Err(malformed(at, "expected a table { name, on, points, values }".into()));
        }
        let raw: RawSchedule =
            item.clone().try_into().map_err(|e: toml::de::Error| malformed(at.clone(), e.message().to_string()))?;
        let key = format!("[[schedule]] {}", raw.name);
        match super::schema::entry(&raw.name) {
            Some(e) if e.kind == super::Kind::Scalar => {}
            _ => {
                return Err(CoeffError::UnknownKey {
                    key: format!("{at}: name = {}", raw.name),
                    origin: origin.to_string(),
                });
            }
        }
        if NOT_SCHEDULABLE.contains(&raw.name.as_str()) {
            return Err(malformed(key, "is set by the flight's loading and cannot be scheduled".into()));
        }
        if raw.on != SCHEDULE_ON {
            return Err(malformed(
                key,
                format!("`on = \"{}\"`: the only schedule variable is \"{SCHEDULE_ON}\"", raw.on),
            ));
        }
        if out.iter().any(|s| s.name == raw.name) {
            return Err(malformed(key, "is scheduled twice".into()));
        }
        out.push(Schedule::new(&raw.name, raw.points, raw.values).map_err(|m| malformed(key, m.to_string()))?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_interpolate_between_points_and_hold_outside() {
        let p = [0.0, 60.0, 100.0];
        assert_eq!(point_weights(&p, -5.0), vec![1.0, 0.0, 0.0]);
        assert_eq!(point_weights(&p, 0.0), vec![1.0, 0.0, 0.0]);
        assert_eq!(point_weights(&p, 30.0), vec![0.5, 0.5, 0.0]);
        assert_eq!(point_weights(&p, 60.0), vec![0.0, 1.0, 0.0]);
        assert_eq!(point_weights(&p, 80.0), vec![0.0, 0.5, 0.5]);
        assert_eq!(point_weights(&p, 140.0), vec![0.0, 0.0, 1.0]);
        let s = Schedule::new("tail_rotor.T4", vec![0.0, 60.0], vec![10.0, 16.0]).unwrap();
        assert_eq!(s.at(0.0), 10.0);
        assert_eq!(s.at(45.0), 14.5);
        assert_eq!(s.at(90.0), 16.0);
    }

    #[test]
    fn malformed_schedules_are_refused() {
        assert!(Schedule::new("x", vec![0.0], vec![1.0]).is_err());
        assert!(Schedule::new("x", vec![0.0, 60.0], vec![1.0]).is_err());
        assert!(Schedule::new("x", vec![60.0, 0.0], vec![1.0, 2.0]).is_err());
        assert!(Schedule::new("x", vec![0.0, 60.0], vec![1.0, f64::NAN]).is_err());
        assert!(Schedule::new("x", vec![-10.0, 60.0], vec![1.0, 2.0]).is_err());
    }
}
