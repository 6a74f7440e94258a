//! A nonlinear model's derivatives in a model file's form: the model trimmed
//! at a condition and linearised (central differences), the states the file
//! does not carry taken as settled (residualised: A₁₁ − A₁₂ A₂₂⁻¹ A₂₁, the
//! quasi-steady reduction), the rest converted into the units the file's
//! names carry, and each parameter that stands alone in an entry set to that
//! entry's value.  What the file holds at zero that the linearisation does
//! not, and what its expressions make of the same entries, is said beside.
//!
//! Without a file, every state the model's dynamics feed back on is kept and
//! every entry written as a number: the full linear model at that trim.

use std::collections::BTreeMap;

use nalgebra::DMatrix;
use toml_edit::{DocumentMut, Item, Table, value};

use super::expr::Expr;
use super::file::{Entry, Form, ModelFile, Slot};
use crate::dynamics::linearize::linear_system;
use crate::record::channels::{Channel, split_unit};
use crate::system::{Dynamics, Model, TrimRequest};

/// Why a model cannot be linearised into a file.
#[derive(Debug, thiserror::Error)]
#[error("linearising into {origin}: {message}")]
pub struct LinearizeError {
    pub origin: String,
    pub message: String,
}

/// An entry of the linearisation the file holds at zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// `derivatives.q_rad_s` or `outputs.az_m_s2`.
    pub table: String,
    pub column: String,
    pub value: f64,
}

/// A model file filled from a nonlinear model's linearisation.
#[derive(Debug, Clone)]
pub struct Linearization {
    /// The model file written.
    pub text: String,
    /// Each parameter set, and its value.
    pub values: Vec<(String, f64)>,
    /// The nonlinear model's states taken as settled (its rotor's, its lags'),
    /// and those held at the trim (the rigid body's motion the file leaves
    /// out, and what nothing depends on: heading, position).
    pub residualized: Vec<String>,
    pub dropped: Vec<String>,
    /// The largest entries the file holds at zero, by their share of their
    /// row's largest.
    pub left_out: Vec<Term>,
    /// Where the file and the linearisation differ beyond its parameters (a
    /// parameter in two entries of unequal value, an expression's value, a
    /// bound widened to take the value in).
    pub notes: Vec<String>,
}

/// SI per unit of `unit` ("" and unknown: none).
fn si(unit: &str) -> Option<f64> {
    crate::ingest::units::unit_entry(unit).map(|(_, f)| f)
}

/// Where a signal of the file is among the nonlinear model's `names`, and
/// the file's value per model value: the same name (1), else the same stem in
/// another unit of the same kind (`w_m_s` for `w_ft_s`: 0.3048).
fn find(name: &str, names: &[String]) -> Option<(usize, f64)> {
    if let Some(i) = names.iter().position(|n| n == name) {
        return Some((i, 1.0));
    }
    let (stem, unit) = split_unit(name);
    names.iter().enumerate().find_map(|(i, n)| {
        let (s, u) = split_unit(n);
        let same_kind =
            crate::ingest::units::unit_entry(unit).map(|e| e.0) == crate::ingest::units::unit_entry(u).map(|e| e.0);
        (s == stem && same_kind).then(|| Some((i, si(u)? / si(unit)?))).flatten()
    })
}

/// The rows `r` and columns `c` of `m`.
fn sub(m: &DMatrix<f64>, r: &[usize], c: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(r.len(), c.len(), |i, j| m[(r[i], c[j])])
}

/// The reduced matrices in the file's signals and units: A, B, C, D.
struct Reduced {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    residualized: Vec<String>,
    dropped: Vec<String>,
    /// The trim's pitch and roll attitudes, rad (where the model has them).
    theta_trim_rad: Option<f64>,
    phi_trim_rad: Option<f64>,
}

