//! ROS 2 messages in `cdr` encoding, of any type.
//!
//! The `ros2msg` schema text an MCAP channel carries (the message definition
//! followed by its dependencies, each after a line of `=` and `MSG: pkg/Type`) is
//! parsed by rerun's `re_ros_msg`, and each message is decoded by reflection
//! into a value tree (`re_ros_msg::deserialize::decode_message`).  A channel
//! map's field path ([`FieldPath`]) then picks one number out of it:
//!
//! - `angular_velocity.x`: fields of nested messages, by name;
//! - `axes[2]`: one element of an array;
//! - `position[name == 'collective']`: the element of `position` at the index
//!   where the sibling string array `name` holds `collective` (JointState's
//!   parallel `name` and `position` arrays);
//! - `orientation.roll`, `.pitch`, `.yaw`: the ZYX Euler angles of any
//!   `geometry_msgs/msg/Quaternion` field, in the message's own frames.
//!
//! Paths are checked against the schema once per channel, so a path the
//! message type does not have is an error before any message is read.
//!
//! Untrusted input: `re_ros_msg` trusts the schema and the payload (a sequence
//! length of 4e9 before an empty body makes it reserve gigabytes; a type that
//! contains itself overflows the stack; one literal form panics its parser).  So
//! every schema is checked first (each type resolves, no recursion, nesting at
//! most [`MAX_DEPTH`], every array element at least one byte on the wire) and
//! every payload is walked once without allocating, with each array's length
//! checked against the bytes left, before it is decoded.
//!
//! ROS body axes are x forward, y left, z up and the world frame is east-north-up
//! (REP 103); the report's are x forward, y right, z down in north-east-down.
//! The conversion is a channel map's job (p = ωx, q = −ωy, r = −ωz; a likewise;
//! φ = roll, θ = −pitch, ψ = π/2 − yaw); `flightdata/ros2-imu.map.toml` is that map.
//!
//! The parts, one file each (the seams rerun cut its own ROS decoder along):
//! [`schema`] (parse, check, guard walk, value-tree decode), [`path`] (the
//! field-path language on the value tree), [`extract`] (the allocation-free
//! decoder over a compiled plan), [`stamp`] (header stamps).

pub mod extract;
pub mod path;
pub mod schema;
pub mod stamp;

pub use extract::Extractor;
pub use path::{CompiledPath, Euler, FieldPath, Segment};
pub use schema::RosSchema;
pub use stamp::{header_stamp_ns, stamp_ns, string_field};

/// Deepest nesting of message types accepted.
pub const MAX_DEPTH: usize = 32;
/// Most nested messages decoded from one payload (each becomes a map in memory).
pub const MAX_MESSAGES_PER_PAYLOAD: usize = 100_000;

/// Why a ROS 2 schema, field path or message cannot be read (ingest wraps it
/// with the file and the topic).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosError {
    /// The schema text does not parse, or a type in it cannot be decoded safely.
    #[error("{0}")]
    Schema(String),
    /// A channel map's field path is not one of the message type's numbers.
    #[error("{0}")]
    Path(String),
    /// A message's bytes are not a message of its schema.
    #[error("{0}")]
    Payload(String),
    /// A header stamp is no time.
    #[error("{0}")]
    Stamp(String),
}

