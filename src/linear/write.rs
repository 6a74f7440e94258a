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
    prov.insert("name", value(name));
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
    // (the nonlinear model's derivatives the fit started from, kept to be set
    // beside its estimates)
    if let Some(l) = &file.linearization {
        prov.insert("linearized_from", value(l.from.clone()));
        prov.insert("condition", value(l.condition.clone()));
        let mut lin = Table::new();
        for (k, v) in &l.values {
            lin.insert(k, value(*v));
        }
        prov.insert("linearization", Item::Table(lin));
    }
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

/// An identified parameter beside the nonlinear model's value of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct AgainstNonlinear {
    pub name: String,
    pub identified: crate::json::Num,
    pub std_error: crate::json::Num,
    pub nonlinear: f64,
    /// (nonlinear − identified) / std_error.
    pub z: crate::json::Num,
    /// Beyond two standard errors: the dynamics the nonlinear model misses.
    pub outside: bool,
}

/// Each free parameter of a fit that started from a linearisation, beside
/// the nonlinear model's value (empty for a file that did not).
pub fn against_nonlinear(r: &FitResult<LinearSet>) -> Vec<AgainstNonlinear> {
    let Some(l) = &r.fitted.file.linearization else { return Vec::new() };
    r.coefficients()
        .filter_map(|p| {
            let nonlinear = *l.values.get(&p.label)?;
            let z = (nonlinear - p.estimate) / p.std_error;
            Some(AgainstNonlinear {
                name: p.label.clone(),
                identified: crate::json::Num(p.estimate),
                std_error: crate::json::Num(p.std_error),
                nonlinear,
                z: crate::json::Num(z),
                outside: z.abs() > 2.0,
            })
        })
        .collect()
}

/// [`against_nonlinear`] as the report's section (empty where there is none).
pub fn against_nonlinear_markdown(r: &FitResult<LinearSet>) -> String {
    use std::fmt::Write as _;
    let rows = against_nonlinear(r);
    let Some(l) = &r.fitted.file.linearization else { return String::new() };
    if rows.is_empty() {
        return String::new();
    }
    let sig = crate::text::sig;
    let mut s = format!(
        "## The nonlinear model beside the identified derivatives\n\nThe fit started from the derivatives of {} \
         at {} (`uh1h-fit linearize`). Where the nonlinear model's value lies beyond two standard errors of the \
         identified one, the record holds dynamics that the nonlinear model does not follow.\n\n\
         | parameter | identified | std. error | nonlinear model | z | |\n|---|---|---|---|---|---|\n",
        l.from, l.condition
    );
    for a in &rows {
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} | {:+.1} | {} |",
            a.name,
            sig(a.identified.0),
            sig(a.std_error.0),
            sig(a.nonlinear),
            a.z.0,
            if a.outside { "**the nonlinear model misses it**" } else { "agrees" }
        );
    }
    let outside: Vec<&str> = rows.iter().filter(|a| a.outside).map(|a| a.name.as_str()).collect();
    let _ = writeln!(
        s,
        "\n{}\n",
        if outside.is_empty() {
            "Every identified derivative agrees with the nonlinear model's within two standard errors.".to_string()
        } else {
            format!("Beyond two standard errors: {}.", outside.join(", "))
        }
    );
    s
}
