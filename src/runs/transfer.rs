//! Fuzzy Rule Transfer alone (`facl transfer`): a source run's weights mapped onto a target
//! task's rule bases, a trial at a time, into a weights file for `facl run --init`.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::config::{self, Task};
use crate::error::{Error, NamedBy, Result};
use crate::frt::{OptionsFile, TaskPlan, TransferSection};
use crate::output::NewFile;
use crate::output::weights::{Schema, WeightReader, WeightWriter};

/// What a transfer wrote.
pub struct Transferred {
    pub trials: usize,
    pub elapsed: Duration,
    /// Per target learner, in words: its rules and source, the inputs shared, the search taken.
    pub learners: Vec<String>,
}

/// Maps every trial of the weights `source` onto the task file `target` (FRT options from the
/// `[transfer]` table of `options`, else the defaults) into `out`, which replaces an existing
/// file only with `force` and never one of the inputs.
pub fn transfer(
    source: &Path,
    target: &Path,
    options: Option<&Path>,
    out: &Path,
    force: bool,
) -> Result<Transferred> {
    let mut inputs = vec![("--source", source), ("--target", target)];
    if let Some(options) = options {
        inputs.push(("--options", options));
    }
    NewFile::new("--out", out).check(force, &inputs)?;
    let section = match options {
        Some(path) => read_options(path).map_err(|e| e.named_by(NamedBy::Arg("--options")))?,
        None => TransferSection::default(),
    };
    let source_path = source;
    let source = WeightReader::open_input(source_path, NamedBy::Arg("--source"))?;
    let by = NamedBy::Arg("--target");
    let table = config::FileKind::read(&[config::FileKind::Task], target, by)?;
    let target_task = Task::from_table(target, table).map_err(|e| e.named_by(by))?;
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
    let targets: Vec<_> = target_task
        .learners
        .iter()
        .map(|l| (l.name.as_str(), &l.rule_base))
        .collect();
    let options_file = options.unwrap_or(target);
    let plan = TaskPlan::new(&sources, &targets, &section)
        .map_err(|e| Error::bad_input(options_file, format!("transfer.{}", e.key), e.message))?;
    // A trial at a time: read its source rows, map them, write the target's rows.
    let started = Instant::now();
    let trials = source.schema.trials;
    let every: Vec<usize> = (0..source.schema.learners.len()).collect();
    let (schema, order) = Schema::of(&target_task, trials);
    let writer = WeightWriter::create(out, &schema, order)?;
    for t in 0..trials {
        let mapped = plan
            .apply(&source.read_trial(t, &every)?)
            .map_err(|e| Error::bad_input(source_path, e.key, e.message))?;
        writer.write_trial(t, &mapped)?;
    }
    writer.commit()?;
    let elapsed = started.elapsed();
    let learners = targets
        .iter()
        .zip(plan.learners())
        .map(|((name, rb), (source_index, plan))| {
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
            format!(
                "{name}: {} → {} rules from {} (shared: {}; {})",
                sources[source_index].1.rules,
                rb.rules,
                sources[source_index].0,
                shared.join(", "),
                if plan.fast_path(0) {
                    "grid fast path"
                } else {
                    "general search"
                }
            )
        })
        .collect();
    Ok(Transferred {
        trials,
        elapsed,
        learners,
    })
}

/// The `[transfer]` table of an `--options` file: an experiment file is read (and checked) as
/// one, any other file may hold `[transfer]` alone.
fn read_options(path: &Path) -> Result<TransferSection> {
    let table = config::read_table(path)?;
    if crate::experiment::is_experiment(&table) {
        let file: crate::experiment::ExperimentFile = config::deserialize(path, table)?;
        return Ok(file.transfer);
    }
    Ok(config::deserialize::<OptionsFile>(path, table)?.transfer)
}
