//! The synthetic flight test: a plan of maneuvers flown from trim by a simulated
//! pilot through a coefficient set, recorded by simulated sensors.
//!
//! No digital UH-1H flight record is public, so this is the project's test
//! material.  What makes it realistic:
//! - every test point starts from trim, and the airspeed flown scatters about the
//!   nominal (a pilot holds 60 kt to a knot or two);
//! - the pilot stabilizes the (unstable) hover during the trim segment, flies the
//!   designed input on one axis with ramped edges, holds the other controls (with
//!   hand wander), and recovers afterwards with attitude feedback through a
//!   neuromuscular lag;
//! - sensors per topic: their own rate, white noise of flight-test size, a fixed
//!   bias per test day, and time-stamp jitter; the recorder is off between points.
//!
//! The same seed gives the same record, byte for byte.

pub mod plan;

use thiserror::Error;

use crate::coeffs::Coefficients;
use rayon::prelude::*;

use crate::coeffs::loading::cg_station_in;
use crate::dynamics::integrate::Method;
use crate::dynamics::sim::SimError;
use crate::dynamics::trim::{TrimError, TrimRequest, trim};
use crate::model::{ModelError, Uh1h};
use crate::record::ManeuverMarker;
use crate::record::channels::{Channel, FT_S_PER_KT};
use crate::record::export::TopicStream;
use crate::rng::Rng;
use crate::state::{Controls, State, StateDot};
use crate::tm73254::system::outputs;
pub use plan::{Kind, Plan, PlannedManeuver};

#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SynthError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("maneuver `{name}`")]
    Trim {
        name: String,
        #[source]
        source: Box<TrimError>,
    },
    #[error("maneuver `{name}`")]
    Sim {
        name: String,
        #[source]
        source: SimError,
    },
    #[error("maneuver `{name}`: condition `{condition}` is not `hover` or an airspeed like `60kt`")]
    Condition { name: String, condition: String },
    #[error("the plan's turbulence: {0}")]
    Turbulence(#[from] plan::PlanRule),
}

/// One sensor group: its topic, rate, noise and bias (record units).
#[derive(Debug, Clone, Copy)]
pub struct Sensor {
    pub topic: &'static str,
    pub rate_hz: f64,
    /// Per channel of the topic (in the order of [`Channel::ALL`]): 1-sigma noise and bias bound.
    pub noise: &'static [(Channel, f64, f64)],
}

/// Flight-test sensor suite (record units: in, rad/s, rad, m/s², m/s, m).
pub const SENSORS: [Sensor; 5] = [
    Sensor {
        topic: "/controls",
        rate_hz: 50.0,
        noise: &[
            (Channel::CollectiveIn, 0.005, 0.02),
            (Channel::LongCyclicIn, 0.005, 0.02),
            (Channel::LatCyclicIn, 0.005, 0.02),
            (Channel::PedalIn, 0.005, 0.02),
        ],
    },
    Sensor {
        topic: "/rates",
        rate_hz: 100.0,
        noise: &[(Channel::P, 0.002, 0.003), (Channel::Q, 0.002, 0.003), (Channel::R, 0.002, 0.003)],
    },
    Sensor {
        topic: "/attitude",
        rate_hz: 50.0,
        noise: &[(Channel::Phi, 0.001, 0.003), (Channel::Theta, 0.001, 0.003), (Channel::Psi, 0.002, 0.01)],
    },
    Sensor {
        topic: "/accelerations",
        rate_hz: 100.0,
        noise: &[(Channel::Ax, 0.05, 0.05), (Channel::Ay, 0.05, 0.05), (Channel::Az, 0.08, 0.08)],
    },
    Sensor {
        topic: "/air_data",
        rate_hz: 10.0,
        noise: &[(Channel::Airspeed, 0.3, 0.3), (Channel::Altitude, 0.5, 2.0), (Channel::ClimbRate, 0.15, 0.05)],
    },
];

