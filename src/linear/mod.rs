//! Models the user writes: linear derivative models (state space) and
//! low-order equivalent systems (transfer functions with an equivalent
//! delay), read from a model file ([`ModelFile`], `docs/models.md`) and
//! identified by the same estimators as the TM-73254 UH-1H, through the model
//! interface ([`crate::system`]).
//!
//! A linear model is a perturbation model: its states, inputs and outputs are
//! changes from the trim the record shows before each maneuver.  Its inputs
//! are flown as the measured changes from that trim, its outputs are compared
//! with the measured changes (the trim's mean plus the model's output; the
//! fit's output biases take up what the trim's mean misses), and its flights
//! start at rest, with the initial states the fit estimates.

pub mod dynamics;
pub mod expr;
pub mod file;
pub mod linearize;
pub mod set;
pub mod spec;
pub mod write;

use std::sync::Arc;

pub use dynamics::LinearDynamics;
pub use file::{Form, ModelFile, ModelFileError};
pub use set::LinearSet;

use crate::record::FlightRecord;
use crate::record::channels::{Channel, FT_S_PER_KT, M_PER_FT};
use crate::record::maneuver::Maneuver;
use crate::system::{Fault, Model, TrimPoint, TrimRequest};

/// Standard gravity, m/s².
const G_M_S2: f64 = 9.80665;
/// kg/m³ per slug/ft³.
const KG_M3_PER_SLUG_FT3: f64 = 515.378_818;

/// The flight condition's constants at one nominal airspeed
/// ([`file::CONDITION_CONSTANTS`] order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionConstants {
    pub kt: f64,
    pub values: [f64; file::CONDITION_CONSTANTS.len()],
}

impl ConditionConstants {
    /// The constants of a flight at true airspeed `v_ft_s`, air density
    /// `rho_kg_m3`, trim pitch and roll attitudes `theta_trim_rad`, `phi_trim_rad`.
    pub fn of(kt: f64, v_ft_s: f64, rho_kg_m3: f64, theta_trim_rad: f64, phi_trim_rad: f64) -> Self {
        let v_m_s = v_ft_s * M_PER_FT;
        let qbar_pa = 0.5 * rho_kg_m3 * v_m_s * v_m_s;
        ConditionConstants {
            kt,
            values: [
                v_m_s,
                v_ft_s,
                v_ft_s / FT_S_PER_KT,
                qbar_pa,
                qbar_pa / 47.880_259,
                rho_kg_m3,
                rho_kg_m3 / KG_M3_PER_SLUG_FT3,
                G_M_S2,
                G_M_S2 / M_PER_FT,
                theta_trim_rad,
                phi_trim_rad,
            ],
        }
    }
}

/// The standard atmosphere's density at pressure altitude `h_m`, kg/m³
/// (troposphere).
pub fn isa_density_kg_m3(h_m: f64) -> f64 {
    1.225 * (1.0 - 2.255_77e-5 * h_m.clamp(-2000.0, 11_000.0)).powf(4.255_88)
}

/// A model file's linear model, with the flight conditions of the record it
/// is identified from.
#[derive(Debug, Clone)]
pub struct LinearModel {
    pub file: Arc<ModelFile>,
    /// One per nominal airspeed the record's maneuvers fly.
    pub conditions: Vec<ConditionConstants>,
}

impl LinearModel {
    /// The model of `file`, its flight conditions taken from the airspeed
    /// alone (sea level, wings level, zero pitch).
    pub fn new(file: Arc<ModelFile>) -> Self {
        LinearModel { file, conditions: Vec::new() }
    }

