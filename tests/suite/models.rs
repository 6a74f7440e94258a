//! A model that is not TM-73254, written against the model interface
//! ([`uh1h_fit::system`]) and identified by the same estimators: a linear
//! pitch model (q̇ = M_q q + M_θ θ + M_δ δ_long, θ̇ = q) flown through doublets
//! with sensor noise, its three derivatives recovered by output error and by
//! output error with the inputs' noise, within their bounds.

use std::borrow::Cow;
use std::collections::BTreeMap;

use uh1h_fit::coeffs::{CoeffError, Schedule};
use uh1h_fit::dynamics::sim::{SampledInputs, SimOptions, simulate};
use uh1h_fit::fit::spec::{BiasMode, Free, Method};
use uh1h_fit::fit::{FitSpec, run};
use uh1h_fit::record::channels::Channel;
use uh1h_fit::record::maneuver::{Condition, Maneuver, Shape};
use uh1h_fit::record::{FlightRecord, Provenance};
use uh1h_fit::state::Axis;
use uh1h_fit::system::{Dynamics, Fault, Model, ParameterSet, Rows, Signal, Signals, TrimPoint, TrimRequest};

/// The derivatives by name.
#[derive(Debug, Clone, PartialEq)]
struct Derivatives(BTreeMap<String, f64>);

impl ParameterSet for Derivatives {
    fn value(&self, name: &str) -> Result<f64, CoeffError> {
        self.0.get(name).copied().ok_or_else(|| CoeffError::NotAScalar { name: name.into() })
    }
    fn set_value(&mut self, name: &str, value: f64) -> Result<(), CoeffError> {
        match self.0.get_mut(name) {
            Some(v) => {
                *v = value;
                Ok(())
            }
            None => Err(CoeffError::NotAScalar { name: name.into() }),
        }
    }
    fn unit(&self, _name: &str) -> Option<&str> {
        Some("1/s")
    }
    fn origin(&self) -> &str {
        "the test's derivatives"
    }
    fn schedule(&self, _name: &str) -> Option<&Schedule> {
        None
    }
    fn is_scheduled(&self) -> bool {
        false
    }
    fn with_schedule(self, s: Schedule) -> Result<Self, CoeffError> {
        Err(CoeffError::NotAScalar { name: s.name })
    }
    fn at_airspeed(&self, _kt: f64) -> Result<Self, CoeffError> {
        Ok(self.clone())
    }
}

/// q̇ = M_q q + M_θ θ + M_δ δ, θ̇ = q; the outputs are the states.
#[derive(Debug, Clone)]
struct Pitch {
    m_q: f64,
    m_theta: f64,
    m_delta: f64,
    signals: Signals,
}

impl Dynamics for Pitch {
    fn signals(&self) -> &Signals {
        &self.signals
    }
    fn evaluate(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        xdot: &mut [f64],
        y: &mut [f64],
    ) -> Result<f64, Fault> {
        self.derivative(x, u, w, hint, xdot)?;
        y.copy_from_slice(x);
        Ok(hint)
    }
    fn derivative(&self, x: &[f64], u: &[f64], _w: &[f64], hint: f64, xdot: &mut [f64]) -> Result<f64, Fault> {
        xdot[0] = self.m_q * x[0] + self.m_theta * x[1] + self.m_delta * u[0];
        xdot[1] = x[0];
        Ok(hint)
    }
    fn state_step(&self, _i: usize) -> f64 {
        1e-4
    }
    fn input_step(&self, _k: usize) -> f64 {
        1e-4
    }
    fn disturbance_step(&self, _k: usize) -> f64 {
        1e-2
    }
    fn propagated(&self) -> &[usize] {
        &[0, 1]
    }
    fn filtered(&self) -> &[usize] {
        &[0, 1]
    }
}

/// The pitch model over its derivatives.
#[derive(Debug, Clone, Copy)]
struct PitchModel;

impl Model for PitchModel {
    type Set = Derivatives;
    type Dynamics = Pitch;

    fn dynamics(&self, set: &Derivatives, _kt: f64) -> Result<Pitch, Fault> {
        let get = |n: &str| set.value(n).map_err(|e| Fault(Box::new(e)));
        Ok(Pitch {
            m_q: get("M_q")?,
            m_theta: get("M_theta")?,
            m_delta: get("M_delta")?,
            signals: Signals {
                states: vec![Signal::named("q_rad_s"), Signal::angle("theta_rad")],
                inputs: vec![Signal::named("long_cyclic_in")],
                outputs: vec![
                    Signal { name: Cow::Borrowed("q_rad_s"), angle: false },
                    Signal { name: Cow::Borrowed("theta_rad"), angle: true },
                ],
                disturbances: Vec::new(),
            },
        })
    }

    /// A perturbation model: its trim is at rest.
    fn trim(&self, _dynamics: &Pitch, _request: &TrimRequest) -> Result<TrimPoint, Fault> {
        Ok(TrimPoint { state: vec![0.0, 0.0], inputs: vec![0.0], hint: f64::NAN })
    }
}

