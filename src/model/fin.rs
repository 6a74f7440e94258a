//! Vertical fin (TM-73254 eqs. 47-53; spec §8).
//!
//! ```text
//! u_F = u_B                                          (47)
//! v_F = −v_B + ℓ_VF·r_B   (cross-flow at the fin, + toward +y)   (48)
//! α_F = atan2(v_F, u_F) in [−20°, 340°)              (49)
//! Y_VF =  k1·v_F·u_F + F1·v_F|v_F|   −20° ≤ α_F ≤ 20° or 160° ≤ α_F ≤ 200°   (50)
//! Y_VF =  k2·u_F²    + F1·v_F|v_F|    20° < α_F < 160°                       (51)
//! Y_VF = −k2·u_F²    + F1·v_F|v_F|   200° < α_F < 340°                       (52)
//! N_VF = −Y_VF·ℓ_VF                                  (53)
//! ```
//!
//! | field | report symbol | unit | source (spec) |
//! |---|---|---|---|
//! | `f1` | F1 = ½ρS_VF·C_D90, flat plate | lb/(ft/s)² | Table 3 [RWS][HS] M |
//! | `k1` | k1 = ½ρS_VF·a_VF, lift slope | lb/(ft/s)² | Table 3 [RWS][HS] M |
//! | `k2` | k2 = k1·tan 20°, stalled plateau | lb/(ft/s)² | Table 3 [RWS][HS] M-H |
//! | `tan_band` | tangent of the linear band's half width (20°) | - | [seed] `fin.alpha_bands` |
//! | `l_vf_ft` | ℓ_VF, fin a.c. aft of c.g. | ft | Table 3 [HS] L-M |
//!
//! The band is chosen from the signs and ratio of v_F and u_F, which is the same
//! test as the angle ranges without an atan2.  No incidence, no rolling moment, no
//! X force, no tail-rotor interference.
//!
//! Rearward flow: the linear band uses |u_F|, a departure from the spec (see
//! [`super::REAR_FLOW_MIRRORED`]).

use super::{AngleBand, Loads, ModelError};
use crate::coeffs::Coefficients;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fin {
    pub f1_lb_s2_ft2: f64,
    pub k1_lb_s2_ft2: f64,
    pub k2_lb_s2_ft2: f64,
    pub tan_band: f64,
    pub l_vf_ft: f64,
}

impl Fin {
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        Ok(Self {
            f1_lb_s2_ft2: c.scalar("fin.F1")?,
            k1_lb_s2_ft2: c.scalar("fin.k1")?,
            k2_lb_s2_ft2: c.scalar("fin.k2")?,
            tan_band: c.array("fin.alpha_bands")?[0].to_radians().tan(),
            l_vf_ft: c.scalar("geometry.l_VF")?,
        })
    }

    /// Fin side force and yawing moment.
    #[inline]
    pub fn evaluate(&self, u_ft_s: f64, v_ft_s: f64, r_rad_s: f64) -> Loads {
        let u_f = u_ft_s; // eq. 47
        let v_f = -v_ft_s + self.l_vf_ft * r_rad_s; // eq. 48
        let plate = self.f1_lb_s2_ft2 * v_f * v_f.abs();
        let y_vf = match AngleBand::classify(v_f, u_f, self.tan_band) {
            AngleBand::Linear => self.k1_lb_s2_ft2 * v_f * AngleBand::linear_axial(u_f) + plate, // eq. 50
            AngleBand::StalledPositive => self.k2_lb_s2_ft2 * u_f * u_f + plate,                 // eq. 51
            AngleBand::StalledNegative => -self.k2_lb_s2_ft2 * u_f * u_f + plate,                // eq. 52
        };
        Loads {
            y_lb: y_vf,
            n_ft_lb: -y_vf * self.l_vf_ft, // eq. 53
            ..Loads::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fin() -> Fin {
        Fin::from_coeffs(&Coefficients::baseline().unwrap()).unwrap()
    }

    #[test]
    fn weathercock_stability_in_forward_flight() {
        // Sideslip to the right (v > 0): the wind pushes the fin left, nose yaws right.
        let l = fin().evaluate(100.0, 5.0, 0.0);
        assert!(l.y_lb < 0.0 && l.n_ft_lb > 0.0);
    }

    #[test]
    fn force_is_continuous_at_the_band_edge() {
        // With k2 = k1 tan(20 deg) exactly (the tabulated k2 is that, rounded).
        let mut f = fin();
        assert!((f.k2_lb_s2_ft2 / (f.k1_lb_s2_ft2 * f.tan_band) - 1.0).abs() < 5e-3);
        f.k2_lb_s2_ft2 = f.k1_lb_s2_ft2 * f.tan_band;
        let u = 80.0;
        let v_edge = u * f.tan_band;
        let inside = f.evaluate(u, -(v_edge - 1e-9), 0.0).y_lb;
        let outside = f.evaluate(u, -(v_edge + 1e-9), 0.0).y_lb;
        assert!((inside - outside).abs() < 1e-6, "{inside} vs {outside}");
    }

    #[test]
    fn rearward_flow_is_continuous_at_the_band_edges() {
        let mut f = fin();
        f.k2_lb_s2_ft2 = f.k1_lb_s2_ft2 * f.tan_band;
        let u: f64 = -5.0;
        let edge = u.abs() * f.tan_band;
        for side in [1.0, -1.0] {
            let inside = f.evaluate(u, -side * (edge - 1e-9), 0.0).y_lb;
            let outside = f.evaluate(u, -side * (edge + 1e-9), 0.0).y_lb;
            assert!((inside - outside).abs() < 1e-6, "{inside} vs {outside}");
        }
    }

    #[test]
    fn hover_has_only_the_flat_plate_term() {
        let f = fin();
        let l = f.evaluate(0.0, -10.0, 0.0);
        assert!((l.y_lb - f.f1_lb_s2_ft2 * 100.0).abs() < 1e-12);
    }
}
