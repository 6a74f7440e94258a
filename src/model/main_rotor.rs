//! Main rotor: two-blade teetering rotor, quasi-static (TM-73254 eqs. 1-22 and
//! 35-36; spec §2-§4).
//!
//! Inputs are the body velocities and rates, the lagged collective θ0 and the lagged
//! control-axis tilts A1S, B1S (states), and the ground-effect factor.  The output is
//! the rotor's force and moment about the c.g. in body axes, with the intermediate
//! quantities the rest of the model (stabilizer downwash) and the outputs need.
//!
//! | field | report symbol | unit | source (spec) |
//! |---|---|---|---|
//! | `r1_lb` | R1 = (σa/2)ρA(ΩR)² | lb | Table 3 [RWS][HS] H |
//! | `r2_s` | R2 = 1/(4Ω) | s | Table 3 H |
//! | `r3` | R3 = 1/(2a) | - | Table 3 H |
//! | `r4_s` | R4 = 1/Ω | s | Table 3 H |
//! | `r5` | R5 = 1/(4a) | - | Table 3 H |
//! | `r6_s` | R6 = 16/(γΩ), flapping time constant | s | Table 3 0.144 M (A6) |
//! | `r7_s_ft` | R7 = 1/(ΩR) | s/ft | Table 3 [HS] M |
//! | `r8_per_lb` | R8 = 1/(2ρA(ΩR)²) | 1/lb | Table 3 [HS] M |
//! | `r9_ft_lb` | R9 ≈ R1·R | ft·lb | Table 3 [HS] M (A8) |
//! | `a0_rad` | a0, coning = precone | rad | eq. 5 [seed] H |
//! | `delta0`, `delta2_per_lb2` | δ0, δ2 of eq. 9 | -, 1/lb² | [HS] L-M |
//! | `g1` | G1, ground-effect constant | - | [HS] 0.28 L (A12) |
//! | `diameter_ft` | D = 2R of eq. 10a | ft | [deriv] H |
//! | `hover_guard_ft_s` | in-plane wind below which the wind direction is (−1, 0) | ft/s | [estimate] (A14) |
//! | `l_h_ft` | ℓ_H, hub above c.g. | ft | Table 3 [HS] M-H |
//! | `x_cg_ft` | x_cg, c.g. forward of hub | ft | Table 3 [HS] L-M (A10) |
//! | `h_force_k_lm2` | multiplier of −(3/8)λμ²(1+3.33μ) in eq. 2 (1 = report) | - | spec §18 S1 |
//! | `torque_rate_terms` | adds the shaft-torque rate terms to eq. 4 (0 = report) | - | spec §18 S2 |
//!
//! The `flapping` and `inflow` structure extensions ([`super::rotor_lags`])
//! replace eqs. 6-7's flapping and eq. 10's induced inflow with lagged states
//! (`flapping_state_rad`, `induced_inflow_state`); the quasi-static values
//! they follow are outputs.
//!
//! Ambiguity A3: the H-force follows HeliSim's grouping −(μλθ0/2)(1 − 2μ/(3π)) and
//! the derivation's placement of μa1/16 inside the p_C group; no fudge factors, no
//! twist.  A14: below `hover_guard_ft_s` the wind direction cosines are (−1, 0) in
//! eqs. 14-15 and 35-36.

use super::inflow::InflowProblem;
use super::{Loads, ModelError};
use crate::coeffs::Coefficients;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MainRotor {
    pub r1_lb: f64,
    pub r2_s: f64,
    pub r3: f64,
    pub r4_s: f64,
    pub r5: f64,
    pub r6_s: f64,
    pub r7_s_ft: f64,
    pub r8_per_lb: f64,
    pub r9_ft_lb: f64,
    pub a0_rad: f64,
    pub delta0: f64,
    pub delta2_per_lb2: f64,
    pub g1: f64,
    pub diameter_ft: f64,
    pub hover_guard_ft_s: f64,
    pub l_h_ft: f64,
    pub x_cg_ft: f64,
    pub h_force_k_lm2: f64,
    pub torque_rate_terms: f64,
    /// Ω, for the power output only.
    pub omega_rad_s: f64,
}

