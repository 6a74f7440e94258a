//! The TM-73254 UH-1H as the estimators identify it ([`crate::system::Model`]):
//! its coefficient sets, its dynamics at a set and a condition (at the
//! record's density altitude, its accelerometers where the record's metadata
//! puts them), its trim, and where a maneuver's flight starts (the lags and
//! the stabilizer bar flown through the history before the window).

#[cfg(test)]
mod engine_tests;
pub mod json;
pub mod start;
pub mod system;

pub use system::Uh1hSystem;

use crate::coeffs::{CoeffError, Coefficients, Extension, Schedule};
use crate::dynamics::trim::trim;
use crate::model::{Environment, Uh1h};
use crate::record::FlightRecord;
use crate::state::{Controls, State};
use crate::system::{Fault, History, Model, ParameterSet, TrimPoint, TrimRequest};

use self::start::{LagHistorySample, lags_through};

/// The TM-73254 model flown where a record was flown.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tm73254 {
    /// The density altitude its constants are rescaled to (spec §13.4), ft.
    pub density_altitude_ft: f64,
    /// Where the record's accelerometers are (station, butt line, waterline;
    /// in), if its metadata says: `None` at the c.g.
    pub accelerometer_in: Option<[f64; 3]>,
}

impl Tm73254 {
    /// The model flown where `record` was: its density altitude and
    /// accelerometer position from its metadata.
    pub fn for_record(record: &FlightRecord) -> Self {
        Self {
            density_altitude_ft: record.metadata.density_altitude_ft.unwrap_or(0.0),
            accelerometer_in: record.metadata.accelerometer_in,
        }
    }

    /// The environment its flights take: out of ground effect, the
    /// accelerometers where the record has them.
    fn environment(&self) -> Environment {
        Environment { accelerometer_in: self.accelerometer_in, ..Environment::default() }
    }
}

/// A model whose `delay` extension a fit flies as its input delays instead
/// (the sampled inputs carry them, the variational pass differentiates them).
fn without_input_delay(mut m: Uh1h) -> Uh1h {
    m.input_delay_s = [0.0; 4];
    m
}

fn fault(e: impl std::error::Error + Send + Sync + 'static) -> Fault {
    Fault(Box::new(e))
}

impl Model for Tm73254 {
    type Set = Coefficients;
    type Dynamics = Uh1hSystem;

    fn dynamics(&self, set: &Coefficients, kt: f64) -> Result<Uh1hSystem, Fault> {
        let model = Uh1h::at_condition(set, kt, self.density_altitude_ft).map_err(fault)?;
        Ok(Uh1hSystem::new(model, self.environment()))
    }

    /// The set's `delay` extension left to the inputs.
    fn undelayed(&self, set: &Coefficients, kt: f64) -> Result<Uh1hSystem, Fault> {
        let model = Uh1h::at_condition(set, kt, self.density_altitude_ft).map_err(fault)?;
        Ok(Uh1hSystem::new(without_input_delay(model), self.environment()))
    }

    fn trim(&self, dynamics: &Uh1hSystem, request: &TrimRequest) -> Result<TrimPoint, Fault> {
        if request.hub_height_ft.is_some() {
            return Err(Fault::message(format!("{}: a maneuver's flight is out of ground effect", request.describe())));
        }
        let t = trim(&dynamics.model, request).map_err(fault)?;
        Ok(TrimPoint {
            state: t.state.to_array().to_vec(),
            inputs: t.controls.to_array().to_vec(),
            hint: t.evaluation.main_rotor.lambda,
        })
    }

    /// The stabilizer bar senses the roll and pitch rates.
    fn history_outputs(&self) -> &[&'static str] {
        &["p_rad_s", "q_rad_s"]
    }

    fn start(&self, dynamics: &Uh1hSystem, trim: &TrimPoint, history: &History) -> Vec<f64> {
        let x_trim = state_from(&trim.state);
        let samples: Vec<LagHistorySample> = history
            .inputs
            .chunks_exact(4)
            .zip(history.outputs.chunks_exact(2))
            .map(|(u, pq)| LagHistorySample {
                controls: Controls::from_array([u[0], u[1], u[2], u[3]]),
                p_rad_s: pq[0],
                q_rad_s: pq[1],
            })
            .collect();
        let lags = lags_through(&dynamics.model, &samples, history.dt_s).unwrap_or_else(|| x_trim.lags());
        x_trim.with_lags(lags).to_array().to_vec()
    }

    /// The rotor's extension states start settled on the flight's first state.
    fn settle(&self, dynamics: &Uh1hSystem, x: &mut [f64], u0: &[f64], hint: f64) {
        let u = match <[f64; 4]>::try_from(u0) {
            Ok(a) => Controls::from_array(a),
            Err(_) => return,
        };
        if let Ok(s) = dynamics.model.settle_rotor(&state_from(x), &u, &dynamics.env, hint) {
            x.copy_from_slice(&s.to_array());
        }
    }
}

/// Fly `inputs` through `model` from its trim `t` (in the trim's
/// environment) for `n_steps` steps from `t0_s`.
pub fn simulate_from_trim<I: crate::dynamics::sim::InputSource + ?Sized>(
    model: &Uh1h,
    t: &crate::dynamics::trim::TrimResult,
    inputs: &I,
    t0_s: f64,
    n_steps: usize,
    opts: &crate::dynamics::sim::SimOptions,
) -> Result<crate::dynamics::sim::Trajectory, crate::dynamics::sim::SimError> {
    let sys = Uh1hSystem::new(model.clone(), t.environment);
    crate::dynamics::sim::simulate(
        &sys,
        &t.state.to_array(),
        t.evaluation.main_rotor.lambda,
        inputs,
        t0_s,
        n_steps,
        opts,
    )
}

