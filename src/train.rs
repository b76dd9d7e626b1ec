//! Trains a set of trial jobs on the chosen backend and says what ran them.

use std::time::{Duration, Instant};

use crate::config::Task;
use crate::engine::gpu::{self, AdapterReport, Gpu, GpuOptions};
use crate::engine::{EpisodeRecord, TrialJob, TrialResult, cpu};
use crate::error::{Error, Result};
use crate::games::Body;
use crate::text::{self, counted, grouped};

/// Which engine trains the trials.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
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
pub fn trial_record_bytes(task: &Task) -> u64 {
    let game = task.game.as_game();
    let per_episode = size_of::<EpisodeRecord>()
        + size_of::<f32>() * (task.learners.len() + game.distance_names().len())
        + size_of::<Body>() * game.bodies().len();
    per_episode as u64 * task.run().episodes as u64
}

/// The program itself, its libraries and the allocator's slack, measured as the peak resident
/// set of a run whose weights are negligible (pursuit 1v1, 4 trials: 9 MiB on the CPU path,
/// 120 MiB on the GPU path with lavapipe), with room to spare.
const PROGRAM_BYTES: u64 = 48 << 20;
const GPU_PROGRAM_BYTES: u64 = 192 << 20;

/// The engine a memory estimate is for.
#[derive(Clone, Copy, Debug)]
pub enum EngineMemory {
    /// The CPU path, with this many worker threads.
    Cpu { threads: usize },
    /// The GPU path; `host_device_bytes` is what one batch's device buffers take of host memory
    /// (a software adapter's device memory is host memory; a GPU's is not: 0).
    Gpu { host_device_bytes: u64 },
}

impl EngineMemory {
    /// The least any engine needs: the CPU path on one thread. Checked before anything is
    /// written; training checks again for the engine that runs.
    pub fn least() -> Self {
        Self::Cpu { threads: 1 }
    }

    /// The CPU path on the threads of the current rayon pool.
    pub fn cpu() -> Self {
        Self::Cpu {
            threads: rayon::current_num_threads(),
        }
    }

    /// The GPU path on `gpu`: a software adapter holds a batch's weights in host memory, at
    /// most every weight binding full.
    pub fn gpu(gpu: &Gpu) -> Self {
        let batch = gpu::plan::WEIGHT_BINDINGS * gpu.limits.max_storage_buffer_binding_size;
        Self::Gpu {
            host_device_bytes: if gpu.is_cpu() { batch } else { 0 },
        }
    }
}

/// The peak resident memory of training a set of jobs and writing their results: every trial's
/// weights and episode records (held until written; files are written from them, a trial at a
/// time), and what does not grow with the trials: the engine's working copies (a trial's start
/// being built, a finished trial's table being handed over), staging, and the program.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemoryNeed {
    /// Weights and records of every job.
    pub trials_bytes: u64,
    /// Weights and records of the largest job.
    pub per_trial: u64,
    /// What does not grow with the trials.
    pub fixed: u64,
}

impl MemoryNeed {
    pub fn of(jobs: &[TrialJob], engine: EngineMemory) -> Self {
        let trial = |job: &TrialJob| trial_weight_bytes(job.task) + trial_record_bytes(job.task);
        let trials_bytes = jobs.iter().map(trial).sum();
        let per_trial = jobs.iter().map(trial).max().unwrap_or(0);
        let largest_weights = jobs
            .iter()
            .map(|job| trial_weight_bytes(job.task))
            .max()
            .unwrap_or(0);
        let fixed = fixed_bytes(engine, largest_weights, jobs.len(), weight_bytes(jobs));
        Self {
            trials_bytes,
            per_trial,
            fixed,
        }
    }

    pub fn peak(&self) -> u64 {
        self.trials_bytes + self.fixed
    }

    /// The most trials like the largest that fit in `available` bytes.
    pub fn trials_fitting(&self, available: u64) -> u64 {
        available.saturating_sub(self.fixed) / self.per_trial.max(1)
    }
}

/// The part of `MemoryNeed` that does not grow with the trials, for `jobs` jobs holding
/// `weights` bytes of weights, the largest trial `largest_weights`.
pub fn fixed_bytes(engine: EngineMemory, largest_weights: u64, jobs: usize, weights: u64) -> u64 {
    match engine {
        // Each running batch builds one trial's start (read or mapped, then laid out) or hands
        // one finished table over at a time.
        EngineMemory::Cpu { threads } => {
            PROGRAM_BYTES + 2 * largest_weights * threads.min(jobs) as u64
        }
        EngineMemory::Gpu { host_device_bytes } => {
            GPU_PROGRAM_BYTES
                + 2 * gpu::WEIGHT_STAGING_BYTES
                + 2 * largest_weights
                + host_device_bytes.min(weights)
        }
    }
}

