//! Fit specifications (TOML, strict like the coefficient files).
//!
//! ```toml
//! [fit]
//! outputs = ["p_rad_s", "q_rad_s", "r_rad_s", "phi_rad", "theta_rad", "psi_rad", "az_m_s2"]
//! weights = "ml"          # "ml": from the residual covariance, updated between iterations;
//!                         # "fixed": the [weights] table (1/unit of the record channel),
//!                         # read as 1/sigma: the Cramer-Rao bounds take them at their word
//! inputs = "deltas"       # fly the measured inputs as changes from the record's trim on top
//!                         # of the model's trim; "absolute": as measured
//! pre_input_s = 1.0       # trim kept in each window before the input
//! max_window_s = 14.0     # window length from the input onset, at most
//! max_iterations = 100    # a safety net: the maximum-likelihood relaxation on
//!                         # turbulent data takes 40-50
//! drop_insensitive = true # fix coefficients the record cannot see before fitting
//! insensitivity_limit_percent = 10.0
//! correlation_limit = 0.9
//! sensitivities = "variational"  # how dy/dθ is computed, in the iterations
//!                         # and the statistics: "variational" (default): one
//!                         # pass per maneuver through the variational equations;
//!                         # "differences": one simulation per parameter and
//!                         # maneuver (forward in the iterations, two, central,
//!                         # in the statistics); the filter-error method's
//!                         # through its filter, alike
//! domain = "time"         # "frequency": match the model's responses to the
//!                         # record's sweeps (cost J; see `crate::fit::frequency`; the
//!                         # free coefficients, bounds and ties are used, the
//!                         # time-domain options are not); "both": one fit of
//!                         # the time histories and the sweeps' responses
//!                         # together (`fit --domain both`)
//! method = "input_noise"  # output error whose bounds take in the control
//!                         # sensors' noise (read off the record, propagated
//!                         # through the model); "output_error": the controls
//!                         # taken as exact; "filter_error": the filter-error
//!                         # method for flight in turbulence (a Kalman gain per
//!                         # maneuver, the turbulence intensity per condition
//!                         # estimated)
//! input_noise_draws = 64  # noise draws behind the input-noise covariance
//! frequency_weight = 0.5  # with "both": the share of the cost the sweeps'
//!                         # responses carry (each domain's rows weighted by
//!                         # their own maximum-likelihood noise first)
//! frequency_model = "flown"  # the model's responses a frequency-domain fit
//!                         # matches: "flown" through each recorded sweep and
//!                         # identified as the flight is, or "linearised"
//!
//! [[free]]
//! name = "tail_rotor.T4"  # dotted coefficient name, file unit
//! min = 5.0
//! max = 40.0
//! prior = { mean = 14.897, sigma = 5.0 }   # optional Gaussian prior
//!
//! [[tie]]                 # follows its leader in proportion (k2 = k1 tan 20 deg)
//! name = "fin.k2"
//! follows = "fin.k1"
//!
//! [[schedule]]            # a free coefficient with its own value at each airspeed:
//! name = "tail_rotor.T4"  # one parameter per point, linear between them, held
//! on = "airspeed_kt"      # outside; a maneuver takes the value at its condition's
//! points = [0, 60]        # nominal airspeed (hover 0 kt, `60kt` 60 kt); a point
//!                         # no maneuver flies keeps its starting value
//!
//! [biases]                # measurement biases: "none", "global" or "per_maneuver"
//! psi_rad = "per_maneuver"
//!
//! [initial_conditions]    # per-maneuver offsets of the initial state, estimated
//! free = []               # any of p_rad_s q_rad_s r_rad_s u_ft_s v_ft_s w_ft_s phi_rad theta_rad
//!
//! [control_offsets]       # per-maneuver offsets of the flown controls, estimated
//! free = []               # any of collective_in long_cyclic_in lat_cyclic_in pedal_in
//!
//! [delays]                # input time delays, s, estimated (shared by all maneuvers)
//! # lat_cyclic_in = { initial = 0.0, max = 0.2 }
//!
//! [structure]             # the model's structure extensions the fit takes (see
//! extensions = []         # crate::coeffs::structure): "flapping", "inflow",
//!                         # "delay"; each switched on in the starting set if it
//!                         # is not, its parameters freed; a starting set that
//!                         # carries one the list leaves out is an error
//!
//! [maneuvers]             # which maneuvers: names may use `*`; empty = all
//! include = []
//! exclude = []
//! conditions = []         # e.g. ["hover", "60kt"]
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;
use thiserror::Error;

