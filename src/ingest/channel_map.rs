//! Channel maps: which topic and field (MCAP) or column (CSV) feeds each canonical
//! channel, in which unit, with which scale and offset.
//!
//! A map is a TOML file:
//!
//! ```toml
//! [time]                      # CSV only (defaults shown)
//! column = "time_s"
//! unit = "s"                  # s, ms, us, ns
//!
//! [[channel]]
//! name = "p_rad_s"            # canonical channel (../shared/flight-record.md)
//! topic = "/imu/data"         # MCAP topic ...
//! field = "angular_velocity.x"    # ... and dotted field (JSON or CDR message)
//! unit = "rad/s"              # the source's unit
//! scale = 1.0                 # value = raw * scale + offset, then unit conversion
//! offset = 0.0
//!
//! [[channel]]
//! name = "collective_in"
//! column = "COLL_POS"         # CSV column
//! unit = "%"                  # percent of full throw from the low stop
//! ```
//!
//! Channels the map does not name are read from the record convention (their own
//! names as fields of the convention's topics, or as CSV columns, in its units).
//!
//! A field is a path into the message ([`super::ros::FieldPath`]): `a.b.c`; an
//! array element, `axes[2]`; an element selected through a sibling array of
//! names, `position[name == 'collective']`; and for any quaternion field of a ROS
//! 2 message, its ZYX Euler angles `orientation.roll`, `.pitch`, `.yaw`.  JSON
//! messages take dotted paths only.  A ROS 2 channel's samples are stamped with
//! the message's `log_time`, or with its `header.stamp` with `time = "header"`
//! (every channel of one topic alike).
//!
//! ```toml
//! [markers]                   # where the maneuver markers are (defaults shown)
//! topic = "/maneuver"         # JSON messages, or std_msgs/msg/String ...
//! field = "data"              # ... whose `data` is the JSON marker
//! ```
//!
//! Unknown keys are errors.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::IngestError;
use super::ros::FieldPath;
use crate::record::channels::Channel;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    time: Option<TimeSpec>,
    markers: Option<MarkerSpec>,
    #[serde(default)]
    channel: Vec<RawEntry>,
}

/// Where the maneuver markers are in an MCAP file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerSpec {
    #[serde(default = "default_marker_topic")]
    pub topic: String,
    /// The string field holding the JSON marker, in a ROS 2 message.
    #[serde(default = "default_marker_field")]
    pub field: String,
}

fn default_marker_topic() -> String {
    "/maneuver".into()
}

fn default_marker_field() -> String {
    "data".into()
}

impl Default for MarkerSpec {
    fn default() -> Self {
        Self { topic: default_marker_topic(), field: default_marker_field() }
    }
}

/// Which time stamps a topic's samples take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stamp {
    /// The MCAP message's `log_time`.
    #[default]
    LogTime,
    /// The ROS 2 message's `header.stamp`.
    Header,
}

/// The CSV time column.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    #[serde(default = "default_time_column")]
    pub column: String,
    #[serde(default = "default_time_unit")]
    pub unit: String,
}

fn default_time_column() -> String {
    "time_s".into()
}

fn default_time_unit() -> String {
    "s".into()
}

impl Default for TimeSpec {
    fn default() -> Self {
        Self { column: default_time_column(), unit: default_time_unit() }
    }
}

impl TimeSpec {
    /// Nanoseconds per unit of the time column.
    pub fn ns_per_unit(&self) -> Option<i64> {
        match self.time_unit() {
            "s" => Some(1_000_000_000),
            "ms" => Some(1_000_000),
            "us" => Some(1_000),
            "ns" => Some(1),
            _ => None,
        }
    }

    fn time_unit(&self) -> &str {
        self.unit.trim()
    }

