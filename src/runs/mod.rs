//! A command's whole work on an output directory: train a task (`facl run`), run a transfer study
//! (`facl experiment`), run or resume a sweep's chunks (`facl sweep`), merge a sweep's shards
//! (`facl merge`) and map weights onto another task (`facl transfer`). The first three are a `study::Work` each, stating its memory check, jobs,
//! planned outputs, stages and files, which `study::run` takes in its one order; each returns
//! what was run for the caller to print; the command line only parses its arguments into these
//! calls and prints their results.

mod experiment;
mod merge;
mod sweep;
mod task;
mod transfer;

use std::path::{Path, PathBuf};

pub use experiment::{ExperimentRun, run_experiment, write_condition};
pub use merge::{Merged, merge_shards};
pub use sweep::{SweepRequest, SweepRun, run_sweep};
pub use task::{TaskRun, run_task};
pub use transfer::{Transferred, transfer};

use crate::checkpoint::{Checkpoints, Interval, Preemption};
use crate::config::Task;
use crate::engine::gpu::GpuOptions;
use crate::error::{Error, Result};
use crate::output::{self, run_info::Ran};
use crate::study::{self, Opened, Outputs, Work};
use crate::train::{Backend, Training};

/// Which engine trains, and how the GPU engine runs.
#[derive(Clone, Debug)]
pub struct Engine {
    pub backend: Backend,
    pub gpu: GpuOptions,
}

/// Where a run writes and how it treats what is there.
#[derive(Clone, Debug)]
pub struct Output {
    pub dir: PathBuf,
    /// Empty a non-empty directory facl wrote before starting over.
    pub force: bool,
}

impl Output {
    /// `runs/<config name>` unless a directory is given.
    pub fn for_config(config: &Path, dir: Option<PathBuf>, force: bool) -> Self {
        let dir = dir.unwrap_or_else(|| {
            let stem = config.file_stem().and_then(|s| s.to_str()).unwrap_or("run");
            PathBuf::from("runs").join(stem)
        });
        Self { dir, force }
    }
}

/// Checkpoints of a run, an experiment or a sweep's chunks, and whether to go on from the last one.
#[derive(Clone, Debug, Default)]
pub struct Checkpointing {
    pub every: Option<Interval>,
    pub resume: bool,
    /// What stops the work at its episode ends: SIGTERM and SIGINT caught for the process
    /// (`None`, the command line's), or this flag, which a library caller raises itself (an
    /// embedding interpreter keeps its own signal handlers).
    pub stop: Option<Preemption>,
}

impl Checkpointing {
    /// Plans the checkpoint of the stage `stage` (`jobs` jobs of `task`), which an interval
    /// writes as the stage trains (a signal's checkpoint replaces the work it saves).
    fn plan(&self, outputs: &mut Outputs, stage: &str, task: &Task, jobs: usize) -> Result<()> {
        if self.every.is_some() {
            outputs.add(
                format!("{}/{stage}", output::CHECKPOINT_DIR),
                crate::checkpoint::estimated_bytes(task, jobs)?,
            );
        }
        Ok(())
    }

    fn checkpoints<'a>(
        &self,
        opened: &'a Opened,
        note: &'a (dyn Fn(&str) + Sync),
    ) -> Checkpoints<'a> {
        Checkpoints {
            dir: opened.dir.path(),
            every: self.every,
            resume: self.resume,
            preemption: &opened.preemption,
            record: Some(&opened.dir),
            note,
        }
    }
}

/// Takes `work`'s steps into `out` (`study::run`), resuming as `checkpointing` says.
fn run<W: Work>(work: &W, out: &Output, checkpointing: &Checkpointing) -> Result<Finished<W::Ran>> {
    Ok(
        match study::run(
            work,
            &out.dir,
            out.force,
            checkpointing.resume,
            checkpointing.stop.clone(),
        )? {
            Some(ran) => Finished::Ran(ran),
            None => Finished::AlreadyComplete,
        },
    )
}

/// What a long call shows while it works: stages counted in episodes (bars on a terminal), and
/// lines about the work before it starts.
pub trait Progress: Sync {
    /// A stage of `episodes` episodes will run (`train`, `source`, `target`, `sweep`).
    fn start(&self, stage: &str, episodes: u64);
    /// `episodes` more episodes of `stage` finished.
    fn advance(&self, stage: &str, episodes: u64);
    /// The stage's current status (a sweep's chunk and rate).
    fn status(&self, stage: &str, text: String);
    /// Every stage ended; what is shown of them can go.
    fn finish(&self);
    /// A line about the work: its plan, what a resume finds.
    fn note(&self, line: &str);
    /// A line of detail a user asks for (how the work is laid out on the device).
    fn detail(&self, line: &str);
    /// Something the user should know even when asking for quiet (a file set aside).
    fn warn(&self, line: &str);
    /// Whether `detail` shows anything: a detail that costs work (opening the device to plan
    /// its layout) is made only then.
    fn wants_detail(&self) -> bool {
        false
    }
}

/// The device the GPU path would train on with `engine`, or `None` where the CPU path trains
/// (`--backend cpu`, or `auto` with only a software adapter) or there is no adapter.
fn device_that_trains(engine: &Engine) -> Option<crate::engine::gpu::Gpu> {
    if engine.backend == Backend::Cpu {
        return None;
    }
    let gpu = crate::engine::gpu::Gpu::open().ok()?;
    if engine.backend == Backend::Auto && gpu.is_cpu() {
        return None;
    }
    Some(gpu)
}

/// How `jobs` are laid out on the device that trains them (`-v`), as `facl plan` says it.
fn device_layout(jobs: &[crate::engine::TrialJob], engine: &Engine, progress: &dyn Progress) {
    if !progress.wants_detail() {
        return;
    }
    let Some(gpu) = device_that_trains(engine) else {
        return;
    };
    let Ok(groups) = crate::engine::gpu::describe(&gpu.model(), jobs, &engine.gpu) else {
        return;
    };
    progress.detail(&format!("device: {}", gpu.report.name));
    for line in groups
        .iter()
        .flat_map(|g| g.describe().lines().map(String::from).collect::<Vec<_>>())
    {
        progress.detail(&line);
    }
}

/// Shows nothing: for library callers and tests.
pub struct Silent;

impl Progress for Silent {
    fn start(&self, _: &str, _: u64) {}
    fn advance(&self, _: &str, _: u64) {}
    fn status(&self, _: &str, _: String) {}
    fn finish(&self) {}
    fn note(&self, _: &str) {}
    fn detail(&self, _: &str) {}
    fn warn(&self, _: &str) {}
}

/// A run or an experiment, unless the directory already held the completed one (a resume of a
/// finished run leaves it as it is).
pub enum Finished<T> {
    Ran(T),
    AlreadyComplete,
}

/// What trained a run, for its `run.json`: `training`'s engine, adapter and note, with the
/// wall time and agent-steps of the whole run (an experiment's stages summed).
fn ran(training: &Training, wall_seconds: f64, agent_steps: u64) -> Ran {
    Ran {
        backend: training.backend.to_string(),
        adapter: training.adapter.clone(),
        backend_note: training.note.clone(),
        wall_seconds,
        agent_steps,
    }
}

fn to_json(value: &impl serde::Serialize) -> Result<serde_json::Value> {
    serde_json::to_value(value).map_err(|e| Error::Run(format!("JSON: {e}")))
}
