//! A transfer study into a directory: the source, FRT and both target conditions, each
//! condition's episodes and weights, `metrics.json`, the figures, `report.md` and `run.json`.

use std::path::Path;

use super::{Checkpointing, Engine, Finished, Output, Progress, to_json};
use crate::config::Task;
use crate::controls;
use crate::engine::{TrialJob, TrialResult};
use crate::error::{Error, Result};
use crate::experiment::{self, Experiment, ExperimentResults};
use crate::output::run_info::{DivergedTrial, Ran};
use crate::output::{self, Command, OutDir, episodes, weights, write_atomic};
use crate::report;
use crate::study::{Opened, Outputs, Record, Study, Work};
use crate::summary;

/// What a transfer study trained and found.
pub struct ExperimentRun {
    pub results: ExperimentResults,
    /// Both stages: the source, then both target conditions.
    pub wall_seconds: f64,
    pub agent_steps: u64,
    pub diverged: Vec<DivergedTrial>,
}

/// Writes one condition's `episodes.csv` and `weights.safetensors` into `dir` (made if missing),
/// as `facl run` writes a run's.
pub fn write_condition(dir: &Path, task: &Task, results: &[TrialResult]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let condition = episodes::ConditionRows {
        name: None,
        task,
        results,
    };
    episodes::write(&dir.join("episodes.csv"), &[condition])?;
    let trials: Vec<_> = results.iter().map(|r| r.weights.as_slice()).collect();
    weights::write(&dir.join("weights.safetensors"), task, &trials)
}

/// What an experiment writes: each condition's weights and episodes, the target's episodes again
/// in the combined `episodes.csv`, the figures, the reports and its stages' checkpoints.
fn planned_outputs(exp: &Experiment, checkpointing: &Checkpointing) -> Result<Outputs> {
    let mut outputs = Outputs::new();
    let controls = exp.spec.controls.conditions();
    let targets = ["frt", "scratch"]
        .into_iter()
        .chain(controls.iter().map(|c| c.name()))
        .map(|name| (name, &exp.target));
    for (name, task) in std::iter::once(("source", &exp.source)).chain(targets) {
        let run = task.run();
        let weights = weights::Schema::of(task, run.trials as usize).0;
        outputs.add(format!("{name}/weights.safetensors"), weights.file_bytes()?);
        let episodes = run.trials as u64 * run.episodes as u64;
        outputs.add(
            format!("{name}/episodes.csv"),
            episodes::estimated_bytes(task, episodes, false),
        );
    }
    let target = exp.target.run();
    let target_episodes =
        exp.target_conditions() as u64 * target.trials as u64 * target.episodes as u64;
    outputs.add(
        "episodes.csv",
        episodes::estimated_bytes(&exp.target, target_episodes, true),
    );
    // Learning curves, outcome rates, and the trajectories of the plotted episodes in each
    // condition.
    outputs.figures(3 + 3 * exp.plot_episodes.len() as u64);
    let trials = exp.source.run().trials as usize;
    // The source's checkpoint is kept when it finishes, interval or not: the target builds on it.
    outputs.add(
        format!("{}/source", output::CHECKPOINT_DIR),
        crate::checkpoint::estimated_bytes(&exp.source, trials)?,
    );
    checkpointing.plan(
        &mut outputs,
        "target",
        &exp.target,
        exp.target_conditions() * trials,
    )?;
    Ok(outputs)
}

/// Runs `exp` into `out`, with checkpoints stage by stage as `checkpointing` says.
pub fn run_experiment(
    exp: &Experiment,
    engine: &Engine,
    out: &Output,
    checkpointing: &Checkpointing,
    progress: &dyn Progress,
) -> Result<Finished<ExperimentRun>> {
    let work = ExperimentWork {
        exp,
        engine,
        checkpointing,
        progress,
    };
    super::run(&work, out, checkpointing)
}

/// A transfer study as a study: the source stage, FRT and the target conditions' stage, each
/// condition's files, the combined episodes, metrics, figures and report.
struct ExperimentWork<'a> {
    exp: &'a Experiment,
    engine: &'a Engine,
    checkpointing: &'a Checkpointing,
    progress: &'a dyn Progress,
}

/// An experiment's configuration as resolved: its file and both tasks.
#[derive(serde::Serialize)]
struct Configs<'a> {
    experiment: &'a experiment::ExperimentFile,
    source: crate::config::TaskFile,
    target: crate::config::TaskFile,
}

impl<'a> Work for ExperimentWork<'a> {
    type Prepared = ();
    type Trained = ExperimentRun;
    type Ran = ExperimentRun;
    type Config = Configs<'a>;

    fn check_memory(&self) -> Result<()> {
        self.exp
            .check_memory(crate::train::EngineMemory::before(self.engine.backend))
    }

    fn prepare(&self) -> Result<(Study, ())> {
        let exp = self.exp;
        let (source_run, target_run) = (exp.source.run(), exp.target.run());
        let study = Study {
            command: Command::Experiment,
            identity: serde_json::json!({
                "experiment": to_json(&exp.spec)?,
                "source": to_json(&exp.source.spec)?,
                "target": to_json(&exp.target.spec)?,
            }),
            total_episodes: u64::from(source_run.trials) * u64::from(source_run.episodes)
                + exp.target_conditions() as u64
                    * u64::from(target_run.trials)
                    * u64::from(target_run.episodes),
            outputs: planned_outputs(exp, self.checkpointing)?,
            entries: &[],
            work_missing: false,
        };
        Ok((study, ()))
    }

