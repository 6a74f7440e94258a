//! Flight-test plans for the synthetic generator (TOML, strict).
//!
//! ```toml
//! [aircraft]                     # metadata written into the record (the sheet;
//!                                # the flight is flown with the set's own loading)
//! gross_weight_lb = 6158.0
//! cg_station_in = 139.74
//! tail_number = "SYN-11519"
//! test_date = "2026-12-12"
//!
//! [timing]
//! start_s = 3600.0               # record clock at the first sample
//! trim_s = 4.0                   # steady flight before each input
//! record_s = 12.0                # recorded after the input starts
//! gap_s = 6.0                    # recorder off between test points
//! airspeed_scatter_kt = 1.5      # 1-sigma spread of the flown speed about the nominal
//!
//! [pilot]
//! wander_in = 0.015              # 1-sigma of the hand's wander, in (0: a steady hand)
//! trim_feedback = 0.5            # gain of the pilot's stabilizing feedback in trim (0..1)
//!
//! [[maneuver]]
//! name = "hover-long-step"
//! condition = "hover"            # or "60kt"
//! axis = "longitudinal"          # collective | longitudinal | lateral | pedal
//! kind = "step"                  # step | doublet | 3211 | sweep
//! amplitude_in = 1.0
//! hold_s = 3.0                   # step: held this long, then the pilot recovers
//! pulse_s = 1.0                  # doublet: each half; 3211: the unit pulse
//! # sweep: duration_s = 80.0, f_min_hz = 0.1, f_max_hz = 2.5 (see PlannedManeuver::shape)
//! ```
//!
//! A sweep's data run is as long as it needs (its input plus [`SWEEP_TAIL_S`]),
//! whatever `record_s` says.

use serde::Deserialize;

use crate::state::Axis;

/// Input shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
pub enum Kind {
    #[serde(rename = "step")]
    Step,
    #[serde(rename = "doublet")]
    Doublet,
    #[serde(rename = "3211")]
    Multistep3211,
    /// A piloted frequency sweep (Tischler & Remple ch. 5): two long cycles at the
    /// lowest frequency, then a frequency rising exponentially to the highest.
    #[serde(rename = "sweep")]
    Sweep,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Step => "step",
            Kind::Doublet => "doublet",
            Kind::Multistep3211 => "3211",
            Kind::Sweep => "sweep",
        }
    }
}

/// The record's metadata: what the test team's weight-and-balance sheet says.
/// The flight itself is flown with the coefficient set as given (its own
/// `mass.weight` and `geometry.x_cg`), so a plan whose loading differs from the
/// set's makes a record whose sheet is wrong by that much, as a real one can be:
/// the fit takes the sheet's weight as known and estimates `geometry.x_cg`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aircraft {
    pub gross_weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    pub tail_number: Option<String>,
    pub test_date: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    #[serde(default = "d_start")]
    pub start_s: f64,
    #[serde(default = "d_trim")]
    pub trim_s: f64,
    #[serde(default = "d_record")]
    pub record_s: f64,
    #[serde(default = "d_gap")]
    pub gap_s: f64,
    #[serde(default = "d_scatter")]
    pub airspeed_scatter_kt: f64,
}

fn d_start() -> f64 {
    3600.0
}
fn d_trim() -> f64 {
    4.0
}
fn d_record() -> f64 {
    12.0
}
fn d_gap() -> f64 {
    6.0
}
fn d_scatter() -> f64 {
    1.5
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            start_s: d_start(),
            trim_s: d_trim(),
            record_s: d_record(),
            gap_s: d_gap(),
            airspeed_scatter_kt: d_scatter(),
        }
    }
}

/// The simulated pilot.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PilotSpec {
    /// 1-sigma of the hand's wander, in.
    #[serde(default = "d_wander")]
    pub wander_in: f64,
    /// Gain of the stabilizing feedback during the trim segment (1 = as in recovery).
    #[serde(default = "d_trim_feedback")]
    pub trim_feedback: f64,
}

