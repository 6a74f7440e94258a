//! Horizontal stabilizer (TM-73254 eqs. 54-60; spec §9), with the full main-rotor
//! downwash and the incidence schedule of Table 1 (linked to the cyclic stick).
//!
//! ```text
//! w_HS = w_B + λ/R7 + w_C + u_B·δs + ℓ_HS·q_B       (54)
//! u_HS = u_B                                         (55)
//! α_HS = atan2(w_HS, u_HS) in [−20°, 340°)           (56)
//! Z_H = −H1·w_HS·u_HS − H4·w_HS|w_HS|  −20° ≤ α ≤ 20° or 160° ≤ α ≤ 200°  (57)
//! Z_H = −H2·u_HS²     − H4·w_HS|w_HS|   20° < α < 160°                    (58)
//! Z_H = +H2·u_HS²     − H4·w_HS|w_HS|  200° < α < 340°                    (59)
//! M_H =  Z_H·ℓ_HS                                    (60)
//! ```
//!
//! λ/R7 + w_C = −K_G·v_i is the Glauert induced velocity (eq. 10), so (54) puts the
//! full downwash on the stabilizer at all speeds.
//!
//! | field | report symbol | unit | source (spec) |
//! |---|---|---|---|
//! | `h1` | H1 = ½ρS_HS·a_HS, lift slope | lb/(ft/s)² | Table 3 [RWS][HS] M |
//! | `h2` | H2 = H1·tan 20°, stalled plateau | lb/(ft/s)² | Table 3 [HS] M |
//! | `h4` | H4 = ½ρS_HS·C_D90, flat plate | lb/(ft/s)² | Table 3 [RWS][HS] M |
//! | `tan_band` | tangent of the linear band's half width | - | `stabilizer.alpha_bands` [estimate] M |
//! | `l_hs_ft` | ℓ_HS, stabilizer a.c. aft of c.g. | ft | Table 3 [HS] L-M |
//! | `r7_s_ft` | R7 = 1/(ΩR), to turn λ into a velocity | s/ft | Table 3 M |
//!
//! No stabilizer X force (RWS's added drag is not in the report).
//!
//! Rearward flow: as for the fin, the linear band of eq. 57 uses |u_HS|, a
//! departure from the spec (see [`super::REAR_FLOW_MIRRORED`]).

use super::{AngleBand, Loads, ModelError};
use crate::coeffs::Coefficients;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stabilizer {
    pub h1_lb_s2_ft2: f64,
    pub h2_lb_s2_ft2: f64,
    pub h4_lb_s2_ft2: f64,
    pub tan_band: f64,
    pub l_hs_ft: f64,
    pub r7_s_ft: f64,
}

impl Stabilizer {
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        Ok(Self {
            h1_lb_s2_ft2: c.scalar("stabilizer.H1")?,
            h2_lb_s2_ft2: c.scalar("stabilizer.H2")?,
            h4_lb_s2_ft2: c.scalar("stabilizer.H4")?,
            tan_band: c.array("stabilizer.alpha_bands")?[0].to_radians().tan(),
            l_hs_ft: c.scalar("geometry.l_HS")?,
            r7_s_ft: c.scalar("main_rotor.constants.R7")?,
        })
    }

    /// Stabilizer normal force and pitching moment.  `lambda` and `w_c_ft_s` are the
    /// main rotor's inflow ratio and hub wind (eqs. 10, 13); `incidence_rad` is δs.
    #[inline]
    pub fn evaluate(
        &self,
        u_ft_s: f64,
        w_ft_s: f64,
        q_rad_s: f64,
        lambda: f64,
        w_c_ft_s: f64,
        incidence_rad: f64,
    ) -> Loads {
        let w_hs = w_ft_s + lambda / self.r7_s_ft + w_c_ft_s + u_ft_s * incidence_rad + self.l_hs_ft * q_rad_s; // eq. 54
        let u_hs = u_ft_s; // eq. 55
        let plate = -self.h4_lb_s2_ft2 * w_hs * w_hs.abs();
        let z_h = match AngleBand::classify(w_hs, u_hs, self.tan_band) {
            AngleBand::Linear => -self.h1_lb_s2_ft2 * w_hs * AngleBand::linear_axial(u_hs) + plate, // eq. 57
            AngleBand::StalledPositive => -self.h2_lb_s2_ft2 * u_hs * u_hs + plate,                 // eq. 58
            AngleBand::StalledNegative => self.h2_lb_s2_ft2 * u_hs * u_hs + plate,                  // eq. 59
        };
        Loads {
            z_lb: z_h,
            m_ft_lb: z_h * self.l_hs_ft, // eq. 60
            ..Loads::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stab() -> Stabilizer {
        Stabilizer::from_coeffs(&Coefficients::baseline().unwrap()).unwrap()
    }

    #[test]
    fn hover_downwash_pushes_the_tail_down() {
        // Spec §14 hover: lambda = -0.0322, w_C = 0 -> Z_H = +6 lb.
        let l = stab().evaluate(0.0, 0.0, 0.0, -0.0322, 0.0, -0.082);
        assert!((l.z_lb - 6.0).abs() < 0.5, "Z_H {}", l.z_lb);
    }

    #[test]
    fn rearward_flow_is_continuous_at_the_band_edges() {
        // H2 = H1·tan a makes eqs. 57-59 meet at the band edges; with |u| they meet
        // at 160° and 200° too (the spec's k·w·u jumps sign there).
        let mut st = stab();
        st.h2_lb_s2_ft2 = st.h1_lb_s2_ft2 * st.tan_band;
        st.h4_lb_s2_ft2 = 0.0;
        let u = -5.0f64;
        let edge = u.abs() * st.tan_band;
        for side in [1.0, -1.0] {
            let z = |w: f64| st.evaluate(u, w, 0.0, 0.0, 0.0, 0.0).z_lb;
            let (inside, outside) = (z(side * (edge - 1e-9)), z(side * (edge + 1e-9)));
            assert!((inside - outside).abs() < 1e-6, "{inside} vs {outside}");
        }
    }

    #[test]
    fn pitch_rate_is_damped() {
        let s = stab();
        let still = s.evaluate(100.0, 5.0, 0.0, -0.017, -5.0, -0.08);
        let pitching = s.evaluate(100.0, 5.0, 0.1, -0.017, -5.0, -0.08);
        assert!(pitching.m_ft_lb < still.m_ft_lb);
    }
}