    /// The model of `file` at the flight conditions of `maneuvers` of
    /// `record`: each condition's airspeed, density (the record's density
    /// altitude, else its mean altitude, in the standard atmosphere) and trim
    /// attitudes, averaged over its maneuvers' trim segments.
    pub fn for_record(file: Arc<ModelFile>, record: &FlightRecord, maneuvers: &[Maneuver]) -> Self {
        let mean_over = |ch: Channel, m: &Maneuver| -> Option<f64> {
            let v = record.channel(ch)?;
            let (a, b) = (m.trim_start_s, m.trim_end_s.max(m.trim_start_s));
            let vals: Vec<f64> = record
                .t_s
                .iter()
                .zip(v)
                .filter(|(t, x)| **t >= a && **t <= b && x.is_finite())
                .map(|(_, x)| *x)
                .collect();
            (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64)
        };
        let mut sums: Vec<(f64, [f64; 5], usize)> = Vec::new();
        for m in maneuvers {
            let kt = condition_kt(m);
            let v_ft_s = if m.condition.is_hover() || !m.airspeed_ft_s.is_finite() { 0.0 } else { m.airspeed_ft_s };
            let h_ft = record.metadata.density_altitude_ft.or_else(|| mean_over(Channel::Altitude, m)).unwrap_or(0.0);
            let row = [
                v_ft_s,
                isa_density_kg_m3(h_ft * M_PER_FT),
                mean_over(Channel::Theta, m).unwrap_or(0.0),
                mean_over(Channel::Phi, m).unwrap_or(0.0),
                1.0,
            ];
            match sums.iter_mut().find(|s| (s.0 - kt).abs() < 0.5) {
                Some(s) => {
                    for (a, b) in s.1.iter_mut().zip(row) {
                        *a += b;
                    }
                    s.2 += 1;
                }
                None => sums.push((kt, row, 1)),
            }
        }
        let conditions = sums
            .into_iter()
            .map(|(kt, s, n)| {
                let n = n as f64;
                ConditionConstants::of(kt, s[0] / n, s[1] / n, s[2] / n, s[3] / n)
            })
            .collect();
        LinearModel { file, conditions }
    }

    /// The starting set: the file's own values.
    pub fn start(&self) -> LinearSet {
        LinearSet::of(self.file.clone())
    }

    /// The flight condition's constants at nominal airspeed `kt`: the
    /// record's condition there, else one of that airspeed at sea level.
    pub fn condition(&self, kt: f64) -> ConditionConstants {
        self.conditions
            .iter()
            .find(|c| (c.kt - kt).abs() < 0.5)
            .copied()
            .unwrap_or_else(|| ConditionConstants::of(kt, kt * FT_S_PER_KT, isa_density_kg_m3(0.0), 0.0, 0.0))
    }

    /// The values of the file's names, in slot order, at `set` and `kt`.
    pub fn slots(&self, set: &LinearSet, kt: f64) -> Vec<f64> {
        let c = self.condition(kt);
        self.file
            .names
            .iter()
            .map(|(_, s)| match s {
                file::Slot::Parameter(i) => set.values[*i],
                file::Slot::Constant(v) => *v,
                file::Slot::Condition(k) => c.values[*k],
            })
            .collect()
    }
}

/// The airspeed a maneuver's condition is taken at, kt (as a fit takes it:
/// the condition's nominal airspeed, else the maneuver's own).
fn condition_kt(m: &Maneuver) -> f64 {
    m.condition.nominal_kt().unwrap_or(if m.condition.is_hover() { 0.0 } else { m.airspeed_ft_s / FT_S_PER_KT })
}

impl Model for LinearModel {
    type Set = LinearSet;
    type Dynamics = LinearDynamics;

    fn dynamics(&self, set: &LinearSet, kt: f64) -> Result<LinearDynamics, Fault> {
        LinearDynamics::new(&self.file, &self.slots(set, kt), set.delays_s.clone())
    }

    fn undelayed(&self, set: &LinearSet, kt: f64) -> Result<LinearDynamics, Fault> {
        LinearDynamics::new(&self.file, &self.slots(set, kt), None)
    }

    /// A perturbation model's trim is at rest.
    fn trim(&self, dynamics: &LinearDynamics, _request: &TrimRequest) -> Result<TrimPoint, Fault> {
        use crate::system::Dynamics as _;
        let s = dynamics.signals();
        Ok(TrimPoint { state: vec![0.0; s.states.len()], inputs: vec![0.0; s.inputs.len()], hint: f64::NAN })
    }

    fn perturbation(&self) -> bool {
        true
    }
}
