//! `uh1h-fit sim`: fly control steps from trim and write the time history.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use uh1h_fit::coeffs::loading::cg_station_in;
use uh1h_fit::dynamics::integrate::Method;
use uh1h_fit::dynamics::sim::{SimOptions, Step, StepInputs, simulate};
use uh1h_fit::dynamics::trim::trim;
use uh1h_fit::io::write_atomic;
use uh1h_fit::record::ManeuverMarker;
use uh1h_fit::record::channels::Channel;
use uh1h_fit::record::export::{streams_of_record, to_mcap};
use uh1h_fit::state::Axis;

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

/// Parse `long:1in@1s` into a step.
pub fn parse_step(s: &str) -> anyhow::Result<Step> {
    let bad = || format!("step `{s}` is not `<control>:<amount>in@<time>s` (e.g. `long:1in@1s`)");
    let (control, rest) = s.split_once(':').with_context(bad)?;
    let (amount, time) = rest.split_once('@').with_context(bad)?;
    let axis = Axis::parse(control)
        .with_context(|| format!("step `{s}`: unknown control `{control}` (collective, long, lat, pedal)"))?;
    let amount = amount.trim().strip_suffix("in").unwrap_or(amount.trim());
    let time = time.trim().strip_suffix('s').unwrap_or(time.trim());
    let amount_in: f64 = amount.trim().parse().with_context(bad)?;
    let t_s: f64 = time.trim().parse().with_context(bad)?;
    if !amount_in.is_finite() || !t_s.is_finite() || t_s < 0.0 {
        bail!("step `{s}`: amount and time must be finite and the time non-negative");
    }
    Ok(Step { axis, amount_in, t_s })
}

impl SimCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let steps = self.step.iter().map(|s| parse_step(s)).collect::<anyhow::Result<Vec<_>>>()?;
        if steps.len() > 4 {
            bail!("at most four steps (one per control) can be flown at once");
        }
        if !(self.dt > 0.0 && self.dt <= 0.1) {
            bail!("--dt {} s must be in (0, 0.1]", self.dt);
        }
        if !(self.duration > 0.0 && self.duration <= 3600.0) {
            bail!("--duration {} s must be in (0, 3600]", self.duration);
        }
        let coeffs = self.model.coefficients()?;
        let request = self.condition.request()?;
        let model = self.model.model(&coeffs, &request)?;
        let trimmed = trim(&model, &request)?;
        let mut inputs = StepInputs::hold(trimmed.controls);
        for s in &steps {
            inputs = inputs.with_step(*s);
        }
        let n = (self.duration / self.dt).round() as usize;
        let opts = SimOptions { dt_s: self.dt, method: self.method, env: trimmed.environment };
        let traj = simulate(&model, &trimmed.state, trimmed.evaluation.main_rotor.lambda, &inputs, 0.0, n, &opts)?;

        let mut record = traj.to_record(self.dt, "uh1h-fit sim");
        record.metadata.aircraft_type = Some("UH-1H".into());
        record.metadata.gross_weight_lb = Some(coeffs.scalar("mass.weight")?);
        record.metadata.cg_station_in = Some(cg_station_in(&coeffs)?);
        record.metadata.density_altitude_ft = Some(self.model.density_altitude_ft);
        let condition = if request.airspeed_ft_s == 0.0 {
            uh1h_fit::record::maneuver::Condition::Hover
        } else {
            uh1h_fit::record::maneuver::Condition::of_label(&self.condition.condition)
        };
        for (k, s) in steps.iter().enumerate() {
            record.markers.push(ManeuverMarker {
                name: format!("step{}-{}", k + 1, s.axis.name()),
                condition,
                axis: s.axis,
                start_s: s.t_s,
                end_s: self.duration,
                airspeed_kt: None,
            });
        }
        let extra = vec![
            ("generator".to_string(), format!("uh1h-fit {} sim", env!("CARGO_PKG_VERSION"))),
            ("coefficients".to_string(), coeffs.origin().to_string()),
            ("trim".to_string(), request.describe()),
        ];
        let ext = self.out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "csv" => write_atomic(&self.out, record.to_csv(&extra).as_bytes())?,
            "mcap" => {
                let mut metadata = record.metadata.to_pairs();
                metadata.extend(extra);
                let bytes = to_mcap(&streams_of_record(&record), &metadata, &record.markers)?;
                write_atomic(&self.out, &bytes)?
            }
            other => bail!("cannot write {}: unknown extension `.{other}` (use .csv or .mcap)", self.out.display()),
        }

        let sinks = self.recording.sinks("sim", &stem(&self.out))?;
        if sinks != Default::default() {
            let maneuvers = uh1h_fit::record::maneuver::detect(&record);
            let rec = uh1h_fit::review::recording::Recording::start(
                &format!("sim {}", self.out.display()),
                &sinks,
                uh1h_fit::review::recording::record_layout(&record, &maneuvers, true),
            )?;
            uh1h_fit::review::recording::log_record(rec.stream(), &record, &maneuvers)?;
            uh1h_fit::review::recording::log_trajectory(rec.stream(), &traj)?;
            if let Some(p) = rec.finish()? {
                println!("Rerun recording written to {}", p.display());
            }
        }
        println!(
            "trim: {}; {} samples at {} s written to {}",
            request.describe(),
            traj.t_s.len(),
            self.dt,
            self.out.display()
        );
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_parse() {
        let s = parse_step("long:1in@1s").unwrap();
        assert_eq!((s.axis, s.amount_in, s.t_s), (Axis::Longitudinal, 1.0, 1.0));
        let s = parse_step("pedal:-0.5in@2.5s").unwrap();
        assert_eq!((s.axis, s.amount_in, s.t_s), (Axis::Pedal, -0.5, 2.5));
        assert!(parse_step("long1in@1s").is_err());
        assert!(parse_step("yaw:1in@1s").is_err());
        assert!(parse_step("long:xin@1s").is_err());
        assert!(parse_step("long:1in@-1s").is_err());
        assert!(parse_step("long:nanin@1s").is_err());
    }
}
