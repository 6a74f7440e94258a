//! The fit a model file asks for: its free parameters and delays, its
//! outputs' biases, its maneuvers' initial states and input offsets, as the
//! estimators' [`FitSpec`].

use std::collections::BTreeMap;

use super::file::{Biases, ModelFile};
use crate::fit::FitSpec;
use crate::fit::spec::{BiasMode, Delay, Free, Inputs, SpecError};
use crate::record::channels::Channel;

/// The spec of a fit of `file`'s model: the estimators' defaults
/// (`fits/specs/default.toml`'s `[fit]` options), the file's `[fit]` over
/// them; the file's free parameters within their bounds, its free delays; a
/// bias on every output in every maneuver unless the file says otherwise
/// (a perturbation model's outputs start from the trim's mean, which the
/// bias corrects).
pub fn fit_spec(file: &ModelFile) -> Result<FitSpec, SpecError> {
    let mut s = FitSpec::default_spec()?;
    let err = |message: String| SpecError::Invalid { origin: file.origin.clone(), message };
    s.origin = file.origin.clone();
    s.text = file.text.clone();
    s.outputs = file.outputs.clone();
    s.options.outputs = file.outputs.iter().map(|c| c.name().to_string()).collect();
    s.options.inputs = Inputs::Deltas;
    s.free = file
        .parameters
        .iter()
        .filter_map(|p| p.bounds.map(|(min, max)| Free { name: p.name.clone(), min, max, prior: None }))
        .collect();
    s.ties.clear();
    s.schedules.clear();
    s.structure = None;
    s.weights.clear();
    s.delays = match &file.delays {
        Some(list) => file
            .inputs
            .iter()
            .zip(list)
            .filter_map(|(c, d)| d.max_s.map(|max| (*c, Delay { initial: d.value_s, max })))
            .collect(),
        None => BTreeMap::new(),
    };
    let f = &file.fit;
    s.biases = file
        .outputs
        .iter()
        .map(|c| {
            let mode = match &f.biases {
                None => BiasMode::PerManeuver,
                Some(Biases::All(m)) => *m,
                Some(Biases::Each(map)) => map.get(c.name()).copied().unwrap_or(BiasMode::None),
            };
            (*c, mode)
        })
        .collect();
    s.initial_conditions = f.initial_conditions.clone();
    s.control_offsets = f.input_offsets.iter().filter_map(|n| Channel::of_name(n)).collect();
    if let Some(m) = f.method {
        s.options.method = m;
    }
    for (what, v, lo, hi, slot) in [
        ("pre_input_s", f.pre_input_s, 0.0, 10.0, &mut s.options.pre_input_s),
        ("max_window_s", f.max_window_s, 1.0, 600.0, &mut s.options.max_window_s),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(err(format!("[fit] {what} = {v} must be in [{lo}, {hi}]")));
            }
            *slot = v;
        }
    }
    if let Some(n) = f.max_iterations {
        if n == 0 || n > 1000 {
            return Err(err("[fit] max_iterations must be in 1..=1000".into()));
        }
        s.options.max_iterations = u64::from(n);
    }
    s.options.drop_insensitive = f.drop_insensitive;
    if let Some(m) = f.sensitivities {
        s.options.sensitivities = m;
    }
    s.maneuvers = f.maneuvers.clone();
    if s.free.is_empty() && s.delays.is_empty() {
        return Err(err("the model has no free parameter (give one `min` and `max`) and no free delay".into()));
    }
    Ok(s)
}