fn d_wander() -> f64 {
    0.015
}
fn d_trim_feedback() -> f64 {
    0.5
}

impl Default for PilotSpec {
    fn default() -> Self {
        Self { wander_in: d_wander(), trim_feedback: d_trim_feedback() }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedManeuver {
    pub name: String,
    pub condition: crate::record::maneuver::Condition,
    pub axis: Axis,
    pub kind: Kind,
    pub amplitude_in: f64,
    #[serde(default = "d_hold")]
    pub hold_s: f64,
    #[serde(default = "d_pulse")]
    pub pulse_s: f64,
    /// Sweep: length of the input, s.
    #[serde(default = "d_sweep_duration")]
    pub duration_s: f64,
    /// Sweep: the lowest and the highest frequency flown, Hz.
    #[serde(default = "d_f_min")]
    pub f_min_hz: f64,
    #[serde(default = "d_f_max")]
    pub f_max_hz: f64,
}

/// Recorded after a sweep's input ends, s.
pub const SWEEP_TAIL_S: f64 = 4.0;

fn d_sweep_duration() -> f64 {
    80.0
}
fn d_f_min() -> f64 {
    0.1
}
fn d_f_max() -> f64 {
    2.5
}

fn d_hold() -> f64 {
    3.0
}
fn d_pulse() -> f64 {
    1.0
}

/// A plan's `turbulence`: a level's name or σ_w in ft/s.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum TurbulenceSetting {
    Named(String),
    SigmaW(f64),
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    pub aircraft: Option<Aircraft>,
    /// Turbulence flown through every maneuver: `"light"`, `"moderate"`,
    /// `"severe"` (MIL-F-8785C Dryden, [`crate::turbulence`]) or a number, σ_w in
    /// ft/s; none when absent.
    #[serde(default)]
    pub turbulence: Option<TurbulenceSetting>,
    #[serde(default)]
    pub timing: Timing,
    #[serde(default)]
    pub pilot: PilotSpec,
    /// The instruments' errors beyond noise and bias (none by default).
    #[serde(default)]
    pub sensors: SensorErrors,
    pub maneuver: Vec<PlannedManeuver>,
}

/// Instrument errors a plan measures its flight with, beyond each sensor's
/// noise and bias: measured(t) = ±scale · true(t − delay) + bias + noise.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorErrors {
    /// Scale factor per channel, by its name (`q_rad_s = 1.03`).
    #[serde(default)]
    pub scale: std::collections::BTreeMap<String, f64>,
    /// Delay of a topic's samples, by the topic (`"/attitude" = 0.08`), s.
    #[serde(default)]
    pub delay_s: std::collections::BTreeMap<String, f64>,
    /// Channels whose sign the data system flips (`["q_rad_s"]`).
    #[serde(default)]
    pub flip: Vec<String>,
    /// Where the accelerometers are (station, butt line right positive,
    /// waterline; in): their readings are the specific force there, and the
    /// record's metadata says so.
    pub accel_station_in: Option<f64>,
    pub accel_butt_line_in: Option<f64>,
    pub accel_waterline_in: Option<f64>,
}

impl SensorErrors {
    /// The scale factor of `ch` (1 unless given), negative where its sign is flipped.
    pub fn factor(&self, ch: crate::record::channels::Channel) -> f64 {
        let s = self.scale.get(ch.name()).copied().unwrap_or(1.0);
        if self.flip.iter().any(|f| f == ch.name()) { -s } else { s }
    }

    /// The delay of `topic`'s samples, s.
    pub fn delay_of(&self, topic: &str) -> f64 {
        self.delay_s.get(topic).copied().unwrap_or(0.0)
    }

    /// The accelerometers' position, in (all three given).
    pub fn accelerometer_in(&self) -> Option<[f64; 3]> {
        Some([self.accel_station_in?, self.accel_butt_line_in?, self.accel_waterline_in?])
    }

