//! The allocation-free decoder: a channel map's paths compiled into a plan
//! over the schema's fields, each payload walked once.

use re_cdr::{BigEndian, CdrEndian, CdrReader, LittleEndian};
use re_ros_msg::message_spec::{ArraySize, BuiltInType, MessageSpecification, Type};

use re_ros_msg::deserialize::TypeResolver;

use super::path::{CompiledPath, Euler, FieldPath, Step};
use super::schema::{RosSchema, builtin_size, show};
use super::stamp::{header_stamp_ns, stamp_ns};
use super::{MAX_MESSAGES_PER_PAYLOAD, RosError};
use crate::frames::Quaternion;

/// The numbers a channel map wants from each message of one ROS 2 channel, read
/// straight off the CDR bytes.
///
/// The value tree `re_ros_msg` builds holds a map and a string per field of every
/// message (about 25 allocations an IMU sample); an hour of a 100 Hz bag would
/// take seconds to decode that way.  So the wanted paths are compiled once into a
/// plan over the schema's fields, and each payload is walked once, as the guard
/// walk above walks it (alignment, array lengths checked against the bytes
/// left), reading the wanted numbers on the way and skipping the rest, with no
/// allocation.  Its results are those of `decode_message` and
/// [`CompiledPath::read`] (a test holds the two to each other); a path the plan
/// does not cover (a selection among messages) is read through the value tree.
#[derive(Debug, Clone)]
pub struct Extractor {
    plan: Plan,
    slots: usize,
    keys: usize,
    arrays: usize,
    outputs: Vec<Output>,
    /// Slots of `header.stamp.sec` and `.nanosec`.
    stamp: Option<(usize, usize)>,
    /// The paths by value tree, when the plan cannot cover them.
    fallback: Option<Vec<CompiledPath>>,
    texts: Vec<String>,
}

#[derive(Debug, Clone, Default)]
struct Plan {
    /// One per field of the message, in order.
    fields: Vec<Want>,
}

#[derive(Debug, Clone, Default)]
enum Want {
    #[default]
    Skip,
    Scalar(Vec<usize>),
    Message(Box<Plan>),
    /// A primitive array: elements into slots, and the array's place in the
    /// payload for selections.
    Primitives {
        picks: Vec<(usize, usize)>,
        capture: Option<usize>,
    },
    /// A string array whose elements are compared with names: (name, key id).
    Keys(Vec<(String, usize)>),
    /// An array of messages: the plans of some of its elements.
    Messages(Vec<(usize, Plan)>),
}

#[derive(Debug, Clone)]
enum Output {
    Slot(usize),
    Euler { slots: [usize; 4], angle: Euler },
    Select { key: usize, array: usize, equals: String, key_field: String, field: String },
}