/// `model`'s linearisation at `set`, `kt` and `request`, reduced to the
/// states `keep` (names of the model's, with each's file value per model
/// value), in the file's inputs `inputs` and outputs `outputs`.
fn reduce<M: Model>(
    model: &M,
    set: &M::Set,
    kt: f64,
    request: &TrimRequest,
    keep: &[(usize, f64)],
    inputs: &[(usize, f64)],
    outputs: &[OutputMap],
) -> Result<Reduced, String> {
    let d = model.undelayed(set, kt).map_err(|e| e.to_string())?;
    let t = model.trim(&d, request).map_err(|e| e.to_string())?;
    let ls = linear_system(&d, &t.state, &t.inputs, t.hint).map_err(|e| e.to_string())?;
    let sig = d.signals();
    let kept: Vec<usize> = keep.iter().map(|k| k.0).collect();
    // (the rigid body's states the file leaves out are held at the trim: a
    // longitudinal model leaves the lateral motion out; the rest, the rotor's
    // and the controls' and bar's lags, settle)
    let residual: Vec<usize> = d
        .propagated()
        .iter()
        .copied()
        .filter(|i| !kept.contains(i) && !RIGID_BODY.contains(&split_unit(&sig.states[*i].name).0))
        .collect();
    let dropped: Vec<String> = (0..sig.states.len())
        .filter(|i| !kept.contains(i) && !residual.contains(i))
        .map(|i| sig.states[i].name.to_string())
        .collect();
    let all_in: Vec<usize> = (0..sig.inputs.len()).collect();
    let all_out: Vec<usize> = (0..sig.outputs.len()).collect();
    let (mut a, mut b) = (sub(&ls.a, &kept, &kept), sub(&ls.b, &kept, &all_in));
    let (mut c, mut dd) = (sub(&ls.c, &all_out, &kept), ls.d.clone());
    if !residual.is_empty() {
        let a22 = sub(&ls.a, &residual, &residual);
        let inv = a22.clone().try_inverse().ok_or_else(|| {
            let names: Vec<&str> = residual.iter().map(|i| sig.states[*i].name.as_ref()).collect();
            format!("the states the file leaves out ({}) have no settled value (A22 is singular)", names.join(", "))
        })?;
        let a12 = sub(&ls.a, &kept, &residual);
        let a21 = sub(&ls.a, &residual, &kept);
        let b2 = sub(&ls.b, &residual, &all_in);
        let c2 = sub(&ls.c, &all_out, &residual);
        a -= &a12 * &inv * &a21;
        b -= &a12 * &inv * &b2;
        c -= &c2 * &inv * &a21;
        dd -= &c2 * &inv * &b2;
    }
    let n = keep.len();
    let at = DMatrix::from_fn(n, n, |i, j| keep[i].1 * a[(i, j)] / keep[j].1);
    let bt = DMatrix::from_fn(n, inputs.len(), |i, m| keep[i].1 * b[(i, inputs[m].0)] / inputs[m].1);
    let ct = DMatrix::from_fn(outputs.len(), n, |o, j| match outputs[o] {
        OutputMap::Model(k, s) => s * c[(k, j)] / keep[j].1,
        OutputMap::State(i) => f64::from(i == j),
    });
    let dt = DMatrix::from_fn(outputs.len(), inputs.len(), |o, m| match outputs[o] {
        OutputMap::Model(k, s) => s * dd[(k, inputs[m].0)] / inputs[m].1,
        OutputMap::State(_) => 0.0,
    });
    let residualized = residual.iter().map(|i| sig.states[*i].name.to_string()).collect();
    let trim_of = |name: &str| sig.state(name).map(|i| t.state[i]);
    Ok(Reduced {
        a: at,
        b: bt,
        c: ct,
        d: dt,
        residualized,
        dropped,
        theta_trim_rad: trim_of("theta_rad"),
        phi_trim_rad: trim_of("phi_rad"),
    })
}

