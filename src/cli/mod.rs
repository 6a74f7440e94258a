//! Argument parsing and dispatch.  Help text comes from the doc comments.

mod accept;
mod batch;
mod check;
mod coeffs;
mod common;
mod compat;
mod fit;
mod freq;
mod inspect;
mod linearize;
mod merge;
mod montecarlo;
mod pareto;
mod sim;
mod synth;
mod trim;
mod validate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// System identification and model tuning of the NASA TM-73254 UH-1H
/// force-and-moment model against flight test.
#[derive(Debug, Parser)]
#[command(name = "uh1h-fit", version, about, long_about = None, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// A flight record to fit with the default spec: shorthand for `uh1h-fit fit FILE`.
    file: Option<std::path::PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Command {
    Fit(fit::FitCommand),
    Pareto(pareto::ParetoCommand),
    Freq(freq::FreqCommand),
    Compat(compat::CompatCommand),
    Validate(validate::ValidateCommand),
    Trim(trim::TrimCommand),
    Linearize(linearize::LinearizeCommand),
    Sim(sim::SimCommand),
    Inspect(inspect::InspectCommand),
    Synth(synth::SynthCommand),
    Accept(accept::AcceptCommand),
    Check(check::CheckCommand),
    Coeffs(coeffs::CoeffsCommand),
    Batch(batch::BatchCommand),
    Merge(merge::MergeCommand),
    Montecarlo(montecarlo::MonteCarloCommand),
}

pub fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    let command = match (cli.command, cli.file) {
        (Some(c), _) => c,
        (None, Some(file)) => Command::Fit(fit::FitCommand::defaults(file)?),
        (None, None) => {
            use clap::CommandFactory;
            Cli::command().print_help()?;
            return Ok(ExitCode::from(2));
        }
    };
    // SIGINT and SIGTERM stop the long work at its next safe point (nothing
    // half-written is left) in the commands that poll for them; every other
    // command keeps the default disposition and stops at once.
    if matches!(
        command,
        Command::Fit(_) | Command::Pareto(_) | Command::Synth(_) | Command::Batch(_) | Command::Montecarlo(_)
    ) {
        uh1h_fit::interrupt::install();
    }
    match command {
        Command::Fit(c) => c.run(),
        Command::Pareto(c) => c.run(),
        Command::Freq(c) => c.run(),
        Command::Compat(c) => c.run(),
        Command::Validate(c) => c.run(),
        Command::Trim(c) => c.run(),
        Command::Linearize(c) => c.run(),
        Command::Sim(c) => c.run(),
        Command::Inspect(c) => c.run(),
        Command::Synth(c) => c.run(),
        Command::Accept(c) => c.run(),
        Command::Check(c) => c.run(),
        Command::Coeffs(c) => c.run(),
        Command::Batch(c) => c.run(),
        Command::Merge(c) => c.run(),
        Command::Montecarlo(c) => c.run(),
    }
}
