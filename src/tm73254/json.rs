//! The UH-1H's trim as `trim --json` prints it.

use schemars::JsonSchema;
use serde::Serialize;

use crate::dynamics::trim::TrimResult;
use crate::json::{Named, Num};
use crate::model::Uh1h;
use crate::state::STATE_NAMES;

/// The trim at a condition: controls (in), attitudes (rad), the rotor's state
/// and the components' forces (lb).
#[derive(Debug, Serialize, JsonSchema)]
pub struct TrimJson {
    pub condition: String,
    /// The coefficient set trimmed.
    pub coefficients: String,
    pub airspeed_ft_s: Num,
    pub collective_in: Num,
    pub long_cyclic_in: Num,
    pub lat_cyclic_in: Num,
    pub pedal_in: Num,
    pub theta_rad: Num,
    pub phi_rad: Num,
    pub psi_rad: Num,
    pub thrust_lb: Num,
    pub torque_ft_lb: Num,
    pub power_hp: Num,
    /// The main rotor's inflow and advance ratios, and its flapping, rad.
    pub lambda: Num,
    pub mu: Num,
    pub a1_rad: Num,
    pub b1_rad: Num,
    pub h_force_lb: Num,
    pub y_force_lb: Num,
    pub tail_rotor_thrust_lb: Num,
    pub fuselage_x_lb: Num,
    pub fuselage_z_lb: Num,
    pub stabilizer_z_lb: Num,
    /// The largest residual of the trim's equations.
    pub max_residual: Num,
    pub iterations: usize,
    /// The trimmed state, by the state's names.
    pub state: Named<Num>,
}

/// The view of trim `t` of `model` (its coefficients from `origin`).
pub fn trim_json(t: &TrimResult, model: &Uh1h, origin: &str) -> TrimJson {
    let e = &t.evaluation;
    let mr = &e.main_rotor;
    TrimJson {
        condition: t.request.describe(),
        coefficients: origin.to_string(),
        airspeed_ft_s: Num(t.request.airspeed_ft_s),
        collective_in: Num(t.controls.collective_in),
        long_cyclic_in: Num(t.controls.long_cyclic_in),
        lat_cyclic_in: Num(t.controls.lat_cyclic_in),
        pedal_in: Num(t.controls.pedal_in),
        theta_rad: Num(t.state.theta_rad),
        phi_rad: Num(t.state.phi_rad),
        psi_rad: Num(t.state.psi_rad),
        thrust_lb: Num(mr.thrust_lb),
        torque_ft_lb: Num(mr.torque_ft_lb),
        power_hp: Num(model.power_hp(e)),
        lambda: Num(mr.lambda),
        mu: Num(mr.mu),
        a1_rad: Num(mr.a1_rad),
        b1_rad: Num(mr.b1_rad),
        h_force_lb: Num(mr.h_force_lb),
        y_force_lb: Num(mr.y_force_lb),
        tail_rotor_thrust_lb: Num(e.tail_rotor.thrust_lb),
        fuselage_x_lb: Num(e.fuselage.x_lb),
        fuselage_z_lb: Num(e.fuselage.z_lb),
        stabilizer_z_lb: Num(e.stabilizer.z_lb),
        max_residual: Num(t.max_residual),
        iterations: t.iterations,
        state: STATE_NAMES.iter().zip(t.state.to_array()).map(|(n, v)| (n.to_string(), Num(v))).collect(),
    }
}
