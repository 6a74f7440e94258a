//! The model file: a linear model the user writes, in TOML (the format is
//! in `docs/models.md`).  Parsed strictly: an unknown key, an unknown channel
//! or name, a name given twice, an expression that does not parse, each is an
//! error naming the file, the line and the thing.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use super::expr::{Expr, ExprError};
use crate::record::channels::Channel;

/// Why a model file cannot be read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ModelFileError {
    #[error("cannot read model file {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("model file {origin}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Invalid { origin: String, line: Option<usize>, message: String },
}

/// The constants a model's entries may name that the record's flight
/// condition gives (each maneuver's, at its condition): the true airspeed,
/// the dynamic pressure, the air's density, gravity, the trim's pitch and roll
/// attitudes, each in the unit its name carries.
pub const CONDITION_CONSTANTS: [&str; 11] = [
    "V_m_s",
    "V_ft_s",
    "V_kt",
    "qbar_pa",
    "qbar_psf",
    "rho_kg_m3",
    "rho_slug_ft3",
    "g_m_s2",
    "g_ft_s2",
    "theta_trim_rad",
    "phi_trim_rad",
];

/// A model's form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// ẋ = A x + B u + b_x, y = C x + D u + b_y (each an entry of expressions).
    StateSpace,
    /// y(s)/u(s) = N(s)/D(s) e^(-τ s): a low-order equivalent system.
    TransferFunction,
}

/// What a name in an expression stands for.
#[derive(Debug, Clone, PartialEq)]
pub enum Slot {
    /// Parameter `.0` of [`ModelFile::parameters`].
    Parameter(usize),
    /// A constant of the file.
    Constant(f64),
    /// A constant of the flight condition ([`CONDITION_CONSTANTS`] index).
    Condition(usize),
}

/// A named parameter: its value, and its bounds where it is free.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub value: f64,
    /// `Some((min, max))`: free within them; `None`: held.
    pub bounds: Option<(f64, f64)>,
    pub unit: String,
}

/// An input's time delay, s: its value, and its largest where it is free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputDelay {
    pub value_s: f64,
    pub max_s: Option<f64>,
}

/// One entry of a matrix: its row, its column, its expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub row: usize,
    pub col: usize,
    pub expr: Expr,
}

/// The state-space form's entries.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StateSpace {
    pub a: Vec<Entry>,
    pub b: Vec<Entry>,
    /// Constant terms of the state equations (column 0).
    pub bias_x: Vec<Entry>,
    pub c: Vec<Entry>,
    pub d: Vec<Entry>,
}

/// The transfer function's polynomials in s, highest power first.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    pub numerator: Vec<Expr>,
    pub denominator: Vec<Expr>,
}

/// How the file asks its model to be identified (`[fit]`).
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitTable {
    pub method: Option<crate::fit::spec::Method>,
    /// Every output's measurement bias, or one per output.
    pub biases: Option<Biases>,
    /// States whose initial value each maneuver estimates.
    #[serde(default)]
    pub initial_conditions: Vec<String>,
    /// Inputs whose offset each maneuver estimates.
    #[serde(default)]
    pub input_offsets: Vec<String>,
    pub pre_input_s: Option<f64>,
    pub max_window_s: Option<f64>,
    pub max_iterations: Option<u32>,
    /// Hold the free parameters the record cannot see before fitting (off:
    /// the user chose which are free).
    #[serde(default)]
    pub drop_insensitive: bool,
    /// How dy/dθ is computed (`variational`, `differences`; see the fit spec).
    pub sensitivities: Option<crate::fit::spec::SensitivityMethod>,
    #[serde(default)]
    pub maneuvers: crate::fit::spec::ManeuverSelection,
}

/// The outputs' biases: one mode for all, or one per output.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Biases {
    All(crate::fit::spec::BiasMode),
    Each(BTreeMap<String, crate::fit::spec::BiasMode>),
}

