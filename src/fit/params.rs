//! The parameters of a fit: model coefficients (shared by every maneuver, hover
//! and forward flight alike), input time delays (shared), measurement biases
//! (global or per maneuver), and per-maneuver offsets of the initial state and of
//! the flown controls.

use super::error::FitError;
use super::spec::{BiasMode, FitSpec, Prior};
use crate::coeffs::Schedule;
use crate::coeffs::schedule::point_weights;
use crate::dynamics::maneuver::ManeuverData;
use crate::record::channels::Channel;
use crate::record::maneuver::Condition;
use crate::system::{Disturbance, ParameterSet, Signals};

/// Where a turbulence intensity of the filter-error method starts, ft/s.
pub const START_SIGMA_FT_S: f64 = 1.0;
/// Its lower bound, ft/s (at zero the cost is flat in it: Q goes with σ²).
pub const MIN_SIGMA_FT_S: f64 = 0.01;

/// What a parameter is.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamKind {
    /// A model coefficient (dotted name) and the coefficients tied to it, with their
    /// ratio to it in the starting set; or one point of a coefficient scheduled on
    /// airspeed.
    Coefficient { name: String, ties: Vec<(String, f64)>, point: Option<SchedulePoint> },
    /// Input time delay of one of the model's inputs.
    Delay { input: usize },
    /// Measurement bias of an output channel, for one maneuver or all.
    Bias { channel: Channel, maneuver: Option<usize> },
    /// Offset of one of the model's initial states in one maneuver.
    InitialCondition { maneuver: usize, state: usize },
    /// Offset of one of the model's inputs over one maneuver: the record's
    /// trim segment is not exactly the aircraft's trim.
    ControlOffset { maneuver: usize, input: usize },
    /// The filter-error method's intensity of one of the model's disturbances
    /// (a gust axis' turbulence, ft/s), shared by the maneuvers of one
    /// condition.
    Turbulence { condition: Condition, maneuvers: Vec<usize>, disturbance: usize },
}

/// One point of a scheduled coefficient: its value there is the parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct SchedulePoint {
    /// Which point.
    pub index: usize,
    /// Airspeeds of all the schedule's points, kt.
    pub points_kt: Vec<f64>,
    /// The point's weight in each maneuver's value (by its condition's airspeed).
    pub weights: Vec<f64>,
}

impl ParamKind {
    /// A model coefficient.
    pub fn is_coefficient(&self) -> bool {
        matches!(self, ParamKind::Coefficient { .. })
    }

    /// A parameter of the model (coefficient, delay) rather than a nuisance
    /// parameter of the record; the convergence test judges their steps.
    pub fn is_model(&self) -> bool {
        matches!(self, ParamKind::Coefficient { .. } | ParamKind::Delay { .. } | ParamKind::Turbulence { .. })
    }

    /// Whether the parameter moves the prediction of maneuver `mi`.
    pub fn moves(&self, mi: usize) -> bool {
        match self {
            ParamKind::Coefficient { point: Some(p), .. } => p.weights.get(mi).is_some_and(|w| *w != 0.0),
            ParamKind::Coefficient { .. } | ParamKind::Delay { .. } => true,
            ParamKind::Bias { maneuver, .. } => maneuver.is_none_or(|m| m == mi),
            ParamKind::InitialCondition { maneuver, .. } | ParamKind::ControlOffset { maneuver, .. } => *maneuver == mi,
            ParamKind::Turbulence { maneuvers, .. } => maneuvers.contains(&mi),
        }
    }

    /// The kind's name in reports and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            ParamKind::Coefficient { .. } => "coefficient",
            ParamKind::Delay { .. } => "delay",
            ParamKind::Bias { .. } => "bias",
            ParamKind::InitialCondition { .. } => "initial_condition",
            ParamKind::ControlOffset { .. } => "control_offset",
            ParamKind::Turbulence { .. } => "turbulence",
        }
    }
}

/// One estimated parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub kind: ParamKind,
    /// Name for reports (`tail_rotor.T4`, `bias.p_rad_s`, `m03.ic.q_rad_s`).
    pub label: String,
    /// Unit of its value (coefficients: the file's).
    pub unit: String,
    pub initial: f64,
    pub lower: f64,
    pub upper: f64,
    pub prior: Option<Prior>,
    /// Finite-difference step.
    pub step: f64,
    /// Typical magnitude, for relative tests.
    pub scale: f64,
}