/// A primitive array's place in a payload: its first byte, count, element type.
#[derive(Debug, Clone, Copy)]
struct Span {
    at: usize,
    count: usize,
    size: usize,
    kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Bool,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

fn kind(b: &BuiltInType) -> Option<Kind> {
    Some(match b {
        BuiltInType::Bool => Kind::Bool,
        BuiltInType::Byte | BuiltInType::Char | BuiltInType::UInt8 => Kind::U8,
        BuiltInType::Int8 => Kind::I8,
        BuiltInType::Int16 => Kind::I16,
        BuiltInType::UInt16 => Kind::U16,
        BuiltInType::Int32 => Kind::I32,
        BuiltInType::UInt32 => Kind::U32,
        BuiltInType::Int64 => Kind::I64,
        BuiltInType::UInt64 => Kind::U64,
        BuiltInType::Float32 => Kind::F32,
        BuiltInType::Float64 => Kind::F64,
        BuiltInType::String(_) | BuiltInType::WString(_) => return None,
    })
}

/// The number at `bytes[..size]` of `kind` in byte order `BO`.
fn number_at<BO: re_cdr::ByteOrder>(bytes: &[u8], kind: Kind) -> f64 {
    match kind {
        Kind::Bool => f64::from(bytes[0]),
        Kind::I8 => f64::from(bytes[0] as i8),
        Kind::U8 => f64::from(bytes[0]),
        Kind::I16 => f64::from(BO::read_i16(bytes)),
        Kind::U16 => f64::from(BO::read_u16(bytes)),
        Kind::I32 => f64::from(BO::read_i32(bytes)),
        Kind::U32 => f64::from(BO::read_u32(bytes)),
        Kind::I64 => BO::read_i64(bytes) as f64,
        Kind::U64 => BO::read_u64(bytes) as f64,
        Kind::F32 => f64::from(BO::read_f32(bytes)),
        Kind::F64 => BO::read_f64(bytes),
    }
}

/// The slots, key ids and array ids handed out so far.
struct Counts {
    slots: usize,
    keys: usize,
    arrays: usize,
}

impl Counts {
    fn slot(&mut self) -> usize {
        self.slots += 1;
        self.slots - 1
    }
}

/// Mark field `i` of `plan` to read into a new slot; `None` when it is already
/// planned as something else.
fn scalar_into(plan: &mut Plan, i: usize, counts: &mut Counts) -> Option<usize> {
    let s = counts.slot();
    match &mut plan.fields[i] {
        w @ Want::Skip => *w = Want::Scalar(vec![s]),
        Want::Scalar(v) => v.push(s),
        _ => return None,
    }
    Some(s)
}

/// Put the rest of a path, `steps` from the message `spec`, into `plan`.
fn insert(
    plan: &mut Plan,
    schema: &RosSchema,
    spec: &MessageSpecification,
    steps: &[Step],
    counts: &mut Counts,
) -> Option<Output> {
    if plan.fields.is_empty() {
        plan.fields = vec![Want::Skip; spec.fields.len()];
    }
    let field = |name: &str| spec.fields.iter().position(|f| f.name == name);
    match steps.first()? {
        Step::Euler(angle) => {
            let mut slots = [0; 4];
            for (j, c) in ["x", "y", "z", "w"].iter().enumerate() {
                slots[j] = scalar_into(plan, field(c)?, counts)?;
            }
            Some(Output::Euler { slots, angle: *angle })
        }
        Step::Select { field: name, key, equals } => {
            let (fi, ki) = (field(name)?, field(key)?);
            // Only selections in primitive arrays, at the path's end, are planned.
            let Type::Array { ty, .. } = &spec.fields[fi].ty else { return None };
            if !matches!(ty.as_ref(), Type::BuiltIn(b) if kind(b).is_some()) || steps.len() != 1 {
                return None;
            }
            let key_id = counts.keys;
            counts.keys += 1;
            // Every selection in one array shares its captured place.
            let array = match &mut plan.fields[fi] {
                w @ Want::Skip => {
                    *w = Want::Primitives { picks: Vec::new(), capture: Some(counts.arrays) };
                    counts.arrays += 1;
                    counts.arrays - 1
                }
                Want::Primitives { capture: Some(id), .. } => *id,
                Want::Primitives { capture: c @ None, .. } => {
                    *c = Some(counts.arrays);
                    counts.arrays += 1;
                    counts.arrays - 1
                }
                _ => return None,
            };
            match &mut plan.fields[ki] {
                w @ Want::Skip => *w = Want::Keys(vec![(equals.clone(), key_id)]),
                Want::Keys(v) => v.push((equals.clone(), key_id)),
                _ => return None,
            }
            Some(Output::Select {
                key: key_id,
                array,
                equals: equals.clone(),
                key_field: key.clone(),
                field: name.clone(),
            })
        }
        Step::Element(_) => None,
        Step::Field(name) => {
            let i = field(name)?;
            let rest = &steps[1..];
            match (&spec.fields[i].ty, rest.first()) {
                (Type::BuiltIn(b), None) if kind(b).is_some() => scalar_into(plan, i, counts).map(Output::Slot),
                (Type::Complex(c), _) => {
                    let m = schema.resolve(spec, c)?;
                    if let Ok(Some(b)) = m.underlying_type_if_enum_like() {
                        // An enum-like type: one scalar on the wire.
                        kind(b)?;
                        return if rest.is_empty() { scalar_into(plan, i, counts).map(Output::Slot) } else { None };
                    }
                    if matches!(plan.fields[i], Want::Skip) {
                        plan.fields[i] = Want::Message(Box::default());
                    }
                    let Want::Message(sub) = &mut plan.fields[i] else { return None };
                    insert(sub, schema, m, rest, counts)
                }
                (Type::Array { ty: elem, .. }, Some(Step::Element(e))) => {
                    let e = *e;
                    match elem.as_ref() {
                        Type::BuiltIn(b) if kind(b).is_some() && rest.len() == 1 => {
                            let s = counts.slot();
                            match &mut plan.fields[i] {
                                w @ Want::Skip => *w = Want::Primitives { picks: vec![(e, s)], capture: None },
                                Want::Primitives { picks, .. } => picks.push((e, s)),
                                _ => return None,
                            }
                            Some(Output::Slot(s))
                        }
                        Type::Complex(c) => {
                            let m = schema.resolve(spec, c)?;
                            if !matches!(m.underlying_type_if_enum_like(), Ok(None)) {
                                return None;
                            }
                            if matches!(plan.fields[i], Want::Skip) {
                                plan.fields[i] = Want::Messages(Vec::new());
                            }
                            let Want::Messages(list) = &mut plan.fields[i] else { return None };
                            if !list.iter().any(|(j, _)| *j == e) {
                                list.push((e, Plan::default()));
                            }
                            let sub = list.iter_mut().find(|(j, _)| *j == e).map(|(_, p)| p)?;
                            insert(sub, schema, m, &rest[1..], counts)
                        }
                        _ => None,
                    }
                }
                _ => None,
            }
        }
    }
}

/// What one walk found.
struct Found {
    slots: Vec<f64>,
    keys: Vec<Option<usize>>,
    arrays: Vec<Option<Span>>,
}

impl Extractor {
    /// Whether the plan covers every path (no value tree is decoded).
    pub fn planned(&self) -> bool {
        self.fallback.is_none()
    }