    fn validate(&self) -> Result<(), PlanRule> {
        use crate::record::channels::Channel;
        for name in self.scale.keys().chain(&self.flip) {
            if Channel::from_name(name).is_none() {
                return Err(PlanRule::UnknownChannel(name.clone()));
            }
        }
        for (name, &v) in &self.scale {
            if !(v.is_finite() && (0.5..=2.0).contains(&v)) {
                return Err(PlanRule::Range {
                    field: format!("sensors.scale.{name}"),
                    value: v,
                    lo: 0.5,
                    hi: 2.0,
                    unit: "",
                });
            }
        }
        for (topic, &v) in &self.delay_s {
            if !Channel::TOPICS.contains(&topic.as_str()) {
                return Err(PlanRule::UnknownTopic(topic.clone()));
            }
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(PlanRule::Range {
                    field: format!("sensors.delay_s.\"{topic}\""),
                    value: v,
                    lo: 0.0,
                    hi: 1.0,
                    unit: "s",
                });
            }
        }
        let given = [self.accel_station_in, self.accel_butt_line_in, self.accel_waterline_in];
        if given.iter().any(|v| v.is_some()) && given.iter().any(|v| v.is_none()) {
            return Err(PlanRule::AccelerometerIncomplete);
        }
        Ok(())
    }
}

/// The report's flight test (figures 2-9) plus multistep inputs: steps in all four
/// controls at hover and 60 kt, doublets at hover and 3-2-1-1s at 60 kt.
pub const DEFAULT_PLAN: &str = r#"
[aircraft]
gross_weight_lb = 6158.0
cg_station_in = 139.74
tail_number = "SYN-11519"
test_date = "2026-12-12"

[timing]
start_s = 3600.0
trim_s = 4.0
record_s = 12.0
gap_s = 6.0
airspeed_scatter_kt = 1.5

[[maneuver]]
name = "60kt-long-step"
condition = "60kt"
axis = "longitudinal"
kind = "step"
amplitude_in = 1.0
hold_s = 3.0

[[maneuver]]
name = "60kt-lat-step"
condition = "60kt"
axis = "lateral"
kind = "step"
amplitude_in = 1.0
hold_s = 2.5

[[maneuver]]
name = "60kt-pedal-step"
condition = "60kt"
axis = "pedal"
kind = "step"
amplitude_in = 1.0
hold_s = 3.0

[[maneuver]]
name = "60kt-coll-step"
condition = "60kt"
axis = "collective"
kind = "step"
amplitude_in = 0.5
hold_s = 4.0

[[maneuver]]
name = "hover-long-step"
condition = "hover"
axis = "longitudinal"
kind = "step"
amplitude_in = 1.0
hold_s = 2.0

[[maneuver]]
name = "hover-lat-step"
condition = "hover"
axis = "lateral"
kind = "step"
amplitude_in = 1.0
hold_s = 2.0

[[maneuver]]
name = "hover-pedal-step"
condition = "hover"
axis = "pedal"
kind = "step"
amplitude_in = 1.0
hold_s = 2.0

[[maneuver]]
name = "hover-coll-step"
condition = "hover"
axis = "collective"
kind = "step"
amplitude_in = 0.5
hold_s = 4.0

[[maneuver]]
name = "hover-long-doublet"
condition = "hover"
axis = "longitudinal"
kind = "doublet"
amplitude_in = 0.6
pulse_s = 1.0

[[maneuver]]
name = "hover-lat-doublet"
condition = "hover"
axis = "lateral"
kind = "doublet"
amplitude_in = 0.6
pulse_s = 0.8

[[maneuver]]
name = "hover-pedal-doublet"
condition = "hover"
axis = "pedal"
kind = "doublet"
amplitude_in = 0.5
pulse_s = 1.0

[[maneuver]]
name = "hover-coll-doublet"
condition = "hover"
axis = "collective"
kind = "doublet"
amplitude_in = 0.4
pulse_s = 1.5

