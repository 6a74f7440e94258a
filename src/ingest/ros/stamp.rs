//! Header stamps and string fields of decoded ROS 2 messages.

use re_ros_msg::deserialize::Value;

use super::RosError;

/// The `builtin_interfaces/Time` at `header.stamp`, in nanoseconds.
/// The header stamp of a decoded message, ns: `Ok(None)` when it has none, an
/// error when its fields are no time ([`stamp_ns`]).
pub fn header_stamp_ns(message: &Value) -> Result<Option<i64>, RosError> {
    let Value::Message(m) = message else { return Ok(None) };
    let Some(Value::Message(h)) = m.get("header") else { return Ok(None) };
    let Some(Value::Message(s)) = h.get("stamp") else { return Ok(None) };
    let int = |v: Option<&Value>| match v? {
        Value::I32(v) => Some(i64::from(*v)),
        Value::U32(v) => Some(i64::from(*v)),
        Value::I64(v) => Some(*v),
        Value::U64(v) => i64::try_from(*v).ok(),
        _ => None,
    };
    match (int(s.get("sec")), int(s.get("nanosec"))) {
        (Some(sec), Some(nanosec)) => stamp_ns(sec, nanosec).map(Some),
        _ => Err(RosError::Stamp("header.stamp has no integer sec and nanosec".into())),
    }
}

/// A ROS time, `sec` s and `nanosec` ns, in ns: an error when `nanosec` is not
/// below 10⁹ or the time is beyond what i64 nanoseconds hold (±292 years) — a
/// corrupt stamp, not a time to wrap around.  Both decoders read stamps through it.
pub fn stamp_ns(sec: i64, nanosec: i64) -> Result<i64, RosError> {
    if !(0..1_000_000_000).contains(&nanosec) {
        return Err(RosError::Stamp(format!("header.stamp nanosec {nanosec} is not within 0-999999999")));
    }
    sec.checked_mul(1_000_000_000).and_then(|v| v.checked_add(nanosec)).ok_or_else(|| {
        RosError::Stamp(format!("header.stamp {sec} s {nanosec} ns is beyond any clock (more than 2^63 ns)"))
    })
}

/// The string field `field` of a decoded message (a `std_msgs/msg/String`'s `data`).
pub fn string_field<'v>(message: &'v Value, field: &str) -> Option<&'v str> {
    match message {
        Value::Message(m) => match m.get(field)? {
            Value::String(s) => Some(s),
            _ => None,
        },
        _ => None,
    }
}
