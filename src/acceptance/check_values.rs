//! The baseline set accepted against the check values of spec §14: trims at hover
//! and 60 kt (6158 lb, sea level, out of ground effect) and the peaks of the
//! step-response table, each to the digits the spec prints (a tolerance of half a
//! unit of the last digit).  The golden trace holds the eight step responses of
//! that table (1 in of cyclic or pedal, 0.5 in of collective, from trim) over 6 s.
//!
//! The values are those of an independent prototype of the same spec (uh1h-model.md
//! §14), not of the report: the report prints no trim table.  The test suite checks
//! more of §14 (flapping, rotor forces, derivatives, modes) directly.

use std::collections::BTreeMap;
use std::path::Path;

use super::golden::{Golden, GoldenTrace};
use super::table::{
    AcceptOptions, Acceptance, AcceptanceError, AcceptedValue, CheckRow, GoldenRef, Kind, coefficients_sha256,
};
use crate::coeffs::Coefficients;
use crate::dynamics::sim::{SimOptions, Step, StepInputs};
use crate::dynamics::trim::{TrimRequest, TrimResult, trim};
use crate::model::Uh1h;
use crate::record::channels::{Channel, FT_S_PER_KT};
use crate::state::Axis;
use crate::tm73254::{simulate_from_trim, state_from};

/// 60 kt, ft/s.
const SIXTY_KT_FT_S: f64 = 60.0 * FT_S_PER_KT;

/// (name, unit, spec §14 value, decimals printed).
const TRIM_VALUES: [(&str, &str, [f64; 2], i32); 10] = [
    ("trim collective_in", "in", [3.87, 2.86], 2),
    ("trim long_cyclic_in", "in", [-0.05, 1.82], 2),
    ("trim lat_cyclic_in", "in", [-0.03, 0.32], 2),
    ("trim pedal_in", "in", [-0.11, 0.70], 2),
    ("trim theta", "deg", [4.54, 3.88], 2),
    ("trim phi", "deg", [0.04, 0.03], 2),
    ("trim thrust", "lb", [6144.0, 6063.0], 0),
    ("trim torque", "ft*lb", [8539.0, 5995.0], 0),
    ("trim lambda", "-", [-0.0322, -0.0170], 4),
    ("trim mu", "-", [0.0, 0.124], 3),
];

/// The step table: (axis, amount in, peak channel, [hover, 60 kt] peak deg/s).
const STEPS: [(Axis, f64, Channel, &str, [f64; 2]); 4] = [
    (Axis::Longitudinal, 1.0, Channel::Q, "pitch rate", [-6.3, -4.4]),
    (Axis::Lateral, 1.0, Channel::P, "roll rate", [9.2, 7.5]),
    (Axis::Pedal, 1.0, Channel::R, "yaw rate", [23.4, 10.0]),
    (Axis::Collective, 0.5, Channel::R, "yaw rate", [5.4, 1.7]),
];

/// Heave-velocity change 2 s after the 0.5 in collective step, ft/s [hover, 60 kt].
const COLLECTIVE_DW_2S: [f64; 2] = [-6.9, -5.3];

const CONDITIONS: [(&str, f64); 2] = [("hover", 0.0), ("60kt", SIXTY_KT_FT_S)];

/// Length of the golden step responses, s, and the step's time in them.
const GOLDEN_S: f64 = 6.0;
const GOLDEN_STEP_AT_S: f64 = 0.5;

fn flight(set_path: &Path, what: String, source: impl std::error::Error + Send + Sync + 'static) -> AcceptanceError {
    AcceptanceError::Flight { set: set_path.display().to_string(), what, source: Box::new(source) }
}

fn trimmed(set_path: &Path, model: &Uh1h, airspeed_ft_s: f64) -> Result<TrimResult, AcceptanceError> {
    let req = if airspeed_ft_s == 0.0 { TrimRequest::hover() } else { TrimRequest::level(airspeed_ft_s) };
    trim(model, &req).map_err(|e| flight(set_path, String::new(), e))
}