/// The `ros2msg` schema text of `sensor_msgs/msg/Imu`, with its dependencies (as
/// `ros2 bag` writes it), for writers of ROS 2 bags and for tests.
pub const IMU_SCHEMA_TEXT: &str = "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Quaternion;
    use proptest::prelude::*;
    use re_cdr::CdrWriter;
    use re_cdr::{BigEndian, LittleEndian};

    const JOINT_STATE: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

    fn header(w: &mut CdrWriter<'_, LittleEndian>, sec: i32, nanosec: u32) {
        w.write_i32(sec);
        w.write_u32(nanosec);
        w.write_string("frame");
    }

    /// A little-endian CDR message: the encapsulation header, then `body`.
    fn message(body: impl FnOnce(&mut CdrWriter<'_, LittleEndian>)) -> Vec<u8> {
        let mut buf = Vec::new();
        let mut w = CdrWriter::<LittleEndian>::new(&mut buf);
        body(&mut w);
        [vec![0, 1, 0, 0], buf].concat()
    }

    fn imu(q: Quaternion) -> Vec<u8> {
        message(|w| {
            header(w, 12, 5);
            for v in [q.x, q.y, q.z, q.w] {
                w.write_f64(v);
            }
            for _ in 0..9 {
                w.write_f64(0.0);
            }
            for v in [0.01, -0.02, 0.03] {
                w.write_f64(v);
            }
            for _ in 0..9 {
                w.write_f64(0.0);
            }
            for v in [0.1, 0.2, 9.8] {
                w.write_f64(v);
            }
            for _ in 0..9 {
                w.write_f64(0.0);
            }
        })
    }

    #[test]
    fn a_stamp_beyond_i64_nanoseconds_is_an_error_not_an_overflow() {
        // Found by the ros2_cdr fuzz target: a Time with an int64 sec.
        let text = "std_msgs/Header header\nfloat64 v\n===\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n===\nMSG: builtin_interfaces/Time\nint64 sec\nuint32 nanosec\n";
        let s = RosSchema::parse("pkg/msg/Wide", text).unwrap();
        let x = Extractor::new(&s, &[FieldPath::parse("v").unwrap()], true).unwrap();
        for sec in [i64::MAX / 2, i64::MIN / 3] {
            let data = message(|w| {
                w.write_i64(sec);
                w.write_u32(7);
                w.write_string("frame");
                w.write_f64(1.5);
            });
            let got = x.read(&s, &data, &mut Vec::new());
            assert!(got.as_ref().is_err_and(|e| e.to_string().contains("header.stamp")), "{got:?}");
        }
        let ok = message(|w| {
            w.write_i64(1_700_000_000);
            w.write_u32(7);
            w.write_string("frame");
            w.write_f64(1.5);
        });
        assert_eq!(x.read(&s, &ok, &mut Vec::new()), Ok(Some(1_700_000_000_000_000_007)));
    }

    fn read(schema: &RosSchema, path: &str, data: &[u8]) -> Result<f64, RosError> {
        FieldPath::parse(path)?.compile(schema)?.read(&schema.decode(data)?)
    }

    #[test]
    fn imu_fields_and_euler_angles() {
        let s = RosSchema::parse("sensor_msgs/msg/Imu", IMU_SCHEMA_TEXT).unwrap();
        let data = imu(Quaternion::from_euler_zyx(0.1, -0.2, 1.0));
        assert_eq!(read(&s, "angular_velocity.y", &data), Ok(-0.02));
        assert!((read(&s, "orientation.pitch", &data).unwrap() + 0.2).abs() < 1e-12);
        assert!((read(&s, "orientation.yaw", &data).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(read(&s, "orientation_covariance[8]", &data), Ok(0.0));
        assert_eq!(header_stamp_ns(&s.decode(&data).unwrap()), Ok(Some(12_000_000_005)));
        assert!(stamp_ns(1, 1_000_000_000).unwrap_err().to_string().contains("nanosec"));
        assert!(stamp_ns(i64::MAX / 1_000_000, 0).unwrap_err().to_string().contains("beyond"));
        assert_eq!(stamp_ns(-1, 500_000_000), Ok(-500_000_000));
        // Paths the type does not have are refused against the schema, naming it.
        for (path, needle) in [
            ("angular_velocity.w", "`w` is not a field of geometry_msgs/Vector3"),
            ("angular_velocity", "not a number"),
            ("orientation_covariance[9]", "has 9 elements"),
            ("orientation_covariance", "is an array"),
            ("header.frame_id", "a string"),
            ("angular_velocity.x.y", "goes into a number"),
            ("linear_acceleration.roll", "`roll` is not a field"),
        ] {
            let e = FieldPath::parse(path).unwrap().compile(&s).unwrap_err();
            assert!(e.to_string().contains(needle) && e.to_string().contains("sensor_msgs/msg/Imu"), "{path}: {e}");
        }
    }

    #[test]
    fn joint_positions_are_selected_by_name() {
        let s = RosSchema::parse("sensor_msgs/msg/JointState", JOINT_STATE).unwrap();
        let data = message(|w| {
            header(w, 1, 0);
            w.write_sequence_length(2);
            w.write_string("collective");
            w.write_string("pedal");
            w.write_sequence_length(2);
            w.write_f64(0.1016);
            w.write_f64(-0.01);
            for _ in 0..2 {
                w.write_sequence_length(0);
            }
        });
        assert_eq!(read(&s, "position[name == 'pedal']", &data), Ok(-0.01));
        assert_eq!(read(&s, "position[name == \"collective\"]", &data), Ok(0.1016));
        assert_eq!(read(&s, "position[1]", &data), Ok(-0.01));
        let e = read(&s, "position[name == 'lateral']", &data).unwrap_err();
        assert!(e.to_string().contains("`lateral` is not among the message's name (collective, pedal)"), "{e}");
        let e = read(&s, "velocity[0]", &data).unwrap_err();
        assert!(e.to_string().contains("0 elements"), "{e}");
        let e = FieldPath::parse("position[header == 'x']").unwrap().compile(&s).unwrap_err();
        assert!(e.to_string().contains("not an array of strings"), "{e}");
    }

    /// The extractor reads what the value tree of `re_ros_msg` holds, path for path.
    fn both_ways(schema: &RosSchema, paths: &[&str], data: &[u8]) -> Vec<f64> {
        let parsed: Vec<FieldPath> = paths.iter().map(|p| FieldPath::parse(p).unwrap()).collect();
        let x = Extractor::new(schema, &parsed, false).unwrap();
        assert!(x.planned(), "planned");
        let mut fast = Vec::new();
        x.read(schema, data, &mut fast).unwrap();
        let value = schema.decode(data).unwrap();
        let slow: Vec<f64> = parsed.iter().map(|p| p.compile(schema).unwrap().read(&value).unwrap()).collect();
        assert_eq!(fast.len(), slow.len());
        for (a, b) in fast.iter().zip(&slow) {
            assert!(a == b || (a.is_nan() && b.is_nan()), "{paths:?}: {fast:?} vs {slow:?}");
        }
        fast
    }

    #[test]
    fn the_extractor_reads_what_the_value_tree_holds() {
        let s = RosSchema::parse("sensor_msgs/msg/Imu", IMU_SCHEMA_TEXT).unwrap();
        let data = imu(Quaternion::from_euler_zyx(0.3, 0.2, -2.0));
        let got = both_ways(
            &s,
            &[
                "angular_velocity.y",
                "orientation.roll",
                "orientation.yaw",
                "linear_acceleration.z",
                "orientation_covariance[4]",
                "header.stamp.nanosec",
            ],
            &data,
        );
        assert_eq!(got[0], -0.02);
        let x = Extractor::new(&s, &[FieldPath::parse("angular_velocity.x").unwrap()], true).unwrap();
        let mut out = Vec::new();
        assert_eq!(x.read(&s, &data, &mut out), Ok(Some(12_000_000_005)));
        // A custom message: nested arrays of messages, enum-like constants, big-endian.
        let text = "Sample[] samples\nuint8 MODE=1\nuint8 mode\nfloat32[3] k\n===\nMSG: pkg/Sample\nstring label\nfloat64 v\nint16[] w\n";
        let c = RosSchema::parse("pkg/msg/Custom", text).unwrap();
        let mut buf = Vec::new();
        let mut w = CdrWriter::<BigEndian>::new(&mut buf);
        w.write_sequence_length(2);
        for (label, v, ws) in [("a", 1.5, vec![3i16, -4]), ("bb", -2.25, vec![7])] {
            w.write_string(label);
            w.write_f64(v);
            w.write_sequence_length(ws.len());
            for x in ws {
                w.write_i16(x);
            }
        }
        w.write_u8(1);
        for v in [0.5f32, -1.0, 2.0] {
            w.write_f32(v);
        }
        let data = [vec![0, 0, 0, 0], buf].concat();
        let got = both_ways(&c, &["samples[1].v", "samples[0].w[1]", "mode", "k[2]", "samples[0].v"], &data);
        assert_eq!(got, vec![-2.25, -4.0, 1.0, 2.0, 1.5]);
    }

    proptest! {
        #[test]
        fn joint_positions_by_name_read_alike_in_any_order(
            order in Just([0usize, 1, 2, 3]).prop_shuffle(),
            values in proptest::collection::vec(-1.0f64..1.0, 4),
        ) {
            let s = RosSchema::parse("sensor_msgs/msg/JointState", JOINT_STATE).unwrap();
            let names = ["collective", "longitudinal", "lateral", "pedal"];
            let data = message(|w| {
                header(w, 7, 8);
                w.write_sequence_length(4);
                for &i in &order {
                    w.write_string(names[i]);
                }
                w.write_sequence_length(4);
                for &i in &order {
                    w.write_f64(values[i]);
                }
                for _ in 0..2 {
                    w.write_sequence_length(0);
                }
            });
            let paths: Vec<String> = names.iter().map(|n| format!("position[name == '{n}']")).collect();
            let refs: Vec<&str> = paths.iter().map(String::as_str).collect();
            prop_assert_eq!(both_ways(&s, &refs, &data), values);
        }
    }

    #[test]
    fn paths_parse_and_bad_ones_are_named() {
        let p = FieldPath::parse("position[name == 'collective']").unwrap();
        assert_eq!(
            p.segments,
            vec![Segment::Select { field: "position".into(), key: "name".into(), equals: "collective".into() }]
        );
        assert_eq!(FieldPath::parse("a.b").unwrap().dotted(), Some(vec!["a".to_string(), "b".to_string()]));
        assert_eq!(FieldPath::parse("axes[2]").unwrap().dotted(), None);
        for bad in ["", "a.", "a..b", "a[", "a[x]", "a[name = 'x']", "a[name == x]", "a b", "a]"] {
            assert!(FieldPath::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn hostile_schemas_and_payloads_are_errors() {
        // A type that contains itself, one that is not defined, a lone-quote literal.
        for (text, needle) in [
            ("Loop a\n===\nMSG: pkg/Loop\nLoop b\n", "contains itself"),
            ("pkg/Missing a\n", "not defined"),
            ("string A=\"\nint32 b\n", "lone quote"),
            ("uint8[0] empty\n", "no bytes"),
        ] {
            let e = RosSchema::parse("pkg/T", text).unwrap_err();
            assert!(e.to_string().contains(needle), "{text}: {e}");
        }
        // A sequence length far beyond the payload is refused before any allocation.
        let s = RosSchema::parse("std_msgs/msg/Float64MultiArray", "float64[] data\n").unwrap();
        let mut data = message(|w| w.write_sequence_length(0));
        data[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(s.decode(&data).unwrap_err().to_string().contains("exceeds maximum"));
        data[4..8].copy_from_slice(&50_000_000u32.to_le_bytes());
        assert!(s.decode(&data).unwrap_err().to_string().contains("bytes left"));
        assert!(s.decode(&[0, 1]).is_err());
        assert!(s.decode(&[0, 0x10, 0, 0, 0, 0, 0, 0]).unwrap_err().to_string().contains("not plain CDR"));
    }

    /// The reflective decoder (re_ros_msg) refuses a bool byte other than 0 or 1,
    /// as the planned reader does: a corrupt byte is not `true`.
    #[test]
    fn the_reflective_decoder_refuses_a_bool_that_is_not_0_or_1() {
        let s = RosSchema::parse("t/msg/Flag", "bool flag\nfloat64 x\n").unwrap();
        let message = |flag: u8| {
            let mut d = vec![0, 1, 0, 0, flag, 0, 0, 0, 0, 0, 0, 0];
            d.extend_from_slice(&1.5f64.to_le_bytes());
            d
        };
        assert!(s.decode(&message(1)).is_ok());
        let err = s.decode(&message(2)).unwrap_err();
        assert!(err.to_string().contains("bool"), "{err}");
    }

    #[test]
    fn a_quaternion_that_is_no_rotation_gives_no_attitude() {
        for q in [
            Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 },
            Quaternion { x: f64::NAN, y: 0.0, z: 0.0, w: 1.0 },
            Quaternion { x: 0.0, y: f64::INFINITY, z: 0.0, w: 1.0 },
        ] {
            let (r, p, y) = q.euler_zyx();
            assert!(r.is_nan() && p.is_nan() && y.is_nan(), "{q:?}");
        }
        // A quaternion a little off unit length is normalised.
        let (r, p, y) = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.01 }.euler_zyx();
        assert_eq!((r, p, y), (0.0, 0.0, 0.0));
    }

    proptest! {
        #[test]
        fn euler_round_trip(r in -3.0f64..3.0, p in -1.5f64..1.5, y in -3.0f64..3.0) {
            let (r2, p2, y2) = Quaternion::from_euler_zyx(r, p, y).euler_zyx();
            prop_assert!((r - r2).abs() < 1e-9 && (p - p2).abs() < 1e-9 && (y - y2).abs() < 1e-9);
        }

        #[test]
        fn decoding_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let s = RosSchema::parse("sensor_msgs/msg/JointState", JOINT_STATE).unwrap();
            if let Ok(v) = s.decode(&bytes) {
                let _ = FieldPath::parse("position[name == 'a']").unwrap().compile(&s).unwrap().read(&v);
            }
        }

        #[test]
        fn schema_parsing_never_panics(text in "[a-zA-Z0-9_/\\[\\]<=\"' #\n.-]{0,120}") {
            if let Ok(s) = RosSchema::parse("pkg/T", &text) {
                let _ = s.decode(&[0, 1, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]);
            }
        }
    }
}
