//! `uh1h-fit trim`: the trim of the model at a flight condition.

use std::process::ExitCode;

use clap::Args;
use serde_json::json;
use uh1h_fit::dynamics::trim::{TrimResult, trim};
use uh1h_fit::state::STATE_NAMES;

use super::common::{ConditionArgs, ModelArgs};

/// Trim the model at a flight condition and print controls, attitudes and rotor state.
#[derive(Debug, Args)]
pub struct TrimCommand {
    #[command(flatten)]
    condition: ConditionArgs,
    #[command(flatten)]
    model: ModelArgs,
    /// Print a JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

impl TrimCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let coeffs = self.model.coefficients()?;
        let request = self.condition.request()?;
        let model = self.model.model(&coeffs, &request)?;
        let result = trim(&model, &request)?;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&to_json(&result, &model, coeffs.origin()))?);
        } else {
            print_table(&result, &model, coeffs.origin());
        }
        Ok(ExitCode::SUCCESS)
    }
}

pub fn to_json(t: &TrimResult, model: &uh1h_fit::model::Uh1h, origin: &str) -> serde_json::Value {
    let e = &t.evaluation;
    let mr = &e.main_rotor;
    let state: serde_json::Map<String, serde_json::Value> =
        STATE_NAMES.iter().zip(t.state.to_array()).map(|(n, v)| (n.to_string(), json!(v))).collect();
    json!({
        "condition": t.request.describe(),
        "coefficients": origin,
        "airspeed_ft_s": t.request.airspeed_ft_s,
        "collective_in": t.controls.collective_in,
        "long_cyclic_in": t.controls.long_cyclic_in,
        "lat_cyclic_in": t.controls.lat_cyclic_in,
        "pedal_in": t.controls.pedal_in,
        "theta_rad": t.state.theta_rad,
        "phi_rad": t.state.phi_rad,
        "psi_rad": t.state.psi_rad,
        "thrust_lb": mr.thrust_lb,
        "torque_ft_lb": mr.torque_ft_lb,
        "power_hp": model.power_hp(e),
        "lambda": mr.lambda,
        "mu": mr.mu,
        "a1_rad": mr.a1_rad,
        "b1_rad": mr.b1_rad,
        "h_force_lb": mr.h_force_lb,
        "y_force_lb": mr.y_force_lb,
        "tail_rotor_thrust_lb": e.tail_rotor.thrust_lb,
        "fuselage_x_lb": e.fuselage.x_lb,
        "fuselage_z_lb": e.fuselage.z_lb,
        "stabilizer_z_lb": e.stabilizer.z_lb,
        "max_residual": t.max_residual,
        "iterations": t.iterations,
        "state": state,
    })
}

fn print_table(t: &TrimResult, model: &uh1h_fit::model::Uh1h, origin: &str) {
    let e = &t.evaluation;
    let mr = &e.main_rotor;
    let c = &t.controls;
    let x = &t.state;
    println!("trim: {}  ({origin})", t.request.describe());
    println!(
        "  controls    collective {:6.3} in   long {:+6.3} in   lat {:+6.3} in   pedal {:+6.3} in",
        c.collective_in, c.long_cyclic_in, c.lat_cyclic_in, c.pedal_in
    );
    println!(
        "  attitude    theta {:+7.3} deg   phi {:+7.3} deg   (waterline pitch {:+.2} deg)",
        x.theta_rad.to_degrees(),
        x.phi_rad.to_degrees(),
        (x.theta_rad + model.mast_tilt_rad).to_degrees()
    );
    println!(
        "  main rotor  T {:7.1} lb   Q {:7.1} ft*lb   power {:5.1} hp   lambda {:+.4}   mu {:.4}",
        mr.thrust_lb,
        mr.torque_ft_lb,
        model.power_hp(e),
        mr.lambda,
        mr.mu
    );
    println!(
        "              B1S {:+6.3} deg   A1S {:+6.3} deg   a1 {:+6.3} deg   b1 {:+6.3} deg   theta0 {:5.2} deg",
        x.b1s_rad.to_degrees(),
        x.a1s_rad.to_degrees(),
        mr.a1_rad.to_degrees(),
        mr.b1_rad.to_degrees(),
        x.theta0_rad.to_degrees()
    );
    println!("              H {:+7.1} lb   Y {:+7.1} lb", mr.h_force_lb, mr.y_force_lb);
    println!(
        "  tail rotor  T_TR {:+7.1} lb   theta_TR {:5.2} deg",
        e.tail_rotor.thrust_lb,
        x.theta_tr_rad.to_degrees()
    );
    println!(
        "  airframe    X_F {:+7.1} lb   Z_F {:+7.1} lb   Z_H {:+6.1} lb",
        e.fuselage.x_lb, e.fuselage.z_lb, e.stabilizer.z_lb
    );
    println!("  converged in {} iterations, largest residual {:.1e}", t.iterations, t.max_residual);
}
