//! A channel map's field path into a decoded message (`angular_velocity.x`,
//! `axes[2]`, `position[name == 'collective']`, `orientation.roll`), checked
//! against a schema once and read off value trees.

use re_ros_msg::deserialize::primitive_array::PrimitiveArray;
use re_ros_msg::deserialize::{TypeResolver, Value};
use re_ros_msg::message_spec::{ArraySize, BuiltInType, MessageSpecification, Type};

use super::RosError;
use super::schema::{RosSchema, canonical, is_numeric, show};
use crate::frames::Quaternion;

/// One step of a field path.
#[derive(Debug, Clone, PartialEq)]
pub enum Segment {
    /// A field by name.
    Field(String),
    /// Element `index` of the array field `field`.
    Index { field: String, index: usize },
    /// The element of the array field `field` where the sibling string array
    /// `key` holds `equals`.
    Select { field: String, key: String, equals: String },
}

/// A channel map's path to one number in a message.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldPath {
    pub text: String,
    pub segments: Vec<Segment>,
}

fn ident(s: &str) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl FieldPath {
    /// Parse `a.b.c`, `axes[2]`, `position[name == 'collective']`.
    pub fn parse(text: &str) -> Result<Self, RosError> {
        let bad = |why: &str| RosError::Path(format!("field `{text}`: {why}"));
        let mut segments = Vec::new();
        let mut rest = text.trim();
        if rest.is_empty() {
            return Err(bad("is empty"));
        }
        while !rest.is_empty() {
            let end = rest.find(['.', '[']).unwrap_or(rest.len());
            let name = &rest[..end];
            if !ident(name) {
                return Err(bad(&format!("`{name}` is not a field name (letters, digits, `_`)")));
            }
            rest = &rest[end..];
            if let Some(after) = rest.strip_prefix('[') {
                let close = after.find(']').ok_or_else(|| bad("has a `[` without its `]`"))?;
                let inner = after[..close].trim();
                rest = &after[close + 1..];
                if let Ok(index) = inner.parse::<usize>() {
                    segments.push(Segment::Index { field: name.to_string(), index });
                } else if let Some((key, value)) = inner.split_once("==") {
                    let (key, value) = (key.trim(), value.trim());
                    let quoted = |q: char| value.len() >= 2 && value.starts_with(q) && value.ends_with(q);
                    if !ident(key) || !(quoted('\'') || quoted('"')) {
                        return Err(bad(&format!("`[{inner}]` is not `[names == 'value']`")));
                    }
                    segments.push(Segment::Select {
                        field: name.to_string(),
                        key: key.to_string(),
                        equals: value[1..value.len() - 1].to_string(),
                    });
                } else {
                    return Err(bad(&format!("`[{inner}]` is neither an index nor `[names == 'value']`")));
                }
            } else {
                segments.push(Segment::Field(name.to_string()));
            }
            if let Some(after) = rest.strip_prefix('.') {
                if after.is_empty() {
                    return Err(bad("ends with `.`"));
                }
                rest = after;
            } else if !rest.is_empty() {
                return Err(bad(&format!("unexpected `{rest}`")));
            }
        }
        Ok(Self { text: text.trim().to_string(), segments })
    }

    /// The path as dotted field names (for JSON messages), if it has no array step.
    pub fn dotted(&self) -> Option<Vec<String>> {
        self.segments
            .iter()
            .map(|s| match s {
                Segment::Field(n) => Some(n.clone()),
                _ => None,
            })
            .collect()
    }

    /// Check the path against a schema: every step exists, arrays are indexed,
    /// and it ends on a number (or the Euler angle of a quaternion).
    pub fn compile(&self, schema: &RosSchema) -> Result<CompiledPath, RosError> {
        let bad = |why: String| RosError::Path(format!("field `{}` of {}: {why}", self.text, schema.type_name()));
        let field_of = |spec: &MessageSpecification, name: &str| -> Result<Type, RosError> {
            spec.fields.iter().find(|f| f.name == name).map(|f| f.ty.clone()).ok_or_else(|| {
                let names: Vec<&str> = spec.fields.iter().map(|f| f.name.as_str()).collect();
                bad(format!("`{name}` is not a field of {} (its fields: {})", spec.name, names.join(", ")))
            })
        };
        let mut spec = schema.root();
        let mut steps = Vec::new();
        let mut leaf: Option<Type> = None;
        for (k, seg) in self.segments.iter().enumerate() {
            let last = k + 1 == self.segments.len();
            if leaf.is_some() {
                return Err(bad(format!("`{}` goes into a number", self.text)));
            }
            let ty = match seg {
                Segment::Field(name) => {
                    // `roll`, `pitch`, `yaw` of a quaternion (unless it has such a field).
                    let euler = match name.as_str() {
                        "roll" => Some(Euler::Roll),
                        "pitch" => Some(Euler::Pitch),
                        "yaw" => Some(Euler::Yaw),
                        _ => None,
                    };
                    if let Some(angle) = euler
                        && last
                        && canonical(&spec.name) == "geometry_msgs/Quaternion"
                        && !spec.fields.iter().any(|f| &f.name == name)
                    {
                        steps.push(Step::Euler(angle));
                        return Ok(CompiledPath { text: self.text.clone(), steps });
                    }
                    steps.push(Step::Field(name.clone()));
                    field_of(spec, name)?
                }
                Segment::Index { field, index } => {
                    let ty = field_of(spec, field)?;
                    let Type::Array { ty: elem, size } = ty else {
                        return Err(bad(format!("`{field}` is not an array")));
                    };
                    if let ArraySize::Fixed(n) = size
                        && *index >= n
                    {
                        return Err(bad(format!("`{field}` has {n} elements, index {index} is beyond")));
                    }
                    steps.push(Step::Field(field.clone()));
                    steps.push(Step::Element(*index));
                    *elem
                }
                Segment::Select { field, key, equals } => {
                    let Type::Array { ty: elem, .. } = field_of(spec, field)? else {
                        return Err(bad(format!("`{field}` is not an array")));
                    };
                    match field_of(spec, key)? {
                        Type::Array { ty, .. } if matches!(*ty, Type::BuiltIn(BuiltInType::String(_))) => {}
                        _ => return Err(bad(format!("`{key}` is not an array of strings to select by"))),
                    }
                    steps.push(Step::Select { field: field.clone(), key: key.clone(), equals: equals.clone() });
                    *elem
                }
            };
            match ty {
                Type::BuiltIn(b) if is_numeric(&b) => leaf = Some(Type::BuiltIn(b)),
                Type::BuiltIn(_) => return Err(bad(format!("`{}` is a string, not a number", self.text))),
                Type::Complex(c) => {
                    let m = schema.resolve(spec, &c).ok_or_else(|| bad(format!("type {} is not defined", show(&c))))?;
                    if let Ok(Some(b)) = m.underlying_type_if_enum_like() {
                        leaf = Some(Type::BuiltIn(b.clone()));
                    } else {
                        spec = m;
                    }
                }
                Type::Array { .. } => {
                    return Err(bad(format!("`{}` is an array: pick an element (`[0]`, `[names == 'x']`)", self.text)));
                }
            }
        }
        if leaf.is_none() {
            let names: Vec<&str> = spec.fields.iter().map(|f| f.name.as_str()).collect();
            return Err(bad(format!(
                "ends on a message of type {}, not a number (its fields: {})",
                spec.name,
                names.join(", ")
            )));
        }
        Ok(CompiledPath { text: self.text.clone(), steps })
    }
}

