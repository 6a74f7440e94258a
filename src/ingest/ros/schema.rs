//! A ROS 2 message schema: parsed by `re_ros_msg`, checked (every type resolves,
//! no recursion, nesting at most [`MAX_DEPTH`], every array element at least
//! one byte on the wire), each payload walked once without allocating before
//! it is decoded into a value tree.

use std::collections::HashMap;

use re_cdr::{BigEndian, CdrEndian, CdrReader, LittleEndian};
use re_ros_msg::MessageSchema;
use re_ros_msg::deserialize::{TypeResolver, Value, decode_message};
use re_ros_msg::message_spec::{ArraySize, BuiltInType, ComplexType, MessageSpecification, Type, message_package};

use super::{MAX_DEPTH, MAX_MESSAGES_PER_PAYLOAD, RosError};

/// `pkg/msg/Type` and `pkg/Type` name the same type.
pub(super) fn canonical(name: &str) -> String {
    match name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

/// A parsed and checked ROS 2 message schema.
#[derive(Debug, Clone)]
pub struct RosSchema {
    schema: MessageSchema,
    /// Canonical type name to its index in `schema.dependencies`.
    by_name: HashMap<String, usize>,
}

impl TypeResolver for RosSchema {
    fn resolve(&self, scope: &MessageSpecification, ty: &ComplexType) -> Option<&MessageSpecification> {
        let full = match ty {
            ComplexType::Absolute { package, name } => canonical(&format!("{package}/{name}")),
            ComplexType::Relative { name } => match message_package(&scope.name) {
                Some(pkg) => canonical(&format!("{}/{name}", pkg)),
                None => name.clone(),
            },
        };
        let found = self.by_name.get(&full).or_else(|| match ty {
            // A bare `Header` is std_msgs' (ROS 1 habit, still in ROS 2 definitions).
            ComplexType::Relative { name } if name == "Header" => self.by_name.get("std_msgs/Header"),
            _ => None,
        });
        found.map(|&i| &self.schema.dependencies[i])
    }
}

pub(super) fn builtin_size(b: &BuiltInType) -> usize {
    match b {
        BuiltInType::Bool | BuiltInType::Byte | BuiltInType::Char | BuiltInType::Int8 | BuiltInType::UInt8 => 1,
        BuiltInType::Int16 | BuiltInType::UInt16 => 2,
        BuiltInType::Int32 | BuiltInType::UInt32 | BuiltInType::Float32 => 4,
        BuiltInType::Int64 | BuiltInType::UInt64 | BuiltInType::Float64 => 8,
        BuiltInType::String(_) | BuiltInType::WString(_) => 4,
    }
}

pub(super) fn is_numeric(b: &BuiltInType) -> bool {
    !matches!(b, BuiltInType::String(_) | BuiltInType::WString(_))
}

/// Whether `text` has a string literal that is a lone quote (`string A="`), which
/// the `re_ros_msg` 0.36 parser panics on.  Over-approximates: any lone quote
/// between separators outside a comment.
fn has_lone_quote_literal(text: &str) -> bool {
    text.lines().any(|line| {
        let (mut quote, mut escaped, mut end) = (None::<char>, false, line.len());
        for (i, c) in line.char_indices() {
            if escaped {
                escaped = false;
                continue;
            }
            match c {
                '\\' if quote.is_some() => escaped = true,
                '"' | '\'' if quote.is_none() => quote = Some(c),
                '"' | '\'' if quote == Some(c) => quote = None,
                '#' if quote.is_none() => {
                    end = i;
                    break;
                }
                _ => {}
            }
        }
        line[..end]
            .split(|c: char| c.is_whitespace() || matches!(c, ',' | '[' | ']' | '='))
            .any(|piece| piece == "\"" || piece == "'")
    })
}

impl RosSchema {
    /// Parse the schema text of a channel whose schema is named `name`
    /// (`sensor_msgs/msg/Imu`), and check it.
    pub fn parse(name: &str, text: &str) -> Result<Self, RosError> {
        if has_lone_quote_literal(text) {
            return Err(RosError::Schema(format!("schema `{name}` has a string literal that is a lone quote")));
        }
        let schema = std::panic::catch_unwind(|| MessageSchema::parse(name, text))
            .map_err(|_| RosError::Schema(format!("schema `{name}` cannot be parsed")))?
            .map_err(|e| RosError::Schema(format!("schema `{name}`: {e:#}")))?;
        let mut by_name = HashMap::new();
        for (i, dep) in schema.dependencies.iter().enumerate() {
            // The first definition of a name wins, as on a ROS message search path.
            by_name.entry(canonical(&dep.name)).or_insert(i);
        }
        let s = Self { schema, by_name };
        s.check()?;
        Ok(s)
    }

    /// The message type's name as the schema gives it.
    pub fn type_name(&self) -> &str {
        &self.schema.spec.name
    }

    pub(super) fn root(&self) -> &MessageSpecification {
        &self.schema.spec
    }

    /// Static checks: every type resolves, no type contains itself, nesting is at
    /// most [`MAX_DEPTH`], no `wstring`, every message and every array element
    /// takes at least one byte on the wire (so a payload's value tree is bounded
    /// by its length).
    fn check(&self) -> Result<(), RosError> {
        struct Walk<'s> {
            s: &'s RosSchema,
            stack: Vec<String>,
            sizes: HashMap<String, usize>,
        }
        impl Walk<'_> {
            fn message(&mut self, spec: &MessageSpecification) -> Result<usize, RosError> {
                if let Some(n) = self.sizes.get(&spec.name) {
                    return Ok(*n);
                }
                if self.stack.len() >= MAX_DEPTH {
                    return Err(RosError::Schema(format!("message types nest deeper than {MAX_DEPTH}")));
                }
                if self.stack.contains(&spec.name) {
                    return Err(RosError::Schema(format!("message type `{}` contains itself", spec.name)));
                }
                let size = if matches!(spec.underlying_type_if_enum_like(), Ok(Some(_))) {
                    1
                } else {
                    self.stack.push(spec.name.clone());
                    let mut total = 0usize;
                    for f in &spec.fields {
                        let n = self
                            .of(spec, &f.ty)
                            .map_err(|e| RosError::Schema(format!("field `{}` of {}: {e}", f.name, spec.name)))?;
                        total = total.saturating_add(n);
                    }
                    self.stack.pop();
                    total
                };
                if size == 0 {
                    return Err(RosError::Schema(format!("message type `{}` takes no bytes on the wire", spec.name)));
                }
                self.sizes.insert(spec.name.clone(), size);
                Ok(size)
            }
            fn of(&mut self, scope: &MessageSpecification, t: &Type) -> Result<usize, RosError> {
                Ok(match t {
                    Type::BuiltIn(BuiltInType::WString(_)) => {
                        return Err(RosError::Schema("wstring is not supported".into()));
                    }
                    Type::BuiltIn(b) => builtin_size(b),
                    Type::Complex(c) => {
                        let m = self
                            .s
                            .resolve(scope, c)
                            .ok_or_else(|| RosError::Schema(format!("type {} is not defined", show(c))))?;
                        self.message(m)?
                    }
                    Type::Array { ty, size } => {
                        let e = self.of(scope, ty)?;
                        match size {
                            ArraySize::Fixed(n) => e.saturating_mul(*n),
                            ArraySize::Bounded(_) | ArraySize::Unbounded => 4,
                        }
                    }
                })
            }
        }
        Walk { s: self, stack: Vec::new(), sizes: HashMap::new() }.message(self.root()).map(|_| ())
    }

    /// Decode one message (with its 4-byte CDR encapsulation header).
    pub fn decode(&self, data: &[u8]) -> Result<Value, RosError> {
        if data.len() < 4 {
            return Err(RosError::Payload(format!("{} bytes is too short for a CDR message", data.len())));
        }
        let body = &data[4..];
        let out = match (data[0], data[1]) {
            (0, 0) => self.decode_in(&mut CdrReader::<BigEndian>::new(body), &mut CdrReader::<BigEndian>::new(body)),
            (0, 1) => {
                self.decode_in(&mut CdrReader::<LittleEndian>::new(body), &mut CdrReader::<LittleEndian>::new(body))
            }
            (a, b) => return Err(RosError::Payload(format!("CDR representation {a:#04x}{b:02x} is not plain CDR"))),
        };
        out.map_err(|e| RosError::Payload(format!("{}: {e}", self.type_name())))
    }

    fn decode_in<BO: CdrEndian>(
        &self,
        check: &mut CdrReader<'_, BO>,
        read: &mut CdrReader<'_, BO>,
    ) -> Result<Value, RosError> {
        let mut budget = MAX_MESSAGES_PER_PAYLOAD;
        self.walk_message(check, self.root(), &mut budget)?;
        decode_message(read, self.root(), self).map_err(|e| RosError::Payload(e.to_string()))
    }

    /// Walk a payload as `decode_message` reads it, allocating nothing, and refuse
    /// an array longer than the bytes left before the decoder reserves room for it.
    pub(super) fn walk_message<BO: CdrEndian>(
        &self,
        rd: &mut CdrReader<'_, BO>,
        spec: &MessageSpecification,
        budget: &mut usize,
    ) -> Result<(), RosError> {
        *budget =
            budget.checked_sub(1).ok_or(RosError::Payload("more nested messages than one payload may hold".into()))?;
        for f in &spec.fields {
            self.walk_value(rd, spec, &f.ty, budget)?;
        }
        Ok(())
    }

    fn walk_scalar<BO: CdrEndian>(rd: &mut CdrReader<'_, BO>, b: &BuiltInType) -> Result<(), RosError> {
        let e = |e: re_cdr::Error| RosError::Payload(e.to_string());
        match b {
            BuiltInType::String(_) => {
                let n = rd.read_u32().map_err(e)? as usize;
                rd.read_bytes(n).map_err(e)?;
            }
            BuiltInType::WString(_) => return Err(RosError::Payload("wstring is not supported".into())),
            other => {
                let s = builtin_size(other);
                rd.align(s).map_err(e)?;
                rd.read_bytes(s).map_err(e)?;
            }
        }
        Ok(())
    }

    pub(super) fn walk_value<BO: CdrEndian>(
        &self,
        rd: &mut CdrReader<'_, BO>,
        scope: &MessageSpecification,
        t: &Type,
        budget: &mut usize,
    ) -> Result<(), RosError> {
        match t {
            Type::BuiltIn(b) => Self::walk_scalar(rd, b),
            Type::Complex(c) => {
                let m = self
                    .resolve(scope, c)
                    .ok_or_else(|| RosError::Payload(format!("type {} is not defined", show(c))))?;
                match m.underlying_type_if_enum_like() {
                    Ok(Some(b)) => Self::walk_scalar(rd, b),
                    _ => self.walk_message(rd, m, budget),
                }
            }
            Type::Array { ty, size } => {
                let count = match size {
                    ArraySize::Fixed(n) => *n,
                    ArraySize::Bounded(_) | ArraySize::Unbounded => {
                        rd.read_sequence_length().map_err(|e| RosError::Payload(e.to_string()))?
                    }
                };
                // Every element takes a byte at least (checked with the schema).
                if count > rd.remaining() {
                    return Err(RosError::Payload(format!(
                        "an array of {count} elements with {} bytes left",
                        rd.remaining()
                    )));
                }
                match ty.as_ref() {
                    Type::BuiltIn(b @ (BuiltInType::String(_) | BuiltInType::Bool)) => {
                        for _ in 0..count {
                            Self::walk_scalar(rd, b)?;
                        }
                    }
                    Type::BuiltIn(b) if count > 0 => {
                        let s = builtin_size(b);
                        rd.align(s).map_err(|e| RosError::Payload(e.to_string()))?;
                        rd.read_bytes(count.checked_mul(s).ok_or(RosError::Payload("array size overflows".into()))?)
                            .map_err(|e| RosError::Payload(e.to_string()))?;
                    }
                    Type::BuiltIn(_) => {}
                    other => {
                        for _ in 0..count {
                            self.walk_value(rd, scope, other, budget)?;
                        }
                    }
                }
                Ok(())
            }
        }
    }
}

pub(super) fn show(c: &ComplexType) -> String {
    match c {
        ComplexType::Absolute { package, name } => format!("{package}/{name}"),
        ComplexType::Relative { name } => name.clone(),
    }
}
