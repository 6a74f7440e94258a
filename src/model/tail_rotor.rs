//! Tail rotor (TM-73254 eqs. 37-41; spec §6).
//!
//! ```text
//! V_TR = v_B − r_B·ℓ_TR + p_B·h_TR                                         (38)
//! T_TR = (−T2 + sqrt(T2² + T3·|θTR|))²·sgn(θTR)·(1 + T1·|u_B|/θ2)
//!        − (T4 + T5·|u_B|)·V_TR                                            (37)
//! θ2 = θTR if θTR > θ2_floor, else θ2_floor (the test is on θTR, as printed)
//! Y_TR = T_TR,  L_TR = Y_TR·h_TR,  N_TR = −Y_TR·ℓ_TR                       (39-41)
//! ```
//!
//! | field | report symbol | unit | source (spec) |
//! |---|---|---|---|
//! | `t1_s_ft` | T1 = 1/(2(ΩR)_TR), translational lift | s/ft | Table 3 [RWS][HS] H |
//! | `t2_lb_sqrt` | T2 | lb^0.5 | Table 3 [RWS][HS] M |
//! | `t3_lb_rad` | T3 | lb/rad | Table 3 [RWS][HS] M |
//! | `t4_lb_s_ft` | T4, inflow damping (adjusted to flight yaw data) | lb/(ft/s) | Table 3 M |
//! | `t5_lb_s2_ft2` | T5 (0 in the simulation) | lb/(ft/s)² | Table 3 M |
//! | `theta2_floor_rad` | floor of θ2 (5°) | rad | [seed] H |
//! | `l_tr_ft` | ℓ_TR, hub aft of c.g. | ft | Table 3 [HS] L-M |
//! | `h_tr_ft` | h_TR, hub above c.g. | ft | Table 3 [HS] M-H |
//!
//! Ambiguity A7: HeliSim's reading of eq. 37, with |u_B| in the translational-lift
//! term (lift is symmetric fore and aft).  Thrust is positive to the right (+y_B).
//! No X or Z force, no pitching moment, no tail-rotor torque (report limitations).
//! The |u_B| is rounded off below [`super::LOW_SPEED_SMOOTHING_FT_S`].

use super::{Loads, ModelError, smooth_abs};
use crate::coeffs::Coefficients;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailRotor {
    pub t1_s_ft: f64,
    pub t2_lb_sqrt: f64,
    pub t3_lb_rad: f64,
    pub t4_lb_s_ft: f64,
    pub t5_lb_s2_ft2: f64,
    pub theta2_floor_rad: f64,
    pub l_tr_ft: f64,
    pub h_tr_ft: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TailRotorOutput {
    /// Lateral velocity of the tail-rotor hub, + right, eq. 38.
    pub v_tr_ft_s: f64,
    /// Thrust, + right, eq. 37.
    pub thrust_lb: f64,
    pub loads: Loads,
}

impl TailRotor {
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        Ok(Self {
            t1_s_ft: c.scalar("tail_rotor.T1")?,
            t2_lb_sqrt: c.scalar("tail_rotor.T2")?,
            t3_lb_rad: c.scalar("tail_rotor.T3")?,
            t4_lb_s_ft: c.scalar("tail_rotor.T4")?,
            t5_lb_s2_ft2: c.scalar("tail_rotor.T5")?,
            theta2_floor_rad: c.scalar("tail_rotor.theta2_floor")?,
            l_tr_ft: c.scalar("geometry.l_TR")?,
            h_tr_ft: c.scalar("geometry.h_TR")?,
        })
    }

    /// Tail-rotor force and moment from body velocity, rates and the lagged
    /// tail-rotor collective θTR.
    #[inline]
    pub fn evaluate(&self, u_ft_s: f64, v_ft_s: f64, p_rad_s: f64, r_rad_s: f64, theta_tr_rad: f64) -> TailRotorOutput {
        let v_tr = v_ft_s - r_rad_s * self.l_tr_ft + p_rad_s * self.h_tr_ft; // eq. 38
        let theta2 = if theta_tr_rad > self.theta2_floor_rad { theta_tr_rad } else { self.theta2_floor_rad };
        let t2 = self.t2_lb_sqrt;
        let root = -t2 + (t2 * t2 + self.t3_lb_rad * theta_tr_rad.abs()).sqrt();
        let sign = if theta_tr_rad > 0.0 {
            1.0
        } else if theta_tr_rad < 0.0 {
            -1.0
        } else {
            0.0
        };
        // |u_B|, rounded off below LOW_SPEED_SMOOTHING_FT_S (hover sits at u = 0).
        let u_abs = smooth_abs(u_ft_s);
        let thrust = root * root * sign * (1.0 + self.t1_s_ft * u_abs / theta2)
            - (self.t4_lb_s_ft + self.t5_lb_s2_ft2 * u_abs) * v_tr; // eq. 37
        let y_tr = thrust; // eq. 39
        TailRotorOutput {
            v_tr_ft_s: v_tr,
            thrust_lb: thrust,
            loads: Loads {
                y_lb: y_tr,
                l_ft_lb: y_tr * self.h_tr_ft,  // eq. 40
                n_ft_lb: -y_tr * self.l_tr_ft, // eq. 41
                ..Loads::default()
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tr() -> TailRotor {
        TailRotor::from_coeffs(&Coefficients::baseline().unwrap()).unwrap()
    }

    #[test]
    fn hover_thrust_matches_spec_check_value() {
        // Spec §14: theta_TR = 7.25 deg gives T_TR = 299 lb in hover.
        let out = tr().evaluate(0.0, 0.0, 0.0, 0.0, 7.25f64.to_radians());
        assert!((out.thrust_lb - 299.0).abs() < 0.5, "{}", out.thrust_lb);
        assert!(out.loads.n_ft_lb < 0.0, "thrust to the right yaws nose left");
    }

    #[test]
    fn yaw_rate_is_damped_and_thrust_is_odd_in_pitch() {
        let t = tr();
        let base = t.evaluate(0.0, 0.0, 0.0, 0.0, 0.1);
        let yawing = t.evaluate(0.0, 0.0, 0.0, 0.2, 0.1);
        assert!(yawing.loads.n_ft_lb < base.loads.n_ft_lb);
        let pos = t.evaluate(0.0, 0.0, 0.0, 0.0, 0.05).thrust_lb;
        let neg = t.evaluate(0.0, 0.0, 0.0, 0.0, -0.05).thrust_lb;
        assert!((pos + neg).abs() < 1e-12);
        assert_eq!(t.evaluate(0.0, 0.0, 0.0, 0.0, 0.0).thrust_lb, 0.0);
    }

    #[test]
    fn translational_lift_is_symmetric_fore_and_aft() {
        let t = tr();
        let fwd = t.evaluate(80.0, 0.0, 0.0, 0.0, 0.07).thrust_lb;
        let aft = t.evaluate(-80.0, 0.0, 0.0, 0.0, 0.07).thrust_lb;
        assert_eq!(fwd, aft);
        assert!(fwd > t.evaluate(0.0, 0.0, 0.0, 0.0, 0.07).thrust_lb);
    }
}
