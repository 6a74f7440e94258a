//! Flapping with respect to the shaft (TM-73254 eqs. 67-73; spec §11), an output
//! only: it does not feed back into the forces.  The report used it to watch the
//! 12° teeter stop.
//!
//! ```text
//! φc   = arccos(cos A1C · cos B1C)                      (71)
//! ψt   = atan2(tan A1C, sin B1C)                        (72)
//! a1sw = −φc·(u_C·cos ψt + v_C·sin ψt)/V_C              (69)
//! b1sw =  φc·(v_C·cos ψt − u_C·sin ψt)/V_C              (70)
//! a1s  = a1 − a1sw                                      (67)
//! b1s  = b1 + b1sw                                      (68)
//! β_max = sqrt(a1s² + b1s²)                             (73)
//! ```
//!
//! Uses the commanded cyclic A1C, B1C (not the lagged A1S, B1S) and the hover guard
//! of the wind direction (A14).  Ambiguity A15: the physical definitions are used
//! (a1sw forward, b1sw rightward), not RWS's swapped names.

/// Shaft-relative flapping and the teeter amplitude.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShaftFlapping {
    /// a1s, longitudinal flapping w.r.t. the shaft (+ back), rad.
    pub a1s_rad: f64,
    /// b1s, lateral flapping w.r.t. the shaft (+ toward the advancing side), rad.
    pub b1s_rad: f64,
    /// β_max, teeter amplitude, rad.
    pub beta_max_rad: f64,
}

/// Eqs. 67-73 from the rotor's flapping (a1, b1), the commanded cyclic and the hub
/// wind direction cosines (u_C/V_C, v_C/V_C).
pub fn shaft_flapping(
    a1_rad: f64,
    b1_rad: f64,
    a1c_rad: f64,
    b1c_rad: f64,
    wind_cos: f64,
    wind_sin: f64,
) -> ShaftFlapping {
    let phi_c = (a1c_rad.cos() * b1c_rad.cos()).clamp(-1.0, 1.0).acos(); // eq. 71
    let psi_t = a1c_rad.tan().atan2(b1c_rad.sin()); // eq. 72
    let (s, c) = psi_t.sin_cos();
    let a1sw = -phi_c * (wind_cos * c + wind_sin * s); // eq. 69
    let b1sw = phi_c * (wind_sin * c - wind_cos * s); // eq. 70
    let a1s = a1_rad - a1sw; // eq. 67
    let b1s = b1_rad + b1sw; // eq. 68
    ShaftFlapping {
        a1s_rad: a1s,
        b1s_rad: b1s,
        beta_max_rad: a1s.hypot(b1s), // eq. 73
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_cyclic_tilts_the_control_axis_forward_in_wind_axes() {
        // Forward flight (wind from ahead: u_C/V_C = -1): a pure forward cyclic B1C
        // is a forward tilt a1sw = B1C, so a1s = a1 - B1C.
        let f = shaft_flapping(0.02, 0.0, 0.0, 0.1, -1.0, 0.0);
        assert!((f.a1s_rad - (0.02 - 0.1)).abs() < 1e-12);
        assert!(f.b1s_rad.abs() < 1e-12);
        // A pure right cyclic A1C tilts it to the right: b1s = b1 + A1C.
        let g = shaft_flapping(0.0, 0.01, 0.05, 0.0, -1.0, 0.0);
        assert!((g.b1s_rad - 0.06).abs() < 1e-9, "{}", g.b1s_rad);
        assert!(g.a1s_rad.abs() < 1e-12);
    }
}
