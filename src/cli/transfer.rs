//! `facl transfer --source WEIGHTS --target CONFIG --out WEIGHTS [--options FILE] [--force]`:
//! Fuzzy Rule Transfer alone.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::print;
use crate::config::{self, Task};
use crate::error::{Error, NamedBy, Result};
use crate::frt::{OptionsFile, TaskPlan, TransferSection};
use crate::output::NewFile;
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
    /// Replace an existing --out (never one of the files read).
    #[arg(long)]
    pub force: bool,
}

pub fn main(args: TransferArgs) -> Result<()> {
    let mut inputs = vec![
        ("--source", args.source.as_path()),
        ("--target", args.target.as_path()),
    ];
    if let Some(options) = &args.options {
        inputs.push(("--options", options.as_path()));
    }
    NewFile::new("--out", &args.out).check(args.force, &inputs)?;
    let section = match &args.options {
        Some(path) => options(path).map_err(|e| e.named_by(NamedBy::Arg("--options")))?,
        None => TransferSection::default(),
    };
    let source = WeightReader::open_input(&args.source, NamedBy::Arg("--source"))?;
    let by = NamedBy::Arg("--target");
    let table = config::FileKind::read(&[config::FileKind::Task], &args.target, by)?;
    let target = Task::from_table(&args.target, table).map_err(|e| e.named_by(by))?;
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

/// The `[transfer]` table of an `--options` file: an experiment file is read (and checked) as
/// one, any other file may hold `[transfer]` alone.
fn options(path: &std::path::Path) -> Result<TransferSection> {
    let table = config::read_table(path)?;
    if crate::experiment::is_experiment(&table) {
        let file: crate::experiment::ExperimentFile = config::deserialize(path, table)?;
        return Ok(file.transfer);
    }
    Ok(config::deserialize::<OptionsFile>(path, table)?.transfer)
}