/// Time-stamp jitter, 1 sigma, s.
const JITTER_S: f64 = 0.0005;
/// Simulation step of the truth, s (finer than any fit's).
const TRUTH_DT_S: f64 = 0.005;
/// Rise time of the pilot's designed inputs, s.
const RISE_S: f64 = 0.15;
/// Pilot neuromuscular lag on feedback, s.
const PILOT_LAG_S: f64 = 0.2;
/// Hand wander: Ornstein-Uhlenbeck with the plan's sigma and this correlation
/// time (s), smoothed by the hand's own lag ([`HAND_LAG_S`]) so that it has no
/// content a 50 Hz control sensor could not follow.
const WANDER_TAU_S: f64 = 1.2;
/// The hand's lag on wander, s.
const HAND_LAG_S: f64 = 0.15;
/// The pilot's feedback gain on the swept axis during a sweep (1 = as in
/// recovery), on the attitude (or height) alone: slow corrections that keep the
/// aircraft near trim, which the sweep's own frequencies outrun.
pub const SWEEP_ON_AXIS_GAIN: f64 = 0.5;
/// The pilot's feedback gain on the off-axes during a sweep (1 = as in
/// recovery): loose, as test pilots are told to hold them, so that their
/// corrections (a filtered copy of the sweep) stay small.
pub const SWEEP_OFF_AXIS_GAIN: f64 = 0.4;
/// A pilot's remnant on the off-axes through a sweep, 1 sigma (in), and its
/// correlation time (s): the part of their corrections that is not a function
/// of the aircraft's motion.  It is what lets the off-axis inputs be told from
/// the swept one (their corrections alone are a filtered copy of the sweep,
/// and a response cannot be conditioned on a copy of its own input).
pub const SWEEP_REMNANT_IN: f64 = 0.045;
pub const SWEEP_REMNANT_TAU_S: f64 = 0.3;

/// Options of a synthesis.
#[derive(Debug, Clone, Copy)]
pub struct SynthOptions {
    pub seed: u64,
    /// Write `/maneuver` markers (the plan) into the record.
    pub markers: bool,
    /// Perfect sensors: no noise, no bias, no time-stamp jitter (for tests that
    /// compare a record with its truth).
    pub clean: bool,
    /// Multiplies every sensor's noise and bias (1 = flight-test size).
    pub noise_scale: f64,
    /// Draws the sensor noise from its own stream: the same flight (pilot,
    /// airspeeds, biases) seen through a different noise realization, for Monte
    /// Carlo checks of a fit's error bounds.  0 is the seed's own noise.
    pub noise_seed: u64,
    /// Control-position sensors without noise or bias: output error's premise of
    /// known inputs, exactly (the fit's truth tests use it to check its bounds).
    pub exact_inputs: bool,
    /// Turbulence instead of the plan's (`None`: the plan's).
    pub turbulence: Option<crate::turbulence::Level>,
    /// Density altitude flown, ft: the density-proportional constants rescaled
    /// (as [`Uh1h::at_condition`] does) and written to the record's metadata
    /// (`density_altitude_ft`), where the fit takes it from.  0: sea level.
    pub density_altitude_ft: f64,
}

impl SynthOptions {
    /// Flight-test sensors, no markers.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            markers: false,
            clean: false,
            noise_scale: 1.0,
            noise_seed: 0,
            exact_inputs: false,
            turbulence: None,
            density_altitude_ft: 0.0,
        }
    }
}

/// A generated record: sensor streams, metadata, and the plan as flown.
#[derive(Debug, Clone)]
pub struct Synthesis {
    pub streams: Vec<TopicStream>,
    pub metadata: Vec<(String, String)>,
    /// Markers written into the record (empty unless asked for).
    pub markers: Vec<ManeuverMarker>,
    /// What was flown: each maneuver with its input start and run end.
    pub flown: Vec<Flown>,
}

