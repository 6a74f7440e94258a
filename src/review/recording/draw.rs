//! What every product draws with: entity paths, series and their styles, and
//! the helicopter's body in 3-D.

use rerun::RecordingStream;

use super::ids::FLIGHT_TIME;
use super::sink::log_err;
use crate::review::ReviewError;

/// Entity-path-safe form of a name.
pub(super) fn part(name: &str) -> String {
    crate::review::plain_of(name)
}

pub(super) fn series_style(
    rec: &RecordingStream,
    path: &str,
    name: &str,
    rgb: [u8; 3],
    width: f32,
) -> Result<(), ReviewError> {
    rec.log_static(
        path,
        &rerun::SeriesLines::new()
            .with_names([name])
            .with_colors([rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])])
            .with_widths([width]),
    )
    .map_err(log_err)
}

/// One scalar series on the flight-time timeline, in one call (NaN samples are left out).
pub(super) fn send_series(rec: &RecordingStream, path: &str, t_s: &[f64], v: &[f64]) -> Result<(), ReviewError> {
    let (t, v): (Vec<f64>, Vec<f64>) = t_s.iter().zip(v).filter(|(_, v)| v.is_finite()).map(|(t, v)| (*t, *v)).unzip();
    if t.is_empty() {
        return Ok(());
    }
    rec.send_columns(
        path,
        [rerun::TimeColumn::new_duration_secs(FLIGHT_TIME, t)],
        rerun::Scalars::new(v).columns_of_unit_batches().map_err(log_err)?,
    )
    .map_err(log_err)
}

/// Rotation body -> NED of Euler angles (3-2-1), as a rerun quaternion.
pub(super) fn quaternion(phi: f64, theta: f64, psi: f64) -> rerun::Quaternion {
    let q = crate::frames::Quaternion::from_euler_zyx(phi, theta, psi);
    rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
}

/// A simple UH-1H in body axes (x forward, y right, z down; ft): cabin, tail
/// boom, fin and the 48 ft rotor disk.
pub(super) fn log_body(rec: &RecordingStream, path: &str, rgb: [u8; 3]) -> Result<(), ReviewError> {
    let color = rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2]);
    rec.log_static(
        format!("{path}/body"),
        &rerun::Boxes3D::from_centers_and_half_sizes(
            [[0.0, 0.0, 0.0], [-17.0, 0.0, -1.5], [-27.5, 0.0, -4.0]],
            [[6.5, 2.6, 3.2], [10.5, 0.8, 0.9], [1.2, 0.25, 3.0]],
        )
        .with_colors([color]),
    )
    .map_err(log_err)?;
    rec.log_static(
        format!("{path}/rotor"),
        &rerun::Cylinders3D::from_lengths_and_radii([0.25f32], [24.0f32])
            .with_centers([[0.0f32, 0.0, -6.0]])
            .with_colors([color]),
    )
    .map_err(log_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_quaternion_matches_the_rotation_matrix() {
        // Body x axis rotated by psi = 90 deg points east; theta = 90 deg points down... up.
        let q = quaternion(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let [x, y, z, w] = [q.0[0], q.0[1], q.0[2], q.0[3]];
        assert!(
            (w - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6 && (z - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6
        );
        assert!(x.abs() < 1e-7 && y.abs() < 1e-7);
        // Unit norm for any angles.
        let q = quaternion(0.3, -0.2, 2.0);
        let n: f32 = q.0.iter().map(|c| c * c).sum();
        assert!((n - 1.0).abs() < 1e-6);
    }

    #[test]
    fn entity_parts_are_safe() {
        assert_eq!(part("tail_rotor.T4"), "tail_rotor.T4");
        assert_eq!(part("m01 60kt/step"), "m01_60kt_step");
    }
}