/// A check value now, with the spec's value and tolerance: (name, unit, now,
/// spec, tolerance).
type ValueNow = (String, String, f64, f64, f64);

/// The model of `set` at a condition (a scheduled set takes its values there).
fn model_at(set_path: &Path, set: &Coefficients, airspeed_ft_s: f64) -> Result<Uh1h, AcceptanceError> {
    Uh1h::at_condition(set, airspeed_ft_s / FT_S_PER_KT, 0.0).map_err(|e| flight(set_path, String::new(), e))
}

fn values_now(set_path: &Path, set: &Coefficients) -> Result<Vec<ValueNow>, AcceptanceError> {
    let half = |d: i32| 0.5 * 10f64.powi(-d);
    let mut v = Vec::new();
    for (ci, (cond, airspeed)) in CONDITIONS.iter().enumerate() {
        let model = model_at(set_path, set, *airspeed)?;
        let t = trimmed(set_path, &model, *airspeed)?;
        let mr = &t.evaluation.main_rotor;
        let now = [
            t.controls.get(Axis::Collective),
            t.controls.get(Axis::Longitudinal),
            t.controls.get(Axis::Lateral),
            t.controls.get(Axis::Pedal),
            t.state.theta_rad.to_degrees(),
            t.state.phi_rad.to_degrees(),
            mr.thrust_lb,
            mr.torque_ft_lb,
            mr.lambda,
            mr.mu,
        ];
        for ((name, unit, spec, d), x) in TRIM_VALUES.iter().zip(now) {
            v.push((format!("{cond} {name}"), unit.to_string(), x, spec[ci], half(*d)));
        }
        for (axis, amount, ch, what, peaks) in STEPS {
            let traj = step_response(set_path, &model, &t, axis, amount, 2.0)?;
            let k = ch.output_index().unwrap_or(0);
            let peak = traj.outputs.iter().map(|y| y[k]).fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
            v.push((
                format!("{cond} {} step peak {what}", axis.name()),
                "deg/s".into(),
                peak.to_degrees(),
                peaks[ci],
                half(1),
            ));
            if axis == Axis::Collective {
                let dw = traj.states.last().map(|x| state_from(x).w_ft_s).unwrap_or(f64::NAN) - t.state.w_ft_s;
                v.push((format!("{cond} collective step dw at 2 s"), "ft/s".into(), dw, COLLECTIVE_DW_2S[ci], half(1)));
            }
        }
    }
    Ok(v)
}

/// A step from trim at t = 0, `seconds` long at 0.01 s.
fn step_response(
    set_path: &Path,
    model: &Uh1h,
    t: &TrimResult,
    axis: Axis,
    amount_in: f64,
    seconds: f64,
) -> Result<crate::dynamics::sim::Trajectory, AcceptanceError> {
    step_from(set_path, model, t, axis, amount_in, 0.0, seconds)
}

fn step_from(
    set_path: &Path,
    model: &Uh1h,
    t: &TrimResult,
    axis: Axis,
    amount_in: f64,
    step_at_s: f64,
    seconds: f64,
) -> Result<crate::dynamics::sim::Trajectory, AcceptanceError> {
    let inputs = StepInputs::hold(t.controls).with_step(Step { axis, amount_in, t_s: step_at_s });
    let opts = SimOptions::default();
    let n = (seconds / opts.dt_s).round() as usize;
    simulate_from_trim(model, t, &inputs, 0.0, n, &opts)
        .map_err(|e| flight(set_path, format!(" ({} step)", axis.name()), e))
}