/// The stems of a rigid body's states: the motion itself, held at the trim
/// where a file leaves it out (not settled: it has no settled value).
const RIGID_BODY: [&str; 12] = ["u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "h", "x_north", "y_east"];

/// How a file's output is made from the model's.
#[derive(Debug, Clone, Copy)]
enum OutputMap {
    /// The model's output `.0`, times `.1` (its record unit per model unit).
    Model(usize, f64),
    /// The file's state `.0`.
    State(usize),
}

/// The model's signal names.
fn names(s: &[crate::system::Signal]) -> Vec<String> {
    s.iter().map(|x| x.name.to_string()).collect()
}

/// `model` (at `set`, nominal airspeed `kt`, trimmed at `request`) linearised
/// into `file`'s form; `slots` the file's names' values at the condition
/// (the expressions' check), `from` what the set is (for the provenance).
// Long: The mapping of the file's signals, the reduction, the parameters' values and the file's text in order.
#[allow(clippy::too_many_lines)]
// Arguments: the model at its set and condition, and the file with its condition's values, each needed once.
#[allow(clippy::too_many_arguments)]
pub fn linearize_into<M: Model>(
    file: &ModelFile,
    model: &M,
    set: &M::Set,
    kt: f64,
    request: &TrimRequest,
    slots: &[f64],
    from: &str,
    date: &str,
) -> Result<Linearization, LinearizeError> {
    let err = |message: String| LinearizeError { origin: file.origin.clone(), message };
    if file.form != Form::StateSpace {
        return Err(err("a transfer function is fitted, not linearised into: give a state-space model file".into()));
    }
    let probe = model.undelayed(set, kt).map_err(|e| err(e.to_string()))?;
    let sig = probe.signals();
    let (states, inputs, outputs) = (names(&sig.states), names(&sig.inputs), names(&sig.outputs));
    let keep = file
        .states
        .iter()
        .map(|s| {
            find(s, &states).ok_or_else(|| {
                err(format!("state `{s}` is none of the nonlinear model's ({}), in any unit", states.join(", ")))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let ins = file
        .inputs
        .iter()
        .map(|c| {
            find(c.name(), &inputs)
                .ok_or_else(|| err(format!("input `{c}` is none of the nonlinear model's ({})", inputs.join(", "))))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let outs = file
        .outputs
        .iter()
        .map(|c| {
            if let Some(i) = outputs.iter().position(|n| n == c.name()) {
                return Ok(OutputMap::Model(i, c.record_per_model()));
            }
            if let Some(i) = file.states.iter().position(|s| s == c.name()) {
                return Ok(OutputMap::State(i));
            }
            Err(err(format!("output `{c}` is none of the nonlinear model's outputs ({})", outputs.join(", "))))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let r = reduce(model, set, kt, request, &keep, &ins, &outs).map_err(err)?;
    // Each entry against the linearisation: the parameters standing alone
    // take its value; the rest are checked.
    let ss = &file.state_space;
    let tables: [(&[Entry], &DMatrix<f64>, bool, bool); 4] = [
        (&ss.a, &r.a, true, true),
        (&ss.b, &r.b, true, false),
        (&ss.c, &r.c, false, true),
        (&ss.d, &r.d, false, false),
    ];
    let label = |row_is_state: bool, col_is_state: bool, e: &Entry| {
        let table = if row_is_state {
            format!("derivatives.{}", file.states[e.row])
        } else {
            format!("outputs.{}", file.outputs[e.row])
        };
        let col = if col_is_state { file.states[e.col].clone() } else { file.inputs[e.col].name().to_string() };
        (table, col)
    };
    let mut candidates: BTreeMap<usize, Vec<(String, f64)>> = BTreeMap::new();
    for (entries, m, rs, cs) in tables {
        for e in entries {
            let v = m[(e.row, e.col)];
            let (t, c) = label(rs, cs, e);
            match &e.expr {
                Expr::Slot(k) => {
                    if let Slot::Parameter(p) = file.names[*k].1 {
                        candidates.entry(p).or_default().push((format!("[{t}] {c}"), v));
                    }
                }
                Expr::Neg(inner) => {
                    if let Expr::Slot(k) = inner.as_ref()
                        && let Slot::Parameter(p) = file.names[*k].1
                    {
                        candidates.entry(p).or_default().push((format!("[{t}] {c}"), -v));
                    }
                }
                _ => {}
            }
        }
    }
    let mut notes = Vec::new();
    let mut slots = slots.to_vec();
    // (the condition's trim attitudes are the nonlinear model's trim's)
    for (name, v) in [("theta_trim_rad", r.theta_trim_rad), ("phi_trim_rad", r.phi_trim_rad)] {
        if let (Some(k), Some(v)) = (file.names.iter().position(|(n, _)| n == name), v) {
            slots[k] = v;
        }
    }
    let mut values = Vec::new();
    for (p, list) in &candidates {
        let name = &file.parameters[*p].name;
        let v = list[0].1;
        for (where_, w) in &list[1..] {
            if (w - v).abs() > 1e-2 * v.abs().max(w.abs()).max(1e-12) {
                notes.push(format!(
                    "`{name}` is {} at {} but {} at {where_}; it takes the first",
                    sig3(v),
                    list[0].0,
                    sig3(*w)
                ));
            }
        }
        if let Some(k) = file.names.iter().position(|(_, s)| *s == Slot::Parameter(*p)) {
            slots[k] = v;
        }
        values.push((name.clone(), v));
    }
    // The entries that are expressions, at the parameters' new values.
    for (entries, m, rs, cs) in tables {
        for e in entries {
            if matches!(e.expr, Expr::Slot(_)) || matches!(&e.expr, Expr::Neg(x) if matches!(x.as_ref(), Expr::Slot(_)))
            {
                continue;
            }
            let (v, w) = (m[(e.row, e.col)], e.expr.eval(&slots));
            if (v - w).abs() > 2e-2 * v.abs().max(w.abs()).max(1e-9) {
                let (t, c) = label(rs, cs, e);
                notes.push(format!("[{t}] {c} is {} in the file, {} in the linearisation", sig3(w), sig3(v)));
            }
        }
    }
    // What the file holds at zero.
    let mut left_out = Vec::new();
    for (entries, m, rs, cs) in tables {
        for i in 0..m.nrows() {
            let row_max = (0..m.ncols()).map(|j| m[(i, j)].abs()).fold(0.0, f64::max);
            for j in 0..m.ncols() {
                let v = m[(i, j)];
                let held = entries.iter().any(|e| e.row == i && e.col == j);
                let is_state_output = !rs && matches!(outs[i], OutputMap::State(_));
                if !held && !is_state_output && v.abs() > 0.05 * row_max && v.abs() > 1e-9 {
                    let e = Entry { row: i, col: j, expr: Expr::Number(0.0) };
                    let (table, column) = label(rs, cs, &e);
                    left_out.push((v.abs() / row_max, Term { table, column, value: v }));
                }
            }
        }
    }
    left_out.sort_by(|a, b| b.0.total_cmp(&a.0));
    let left_out: Vec<Term> = left_out.into_iter().map(|(_, t)| t).collect();
    // The file's text, its parameters at their values.
    let mut doc: DocumentMut = file.text.parse().map_err(|e: toml_edit::TomlError| err(e.to_string()))?;
    doc.remove("provenance");
    for (name, v) in &values {
        let p = file.parameter(name).ok_or_else(|| err(format!("no parameter `{name}`")))?;
        let item = doc
            .get_mut("parameters")
            .and_then(Item::as_table_like_mut)
            .and_then(|t| t.get_mut(name))
            .ok_or_else(|| err(format!("[parameters] {name} is not in the file")))?;
        match item.as_table_like_mut() {
            Some(t) => {
                t.insert("value", value(*v));
                if let Some((lo, hi)) = p.bounds
                    && !(lo..=hi).contains(v)
                {
                    let margin = 0.5 * v.abs().max(1e-6);
                    let (lo, hi) = (lo.min(v - margin), hi.max(v + margin));
                    t.insert("min", value(lo));
                    t.insert("max", value(hi));
                    notes.push(format!(
                        "`{name}`'s bounds are widened to [{}, {}] to take its value in",
                        sig3(lo),
                        sig3(hi)
                    ));
                }
            }
            None => *item = value(*v),
        }
    }
    let mut prov = Table::new();
    prov.insert("tool", value(crate::coeffs::Provenance::this_tool()));
    prov.insert("date", value(date));
    prov.insert("linearized_from", value(from));
    prov.insert("condition", value(request.describe()));
    if !r.residualized.is_empty() {
        prov.insert("settled_states", value(r.residualized.iter().collect::<toml_edit::Array>()));
    }
    let mut lin = Table::new();
    for (name, v) in &values {
        lin.insert(name, value(*v));
    }
    prov.insert("linearization", Item::Table(lin));
    doc.insert("provenance", Item::Table(prov));
    Ok(Linearization {
        text: doc.to_string(),
        values,
        residualized: r.residualized,
        dropped: r.dropped,
        left_out,
        notes,
    })
}

/// A number in four significant digits.
fn sig3(v: f64) -> String {
    crate::text::sig(v)
}

/// `model`'s full linear model at `set`, `kt`, `request`: every state its
/// dynamics feed back on, its inputs, and the outputs `outputs` (record
/// channels among the model's), each entry a number, as a model file.
pub fn full_model<M: Model>(
    model: &M,
    set: &M::Set,
    kt: f64,
    request: &TrimRequest,
    outputs: &[Channel],
    name: &str,
    from: &str,
) -> Result<String, LinearizeError> {
    let err = |message: String| LinearizeError { origin: name.to_string(), message };
    let probe = model.undelayed(set, kt).map_err(|e| err(e.to_string()))?;
    let sig = probe.signals();
    let states: Vec<String> = probe.propagated().iter().map(|i| sig.states[*i].name.to_string()).collect();
    let inputs = names(&sig.inputs);
    let model_outputs = names(&sig.outputs);
    let keep: Vec<(usize, f64)> = probe.propagated().iter().map(|i| (*i, 1.0)).collect();
    let ins: Vec<(usize, f64)> = (0..inputs.len()).map(|i| (i, 1.0)).collect();
    let outs = outputs
        .iter()
        .map(|c| {
            model_outputs
                .iter()
                .position(|n| n == c.name())
                .map(|i| OutputMap::Model(i, c.record_per_model()))
                .ok_or_else(|| err(format!("`{c}` is none of the model's outputs ({})", model_outputs.join(", "))))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let r = reduce(model, set, kt, request, &keep, &ins, &outs).map_err(err)?;
    let quote = |v: &[String]| v.iter().map(|s| format!("\"{s}\"")).collect::<Vec<_>>().join(", ");
    let mut s = format!(
        "# The linear model of {from} at {}: every state its dynamics feed back on, each entry a number\n\
         # (in the units the names carry, per inch of control).  Replace an entry by a parameter's name\n\
         # (and give the parameter bounds in [parameters]) to fit it.\n\n[model]\nname = {}\n\
         states = [{}]\ninputs = [{}]\noutputs = [{}]\n",
        request.describe(),
        toml_edit::Value::from(name).to_string().trim(),
        quote(&states),
        quote(&inputs),
        quote(&outputs.iter().map(|c| c.name().to_string()).collect::<Vec<_>>()),
    );
    let number = |v: f64| format!("{v:e}");
    for (i, st) in states.iter().enumerate() {
        s += &format!("\n[derivatives.{st}]\n");
        for (j, c) in states.iter().enumerate() {
            if r.a[(i, j)] != 0.0 {
                s += &format!("{c} = {}\n", number(r.a[(i, j)]));
            }
        }
        for (k, c) in inputs.iter().enumerate() {
            if r.b[(i, k)] != 0.0 {
                s += &format!("{c} = {}\n", number(r.b[(i, k)]));
            }
        }
    }
    for (o, c) in outputs.iter().enumerate() {
        s += &format!("\n[outputs.{c}]\n");
        for (j, st) in states.iter().enumerate() {
            if r.c[(o, j)] != 0.0 {
                s += &format!("{st} = {}\n", number(r.c[(o, j)]));
            }
        }
        for (k, i) in inputs.iter().enumerate() {
            if r.d[(o, k)] != 0.0 {
                s += &format!("{i} = {}\n", number(r.d[(o, k)]));
            }
        }
    }
    // (quoted and escaped as TOML: a path may hold a quote or a backslash)
    let text = |v: &str| toml_edit::Value::from(v).to_string();
    s += &format!(
        "\n[provenance]\nlinearized_from = {}\ncondition = {}\n",
        text(from).trim(),
        text(&request.describe()).trim()
    );
    Ok(s)
}
