//! `facl run CONFIG`: train every trial of one task.

use std::path::PathBuf;

use clap::Args;

use super::{CheckpointArgs, OutArgs, TrainArgs, json_error, print, progress_bar};
use crate::checkpoint::{self, Preemption, Stage};
use crate::engine::TrialJob;
use crate::error::{NamedBy, Result};
use crate::output::{self, episodes, run_info, weights};
use crate::summary;
use crate::train;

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
    /// Start every trial from these weights (trial k from row k) instead of zeros: the output of
    /// `facl transfer`, or a finished run to continue.
    #[arg(long, value_name = "WEIGHTS")]
    pub init: Option<PathBuf>,
}

pub fn main(args: RunArgs) -> Result<()> {
    args.train.set_threads()?;
    let task = args.train.task.load_task(&args.config, "facl run")?;
    let run = task.run();
    let trials = run.trials as usize;
    // Opened before the output directory is prepared: `--force` empties it, and `--init` may
    // name the weights of the run being continued there (an open file stays readable).
    let initial = match &args.init {
        Some(path) => Some(
            weights::WeightReader::open(path)
                .map_err(|e| e.named_by(NamedBy::Arg("--init")))?
                .starts_for(&task)?,
        ),
        None => None,
    };
    let rows: Vec<_> = (0..trials)
        .map(|k| initial.as_ref().map(|starts| starts.row(k)))
        .collect();
    let jobs: Vec<TrialJob> = (0..run.trials)
        .map(|trial| TrialJob {
            initial: rows[trial as usize]
                .as_ref()
                .map(|row| row as &dyn crate::engine::StartWeights),
            ..TrialJob::new(&task, trial)
        })
        .collect();
    let dir = args.out.dir(&args.config);
    let needed = weights::Schema::of(&task, trials).0.file_bytes()?
        + episodes::estimated_bytes(&task, trials as u64 * run.episodes as u64, false)
        + args.checkpoint.checkpoint_bytes(&task, trials)?
        + output::SMALL_FILES_BYTES;
    train::check_memory(&jobs, train::EngineMemory::least())?;
    output::check_space(&dir, args.out.force, needed)?;
    // Caught before the directory exists, so a signal that finds a run directory always
    // finds a run that saves its checkpoint and exits 75.
    let preemption = Preemption::install()?;
    if !args.checkpoint.open_dir(&dir, args.out.force)? {
        return Ok(());
    }
    let stage = Stage {
        name: "run",
        task: &task,
        identity: serde_json::Map::from_iter([
            ("version".into(), env!("CARGO_PKG_VERSION").into()),
            (
                "task".into(),
                serde_json::to_value(&task.spec).map_err(json_error)?,
            ),
            (
                "init".into(),
                serde_json::to_value(&args.init).map_err(json_error)?,
            ),
        ]),
        keep_when_done: false,
    };
    let bar = progress_bar(run.trials as u64 * run.episodes as u64, "train");
    let training = checkpoint::train_stage(
        &stage,
        &jobs,
        args.train.backend,
        &args.train.gpu_options(),
        &args.checkpoint.checkpoints(&dir, &preemption),
        &|n| bar.inc(n),
    );
    bar.finish_and_clear();
    let training = training?;
    if let Some(note) = &training.note {
        eprintln!("facl: note: {note}");
    }

    let condition = episodes::Condition {
        name: None,
        task: &task,
        results: &training.results,
    };
    episodes::write(&dir.join("episodes.csv"), &[condition])?;
    weights::write(
        &dir.join("weights.safetensors"),
        &task,
        &training
            .results
            .iter()
            .map(|r| r.weights.as_slice())
            .collect::<Vec<_>>(),
    )?;
    let diverged = summary::diverged(None, &training.results);
    let agent_steps = training.agent_steps(&jobs);
    run_info::RunInfo::of_this_command(
        &args.config,
        &task.spec,
        run.seed,
        run_info::Ran {
            backend: training.backend.to_string(),
            adapter: training.adapter.clone(),
            backend_note: training.note.clone(),
            wall_seconds: training.wall.as_secs_f64(),
            agent_steps,
        },
        diverged.clone(),
    )
    .save(&dir.join(run_info::RUN_INFO))?;
    output::complete_run_dir(&dir)?;

    print(&format!(
        "{} trials × {} episodes on {} in {:.2} s ({:.2} M agent-steps/s) → {}\n",
        run.trials,
        run.episodes,
        training.backend,
        training.wall.as_secs_f64(),
        agent_steps as f64 / training.wall.as_secs_f64() / 1e6,
        dir.display()
    ));
    print(&summary::table(&task, &training.results));
    for d in &diverged {
        eprintln!(
            "facl: warning: trial {} diverged (learner {}, episode {}, step {}); it was stopped",
            d.trial, d.learner, d.episode, d.step
        );
    }
    Ok(())
}
