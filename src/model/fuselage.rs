//! Fuselage (TM-73254 eqs. 42-46; spec §7): lift and drag curves approximated in
//! wind axes and resolved into body axes, from the body velocities alone (no rotor
//! downwash on the fuselage).
//!
//! ```text
//! X_F = −D1·u|u| + L1·w²·sgn(u)        (42)
//! Y_F = −D2·v|v| − Y1·v|u|             (43)
//! Z_F = −D3·w|w| − L1·w|u|             (44)
//! M_F =  M1·w|u|                       (45)
//! N_F = −N1·v·u                        (46)
//! ```
//!
//! | field | report symbol | unit | source (spec) |
//! |---|---|---|---|
//! | `d1` | D1 = ½ρ·fe1, drag | lb/(ft/s)² | Table 3 [HS] M |
//! | `d2` | D2 = ½ρ·fe2, side drag | lb/(ft/s)² | Table 3 [HS] M |
//! | `d3` | D3 = ½ρ·fe3, vertical drag | lb/(ft/s)² | Table 3 [HS] L (A13: large) |
//! | `l1` | L1 = ½ρ·S_ref·CLα (no stab.) | lb/(ft/s)² | Table 3 [HS] M-H |
//! | `y1` | Y1 (= L1, "assumed") | lb/(ft/s)² | [HS] L-M |
//! | `m1` | M1 = ½ρ·S_ref·ℓ_ref·Cmα (no stab.), unstable | ft·lb/(ft/s)² | Table 3 [RWS][HS] H |
//! | `n1` | N1 (= M1, "assumed") | ft·lb/(ft/s)² | [HS] L |
//!
//! Ambiguity A13: |u| (HeliSim's reading) in M_F and the L1 terms; N_F as printed
//! with u·v.  No fuselage rolling moment.
//!
//! The |u| factors and the sgn(u) of eq. 42 are rounded off below
//! [`super::LOW_SPEED_SMOOTHING_FT_S`] (a corner and a step at u = 0, where hover
//! sits; see there).

use super::{Loads, ModelError, smooth_abs, smooth_sgn};
use crate::coeffs::Coefficients;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fuselage {
    pub d1_lb_s2_ft2: f64,
    pub d2_lb_s2_ft2: f64,
    pub d3_lb_s2_ft2: f64,
    pub l1_lb_s2_ft2: f64,
    pub y1_lb_s2_ft2: f64,
    pub m1_ft_lb_s2_ft2: f64,
    pub n1_ft_lb_s2_ft2: f64,
}

impl Fuselage {
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        Ok(Self {
            d1_lb_s2_ft2: c.scalar("fuselage.D1")?,
            d2_lb_s2_ft2: c.scalar("fuselage.D2")?,
            d3_lb_s2_ft2: c.scalar("fuselage.D3")?,
            l1_lb_s2_ft2: c.scalar("fuselage.L1")?,
            y1_lb_s2_ft2: c.scalar("fuselage.Y1")?,
            m1_ft_lb_s2_ft2: c.scalar("fuselage.M1")?,
            n1_ft_lb_s2_ft2: c.scalar("fuselage.N1")?,
        })
    }

    /// Fuselage force and moment from the body-axis air velocity.
    #[inline]
    pub fn evaluate(&self, u_ft_s: f64, v_ft_s: f64, w_ft_s: f64) -> Loads {
        let (u, v, w) = (u_ft_s, v_ft_s, w_ft_s);
        let ua = smooth_abs(u);
        let sgn_u = smooth_sgn(u);
        Loads {
            x_lb: -self.d1_lb_s2_ft2 * u * ua + self.l1_lb_s2_ft2 * w * w * sgn_u, // eq. 42
            y_lb: -self.d2_lb_s2_ft2 * v * v.abs() - self.y1_lb_s2_ft2 * v * ua,   // eq. 43
            z_lb: -self.d3_lb_s2_ft2 * w * w.abs() - self.l1_lb_s2_ft2 * w * ua,   // eq. 44
            l_ft_lb: 0.0,
            m_ft_lb: self.m1_ft_lb_s2_ft2 * w * ua, // eq. 45
            n_ft_lb: -self.n1_ft_lb_s2_ft2 * v * u, // eq. 46
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixty_knot_loads_match_spec_check_values() {
        let f = Fuselage::from_coeffs(&Coefficients::baseline().unwrap()).unwrap();
        // 60 kt level trim of spec §14: theta = 3.88 deg -> u, w of the body.
        let v = 101.27;
        let th = 3.88f64.to_radians();
        let l = f.evaluate(v * th.cos(), 0.0, v * th.sin());
        assert!((l.x_lb + 222.0).abs() < 2.0, "X_F {}", l.x_lb);
        assert!((l.z_lb + 76.0).abs() < 1.5, "Z_F {}", l.z_lb);
        assert!(l.m_ft_lb > 0.0, "fuselage is unstable in pitch");
    }

    #[test]
    fn zero_velocity_gives_zero_load() {
        let f = Fuselage::from_coeffs(&Coefficients::baseline().unwrap()).unwrap();
        assert_eq!(f.evaluate(0.0, 0.0, 0.0), Loads::default());
    }
}
