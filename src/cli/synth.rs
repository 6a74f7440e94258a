//! `uh1h-fit synth`: a synthetic flight test flown with a coefficient set.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use uh1h_fit::io::write_atomic;
use uh1h_fit::record::export::{to_csv, to_mcap};
use uh1h_fit::synth::{Plan, SynthOptions, generate};

use super::common::ModelArgs;

/// Fly a plan of maneuvers from trim with a simulated pilot and write what
/// flight-test sensors would have recorded (noise, biases, per-topic rates,
/// time-stamp jitter).  The same seed gives the same bytes.
#[derive(Debug, Args)]
pub struct SynthCommand {
    #[command(flatten)]
    model: ModelArgs,
    /// Test plan (TOML); default: the report's flight test, steps in all four
    /// controls at hover and 60 kt plus doublets and 3-2-1-1s.
    #[arg(long, value_name = "PLAN")]
    plan: Option<PathBuf>,
    /// Random seed of noise, biases, jitter and the pilot's hand.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also write the plan as `/maneuver` markers.
    #[arg(long)]
    markers: bool,
    /// Output record (.mcap or .csv).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Fly every maneuver in Dryden turbulence (MIL-F-8785C): `light`,
    /// `moderate`, `severe`, `none`, or σ_w in ft/s (default: the plan's
    /// `turbulence`, else none).
    #[arg(long, value_name = "LEVEL", value_parser = parse_level)]
    turbulence: Option<uh1h_fit::turbulence::Level>,
    /// Control-position sensors without noise or bias.
    #[arg(long)]
    exact_inputs: bool,
}

fn parse_level(s: &str) -> Result<uh1h_fit::turbulence::Level, String> {
    uh1h_fit::turbulence::Level::parse(s)
        .ok_or_else(|| format!("`{s}` is not a turbulence level (light, moderate, severe, none, or σ_w in ft/s)"))
}

impl SynthCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let ext = self.out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        if ext != "mcap" && ext != "csv" {
            bail!("cannot write {}: unknown extension `.{ext}` (use .mcap or .csv)", self.out.display());
        }
        let density_altitude_ft = self.model.density_altitude_ft;
        if !density_altitude_ft.is_finite() || density_altitude_ft.abs() > 20_000.0 {
            bail!("--density-altitude-ft {density_altitude_ft}: outside -20000..20000 ft");
        }
        let coeffs = self.model.coefficients()?;
        let plan = match &self.plan {
            Some(p) => {
                let text = std::fs::read_to_string(p).with_context(|| format!("cannot read plan {}", p.display()))?;
                Plan::from_toml_str(&text, &p.display().to_string())?
            }
            None => Plan::default_plan()?,
        };
        let opts = SynthOptions {
            markers: self.markers,
            turbulence: self.turbulence,
            exact_inputs: self.exact_inputs,
            density_altitude_ft,
            ..SynthOptions::new(self.seed)
        };
        let s = generate(&coeffs, &plan, &opts)?;
        let bytes = if ext == "mcap" {
            to_mcap(&s.streams, &s.metadata, &s.markers)?
        } else {
            to_csv(&s.streams, &s.metadata, &s.markers)?.into_bytes()
        };
        // A signal while flying: stop before the record is written.
        uh1h_fit::interrupt::check()?;
        write_atomic(&self.out, &bytes)?;
        let samples: usize = s.streams.iter().map(|t| t.t_ns.len()).sum();
        println!(
            "{} maneuvers flown with {}; {} samples on {} topics, {} bytes written to {}",
            s.flown.len(),
            coeffs.origin(),
            samples,
            s.streams.len(),
            bytes.len(),
            self.out.display()
        );
        Ok(ExitCode::SUCCESS)
    }
}