/// What the main rotor sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MainRotorInput {
    pub u_ft_s: f64,
    pub v_ft_s: f64,
    pub w_ft_s: f64,
    pub p_rad_s: f64,
    pub q_rad_s: f64,
    /// Lagged collective θ0 (state).
    pub theta0_rad: f64,
    /// Lagged lateral control-axis tilt A1S (state).
    pub a1s_rad: f64,
    /// Lagged longitudinal control-axis tilt B1S (state).
    pub b1s_rad: f64,
    /// Ground-effect factor K_G, eq. 10a.
    pub k_g: f64,
    /// Starting value for the inflow root (the previous λ; NaN when there is none).
    pub lambda_hint: f64,
    /// The `flapping` extension's tip-path-plane tilt in control axes (states
    /// a1f, b1f): the flapping the forces take, instead of eqs. 6-7's.
    pub flapping_state_rad: Option<[f64; 2]>,
    /// The `inflow` extension's induced inflow ratio (state λ_i): the inflow
    /// the forces take is −R7·w_C + λ_i, instead of eq. 10's root.
    pub induced_inflow_state: Option<f64>,
}

/// The main rotor's state of work at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MainRotorOutput {
    /// Hub wind in control axes, eqs. 11-13 (relative wind; + down through the disc for w).
    pub u_c_ft_s: f64,
    pub v_c_ft_s: f64,
    pub w_c_ft_s: f64,
    /// In-plane hub wind V_C.
    pub v_inplane_ft_s: f64,
    /// Wind direction cosines (u_C/V_C, v_C/V_C), with the hover guard.
    pub wind_cos: f64,
    pub wind_sin: f64,
    /// Body rates in wind-control axes, eqs. 35-36.
    pub p_c_rad_s: f64,
    pub q_c_rad_s: f64,
    /// Advance ratio, eq. 8.
    pub mu: f64,
    /// Inflow ratio, eq. 10.
    pub lambda: f64,
    /// Thrust along the control axis (up), eq. 1.
    pub thrust_lb: f64,
    /// In-plane force along the downwind direction, eq. 2.
    pub h_force_lb: f64,
    /// In-plane force toward the advancing side, eq. 3.
    pub y_force_lb: f64,
    /// Shaft torque the engine supplies, eq. 4.
    pub torque_ft_lb: f64,
    /// Longitudinal and lateral flapping relative to the control axis, eqs. 6-7.
    pub a1_rad: f64,
    pub b1_rad: f64,
    /// The quasi-static flapping of eqs. 6-7 (with the inflow the forces
    /// take) as a tilt in control axes, what the `flapping` lag follows.
    pub flapping_quasi_static_rad: [f64; 2],
    /// The induced part of eq. 10's root, λ + R7·w_C: what the `inflow` lag
    /// follows.
    pub induced_inflow_quasi_static: f64,
    /// Mean blade drag coefficient, eq. 9.
    pub delta: f64,
    /// Ground-effect factor used.
    pub k_g: f64,
    /// Force and moment about the c.g., body axes, eqs. 17-22.
    pub loads: Loads,
}

