//! Attitude in ZYX Euler angles (roll φ, pitch θ, yaw ψ) and as a unit
//! quaternion: one conversion for the readers of ROS 2 orientations and the
//! writers of Rerun poses.

/// A unit quaternion's components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// ZYX Euler angles (roll, pitch, yaw) of the rotation, rad; NaN for a
    /// quaternion that is no rotation (zero or not finite: an IMU that publishes no
    /// orientation sends all zeros), which ingest reports as a non-finite value.
    pub fn euler_zyx(&self) -> (f64, f64, f64) {
        let Quaternion { x, y, z, w } = *self;
        let n = (x * x + y * y + z * z + w * w).sqrt();
        if !(n.is_finite() && n > 1e-6) {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        let (x, y, z, w) = (x / n, y / n, z / n, w / n);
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