use crate::coeffs::{CoeffError, Extension, Kind, entry};
use crate::record::channels::Channel;
use crate::state::StateId;
use crate::system::ParameterSet;

pub mod options;
pub use options::{BiasMode, Domain, FitOptions, FrequencyModel, Inputs, Method, SensitivityMethod, Weights};

/// The default spec: the coefficients the report adjusted or could not pin.
pub const DEFAULT_SPEC: &str = include_str!("../../../fits/specs/default.toml");

/// Errors of reading a fit spec; each names the spec.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SpecError {
    #[error("cannot read fit spec {path}")]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("fit spec {origin}: {message}")]
    Invalid { origin: String, message: String },
    #[error("fit spec {origin}: {cause}")]
    Schedule { origin: String, cause: ScheduleSpecError },
    #[error("fit spec {origin}: `{name}` starts at {value}, outside its bounds [{min}, {max}]")]
    StartOutOfBounds { origin: String, name: String, value: f64, min: f64, max: f64 },
    #[error("fit spec {origin}")]
    Coefficient {
        origin: String,
        #[source]
        source: CoeffError,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prior {
    pub mean: f64,
    pub sigma: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Free {
    pub name: String,
    pub min: f64,
    pub max: f64,
    pub prior: Option<Prior>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tie {
    pub name: String,
    pub follows: String,
}

/// A free coefficient scheduled on airspeed (see [`crate::coeffs::schedule`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSpec {
    pub name: String,
    pub on: String,
    /// Airspeeds, kt, strictly increasing.
    pub points: Vec<f64>,
}

impl ScheduleSpec {
    /// As the spec's text writes it.
    pub fn to_toml(&self) -> String {
        let points: Vec<String> = self.points.iter().map(|p| crate::coeffs::schedule::fmt_kt(*p)).collect();
        format!("\n[[schedule]]\nname = \"{}\"\non = \"{}\"\npoints = [{}]\n", self.name, self.on, points.join(", "))
    }
}

#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConditions {
    #[serde(default)]
    pub free: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Delay {
    #[serde(default)]
    pub initial: f64,
    #[serde(default = "d_delay_max")]
    pub max: f64,
}

fn d_delay_max() -> f64 {
    0.3
}

#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManeuverSelection {
    #[serde(default)]
    pub include: Vec<String>,
    #[serde(default)]
    pub exclude: Vec<String>,
    #[serde(default)]
    pub conditions: Vec<crate::record::maneuver::Condition>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    fit: FitOptions,
    #[serde(default)]
    free: Vec<Free>,
    #[serde(default)]
    tie: Vec<Tie>,
    #[serde(default)]
    schedule: Vec<ScheduleSpec>,
    #[serde(default)]
    weights: BTreeMap<String, f64>,
    #[serde(default)]
    biases: BTreeMap<String, BiasMode>,
    #[serde(default)]
    initial_conditions: InitialConditions,
    #[serde(default)]
    control_offsets: InitialConditions,
    #[serde(default)]
    delays: BTreeMap<String, Delay>,
    #[serde(default)]
    structure: Option<RawStructure>,
    #[serde(default)]
    maneuvers: ManeuverSelection,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStructure {
    extensions: Vec<String>,
}

/// A validated fit specification.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSpec {
    pub options: FitOptions,
    pub outputs: Vec<Channel>,
    pub free: Vec<Free>,
    pub ties: Vec<Tie>,
    /// Free coefficients scheduled on airspeed.
    pub schedules: Vec<ScheduleSpec>,
    /// Fixed weights per output channel (1 / record unit), for `weights = "fixed"`.
    pub weights: BTreeMap<Channel, f64>,
    pub biases: BTreeMap<Channel, BiasMode>,
    /// The states whose per-maneuver initial offset is estimated, by the
    /// model's names (`q_rad_s`).
    pub initial_conditions: Vec<String>,
    /// The inputs (record channels) whose per-maneuver offset is estimated.
    pub control_offsets: Vec<Channel>,
    /// The inputs (record channels) whose time delay is estimated.
    pub delays: BTreeMap<Channel, Delay>,
    /// The structure extensions the fit takes (`[structure]`; `None`: the
    /// starting set's, parameters held).
    pub structure: Option<Vec<Extension>>,
    pub maneuvers: ManeuverSelection,
    /// Where it came from, and its text (for provenance).
    pub origin: String,
    pub text: String,
}

/// States whose initial value a fit may offset.
pub const IC_STATES: [StateId; 10] = [
    StateId::U,
    StateId::V,
    StateId::W,
    StateId::P,
    StateId::Q,
    StateId::R,
    StateId::Phi,
    StateId::Theta,
    StateId::A1cb,
    StateId::B1cb,
];

impl FitSpec {
    /// The window the fit cuts each maneuver by.
    pub fn window_span(&self) -> crate::dynamics::maneuver::WindowSpan {
        crate::dynamics::maneuver::WindowSpan {
            pre_input_s: self.options.pre_input_s,
            max_window_s: self.options.max_window_s,
        }
    }

    pub fn default_spec() -> Result<FitSpec, SpecError> {
        Self::from_toml_str(DEFAULT_SPEC, "fits/specs/default.toml (built in)")
    }

    pub fn load(path: &std::path::Path) -> Result<FitSpec, SpecError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| SpecError::Io { path: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    // Long: The spec's sections in order, each validated against the ones before (outputs, free coefficients, their bounds).
    #[allow(clippy::too_many_lines)]
    pub fn from_toml_str(text: &str, origin: &str) -> Result<FitSpec, SpecError> {
        let err = |message: String| SpecError::Invalid { origin: origin.to_string(), message };
        let raw: RawSpec = toml::from_str(text).map_err(|e| err(crate::io::toml_message(text, &e)))?;
        let mut outputs = Vec::new();
        for name in &raw.fit.outputs {
            let ch = Channel::from_name(name)
                .filter(|c| !c.is_control())
                .ok_or_else(|| err(format!("`{name}` is not an output channel")))?;
            if outputs.contains(&ch) {
                return Err(err(format!("output {name} is listed twice")));
            }
            outputs.push(ch);
        }
        if outputs.is_empty() {
            return Err(err("fit.outputs is empty".into()));
        }
        let o = &raw.fit;
        for (what, v, lo, hi) in [
            ("fit.pre_input_s", o.pre_input_s, 0.0, 10.0),
            ("fit.max_window_s", o.max_window_s, 1.0, 120.0),
            ("fit.insensitivity_limit_percent", o.insensitivity_limit_percent, 0.0, 1e6),
            ("fit.correlation_limit", o.correlation_limit, 0.0, 1.0),
            ("fit.colored_lag_s", o.colored_lag_s, 0.0, 60.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(err(format!("{what} = {v} must be in [{lo}, {hi}]")));
            }
        }
        if !(o.frequency_weight > 0.0 && o.frequency_weight < 1.0) {
            return Err(err(format!("fit.frequency_weight = {} must be in (0, 1)", o.frequency_weight)));
        }
        if o.input_noise_draws > 10_000 {
            return Err(err(format!("fit.input_noise_draws = {} must be in 0..=10000", o.input_noise_draws)));
        }
        if o.max_iterations == 0 || o.max_iterations > 1000 {
            return Err(err("fit.max_iterations must be in 1..=1000".into()));
        }
        let mut seen = std::collections::BTreeSet::new();
        for f in &raw.free {
            let e = entry(&f.name)
                .ok_or_else(|| err(format!("free coefficient `{}` does not exist (see `uh1h-fit coeffs`)", f.name)))?;
            if e.kind != Kind::Scalar {
                return Err(err(format!("`{}` is not a scalar coefficient", f.name)));
            }
            if !seen.insert(f.name.clone()) {
                return Err(err(format!("`{}` is freed twice", f.name)));
            }
            if !(f.min.is_finite() && f.max.is_finite() && f.min < f.max) {
                return Err(err(format!("`{}`: bounds [{}, {}] must be finite with min < max", f.name, f.min, f.max)));
            }
            if let Some(p) = f.prior
                && !(p.mean.is_finite() && p.sigma.is_finite() && p.sigma > 0.0)
            {
                return Err(err(format!("`{}`: prior needs a finite mean and a positive sigma", f.name)));
            }
        }
        for t in &raw.tie {
            for n in [&t.name, &t.follows] {
                if entry(n).is_none_or(|e| e.kind != Kind::Scalar) {
                    return Err(err(format!(
                        "tie `{}` follows `{}`: `{n}` is not a scalar coefficient",
                        t.name, t.follows
                    )));
                }
            }
            if seen.contains(&t.name) {
                return Err(err(format!("`{}` is both free and tied", t.name)));
            }
        }
        let mut scheduled = std::collections::BTreeSet::new();
        for sc in &raw.schedule {
            check_schedule(sc, &raw.free, &raw.tie)
                .map_err(|cause| SpecError::Schedule { origin: origin.to_string(), cause })?;
            if !scheduled.insert(sc.name.clone()) {
                return Err(err(format!("schedule `{}` is given twice", sc.name)));
            }
        }
        let mut weights = BTreeMap::new();
        for (k, v) in &raw.weights {
            let ch = Channel::from_name(k).ok_or_else(|| err(format!("weights: `{k}` is not a channel")))?;
            if !(v.is_finite() && *v > 0.0) {
                return Err(err(format!("weights.{k} must be positive")));
            }
            weights.insert(ch, *v);
        }
        if o.weights == Weights::Fixed {
            for ch in &outputs {
                if !weights.contains_key(ch) {
                    return Err(err(format!("weights = \"fixed\" needs a weight for output {ch}")));
                }
            }
        }
        let mut biases = BTreeMap::new();
        for (k, v) in &raw.biases {
            let ch = Channel::from_name(k).ok_or_else(|| err(format!("biases: `{k}` is not a channel")))?;
            if !outputs.contains(&ch) {
                return Err(err(format!("biases: {k} is not among fit.outputs")));
            }
            biases.insert(ch, *v);
        }
        let mut ics = Vec::new();
        for s in &raw.initial_conditions.free {
            let id = StateId::from_name(s).filter(|id| IC_STATES.contains(id)).ok_or_else(|| {
                let names: Vec<&str> = IC_STATES.iter().map(|s| s.name()).collect();
                err(format!("initial_conditions: `{s}` is not one of {}", names.join(", ")))
            })?;
            ics.push(id.name().to_string());
        }
        let control_axis = |s: &str| Channel::from_name(s).filter(|c| c.is_control());
        let mut control_offsets = Vec::new();
        for s in &raw.control_offsets.free {
            let axis =
                control_axis(s).ok_or_else(|| err(format!("control_offsets: `{s}` is not a control channel")))?;
            if !control_offsets.contains(&axis) {
                control_offsets.push(axis);
            }
        }
        let mut delays = BTreeMap::new();
        for (k, d) in &raw.delays {
            let ch = control_axis(k).ok_or_else(|| err(format!("delays: `{k}` is not a control channel")))?;
            if !(d.initial.is_finite()
                && d.max.is_finite()
                && d.initial >= 0.0
                && d.initial <= d.max
                && d.max > 0.0
                && d.max <= 2.0)
            {
                return Err(err(format!("delays.{k}: need 0 <= initial <= max, 0 < max <= 2 s")));
            }
            delays.insert(ch, *d);
        }
        let mut structure = None;
        if let Some(rs) = &raw.structure {
            let mut list = Vec::new();
            for name in &rs.extensions {
                let e = Extension::from_name(name).ok_or_else(|| {
                    err(format!("structure: `{name}` is not a structure extension (they are {})", Extension::names()))
                })?;
                if !list.contains(&e) {
                    list.push(e);
                }
            }
            structure = Some(list);
        }
        Ok(FitSpec {
            options: raw.fit.clone(),
            outputs,
            free: raw.free,
            ties: raw.tie,
            schedules: raw.schedule,
            weights,
            biases,
            initial_conditions: ics,
            control_offsets,
            delays,
            structure: None,
            maneuvers: raw.maneuvers,
            origin: origin.to_string(),
            text: text.to_string(),
        }
        .with_structure_list(structure))
    }

    /// The spec with the structure extensions `list` (its `[structure]`
    /// replaced; its text says so): their parameters freed within their fit
    /// bounds (the delays as input delays of every control).
    pub fn with_structure(&self, list: &[Extension]) -> FitSpec {
        let mut s = self.clone();
        let names: Vec<&str> = list.iter().map(|e| e.name()).collect();
        s.text = match s.text.parse::<toml_edit::DocumentMut>() {
            Ok(mut doc) => {
                let mut t = toml_edit::Table::new();
                t.insert("extensions", toml_edit::value(toml_edit::Array::from_iter(names.iter().copied())));
                doc.insert("structure", toml_edit::Item::Table(t));
                doc.to_string()
            }
            Err(_) => s.text.clone(),
        };
        s.with_structure_list(Some(list.to_vec()))
    }

    fn with_structure_list(mut self, list: Option<Vec<Extension>>) -> FitSpec {
        use crate::coeffs::structure::{TAU_FLAP, TAU_INFLOW};
        if let Some(list) = &list {
            // (a lag a replaced list no longer takes is no longer free)
            for (e, name) in [(Extension::Flapping, TAU_FLAP), (Extension::Inflow, TAU_INFLOW)] {
                if !list.contains(&e) {
                    self.free.retain(|f| f.name != name);
                }
            }
            for e in list {
                let (min, max) = e.fit_bounds_s();
                match e {
                    Extension::Flapping | Extension::Inflow => {
                        let name = if *e == Extension::Flapping { TAU_FLAP } else { TAU_INFLOW };
                        if !self.free.iter().any(|f| f.name == name) {
                            self.free.push(Free { name: name.to_string(), min, max, prior: None });
                        }
                    }
                    Extension::Delay => {
                        for ch in Channel::CONTROLS {
                            self.delays.entry(ch).or_insert(Delay { initial: 0.0, max });
                        }
                    }
                }
            }
        }
        self.structure = list;
        self
    }

    /// The starting set of a fit by this spec from `base`: the spec's
    /// structure extensions switched on (at their starting values) where the
    /// set does not carry them.  A set carrying an extension that the spec's
    /// `[structure]` leaves out contradicts it: an error naming both.
    pub fn structured_start<S: ParameterSet>(&self, base: &S) -> Result<S, SpecError> {
        let Some(list) = &self.structure else { return Ok(base.clone()) };
        if let Some(e) = base.extensions().into_iter().find(|e| !list.contains(e)) {
            return Err(SpecError::Invalid {
                origin: self.origin.clone(),
                message: format!(
                    "the starting set {} carries the `{e}` structure extension, which the spec's [structure] \
                     extensions ({}) leave out: list it, or start from a set without it",
                    base.origin(),
                    if list.is_empty() {
                        "none".to_string()
                    } else {
                        list.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ")
                    }
                ),
            });
        }
        base.with_extensions(list).map_err(|source| SpecError::Coefficient { origin: self.origin.clone(), source })
    }

    /// The spec with free coefficient `name` scheduled on airspeed at `points_kt`
    /// (replacing a schedule it had); its text says so, for the provenance.
    pub fn with_schedule(&self, name: &str, points_kt: &[f64]) -> Result<FitSpec, SpecError> {
        let sc = ScheduleSpec {
            name: name.to_string(),
            on: crate::coeffs::schedule::SCHEDULE_ON.to_string(),
            points: points_kt.to_vec(),
        };
        check_schedule(&sc, &self.free, &self.ties)
            .map_err(|cause| SpecError::Schedule { origin: self.origin.clone(), cause })?;
        let mut s = self.clone();
        s.schedules.retain(|o| o.name != name);
        s.text.push_str(&sc.to_toml());
        s.schedules.push(sc);
        Ok(s)
    }

    /// The schedule points of free coefficient `name`: the spec's, else those of
    /// the starting set's own schedule (a scheduled set stays scheduled).
    pub fn schedule_points<S: ParameterSet>(&self, name: &str, start: &S) -> Option<Vec<f64>> {
        self.schedules
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.points.clone())
            .or_else(|| start.schedule(name).map(|s| s.points_kt.clone()))
    }

    /// Check the free coefficients' starting values lie within their bounds.
    pub fn check_start<S: ParameterSet>(&self, c: &S) -> Result<(), SpecError> {
        for f in &self.free {
            let v =
                c.value(&f.name).map_err(|source| SpecError::Coefficient { origin: self.origin.clone(), source })?;
            let scheduled = c.schedule(&f.name).map(|s| s.values.clone()).unwrap_or_default();
            if let Some(&v) = scheduled.iter().find(|v| **v < f.min || **v > f.max) {
                return Err(SpecError::StartOutOfBounds {
                    origin: self.origin.clone(),
                    name: format!("{} (scheduled)", f.name),
                    value: v,
                    min: f.min,
                    max: f.max,
                });
            }
            if v < f.min || v > f.max {
                return Err(SpecError::StartOutOfBounds {
                    origin: self.origin.clone(),
                    name: f.name.clone(),
                    value: v,
                    min: f.min,
                    max: f.max,
                });
            }
        }
        Ok(())
    }
}

/// Why a schedule of a spec is not one.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScheduleSpecError {
    #[error("schedule `{0}`: only a free coefficient can be scheduled")]
    NotFree(String),
    #[error("schedule `{0}`: it leads a tie, which follows one value")]
    LeadsTie(String),
    #[error(
        "schedule `{name}`: `on = \"{on}\"`: the only schedule variable is \"{}\"",
        crate::coeffs::schedule::SCHEDULE_ON
    )]
    Variable { name: String, on: String },
    #[error("schedule `{name}`: {source}")]
    Shape {
        name: String,
        #[source]
        source: crate::coeffs::schedule::ScheduleError,
    },
}