[[maneuver]]
name = "60kt-long-3211"
condition = "60kt"
axis = "longitudinal"
kind = "3211"
amplitude_in = 0.5
pulse_s = 0.6

[[maneuver]]
name = "60kt-lat-3211"
condition = "60kt"
axis = "lateral"
kind = "3211"
amplitude_in = 0.5
pulse_s = 0.5

[[maneuver]]
name = "60kt-pedal-3211"
condition = "60kt"
axis = "pedal"
kind = "3211"
amplitude_in = 0.5
pulse_s = 0.6

[[maneuver]]
name = "60kt-coll-3211"
condition = "60kt"
axis = "collective"
kind = "3211"
amplitude_in = 0.4
pulse_s = 0.7
"#;

/// A flight-test plan that cannot be used, naming the plan.
#[derive(Debug, thiserror::Error)]
#[error("plan {origin}: {message}")]
pub struct PlanError {
    pub origin: String,
    pub message: String,
}

impl Plan {
    pub fn default_plan() -> Result<Plan, PlanError> {
        Self::from_toml_str(DEFAULT_PLAN, "the built-in plan")
    }

    pub fn from_toml_str(text: &str, origin: &str) -> Result<Plan, PlanError> {
        let err = |message: String| PlanError { origin: origin.to_string(), message };
        let plan: Plan = toml::from_str(text).map_err(|e| err(crate::io::toml_message(text, &e)))?;
        plan.validate().map_err(|rule| err(rule.to_string()))?;
        Ok(plan)
    }

    /// The plan's turbulence level (none when it names none).
    pub fn turbulence_level(&self) -> Result<crate::turbulence::Level, PlanRule> {
        match &self.turbulence {
            None => Ok(crate::turbulence::Level::None),
            Some(TurbulenceSetting::SigmaW(s)) if s.is_finite() && (0.0..=50.0).contains(s) => {
                Ok(crate::turbulence::Level::SigmaW(*s))
            }
            Some(TurbulenceSetting::SigmaW(s)) => Err(PlanRule::SigmaW(*s)),
            Some(TurbulenceSetting::Named(n)) => {
                crate::turbulence::Level::parse(n).ok_or_else(|| PlanRule::Level(n.clone()))
            }
        }
    }

    fn validate(&self) -> Result<(), PlanRule> {
        self.turbulence_level()?;
        self.sensors.validate()?;
        let range = |field: &str, value: f64, lo: f64, hi: f64, unit: &'static str| -> Result<(), PlanRule> {
            if value.is_finite() && (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(PlanRule::Range { field: field.to_string(), value, lo, hi, unit })
            }
        };
        let t = &self.timing;
        for (name, v, lo) in [("trim_s", t.trim_s, 1.0), ("record_s", t.record_s, 2.0), ("gap_s", t.gap_s, 2.0)] {
            range(&format!("timing.{name}"), v, lo, 600.0, "s")?;
        }
        if !(t.start_s.is_finite() && t.start_s >= 0.0 && t.start_s < 1e9) {
            return Err(PlanRule::Range {
                field: "timing.start_s".into(),
                value: t.start_s,
                lo: 0.0,
                hi: 1e9,
                unit: "s",
            });
        }
        range("timing.airspeed_scatter_kt", t.airspeed_scatter_kt, 0.0, 10.0, "kt")?;
        if self.maneuver.is_empty() {
            return Err(PlanRule::NoManeuver);
        }
        range("pilot.wander_in", self.pilot.wander_in, 0.0, 0.5, "in")?;
        range("pilot.trim_feedback", self.pilot.trim_feedback, 0.0, 2.0, "")?;
        for m in &self.maneuver {
            let of = |e: PlanRule| PlanRule::Maneuver { name: m.name.clone(), rule: Box::new(e) };
            if !(m.amplitude_in.is_finite() && m.amplitude_in != 0.0 && m.amplitude_in.abs() <= 3.0) {
                return Err(of(PlanRule::Amplitude(m.amplitude_in)));
            }
            range("pulse_s", m.pulse_s, 0.2, 5.0, "s").map_err(of)?;
            range("hold_s", m.hold_s, 0.5, t.record_s, "s (record_s)").map_err(of)?;
            if m.kind == Kind::Sweep {
                range("duration_s", m.duration_s, 20.0, 300.0, "s").map_err(of)?;
                // (the detector knows a sweep by its start below 0.33 Hz and its end
                // above 1 Hz)
                range("f_min_hz", m.f_min_hz, 0.02, 0.3, "Hz").map_err(of)?;
                range("f_max_hz", m.f_max_hz, 1.2, 10.0, "Hz").map_err(of)?;
                if 2.0 / m.f_min_hz > 0.6 * m.duration_s {
                    return Err(of(PlanRule::SweepTooShort { f_min_hz: m.f_min_hz, duration_s: m.duration_s }));
                }
            } else if m.input_duration_s() > t.record_s {
                return Err(of(PlanRule::InputTooLong { input_s: m.input_duration_s() }));
            }
        }
        Ok(())
    }
}