fn set(m_q: f64, m_theta: f64, m_delta: f64) -> Derivatives {
    Derivatives([("M_q", m_q), ("M_theta", m_theta), ("M_delta", m_delta)].map(|(k, v)| (k.to_string(), v)).into())
}

/// Four doublets of the longitudinal stick flown by `truth` about a trim
/// stick of 0.3 in, at 100 Hz (the simulation's own integrator, the stick
/// between its samples as a straight line), with white noise on the rates and
/// attitudes: the record and its maneuvers.
fn flown(truth: &Derivatives) -> (FlightRecord, Vec<Maneuver>) {
    let dt = 0.01;
    let n = 4000;
    let pitch = PitchModel.dynamics(truth, 0.0).unwrap();
    let stick = |t: f64| -> f64 {
        let phase = t % 10.0;
        let d = if (2.0..3.0).contains(&phase) {
            0.4
        } else if (3.0..4.0).contains(&phase) {
            -0.4
        } else {
            0.0
        };
        0.3 + d
    };
    let sticks: Vec<f64> = (0..n).map(|k| stick(k as f64 * dt)).collect();
    let deltas = Rows::from_rows(1, sticks.iter().map(|s| [s - 0.3])).unwrap();
    let inputs = SampledInputs::new(0.0, dt, deltas);
    let traj = simulate(&pitch, &[0.0, 0.0], f64::NAN, &inputs, 0.0, n - 1, &SimOptions::default()).unwrap();
    let mut rng = uh1h_fit::rng::Rng::new(5);
    let mut channels: BTreeMap<Channel, Vec<f64>> = BTreeMap::new();
    channels.insert(Channel::LongCyclicIn, sticks);
    channels.insert(Channel::Q, traj.outputs.column(0).iter().map(|q| q + 2e-3 * rng.normal()).collect());
    channels.insert(Channel::Theta, traj.outputs.column(1).iter().map(|th| th + 1e-3 * rng.normal()).collect());
    let maneuvers = (0..4)
        .map(|i| {
            let start = 10.0 * i as f64 + 2.0;
            Maneuver {
                name: format!("m{:02}-doublet", i + 1),
                axis: Axis::Longitudinal,
                shape: Shape::Doublet,
                condition: Condition::Hover,
                airspeed_ft_s: 0.0,
                start_s: start,
                end_s: start + 6.0,
                amplitude_in: 0.4,
                hold_s: 1.0,
                trim_start_s: start - 2.0,
                trim_end_s: start,
                run: 0,
                marked: true,
            }
        })
        .collect();
    let record = FlightRecord {
        source: "a linear pitch model's flight".into(),
        t_s: traj.t_s.clone(),
        dt_s: dt,
        channels,
        metadata: Default::default(),
        markers: Vec::new(),
        runs: std::iter::once(0..n).collect(),
        provenance: Provenance::default(),
        clock_origin_ns: 0,
    };
    (record, maneuvers)
}

/// The spec of the pitch model's fit: its three derivatives, a bias on each
/// output, an initial q and a stick offset per maneuver.
fn spec(method: Method) -> FitSpec {
    let mut s = FitSpec::default_spec().unwrap();
    s.outputs = vec![Channel::Q, Channel::Theta];
    s.free = [("M_q", -5.0, 0.0), ("M_theta", -10.0, 5.0), ("M_delta", 0.0, 1.0)]
        .map(|(name, min, max)| Free { name: name.into(), min, max, prior: None })
        .to_vec();
    s.ties.clear();
    s.schedules.clear();
    s.structure = None;
    s.delays.clear();
    s.biases = [(Channel::Q, BiasMode::PerManeuver), (Channel::Theta, BiasMode::PerManeuver)].into();
    s.initial_conditions = vec!["q_rad_s".into()];
    s.control_offsets = vec![Channel::LongCyclicIn];
    s.options.method = method;
    s
}

/// The derivatives come back within three of their standard errors, by
/// output error and by the default estimator, from a start 30-60 % off.
#[test]
fn a_linear_model_is_identified_by_the_same_estimators() {
    let truth = set(-1.8, -2.5, 0.35);
    let (record, maneuvers) = flown(&truth);
    let start = set(-1.0, -1.5, 0.2);
    for method in [Method::OutputError, Method::InputNoise] {
        let r = run(&record, &maneuvers, &PitchModel, &start, &spec(method), Vec::new()).unwrap();
        assert!(r.converged(), "{method:?}: {}", r.termination());
        for (name, want) in [("M_q", -1.8), ("M_theta", -2.5), ("M_delta", 0.35)] {
            let p = r.parameters.iter().find(|p| p.label == name).unwrap();
            let z = (p.estimate - want) / p.std_error;
            assert!(z.abs() < 3.0, "{method:?}: {name} {} ± {} against {want} (z {z:.2})", p.estimate, p.std_error);
            assert_eq!(r.fitted.value(name).unwrap(), p.estimate, "the fitted set holds the estimate");
        }
        // Its poses: none (the model's states say nothing of where it is).
        assert!(r.maneuvers.iter().all(|m| m.trace.pose.is_empty()));
    }
}