/// One flown test point.
#[derive(Debug, Clone, PartialEq)]
pub struct Flown {
    pub maneuver: PlannedManeuver,
    pub airspeed_ft_s: f64,
    pub run_start_s: f64,
    pub input_start_s: f64,
    pub run_end_s: f64,
    pub trim_controls: Controls,
}

struct Pilot {
    spec: plan::PilotSpec,
    trim: Controls,
    target: State,
    lagged: [f64; 4],
    /// Wander: the Ornstein-Uhlenbeck driver and its smoothed output.
    drift: [f64; 4],
    wander: [f64; 4],
    /// A sweep's off-axis remnant (see [`SWEEP_REMNANT_IN`]).
    remnant: [f64; 4],
}

impl Pilot {
    /// The pilot's controls for the state `x` at `t` after the input start.
    // Arguments: the pilot's inputs at one sample of the flight loop, borrowed from its state.
    #[allow(clippy::too_many_arguments)]
    fn controls(
        &mut self,
        x: &State,
        climb_ft_s: f64,
        t: f64,
        m: &PlannedManeuver,
        rng: &mut Rng,
        dt: f64,
        forward: bool,
    ) -> Controls {
        // Hand wander: Ornstein-Uhlenbeck, then the hand's lag.
        let a = (-dt / WANDER_TAU_S).exp();
        let b = self.spec.wander_in * (1.0 - a * a).sqrt();
        let h = (-dt / HAND_LAG_S).exp();
        for (d, w) in self.drift.iter_mut().zip(self.wander.iter_mut()) {
            *d = a * *d + b * rng.normal();
            *w = h * *w + (1.0 - h) * *d;
        }
        let input_end = m.input_duration_s();
        let recover_from = if m.kind == Kind::Step { input_end } else { input_end + 1.0 };
        let axis = m.axis.index();
        // Feedback gain: gentle in trim, none while the input is flown, firm in
        // recovery.  Through a sweep (a minute or more of an unstable hover) the
        // pilot holds the off-axes as in recovery and keeps the swept axis near
        // trim with slow corrections of their own.
        let sweeping = m.kind == Kind::Sweep && (0.0..recover_from).contains(&t);
        let gain: [f64; 4] = std::array::from_fn(|k| {
            if t < 0.0 {
                self.spec.trim_feedback
            } else if t < recover_from {
                match m.kind {
                    Kind::Sweep if k == axis => SWEEP_ON_AXIS_GAIN,
                    Kind::Sweep => SWEEP_OFF_AXIS_GAIN,
                    _ => 0.0,
                }
            } else {
                1.0
            }
        });
        let fb = pilot_feedback(x, &self.target, climb_ft_s, forward, if sweeping { Some(axis) } else { None });
        let a = (-dt / SWEEP_REMNANT_TAU_S).exp();
        if sweeping {
            // The remnant: broadband, independent of the sweep (drawn only in
            // sweeps, so that other test points keep their random streams).
            let b = (1.0 - a * a).sqrt();
            for (k, r) in self.remnant.iter_mut().enumerate() {
                let draw = rng.normal();
                // (on the collective, half: its detection threshold is lower)
                let sigma = if k == 0 { 0.5 * SWEEP_REMNANT_IN } else { SWEEP_REMNANT_IN };
                *r = if k == axis { 0.0 } else { a * *r + sigma * b * draw };
            }
        } else {
            // After the sweep it dies away (and is nil in every other test point).
            for r in self.remnant.iter_mut() {
                *r *= a;
            }
        }
        let k = (-dt / PILOT_LAG_S).exp();
        for ((lagged, f), gain) in self.lagged.iter_mut().zip(fb).zip(gain) {
            *lagged = k * *lagged + (1.0 - k) * gain * f;
        }
        let mut c = self.trim.to_array();
        for (((c, lagged), wander), remnant) in c.iter_mut().zip(self.lagged).zip(self.wander).zip(self.remnant) {
            *c += lagged + wander + remnant;
        }
        c[axis] += m.shape(t, RISE_S);
        Controls::from_array(c)
    }
}

