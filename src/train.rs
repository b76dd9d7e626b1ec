//! Trains a set of trial jobs on the chosen backend and says what ran them.

use std::time::{Duration, Instant};

use crate::config::Task;
use crate::engine::gpu::{self, AdapterReport, Gpu, GpuOptions};
use crate::engine::{EpisodeRecord, TrialJob, TrialResult, cpu};
use crate::error::{Error, Result};
use crate::games::Body;

/// Which engine trains the trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// A hardware GPU when wgpu finds one, else the CPU path (saying why).
    Auto,
    Cpu,
    /// The GPU path on whatever adapter wgpu picks, software adapters included.
    Gpu,
}

impl std::fmt::Display for Backend {
    /// The name the command line and `run.json` use (`cpu`, `gpu`, `auto`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use clap::ValueEnum;
        let value = self.to_possible_value().expect("every backend has a name");
        f.write_str(value.get_name())
    }
}

pub struct Training {
    pub results: Vec<TrialResult>,
    /// The engine that ran: `Cpu` or `Gpu`, never `Auto`.
    pub backend: Backend,
    pub adapter: Option<AdapterReport>,
    /// Why `Auto` chose or fell back to the CPU, for the user to see.
    pub note: Option<String>,
    pub wall: Duration,
}

impl Training {
    /// Game steps times learners, summed over every episode: the unit of throughput.
    pub fn agent_steps(&self, jobs: &[TrialJob]) -> u64 {
        self.results
            .iter()
            .zip(jobs)
            .map(|(r, job)| {
                r.episodes.iter().map(|e| e.steps as u64).sum::<u64>()
                    * job.task.learners.len() as u64
            })
            .sum()
    }
}

/// Bytes of weights the jobs hold while they train (critic and actor, f32, every learner).
pub fn weight_bytes(jobs: &[TrialJob]) -> u64 {
    jobs.iter().map(|job| trial_weight_bytes(job.task)).sum()
}

/// Bytes of weights one trial of `task` holds: (actor, critic) per rule of every learner.
pub fn trial_weight_bytes(task: &Task) -> u64 {
    task.learners
        .iter()
        .map(|l| 8 * l.rule_base.rules as u64)
        .sum()
}

/// Memory the operating system says is available, when it says (Linux).
pub fn available_memory() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Bytes one trial's episode records hold once it has run every episode: the record and its
/// returns, distances and final bodies.
fn trial_record_bytes(task: &Task) -> u64 {
    let game = task.game.as_game();
    let per_episode = size_of::<EpisodeRecord>()
        + size_of::<f32>() * (task.learners.len() + game.distance_names().len())
        + size_of::<Body>() * game.bodies().len();
    per_episode as u64 * task.run().episodes as u64
}

/// Refuses, before allocating, a set of jobs whose weights and episode records do not fit in
/// memory.
fn check_memory(jobs: &[TrialJob]) -> Result<()> {
    let (Some(first), Some(available)) = (jobs.first(), available_memory()) else {
        return Ok(());
    };
    let weights = weight_bytes(jobs);
    let records: u64 = jobs.iter().map(|job| trial_record_bytes(job.task)).sum();
    if weights + records > available / 10 * 9 {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        return Err(Error::bad_input(
            &first.task.file,
            if records > weights {
                "run.episodes"
            } else {
                "run.trials"
            },
            format!(
                "{} trials of {} episodes need {:.1} GiB ({:.1} GiB of weights, {:.1} GiB of episode records) but {:.1} GiB of memory is available; run fewer trials or episodes",
                jobs.len(),
                first.task.run().episodes,
                gib(weights + records),
                gib(weights),
                gib(records),
                gib(available)
            ),
        ));
    }
    Ok(())
}

pub fn train(
    jobs: &[TrialJob],
    backend: Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    train_with(jobs, backend, &GpuOptions::default(), progress)
}

pub fn train_with(
    jobs: &[TrialJob],
    backend: Backend,
    gpu_options: &GpuOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    check_memory(jobs)?;
    let start = Instant::now();
    let on_cpu = |note: Option<String>| Training {
        results: cpu::run(jobs, progress),
        backend: Backend::Cpu,
        adapter: None,
        note,
        wall: start.elapsed(),
    };
    let on_gpu = |gpu: &Gpu| -> Result<Training> {
        let results = gpu::run_on(gpu, jobs, progress, gpu_options)?;
        Ok(Training {
            results,
            backend: Backend::Gpu,
            adapter: Some(gpu.report.clone()),
            note: None,
            wall: start.elapsed(),
        })
    };
    match backend {
        Backend::Cpu => Ok(on_cpu(None)),
        Backend::Gpu => on_gpu(&Gpu::open()?),
        Backend::Auto => match Gpu::open() {
            // A software adapter (lavapipe, llvmpipe) runs on the same cores, far slower.
            Ok(gpu) if gpu.report.device_type == "Cpu" => Ok(on_cpu(Some(format!(
                "the only adapter is the software one `{}`; trained on the CPU path (--backend gpu uses it)",
                gpu.report.name
            )))),
            Ok(gpu) => on_gpu(&gpu).or_else(|e| {
                Ok(on_cpu(Some(format!(
                    "the GPU path failed ({e}); trained on the CPU path"
                ))))
            }),
            Err(e) => Ok(on_cpu(Some(format!(
                "no usable GPU ({e}); trained on the CPU path"
            )))),
        },
    }
}