/// A model file, parsed and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    pub name: String,
    pub description: String,
    /// Path of the file (for messages), and its text (for provenance and the
    /// fitted file).
    pub origin: String,
    pub text: String,
    pub form: Form,
    pub states: Vec<String>,
    pub inputs: Vec<Channel>,
    pub outputs: Vec<Channel>,
    pub parameters: Vec<Parameter>,
    /// Each name an expression may use, in slot order.
    pub names: Vec<(String, Slot)>,
    pub state_space: StateSpace,
    pub transfer_function: Option<TransferFunction>,
    /// One per input, where the file gives any (`[delays]`).
    pub delays: Option<Vec<InputDelay>>,
    pub fit: FitTable,
    /// The plausibility limits of the record's channels beyond the
    /// convention's (the aircraft's, not the UH-1H's): channel, min, max.
    pub limits: Vec<(Channel, f64, f64)>,
    /// Where the file came from a nonlinear model's linearisation
    /// (`uh1h-fit linearize`): what was linearised, at which condition, and
    /// each parameter's value there (its `[provenance]`).
    pub linearization: Option<Linearized>,
}

/// A nonlinear model's derivatives a model file was filled with.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearized {
    pub from: String,
    pub condition: String,
    pub values: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    model: RawHeader,
    #[serde(default)]
    constants: BTreeMap<String, Spanned<f64>>,
    #[serde(default)]
    parameters: BTreeMap<String, Spanned<toml::Value>>,
    #[serde(default)]
    derivatives: BTreeMap<String, Spanned<BTreeMap<String, Spanned<toml::Value>>>>,
    #[serde(default)]
    outputs: BTreeMap<String, Spanned<BTreeMap<String, Spanned<toml::Value>>>>,
    #[serde(default)]
    delays: BTreeMap<String, Spanned<toml::Value>>,
    #[serde(default)]
    fit: Option<FitTable>,
    #[serde(default)]
    limits: BTreeMap<String, Spanned<[f64; 2]>>,
    /// Written by a fit or a linearisation: its `linearization` is read.
    #[serde(default)]
    provenance: Option<toml::Table>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeader {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default = "state_space")]
    form: Form,
    #[serde(default)]
    states: Vec<Spanned<String>>,
    #[serde(default)]
    inputs: Vec<Spanned<String>>,
    #[serde(default)]
    outputs: Vec<Spanned<String>>,
    /// The transfer function's input and output.
    input: Option<Spanned<String>>,
    output: Option<Spanned<String>>,
    #[serde(default)]
    numerator: Vec<Spanned<toml::Value>>,
    #[serde(default)]
    denominator: Vec<Spanned<toml::Value>>,
}

fn state_space() -> Form {
    Form::StateSpace
}

/// A parameter (or a delay) as the file gives it: a number (held), or a
/// table.
#[derive(Debug)]
enum RawParameter {
    Value(f64),
    Table(ParameterTable),
}

#[derive(Debug, Default)]
struct ParameterTable {
    value: f64,
    min: Option<f64>,
    max: Option<f64>,
    fixed: bool,
    unit: String,
}

/// The keys of a parameter's table.
const PARAMETER_KEYS: [&str; 5] = ["value", "min", "max", "fixed", "unit"];

/// A number of the file (an integer read as one).
fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

impl RawParameter {
    /// The parameter `what` of the value `v`, or why it is none.
    fn of(v: &toml::Value, what: &str) -> Result<RawParameter, String> {
        if let Some(x) = number(v) {
            return Ok(RawParameter::Value(x));
        }
        let toml::Value::Table(t) = v else {
            return Err(format!(
                "{what} is a number (held) or a table {{ value, min, max }} (free), not {}",
                v.type_str()
            ));
        };
        let mut p = ParameterTable::default();
        let mut has_value = false;
        for (k, x) in t {
            let num = || number(x).ok_or_else(|| format!("{what}: `{k}` must be a number"));
            match k.as_str() {
                "value" => {
                    p.value = num()?;
                    has_value = true;
                }
                "min" => p.min = Some(num()?),
                "max" => p.max = Some(num()?),
                "fixed" => p.fixed = x.as_bool().ok_or_else(|| format!("{what}: `fixed` must be true or false"))?,
                "unit" => p.unit = x.as_str().ok_or_else(|| format!("{what}: `unit` must be a string"))?.to_string(),
                _ => return Err(format!("{what}: unknown field `{k}` (the fields are {})", PARAMETER_KEYS.join(", "))),
            }
        }
        if !has_value {
            return Err(format!("{what} needs its `value`"));
        }
        Ok(RawParameter::Table(p))
    }
}

