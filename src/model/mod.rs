//! The TM-73254 UH-1H force-and-moment model: one component per file, composed in
//! the evaluation order of spec §13.2.
//!
//! Each component is a struct of coefficients (units in the field names) with a
//! pure function from explicit inputs to a [`Loads`] about the c.g.  Every lag and
//! bar state lives in [`State`]; the components hold no time-stepping state.  The
//! only value carried from one evaluation to the next is the inflow root's starting
//! point (`lambda_hint`), which changes nothing but the speed of the root finder
//! (and, in vortex-ring states, which of several momentum roots is kept).

/// Version of the model's equations as implemented here.  Every accepted
/// coefficient set records the version it was accepted with, and `uh1h-fit check`
/// reports a set accepted under another version as such (its responses may move
/// by design) instead of as a metric failure.  Bump it when a change to the model
/// is meant to change responses (a different reading of an ambiguity, a fixed
/// equation); leave it when a change should keep them (speed, structure): that is
/// what the check then verifies.
pub const MODEL_VERSION: &str = "tm73254-1";

pub mod atmosphere;
pub mod control_system;
pub mod fin;
pub mod flapping;
pub mod fuselage;
pub mod inflow;
pub mod main_rotor;
pub mod rigid_body;
pub mod rotor_lags;
pub mod stabilizer;
pub mod stabilizer_bar;
pub mod tail_rotor;

use std::ops::Add;

use thiserror::Error;

use crate::coeffs::{CoeffError, Coefficients};
use crate::state::{Controls, LagState, State, StateDot};

pub use control_system::{ControlSystem, LagCommand};
pub use fin::Fin;
pub use flapping::ShaftFlapping;
pub use fuselage::Fuselage;
pub use inflow::InflowError;
pub use main_rotor::{MainRotor, MainRotorInput, MainRotorOutput};
pub use rigid_body::{EulerTrig, RigidBody, RigidBodyRates};
pub use rotor_lags::RotorLags;
pub use stabilizer::Stabilizer;
pub use stabilizer_bar::StabilizerBar;
pub use tail_rotor::{TailRotor, TailRotorOutput};

/// Errors of building or evaluating the model.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ModelError {
    #[error(transparent)]
    Coefficient(Box<CoeffError>),
    #[error(transparent)]
    Inflow(#[from] InflowError),
    #[error("non-finite model state: {what}")]
    NonFinite { what: String },
}

impl From<CoeffError> for ModelError {
    fn from(e: CoeffError) -> Self {
        ModelError::Coefficient(Box::new(e))
    }
}

/// A force and moment about the c.g. in body axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Loads {
    pub x_lb: f64,
    pub y_lb: f64,
    pub z_lb: f64,
    /// Rolling moment, + right wing down.
    pub l_ft_lb: f64,
    /// Pitching moment, + nose up.
    pub m_ft_lb: f64,
    /// Yawing moment, + nose right.
    pub n_ft_lb: f64,
}

impl Add for Loads {
    type Output = Loads;
    #[inline]
    fn add(self, o: Loads) -> Loads {
        Loads {
            x_lb: self.x_lb + o.x_lb,
            y_lb: self.y_lb + o.y_lb,
            z_lb: self.z_lb + o.z_lb,
            l_ft_lb: self.l_ft_lb + o.l_ft_lb,
            m_ft_lb: self.m_ft_lb + o.m_ft_lb,
            n_ft_lb: self.n_ft_lb + o.n_ft_lb,
        }
    }
}

/// Below this speed the |u| factors of the report's airframe and tail-rotor terms
/// (eqs. 37, 42-46) and the sgn(u) of eq. 42 are rounded off, ft/s.
///
/// At u = 0, |u| has a corner and sgn(u) a step; hover sits exactly there, so a
/// simulation drifting through u = 0 is not differentiable in its inputs and
/// initial state, and the finite-difference sensitivities of a fit go wrong.  With
/// [`smooth_abs`] and [`smooth_sgn`] the terms are unchanged to 5e-7 (relative)
/// at 60 kt and to 0.5 % above 1 ft/s, and exactly zero at u = 0 as the corner terms are.
pub const LOW_SPEED_SMOOTHING_FT_S: f64 = 0.1;

