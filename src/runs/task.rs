//! Train every trial of one task into a directory: `episodes.csv`, `weights.safetensors`,
//! `run.json`.

use std::path::Path;

use super::{Checkpointing, Engine, Finished, Output, Progress, ran, to_json};
use crate::checkpoint::{self, Preemption, Stage};
use crate::config::Task;
use crate::engine::{StartWeights, TrialJob};
use crate::error::{NamedBy, Result};
use crate::output::run_info::{self, DivergedTrial, RunInfo};
use crate::output::{Command, OutDir, episodes, weights};
use crate::study::{Outputs, Study};
use crate::summary;
use crate::train::{self, Training};

/// What a task run trained.
pub struct TaskRun {
    pub training: Training,
    pub agent_steps: u64,
    pub diverged: Vec<DivergedTrial>,
}

/// Trains `task` (its trial k from row k of the weights file `init`, else from zeros) into
/// `out`, with checkpoints as `checkpointing` says.
pub fn run_task(
    config: &Path,
    task: &Task,
    init: Option<&Path>,
    engine: &Engine,
    out: &Output,
    checkpointing: &Checkpointing,
    progress: &dyn Progress,
) -> Result<Finished<TaskRun>> {
    // From the counts, before anything that grows with them is built.
    train::check_counts(
        &train::TrialCounts::of(task),
        train::EngineMemory::before(engine.backend),
    )?;
    let run = task.run();
    let trials = run.trials as usize;
    // Opened before the output directory is prepared: `force` empties it, and `init` may name
    // the weights of the run being continued there (an open file stays readable).
    let initial = match init {
        Some(path) => Some(
            weights::WeightReader::open_input(path, NamedBy::Arg("--init"))?.starts_for(task)?,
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
                .map(|row| row as &dyn StartWeights),
            ..TrialJob::new(task, trial)
        })
        .collect();
    let mut outputs = Outputs::new();
    outputs.add(
        "weights.safetensors",
        weights::Schema::of(task, trials).0.file_bytes()?,
    );
    outputs.add(
        "episodes.csv",
        episodes::estimated_bytes(task, trials as u64 * run.episodes as u64, false),
    );
    checkpointing.plan(&mut outputs, "run", task, trials)?;
    let study = Study {
        command: Command::Run,
        identity: serde_json::json!({"task": to_json(&task.spec)?, "init": to_json(&init)?}),
        total_episodes: u64::from(run.trials) * u64::from(run.episodes),
        outputs,
        entries: &[],
        work_missing: false,
    };
    let Some(opened) = study.open(&out.dir, out.force, checkpointing.resume)? else {
        return Ok(Finished::AlreadyComplete);
    };
    let ran = train_into(
        &opened.dir,
        config,
        task,
        init,
        &jobs,
        engine,
        checkpointing,
        &opened.preemption,
        progress,
    );
    opened.close(ran).map(Finished::Ran)
}

/// Trains `jobs` (every trial of `task`) with checkpoints in `dir` and writes the run's files.
#[allow(clippy::too_many_arguments)]
fn train_into(
    dir: &OutDir,
    config: &Path,
    task: &Task,
    init: Option<&Path>,
    jobs: &[TrialJob],
    engine: &Engine,
    checkpointing: &Checkpointing,
    preemption: &Preemption,
    progress: &dyn Progress,
) -> Result<TaskRun> {
    let run = task.run();
    let stage = Stage {
        name: "run",
        task,
        identity: serde_json::Map::from_iter([
            ("version".into(), env!("CARGO_PKG_VERSION").into()),
            ("task".into(), to_json(&task.spec)?),
            ("init".into(), to_json(&init)?),
        ]),
        keep_when_done: false,
    };
    super::device_layout(jobs, engine, progress);
    progress.start("train", run.trials as u64 * run.episodes as u64);
    let training = checkpoint::train_stage(
        &stage,
        jobs,
        engine.backend,
        &engine.gpu,
        &checkpointing.checkpoints(dir, preemption, &|line| progress.note(line)),
        &|n| progress.advance("train", n),
    );
    progress.finish();
    let training = training?;
    let condition = episodes::ConditionRows {
        name: None,
        task,
        results: &training.results,
    };
    episodes::write(&dir.file("episodes.csv")?, &[condition])?;
    let trial_weights: Vec<_> = training
        .results
        .iter()
        .map(|r| r.weights.as_slice())
        .collect();
    weights::write(&dir.file("weights.safetensors")?, task, &trial_weights)?;
    let diverged = summary::diverged(None, &training.results);
    let agent_steps = training.agent_steps(jobs);
    RunInfo::of_this_command(
        config,
        &task.resolved_spec(),
        run.seed,
        ran(&training, training.wall.as_secs_f64(), agent_steps),
        diverged.clone(),
    )
    .save(&dir.file(run_info::RUN_INFO)?)?;
    Ok(TaskRun {
        training,
        agent_steps,
        diverged,
    })
}