/// Check a schedule of the spec: a free coefficient, not the leader of a tie, on
/// airspeed, at two or more increasing airspeeds.
fn check_schedule(sc: &ScheduleSpec, free: &[Free], ties: &[Tie]) -> Result<(), ScheduleSpecError> {
    if !free.iter().any(|f| f.name == sc.name) {
        return Err(ScheduleSpecError::NotFree(sc.name.clone()));
    }
    if ties.iter().any(|t| t.follows == sc.name) {
        return Err(ScheduleSpecError::LeadsTie(sc.name.clone()));
    }
    if sc.on != crate::coeffs::schedule::SCHEDULE_ON {
        return Err(ScheduleSpecError::Variable { name: sc.name.clone(), on: sc.on.clone() });
    }
    crate::coeffs::Schedule::new(&sc.name, sc.points.clone(), vec![0.0; sc.points.len()])
        .map(|_| ())
        .map_err(|source| ScheduleSpecError::Shape { name: sc.name.clone(), source })
}

/// Glob match of a name (a maneuver's, a file's): `*` any run of characters,
/// `?` any one character.
pub fn glob(pattern: &str, name: &str) -> bool {
    fn rec(p: &[char], n: &[char]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some('*'), _) => rec(&p[1..], n) || (!n.is_empty() && rec(p, &n[1..])),
            (Some('?'), Some(_)) => rec(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => rec(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    rec(&p, &n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coeffs::Coefficients;

    #[test]
    fn default_spec_frees_the_thirteen_coefficients() {
        let s = FitSpec::default_spec().unwrap();
        let names: Vec<&str> = s.free.iter().map(|f| f.name.as_str()).collect();
        for n in [
            "tail_rotor.T4",
            "main_rotor.constants.R6",
            "lags.tau_control_axis",
            "lags.tau_collective",
            "lags.tau_tail_collective",
            "stabilizer_bar.K_B",
            "stabilizer_bar.tau_B",
            "fuselage.M1",
            "fuselage.N1",
            "fin.k1",
            "stabilizer.H1",
            "geometry.x_cg",
            "geometry.l_H",
        ] {
            assert!(names.contains(&n), "{n}");
        }
        assert_eq!(s.free.len(), 13);
        s.check_start(&Coefficients::baseline().unwrap()).unwrap();
    }

    #[test]
    fn bad_specs_are_refused_with_the_key() {
        let base = DEFAULT_SPEC;
        for (from, to, needle) in [
            ("name = \"tail_rotor.T4\"", "name = \"tail_rotor.T44\"", "tail_rotor.T44"),
            ("max_iterations = 100", "max_iterations = 100\ncolour = 1", "colour"),
            ("\"p_rad_s\",", "\"p_rad_s\", \"roll_rate\",", "roll_rate"),
        ] {
            assert!(base.contains(from), "{from}");
            let e = FitSpec::from_toml_str(&base.replacen(from, to, 1), "t.toml").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("t.toml"), "{e}");
        }
    }

    #[test]
    fn globs() {
        assert!(glob("m0*", "m01-hover"));
        assert!(glob("*hover*", "m01-hover-pedal"));
        assert!(!glob("m1*", "m01"));
        assert!(glob("exact", "exact"));
        assert!(glob("tail-?.mcap", "tail-a.mcap"));
        assert!(!glob("tail-?.mcap", "tail-ab.mcap") && !glob("tail-?.mcap", "tail-.mcap"));
        assert!(glob("tail-?.mcap", "tail-é.mcap"), "one character, not one byte");
    }

    #[test]
    fn a_structure_frees_its_parameters_and_is_checked_against_the_set() {
        use crate::coeffs::structure::{TAU_FLAP, TAU_INFLOW};
        let text = format!("{DEFAULT_SPEC}\n[structure]\nextensions = [\"flapping\", \"delay\"]\n");
        let s = FitSpec::from_toml_str(&text, "s.toml").unwrap();
        assert_eq!(s.structure, Some(vec![Extension::Flapping, Extension::Delay]));
        let f = s.free.iter().find(|f| f.name == TAU_FLAP).unwrap();
        assert_eq!((f.min, f.max), Extension::Flapping.fit_bounds_s());
        assert_eq!(s.delays.len(), 4);
        // Replaced: the lag of the extension left out is no longer free, and the
        // text (the provenance) says the new list.
        let r = s.with_structure(&[Extension::Inflow]);
        assert!(!r.free.iter().any(|f| f.name == TAU_FLAP) && r.free.iter().any(|f| f.name == TAU_INFLOW));
        assert_eq!(FitSpec::from_toml_str(&r.text, "r").unwrap().structure, Some(vec![Extension::Inflow]));
        // The starting set gets the extensions; one that carries another is refused.
        let start = r.structured_start(&Coefficients::baseline().unwrap()).unwrap();
        assert_eq!(start.structure().tau_inflow_s, Some(Extension::Inflow.start_s()));
        let flapping = Coefficients::baseline()
            .unwrap()
            .with_structure(crate::coeffs::Structure { tau_flap_s: Some(0.1), ..Default::default() })
            .unwrap();
        let e = r.structured_start(&flapping).unwrap_err().to_string();
        assert!(e.contains("`flapping`") && e.contains("inflow"), "{e}");
        let e = FitSpec::from_toml_str(&format!("{DEFAULT_SPEC}\n[structure]\nextensions = [\"wake\"]\n"), "w.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("wake") && e.contains("w.toml"), "{e}");
    }
}