/// |x| with its corner at 0 rounded off over `width`: x²/sqrt(x² + width²).
#[inline]
pub fn smooth_abs(x: f64) -> f64 {
    let w = LOW_SPEED_SMOOTHING_FT_S;
    x * x / (x * x + w * w).sqrt()
}

/// sgn(x) with its step at 0 rounded off over `width`: x/sqrt(x² + width²).
#[inline]
pub fn smooth_sgn(x: f64) -> f64 {
    let w = LOW_SPEED_SMOOTHING_FT_S;
    x / (x * x + w * w).sqrt()
}

/// The angle-of-attack band of a tail surface (eqs. 49-53, 56-60): with the normal
/// flow component `normal` and the axial one `axial`, the angle atan2(normal, axial)
/// mapped into [−a, 360° − a) lies in the linear band (|α| ≤ a or 180° − a ≤ α ≤
/// 180° + a), the positive stalled band (a < α < 180° − a) or the negative one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AngleBand {
    Linear,
    StalledPositive,
    StalledNegative,
}

/// Departure from the spec (not one of its ambiguities A1-A16): in the rearward
/// linear band (160°-200°) the fin's eq. 50 and the stabilizer's eq. 57 use |u|.
/// The spec (§8) keeps k·v·u there, saying "u_F < 0 reverses the sign correctly";
/// it does reverse the lift against the cross flow, so the normal force jumps from
/// one sign to the other at 160° and 200°, where the stalled plateaus ±k2·u² take
/// over.  With |u| the force follows the cross flow in reverse flow as in forward
/// flow and is continuous at every band edge; it is identical for u ≥ 0, so the
/// §14 check values (hover, 60 kt) do not move.  Only rearward flight sees it.
pub const REAR_FLOW_MIRRORED: bool = true;

impl AngleBand {
    /// The axial flow the linear band multiplies (see [`REAR_FLOW_MIRRORED`]).
    #[inline]
    pub fn linear_axial(axial: f64) -> f64 {
        if REAR_FLOW_MIRRORED { axial.abs() } else { axial }
    }

    /// Classify without trigonometry: |normal| ≤ |axial|·tan a is the linear band.
    #[inline]
    pub fn classify(normal: f64, axial: f64, tan_band: f64) -> AngleBand {
        if normal.abs() <= axial.abs() * tan_band {
            AngleBand::Linear
        } else if normal > 0.0 {
            AngleBand::StalledPositive
        } else {
            AngleBand::StalledNegative
        }
    }
}

/// Where the helicopter flies: the ground plane for the ground effect (eq. 10a),
/// and the wind.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// Altitude of the ground plane on the state's altitude scale; `None` is out of
    /// ground effect (K_G = 1).
    pub ground_altitude_ft: Option<f64>,
    /// The air's velocity over the ground, in body axes (a gust; zero in still
    /// air), ft/s.  Every component that sees the air (main and tail rotor,
    /// fuselage, fin, stabilizer) takes the velocity relative to the air, u − u_g;
    /// the rigid body's equations take the inertial velocity.  Gust rates are not
    /// modelled (the body rates each component sees are the inertial ones).
    pub gust_body_ft_s: [f64; 3],
    /// Where the accelerometers are, as an instrumentation sheet gives it:
    /// station, butt line (right positive) and waterline, in; `None` at the c.g.
    pub accelerometer_in: Option<[f64; 3]>,
}

/// Everything one evaluation of the model produces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Evaluation {
    /// State derivative.
    pub xdot: StateDot,
    /// Commanded cyclic at the control axis, eqs. 30-31.
    pub a1c_rad: f64,
    pub b1c_rad: f64,
    /// Stabilizer incidence from Table 1.
    pub stabilizer_incidence_rad: f64,
    pub main_rotor: MainRotorOutput,
    pub tail_rotor: TailRotorOutput,
    pub fuselage: Loads,
    pub fin: Loads,
    pub stabilizer: Loads,
    /// Totals, eqs. 61-66 (aerodynamic and rotor loads; gravity is not included).
    pub total: Loads,
    /// Specific force at the c.g., body axes, ft/s².
    pub specific_force_ft_s2: [f64; 3],
    /// Specific force where the accelerometers are ([`Environment::accelerometer_in`]),
    /// body axes: what they read, f_cg + ω̇ × r + ω × (ω × r), ft/s².
    pub accelerometer_ft_s2: [f64; 3],
    /// The velocity relative to the air, body axes (the inertial one less the
    /// gust), ft/s: what an air-data boom reads.
    pub air_velocity_ft_s: [f64; 3],
}

