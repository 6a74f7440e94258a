//! ROS 2 messages in `cdr` encoding: `sensor_msgs/msg/Imu`.
//!
//! ROS body axes are x forward, y left, z up and the world frame is east-north-up
//! (REP 103); the report's axes are x forward, y right, z down in north-east-down.
//! The conversion is a channel map's job (p = ωx, q = −ωy, r = −ωz; a likewise;
//! φ = roll, θ = −pitch, ψ = π/2 − yaw); `flightdata/ros2-imu.map.toml` is that map.
//! This module only decodes the message and offers its fields by name, with the
//! quaternion's ZYX Euler angles as `orientation.roll`, `.pitch`, `.yaw`.

use serde::{Deserialize, Serialize};

/// Schema name of the IMU message.
pub const IMU_SCHEMA: &str = "sensor_msgs/msg/Imu";

/// The `ros2msg` schema text of `sensor_msgs/msg/Imu`, with its dependencies.
pub const IMU_SCHEMA_TEXT: &str = "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `sensor_msgs/msg/Imu`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quaternion,
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: Vector3,
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: Vector3,
    pub linear_acceleration_covariance: [f64; 9],
}

/// Decode a CDR `Imu` payload (with its 4-byte encapsulation header).
pub fn decode_imu(bytes: &[u8]) -> Result<Imu, String> {
    // The frame_id length (u32 after the 4-byte encapsulation and the 8-byte
    // stamp) is checked first: the decoder would allocate it before looking.
    if bytes.len() < 16 {
        return Err(format!("{} bytes is too short for an Imu message", bytes.len()));
    }
    let little = matches!(bytes[1], 1 | 3);
    let raw = [bytes[12], bytes[13], bytes[14], bytes[15]];
    let len = if little { u32::from_le_bytes(raw) } else { u32::from_be_bytes(raw) } as usize;
    if len > bytes.len() - 16 {
        return Err(format!("frame_id length {len} exceeds the message ({} bytes)", bytes.len()));
    }
    cdr::deserialize_from::<_, Imu, _>(bytes, cdr::Bounded(bytes.len() as u64 + 64)).map_err(|e| format!("CDR: {e}"))
}

/// Encode an `Imu` as little-endian CDR (for writing ROS 2 bags and fixtures).
pub fn encode_imu(imu: &Imu) -> Result<Vec<u8>, String> {
    cdr::serialize::<_, _, cdr::CdrLe>(imu, cdr::Infinite).map_err(|e| format!("CDR: {e}"))
}

impl Quaternion {
    /// ZYX Euler angles (roll, pitch, yaw) of the rotation, rad.
    pub fn euler_zyx(&self) -> (f64, f64, f64) {
        let Quaternion { x, y, z, w } = *self;
        let n = (x * x + y * y + z * z + w * w).sqrt();
        let (x, y, z, w) = if n > 0.0 { (x / n, y / n, z / n, w / n) } else { (0.0, 0.0, 0.0, 1.0) };
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        (roll, pitch, yaw)
    }

    /// The quaternion of ZYX Euler angles.
    pub fn from_euler_zyx(roll: f64, pitch: f64, yaw: f64) -> Self {
        let (sr, cr) = (0.5 * roll).sin_cos();
        let (sp, cp) = (0.5 * pitch).sin_cos();
        let (sy, cy) = (0.5 * yaw).sin_cos();
        Self {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }
}

impl Imu {
    /// A field by its dotted path.
    pub fn field(&self, path: &[String]) -> Option<f64> {
        let parts: Vec<&str> = path.iter().map(String::as_str).collect();
        let v3 = |v: &Vector3, c: &str| match c {
            "x" => Some(v.x),
            "y" => Some(v.y),
            "z" => Some(v.z),
            _ => None,
        };
        match parts.as_slice() {
            ["angular_velocity", c] => v3(&self.angular_velocity, c),
            ["linear_acceleration", c] => v3(&self.linear_acceleration, c),
            ["orientation", c] => {
                let q = &self.orientation;
                match *c {
                    "x" => Some(q.x),
                    "y" => Some(q.y),
                    "z" => Some(q.z),
                    "w" => Some(q.w),
                    "roll" => Some(q.euler_zyx().0),
                    "pitch" => Some(q.euler_zyx().1),
                    "yaw" => Some(q.euler_zyx().2),
                    _ => None,
                }
            }
            ["header", "stamp", "sec"] => Some(self.header.stamp.sec as f64),
            ["header", "stamp", "nanosec"] => Some(self.header.stamp.nanosec as f64),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn imu_round_trips_through_cdr() {
        let imu = Imu {
            header: Header { stamp: Time { sec: 12, nanosec: 5 }, frame_id: "imu_link".into() },
            orientation: Quaternion::from_euler_zyx(0.1, -0.2, 1.0),
            angular_velocity: Vector3 { x: 0.01, y: -0.02, z: 0.03 },
            linear_acceleration: Vector3 { x: 0.1, y: 0.2, z: 9.8 },
            ..Imu::default()
        };
        let bytes = encode_imu(&imu).unwrap();
        assert_eq!(decode_imu(&bytes).unwrap(), imu);
        let path = |s: &str| s.split('.').map(str::to_string).collect::<Vec<_>>();
        assert!((imu.field(&path("orientation.pitch")).unwrap() + 0.2).abs() < 1e-12);
        assert!((imu.field(&path("orientation.yaw")).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(imu.field(&path("angular_velocity.y")), Some(-0.02));
        assert_eq!(imu.field(&path("angular_velocity.w")), None);
    }

    #[test]
    fn corrupt_lengths_are_refused() {
        let mut bytes = encode_imu(&Imu::default()).unwrap();
        bytes[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode_imu(&bytes).unwrap_err().contains("frame_id length"));
        assert!(decode_imu(&bytes[..10]).is_err());
        let good = encode_imu(&Imu::default()).unwrap();
        assert!(decode_imu(&good[..good.len() - 8]).is_err());
    }

    proptest! {
        #[test]
        fn euler_round_trip(r in -3.0f64..3.0, p in -1.5f64..1.5, y in -3.0f64..3.0) {
            let (r2, p2, y2) = Quaternion::from_euler_zyx(r, p, y).euler_zyx();
            prop_assert!((r - r2).abs() < 1e-9 && (p - p2).abs() < 1e-9 && (y - y2).abs() < 1e-9);
        }

        #[test]
        fn decoding_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = decode_imu(&bytes);
        }
    }
}