/// The simulated pilot's stabilizing feedback (in, per control in
/// [`Axis::ALL`] order) on the deviation of `x` from the trim `target`: height and
/// climb on the collective (climb alone in forward flight), attitude and rate on
/// the cyclic and the pedals.  On the `swept` axis of a sweep, the attitude (or
/// height) term alone: no rate damping to fight the sweep's own frequencies.
pub fn pilot_feedback(x: &State, target: &State, climb_ft_s: f64, forward: bool, swept: Option<usize>) -> [f64; 4] {
    let tg = target;
    let mut fb = [
        // collective: hold height in hover, damp climb in forward flight
        if forward { -0.04 * climb_ft_s } else { -0.008 * (x.h_ft - tg.h_ft) - 0.05 * climb_ft_s },
        // longitudinal: nose up -> stick forward
        4.0 * (x.theta_rad - tg.theta_rad) + 2.0 * x.q_rad_s,
        // lateral: right wing down -> stick left
        -3.0 * (x.phi_rad - tg.phi_rad) - 1.5 * x.p_rad_s,
        // pedal: nose-right rate -> left pedal
        -2.5 * x.r_rad_s - 1.0 * (x.psi_rad - tg.psi_rad),
    ];
    if let Some(axis) = swept {
        fb[axis] = [
            -0.008 * (x.h_ft - tg.h_ft),
            4.0 * (x.theta_rad - tg.theta_rad),
            -3.0 * (x.phi_rad - tg.phi_rad),
            // (a heading held more firmly than in recovery: a minute of pedal
            // sweeping rectifies into a steady turn otherwise)
            -3.0 * (x.psi_rad - tg.psi_rad),
        ][axis];
    }
    fb
}

/// Sample time stamps of one sensor over [start, end] with jitter, strictly increasing.
fn stamps(start: f64, end: f64, rate_hz: f64, jitter_s: f64, rng: &mut Rng) -> Vec<f64> {
    let period = 1.0 / rate_hz;
    let n = ((end - start) / period).floor() as usize;
    let mut out: Vec<f64> = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let jitter = (jitter_s * rng.normal()).clamp(-0.4 * period, 0.4 * period);
        let t = (start + i as f64 * period + jitter).clamp(start, end);
        if out.last().is_none_or(|&p| t > p) {
            out.push(t);
        }
    }
    out
}