/// The complete UH-1H model, built from a coefficient set.
#[derive(Debug, Clone, PartialEq)]
pub struct Uh1h {
    pub control_system: ControlSystem,
    pub stabilizer_bar: StabilizerBar,
    pub main_rotor: MainRotor,
    pub tail_rotor: TailRotor,
    pub fuselage: Fuselage,
    pub fin: Fin,
    pub stabilizer: Stabilizer,
    pub rigid_body: RigidBody,
    /// The `flapping` and `inflow` structure extensions (off: the report's).
    pub rotor_lags: RotorLags,
    /// The `delay` structure extension: an equivalent time delay on each
    /// control (collective, longitudinal, lateral, pedal), s; zero is the
    /// report's.  The flown controls are the pilot's this long before
    /// ([`crate::dynamics::sim`] applies it).
    pub input_delay_s: [f64; 4],
    /// Travel limits of the four controls (collective from 0), in.
    pub travel: ControlTravel,
    /// Teeter stop for the flapping monitor (eq. 73), rad.
    pub teeter_stop_rad: f64,
    /// Mast tilt relative to the waterline (body x is this much nose-down), rad.
    pub mast_tilt_rad: f64,
    /// The hub's station and waterline, in (the fuselage reference the c.g.
    /// is placed in: x_cg forward of the hub, ℓ_H below it).
    pub hub_station_in: f64,
    pub hub_waterline_in: f64,
}

/// The body-axis position (ft) of a point `d_station_in` aft of the c.g.,
/// `butt_line_in` right of it and `d_waterline_in` above it, the body x axis
/// `tilt_rad` nose-down of the waterline: x forward, y right, z down.
pub fn body_position_ft(d_station_in: f64, butt_line_in: f64, d_waterline_in: f64, tilt_rad: f64) -> [f64; 3] {
    let (x_r, y, z_r) = (-d_station_in / 12.0, butt_line_in / 12.0, -d_waterline_in / 12.0);
    let (s, c) = tilt_rad.sin_cos();
    [x_r * c + z_r * s, y, -x_r * s + z_r * c]
}

/// Travel of the pilot's controls, from the coefficient set's full throws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlTravel {
    pub collective_max_in: f64,
    pub long_half_in: f64,
    pub lat_half_in: f64,
    pub pedal_half_in: f64,
}

impl ControlTravel {
    /// (min, max) of one control.
    pub fn range(&self, axis: crate::state::Axis) -> (f64, f64) {
        use crate::state::Axis;
        match axis {
            Axis::Collective => (0.0, self.collective_max_in),
            Axis::Longitudinal => (-self.long_half_in, self.long_half_in),
            Axis::Lateral => (-self.lat_half_in, self.lat_half_in),
            Axis::Pedal => (-self.pedal_half_in, self.pedal_half_in),
        }
    }

    /// The controls held at their stops: a pilot (or a simulated one) cannot
    /// move a control past its travel.
    pub fn at_stops(&self, c: Controls) -> Controls {
        let mut out = c;
        for axis in crate::state::Axis::ALL {
            let (lo, hi) = self.range(axis);
            out.set(axis, c.get(axis).clamp(lo, hi));
        }
        out
    }
}

/// Constants that scale with density (spec §13.4), with the power of σ = ρ/ρ0.
const DENSITY_SCALED: [(&str, f64); 21] = [
    ("main_rotor.constants.R1", 1.0),
    ("main_rotor.constants.R8", -1.0),
    ("main_rotor.constants.R9", 1.0),
    ("main_rotor.drag.delta2", -2.0),
    ("tail_rotor.T2", 0.5),
    ("tail_rotor.T3", 1.0),
    ("tail_rotor.T4", 1.0),
    ("tail_rotor.T5", 1.0),
    ("fuselage.D1", 1.0),
    ("fuselage.D2", 1.0),
    ("fuselage.D3", 1.0),
    ("fuselage.L1", 1.0),
    ("fuselage.Y1", 1.0),
    ("fuselage.M1", 1.0),
    ("fuselage.N1", 1.0),
    ("fin.F1", 1.0),
    ("fin.k1", 1.0),
    ("fin.k2", 1.0),
    ("stabilizer.H1", 1.0),
    ("stabilizer.H2", 1.0),
    ("stabilizer.H4", 1.0),
];

