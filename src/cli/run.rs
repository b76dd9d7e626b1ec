//! `facl run CONFIG`: train every trial of one task.

use std::path::PathBuf;

use clap::Args;

use super::progress::Display;
use super::{CheckpointArgs, LanesArgs, OutArgs, TrainArgs, completed, print};
use crate::error::Result;
use crate::runs::{self, Finished};
use crate::{controls, summary};

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Task file (see configs/).
    pub config: PathBuf,
    #[command(flatten)]
    pub train: TrainArgs,
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub checkpoint: CheckpointArgs,
    #[command(flatten)]
    pub lanes: LanesArgs,
    /// Start every trial from these weights (trial k from row k) instead of zeros: the output of
    /// `facl transfer`, or a finished run to continue.
    #[arg(long, value_name = "WEIGHTS")]
    pub init: Option<PathBuf>,
}

pub fn main(args: RunArgs) -> Result<()> {
    args.train.set_threads()?;
    let task = args.train.task.load_task(&args.config, "facl run")?;
    let out = args.out.output(&args.config);
    let mut engine = args.train.engine();
    engine.gpu = args.lanes.apply(&args.config, &task, engine.gpu)?;
    let finished = runs::run_task(
        &args.config,
        &task,
        args.init.as_deref(),
        &engine,
        &out,
        &args.checkpoint.checkpointing(),
        &Display::new(&args.train.display),
    )?;
    let Finished::Ran(ran) = finished else {
        completed(&out);
        return Ok(());
    };
    let training = &ran.training;
    if let Some(note) = &training.note {
        eprintln!("note: {note}");
    }
    let run = task.run();
    print(&format!(
        "{} trials × {} episodes on {} in {:.2} s ({:.2} M agent-steps/s) → {}\n",
        run.trials,
        run.episodes,
        training.backend,
        training.wall.as_secs_f64(),
        ran.agent_steps as f64 / training.wall.as_secs_f64() / 1e6,
        out.dir.display()
    ));
    print(&summary::table(&task, &training.results));
    if let Some(lines) = controls::straight_lines(&task)? {
        print(&format!(
            "references, without noise from the first {} starts:\n{}",
            controls::REFERENCE_EPISODES.min(run.episodes),
            controls::straight_lines_text(&lines)
        ));
    }
    for d in &ran.diverged {
        eprintln!(
            "warning: trial {} diverged (learner {}, episode {}, step {}); it was stopped",
            d.trial, d.learner, d.episode, d.step
        );
    }
    Ok(())
}