/// The index of the signal named `name` in `signals` (a state or an input of
/// the model), or the spec's error naming it.
fn signal_index(spec: &FitSpec, what: &str, name: &str, signals: &[crate::system::Signal]) -> Result<usize, FitError> {
    signals.iter().position(|s| s.name == name).ok_or_else(|| {
        FitError::Spec(super::spec::SpecError::Invalid {
            origin: spec.origin.clone(),
            message: format!("`{name}` is not {what} of the model"),
        })
    })
}

/// The name of a disturbance in a parameter's label (`u` of a gust along the
/// body's x axis).
fn disturbance_name(d: &Disturbance) -> &'static str {
    match d {
        Disturbance::Gust { axis } => ["u", "v", "w"].get(*axis).copied().unwrap_or("gust"),
    }
}

/// The parameters of a fit of `maneuvers` with `outputs` by `spec`, from the
/// starting set `base` of a model with the signals `signals`, in their vector
/// order: coefficients, delays, biases, initial-condition offsets, input
/// offsets, disturbance intensities.
// Long: The parameter vector's blocks in their order (coefficients, delays, biases, offsets, intensities); each block's indices follow the one before.
#[allow(clippy::too_many_lines)]
pub fn parameters<S: ParameterSet>(
    spec: &FitSpec,
    base: &S,
    signals: &Signals,
    maneuvers: &[ManeuverData],
    outputs: &[Channel],
) -> Result<Vec<Param>, FitError> {
    let mut params = Vec::new();
    for t in &spec.ties {
        if base.schedule(&t.name).is_some() {
            return Err(FitError::Spec(super::spec::SpecError::Invalid {
                origin: spec.origin.clone(),
                message: format!("`{}` is tied to `{}` but the starting set schedules it", t.name, t.follows),
            }));
        }
    }
    for f in &spec.free {
        let v = base.value(&f.name)?;
        let ties = spec
            .ties
            .iter()
            .filter(|t| t.follows == f.name)
            .map(|t| {
                let tv = base.value(&t.name)?;
                Ok((t.name.clone(), if v != 0.0 { tv / v } else { 0.0 }))
            })
            .collect::<Result<Vec<_>, FitError>>()?;
        let unit = base.unit(&f.name).unwrap_or("").to_string();
        // (a parameter no lower than the simulation's step can fly: a lag)
        let dt = maneuvers.iter().map(|m| m.dt_s).fold(0.0, f64::max);
        let lower = base.lowest_flyable(&f.name, dt).map_or(f.min, |floor| f.min.max(floor));
        let Some(points_kt) = spec.schedule_points(&f.name, base) else {
            let scale = v.abs().max(0.01 * (f.max - f.min));
            params.push(Param {
                kind: ParamKind::Coefficient { name: f.name.clone(), ties, point: None },
                label: f.name.clone(),
                unit,
                initial: v.max(lower),
                lower,
                upper: f.max,
                prior: f.prior,
                step: 1e-4 * scale,
                scale,
            });
            continue;
        };
        // Scheduled: one parameter per point, each starting from the starting set's
        // value there (its schedule's, else its one value).  A tie follows one
        // value, not a schedule.
        if !ties.is_empty() {
            return Err(FitError::Spec(super::spec::SpecError::Invalid {
                origin: spec.origin.clone(),
                message: format!(
                    "`{}` is scheduled (by the starting set) and leads a tie, which follows one value",
                    f.name
                ),
            }));
        }
        let weights: Vec<Vec<f64>> = maneuvers.iter().map(|m| point_weights(&points_kt, m.condition_kt())).collect();
        for (k, &kt) in points_kt.iter().enumerate() {
            // A point no maneuver flies has nothing to fit: it keeps its starting
            // value (see `OutputErrorProblem::coefficients_at`).
            if weights.iter().all(|w| w[k] == 0.0) {
                continue;
            }
            let initial = base.schedule(&f.name).map_or(v, |s| s.at(kt));
            let scale = initial.abs().max(0.01 * (f.max - f.min));
            params.push(Param {
                kind: ParamKind::Coefficient {
                    name: f.name.clone(),
                    ties: Vec::new(),
                    point: Some(SchedulePoint {
                        index: k,
                        points_kt: points_kt.clone(),
                        weights: weights.iter().map(|w| w[k]).collect(),
                    }),
                },
                label: Schedule::point_label(&f.name, kt),
                unit: unit.clone(),
                initial,
                lower: f.min,
                upper: f.max,
                prior: f.prior,
                step: 1e-4 * scale,
                scale,
            });
        }
    }
    let set_delays = base.input_delays_s();
    for (ch, d) in &spec.delays {
        let input = signal_index(spec, "an input", ch.name(), &signals.inputs)?;
        // (the set's own delays start its delays)
        let initial = set_delays.as_ref().map_or(d.initial, |s| s[input].min(d.max));
        params.push(Param {
            kind: ParamKind::Delay { input },
            label: format!("delay.{}", signals.inputs[input].name),
            unit: "s".into(),
            initial,
            lower: 0.0,
            upper: d.max,
            prior: None,
            step: 2e-3,
            scale: 0.05,
        });
    }
    for ch in outputs {
        match spec.biases.get(ch).copied().unwrap_or(BiasMode::None) {
            BiasMode::None => {}
            BiasMode::Global => params.push(bias_param(*ch, None, maneuvers)),
            BiasMode::PerManeuver => {
                for mi in 0..maneuvers.len() {
                    params.push(bias_param(*ch, Some(mi), maneuvers));
                }
            }
        }
    }
    for (mi, md) in maneuvers.iter().enumerate() {
        for s in &spec.initial_conditions {
            let state = signal_index(spec, "a state", s, &signals.states)?;
            let name = signals.states[state].name.as_ref();
            let (step, scale, bound) = if name.ends_with("_ft_s") {
                (1e-3, 1.0, 30.0)
            } else if name.ends_with("_rad_s") {
                (1e-5, 0.01, 0.5)
            } else {
                (1e-5, 0.01, 0.3)
            };
            params.push(Param {
                kind: ParamKind::InitialCondition { maneuver: mi, state },
                label: format!("{}.ic.{name}", md.maneuver.name),
                unit: name.rsplit_once('_').map(|(_, u)| u).unwrap_or("").to_string(),
                initial: 0.0,
                lower: -bound,
                upper: bound,
                prior: None,
                step,
                scale,
            });
        }
    }
    for (mi, md) in maneuvers.iter().enumerate() {
        for ch in &spec.control_offsets {
            let input = signal_index(spec, "an input", ch.name(), &signals.inputs)?;
            params.push(Param {
                kind: ParamKind::ControlOffset { maneuver: mi, input },
                label: format!("{}.offset.{}", md.maneuver.name, signals.inputs[input].name),
                unit: "in".into(),
                initial: 0.0,
                lower: -1.0,
                upper: 1.0,
                prior: None,
                step: 1e-4,
                scale: 0.01,
            });
        }
    }
    // The filter-error method: each disturbance's intensity (the turbulence on
    // each gust axis), per condition (hover's recirculation is not forward
    // flight's gusts).
    if spec.options.method == super::spec::Method::FilterError {
        let mut conditions: Vec<Condition> = Vec::new();
        for md in maneuvers {
            if !conditions.contains(&md.maneuver.condition) {
                conditions.push(md.maneuver.condition);
            }
        }
        for c in conditions {
            let of: Vec<usize> = (0..maneuvers.len()).filter(|&m| maneuvers[m].maneuver.condition == c).collect();
            for (disturbance, d) in signals.disturbances.iter().enumerate() {
                params.push(Param {
                    kind: ParamKind::Turbulence { condition: c, maneuvers: of.clone(), disturbance },
                    label: format!("turbulence.{c}.sigma_{}_ft_s", disturbance_name(d)),
                    unit: "ft/s".into(),
                    initial: START_SIGMA_FT_S,
                    lower: MIN_SIGMA_FT_S,
                    upper: 30.0,
                    prior: None,
                    step: 1e-3,
                    scale: 1.0,
                });
            }
        }
    }
    Ok(params)
}

fn bias_param(ch: Channel, maneuver: Option<usize>, data: &[ManeuverData]) -> Param {
    // A bias is bounded by what a working sensor could be off by (model units).
    let bound = match ch {
        Channel::P | Channel::Q | Channel::R => 0.05,
        Channel::Phi | Channel::Theta => 0.1,
        Channel::Psi => 2.0 * std::f64::consts::PI,
        Channel::Ax | Channel::Ay | Channel::Az => 3.0,
        Channel::Airspeed | Channel::U | Channel::V | Channel::W | Channel::ClimbRate => 15.0,
        Channel::Altitude => 500.0,
        _ => 1.0,
    };
    let label = match maneuver {
        Some(m) => format!("{}.bias.{}", data[m].maneuver.name, ch.name()),
        None => format!("bias.{}", ch.name()),
    };
    let scale = bound * 0.01;
    Param {
        kind: ParamKind::Bias { channel: ch, maneuver },
        label,
        unit: ch.model_unit().to_string(),
        initial: 0.0,
        lower: -bound,
        upper: bound,
        prior: None,
        step: 0.0,
        scale,
    }
}
