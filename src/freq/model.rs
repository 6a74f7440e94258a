//! What the frequency-domain estimators need of a model beyond
//! [`crate::system::Model`]: its responses to a record's sweeps, flown through
//! each sweep or linearised at its trim.

use nalgebra::Complex;

use super::Response;
use super::analysis::Pair;
use super::sweep::{FreqError, SweepData, flown_responses};
use crate::coeffs::Coefficients;
use crate::dynamics::linearize::linear_system;
use crate::model::Uh1h;
use crate::system::{Dynamics, Fault, Model};
use crate::tm73254::Tm73254;

/// A model whose responses to a record's sweeps can be fitted.
pub trait SweepModel: Model {
    /// The responses of `set` flown through the sweep `data`, each output's
    /// conditioned on the inputs `inputs` names, at the frequencies `grid`.
    fn flown_responses(
        &self,
        set: &Self::Set,
        data: &SweepData,
        inputs: &[Vec<usize>],
        grid: &[f64],
    ) -> Result<Vec<Response>, FreqError>;

    /// The response of `pair`'s output to its input of `set` linearised at
    /// the pair's trim, at `f_hz` (NaN where the model has no such input or
    /// output).
    fn linearised_response(&self, set: &Self::Set, pair: &Pair, f_hz: &[f64]) -> Result<Vec<Complex<f64>>, FreqError> {
        let name = || pair.maneuver.clone();
        let d = self.dynamics(set, pair.condition_kt).map_err(|source| FreqError::Model { name: name(), source })?;
        let t = self.trim(&d, &pair.request).map_err(|source| FreqError::Trim { name: name(), source })?;
        let ls = linear_system(&d, &t.state, &t.inputs, t.hint)
            .map_err(|source| FreqError::Model { name: name(), source })?;
        let sig = d.signals();
        Ok(match (sig.output(pair.output.name()), sig.input(pair.input.name())) {
            (Some(o), Some(i)) => ls.response(o, i, f_hz),
            _ => vec![Complex::new(f64::NAN, f64::NAN); f_hz.len()],
        })
    }
}

/// The UH-1H flown through a sweep with the simulated pilot's feedback on top
/// of the recorded controls ([`super::sweep::fly`]).
impl SweepModel for Tm73254 {
    fn flown_responses(
        &self,
        set: &Coefficients,
        data: &SweepData,
        inputs: &[Vec<usize>],
        grid: &[f64],
    ) -> Result<Vec<Response>, FreqError> {
        let name = &data.maneuver.name;
        let model = Uh1h::at_condition(set, data.condition_kt(), self.density_altitude_ft)
            .map_err(|source| FreqError::Model { name: name.clone(), source: Fault(Box::new(source)) })?;
        let tr = crate::dynamics::trim::trim(&model, &data.request)
            .map_err(|source| FreqError::Trim { name: name.clone(), source: Fault(Box::new(source)) })?;
        // (conditioned on the flight's own inputs, fixed for the whole fit: a
        // conditioning set that changed between two evaluations would make the
        // residuals jump)
        flown_responses(&model, &tr, data, inputs, false, grid)
    }
}
