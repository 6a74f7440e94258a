//! `uh1h-fit linearize`: the TM-73254 model's derivatives at a flight
//! condition, in a model file's form.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use uh1h_fit::record::channels::Channel;
use uh1h_fit::verbs::linearize::LinearizeRequest;

use super::common::{ConditionArgs, ModelArgs};

/// Trim the TM-73254 model at a flight condition, linearise it, and write its
/// derivatives into a model file (docs/models.md): with --model, the file's
/// own form (each parameter standing alone in an entry set to the nonlinear
/// model's value there; the states the file leaves out taken as settled, the
/// quasi-steady reduction; what it holds at zero that the linearisation does
/// not, said); without, the full linear model, every entry a number.  A fit
/// of the file (`fit RECORD --model FILE`) starts from these values, and its
/// report sets the identified derivatives beside them.
#[derive(Debug, Args)]
pub struct LinearizeCommand {
    #[command(flatten)]
    condition: ConditionArgs,
    #[command(flatten)]
    model: ModelArgs,
    /// The model file whose form is filled (its structure, names and units).
    #[arg(long = "model", value_name = "MODEL.toml")]
    template: Option<PathBuf>,
    /// Where the filled file goes (default:
    /// fits/models/<MODEL>-<condition>-<set>.toml, or for the full model
    /// fits/models/<set>-<condition>-linear.toml).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Folder of fits/models/.
    #[arg(long, value_name = "DIR", default_value = "fits")]
    fits_dir: PathBuf,
    /// The full model's outputs (record channels, comma-separated; default
    /// p_rad_s,q_rad_s,r_rad_s,phi_rad,theta_rad,az_m_s2).
    #[arg(long, value_name = "CH[,CH]", value_delimiter = ',', conflicts_with = "template")]
    outputs: Vec<String>,
    /// Print the file instead of writing it.
    #[arg(long)]
    dry_run: bool,
}

impl LinearizeCommand {
    pub fn run(&self) -> anyhow::Result<ExitCode> {
        let outputs = self
            .outputs
            .iter()
            .map(|n| {
                Channel::of_name(n.trim()).ok_or_else(|| anyhow::anyhow!("--outputs: `{n}` is not a channel name"))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let req = LinearizeRequest {
            model: self.model.choice(),
            condition: self.condition.choice(),
            template: self.template.clone(),
            out: self.out.clone(),
            fits_dir: self.fits_dir.clone(),
            outputs,
            write: !self.dry_run,
        };
        let run = uh1h_fit::verbs::linearize::run(&req)?;
        if self.dry_run {
            print!("{}", run.text);
            return Ok(ExitCode::SUCCESS);
        }
        if let Some(l) = &run.filled {
            println!("parameters set from the linearisation:");
            for (name, v) in &l.values {
                println!("  {name:<16} {}", uh1h_fit::text::sig(*v));
            }
            if !l.residualized.is_empty() {
                println!("states taken as settled (not in the file): {}", l.residualized.join(", "));
            }
            if !l.left_out.is_empty() {
                println!("entries the file holds at zero (largest first, by their share of their row's largest):");
                for t in l.left_out.iter().take(12) {
                    println!("  [{}] {:<16} {}", t.table, t.column, uh1h_fit::text::sig(t.value));
                }
            }
            for n in &l.notes {
                println!("note: {n}");
            }
        }
        println!("model file written to {}", run.out.display());
        Ok(ExitCode::SUCCESS)
    }
}