    /// Seconds per unit of the time column.
    pub fn seconds_per_unit(&self) -> Option<f64> {
        match self.unit.trim() {
            "s" => Some(1.0),
            "ms" => Some(1e-3),
            "us" => Some(1e-6),
            "ns" => Some(1e-9),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    name: String,
    topic: Option<String>,
    field: Option<String>,
    column: Option<String>,
    unit: String,
    #[serde(default = "one")]
    scale: f64,
    #[serde(default)]
    offset: f64,
    #[serde(default)]
    time: Stamp,
}

fn one() -> f64 {
    1.0
}

/// Where one channel comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// MCAP topic and field path.
    pub topic: String,
    pub field: FieldPath,
    /// The time stamps of the topic's samples.
    pub time: Stamp,
    /// CSV column.
    pub column: String,
    pub unit: String,
    pub scale: f64,
    pub offset: f64,
    /// True when the entry came from a map file (not the convention's default).
    pub mapped: bool,
}

impl Source {
    /// The convention's source of `ch`: the field of its name on its topic,
    /// the column of its name, in its unit.
    pub fn of(ch: Channel) -> Source {
        Source {
            topic: ch.topic().to_string(),
            field: FieldPath {
                text: ch.name().to_string(),
                segments: vec![super::ros::Segment::Field(ch.name().to_string())],
            },
            time: Stamp::LogTime,
            column: ch.name().to_string(),
            unit: ch.unit().to_string(),
            scale: 1.0,
            offset: 0.0,
            mapped: false,
        }
    }

    /// `topic/field` for messages.
    pub fn describe_mcap(&self) -> String {
        format!("{} field {}", self.topic, self.field.text)
    }
}

/// A resolved channel map: a source for every canonical channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelMap {
    pub time: TimeSpec,
    pub markers: MarkerSpec,
    pub sources: BTreeMap<Channel, Source>,
    /// The map file, if any (for messages).
    pub origin: Option<String>,
}

impl Default for ChannelMap {
    /// The record convention of `../shared/flight-record.md`.
    fn default() -> Self {
        let sources = Channel::ALL.iter().map(|&ch| (ch, Source::of(ch))).collect();
        Self { time: TimeSpec::default(), markers: MarkerSpec::default(), sources, origin: None }
    }
}