/// The golden step responses.
fn golden_now(set_path: &Path, set: &Coefficients, rate_hz: f64) -> Result<Golden, AcceptanceError> {
    let mut traces = Vec::new();
    for (cond, airspeed) in CONDITIONS {
        let model = model_at(set_path, set, airspeed)?;
        let t = trimmed(set_path, &model, airspeed)?;
        for (axis, amount, ..) in STEPS {
            let traj = step_from(set_path, &model, &t, axis, amount, GOLDEN_STEP_AT_S, GOLDEN_S)?;
            let stride = ((1.0 / (rate_hz * 0.01)).round() as usize).max(1);
            traces.push(GoldenTrace {
                maneuver: format!("{cond}-{}-step", axis.name()),
                t_s: traj.t_s.iter().step_by(stride).copied().collect(),
                values: Channel::OUTPUTS
                    .iter()
                    .enumerate()
                    .map(|(k, ch)| traj.outputs.iter().step_by(stride).map(|y| y[k] * ch.record_per_model()).collect())
                    .collect(),
            });
        }
    }
    Ok(Golden {
        channels: Channel::OUTPUTS.iter().map(|c| c.name().to_string()).collect(),
        units: Channel::OUTPUTS.iter().map(|c| c.unit().to_string()).collect(),
        traces,
    })
}

pub(super) fn check(
    set_path: &Path,
    set: &Coefficients,
    acc: &Acceptance,
) -> Result<(Vec<CheckRow>, Golden, Vec<String>), AcceptanceError> {
    let now = values_now(set_path, set)?;
    let mut rows = Vec::new();
    // Every check value of the table must be in the acceptance.
    for (name, ..) in now.iter().filter(|v| !acc.values.contains_key(&v.0)) {
        rows.push(CheckRow::missing(name, "value", "a check value of spec §14 missing from the acceptance"));
    }
    for (name, a) in &acc.values {
        let Some((_, unit, x, ..)) = now.iter().find(|v| &v.0 == name) else {
            rows.push(CheckRow::missing(name, "value", "no such check value now"));
            continue;
        };
        rows.push(CheckRow {
            maneuver: name.clone(),
            channel: unit.clone(),
            quantity: "value".into(),
            accepted: a.accepted,
            now: *x,
            limit: a.tolerance,
            tolerance: format!("|now - accepted| <= {}", a.tolerance),
            pass: (x - a.accepted).abs() <= a.tolerance * (1.0 + 1e-9),
            detail: String::new(),
        });
    }
    Ok((rows, golden_now(set_path, set, acc.golden.rate_hz)?, Vec::new()))
}

/// Accept `set` against spec §14: every value must already be within its
/// tolerance (a set that misses the spec cannot be accepted against it).
pub(super) fn accept(
    set_path: &Path,
    set: &Coefficients,
    opts: &AcceptOptions,
) -> Result<(Acceptance, Golden), AcceptanceError> {
    let now = values_now(set_path, set)?;
    let off: Vec<String> = now
        .iter()
        .filter(|(_, _, x, spec, tol)| (x - spec).abs() > tol * (1.0 + 1e-9))
        .map(|(n, u, x, spec, _)| format!("{n} = {x:.4} {u} (spec {spec})"))
        .collect();
    if !off.is_empty() {
        return Err(AcceptanceError::Accept {
            set: set_path.display().to_string(),
            message: format!("does not meet the check values of spec §14: {}", off.join("; ")),
        });
    }
    let values: BTreeMap<String, AcceptedValue> = now
        .into_iter()
        .map(|(n, unit, _, spec, tolerance)| (n, AcceptedValue { accepted: spec, tolerance, unit }))
        .collect();
    let acc = Acceptance {
        kind: Kind::CheckValues,
        model_version: crate::model::MODEL_VERSION.into(),
        tool: format!("uh1h-fit {}", env!("CARGO_PKG_VERSION")),
        date: crate::io::utc_now_rfc3339(),
        against: "the check values of uh1h-model.md §14 (6158 lb, sea level, OGE)".into(),
        coefficients_sha256: coefficients_sha256(set),
        tolerances: opts.tolerances,
        golden: GoldenRef { path: String::new(), sha256: String::new(), rate_hz: opts.golden_rate_hz },
        record: None,
        metrics: BTreeMap::new(),
        values,
    };
    Ok((acc, golden_now(set_path, set, opts.golden_rate_hz)?))
}