/// The key of a matrix row's constant term.
const BIAS_KEY: &str = "bias";

impl ModelFile {
    /// Read and check the model file at `path`.
    pub fn load(path: &Path) -> Result<ModelFile, ModelFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ModelFileError::Io { path: path.display().to_string(), source })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse and check a model file's text; `origin` names it in messages.
    // Long: The file's sections in order (signals, names, entries, delays, limits), each checked against the ones before.
    #[allow(clippy::too_many_lines)]
    pub fn from_toml_str(text: &str, origin: &str) -> Result<ModelFile, ModelFileError> {
        let line_of = |span: std::ops::Range<usize>| text[..span.start.min(text.len())].matches('\n').count() + 1;
        let err = |line: Option<usize>, message: String| ModelFileError::Invalid {
            origin: origin.to_string(),
            line,
            message,
        };
        let raw: RawFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(&line_of);
            err(line, e.message().to_string())
        })?;
        let h = &raw.model;
        let channel = |s: &Spanned<String>, what: &str| -> Result<Channel, ModelFileError> {
            Channel::of_name(s.get_ref()).ok_or_else(|| {
                err(
                    Some(line_of(s.span())),
                    format!(
                        "{what} `{}` is not a channel name (lower-case letters, digits and `_`, its unit at the end: \
                         alpha_rad)",
                        s.get_ref()
                    ),
                )
            })
        };
        let (states, inputs, outputs, transfer) = match h.form {
            Form::StateSpace => {
                for (what, list) in [("states", &h.states), ("inputs", &h.inputs), ("outputs", &h.outputs)] {
                    if list.is_empty() {
                        return Err(err(None, format!("[model] needs {what} (a list of names)")));
                    }
                }
                if h.input.is_some() || h.output.is_some() || !h.numerator.is_empty() || !h.denominator.is_empty() {
                    return Err(err(
                        None,
                        "input, output, numerator and denominator belong to form = \"transfer_function\"".into(),
                    ));
                }
                let inputs = h.inputs.iter().map(|s| channel(s, "input")).collect::<Result<Vec<_>, _>>()?;
                let outputs = h.outputs.iter().map(|s| channel(s, "output")).collect::<Result<Vec<_>, _>>()?;
                let states: Vec<String> = h.states.iter().map(|s| s.get_ref().clone()).collect();
                (states, inputs, outputs, None)
            }
            Form::TransferFunction => {
                if !h.states.is_empty() || !h.inputs.is_empty() || !h.outputs.is_empty() {
                    return Err(err(
                        None,
                        "a transfer function names its `input` and `output`; states, inputs and outputs belong to \
                         form = \"state_space\""
                            .into(),
                    ));
                }
                if !raw.derivatives.is_empty() || !raw.outputs.is_empty() {
                    return Err(err(None, "a transfer function has no [derivatives] or [outputs] tables".into()));
                }
                let (Some(i), Some(o)) = (&h.input, &h.output) else {
                    return Err(err(None, "a transfer function needs its `input` and its `output`".into()));
                };
                if h.denominator.len() < 2 {
                    return Err(err(None, "the denominator needs degree 1 at least (two coefficients or more)".into()));
                }
                if h.numerator.is_empty() || h.numerator.len() > h.denominator.len() {
                    return Err(err(
                        None,
                        format!(
                            "the numerator has {} coefficients: it needs one at least and no more than the \
                             denominator's {} (a proper transfer function)",
                            h.numerator.len(),
                            h.denominator.len()
                        ),
                    ));
                }
                let n = h.denominator.len() - 1;
                let states = (1..=n).map(|k| format!("x{k}")).collect();
                (states, vec![channel(i, "input")?], vec![channel(o, "output")?], Some(()))
            }
        };
        // Names: each once, among the signals, parameters and constants.
        let mut taken: BTreeMap<String, String> = BTreeMap::new();
        let mut take = |name: &str, what: String, line: Option<usize>| -> Result<(), ModelFileError> {
            if let Some(first) = taken.get(name) {
                return Err(err(line, format!("`{name}` is named twice: {first} and {what}")));
            }
            taken.insert(name.to_string(), what);
            Ok(())
        };
        for (k, s) in states.iter().enumerate() {
            let line = h.states.get(k).map(|s| line_of(s.span()));
            if Channel::of_name(s).is_none() {
                return Err(err(line, format!("state `{s}` is not a plain name (letters, digits, `_`)")));
            }
            take(s, "a state".into(), line)?;
        }
        for (k, c) in inputs.iter().enumerate() {
            let line = h.inputs.get(k).or(h.input.as_ref()).map(|s| line_of(s.span()));
            take(c.name(), "an input".into(), line)?;
        }
        for (k, c) in outputs.iter().enumerate() {
            let line = h.outputs.get(k).or(h.output.as_ref()).map(|s| line_of(s.span()));
            if outputs[..k].contains(c) {
                return Err(err(line, format!("output `{c}` is listed twice")));
            }
            if inputs.contains(c) {
                return Err(err(line, format!("`{c}` is both an input and an output")));
            }
        }
        let mut names: Vec<(String, Slot)> = Vec::new();
        let mut parameters = Vec::new();
        for (name, p) in &raw.parameters {
            let line = Some(line_of(p.span()));
            check_name(name).map_err(|m| err(line, m))?;
            if CONDITION_CONSTANTS.contains(&name.as_str()) {
                return Err(err(
                    line,
                    format!("`{name}` is a constant of the flight condition: the record gives it, not a parameter"),
                ));
            }
            take(name, "a parameter".into(), line)?;
            let parameter = match RawParameter::of(p.get_ref(), &format!("parameter `{name}`"))
                .map_err(|m| err(line, m))?
            {
                RawParameter::Value(v) => Parameter { name: name.clone(), value: v, bounds: None, unit: String::new() },
                RawParameter::Table(t) => {
                    let bounds = match (t.min, t.max, t.fixed) {
                        (_, _, true) => None,
                        (Some(lo), Some(hi), false) => {
                            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                                return Err(err(
                                    line,
                                    format!("parameter `{name}`: bounds [{lo}, {hi}] must be finite with min < max"),
                                ));
                            }
                            if !(lo..=hi).contains(&t.value) {
                                return Err(err(
                                    line,
                                    format!(
                                        "parameter `{name}` starts at {}, outside its bounds [{lo}, {hi}]",
                                        t.value
                                    ),
                                ));
                            }
                            Some((lo, hi))
                        }
                        _ => {
                            return Err(err(
                                line,
                                format!("parameter `{name}` is free with `min` and `max`, or held with `fixed = true`"),
                            ));
                        }
                    };
                    Parameter { name: name.clone(), value: t.value, bounds, unit: t.unit.clone() }
                }
            };
            if !parameter.value.is_finite() {
                return Err(err(line, format!("parameter `{name}` is not a finite number")));
            }
            names.push((name.clone(), Slot::Parameter(parameters.len())));
            parameters.push(parameter);
        }
        for (name, v) in &raw.constants {
            let line = Some(line_of(v.span()));
            check_name(name).map_err(|m| err(line, m))?;
            if CONDITION_CONSTANTS.contains(&name.as_str()) {
                return Err(err(
                    line,
                    format!("constant `{name}` is the flight condition's: the record gives it, the file does not"),
                ));
            }
            take(name, "a constant".into(), line)?;
            if !v.get_ref().is_finite() {
                return Err(err(line, format!("constant `{name}` is not a finite number")));
            }
            names.push((name.clone(), Slot::Constant(*v.get_ref())));
        }
        for (k, name) in CONDITION_CONSTANTS.iter().enumerate() {
            if let Some(what) = taken.get(*name) {
                return Err(err(None, format!("`{name}` is a constant of the flight condition, not {what}")));
            }
            names.push((name.to_string(), Slot::Condition(k)));
        }
        let resolve = |n: &str| names.iter().position(|(m, _)| m == n);
        let parse = |e: &Spanned<toml::Value>, what: &str| -> Result<Expr, ModelFileError> {
            let line = Some(line_of(e.span()));
            match (number(e.get_ref()), e.get_ref()) {
                (Some(v), _) if v.is_finite() => Ok(Expr::Number(v)),
                (Some(v), _) => Err(err(line, format!("{what}: {v} is not a finite number"))),
                (None, toml::Value::String(t)) => {
                    Expr::parse(t, &resolve).map_err(|e: ExprError| err(line, format!("{what}: {e}")))
                }
                (None, v) => Err(err(
                    line,
                    format!("{what}: an entry is a number or an expression in a string, not {}", v.type_str()),
                )),
            }
        };
        let mut ss = StateSpace::default();
        let mut tf = None;
        if transfer.is_some() {
            let numerator = h.numerator.iter().map(|e| parse(e, "numerator")).collect::<Result<Vec<_>, _>>()?;
            let denominator = h.denominator.iter().map(|e| parse(e, "denominator")).collect::<Result<Vec<_>, _>>()?;
            if denominator[0].number() == Some(0.0) {
                return Err(err(
                    h.denominator.first().map(|e| line_of(e.span())),
                    "the denominator's leading coefficient is zero".into(),
                ));
            }
            tf = Some(TransferFunction { numerator, denominator });
        } else {
            for (state, row) in &raw.derivatives {
                let line = Some(line_of(row.span()));
                let Some(i) = states.iter().position(|s| s == state) else {
                    return Err(err(line, format!("[derivatives.{state}]: `{state}` is not one of the states")));
                };
                for (col, e) in row.get_ref() {
                    let what = format!("[derivatives.{state}] {col}");
                    let expr = parse(e, &what)?;
                    if col == BIAS_KEY {
                        ss.bias_x.push(Entry { row: i, col: 0, expr });
                    } else if let Some(j) = states.iter().position(|s| s == col) {
                        ss.a.push(Entry { row: i, col: j, expr });
                    } else if let Some(k) = inputs.iter().position(|c| c.name() == col) {
                        ss.b.push(Entry { row: i, col: k, expr });
                    } else {
                        return Err(err(
                            Some(line_of(e.span())),
                            format!("{what}: `{col}` is neither a state nor an input (nor `{BIAS_KEY}`)"),
                        ));
                    }
                }
            }
            for (output, row) in &raw.outputs {
                let line = Some(line_of(row.span()));
                let Some(o) = outputs.iter().position(|c| c.name() == output) else {
                    return Err(err(line, format!("[outputs.{output}]: `{output}` is not one of the outputs")));
                };
                for (col, e) in row.get_ref() {
                    let what = format!("[outputs.{output}] {col}");
                    let expr = parse(e, &what)?;
                    if col == BIAS_KEY {
                        return Err(err(
                            Some(line_of(e.span())),
                            format!("{what}: an output's bias is a fit's (`[fit] biases`), not the model's"),
                        ));
                    } else if let Some(j) = states.iter().position(|s| s == col) {
                        ss.c.push(Entry { row: o, col: j, expr });
                    } else if let Some(k) = inputs.iter().position(|c| c.name() == col) {
                        ss.d.push(Entry { row: o, col: k, expr });
                    } else {
                        return Err(err(
                            Some(line_of(e.span())),
                            format!("{what}: `{col}` is neither a state nor an input"),
                        ));
                    }
                }
            }
            // An output without an equation is the state of its name.
            for (o, c) in outputs.iter().enumerate() {
                if raw.outputs.contains_key(c.name()) {
                    continue;
                }
                match states.iter().position(|s| s == c.name()) {
                    Some(j) => ss.c.push(Entry { row: o, col: j, expr: Expr::Number(1.0) }),
                    None => {
                        return Err(err(
                            h.outputs.get(o).map(|s| line_of(s.span())),
                            format!("output `{c}` is no state: it needs its equation, [outputs.{c}]"),
                        ));
                    }
                }
            }
        }
        let mut delays = None;
        if !raw.delays.is_empty() {
            let mut list = vec![InputDelay { value_s: 0.0, max_s: None }; inputs.len()];
            for (input, d) in &raw.delays {
                let line = Some(line_of(d.span()));
                let Some(k) = inputs.iter().position(|c| c.name() == input) else {
                    return Err(err(line, format!("delays: `{input}` is not one of the inputs")));
                };
                list[k] = match RawParameter::of(d.get_ref(), &format!("delays.{input}")).map_err(|m| err(line, m))? {
                    RawParameter::Value(v) => InputDelay { value_s: v, max_s: None },
                    RawParameter::Table(t) => {
                        if t.min.is_some_and(|m| m != 0.0) {
                            return Err(err(line, format!("delays.{input}: a delay's least is 0 s")));
                        }
                        InputDelay { value_s: t.value, max_s: if t.fixed { None } else { t.max } }
                    }
                };
                let d = list[k];
                if !(d.value_s.is_finite()
                    && d.value_s >= 0.0
                    && d.max_s.is_none_or(|m| m > 0.0 && m <= 2.0 && d.value_s <= m))
                {
                    return Err(err(line, format!("delays.{input}: need 0 <= value <= max, 0 < max <= 2 s")));
                }
            }
            delays = Some(list);
        }
        let mut limits = Vec::new();
        for (name, span) in &raw.limits {
            let line = Some(line_of(span.span()));
            let ch = Channel::of_name(name).ok_or_else(|| err(line, format!("limits: `{name}` is not a channel")))?;
            let [lo, hi] = *span.get_ref();
            if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
                return Err(err(line, format!("limits.{name}: [{lo}, {hi}] needs min < max")));
            }
            limits.push((ch, lo, hi));
        }
        let fit = raw.fit.unwrap_or_default();
        for s in &fit.initial_conditions {
            if !states.contains(s) {
                return Err(err(None, format!("[fit] initial_conditions: `{s}` is not one of the states")));
            }
        }
        for s in &fit.input_offsets {
            if !inputs.iter().any(|c| c.name() == s) {
                return Err(err(None, format!("[fit] input_offsets: `{s}` is not one of the inputs")));
            }
        }
        if let Some(Biases::Each(map)) = &fit.biases {
            for k in map.keys() {
                if !outputs.iter().any(|c| c.name() == k) {
                    return Err(err(None, format!("[fit] biases: `{k}` is not one of the outputs")));
                }
            }
        }
        let linearization = raw.provenance.as_ref().and_then(|p| {
            let values = p.get("linearization")?.as_table()?;
            Some(Linearized {
                from: p.get("linearized_from").and_then(|v| v.as_str()).unwrap_or_default().to_string(),
                condition: p.get("condition").and_then(|v| v.as_str()).unwrap_or_default().to_string(),
                values: values.iter().filter_map(|(k, v)| Some((k.clone(), number(v)?))).collect(),
            })
        });
        Ok(ModelFile {
            linearization,
            name: h.name.clone(),
            description: h.description.clone(),
            origin: origin.to_string(),
            text: text.to_string(),
            form: h.form,
            states,
            inputs,
            outputs,
            parameters,
            names,
            state_space: ss,
            transfer_function: tf,
            delays,
            fit,
            limits,
        })
    }

    /// The record channels a record must carry for this model: its inputs
    /// and outputs.
    pub fn channels(&self) -> Vec<Channel> {
        self.inputs.iter().chain(&self.outputs).copied().collect()
    }

    /// The parameter named `name`.
    pub fn parameter(&self, name: &str) -> Option<&Parameter> {
        self.parameters.iter().find(|p| p.name == name)
    }
}

/// A parameter's or constant's name: letters, digits and `_`, a letter first.
fn check_name(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let ok = chars.next().is_some_and(|c| c.is_alphabetic()) && chars.all(|c| c.is_alphanumeric() || c == '_');
    if ok { Ok(()) } else { Err(format!("`{name}` is not a name (letters, digits and `_`, a letter first)")) }
}