/// Fly the plan.
// Long: Flies the plan's maneuvers in order, carrying the flight's state, the sensors' noise and the markers from one to the next.
#[allow(clippy::too_many_lines)]
pub fn generate(coeffs: &Coefficients, plan: &Plan, opts: &SynthOptions) -> Result<Synthesis, SynthError> {
    // A scheduled truth is taken at each maneuver's condition; refuse a set that
    // cannot be built at all before anything is flown.
    Uh1h::at_condition(coeffs, 0.0, opts.density_altitude_ft)?;
    let level = match opts.turbulence {
        Some(l) => l,
        None => plan.turbulence_level().map_err(SynthError::Turbulence)?,
    };
    let mut rng = Rng::new(opts.seed);
    // Fixed sensor biases for the whole test day.
    let mut bias_rng = rng.fork(1);
    let biases: Vec<Vec<f64>> =
        SENSORS.iter().map(|s| s.noise.iter().map(|&(_, _, b)| bias_rng.range(-b, b)).collect()).collect();
    let noise_scale = if opts.clean { 0.0 } else { opts.noise_scale };
    let mut streams: Vec<TopicStream> = SENSORS
        .iter()
        .map(|s| TopicStream {
            topic: s.topic.into(),
            fields: s.noise.iter().map(|n| n.0).collect(),
            t_ns: vec![],
            values: vec![],
        })
        .collect();
    // Each maneuver is its own data run: its random stream and its start time are
    // drawn here, in order, and the runs are flown in parallel.
    let steps = |m: &PlannedManeuver| ((plan.timing.trim_s + m.record_s(&plan.timing)) / TRUTH_DT_S).round() as usize;
    let mut starts = Vec::with_capacity(plan.maneuver.len());
    let mut clock = plan.timing.start_s;
    for (k, m) in plan.maneuver.iter().enumerate() {
        starts.push((rng.fork(100 + k as u64), clock));
        clock = clock + steps(m) as f64 * TRUTH_DT_S + plan.timing.gap_s;
    }
    type Run = (Vec<(Vec<u64>, Vec<Vec<f64>>)>, Flown);
    let runs: Vec<Run> = plan
        .maneuver
        .par_iter()
        .zip(starts)
        .map(|(m, (mut mrng, clock))| -> Result<Run, SynthError> {
            let mut samples: Vec<(Vec<u64>, Vec<Vec<f64>>)> = vec![(Vec::new(), Vec::new()); SENSORS.len()];
            let n = steps(m);
            let nominal = m
                .condition
                .nominal_kt()
                .map(|kt| kt * FT_S_PER_KT)
                .ok_or_else(|| SynthError::Condition { name: m.name.clone(), condition: m.condition.to_string() })?;
            let forward = nominal > 0.0;
            // The truth at this condition (a scheduled truth differs between them).
            let model = Uh1h::at_condition(coeffs, nominal / FT_S_PER_KT, opts.density_altitude_ft)?;
            let airspeed = if forward {
                (nominal + plan.timing.airspeed_scatter_kt * FT_S_PER_KT * mrng.normal()).max(10.0)
            } else {
                0.0
            };
            let mut req = if forward { TrimRequest::level(airspeed) } else { TrimRequest::hover() };
            req.altitude_ft = if forward { 1000.0 } else { 500.0 };
            let t = trim(&model, &req).map_err(|e| SynthError::Trim { name: m.name.clone(), source: Box::new(e) })?;
            let mut pilot = Pilot {
                spec: plan.pilot,
                trim: t.controls,
                target: t.state,
                lagged: [0.0; 4],
                drift: [0.0; 4],
                remnant: [0.0; 4],
                wander: [0.0; 4],
            };

            // Turbulence: its own stream, drawn only when flown, so that a calm
            // record stays what it was.
            let mut gust = match level {
                crate::turbulence::Level::None => None,
                l => Some(crate::turbulence::Gust::new(
                    crate::turbulence::Dryden::at(l, req.altitude_ft, airspeed),
                    TRUTH_DT_S,
                    mrng.fork(7001),
                )),
            };
            // Closed-loop truth simulation.
            crate::tm73254::system::check_lags(&model, TRUTH_DT_S)
                .map_err(|what| SynthError::Sim { name: m.name.clone(), source: SimError::Setup(what) })?;
            let mut x = t.state;
            let mut hint = t.evaluation.main_rotor.lambda;
            let mut outs = Vec::with_capacity(n + 1);
            let mut ctrls = Vec::with_capacity(n + 1);
            let mut climb = 0.0;
            let mut env = t.environment;
            // (the accelerometers read the specific force where they are)
            env.accelerometer_in = plan.sensors.accelerometer_in();
            let sim_err = |t_s: f64, source: ModelError| SynthError::Sim {
                name: m.name.clone(),
                source: SimError::Model { t_s, source: crate::system::Fault(Box::new(source)) },
            };
            // The pilot's hand moves continuously: the controls are linear between the
            // pilot's samples, each computed from the state one step earlier (a 5 ms
            // reaction), so the truth has no staircase inputs for a fit to mistake for lag.
            // (held at the controls' stops: a pilot's hand cannot push them further)
            let stops = model.travel;
            let mut u =
                stops.at_stops(pilot.controls(&x, climb, -plan.timing.trim_s, m, &mut mrng, TRUTH_DT_S, forward));
            // The `delay` structure extension: the aircraft flies the pilot's
            // controls (as recorded) this long after they were moved.
            let delay_s = model.input_delay_s;
            let delayed = delay_s.iter().any(|d| *d > 0.0);
            let trim_s = plan.timing.trim_s;
            let controls_at = |hist: &[Controls], ts: f64| -> Controls {
                Controls::from_array(std::array::from_fn(|k| {
                    let pos = ((ts - delay_s[k] + trim_s) / TRUTH_DT_S).max(0.0);
                    let j = (pos.floor() as usize).min(hist.len() - 1);
                    let f = (pos - j as f64).min(1.0);
                    let (a, b) = (hist[j].to_array()[k], hist[(j + 1).min(hist.len() - 1)].to_array()[k]);
                    a + f * (b - a)
                }))
            };
            for i in 0..=n {
                let rel = i as f64 * TRUTH_DT_S - plan.timing.trim_s;
                // (the gust held over each step)
                if let Some(g) = &gust {
                    env.gust_body_ft_s = g.velocity_ft_s();
                }
                ctrls.push(u);
                let flown = if delayed { controls_at(&ctrls, rel) } else { u };
                let e = model.evaluate(&x, &flown, &env, hint).map_err(|s| sim_err(rel, s))?;
                hint = e.main_rotor.lambda;
                climb = e.xdot.h_ft;
                outs.push(outputs(&x, &e));
                if i == n {
                    break;
                }
                let next = pilot.controls(&x, climb, rel + TRUTH_DT_S, m, &mut mrng, TRUTH_DT_S, forward);
                let next = stops.at_stops(next);
                let (ua, ub) = (u.to_array(), next.to_array());
                ctrls.push(next);
                let hist = &ctrls;
                let mut f = |ts: f64, xs: &State| -> Result<StateDot, ModelError> {
                    let us = if delayed {
                        controls_at(hist, ts)
                    } else {
                        let a = ((ts - rel) / TRUTH_DT_S).clamp(0.0, 1.0);
                        Controls::from_array(std::array::from_fn(|k| ua[k] + a * (ub[k] - ua[k])))
                    };
                    let (d, l) = model.derivatives(xs, &us, &env, hint)?;
                    hint = l;
                    Ok(d)
                };
                let advanced = Method::Rk4.advance(&e.xdot, &mut f, rel, &x, TRUTH_DT_S);
                ctrls.pop();
                x = advanced.map_err(|s| sim_err(rel, s))?;
                u = next;
                if let Some(g) = gust.as_mut() {
                    g.step();
                }
                if !x.is_finite() || x.theta_rad.abs() > 1.4 {
                    return Err(SynthError::Sim {
                        name: m.name.clone(),
                        source: SimError::Diverged { t_s: rel, what: "the simulated pilot lost control".into() },
                    });
                }
            }
            let run_start = clock;
            let run_end = clock + n as f64 * TRUTH_DT_S;
            // Sensors sample the truth (linear interpolation between truth steps).
            let value_at = |ts: f64, ch: Channel| -> f64 {
                let pos = ((ts - run_start) / TRUTH_DT_S).clamp(0.0, n as f64);
                let i = (pos.floor() as usize).min(n.saturating_sub(1));
                let f = pos - i as f64;
                let get = |j: usize| match (ch.output_index(), ch.control_axis()) {
                    (Some(o), _) => outs[j][o],
                    (None, Some(axis)) => ctrls[j].get(axis),
                    (None, None) => f64::NAN,
                };
                (get(i) + f * (get(i + 1) - get(i))) * ch.record_per_model()
            };
            for (si, sensor) in SENSORS.iter().enumerate() {
                let mut srng = mrng.fork(1000 + si as u64 + 7919 * opts.noise_seed);
                // The plan's instrument errors: the topic's delay, each channel's
                // scale factor and sign.
                let delay_s = plan.sensors.delay_of(sensor.topic);
                for ts in stamps(run_start, run_end, sensor.rate_hz, if opts.clean { 0.0 } else { JITTER_S }, &mut srng)
                {
                    let row: Vec<f64> = sensor
                        .noise
                        .iter()
                        .zip(&biases[si])
                        .map(|(&(ch, sigma, _), bias)| {
                            let exact = opts.exact_inputs && Channel::CONTROLS.contains(&ch);
                            let e = bias + sigma * srng.normal();
                            let truth = plan.sensors.factor(ch) * value_at(ts - delay_s, ch);
                            let mut v = truth + if exact { 0.0 } else { noise_scale * e };
                            if ch == Channel::Psi {
                                // Headings are recorded wrapped to (-pi, pi].
                                v = (v + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
                            }
                            v
                        })
                        .collect();
                    samples[si].0.push((ts * 1e9).round() as u64);
                    samples[si].1.push(row);
                }
            }
            Ok((
                samples,
                Flown {
                    maneuver: m.clone(),
                    airspeed_ft_s: airspeed,
                    run_start_s: run_start,
                    input_start_s: run_start + plan.timing.trim_s,
                    run_end_s: run_end,
                    trim_controls: t.controls,
                },
            ))
        })
        .collect::<Result<_, _>>()?;
    let mut flown = Vec::with_capacity(runs.len());
    for (samples, f) in runs {
        for (stream, (t_ns, values)) in streams.iter_mut().zip(samples) {
            stream.t_ns.extend(t_ns);
            stream.values.extend(values);
        }
        flown.push(f);
    }
    let mut metadata = vec![("type".to_string(), "UH-1H".to_string())];
    let ac = plan.aircraft.clone();
    let weight =
        ac.as_ref().and_then(|a| a.gross_weight_lb).unwrap_or(coeffs.scalar("mass.weight").map_err(ModelError::from)?);
    let cg = ac.as_ref().and_then(|a| a.cg_station_in).unwrap_or(cg_station_in(coeffs).map_err(ModelError::from)?);
    metadata.push(("gross_weight_lb".into(), format!("{weight}")));
    metadata.push(("cg_station_in".into(), format!("{cg}")));
    if opts.density_altitude_ft != 0.0 {
        metadata.push(("density_altitude_ft".into(), format!("{}", opts.density_altitude_ft)));
    }
    if let Some([sta, bl, wl]) = plan.sensors.accelerometer_in() {
        metadata.push(("accel_station_in".into(), format!("{sta}")));
        metadata.push(("accel_butt_line_in".into(), format!("{bl}")));
        metadata.push(("accel_waterline_in".into(), format!("{wl}")));
    }
    if let Some(a) = &ac {
        if let Some(v) = &a.tail_number {
            metadata.push(("tail_number".into(), v.clone()));
        }
        if let Some(v) = &a.test_date {
            metadata.push(("test_date".into(), v.clone()));
        }
    }
    metadata.push(("generator".into(), format!("uh1h-fit {} synth, seed {}", env!("CARGO_PKG_VERSION"), opts.seed)));
    if level != crate::turbulence::Level::None {
        metadata.push(("turbulence".into(), format!("Dryden (MIL-F-8785C), {}", level.name())));
    }
    let markers = if opts.markers {
        flown
            .iter()
            .map(|f| ManeuverMarker {
                name: f.maneuver.name.clone(),
                condition: f.maneuver.condition,
                axis: f.maneuver.axis,
                start_s: f.input_start_s,
                end_s: f.run_end_s,
                airspeed_kt: None,
            })
            .collect()
    } else {
        Vec::new()
    };
    Ok(Synthesis { streams, metadata, markers, flown })
}
