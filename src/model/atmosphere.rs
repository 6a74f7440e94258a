//! Standard atmosphere (troposphere) for the density-altitude option.
//!
//! The Table 3 constants embed sea-level density (spec §13.4); a flight at another
//! density altitude scales every density-proportional constant by σ = ρ/ρ0 (and
//! R8 by 1/σ, T2 by √σ).  [`crate::model::Uh1h::from_coeffs_at`] applies it.

/// Density ratio σ = ρ/ρ0 of the ICAO standard atmosphere at a density altitude
/// (troposphere, valid to 36,089 ft).
pub fn density_ratio(density_altitude_ft: f64) -> f64 {
    // ISA lapse: T/T0 = 1 - 6.8756e-6 h(ft); sigma = (T/T0)^4.2559.
    (1.0 - 6.875_6e-6 * density_altitude_ft).max(0.0).powf(4.255_9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_points() {
        assert_eq!(density_ratio(0.0), 1.0);
        // ISA tables: sigma(5000 ft) = 0.8617, sigma(10000 ft) = 0.7385.
        assert!((density_ratio(5000.0) - 0.8617).abs() < 2e-4);
        assert!((density_ratio(10000.0) - 0.7385).abs() < 2e-4);
    }
}