/// A rule of a test plan that it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanRule {
    #[error("turbulence = {0}: a σ_w must be in [0, 50] ft/s")]
    SigmaW(f64),
    #[error("turbulence = \"{0}\": not a level (light, moderate, severe, none, or σ_w in ft/s)")]
    Level(String),
    #[error("{field} = {value} must be in [{lo}, {hi}] {unit}")]
    Range { field: String, value: f64, lo: f64, hi: f64, unit: &'static str },
    #[error("no [[maneuver]]")]
    NoManeuver,
    #[error("maneuver `{name}`: {rule}")]
    Maneuver { name: String, rule: Box<PlanRule> },
    #[error("amplitude_in {0} must be non-zero and within 3 in")]
    Amplitude(f64),
    #[error(
        "two cycles at f_min_hz {f_min_hz} take {:.0} s, more than 60 % of duration_s {duration_s}",
        2.0 / f_min_hz
    )]
    SweepTooShort { f_min_hz: f64, duration_s: f64 },
    #[error("the input ({input_s:.1} s) is longer than record_s")]
    InputTooLong { input_s: f64 },
    #[error("sensors: `{0}` is not a channel of the record convention")]
    UnknownChannel(String),
    #[error("sensors: `{0}` is not a topic of the record convention")]
    UnknownTopic(String),
    #[error("sensors: the accelerometers' position needs its station, butt line and waterline")]
    AccelerometerIncomplete,
}

impl PlannedManeuver {
    /// Length of the designed input, s.
    pub fn input_duration_s(&self) -> f64 {
        match self.kind {
            Kind::Step => self.hold_s,
            Kind::Doublet => 2.0 * self.pulse_s,
            Kind::Multistep3211 => 7.0 * self.pulse_s,
            Kind::Sweep => self.duration_s,
        }
    }

    /// Recorded after the input starts, s: the plan's `record_s`, or a sweep's
    /// own length plus [`SWEEP_TAIL_S`].
    pub fn record_s(&self, timing: &Timing) -> f64 {
        match self.kind {
            Kind::Sweep => self.duration_s + SWEEP_TAIL_S,
            _ => timing.record_s,
        }
    }

    /// A sweep's instantaneous frequency at `t` after its start, Hz: two cycles
    /// at `f_min_hz`, then Tischler & Remple's exponential rise (eq. 5.2,
    /// ω = ω_min + C₂ (e^(C₁ τ) − 1)(ω_max − ω_min), C₁ = 4, C₂ = 0.0187, τ the
    /// fraction of the rising part flown) to `f_max_hz` at the input's end.
    pub fn sweep_frequency_hz(&self, t: f64) -> f64 {
        let dwell = 2.0 / self.f_min_hz;
        if t < dwell {
            return self.f_min_hz;
        }
        let tau = ((t - dwell) / (self.duration_s - dwell)).clamp(0.0, 1.0);
        let k = (0.0187 * ((4.0 * tau).exp() - 1.0)).min(1.0);
        self.f_min_hz + k * (self.f_max_hz - self.f_min_hz)
    }