/// A ZYX Euler angle of a quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Euler {
    Roll,
    Pitch,
    Yaw,
}

#[derive(Debug, Clone, PartialEq)]
pub(super) enum Step {
    Field(String),
    Element(usize),
    Select { field: String, key: String, equals: String },
    Euler(Euler),
}

/// A field path checked against a schema, ready to read decoded messages.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledPath {
    pub(super) text: String,
    pub(super) steps: Vec<Step>,
}

/// A number of a decoded message.
fn number(v: &Value) -> Option<f64> {
    Some(match v {
        Value::Bool(b) => f64::from(u8::from(*b)),
        Value::I8(x) => f64::from(*x),
        Value::U8(x) => f64::from(*x),
        Value::I16(x) => f64::from(*x),
        Value::U16(x) => f64::from(*x),
        Value::I32(x) => f64::from(*x),
        Value::U32(x) => f64::from(*x),
        Value::I64(x) => *x as f64,
        Value::U64(x) => *x as f64,
        Value::F32(x) => f64::from(*x),
        Value::F64(x) => *x,
        _ => return None,
    })
}

fn element(array: &PrimitiveArray, k: usize) -> Option<f64> {
    Some(match array {
        PrimitiveArray::Bool(v) => f64::from(u8::from(*v.get(k)?)),
        PrimitiveArray::I8(v) => f64::from(*v.get(k)?),
        PrimitiveArray::U8(v) => f64::from(*v.get(k)?),
        PrimitiveArray::I16(v) => f64::from(*v.get(k)?),
        PrimitiveArray::U16(v) => f64::from(*v.get(k)?),
        PrimitiveArray::I32(v) => f64::from(*v.get(k)?),
        PrimitiveArray::U32(v) => f64::from(*v.get(k)?),
        PrimitiveArray::I64(v) => *v.get(k)? as f64,
        PrimitiveArray::U64(v) => *v.get(k)? as f64,
        PrimitiveArray::F32(v) => f64::from(*v.get(k)?),
        PrimitiveArray::F64(v) => *v.get(k)?,
        PrimitiveArray::String(_) => return None,
    })
}

