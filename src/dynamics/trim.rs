//! Trim: the controls and attitudes at which the model flies steadily (spec §13.3).
//!
//! Unknowns: the four controls, roll φ and pitch θ, and (in forward flight) the
//! heading relative to the flight path, which sets the sideslip.  Residuals: the six
//! body-axis accelerations u̇, v̇, ẇ, ṗ, q̇, ṙ and, in forward flight, the sideslip
//! constraint v_B = V·sin β.  Body rates are zero; every lag and bar state sits at
//! its steady value from the model ([`Uh1h::steady_lags`]: A1S = A1C, B1S = B1C,
//! A1CB = B1CB = 0, θ0 = C5·δc, θTR = C6·δp + C7), so their derivatives are zero
//! by construction.
//!
//! The square system is solved by a damped Newton iteration with a central-difference
//! Jacobian from δc = 4 in and everything else 0.  A trim whose control lies beyond
//! its travel is an error naming the control.

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use crate::model::{Environment, Evaluation, ModelError, Uh1h};
use crate::state::{Axis, Controls, State};
pub use crate::system::TrimRequest;
use crate::system::trim_request::FORWARD_FLIGHT_FT_S;

/// Residual below which a trim has converged (ft/s² and rad/s²).
pub const TRIM_TOLERANCE: f64 = 1e-10;
const MAX_ITERATIONS: usize = 60;

/// Errors of the trim.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TrimError {
    #[error("cannot trim {condition}: {control} would be {value_in:.2} in, beyond its stop at {limit_in:.2} in")]
    ControlAtStop { condition: String, control: &'static str, value_in: f64, limit_in: f64 },
    #[error(
        "cannot trim {condition}: no convergence after {iterations} iterations (largest residual {residual:.3e} in {name})"
    )]
    NoConvergence { condition: String, iterations: usize, residual: f64, name: &'static str },
    #[error("cannot trim {condition}: {message}")]
    Invalid { condition: String, message: String },
    #[error("cannot trim {condition}: the model failed")]
    Model {
        condition: String,
        #[source]
        source: ModelError,
    },
}

/// The environment a trim at `req` is computed in: the ground plane where it
/// asks for a hub height.
pub fn environment(req: &TrimRequest) -> Environment {
    Environment { ground_altitude_ft: req.hub_height_ft.map(|_| 0.0), ..Environment::default() }
}

/// A converged trim.
#[derive(Debug, Clone, PartialEq)]
pub struct TrimResult {
    pub request: TrimRequest,
    pub controls: Controls,
    /// The full 18-state trim point.
    pub state: State,
    /// The model's evaluation at the trim point.
    pub evaluation: Evaluation,
    /// Largest |residual| of the six accelerations (and the sideslip constraint).
    pub max_residual: f64,
    pub iterations: usize,
    pub environment: Environment,
}

const RESIDUAL_NAMES: [&str; 7] = ["u-dot", "v-dot", "w-dot", "p-dot", "q-dot", "r-dot", "sideslip"];

struct TrimProblem<'a> {
    model: &'a Uh1h,
    req: TrimRequest,
    env: Environment,
    forward: bool,
}

impl TrimProblem<'_> {
    fn n(&self) -> usize {
        if self.forward { 7 } else { 6 }
    }

    /// The trim point of a vector of unknowns [δc, δe, δa, δp, φ, θ, (ψ − track)].
    fn state(&self, z: &[f64]) -> (State, Controls) {
        let m = self.model;
        let controls = Controls::from_array([z[0], z[1], z[2], z[3]]);
        let (phi, theta) = (z[4], z[5]);
        let psi = self.req.track_rad + if self.forward { z[6] } else { 0.0 };
        let vc = self.req.climb_rate_ft_s;
        let vh = (self.req.airspeed_ft_s.powi(2) - vc * vc).max(0.0).sqrt();
        // Air-relative velocity in NED along the flight path, then into body axes.
        let v_ned = [vh * self.req.track_rad.cos(), vh * self.req.track_rad.sin(), -vc];
        let (sf, cf) = phi.sin_cos();
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = psi.sin_cos();
        // Body from NED (3-2-1).
        let u = ct * cp * v_ned[0] + ct * sp * v_ned[1] - st * v_ned[2];
        let v = (sf * st * cp - cf * sp) * v_ned[0] + (sf * st * sp + cf * cp) * v_ned[1] + sf * ct * v_ned[2];
        let w = (cf * st * cp + sf * sp) * v_ned[0] + (cf * st * sp - sf * cp) * v_ned[1] + cf * ct * v_ned[2];
        let h = match self.req.hub_height_ft {
            Some(hub) => hub - m.main_rotor.l_h_ft * ct * cf,
            None => self.req.altitude_ft,
        };
        // Body rates are zero; every lag and bar state sits at its steady value.
        let lags = m.steady_lags(&controls, 0.0, 0.0);
        let state = State {
            u_ft_s: u,
            v_ft_s: v,
            w_ft_s: w,
            p_rad_s: 0.0,
            q_rad_s: 0.0,
            r_rad_s: 0.0,
            phi_rad: phi,
            theta_rad: theta,
            psi_rad: psi,
            x_north_ft: 0.0,
            y_east_ft: 0.0,
            h_ft: h,
            a1s_rad: lags.a1s_rad,
            b1s_rad: lags.b1s_rad,
            a1cb_rad: lags.a1cb_rad,
            b1cb_rad: lags.b1cb_rad,
            theta0_rad: lags.theta0_rad,
            theta_tr_rad: lags.theta_tr_rad,
            // (settled by the residual, see `Uh1h::settle_rotor`)
            a1f_rad: 0.0,
            b1f_rad: 0.0,
            lambda_i: 0.0,
        };
        (state, controls)
    }

    fn residual(&self, z: &[f64], hint: f64) -> Result<(DVector<f64>, Evaluation), ModelError> {
        let (x, u) = self.state(z);
        let x = self.model.settle_rotor(&x, &u, &self.env, hint)?;
        let e = self.model.evaluate(&x, &u, &self.env, hint)?;
        let d = &e.xdot;
        let mut r = DVector::zeros(self.n());
        for (i, v) in [d.u_ft_s, d.v_ft_s, d.w_ft_s, d.p_rad_s, d.q_rad_s, d.r_rad_s].into_iter().enumerate() {
            r[i] = v;
        }
        if self.forward {
            r[6] = (x.v_ft_s - self.req.airspeed_ft_s * self.req.sideslip_rad.sin()) / self.req.airspeed_ft_s.max(1.0);
        }
        Ok((r, e))
    }
}

