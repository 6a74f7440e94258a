//! `uh1h-fit sim`: fly control steps from trim and write the time history.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::dynamics::integrate::Method;
use uh1h_fit::dynamics::sim::Step;
use uh1h_fit::record::channels::Channel;
use uh1h_fit::state::Axis;
use uh1h_fit::verbs::simulate::SimRequest;

use super::common::{ConditionArgs, ModelArgs, RunRecordingArgs, stem};

/// Trim at a condition, fly control steps from it, and write the time history in the
/// flight-record layout (CSV or MCAP).
#[derive(Debug, Args)]
pub struct SimCommand {
    #[command(flatten)]
    condition: ConditionArgs,
    #[command(flatten)]
    model: ModelArgs,
    /// A control step `<control>:<amount>in@<time>s`, e.g. `long:1in@1s`, `pedal:-0.5in@2s`;
    /// controls: collective, long, lat, pedal.  May be given several times.
    #[arg(long, value_name = "STEP")]
    step: Vec<String>,
    /// Length of the simulation, s.
    #[arg(long, value_name = "S", default_value_t = 12.0)]
    duration: f64,
    /// Integration step, s (also the sample interval of the output).
    #[arg(long, value_name = "S", default_value_t = 0.01)]
    dt: f64,
    /// Integration method.
    #[arg(long, value_enum, default_value_t = Method::Rk4)]
    method: Method,
    /// Output file (.csv or .mcap).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    #[command(flatten)]
    recording: RunRecordingArgs,
}

/// Parse `long:1in@1s` into a step: [`uh1h_fit::verbs::simulate::parse_step`].
pub fn parse_step(s: &str) -> anyhow::Result<Step> {
    Ok(uh1h_fit::verbs::simulate::parse_step(s)?)
}

impl SimCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let steps = self.step.iter().map(|s| parse_step(s)).collect::<anyhow::Result<Vec<_>>>()?;
        let req = SimRequest {
            condition: self.condition.choice(),
            model: self.model.choice(),
            steps: steps.clone(),
            duration_s: self.duration,
            dt_s: self.dt,
            method: self.method,
            out: Some(self.out.clone()),
            sinks: self.recording.sinks("sim", &stem(&self.out))?,
        };
        let run = uh1h_fit::verbs::simulate::run(&req)?;
        let traj = &run.trajectory;
        if let Some(p) = &run.recording {
            println!("Rerun recording written to {}", p.display());
        }
        println!("trim: {}; {} samples at {} s written to {}", run.trim, traj.t_s.len(), self.dt, self.out.display());
        for s in &steps {
            let (ch, label) = match s.axis {
                Axis::Longitudinal => (Channel::Q, "q"),
                Axis::Lateral => (Channel::P, "p"),
                Axis::Pedal | Axis::Collective => (Channel::R, "r"),
            };
            let k = ch.output_index().unwrap_or(0);
            let peak = traj
                .t_s
                .iter()
                .zip(&traj.outputs)
                .filter(|(t, _)| **t >= s.t_s && **t <= s.t_s + 2.0)
                .map(|(_, y)| y[k])
                .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
            println!(
                "  {:+.2} in {} at {:.2} s: peak {label} within 2 s = {:+.2} deg/s",
                s.amount_in,
                s.axis.name(),
                s.t_s,
                peak.to_degrees()
            );
        }
        Ok(ExitCode::SUCCESS)
    }
}
