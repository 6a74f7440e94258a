//! The fitted model file: the model file as the user wrote it (its comments
//! and layout kept), its free parameters' and delays' values replaced by the
//! estimates, and a `[provenance]` table saying where they came from.

use toml_edit::{DocumentMut, Item, Table, value};

use super::set::LinearSet;
use crate::fit::FitResult;
use crate::system::ParameterSet;

/// Why the fitted model file cannot be written.
#[derive(Debug, thiserror::Error)]
#[error("model file {origin}: {message}")]
pub struct WriteError {
    pub origin: String,
    pub message: String,
}

/// The fitted model file of `r` under the name `name`.
pub fn fitted_model_toml(r: &FitResult<LinearSet>, name: &str) -> Result<String, WriteError> {
    let file = &r.fitted.file;
    let err = |message: String| WriteError { origin: file.origin.clone(), message };
    let mut doc: DocumentMut = file.text.parse().map_err(|e: toml_edit::TomlError| err(e.to_string()))?;
    doc.remove("provenance");
    if let Some(t) = doc.get_mut("model").and_then(Item::as_table_like_mut) {
        t.insert("name", value(name));
    }
    for p in &file.parameters {
        if p.bounds.is_none() {
            continue;
        }
        let v = r.fitted.value(&p.name).map_err(|e| err(e.to_string()))?;
        set_value(&mut doc, "parameters", &p.name, v).map_err(err)?;
    }
    if let (Some(delays), Some(fitted)) = (&file.delays, &r.fitted.delays_s) {
        for ((c, d), v) in file.inputs.iter().zip(delays).zip(fitted) {
            if d.max_s.is_some() {
                set_value(&mut doc, "delays", c.name(), *v).map_err(err)?;
            }
        }
    }
    let mut prov = Table::new();
    prov.insert("tool", value(crate::coeffs::Provenance::this_tool()));
    prov.insert("date", value(r.date.clone()));
    prov.insert("model", value(file.origin.clone()));
    prov.insert("record", value(r.record.clone()));
    prov.insert("record_sha256", value(r.record_sha256.clone().unwrap_or_default()));
    prov.insert("method", value(r.method.name()));
    prov.insert("converged", value(r.converged()));
    prov.insert("termination", value(r.termination().to_string()));
    prov.insert("iterations", value(r.iterations as i64));
    prov.insert("cost_before", value(r.cost_before));
    prov.insert("cost_after", value(r.cost_after));
    let mut maneuvers = toml_edit::Array::new();
    for m in &r.maneuvers {
        maneuvers.push(m.maneuver.name.clone());
    }
    prov.insert("maneuvers", value(maneuvers));
    let mut estimates = Table::new();
    for p in r.parameters.iter().filter(|p| p.kind == "coefficient" || p.kind == "delay") {
        let mut e = toml_edit::InlineTable::new();
        e.insert("start", p.baseline.into());
        e.insert("estimate", p.estimate.into());
        if p.std_error.is_finite() {
            e.insert("std_error", p.std_error.into());
            e.insert("std_error_cramer_rao", p.std_error_cramer_rao.into());
        }
        e.insert("status", p.status.text().into());
        estimates.insert(&p.label, value(e));
    }
    prov.insert("estimates", Item::Table(estimates));
    doc.insert("provenance", Item::Table(prov));
    Ok(doc.to_string())
}

/// Set `[section] key`'s value (a plain number, or a table's `value`).
fn set_value(doc: &mut DocumentMut, section: &str, key: &str, v: f64) -> Result<(), String> {
    let item = doc
        .get_mut(section)
        .and_then(Item::as_table_like_mut)
        .and_then(|t| t.get_mut(key))
        .ok_or_else(|| format!("[{section}] {key} is not in the file"))?;
    match item.as_table_like_mut() {
        Some(t) => {
            t.insert("value", value(v));
        }
        None => *item = value(v),
    }
    Ok(())
}
