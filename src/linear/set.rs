//! A linear model's parameter set: the values of its file's parameters and
//! input delays, and the schedules of those a fit gives a value per flight
//! condition.

use std::sync::Arc;

use super::file::ModelFile;
use crate::coeffs::{CoeffError, Schedule};
use crate::system::ParameterSet;

/// The values of a model file's parameters (in the file's order) and its
/// inputs' delays.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSet {
    pub file: Arc<ModelFile>,
    pub values: Vec<f64>,
    /// One per input, where the file gives any.
    pub delays_s: Option<Vec<f64>>,
    pub schedules: Vec<Schedule>,
}

impl LinearSet {
    /// The file's own values.
    pub fn of(file: Arc<ModelFile>) -> LinearSet {
        let values = file.parameters.iter().map(|p| p.value).collect();
        let delays_s = file.delays.as_ref().map(|d| d.iter().map(|d| d.value_s).collect());
        LinearSet { file, values, delays_s, schedules: Vec::new() }
    }

    fn index(&self, name: &str) -> Result<usize, CoeffError> {
        self.file.parameters.iter().position(|p| p.name == name).ok_or_else(|| CoeffError::Invalid {
            key: name.to_string(),
            origin: self.file.origin.clone(),
            message: format!(
                "`{name}` is not a parameter of the model (they are {})",
                self.file.parameters.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        })
    }
}

impl ParameterSet for LinearSet {
    fn value(&self, name: &str) -> Result<f64, CoeffError> {
        Ok(self.values[self.index(name)?])
    }

    fn set_value(&mut self, name: &str, value: f64) -> Result<(), CoeffError> {
        if !value.is_finite() {
            return Err(CoeffError::SetNonFinite { name: name.to_string(), value });
        }
        let i = self.index(name)?;
        self.values[i] = value;
        Ok(())
    }

    fn unit(&self, name: &str) -> Option<&str> {
        self.file.parameter(name).map(|p| p.unit.as_str())
    }

    fn origin(&self) -> &str {
        &self.file.origin
    }

    fn noun(&self) -> &'static str {
        "model file"
    }

    fn schedule(&self, name: &str) -> Option<&Schedule> {
        self.schedules.iter().find(|s| s.name == name)
    }

    fn is_scheduled(&self) -> bool {
        !self.schedules.is_empty()
    }

    fn with_schedule(mut self, s: Schedule) -> Result<Self, CoeffError> {
        self.index(&s.name)?;
        self.schedules.retain(|x| x.name != s.name);
        self.schedules.push(s);
        Ok(self)
    }

    fn at_airspeed(&self, kt: f64) -> Result<Self, CoeffError> {
        let mut out = self.clone();
        for s in &self.schedules {
            let i = self.index(&s.name)?;
            out.values[i] = s.at(kt);
        }
        out.schedules.clear();
        Ok(out)
    }

    fn input_delays_s(&self) -> Option<Vec<f64>> {
        self.delays_s.clone()
    }

    fn set_input_delay(&mut self, k: usize, value_s: f64) -> Result<(), CoeffError> {
        if let Some(d) = self.delays_s.as_mut().and_then(|d| d.get_mut(k)) {
            *d = value_s;
        }
        Ok(())
    }
}
