//! `facl export WEIGHTS --agent NAME [--trial K|mean] --format fll|fis --out FILE [--force]
//! [--allow-large]`: a
//! learned controller as fuzzylite's FLL or MATLAB's `.fis`, for the fuzzy tools a researcher
//! already uses.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::print;
use crate::controller::{self, Controller, TrialChoice};
use crate::error::Result;
use crate::output::NewFile;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// fuzzylite's FLL (fuzzylite, pyfuzzylite, QtFuzzyLite).
    Fll,
    /// MATLAB Fuzzy Logic Toolbox (`readfis`).
    Fis,
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Learned weights (a run's weights.safetensors).
    pub weights: PathBuf,
    /// The learner whose controller to export.
    #[arg(long)]
    pub agent: String,
    /// Whose weights: a trial index, or `mean` for the rule-by-rule mean over every trial.
    #[arg(long, value_name = "K|mean", default_value = "0")]
    pub trial: TrialChoice,
    #[arg(long, value_enum)]
    pub format: Format,
    /// The file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Replace an existing --out (never the WEIGHTS read).
    #[arg(long)]
    pub force: bool,
    /// Write a rule base over 100,000 rules too (one line per rule).
    #[arg(long)]
    pub allow_large: bool,
}

pub fn main(args: ExportArgs) -> Result<()> {
    NewFile::new("--out", &args.out).check(args.force, &[("WEIGHTS", args.weights.as_path())])?;
    let controller = Controller::read(&args.weights, &args.agent, args.trial)?;
    controller.check_exportable(args.allow_large)?;
    crate::output::write_atomic(&args.out, |out| match args.format {
        Format::Fll => controller::fll(&controller, out),
        Format::Fis => controller::matlab_fis(&controller, out),
    })?;
    print(&format!(
        "{} rules of {} ({}) → {}\n",
        crate::text::grouped(controller.rule_base.rules as u64),
        controller.agent,
        controller.provenance,
        args.out.display()
    ));
    Ok(())
}