    /// A sweep's phase at `t` after its start, rad (the integral of its frequency).
    fn sweep_phase_rad(&self, t: f64) -> f64 {
        let tau_pi = std::f64::consts::TAU;
        let dwell = 2.0 / self.f_min_hz;
        if t <= dwell {
            return tau_pi * self.f_min_hz * t;
        }
        let span = self.duration_s - dwell;
        let s = (t - dwell).min(span);
        // ∫ C₂ (e^(C₁ σ/span) − 1) dσ = C₂ (span/C₁ (e^(C₁ s/span) − 1) − s)
        let rise = 0.0187 * (span / 4.0 * ((4.0 * s / span).exp() - 1.0) - s);
        tau_pi * (self.f_min_hz * (dwell + s) + (self.f_max_hz - self.f_min_hz) * rise)
    }

    /// The designed input at time `t` after its start (in), with edges rounded over
    /// `rise_s` (a raised cosine, as a hand moves: no corners); 0 after the input ends.
    pub fn shape(&self, t: f64, rise_s: f64) -> f64 {
        let a = self.amplitude_in;
        // A raised-cosine ramp from 0 to 1 over `rise_s`.
        let ramp = |x: f64| 0.5 - 0.5 * (std::f64::consts::PI * (x / rise_s).clamp(0.0, 1.0)).cos();
        // (start, end, level) pieces.
        let p = self.pulse_s;
        let pieces: Vec<(f64, f64, f64)> = match self.kind {
            Kind::Step => vec![(0.0, self.hold_s, a)],
            Kind::Doublet => vec![(0.0, p, a), (p, 2.0 * p, -a)],
            Kind::Multistep3211 => {
                vec![(0.0, 3.0 * p, a), (3.0 * p, 5.0 * p, -a), (5.0 * p, 6.0 * p, a), (6.0 * p, 7.0 * p, -a)]
            }
            Kind::Sweep => {
                // A sine of the sweep's phase, faded in over its first quarter cycle
                // and out over its last second (a pilot does not start or stop on a
                // jump).
                if t <= 0.0 || t >= self.duration_s {
                    return 0.0;
                }
                let fade_in = ramp(t * rise_s / (0.25 / self.f_min_hz));
                let fade_out = ramp((self.duration_s - t) * rise_s);
                return a * fade_in * fade_out * self.sweep_phase_rad(t).sin();
            }
        };
        // Sum of ramped rectangular pulses.
        pieces.iter().map(|&(s, e, level)| level * (ramp(t - s) - ramp(t - e))).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_plan_has_sixteen_maneuvers_at_two_conditions() {
        let p = Plan::default_plan().unwrap();
        assert_eq!(p.maneuver.len(), 16);
        assert_eq!(p.maneuver.iter().filter(|m| m.condition.is_hover()).count(), 8);
        for axis in Axis::ALL {
            assert_eq!(p.maneuver.iter().filter(|m| m.axis == axis).count(), 4);
        }
    }

    #[test]
    fn a_sensors_table_is_checked_against_the_convention() {
        let plan = |sensors: &str| Plan::from_toml_str(&format!("{DEFAULT_PLAN}\n[sensors]\n{sensors}"), "plan.toml");
        let p = plan("scale = { q_rad_s = 1.03 }\nflip = [\"az_m_s2\"]\ndelay_s = { \"/attitude\" = 0.08 }").unwrap();
        use crate::record::channels::Channel;
        assert_eq!(p.sensors.factor(Channel::Q), 1.03);
        assert_eq!(p.sensors.factor(Channel::Az), -1.0);
        assert_eq!(p.sensors.factor(Channel::P), 1.0);
        assert_eq!(p.sensors.delay_of("/attitude"), 0.08);
        for (bad, says) in [
            ("scale = { q_rad = 1.0 }", "q_rad"),
            ("flip = [\"yaw\"]", "yaw"),
            ("delay_s = { \"/ahrs\" = 0.1 }", "/ahrs"),
            ("scale = { q_rad_s = 3.0 }", "sensors.scale.q_rad_s"),
            ("delay_s = { \"/attitude\" = -0.1 }", "/attitude"),
            ("accel_station_in = 150.0", "station, butt line and waterline"),
        ] {
            let err = plan(bad).unwrap_err().to_string();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    #[test]
    fn shapes() {
        let p = Plan::default_plan().unwrap();
        let m3211 = p.maneuver.iter().find(|m| m.kind == Kind::Multistep3211).unwrap();
        let u = m3211.pulse_s;
        assert_eq!(m3211.shape(1.5 * u, 0.1), m3211.amplitude_in);
        assert_eq!(m3211.shape(4.0 * u, 0.1), -m3211.amplitude_in);
        assert_eq!(m3211.shape(5.5 * u, 0.1), m3211.amplitude_in);
        assert_eq!(m3211.shape(6.5 * u, 0.1), -m3211.amplitude_in);
        assert_eq!(m3211.shape(7.0 * u + 0.2, 0.1), 0.0);
        assert_eq!(m3211.shape(-0.1, 0.1), 0.0);
    }

    #[test]
    fn a_sweep_dwells_at_its_lowest_frequency_then_rises_to_its_highest() {
        let text = "[[maneuver]]\nname='s'\ncondition='hover'\naxis='lateral'\nkind='sweep'\namplitude_in=0.5\n\
                    duration_s=70.0";
        let p = Plan::from_toml_str(text, "x").unwrap();
        let m = &p.maneuver[0];
        assert_eq!(m.kind, Kind::Sweep);
        assert_eq!(m.record_s(&p.timing), 70.0 + SWEEP_TAIL_S);
        assert_eq!(m.sweep_frequency_hz(10.0), 0.1);
        assert!((m.sweep_frequency_hz(70.0) - 2.5).abs() < 0.01, "{}", m.sweep_frequency_hz(70.0));
        // The frequency rises monotonically and the phase is its integral.
        let dt = 1e-3;
        let mut phase = 0.0;
        for k in 0..70_000 {
            let t = k as f64 * dt;
            assert!(m.sweep_frequency_hz(t + dt) >= m.sweep_frequency_hz(t));
            phase += std::f64::consts::TAU * m.sweep_frequency_hz(t + 0.5 * dt) * dt;
        }
        assert!((phase - m.sweep_phase_rad(70.0)).abs() < 1e-3, "{phase} {}", m.sweep_phase_rad(70.0));
        // Faded in and out, within its amplitude, zero outside.
        assert_eq!(m.shape(0.0, 0.15), 0.0);
        assert_eq!(m.shape(70.0, 0.15), 0.0);
        assert!((0..7000).all(|k| m.shape(k as f64 * 0.01, 0.15).abs() <= 0.5));
        assert!((m.shape(2.5, 0.15) - 0.5).abs() < 1e-9, "the first peak, a quarter cycle in");
        // Two cycles at 0.1 Hz must fit in 60 % of the duration.
        assert!(Plan::from_toml_str(&text.replace("70.0", "30.0"), "x").is_err());
    }

    #[test]
    fn bad_plans_are_refused() {
        assert!(
            Plan::from_toml_str(
                "[[maneuver]]\nname='a'\ncondition='hover'\naxis='yaw'\nkind='step'\namplitude_in=1.0",
                "x"
            )
            .is_err()
        );
        assert!(
            Plan::from_toml_str(
                "[[maneuver]]\nname='a'\ncondition='hover'\naxis='pedal'\nkind='step'\namplitude_in=1.0\ncolor=1",
                "x"
            )
            .is_err()
        );
        assert!(
            Plan::from_toml_str(
                "[[maneuver]]\nname='a'\ncondition='hover'\naxis='pedal'\nkind='step'\namplitude_in=0.0",
                "x"
            )
            .is_err()
        );
    }
}