impl MainRotor {
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        Ok(Self {
            r1_lb: c.scalar("main_rotor.constants.R1")?,
            r2_s: c.scalar("main_rotor.constants.R2")?,
            r3: c.scalar("main_rotor.constants.R3")?,
            r4_s: c.scalar("main_rotor.constants.R4")?,
            r5: c.scalar("main_rotor.constants.R5")?,
            r6_s: c.scalar("main_rotor.constants.R6")?,
            r7_s_ft: c.scalar("main_rotor.constants.R7")?,
            r8_per_lb: c.scalar("main_rotor.constants.R8")?,
            r9_ft_lb: c.scalar("main_rotor.constants.R9")?,
            a0_rad: c.scalar("main_rotor.a0")?,
            delta0: c.scalar("main_rotor.drag.delta0")?,
            delta2_per_lb2: c.scalar("main_rotor.drag.delta2")?,
            g1: c.scalar("inflow.G1")?,
            diameter_ft: c.scalar("inflow.diameter")?,
            hover_guard_ft_s: c.scalar("inflow.hover_speed_guard")?,
            l_h_ft: c.scalar("geometry.l_H")?,
            x_cg_ft: c.scalar("geometry.x_cg")?,
            h_force_k_lm2: c.scalar("main_rotor.h_force_k_lm2")?,
            torque_rate_terms: c.scalar("main_rotor.torque_rate_terms")?,
            omega_rad_s: c.scalar("main_rotor.omega")?,
        })
    }

    /// Ground-effect factor, TM-73254 eq. 10a: K_G = 1 − exp(−z/(D·G1)), with z the
    /// hub height above the ground plane; `None` is out of ground effect (K_G = 1).
    #[inline]
    pub fn ground_effect(&self, hub_height_ft: Option<f64>) -> f64 {
        match hub_height_ft {
            None => 1.0,
            Some(z) => 1.0 - (-(z.max(0.0)) / (self.diameter_ft * self.g1)).exp(), // eq. 10a
        }
    }

    /// The rotor's loads and state of work.
    #[inline]
    pub fn evaluate(&self, inp: &MainRotorInput) -> Result<MainRotorOutput, ModelError> {
        let MainRotorInput {
            u_ft_s: u,
            v_ft_s: v,
            w_ft_s: w,
            p_rad_s: p,
            q_rad_s: q,
            theta0_rad: theta0,
            a1s_rad: a1s,
            b1s_rad: b1s,
            k_g,
            lambda_hint,
            flapping_state_rad,
            induced_inflow_state,
        } = *inp;
        let l_h = self.l_h_ft;

        // Relative wind at the hub, control axes.
        let u_c = -u - w * b1s + q * l_h; // eq. 11
        let v_c = -v - w * a1s - p * l_h; // eq. 12
        let w_c = -w + b1s * (u - q * l_h) + a1s * (v + p * l_h); // eq. 13
        let v_inplane = (u_c * u_c + v_c * v_c).sqrt();
        // Hover guard (A14): the rotor is isotropic at mu = 0, any consistent direction does.
        let (cx, cy) = if v_inplane < self.hover_guard_ft_s { (-1.0, 0.0) } else { (u_c / v_inplane, v_c / v_inplane) };
        let mu = self.r7_s_ft * v_inplane; // eq. 8
        let p_c = -(p * cx + q * cy); // eq. 35
        let q_c = p * cy - q * cx; // eq. 36

        // Thrust and inflow together, eqs. 1 and 10.
        let mu2 = mu * mu;
        let a_term = theta0 * (1.0 / 3.0 + 0.5 * mu2) + self.r2_s * mu * p_c;
        let inflow = InflowProblem {
            r1_lb: self.r1_lb,
            r7_s_ft: self.r7_s_ft,
            r8_per_lb: self.r8_per_lb,
            k_g,
            mu,
            w_c_ft_s: w_c,
            a: a_term,
            theta0_rad: theta0,
        };
        let lambda_root = inflow.solve(lambda_hint)?;
        let induced_qs = lambda_root + self.r7_s_ft * w_c;
        // The `inflow` extension: the induced part through its lag (the hub's own
        // motion through the disc, −R7·w_C, stays instantaneous).
        let lambda = match induced_inflow_state {
            Some(li) => -self.r7_s_ft * w_c + li,
            None => lambda_root,
        };
        let thrust = self.r1_lb * (a_term + 0.5 * lambda); // eq. 1

        // Flapping relative to the control axis, eqs. 5-7.
        let a0 = self.a0_rad;
        let (r4, r6) = (self.r4_s, self.r6_s);
        let a1 = (mu * (8.0 * theta0 / 3.0 + 2.0 * lambda) + r4 * p_c - r6 * q_c) / (1.0 - 0.5 * mu2); // eq. 6
        let b1 = ((4.0 / 3.0) * mu * a0 - r4 * q_c - r6 * p_c) / (1.0 + 0.5 * mu2); // eq. 7
        // As a tilt in control axes, taken from the wind axes as the forces are
        // (eqs. 14-15: a1 along the wind, b1 as the Y force; the map is its own
        // inverse), and the `flapping` extension's lagged tilt taken back.  (A
        // proper rotation instead would turn the state with twice the wind's
        // direction: a hover with yaw then flew spurious flapping.)
        let flap_qs = [a1 * cx + b1 * cy, a1 * cy - b1 * cx];
        let (a1, b1) = match flapping_state_rad {
            Some([fx, fy]) => (fx * cx + fy * cy, fx * cy - fy * cx),
            None => (a1, b1),
        };

        let delta = self.delta0 + self.delta2_per_lb2 * thrust * thrust; // eq. 9

        // In-plane forces, eqs. 2-3 (A3 grouping; S1 multiplier on the 3.33-mu term).
        let h_force = self.r1_lb
            * (self.r3 * delta * mu + a1 * (theta0 / 3.0 + 0.75 * lambda * (1.0 - 3.0 * mu2 / 8.0) + 0.25 * mu * a1)
                - 0.5 * mu * lambda * theta0 * (1.0 - 2.0 * mu / (3.0 * std::f64::consts::PI))
                - 0.25 * lambda * lambda * mu
                - self.h_force_k_lm2 * 0.375 * lambda * mu2 * (1.0 + 3.33 * mu)
                - a0 * (b1 / 6.0 - 0.25 * mu * a0)
                - r4 * q_c * (a0 / 6.0 + mu * b1 / 16.0)
                - r4 * p_c * (theta0 / 6.0 + 0.5 * lambda + mu * a1 / 16.0)); // eq. 2
        let y_force = self.r1_lb
            * (a0 * (a1 * (1.0 / 6.0 - mu2) - 1.5 * mu * (lambda + 0.5 * theta0))
                + b1 * ((theta0 / 3.0) * (1.0 + 1.5 * mu2) + 0.75 * lambda + 0.25 * mu * a1)
                + r4 * q_c * (theta0 / 6.0 + 0.5 * lambda + 7.0 * mu * a1 / 16.0)
                - r4 * p_c * (a0 / 6.0 - 5.0 * mu * b1 / 16.0)); // eq. 3

        // Shaft torque, eq. 4 (Gessow & Myers eq. 44), optionally with the S2 rate terms.
        let mut torque = self.r9_ft_lb
            * (self.r5 * delta * (1.0 + mu2)
                - lambda * theta0 / 3.0
                - 0.5 * lambda * lambda
                - (a1 * a1 + b1 * b1) / 8.0
                - 0.5 * mu2 * (0.5 * a0 * a0 + 3.0 * a1 * a1 / 8.0 + b1 * b1 / 8.0)
                - 0.5 * mu * lambda * a1
                + mu * a0 * b1 / 3.0); // eq. 4
        if self.torque_rate_terms != 0.0 {
            let pb = r4 * p_c;
            let qb = r4 * q_c;
            torque += self.torque_rate_terms
                * self.r9_ft_lb
                * (pb * (0.25 * a1 - mu * theta0 / 6.0) + qb * (mu * a0 / 3.0 - 0.25 * b1)
                    - (pb * pb + qb * qb) / 8.0
                    - (r6 / (8.0 * r4)) * (a1 * qb + b1 * pb)); // spec §18 S2
        }

        // Wind-control to control axes, eqs. 14-16.
        let x_c = h_force * cx + y_force * cy; // eq. 14
        let y_c = h_force * cy - y_force * cx; // eq. 15
        let z_c = -thrust; // eq. 16
        // Control to body axes (small angles), eqs. 17-19.
        let x_r = x_c - z_c * b1s; // eq. 17
        let y_r = y_c - z_c * a1s; // eq. 18
        let z_r = z_c + x_c * b1s + y_c * a1s; // eq. 19
        // Moments about the c.g., eqs. 20-22 (teetering rotor: no hub moment).
        let loads = Loads {
            x_lb: x_r,
            y_lb: y_r,
            z_lb: z_r,
            l_ft_lb: y_r * l_h,                       // eq. 20
            m_ft_lb: -x_r * l_h + z_r * self.x_cg_ft, // eq. 21
            n_ft_lb: torque - y_r * self.x_cg_ft,     // eq. 22
        };
        Ok(MainRotorOutput {
            u_c_ft_s: u_c,
            v_c_ft_s: v_c,
            w_c_ft_s: w_c,
            v_inplane_ft_s: v_inplane,
            wind_cos: cx,
            wind_sin: cy,
            p_c_rad_s: p_c,
            q_c_rad_s: q_c,
            mu,
            lambda,
            thrust_lb: thrust,
            h_force_lb: h_force,
            y_force_lb: y_force,
            torque_ft_lb: torque,
            a1_rad: a1,
            b1_rad: b1,
            flapping_quasi_static_rad: flap_qs,
            induced_inflow_quasi_static: induced_qs,
            delta,
            k_g,
            loads,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotor() -> MainRotor {
        MainRotor::from_coeffs(&Coefficients::baseline().unwrap()).unwrap()
    }

    fn hover_input(theta0: f64) -> MainRotorInput {
        MainRotorInput {
            u_ft_s: 0.0,
            v_ft_s: 0.0,
            w_ft_s: 0.0,
            p_rad_s: 0.0,
            q_rad_s: 0.0,
            theta0_rad: theta0,
            a1s_rad: 0.0,
            b1s_rad: 0.0,
            k_g: 1.0,
            lambda_hint: f64::NAN,
            flapping_state_rad: None,
            induced_inflow_state: None,
        }
    }

    #[test]
    fn hover_has_no_in_plane_force_and_no_flapping() {
        let out = rotor().evaluate(&hover_input(0.0963)).unwrap();
        assert!((out.lambda + 0.0322).abs() < 1e-4, "lambda {}", out.lambda);
        assert_eq!(out.mu, 0.0);
        assert!(out.a1_rad.abs() < 1e-15 && out.b1_rad.abs() < 1e-15);
        // The only in-plane force at hover is the coning term -a0*(b1/6 - mu a0/4) = 0.
        assert!(out.h_force_lb.abs() < 1e-9 && out.y_force_lb.abs() < 1e-9);
        assert!(out.thrust_lb > 5000.0 && out.torque_ft_lb > 0.0);
    }

    /// The `flapping` extension's state is a tilt in the control axes, which do
    /// not turn with the hub wind: in hover, the quasi-static tilt that body
    /// rates give is the same whatever way a light wind blows through the
    /// hub, and a state equal to it gives back eqs. 6-7's flapping.
    #[test]
    fn the_flapping_state_does_not_turn_with_the_wind() {
        let r = rotor();
        let at = |deg: f64, state: Option<[f64; 2]>| {
            let (s, c) = deg.to_radians().sin_cos();
            r.evaluate(&MainRotorInput {
                u_ft_s: 0.01 * c,
                v_ft_s: 0.01 * s,
                p_rad_s: 0.1,
                q_rad_s: -0.05,
                flapping_state_rad: state,
                ..hover_input(0.0963)
            })
            .unwrap()
        };
        let reference = at(0.0, None).flapping_quasi_static_rad;
        assert!(reference[0].abs() > 1e-3 && reference[1].abs() > 1e-3, "{reference:?}");
        for deg in [37.0, 90.0, 200.0, 300.0] {
            let e = at(deg, None);
            for k in 0..2 {
                assert!(
                    (e.flapping_quasi_static_rad[k] - reference[k]).abs() < 2e-5,
                    "{deg}°: {:?} vs {reference:?}",
                    e.flapping_quasi_static_rad
                );
            }
            let lagged = at(deg, Some(e.flapping_quasi_static_rad));
            assert!((lagged.a1_rad - e.a1_rad).abs() < 1e-14 && (lagged.b1_rad - e.b1_rad).abs() < 1e-14);
            assert!((lagged.loads.l_ft_lb - e.loads.l_ft_lb).abs() < 1e-9 * e.loads.l_ft_lb.abs().max(1.0));
            assert!((lagged.loads.m_ft_lb - e.loads.m_ft_lb).abs() < 1e-9 * e.loads.m_ft_lb.abs().max(1.0));
        }
    }

    #[test]
    fn hover_response_is_isotropic() {
        // At mu = 0 the body-axis result must not depend on the guard direction:
        // a pitch rate gives the same magnitude of moment as a roll rate.
        let r = rotor();
        let still = r.evaluate(&hover_input(0.0963)).unwrap();
        let pitch = r.evaluate(&MainRotorInput { q_rad_s: 0.1, ..hover_input(0.0963) }).unwrap();
        let roll = r.evaluate(&MainRotorInput { p_rad_s: 0.1, ..hover_input(0.0963) }).unwrap();
        assert!(pitch.loads.m_ft_lb < still.loads.m_ft_lb, "pitch damping: {}", pitch.loads.m_ft_lb);
        assert!(roll.loads.l_ft_lb < still.loads.l_ft_lb, "roll damping: {}", roll.loads.l_ft_lb);
        // Forces in the plane rotate with the rate direction.
        assert!((pitch.loads.x_lb.hypot(pitch.loads.y_lb) - roll.loads.x_lb.hypot(roll.loads.y_lb)).abs() < 1e-9);
    }

    #[test]
    fn thrust_tilt_gives_forward_force_and_nose_down_moment() {
        let r = rotor();
        let out = r.evaluate(&MainRotorInput { b1s_rad: 0.05, ..hover_input(0.0963) }).unwrap();
        assert!(out.loads.x_lb > 0.0);
        let level = r.evaluate(&hover_input(0.0963)).unwrap();
        assert!(out.loads.m_ft_lb < level.loads.m_ft_lb);
    }

    #[test]
    fn ground_effect_limits() {
        let r = rotor();
        assert_eq!(r.ground_effect(None), 1.0);
        assert_eq!(r.ground_effect(Some(0.0)), 0.0);
        let k = r.ground_effect(Some(r.diameter_ft * r.g1));
        assert!((k - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
    }
}
