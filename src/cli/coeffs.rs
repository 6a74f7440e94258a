//! `uh1h-fit coeffs`: list the coefficients of a set by dotted name.

use std::process::ExitCode;

use clap::Args;
use uh1h_fit::coeffs::unit_of;

use super::common::ModelArgs;

/// List every scalar coefficient of a set: dotted name (as a fit spec frees it), value, unit.
#[derive(Debug, Args)]
pub struct CoeffsCommand {
    #[command(flatten)]
    model: ModelArgs,
    /// Only names containing this text.
    #[arg(long, value_name = "TEXT")]
    filter: Option<String>,
}

impl CoeffsCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let c = self.model.coefficients()?;
        println!("# {}", c.origin());
        // (the structure extensions' parameters, where the set carries them, after the schema's)
        for (name, value) in c.scalars().chain(c.structure().parameters()) {
            if self.filter.as_deref().is_some_and(|f| !name.contains(f)) {
                continue;
            }
            println!("{name:<40} {value:>14} {}", unit_of(name).unwrap_or(""));
        }
        Ok(ExitCode::SUCCESS)
    }
}
