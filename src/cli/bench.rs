//! `uh1h-fit bench`: measure the speed of the hot paths and print the figures.

use std::process::ExitCode;

use clap::Args;
use uh1h_fit::bench::{Figure, model_figures};

use super::common::ModelArgs;

/// Measure the model evaluation, a 12 s maneuver and the trim, and print the
/// figures (median of 9 batches, one thread) against their targets.
#[derive(Debug, Args)]
pub struct BenchCommand {
    #[command(flatten)]
    model: ModelArgs,
    /// Fewer repetitions (a smoke run).
    #[arg(long)]
    quick: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn human(s: f64) -> String {
    if s < 1e-6 {
        format!("{:.0} ns", s * 1e9)
    } else if s < 1e-3 {
        format!("{:.1} us", s * 1e6)
    } else if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

impl BenchCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let c = self.model.coefficients()?;
        let figures: Vec<Figure> = model_figures(&c, self.quick)?;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&figures)?);
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "uh1h-fit {} bench ({} build)",
            env!("CARGO_PKG_VERSION"),
            if cfg!(debug_assertions) { "dev-profile" } else { "release" }
        );
        for f in &figures {
            let verdict = match (f.target_s, f.meets_target()) {
                (Some(t), Some(true)) => format!("  target < {}: met", human(t)),
                (Some(t), _) => format!("  target < {}: MISSED", human(t)),
                _ => String::new(),
            };
            println!("  {:<58} {:>10}  (min {}){verdict}", f.name, human(f.median_s), human(f.min_s));
        }
        Ok(ExitCode::SUCCESS)
    }
}