fn array_len(v: &Value) -> usize {
    match v {
        Value::Array(a) | Value::Sequence(a) => a.len(),
        Value::PrimitiveArray(p) | Value::PrimitiveSeq(p) => match p {
            PrimitiveArray::Bool(v) => v.len(),
            PrimitiveArray::I8(v) => v.len(),
            PrimitiveArray::U8(v) => v.len(),
            PrimitiveArray::I16(v) => v.len(),
            PrimitiveArray::U16(v) => v.len(),
            PrimitiveArray::I32(v) => v.len(),
            PrimitiveArray::U32(v) => v.len(),
            PrimitiveArray::I64(v) => v.len(),
            PrimitiveArray::U64(v) => v.len(),
            PrimitiveArray::F32(v) => v.len(),
            PrimitiveArray::F64(v) => v.len(),
            PrimitiveArray::String(v) => v.len(),
        },
        _ => 0,
    }
}

/// Where a path has got to in a message: a value, or a number already.
enum At<'v> {
    Value(&'v Value),
    Number(f64),
}

impl CompiledPath {
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The number the path names in a decoded message.
    pub fn read(&self, message: &Value) -> Result<f64, RosError> {
        let bad = |why: String| RosError::Path(format!("field `{}`: {why}", self.text));
        let mut at = At::Value(message);
        for step in &self.steps {
            let At::Value(v) = at else { return Err(bad("goes into a number".into())) };
            at = match step {
                Step::Field(name) => match v {
                    Value::Message(m) => {
                        At::Value(m.get(name).ok_or_else(|| bad(format!("no `{name}` in the message")))?)
                    }
                    _ => return Err(bad(format!("`{name}` is not in a message"))),
                },
                Step::Element(k) => match v {
                    Value::Array(a) | Value::Sequence(a) => At::Value(
                        a.get(*k)
                            .ok_or_else(|| bad(format!("the array has {} elements, index {k} is beyond", a.len())))?,
                    ),
                    Value::PrimitiveArray(p) | Value::PrimitiveSeq(p) => {
                        At::Number(element(p, *k).ok_or_else(|| {
                            bad(format!("the array has {} elements, index {k} is beyond", array_len(v)))
                        })?)
                    }
                    _ => return Err(bad("indexes something that is not an array".into())),
                },
                Step::Select { field, key, equals } => {
                    let Value::Message(m) = v else {
                        return Err(bad("selects in something that is not a message".into()));
                    };
                    let names = match m.get(key) {
                        Some(
                            Value::PrimitiveArray(PrimitiveArray::String(n))
                            | Value::PrimitiveSeq(PrimitiveArray::String(n)),
                        ) => n,
                        _ => return Err(bad(format!("`{key}` is not an array of strings"))),
                    };
                    let Some(k) = names.iter().position(|n| n == equals) else {
                        let listed: Vec<&str> = names.iter().take(20).map(String::as_str).collect();
                        return Err(bad(format!(
                            "`{equals}` is not among the message's {key} ({})",
                            listed.join(", ")
                        )));
                    };
                    let array = m.get(field).ok_or_else(|| bad(format!("no `{field}` in the message")))?;
                    match array {
                        Value::Array(a) | Value::Sequence(a) => At::Value(a.get(k).ok_or_else(|| {
                            bad(format!("`{equals}` is {key}[{k}] but `{field}` has {} elements", a.len()))
                        })?),
                        Value::PrimitiveArray(p) | Value::PrimitiveSeq(p) => {
                            At::Number(element(p, k).ok_or_else(|| {
                                bad(format!("`{equals}` is {key}[{k}] but `{field}` has {} elements", array_len(array)))
                            })?)
                        }
                        _ => return Err(bad(format!("`{field}` is not an array"))),
                    }
                }
                Step::Euler(angle) => {
                    let Value::Message(m) = v else { return Err(bad("is not a quaternion".into())) };
                    let c =
                        |k: &str| m.get(k).and_then(number).ok_or_else(|| bad(format!("the quaternion has no `{k}`")));
                    let q = Quaternion { x: c("x")?, y: c("y")?, z: c("z")?, w: c("w")? };
                    let (roll, pitch, yaw) = q.euler_zyx();
                    At::Number(match angle {
                        Euler::Roll => roll,
                        Euler::Pitch => pitch,
                        Euler::Yaw => yaw,
                    })
                }
            };
        }
        match at {
            At::Number(x) => Ok(x),
            At::Value(v) => number(v).ok_or_else(|| bad("is not a number".into())),
        }
    }
}
