//! `facl transfer --source WEIGHTS --target CONFIG --out WEIGHTS`: Fuzzy Rule Transfer alone.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::print;
use crate::config::{self, Task};
use crate::error::{Error, NamedBy, Result};
use crate::frt::{TaskPlan, TransferSection};
use crate::output::weights::{Schema, WeightReader, WeightWriter};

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
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

pub fn main(args: TransferArgs) -> Result<()> {
    if args.out.is_dir() {
        return Err(Error::bad_input(
            &args.out,
            "--out",
            format!(
                "is a directory; --out names the weights file to write (e.g. {})",
                args.out.join("weights.safetensors").display()
            ),
        ));
    }
    if args.out.exists() && !args.force {
        return Err(Error::bad_input(
            &args.out,
            "--out",
            "file exists; pass --force to overwrite it",
        ));
    }
    let section: TransferSection = match &args.options {
        Some(path) => {
            let mut table =
                config::read_table(path).map_err(|e| e.named_by(NamedBy::Arg("--options")))?;
            let transfer = match table.remove("transfer") {
                Some(toml::Value::Table(t)) => t,
                Some(_) => return Err(Error::bad_input(path, "transfer", "must be a table")),
                None => toml::Table::new(),
            };
            config::deserialize(path, transfer).map_err(|e| match e {
                Error::BadInput { file, key, message } => Error::BadInput {
                    file,
                    key: format!("transfer.{key}"),
                    message,
                },
                other => other,
            })?
        }
        None => TransferSection::default(),
    };
    let source =
        WeightReader::open(&args.source).map_err(|e| e.named_by(NamedBy::Arg("--source")))?;
    let target = Task::load(&args.target).map_err(|e| e.named_by(NamedBy::Arg("--target")))?;
    let source_bases: Vec<(String, _)> = source
        .schema
        .learners
        .iter()
        .map(|(n, l)| (n.clone(), l.rule_base()))
        .collect();
    let sources: Vec<_> = source_bases
        .iter()
        .map(|(n, rb)| (n.as_str(), rb))
        .collect();
    let targets: Vec<_> = target
        .learners
        .iter()
        .map(|l| (l.name.as_str(), &l.rule_base))
        .collect();
    let options_file = args.options.as_ref().unwrap_or(&args.target);
    let plan = TaskPlan::new(&sources, &targets, &section)
        .map_err(|e| Error::bad_input(options_file, format!("transfer.{}", e.key), e.message))?;
    // A trial at a time: read its source rows, map them, write the target's rows.
    let started = Instant::now();
    let trials = source.schema.trials;
    let every: Vec<usize> = (0..source.schema.learners.len()).collect();
    let (schema, order) = Schema::of(&target, trials);
    let writer = WeightWriter::create(&args.out, &schema, order)?;
    for t in 0..trials {
        let mapped = plan
            .apply(&source.read_trial(t, &every)?)
            .map_err(|e| Error::bad_input(&args.source, e.key, e.message))?;
        writer.write_trial(t, &mapped)?;
    }
    writer.commit()?;
    let elapsed = started.elapsed();
    let mut lines = format!(
        "FRT of {trials} trials in {:.3} s → {}\n",
        elapsed.as_secs_f64(),
        args.out.display()
    );
    for ((name, rb), (source_index, plan)) in targets.iter().zip(plan.learners()) {
        let shared: Vec<String> = plan
            .shared(0)
            .iter()
            .map(|(t, s)| {
                if t == s {
                    t.to_string()
                } else {
                    format!("{t}←{s}")
                }
            })
            .collect();
        lines += &format!(
            "  {name}: {} → {} rules from {} (shared: {}; {})\n",
            sources[source_index].1.rules,
            rb.rules,
            sources[source_index].0,
            shared.join(", "),
            if plan.fast_path(0) {
                "grid fast path"
            } else {
                "general search"
            }
        );
    }
    print(&lines);
    Ok(())
}