    /// The extractor of `paths` (checked with [`FieldPath::compile`]) and, with
    /// `stamp`, of `header.stamp`.
    pub fn new(schema: &RosSchema, paths: &[FieldPath], stamp: bool) -> Result<Extractor, RosError> {
        let compiled = paths.iter().map(|p| p.compile(schema)).collect::<Result<Vec<_>, _>>()?;
        let mut x = Extractor {
            plan: Plan::default(),
            slots: 0,
            keys: 0,
            arrays: 0,
            outputs: Vec::new(),
            stamp: None,
            fallback: None,
            texts: compiled.iter().map(|c| c.text.clone()).collect(),
        };
        let mut covered = true;
        for c in &compiled {
            match x.add(schema, c) {
                Some(out) => x.outputs.push(out),
                None => covered = false,
            }
        }
        if stamp {
            let path = |t: &str| FieldPath::parse(t).and_then(|p| p.compile(schema));
            match (path("header.stamp.sec"), path("header.stamp.nanosec")) {
                (Ok(sec), Ok(nanosec)) => match (x.add(schema, &sec), x.add(schema, &nanosec)) {
                    (Some(Output::Slot(a)), Some(Output::Slot(b))) => x.stamp = Some((a, b)),
                    _ => covered = false,
                },
                _ => {
                    return Err(RosError::Payload(format!(
                        "{} has no header.stamp to take the time from",
                        schema.type_name()
                    )));
                }
            }
        }
        if !covered {
            x.fallback = Some(compiled);
        }
        Ok(x)
    }

    /// Put a compiled path into the plan; `None` when the plan cannot hold it.
    fn add(&mut self, schema: &RosSchema, path: &CompiledPath) -> Option<Output> {
        let mut counts = Counts { slots: self.slots, keys: self.keys, arrays: self.arrays };
        let mut plan = std::mem::take(&mut self.plan);
        let out = insert(&mut plan, schema, schema.root(), &path.steps, &mut counts);
        self.plan = plan;
        (self.slots, self.keys, self.arrays) = (counts.slots, counts.keys, counts.arrays);
        out
    }

