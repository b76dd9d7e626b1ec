//! `facl transfer --source WEIGHTS --target CONFIG --out WEIGHTS [--options FILE] [--force]`:
//! Fuzzy Rule Transfer alone.

use std::path::PathBuf;

use clap::Args;

use super::print;
use crate::error::Result;
use crate::runs;

#[derive(Args, Debug)]
pub struct TransferArgs {
    /// Trained source weights (`weights.safetensors` of a run).
    #[arg(long)]
    pub source: PathBuf,
    /// The target task file.
    #[arg(long)]
    pub target: PathBuf,
    /// Where to write the target's initial weights (for `facl run --init`).
    #[arg(long)]
    pub out: PathBuf,
    /// A TOML file whose `[transfer]` table sets the FRT options (an experiment file will do).
    #[arg(long)]
    pub options: Option<PathBuf>,
    /// Replace an existing --out (never one of the files read).
    #[arg(long)]
    pub force: bool,
}

pub fn main(args: TransferArgs) -> Result<()> {
    let done = runs::transfer(
        &args.source,
        &args.target,
        args.options.as_deref(),
        &args.out,
        args.force,
    )?;
    let mut lines = format!(
        "FRT of {} trials in {:.3} s → {}\n",
        done.trials,
        done.elapsed.as_secs_f64(),
        args.out.display()
    );
    for learner in &done.learners {
        lines += &format!("  {learner}\n");
    }
    print(&lines);
    Ok(())
}
