//! `facl experiment CONFIG`: source → FRT → target with and without transfer, then the report.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use clap::Args;

use super::{Bars, CheckpointArgs, OutArgs, TrainArgs, completed, print};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::metrics;
use crate::runs::{self, Finished};

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Experiment file (see configs/experiment_*.toml).
    pub config: PathBuf,
    #[command(flatten)]
    pub train: TrainArgs,
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub checkpoint: CheckpointArgs,
}

pub fn main(args: ExperimentArgs) -> Result<()> {
    args.train.set_threads()?;
    let edit = |path: &Path, table: &mut toml::Table| args.train.task.apply(path, table);
    let table =
        crate::config::read_table(&args.config).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    crate::config::FileKind::Experiment.expect(&args.config, &table, "facl experiment")?;
    let exp = Experiment::load(&args.config, &edit).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    let out = args.out.output(&args.config);
    let finished = runs::run_experiment(
        &exp,
        &args.train.engine(),
        &out,
        &args.checkpoint.checkpointing(),
        &Bars::default(),
    )?;
    let Finished::Ran(ran) = finished else {
        completed(&out);
        return Ok(());
    };
    if let Some(note) = &ran.results.source.note {
        eprintln!("facl: note: {note}");
    }
    print(&format!(
        "experiment in {:.1} s ({:.2} M agent-steps/s) → {}\n\n",
        ran.wall_seconds,
        ran.agent_steps as f64 / ran.wall_seconds / 1e6,
        out.dir.display()
    ));
    print(&headline(&ran.results.report));
    for d in &ran.diverged {
        eprintln!(
            "facl: warning: {} trial {} diverged (learner {}, episode {}, step {}); it was stopped",
            d.condition.as_deref().unwrap_or(""),
            d.trial,
            d.learner,
            d.episode,
            d.step
        );
    }
    Ok(())
}

/// The significant lines of the report, for the terminal.
fn headline(report: &metrics::TransferReport) -> String {
    let mut out = String::new();
    if report.pairs < metrics::MIN_PAIRS {
        let _ = writeln!(
            out,
            "only {} trial pairs: intervals are shown, but no effect is marked significant below {} (use --trials {} or more)",
            report.pairs,
            metrics::MIN_PAIRS,
            metrics::MIN_PAIRS
        );
    }
    for row in &report.rows {
        if let (Some(t), Some(s)) = (row.transfer, row.scratch) {
            let effect = row
                .effect
                .map(|e| format!("{:+.3} [{:+.3}, {:+.3}]", e.mean, e.lo, e.hi))
                .unwrap_or_default();
            let _ = writeln!(
                out,
                "{:<70} FRT {:>11.3}  scratch {:>11.3}  effect {}{}",
                row.name,
                t.mean,
                s.mean,
                effect,
                if row.significant { "  *" } else { "" }
            );
        }
    }
    if report.rows.iter().any(|r| r.significant) {
        let _ = writeln!(
            out,
            "* the effect's 95% bootstrap interval excludes no effect (FRT − scratch, paired by trial)"
        );
    }
    out
}