    /// The wanted numbers of one message (with its 4-byte encapsulation header),
    /// in the order of the paths, and its header stamp (ns) when asked for.
    pub fn read(&self, schema: &RosSchema, data: &[u8], out: &mut Vec<f64>) -> Result<Option<i64>, RosError> {
        out.clear();
        if let Some(paths) = &self.fallback {
            let value = schema.decode(data)?;
            for p in paths {
                out.push(p.read(&value)?);
            }
            return if self.stamp.is_some() { header_stamp_ns(&value) } else { Ok(None) };
        }
        if data.len() < 4 {
            return Err(RosError::Payload(format!("{} bytes is too short for a CDR message", data.len())));
        }
        let body = &data[4..];
        let mut found =
            Found { slots: vec![f64::NAN; self.slots], keys: vec![None; self.keys], arrays: vec![None; self.arrays] };
        match (data[0], data[1]) {
            (0, 0) => {
                self.walk::<BigEndian>(schema, &mut CdrReader::new(body), schema.root(), &self.plan, &mut found)?;
            }
            (0, 1) => {
                self.walk::<LittleEndian>(schema, &mut CdrReader::new(body), schema.root(), &self.plan, &mut found)?;
            }
            (a, b) => return Err(RosError::Payload(format!("CDR representation {a:#04x}{b:02x} is not plain CDR"))),
        }
        let little = data[1] == 1;
        for (o, text) in self.outputs.iter().zip(&self.texts) {
            let bad = |why: String| RosError::Payload(format!("field `{text}`: {why}"));
            out.push(match o {
                Output::Slot(s) => found.slots[*s],
                Output::Euler { slots, angle } => {
                    let [x, y, z, w] = slots.map(|s| found.slots[s]);
                    let (roll, pitch, yaw) = Quaternion { x, y, z, w }.euler_zyx();
                    match angle {
                        Euler::Roll => roll,
                        Euler::Pitch => pitch,
                        Euler::Yaw => yaw,
                    }
                }
                Output::Select { key, array, equals, key_field, field } => {
                    let k = found.keys[*key]
                        .ok_or_else(|| bad(format!("`{equals}` is not among the message's {key_field}")))?;
                    let span = found.arrays[*array].ok_or_else(|| bad(format!("no `{field}` in the message")))?;
                    if k >= span.count {
                        return Err(bad(format!(
                            "`{equals}` is {key_field}[{k}] but `{field}` has {} elements",
                            span.count
                        )));
                    }
                    let at = span.at + k * span.size;
                    let bytes = &body[at..at + span.size];
                    if little {
                        number_at::<LittleEndian>(bytes, span.kind)
                    } else {
                        number_at::<BigEndian>(bytes, span.kind)
                    }
                }
            });
        }
        match self.stamp {
            None => Ok(None),
            Some((sec, nanosec)) => {
                let (sec, nanosec) = (found.slots[sec], found.slots[nanosec]);
                // (the fields are integers of the schema, read as f64 exactly)
                let int = |v: f64| (v.is_finite() && v.fract() == 0.0 && v.abs() < 9.2e18).then_some(v as i64);
                match (int(sec), int(nanosec)) {
                    (Some(sec), Some(nanosec)) => stamp_ns(sec, nanosec).map(Some),
                    _ => Err(RosError::Payload(format!("header.stamp {sec} s {nanosec} ns is not a time"))),
                }
            }
        }
    }

