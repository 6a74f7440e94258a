//! The loading of the aircraft for a flight: gross weight and c.g. station applied
//! to a coefficient set.
//!
//! Weight sets `mass.weight` and the derived `mass.mass`.  A c.g. station moves the
//! c.g. along the fuselage: the baseline's c.g. station is the hub station minus
//! 12·x_cg (139.74 in for the report's −0.52 ft), and a shift of Δ ft aft reduces
//! x_cg and the three tail arms ℓ_TR, ℓ_HS, ℓ_VF by Δ (vertical arms unchanged:
//! the report's vertical c.g. is WL 55 throughout).  Inertias are left alone; they
//! are coefficients of their own.

use thiserror::Error;

use crate::coeffs::{CoeffError, Coefficients};

#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LoadingError {
    #[error("gross weight {0} lb is not a positive finite number")]
    Weight(f64),
    #[error("c.g. station {station_in} in is outside the limits {fwd_in}-{aft_in} in of the coefficient set")]
    CgOutOfLimits { station_in: f64, fwd_in: f64, aft_in: f64 },
    #[error("c.g. station {0} in is not finite")]
    CgNotFinite(f64),
    #[error(transparent)]
    Coefficient(#[from] CoeffError),
}

/// The c.g. station (in) a coefficient set implies: hub station − 12·x_cg.
pub fn cg_station_in(c: &Coefficients) -> Result<f64, CoeffError> {
    Ok(c.scalar("geometry.hub_station")? - 12.0 * c.scalar("geometry.x_cg")?)
}

/// Apply a gross weight and/or c.g. station to a copy of `c`.
pub fn with_loading(
    c: &Coefficients,
    weight_lb: Option<f64>,
    cg_station: Option<f64>,
) -> Result<Coefficients, LoadingError> {
    moved_loading(c, cg_station_in(c)?, weight_lb, cg_station)
}

/// A copy of `c` moved from the loading at c.g. station `from_station_in` to a
/// gross weight `weight_lb` and c.g. station `cg_station`: the c.g. and the tail
/// arms shift by the change of station, so that what a fit moved the c.g. by
/// (`c`'s own `geometry.x_cg` against `from_station_in`) is kept.
pub fn moved_loading(
    c: &Coefficients,
    from_station_in: f64,
    weight_lb: Option<f64>,
    cg_station: Option<f64>,
) -> Result<Coefficients, LoadingError> {
    let mut out = c.clone();
    if let Some(w) = weight_lb {
        if !(w > 0.0 && w.is_finite()) {
            return Err(LoadingError::Weight(w));
        }
        let g = out.scalar("atmosphere.g")?;
        out.set_scalar("mass.weight", w)?;
        out.set_scalar("mass.mass", w / g)?;
    }
    if let Some(station) = cg_station {
        if !station.is_finite() {
            return Err(LoadingError::CgNotFinite(station));
        }
        let fwd = out.scalar("geometry.cg_station_fwd_limit")?;
        let aft = out.scalar("geometry.cg_station_aft_limit")?;
        if station < fwd || station > aft {
            return Err(LoadingError::CgOutOfLimits { station_in: station, fwd_in: fwd, aft_in: aft });
        }
        let shift_aft_ft = (station - from_station_in) / 12.0;
        // A scheduled c.g. or arm moves at every point alike (the shift is taken
        // from the scalar, which a scheduled set holds at its first point).
        for key in ["geometry.x_cg", "geometry.l_TR", "geometry.l_HS", "geometry.l_VF"] {
            out.shift(key, -shift_aft_ft)?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baseline_cg_station_is_the_reports() {
        let c = Coefficients::baseline().unwrap();
        assert!((cg_station_in(&c).unwrap() - 139.74).abs() < 1e-9);
    }

    #[test]
    fn moving_the_cg_aft_shortens_the_tail_arms() {
        let c = Coefficients::baseline().unwrap();
        let moved = with_loading(&c, Some(8700.0), Some(141.74)).unwrap();
        assert!((moved.scalar("geometry.x_cg").unwrap() - (-0.520 - 2.0 / 12.0)).abs() < 1e-12);
        assert!((moved.scalar("geometry.l_TR").unwrap() - (28.0 - 2.0 / 12.0)).abs() < 1e-12);
        assert_eq!(moved.scalar("mass.weight").unwrap(), 8700.0);
        assert!((moved.scalar("mass.mass").unwrap() - 8700.0 / 32.174).abs() < 1e-9);
        assert!(with_loading(&c, None, Some(150.0)).is_err());
        assert!(with_loading(&c, Some(-1.0), None).is_err());
    }

    /// A fitted set moved to another record's loading keeps what its fit moved
    /// the c.g. by; moved to its own loading, it is unchanged.
    #[test]
    fn a_moved_set_keeps_its_fitted_cg_offset() {
        let start = with_loading(&Coefficients::baseline().unwrap(), Some(6158.0), Some(139.74)).unwrap();
        let mut fitted = start.clone();
        fitted.shift("geometry.x_cg", 0.05).unwrap();
        let same = moved_loading(&fitted, 139.74, Some(6158.0), Some(139.74)).unwrap();
        assert_eq!(same.scalar("geometry.x_cg").unwrap(), fitted.scalar("geometry.x_cg").unwrap());
        let other = moved_loading(&fitted, 139.74, Some(7000.0), Some(141.74)).unwrap();
        let x0 = start.scalar("geometry.x_cg").unwrap();
        assert!((other.scalar("geometry.x_cg").unwrap() - (x0 + 0.05 - 2.0 / 12.0)).abs() < 1e-12);
        assert_eq!(other.scalar("mass.weight").unwrap(), 7000.0);
        // (with_loading would have put the c.g. at the station, losing the offset)
        let lost = with_loading(&fitted, Some(7000.0), Some(141.74)).unwrap();
        assert!((lost.scalar("geometry.x_cg").unwrap() - (x0 - 2.0 / 12.0)).abs() < 1e-12);
    }
}
