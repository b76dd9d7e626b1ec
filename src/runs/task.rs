//! Train every trial of one task into a directory: `episodes.csv`, `weights.safetensors`,
//! `run.json`.

use std::path::Path;

use super::{Checkpointing, Engine, Finished, Output, Progress, ran, to_json};
use crate::checkpoint::{self, Stage};
use crate::config::{Task, TaskFile};
use crate::engine::{StartWeights, TrialJob};
use crate::error::{NamedBy, Result};
use crate::output::run_info::DivergedTrial;
use crate::output::weights::FileStarts;
use crate::output::{Command, OutDir, episodes, weights};
use crate::study::{Opened, Outputs, Record, Study, Work};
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
    let work = TaskWork {
        config,
        task,
        init,
        engine,
        checkpointing,
        progress,
    };
    super::run(&work, out, checkpointing)
}

/// A run as a study: one stage of every trial of one task, its episodes and weights.
struct TaskWork<'a> {
    config: &'a Path,
    task: &'a Task,
    init: Option<&'a Path>,
    engine: &'a Engine,
    checkpointing: &'a Checkpointing,
    progress: &'a dyn Progress,
}

impl Work for TaskWork<'_> {
    /// The weights of `--init`.
    type Prepared = Option<FileStarts>;
    type Trained = TaskRun;
    type Ran = TaskRun;
    type Config = TaskFile;

    fn check_memory(&self) -> Result<()> {
        train::check_counts(
            &train::TrialCounts::of(self.task),
            train::EngineMemory::before(self.engine.backend),
        )
    }

    fn prepare(&self) -> Result<(Study, Option<FileStarts>)> {
        let (task, init) = (self.task, self.init);
        let run = task.run();
        let trials = run.trials as usize;
        // Opened before the output directory is prepared: `force` empties it, and `init` may
        // name the weights of the run being continued there (an open file stays readable).
        let initial = match init {
            Some(path) => Some(
                weights::WeightReader::open_input(path, NamedBy::Arg("--init"))?
                    .starts_for(task)?,
            ),
            None => None,
        };
        let mut outputs = Outputs::new();
        outputs.add(
            "weights.safetensors",
            weights::Schema::of(task, trials).0.file_bytes()?,
        );
        outputs.add(
            "episodes.csv",
            episodes::estimated_bytes(task, trials as u64 * run.episodes as u64, false),
        );
        self.checkpointing.plan(&mut outputs, "run", task, trials)?;
        let study = Study {
            command: Command::Run,
            identity: serde_json::json!({"task": to_json(&task.spec)?, "init": to_json(&init)?}),
            total_episodes: u64::from(run.trials) * u64::from(run.episodes),
            outputs,
            entries: &[],
            work_missing: false,
        };
        Ok((study, initial))
    }

    fn train(
        &self,
        opened: &Opened,
        initial: Option<FileStarts>,
    ) -> Result<(TaskRun, Record<TaskFile>)> {
        let Self {
            config,
            task,
            init,
            engine,
            checkpointing,
            progress,
        } = *self;
        let run = task.run();
        let rows: Vec<_> = (0..run.trials as usize)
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
        super::device_layout(&jobs, engine, progress);
        progress.start("train", run.trials as u64 * run.episodes as u64);
        let training = checkpoint::train_stage(
            &stage,
            &jobs,
            engine.backend,
            &engine.gpu,
            &checkpointing.checkpoints(opened, &|line| progress.note(line)),
            &|n| progress.advance("train", n),
        );
        progress.finish();
        let training = training?;
        let dir = &opened.dir;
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
        let agent_steps = training.agent_steps(&jobs);
        let record = Record {
            config_file: config.to_path_buf(),
            config: task.resolved_spec(),
            seed: run.seed,
            ran: ran(&training, training.wall.as_secs_f64(), agent_steps),
            diverged: diverged.clone(),
        };
        let run = TaskRun {
            training,
            agent_steps,
            diverged,
        };
        Ok((run, record))
    }

    fn finish(&self, _: &OutDir, run: TaskRun) -> Result<TaskRun> {
        Ok(run)
    }
}