    // Long: A recursive walk over the message definition, one arm per CDR type, sharing the cursor and the output.
    #[allow(clippy::too_many_lines)]
    fn walk<BO: CdrEndian>(
        &self,
        schema: &RosSchema,
        rd: &mut CdrReader<'_, BO>,
        spec: &MessageSpecification,
        plan: &Plan,
        found: &mut Found,
    ) -> Result<(), RosError> {
        let e = |e: re_cdr::Error| RosError::Payload(e.to_string());
        let mut budget = MAX_MESSAGES_PER_PAYLOAD;
        for (f, want) in spec.fields.iter().zip(plan.fields.iter().chain(std::iter::repeat(&Want::Skip))) {
            match want {
                Want::Skip => schema.walk_value(rd, spec, &f.ty, &mut budget)?,
                Want::Scalar(slots) => {
                    let b = match &f.ty {
                        Type::BuiltIn(b) => b.clone(),
                        Type::Complex(c) => match schema.resolve(spec, c).map(|m| m.underlying_type_if_enum_like()) {
                            Some(Ok(Some(b))) => b.clone(),
                            _ => return Err(RosError::Payload(format!("`{}` is not a number", f.name))),
                        },
                        _ => return Err(RosError::Payload(format!("`{}` is not a number", f.name))),
                    };
                    let k = kind(&b).ok_or_else(|| RosError::Payload(format!("`{}` is not a number", f.name)))?;
                    let size = builtin_size(&b);
                    rd.align(size).map_err(e)?;
                    let bytes = rd.read_bytes(size).map_err(e)?;
                    if k == Kind::Bool && bytes[0] > 1 {
                        return Err(RosError::Payload(format!(
                            "`{}` holds {} where a bool is 0 or 1",
                            f.name, bytes[0]
                        )));
                    }
                    let v = number_at::<BO>(bytes, k);
                    for s in slots {
                        found.slots[*s] = v;
                    }
                }
                Want::Message(sub) => {
                    let Type::Complex(c) = &f.ty else {
                        return Err(RosError::Payload(format!("`{}` is not a message", f.name)));
                    };
                    let m = schema
                        .resolve(spec, c)
                        .ok_or_else(|| RosError::Payload(format!("type {} is not defined", show(c))))?;
                    self.walk(schema, rd, m, sub, found)?;
                }
                Want::Primitives { picks, capture } => {
                    let Type::Array { ty, size } = &f.ty else {
                        return Err(RosError::Payload(format!("`{}` is not an array", f.name)));
                    };
                    let Type::BuiltIn(b) = ty.as_ref() else {
                        return Err(RosError::Payload(format!("`{}` is not an array of numbers", f.name)));
                    };
                    let k =
                        kind(b).ok_or_else(|| RosError::Payload(format!("`{}` is not an array of numbers", f.name)))?;
                    let count = match size {
                        ArraySize::Fixed(n) => *n,
                        ArraySize::Bounded(_) | ArraySize::Unbounded => rd.read_sequence_length().map_err(e)?,
                    };
                    if count > rd.remaining() {
                        return Err(RosError::Payload(format!(
                            "an array of {count} elements with {} bytes left",
                            rd.remaining()
                        )));
                    }
                    let s = builtin_size(b);
                    if count > 0 {
                        rd.align(s).map_err(e)?;
                    }
                    let at = rd.position();
                    let bytes = rd
                        .read_bytes(count.checked_mul(s).ok_or(RosError::Payload("array size overflows".into()))?)
                        .map_err(e)?;
                    if k == Kind::Bool && bytes.iter().any(|b| *b > 1) {
                        return Err(RosError::Payload(format!("`{}` holds a bool that is neither 0 nor 1", f.name)));
                    }
                    for (j, slot) in picks {
                        if *j >= count {
                            return Err(RosError::Payload(format!(
                                "field `{}[{j}]`: the array has {count} elements, index {j} is beyond",
                                f.name
                            )));
                        }
                        found.slots[*slot] = number_at::<BO>(&bytes[j * s..], k);
                    }
                    if let Some(c) = capture {
                        found.arrays[*c] = Some(Span { at, count, size: s, kind: k });
                    }
                }
                Want::Keys(names) => {
                    let Type::Array { size, .. } = &f.ty else {
                        return Err(RosError::Payload(format!("`{}` is not an array", f.name)));
                    };
                    let count = match size {
                        ArraySize::Fixed(n) => *n,
                        ArraySize::Bounded(_) | ArraySize::Unbounded => rd.read_sequence_length().map_err(e)?,
                    };
                    if count > rd.remaining() {
                        return Err(RosError::Payload(format!(
                            "an array of {count} elements with {} bytes left",
                            rd.remaining()
                        )));
                    }
                    for j in 0..count {
                        let n = rd.read_u32().map_err(e)? as usize;
                        let text = rd.read_bytes(n).map_err(e)?;
                        // A CDR string carries its terminating NUL.
                        let text = text.strip_suffix(&[0]).unwrap_or(text);
                        for (name, id) in names {
                            if found.keys[*id].is_none() && text == name.as_bytes() {
                                found.keys[*id] = Some(j);
                            }
                        }
                    }
                }
                Want::Messages(picks) => {
                    let Type::Array { ty, size } = &f.ty else {
                        return Err(RosError::Payload(format!("`{}` is not an array", f.name)));
                    };
                    let Type::Complex(c) = ty.as_ref() else {
                        return Err(RosError::Payload(format!("`{}` is not an array of messages", f.name)));
                    };
                    let m = schema
                        .resolve(spec, c)
                        .ok_or_else(|| RosError::Payload(format!("type {} is not defined", show(c))))?;
                    let count = match size {
                        ArraySize::Fixed(n) => *n,
                        ArraySize::Bounded(_) | ArraySize::Unbounded => rd.read_sequence_length().map_err(e)?,
                    };
                    if count > rd.remaining() {
                        return Err(RosError::Payload(format!(
                            "an array of {count} elements with {} bytes left",
                            rd.remaining()
                        )));
                    }
                    if let Some((j, _)) = picks.iter().find(|(j, _)| *j >= count) {
                        return Err(RosError::Payload(format!(
                            "field `{}[{j}]`: the array has {count} elements, index {j} is beyond",
                            f.name
                        )));
                    }
                    for j in 0..count {
                        match picks.iter().find(|(p, _)| *p == j) {
                            Some((_, sub)) => self.walk(schema, rd, m, sub, found)?,
                            None => schema.walk_message(rd, m, &mut budget)?,
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