/// Trim the model at a condition.
pub fn trim(model: &Uh1h, req: &TrimRequest) -> Result<TrimResult, TrimError> {
    let condition = req.describe();
    let invalid = |message: String| TrimError::Invalid { condition: condition.clone(), message };
    if !(req.airspeed_ft_s >= 0.0 && req.airspeed_ft_s.is_finite()) {
        return Err(invalid(format!("airspeed {} ft/s must be non-negative", req.airspeed_ft_s)));
    }
    if !req.climb_rate_ft_s.is_finite() || !req.sideslip_rad.is_finite() || !req.altitude_ft.is_finite() {
        return Err(invalid("climb rate, sideslip and altitude must be finite".into()));
    }
    let forward = req.airspeed_ft_s >= FORWARD_FLIGHT_FT_S;
    if forward && req.climb_rate_ft_s.abs() > req.airspeed_ft_s {
        return Err(invalid(format!(
            "climb rate {:.1} ft/s exceeds the airspeed {:.1} ft/s",
            req.climb_rate_ft_s, req.airspeed_ft_s
        )));
    }
    if !forward && req.sideslip_rad != 0.0 {
        return Err(invalid("sideslip needs forward flight".into()));
    }
    if let Some(h) = req.hub_height_ft
        && !(h > 0.0 && h.is_finite())
    {
        return Err(invalid(format!("hub height {h} ft must be positive")));
    }
    let p = TrimProblem { model, req: *req, env: environment(req), forward };
    let model_err = |source| TrimError::Model { condition: condition.clone(), source };

    let n = p.n();
    let mut z = vec![0.0; n];
    z[0] = 4.0;
    let mut hint = f64::NAN;
    let (mut r, mut e) = p.residual(&z, hint).map_err(model_err)?;
    hint = e.main_rotor.lambda;
    let steps = [1e-6, 1e-6, 1e-6, 1e-6, 1e-7, 1e-7, 1e-7];
    let mut iterations = 0;
    while r.amax() > TRIM_TOLERANCE {
        if iterations == MAX_ITERATIONS {
            let (i, worst) =
                r.iter().enumerate().fold((0, 0.0f64), |acc, (i, v)| if v.abs() > acc.1 { (i, v.abs()) } else { acc });
            return Err(TrimError::NoConvergence { condition, iterations, residual: worst, name: RESIDUAL_NAMES[i] });
        }
        iterations += 1;
        let mut jac = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut zp = z.clone();
            let mut zm = z.clone();
            zp[j] += steps[j];
            zm[j] -= steps[j];
            let (rp, _) = p.residual(&zp, hint).map_err(model_err)?;
            let (rm, _) = p.residual(&zm, hint).map_err(model_err)?;
            jac.set_column(j, &((rp - rm) / (2.0 * steps[j])));
        }
        let dz = jac.lu().solve(&(-&r)).ok_or_else(|| invalid("singular trim Jacobian".into()))?;
        // Damped step: halve until the residual norm decreases.
        let norm0 = r.norm();
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let trial: Vec<f64> = z.iter().zip(dz.iter()).map(|(a, b)| a + alpha * b).collect();
            if let Ok((rt, et)) = p.residual(&trial, hint)
                && rt.norm() < norm0
            {
                z = trial;
                r = rt;
                e = et;
                hint = e.main_rotor.lambda;
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            let (i, worst) =
                r.iter().enumerate().fold((0, 0.0f64), |acc, (i, v)| if v.abs() > acc.1 { (i, v.abs()) } else { acc });
            return Err(TrimError::NoConvergence { condition, iterations, residual: worst, name: RESIDUAL_NAMES[i] });
        }
    }
    let (state, controls) = p.state(&z);
    let state = model
        .settle_rotor(&state, &controls, &p.env, hint)
        .map_err(|source| TrimError::Model { condition: condition.clone(), source })?;
    for axis in Axis::ALL {
        let (lo, hi) = model.travel.range(axis);
        let v = controls.get(axis);
        if v < lo || v > hi {
            return Err(TrimError::ControlAtStop {
                condition,
                control: axis.channel(),
                value_in: v,
                limit_in: if v < lo { lo } else { hi },
            });
        }
    }
    Ok(TrimResult {
        request: *req,
        controls,
        state,
        evaluation: e,
        max_residual: r.amax(),
        iterations,
        environment: p.env,
    })
}