/// Refuses, before allocating, a set of jobs whose peak memory (`MemoryNeed`) on `engine`
/// exceeds the memory available.
pub fn check_memory(jobs: &[TrialJob], engine: EngineMemory) -> Result<()> {
    let (Some(first), Some(available)) = (jobs.first(), available_memory()) else {
        return Ok(());
    };
    let need = MemoryNeed::of(jobs, engine);
    if need.peak() > available {
        let records: u64 = jobs.iter().map(|job| trial_record_bytes(job.task)).sum();
        let weights = weight_bytes(jobs);
        return Err(Error::bad_input(
            &first.task.file,
            if records > weights {
                "run.episodes"
            } else {
                "run.trials"
            },
            format!(
                "{} of {} episodes need {} ({} of weights, {} of episode records, {} of working memory) but {} are available; at most {} such trials fit",
                counted(jobs.len(), "trial"),
                grouped(u64::from(first.task.run().episodes)),
                text::bytes(need.peak()),
                text::bytes(weights),
                text::bytes(records),
                text::bytes(need.fixed),
                text::bytes(available),
                grouped(need.trials_fitting(available))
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
    let start = Instant::now();
    let on_cpu = |note: Option<String>| -> Result<Training> {
        check_memory(jobs, EngineMemory::cpu())?;
        Ok(Training {
            results: cpu::run(jobs, progress)?,
            backend: Backend::Cpu,
            adapter: None,
            note,
            wall: start.elapsed(),
        })
    };
    let on_gpu = |gpu: &Gpu| -> Result<Training> {
        check_memory(jobs, EngineMemory::gpu(gpu))?;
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
        Backend::Cpu => on_cpu(None),
        Backend::Gpu => on_gpu(&Gpu::open()?),
        Backend::Auto => match Gpu::open() {
            // A software adapter (lavapipe, llvmpipe) runs on the same cores, far slower.
            Ok(gpu) if gpu.is_cpu() => on_cpu(Some(format!(
                "the only adapter is the software one `{}`; trained on the CPU path (--backend gpu uses it)",
                gpu.report.name
            ))),
            Ok(gpu) => match too_little_for_the_gpu(
                &gpu.target(),
                jobs,
                gpu_options,
                rayon::current_num_threads(),
            ) {
                Some(why) => on_cpu(Some(why)),
                None => on_gpu(&gpu).or_else(|e| {
                    on_cpu(Some(format!(
                        "the GPU path failed ({e}); trained on the CPU path"
                    )))
                }),
            },
            Err(e) => on_cpu(Some(format!(
                "no usable GPU ({e}); trained on the CPU path"
            ))),
        },
    }
}

/// The engine `backend` settles on wherever that does not depend on the jobs: `auto` without a
/// hardware GPU is the CPU path, so a sweep started with `auto` there resumes with `cpu` (and
/// the other way round); with a hardware GPU `auto` still chooses per batch of jobs.
pub fn settled(backend: Backend) -> Backend {
    match backend {
        Backend::Auto if Gpu::open().is_ok_and(|gpu| !gpu.is_cpu()) => Backend::Auto,
        Backend::Auto => Backend::Cpu,
        other => other,
    }
}

/// Why `jobs` should train on the CPU path (of `cpu_threads` threads) although a hardware GPU,
/// `target`, is there: its plan would keep fewer invocations busy than the CPU path has SIMD
/// lanes (`cpu::LANES` per thread). A GPU invocation steps a trial no faster than a CPU lane,
/// so with fewer of them the GPU cannot win (10 trials of 1v1 are 80 invocations on a GPU,
/// against 128 lanes on 16 cores).
fn too_little_for_the_gpu(
    target: &gpu::profile::Target,
    jobs: &[TrialJob],
    options: &GpuOptions,
    cpu_threads: usize,
) -> Option<String> {
    let plans = gpu::describe(target, jobs, options).ok()?;
    let busy: usize = plans.iter().map(|p| p.trials * p.lanes_per_trial).sum();
    let cpu_lanes = cpu_threads * cpu::LANES;
    (busy < cpu_lanes).then(|| {
        format!(
            "the GPU `{}` would keep {busy} invocations busy, fewer than the CPU path's {cpu_lanes} SIMD lanes; trained on the CPU path (--backend gpu uses the GPU)",
            target.name
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_leaves_a_gpu_that_would_run_fewer_lanes_than_the_cpu() {
        let h100 = gpu::profile::named("h100").unwrap().target();
        let task = |config: &str, trials: u32| {
            let mut spec = Task::load(std::path::Path::new(config)).unwrap().spec;
            spec.run.trials = trials;
            Task::from_spec(std::path::Path::new(config), spec).unwrap()
        };
        let options = GpuOptions::default();
        let verdict = |task: &Task, threads| {
            too_little_for_the_gpu(&h100, &TrialJob::every_trial(task), &options, threads)
        };
        // 10 trials of 1v1: 80 invocations (8 lanes each) against 128 lanes on 16 threads.
        let few = task("configs/pursuit_1v1.toml", 10);
        let why = verdict(&few, 16).expect("the CPU path");
        assert!(
            why.contains("keep 80 invocations busy, fewer than the CPU path's 128"),
            "{why}"
        );
        assert_eq!(verdict(&few, 8), None);
        // 64 trials of 1v1 (512 invocations) and 10 of 1v3 (1,280) go to the GPU.
        assert_eq!(verdict(&task("configs/pursuit_1v1.toml", 64), 16), None);
        assert_eq!(verdict(&task("configs/pursuit_1v3.toml", 10), 16), None);
    }
}