/// The UH-1H state of a slice of its values (NaN where it is short).
pub fn state_from(x: &[f64]) -> State {
    State::from_array(&std::array::from_fn(|i| x.get(i).copied().unwrap_or(f64::NAN)))
}

impl ParameterSet for Coefficients {
    fn value(&self, name: &str) -> Result<f64, CoeffError> {
        self.scalar(name)
    }

    fn set_value(&mut self, name: &str, value: f64) -> Result<(), CoeffError> {
        self.set_scalar(name, value)
    }

    fn unit(&self, name: &str) -> Option<&str> {
        crate::coeffs::unit_of(name)
    }

    fn origin(&self) -> &str {
        Coefficients::origin(self)
    }

    fn schedule(&self, name: &str) -> Option<&Schedule> {
        Coefficients::schedule(self, name)
    }

    fn is_scheduled(&self) -> bool {
        Coefficients::is_scheduled(self)
    }

    fn with_schedule(self, s: Schedule) -> Result<Self, CoeffError> {
        Coefficients::with_schedule(self, s)
    }

    fn at_airspeed(&self, kt: f64) -> Result<Self, CoeffError> {
        Coefficients::at_airspeed(self, kt)
    }

    /// The `delay` extension's delays.
    fn input_delays_s(&self) -> Option<Vec<f64>> {
        self.structure().delay_s.map(|d| d.to_vec())
    }

    fn set_input_delay(&mut self, k: usize, value_s: f64) -> Result<(), CoeffError> {
        match crate::coeffs::structure::DELAY_NAMES.get(k) {
            Some(name) if self.structure().delay_s.is_some() => self.set_scalar(name, value_s),
            _ => Ok(()),
        }
    }

    /// A structure extension's lag no shorter than the simulation's step can
    /// integrate (RK4 on a lag of τ is stable to τ ≈ dt/2.8; the coupled
    /// rotor-body modes are faster than the lag alone).
    fn lowest_flyable(&self, name: &str, dt_s: f64) -> Option<f64> {
        use crate::coeffs::structure::{TAU_FLAP, TAU_INFLOW};
        [TAU_FLAP, TAU_INFLOW].contains(&name).then_some(system::MIN_LAG_STEPS * dt_s)
    }

    fn structure_text(&self) -> String {
        let structure = self.structure();
        if structure.is_report() {
            "TM-73254's (no extension)".to_string()
        } else {
            structure
                .parameters()
                .iter()
                .map(|(n, v)| format!("`{n}` {}", crate::text::sig(*v)))
                .collect::<Vec<_>>()
                .join(", ")
        }
    }

    fn loading(&self) -> Option<(f64, f64)> {
        Some((
            self.scalar("mass.weight").unwrap_or(f64::NAN),
            crate::coeffs::loading::cg_station_in(self).unwrap_or(f64::NAN),
        ))
    }

    fn with_loading(
        &self,
        weight_lb: Option<f64>,
        cg_station_in: Option<f64>,
    ) -> Result<Self, crate::coeffs::loading::LoadingError> {
        crate::coeffs::loading::with_loading(self, weight_lb, cg_station_in)
    }

    /// The main rotor's two switches between readings of the report (its
    /// H-force term, its torque's rate terms).
    fn switches(&self) -> Vec<String> {
        ["main_rotor.h_force_k_lm2", "main_rotor.torque_rate_terms"].map(String::from).to_vec()
    }

    fn extensions(&self) -> Vec<Extension> {
        self.structure().extensions()
    }

    /// The rotor's flapping and inflow through lags, a delay on each control.
    fn extensions_offered(&self) -> Vec<Extension> {
        Extension::ALL.to_vec()
    }

    fn with_extensions(&self, list: &[Extension]) -> Result<Self, CoeffError> {
        let mut s = *self.structure();
        for e in list {
            s = s.with(*e);
        }
        // (a time constant below what a fit can integrate starts at the extension's start)
        for (tau, e) in [(&mut s.tau_flap_s, Extension::Flapping), (&mut s.tau_inflow_s, Extension::Inflow)] {
            if let Some(t) = tau.as_mut()
                && *t < e.fit_bounds_s().0
            {
                *t = e.start_s();
            }
        }
        self.clone().with_structure(s)
    }

    /// K_mix = K_B/τ_B, mass = W/g.
    fn with_derived(mut self, freed: &dyn Fn(&str) -> bool) -> Self {
        if (freed("stabilizer_bar.K_B") || freed("stabilizer_bar.tau_B"))
            && let (Ok(k), Ok(t)) = (self.scalar("stabilizer_bar.K_B"), self.scalar("stabilizer_bar.tau_B"))
            && t > 0.0
        {
            self.set_scalar("stabilizer_bar.K_mix", k / t).ok();
        }
        if let (Ok(w), Ok(g)) = (self.scalar("mass.weight"), self.scalar("atmosphere.g")) {
            self.set_scalar("mass.mass", w / g).ok();
        }
        self
    }
}