    fn train(&self, opened: &Opened, (): ()) -> Result<(ExperimentRun, Record<Configs<'a>>)> {
        let Self {
            exp,
            engine,
            checkpointing,
            progress,
        } = *self;
        let dir = &opened.dir;
        let (source_run, target_run) = (exp.source.run(), exp.target.run());
        // The target conditions train side by side, the larger stage: its layout is what -v shows.
        let target_jobs: Vec<TrialJob> =
            std::iter::repeat_n(TrialJob::every_trial(&exp.target), exp.target_conditions())
                .flatten()
                .collect();
        super::device_layout(&target_jobs, engine, progress);
        progress.start(
            "source",
            source_run.trials as u64 * source_run.episodes as u64,
        );
        progress.start(
            "target",
            exp.target_conditions() as u64 * target_run.trials as u64 * target_run.episodes as u64,
        );
        let results = experiment::run_with(
            exp,
            engine.backend,
            &engine.gpu,
            Some(&checkpointing.checkpoints(opened, &|line| progress.note(line))),
            &|stage, n| progress.advance(stage, n),
        );
        progress.finish();
        let results = results?;

        write_condition(&dir.file("source")?, &exp.source, &results.source.results)?;
        write_condition(&dir.file("frt")?, &exp.target, &results.transfer)?;
        write_condition(&dir.file("scratch")?, &exp.target, &results.scratch)?;
        // A frozen control's weights are those of β0 = 0 training: the task's layout all the same.
        for (control, trials) in &results.controls {
            write_condition(&dir.file(control.name())?, &exp.target, trials)?;
        }
        let mut conditions = vec![("frt", &results.transfer), ("scratch", &results.scratch)];
        conditions.extend(results.controls.iter().map(|(c, t)| (c.name(), t)));
        let conditions: Vec<episodes::ConditionRows> = conditions
            .into_iter()
            .map(|(name, results)| episodes::ConditionRows {
                name: Some(name),
                task: &exp.target,
                results,
            })
            .collect();
        episodes::write(&dir.file("episodes.csv")?, &conditions)?;
        if let Some(references) = references_json(exp, &results) {
            write_atomic(&dir.file("references.json")?, |out| {
                out.write_all(&references)
            })?;
        }

        let json = serde_json::to_vec_pretty(&results.report)
            .map_err(|e| Error::Run(format!("JSON: {e}")))?;
        write_atomic(&dir.file("metrics.json")?, |out| out.write_all(&json))?;
        report::experiment::write(dir, exp, &results)?;

        let mut diverged = summary::diverged(Some("source"), &results.source.results);
        diverged.extend(summary::diverged(Some("frt"), &results.transfer));
        diverged.extend(summary::diverged(Some("scratch"), &results.scratch));
        for (control, trials) in &results.controls {
            diverged.extend(summary::diverged(Some(control.name()), trials));
        }
        let wall_seconds = (results.source.wall + results.target_wall).as_secs_f64();
        let agent_steps = results.target_agent_steps
            + results
                .source
                .results
                .iter()
                .flat_map(|r| &r.episodes)
                .map(|e| e.steps as u64)
                .sum::<u64>()
                * exp.source.learners.len() as u64;
        let configs = Configs {
            experiment: &exp.spec,
            source: exp.source.resolved_spec(),
            target: exp.target.resolved_spec(),
        };
        let record = Record {
            config_file: exp.file.clone(),
            config: configs,
            seed: target_run.seed,
            ran: Ran {
                backend: results.target_backend.to_string(),
                adapter: results.source.adapter.clone(),
                backend_note: results.source.note.clone(),
                wall_seconds,
                agent_steps,
            },
            diverged: diverged.clone(),
        };
        let run = ExperimentRun {
            results,
            wall_seconds,
            agent_steps,
            diverged,
        };
        Ok((run, record))
    }

    fn finish(&self, _: &OutDir, run: ExperimentRun) -> Result<ExperimentRun> {
        Ok(run)
    }
}

/// `references.json`: the target's straight lines and the no-learning control's last window,
/// where the experiment has them.
fn references_json(exp: &Experiment, results: &ExperimentResults) -> Option<Vec<u8>> {
    let outcomes = exp.target.game.as_game().outcomes();
    let no_learning = results.no_learning_windows(exp).map(|[frt, scratch]| {
        serde_json::json!({
            "beta0": 0.0,
            "last_episodes": exp.spec.metrics.window,
            "frt": controls::window_json(&frt, outcomes),
            "scratch": controls::window_json(&scratch, outcomes),
        })
    });
    if no_learning.is_none() && results.straight_lines.is_none() {
        return None;
    }
    serde_json::to_vec_pretty(&serde_json::json!({
        "straight_lines": results.straight_lines,
        "no_learning": no_learning,
    }))
    .ok()
}
