//! `uh1h-fit trim`: the trim of the model at a flight condition.

use std::process::ExitCode;

use clap::Args;
use uh1h_fit::dynamics::trim::{TrimResult, trim};
use uh1h_fit::tm73254::json::trim_json;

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
            println!(
                "{}",
                serde_json::to_string_pretty(&uh1h_fit::json::value(&trim_json(&result, &model, coeffs.origin())))?
            );
        } else {
            print_table(&result, &model, coeffs.origin());
        }
        Ok(ExitCode::SUCCESS)
    }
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