impl Uh1h {
    /// Build the model at the density the constants were tabulated for (sea level).
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        // A scheduled set is taken at a flight condition first.
        let c = c.unscheduled()?;
        Ok(Self {
            control_system: ControlSystem::from_coeffs(c)?,
            stabilizer_bar: StabilizerBar::from_coeffs(c)?,
            main_rotor: MainRotor::from_coeffs(c)?,
            tail_rotor: TailRotor::from_coeffs(c)?,
            fuselage: Fuselage::from_coeffs(c)?,
            fin: Fin::from_coeffs(c)?,
            stabilizer: Stabilizer::from_coeffs(c)?,
            rigid_body: RigidBody::from_coeffs(c)?,
            rotor_lags: RotorLags::from_coeffs(c)?,
            input_delay_s: c.structure().delay_s.unwrap_or([0.0; 4]),
            travel: ControlTravel {
                collective_max_in: c.scalar("controls.collective_travel")?,
                long_half_in: 0.5 * c.scalar("controls.long_stick_travel")?,
                lat_half_in: 0.5 * c.scalar("controls.lat_stick_travel")?,
                pedal_half_in: 0.5 * c.scalar("controls.pedal_travel")?,
            },
            teeter_stop_rad: c.scalar("main_rotor.teeter_stop")?.to_radians(),
            mast_tilt_rad: c.scalar("geometry.mast_tilt")?.to_radians(),
            hub_station_in: c.scalar("geometry.hub_station")?,
            hub_waterline_in: c.scalar("geometry.hub_waterline")?,
        })
    }

    /// The c.g.'s station and waterline, in: x_cg forward of the hub and ℓ_H
    /// below it, so that a fit that estimates them moves the c.g. with them.
    pub fn cg_station_waterline_in(&self) -> (f64, f64) {
        (self.hub_station_in - 12.0 * self.main_rotor.x_cg_ft, self.hub_waterline_in - 12.0 * self.main_rotor.l_h_ft)
    }

    /// The body-axis position (ft, from the c.g.) of a point of the fuselage at
    /// station `station_in`, butt line `butt_line_in` (right positive) and
    /// waterline `waterline_in`.
    pub fn body_position_ft(&self, station_in: f64, butt_line_in: f64, waterline_in: f64) -> [f64; 3] {
        let (cg_sta, cg_wl) = self.cg_station_waterline_in();
        body_position_ft(station_in - cg_sta, butt_line_in, waterline_in - cg_wl, self.mast_tilt_rad)
    }

    /// Build the model of a (possibly scheduled) set at a flight condition of
    /// nominal airspeed `kt` and at a density altitude.
    pub fn at_condition(c: &Coefficients, kt: f64, density_altitude_ft: f64) -> Result<Self, ModelError> {
        Self::from_coeffs_at(&c.at_airspeed(kt)?, density_altitude_ft)
    }

    /// Build the model at a density altitude: every density-proportional constant of
    /// the set is rescaled by the standard-atmosphere density ratio (spec §13.4).
    pub fn from_coeffs_at(c: &Coefficients, density_altitude_ft: f64) -> Result<Self, ModelError> {
        if density_altitude_ft == 0.0 {
            return Self::from_coeffs(c);
        }
        let sigma = atmosphere::density_ratio(density_altitude_ft);
        let mut scaled = c.clone();
        for (name, power) in DENSITY_SCALED {
            let v = scaled.scalar(name)?;
            scaled.set_scalar(name, v * sigma.powf(power))?;
        }
        Self::from_coeffs(&scaled)
    }

    /// Hub height above the ground plane, or `None` out of ground effect.
    #[inline]
    fn hub_height_ft(&self, x: &State, trig: &EulerTrig, env: &Environment) -> Option<f64> {
        env.ground_altitude_ft.map(|ground| x.h_ft - ground + self.main_rotor.l_h_ft * trig.c_theta * trig.c_phi)
    }

    /// One evaluation of the model (spec §13.2), with every intermediate result.
    pub fn evaluate(
        &self,
        x: &State,
        u: &Controls,
        env: &Environment,
        lambda_hint: f64,
    ) -> Result<Evaluation, ModelError> {
        self.evaluate_inline(x, u, env, lambda_hint)
    }

    /// The state derivative and the inflow root only: the integrator's inner
    /// stages.  The same code as [`Uh1h::evaluate`], inlined so that the compiler
    /// drops what the derivative does not need.
    pub fn derivatives(
        &self,
        x: &State,
        u: &Controls,
        env: &Environment,
        lambda_hint: f64,
    ) -> Result<(StateDot, f64), ModelError> {
        let e = self.evaluate_inline(x, u, env, lambda_hint)?;
        Ok((e.xdot, e.main_rotor.lambda))
    }

    #[inline(always)]
    fn evaluate_inline(
        &self,
        x: &State,
        u: &Controls,
        env: &Environment,
        lambda_hint: f64,
    ) -> Result<Evaluation, ModelError> {
        let fcs = &self.control_system;
        let trig = EulerTrig::of(x);

        // 1. Linkages (23)-(24), Table 1 incidence, cyclic sums (30)-(31).
        let incidence = fcs.stabilizer_incidence_rad(u.long_cyclic_in);
        let lags = x.lags();
        let command = self.lag_command(&lags, u);
        // The velocity relative to the air (still air: the inertial one).
        let [ug, vg, wg] = env.gust_body_ft_s;
        let (u_air, v_air, w_air) = (x.u_ft_s - ug, x.v_ft_s - vg, x.w_ft_s - wg);

        // 2.-5. Main rotor: hub wind, inflow, flapping, forces, body loads.
        let k_g = self.main_rotor.ground_effect(self.hub_height_ft(x, &trig, env));
        let mr = self.main_rotor.evaluate(&MainRotorInput {
            u_ft_s: u_air,
            v_ft_s: v_air,
            w_ft_s: w_air,
            p_rad_s: x.p_rad_s,
            q_rad_s: x.q_rad_s,
            theta0_rad: x.theta0_rad,
            a1s_rad: x.a1s_rad,
            b1s_rad: x.b1s_rad,
            k_g,
            lambda_hint,
            flapping_state_rad: self.rotor_lags.flapping().then_some([x.a1f_rad, x.b1f_rad]),
            induced_inflow_state: self.rotor_lags.inflow().then_some(x.lambda_i),
        })?;

        // 6. Tail rotor, fuselage, fin, stabilizer.
        let tr = self.tail_rotor.evaluate(u_air, v_air, x.p_rad_s, x.r_rad_s, x.theta_tr_rad);
        let fus = self.fuselage.evaluate(u_air, v_air, w_air);
        let fin = self.fin.evaluate(u_air, v_air, x.r_rad_s);
        let stab = self.stabilizer.evaluate(u_air, w_air, x.q_rad_s, mr.lambda, mr.w_c_ft_s, incidence);

        // 7. Totals (61)-(66), equations of motion, lag and bar derivatives.
        let total = mr.loads + tr.loads + fus + fin + stab;
        let body = self.rigid_body.derivatives(x, &trig, &total);
        let lag = self.lag_rates(&lags, &command, x.p_rad_s, x.q_rad_s);
        let [da1f, db1f, dlambda_i] = self.rotor_lags.derivatives(
            [x.a1f_rad, x.b1f_rad],
            mr.flapping_quasi_static_rad,
            x.lambda_i,
            mr.induced_inflow_quasi_static,
        );
        let xdot = StateDot {
            u_ft_s: body.u_dot_ft_s2,
            v_ft_s: body.v_dot_ft_s2,
            w_ft_s: body.w_dot_ft_s2,
            p_rad_s: body.p_dot_rad_s2,
            q_rad_s: body.q_dot_rad_s2,
            r_rad_s: body.r_dot_rad_s2,
            phi_rad: body.phi_dot_rad_s,
            theta_rad: body.theta_dot_rad_s,
            psi_rad: body.psi_dot_rad_s,
            x_north_ft: body.north_ft_s,
            y_east_ft: body.east_ft_s,
            h_ft: body.climb_ft_s,
            a1s_rad: lag.a1s_rad,
            b1s_rad: lag.b1s_rad,
            a1cb_rad: lag.a1cb_rad,
            b1cb_rad: lag.b1cb_rad,
            theta0_rad: lag.theta0_rad,
            theta_tr_rad: lag.theta_tr_rad,
            a1f_rad: da1f,
            b1f_rad: db1f,
            lambda_i: dlambda_i,
        };

        let inv_m = 1.0 / self.rigid_body.mass_slug;
        let specific_force = [total.x_lb * inv_m, total.y_lb * inv_m, total.z_lb * inv_m];
        let accelerometer = match env.accelerometer_in {
            None => specific_force,
            Some([sta, bl, wl]) => {
                let r = self.body_position_ft(sta, bl, wl);
                let w = [x.p_rad_s, x.q_rad_s, x.r_rad_s];
                let w_dot = [xdot.p_rad_s, xdot.q_rad_s, xdot.r_rad_s];
                let cross = |a: [f64; 3], b: [f64; 3]| {
                    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
                };
                let (t, c) = (cross(w_dot, r), cross(w, cross(w, r)));
                std::array::from_fn(|i| specific_force[i] + t[i] + c[i])
            }
        };
        Ok(Evaluation {
            xdot,
            a1c_rad: command.a1c_rad,
            b1c_rad: command.b1c_rad,
            stabilizer_incidence_rad: incidence,
            main_rotor: mr,
            tail_rotor: tr,
            fuselage: fus,
            fin,
            stabilizer: stab,
            total,
            specific_force_ft_s2: specific_force,
            accelerometer_ft_s2: accelerometer,
            air_velocity_ft_s: [u_air, v_air, w_air],
        })
    }

    /// What the control-system lags follow (eqs. 23-26, 30-31): the pilot's
    /// controls through the linkages, plus the stabilizer bar's limited outputs.
    #[inline(always)]
    pub fn lag_command(&self, lags: &LagState, u: &Controls) -> LagCommand {
        let bar = &self.stabilizer_bar;
        self.control_system.lag_command(u, bar.output(lags.a1cb_rad), bar.output(lags.b1cb_rad))
    }

    /// Derivatives of the lag and bar states (eqs. 25-28, 32-33) with the body
    /// rates `p_rad_s`, `q_rad_s` the bar senses, per second.
    #[inline(always)]
    fn lag_rates(&self, lags: &LagState, command: &LagCommand, p_rad_s: f64, q_rad_s: f64) -> LagState {
        let [da1s, db1s, dtheta0, dtheta_tr] = self.control_system.lag_derivatives(command, lags);
        let [da1cb, db1cb] = self.stabilizer_bar.derivatives(p_rad_s, q_rad_s, lags.a1cb_rad, lags.b1cb_rad);
        LagState {
            a1s_rad: da1s,
            b1s_rad: db1s,
            a1cb_rad: da1cb,
            b1cb_rad: db1cb,
            theta0_rad: dtheta0,
            theta_tr_rad: dtheta_tr,
        }
    }

    /// Derivatives of the lag and bar states alone (the part of the model's
    /// derivative that depends only on the controls and the body rates `p`, `q`):
    /// the same equations [`Uh1h::evaluate`] integrates.
    #[inline]
    pub fn lag_derivatives(&self, lags: &LagState, u: &Controls, p_rad_s: f64, q_rad_s: f64) -> LagState {
        self.lag_rates(lags, &self.lag_command(lags, u), p_rad_s, q_rad_s)
    }

    /// The lag and bar states at rest with steady controls `u` and body rates
    /// `p_rad_s`, `q_rad_s`: where [`Uh1h::lag_derivatives`] is zero.
    pub fn steady_lags(&self, u: &Controls, p_rad_s: f64, q_rad_s: f64) -> LagState {
        let [a1cb_rad, b1cb_rad] = self.stabilizer_bar.steady(p_rad_s, q_rad_s);
        let bar_only = LagState { a1cb_rad, b1cb_rad, ..LagState::default() };
        let c = self.lag_command(&bar_only, u);
        LagState {
            a1s_rad: c.a1c_rad,
            b1s_rad: c.b1c_rad,
            a1cb_rad,
            b1cb_rad,
            theta0_rad: c.theta0_rad,
            theta_tr_rad: c.theta_tr_rad,
        }
    }

    /// The state with the rotor's extension states (a1f, b1f, λ_i) at their
    /// quasi-static values: where a flight starts from a trim or a history,
    /// the fast rotor modes settled.  The state itself without the extensions.
    pub fn settle_rotor(&self, x: &State, u: &Controls, env: &Environment, hint: f64) -> Result<State, ModelError> {
        if !self.rotor_lags.any() {
            return Ok(*x);
        }
        let mut s = *x;
        // The inflow first (the quasi-static flapping follows the inflow the
        // forces take), then the flapping.
        for _ in 0..2 {
            let e = self.evaluate(&s, u, env, hint)?;
            let mr = &e.main_rotor;
            s.a1f_rad = mr.flapping_quasi_static_rad[0];
            s.b1f_rad = mr.flapping_quasi_static_rad[1];
            s.lambda_i = mr.induced_inflow_quasi_static;
        }
        Ok(s)
    }

    /// Whether the model integrates any state the report's does not (the
    /// `flapping` and `inflow` extensions).
    pub fn has_rotor_states(&self) -> bool {
        self.rotor_lags.any()
    }

    /// Shaft-relative flapping (eqs. 67-73) of an evaluation.
    pub fn shaft_flapping(&self, e: &Evaluation) -> ShaftFlapping {
        flapping::shaft_flapping(
            e.main_rotor.a1_rad,
            e.main_rotor.b1_rad,
            e.a1c_rad,
            e.b1c_rad,
            e.main_rotor.wind_cos,
            e.main_rotor.wind_sin,
        )
    }

    /// Main-rotor power Q·Ω, hp.
    pub fn power_hp(&self, e: &Evaluation) -> f64 {
        e.main_rotor.torque_ft_lb * self.main_rotor.omega_rad_s / 550.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_are_held_at_their_stops() {
        let c = Coefficients::from_toml_str(crate::coeffs::BASELINE_TOML, "baseline").unwrap();
        let m = Uh1h::from_coeffs(&c).unwrap();
        // The baseline's throws: collective 11 in, sticks 12.9 and 12.6 in, pedals 6.9 in.
        let pushed = Controls::from_array([12.0, -7.0, 6.0, 5.02]);
        assert_eq!(m.travel.at_stops(pushed).to_array(), [11.0, -6.45, 6.0, 3.45]);
        let inside = Controls::from_array([4.2, 0.3, -0.4, 1.0]);
        assert_eq!(m.travel.at_stops(inside), inside);
    }

    #[test]
    fn the_model_is_never_built_from_an_unresolved_schedule() {
        let text = format!(
            "{}\n[[schedule]]\nname = \"tail_rotor.T4\"\non = \"airspeed_kt\"\npoints = [0, 60]\nvalues = [13.5, 17.5]\n",
            crate::coeffs::BASELINE_TOML
        );
        let c = Coefficients::from_toml_str(&text, "scheduled.toml").unwrap();
        let err = Uh1h::from_coeffs(&c).unwrap_err();
        assert!(err.to_string().contains("tail_rotor.T4") && err.to_string().contains("scheduled.toml"), "{err}");
        let at_60 = Uh1h::at_condition(&c, 60.0, 0.0).unwrap();
        assert_eq!(at_60, Uh1h::from_coeffs(&c.at_airspeed(60.0).unwrap()).unwrap());
    }

    #[test]
    fn every_density_scaled_name_exists() {
        let c = Coefficients::baseline().unwrap();
        for (name, _) in DENSITY_SCALED {
            assert!(c.scalar(name).is_ok(), "{name}");
        }
        let hi = Uh1h::from_coeffs_at(&c, 5000.0).unwrap();
        let sl = Uh1h::from_coeffs(&c).unwrap();
        let sigma = atmosphere::density_ratio(5000.0);
        assert!((hi.main_rotor.r1_lb / sl.main_rotor.r1_lb - sigma).abs() < 1e-12);
        assert!((hi.stabilizer.h4_lb_s2_ft2 / sl.stabilizer.h4_lb_s2_ft2 - sigma).abs() < 1e-12);
    }

    #[test]
    fn steady_lags_have_no_derivative_and_match_the_full_model() {
        let model = Uh1h::from_coeffs(&Coefficients::baseline().unwrap()).unwrap();
        let u = Controls { collective_in: 4.5, long_cyclic_in: 0.7, lat_cyclic_in: -0.4, pedal_in: 0.3 };
        let steady = model.steady_lags(&u, 0.05, -0.02);
        let d = model.lag_derivatives(&steady, &u, 0.05, -0.02);
        assert_eq!(d, LagState::default());
        // The lag derivatives are the full model's, state for state.
        let lags = LagState { a1s_rad: 0.01, b1s_rad: -0.02, a1cb_rad: 0.003, b1cb_rad: 0.004, ..steady };
        let x = State { u_ft_s: 20.0, p_rad_s: 0.05, q_rad_s: -0.02, ..State::default() }.with_lags(lags);
        let e = model.evaluate(&x, &u, &Environment::default(), f64::NAN).unwrap();
        let d = model.lag_derivatives(&lags, &u, 0.05, -0.02);
        assert_eq!(e.xdot.a1s_rad, d.a1s_rad);
        assert_eq!(e.xdot.b1cb_rad, d.b1cb_rad);
        assert_eq!(e.xdot.theta0_rad, d.theta0_rad);
        assert_eq!(e.xdot.theta_tr_rad, d.theta_tr_rad);
    }

    /// The accelerometers read the c.g.'s specific force at the c.g., and away
    /// from it the tangential and centripetal terms of the rates.
    #[test]
    fn an_accelerometer_away_from_the_cg_reads_the_rotation() {
        // (without the mast's tilt the stations and waterlines are body axes)
        assert_eq!(body_position_ft(-120.0, 6.0, 24.0, 0.0), [10.0, 0.5, -2.0]);
        let model = Uh1h::from_coeffs(&Coefficients::baseline().unwrap()).unwrap();
        let u = Controls { collective_in: 4.5, long_cyclic_in: 0.7, lat_cyclic_in: -0.4, pedal_in: 0.3 };
        let x = State { u_ft_s: 60.0, p_rad_s: 0.2, q_rad_s: -0.1, r_rad_s: 0.3, ..State::default() };
        let (sta, wl) = model.cg_station_waterline_in();
        let at = |station: f64, butt_line: f64, waterline: f64| {
            let env = Environment { accelerometer_in: Some([station, butt_line, waterline]), ..Environment::default() };
            model.evaluate(&x, &u, &env, f64::NAN).unwrap()
        };
        let e = at(sta, 0.0, wl);
        for i in 0..3 {
            assert!((e.accelerometer_ft_s2[i] - e.specific_force_ft_s2[i]).abs() < 1e-12);
        }
        // 10 ft ahead of the c.g. along the body x axis (nose-down of the waterline).
        let (s, c) = model.mast_tilt_rad.sin_cos();
        let e = at(sta - 120.0 * c, 0.0, wl - 120.0 * s);
        let r = model.body_position_ft(sta - 120.0 * c, 0.0, wl - 120.0 * s);
        assert!((r[0] - 10.0).abs() < 1e-12 && r[1] == 0.0 && r[2].abs() < 1e-12, "{r:?}");
        let (p, q, rr) = (x.p_rad_s, x.q_rad_s, x.r_rad_s);
        let (q_dot, r_dot) = (e.xdot.q_rad_s, e.xdot.r_rad_s);
        // ω̇ × r + ω × (ω × r) for r = (10, 0, 0)
        let want = [-(q * q + rr * rr) * 10.0, (r_dot + p * q) * 10.0, (-q_dot + p * rr) * 10.0];
        for (i, want) in want.iter().enumerate() {
            let got = e.accelerometer_ft_s2[i] - e.specific_force_ft_s2[i];
            assert!((got - want).abs() < 1e-9, "axis {i}: {got} vs {want}");
        }
    }

    #[test]
    fn angle_bands() {
        let t = 20f64.to_radians().tan();
        assert_eq!(AngleBand::classify(0.1, 1.0, t), AngleBand::Linear);
        assert_eq!(AngleBand::classify(0.1, -1.0, t), AngleBand::Linear);
        assert_eq!(AngleBand::classify(1.0, 0.0, t), AngleBand::StalledPositive);
        assert_eq!(AngleBand::classify(-1.0, 0.5, t), AngleBand::StalledNegative);
        assert_eq!(AngleBand::classify(0.0, 0.0, t), AngleBand::Linear);
    }
}