impl ChannelMap {
    /// Load a map file; channels it does not name keep the convention's source.
    pub fn load(path: &Path) -> Result<Self, IngestError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| IngestError::ChannelMap { path: path.display().to_string(), detail: e.to_string() })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, IngestError> {
        let err = |detail: String| IngestError::ChannelMap { path: origin.to_string(), detail };
        let raw: RawMap = toml::from_str(text).map_err(|e| err(crate::io::toml_message(text, &e)))?;
        let mut map = Self { origin: Some(origin.to_string()), ..Self::default() };
        if let Some(t) = raw.time {
            if t.seconds_per_unit().is_none() {
                return Err(err(format!("time unit `{}` is not one of s, ms, us, ns", t.unit)));
            }
            map.time = t;
        }
        if let Some(m) = raw.markers {
            if m.topic.trim().is_empty() || m.field.trim().is_empty() {
                return Err(err("markers: `topic` and `field` must not be empty".into()));
            }
            map.markers = m;
        }
        let mut seen = std::collections::BTreeSet::new();
        for e in raw.channel {
            // (a name beyond the convention is a channel of its own, for a
            // model the user writes: `alpha_rad`, `elevator_rad`)
            let ch = Channel::of_name(&e.name).ok_or_else(|| {
                err(format!(
                    "`{}` is not a channel name (the convention's, e.g. p_rad_s, or lower-case letters, digits and \
                     `_` with its unit at the end, e.g. alpha_rad)",
                    e.name
                ))
            })?;
            if !seen.insert(ch) {
                return Err(err(format!("channel {ch} is mapped twice")));
            }
            if !(e.scale.is_finite() && e.offset.is_finite()) || e.scale == 0.0 {
                return Err(err(format!("channel {ch}: scale must be finite and non-zero, offset finite")));
            }
            let src = map.sources.entry(ch).or_insert_with(|| Source::of(ch));
            match (&e.topic, &e.column) {
                (Some(_), Some(_)) => return Err(err(format!("channel {ch}: give `topic` or `column`, not both"))),
                (None, None) => return Err(err(format!("channel {ch}: needs a `topic` (MCAP) or a `column` (CSV)"))),
                (Some(topic), None) => {
                    let field =
                        e.field.as_deref().ok_or_else(|| err(format!("channel {ch}: `topic` needs a `field`")))?;
                    src.topic = topic.clone();
                    src.field = FieldPath::parse(field).map_err(|m| err(format!("channel {ch}: {m}")))?;
                    src.time = e.time;
                }
                (None, Some(column)) => {
                    if e.field.is_some() {
                        return Err(err(format!("channel {ch}: `field` goes with `topic`, not `column`")));
                    }
                    if e.time != Stamp::LogTime {
                        return Err(err(format!("channel {ch}: `time` goes with `topic`, not `column`")));
                    }
                    src.column = column.clone();
                }
            }
            src.unit = e.unit;
            src.scale = e.scale;
            src.offset = e.offset;
            src.mapped = true;
            // The unit must at least exist and fit the channel's dimension.
            super::units::conversion(&src.unit, ch, 1.0).map_err(|m| err(format!("channel {ch}: {m}")))?;
        }
        // The channels of one topic share its time stamps.
        let mut stamps: BTreeMap<&str, (Stamp, Channel)> = BTreeMap::new();
        for (ch, src) in &map.sources {
            if let Some((stamp, first)) = stamps.insert(&src.topic, (src.time, *ch))
                && stamp != src.time
            {
                return Err(err(format!(
                    "channels {first} and {ch} of topic {} ask for different time stamps (`time`)",
                    src.topic
                )));
            }
        }
        Ok(map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_convention() {
        let m = ChannelMap::default();
        let p = &m.sources[&Channel::P];
        assert_eq!((p.topic.as_str(), p.field.text.as_str(), p.unit.as_str()), ("/rates", "p_rad_s", "rad/s"));
        assert_eq!(m.sources[&Channel::Airspeed].column, "airspeed_m_s");
    }

    #[test]
    fn entries_override_and_are_checked() {
        let m = ChannelMap::from_toml_str(
            r#"
            [time]
            column = "t"
            unit = "ms"
            [[channel]]
            name = "q_rad_s"
            topic = "/imu"
            field = "angular_velocity.y"
            unit = "rad/s"
            scale = -1.0
            [[channel]]
            name = "collective_in"
            column = "COLL"
            unit = "%"
            "#,
            "test.toml",
        )
        .unwrap();
        assert_eq!(m.time.seconds_per_unit(), Some(1e-3));
        let q = &m.sources[&Channel::Q];
        assert_eq!(q.field.dotted(), Some(vec!["angular_velocity".to_string(), "y".to_string()]));
        assert_eq!(q.scale, -1.0);
        assert!(m.sources[&Channel::CollectiveIn].mapped);
        assert!(!m.sources[&Channel::P].mapped);
    }

    #[test]
    fn bad_maps_are_named() {
        for (text, needle) in [
            ("[[channel]]\nname = \"roll\"\ncolumn = \"x\"\nunit = \"deg\"", "not a channel of the convention"),
            ("[[channel]]\nname = \"Roll Rate\"\ncolumn = \"x\"\nunit = \"deg\"", "not a channel name"),
            ("[[channel]]\nname = \"qbar_pa\"\ncolumn = \"x\"\nunit = \"psf\"", "give its unit as `Pa`"),
            ("[[channel]]\nname = \"p_rad_s\"\ncolumn = \"x\"\nunit = \"deg\"\nunits = 1", "unknown field"),
            ("[[channel]]\nname = \"p_rad_s\"\ncolumn = \"x\"\nunit = \"furlong\"", "unknown unit"),
            ("[[channel]]\nname = \"p_rad_s\"\ntopic = \"/x\"\nunit = \"deg/s\"", "needs a `field`"),
            ("[[channel]]\nname = \"ax_m_s2\"\ncolumn = \"x\"\nunit = \"deg/s\"", "AngularRate"),
        ] {
            let e = ChannelMap::from_toml_str(text, "bad.toml").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("bad.toml"), "{e}");
        }
    }
}
