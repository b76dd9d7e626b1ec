//! Trains a set of trial jobs on the chosen backend and says what ran them.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::config::Task;
use crate::engine::gpu::{self, AdapterReport, Gpu, GpuOptions};
use crate::engine::{EpisodeRecord, TrialJob, TrialResult, cpu};
use crate::error::{Error, KeyError, Result};
use crate::games::Body;
use crate::text::{self, counted, grouped};

/// Which engine trains the trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// A hardware GPU when wgpu finds one, else the CPU path (saying why).
    Auto,
    /// The CPU path.
    Cpu,
    /// The GPU path on whatever adapter wgpu picks, software adapters included.
    Gpu,
}

impl Backend {
    /// Every backend, in the order the command line lists them.
    pub const ALL: [Backend; 3] = [Backend::Auto, Backend::Cpu, Backend::Gpu];

    /// The name the command line and `run.json` use (`auto`, `cpu`, `gpu`).
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::Gpu => "gpu",
        }
    }

    /// What choosing it does, in a line (the command line's help).
    pub fn help(self) -> &'static str {
        match self {
            Backend::Auto => "a hardware GPU when wgpu finds one, else the CPU path (saying why)",
            Backend::Cpu => "the CPU path",
            Backend::Gpu => "the GPU path on whatever adapter wgpu picks, software ones included",
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What trained a set of jobs, and what came of them.
pub struct Training {
    /// One result per job, in job order.
    pub results: Vec<TrialResult>,
    /// The engine that ran: `Cpu` or `Gpu`, never `Auto`.
    pub backend: Backend,
    /// The adapter of the GPU path, when it ran.
    pub adapter: Option<AdapterReport>,
    /// Why `Auto` chose or fell back to the CPU, for the user to see.
    pub note: Option<String>,
    /// Wall time of the training.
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

/// What bounds the memory a command may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// The kernel's estimate of memory available without swapping.
    MemAvailable,
    /// The process's cgroup (v2) or one above it: `memory.max` − `memory.current`.
    CgroupV2,
    /// The process's memory cgroup (v1) or one above it: `memory.limit_in_bytes` −
    /// `memory.usage_in_bytes`.
    CgroupV1,
    /// The address space limit (`ulimit -v`) less the process's virtual size.
    AddressSpace,
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::MemAvailable => "the kernel's MemAvailable",
            Self::CgroupV2 => "the cgroup's memory.max",
            Self::CgroupV1 => "the cgroup's memory.limit_in_bytes",
            Self::AddressSpace => "ulimit -v (RLIMIT_AS)",
        })
    }
}

/// The memory a command may still take, and the limit that binds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Available {
    /// Bytes still free to the command.
    pub bytes: u64,
    /// What sets that number (memory, a cgroup, `ulimit -v`).
    pub limit: Limit,
}

impl std::fmt::Display for Available {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} are available ({})",
            text::bytes(self.bytes),
            self.limit
        )
    }
}

/// The least of what the kernel, the cgroups and `ulimit -v` leave this process, when any says
/// (Linux): a Slurm job's `--mem` is its cgroup's limit, which `MemAvailable` does not see.
pub fn available_memory() -> Option<Available> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let own = std::fs::read_to_string("/proc/self/cgroup").unwrap_or_default();
    let in_hierarchy = |mount: &str, relative: Option<&str>, files: [&str; 2]| {
        let room = |dir: &Path| {
            let read = |name| std::fs::read_to_string(dir.join(name)).ok();
            Some((read(files[0])?, read(files[1])?))
        };
        relative.and_then(|r| cgroup_room(Path::new(mount), r, room))
    };
    let v2 = in_hierarchy(
        "/sys/fs/cgroup",
        cgroup_path(&own, None),
        ["memory.max", "memory.current"],
    )
    .map(|bytes| (bytes, Limit::CgroupV2));
    let v1 = in_hierarchy(
        "/sys/fs/cgroup/memory",
        cgroup_path(&own, Some("memory")),
        ["memory.limit_in_bytes", "memory.usage_in_bytes"],
    )
    .map(|bytes| (bytes, Limit::CgroupV1));
    let kernel = meminfo
        .as_deref()
        .and_then(mem_available)
        .map(|bytes| (bytes, Limit::MemAvailable));
    [
        kernel,
        v2,
        v1,
        address_space_room().map(|b| (b, Limit::AddressSpace)),
    ]
    .into_iter()
    .flatten()
    .min_by_key(|&(bytes, _)| bytes)
    .map(|(bytes, limit)| Available { bytes, limit })
}

/// `MemAvailable` of `/proc/meminfo`'s text, in bytes.
fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// The process's cgroup path in `/proc/self/cgroup`'s text: the v2 line (`0::/path`) without a
/// controller, else the v1 line whose controllers include `controller`.
fn cgroup_path<'a>(own: &'a str, controller: Option<&str>) -> Option<&'a str> {
    own.lines().find_map(|line| {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let matches = match controller {
            None => controllers.is_empty(),
            Some(c) => controllers.split(',').any(|name| name == c),
        };
        matches.then_some(path)
    })
}

/// The least room (limit − usage) of the cgroup at `relative` under `mount` and of every cgroup
/// above it (a limit set on a Slurm job binds its steps below); `read(dir)` gives a cgroup's
/// (limit, usage) file texts, `None` where it has none.
fn cgroup_room(
    mount: &Path,
    relative: &str,
    read: impl Fn(&Path) -> Option<(String, String)>,
) -> Option<u64> {
    let leaf = mount.join(relative.trim_start_matches('/'));
    leaf.ancestors()
        .take_while(|dir| dir.starts_with(mount))
        .filter_map(read)
        .filter_map(|(limit, usage)| limit_room(&limit, &usage))
        .min()
}

/// Limit − usage from a cgroup's files; `None` without a limit: v2 writes `max`, v1 a number
/// near 2^63.
fn limit_room(limit: &str, usage: &str) -> Option<u64> {
    let limit: u64 = limit.trim().parse().ok()?;
    let usage: u64 = usage.trim().parse().ok()?;
    (limit < 1 << 62).then(|| limit.saturating_sub(usage))
}

/// `ulimit -v` (RLIMIT_AS) less the process's virtual size, its worker threads started, when a
/// limit is set (Unix; Windows has no such limit).
#[cfg(unix)]
fn address_space_room() -> Option<u64> {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes only into `limit`.
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut limit) } != 0
        || limit.rlim_cur == libc::RLIM_INFINITY
    {
        return None;
    }
    // A worker thread's first allocation reserves its malloc arena (64 MiB with glibc), which
    // `ulimit -v` counts though little of it is ever resident: each thread of the pool
    // allocates once before the process is measured, so that its arena is in the size.
    rayon::broadcast(|_| drop(std::hint::black_box(Box::new(0u8))));
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().next()?.parse().ok()?;
    // SAFETY: sysconf reads a constant of the system.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as u64;
    Some(limit.rlim_cur.saturating_sub(pages.saturating_mul(page)))
}

#[cfg(not(unix))]
fn address_space_room() -> Option<u64> {
    None
}

/// Bytes one episode record holds: the record and its returns, distances and final bodies.
pub fn episode_record_bytes(task: &Task) -> u64 {
    let game = task.game.as_game();
    (size_of::<EpisodeRecord>()
        + size_of::<f32>() * (task.learners.len() + game.distance_names().len())
        + size_of::<Body>() * game.bodies().len()) as u64
}

/// Bytes one trial's episode records hold once it has run every episode.
pub fn trial_record_bytes(task: &Task) -> u64 {
    episode_record_bytes(task).saturating_mul(u64::from(task.run().episodes))
}

/// Bytes one step of a recorded trajectory holds: every body, in a vector of its own.
pub fn trajectory_step_bytes(task: &Task) -> u64 {
    (size_of::<Vec<Body>>() + size_of::<Body>() * task.game.as_game().bodies().len()) as u64
}

/// Bytes one recorded episode's trajectory holds at most: its start and every step to the cap.
pub fn trajectory_bytes(task: &Task) -> u64 {
    trajectory_step_bytes(task).saturating_mul(u64::from(task.run().max_steps) + 1)
}

/// What a trial holds beside its weights and records, whatever its size: its job, its result,
/// its start (a row of an `--init` file, an FRT mapping) and their vectors' headers.
pub const TRIAL_BOOKKEEPING_BYTES: u64 = 512;

/// Bytes one trial of `task` holds once it has run: weights, episode records and bookkeeping.
pub fn trial_bytes(task: &Task) -> u64 {
    trial_weight_bytes(task)
        .saturating_add(trial_record_bytes(task))
        .saturating_add(TRIAL_BOOKKEEPING_BYTES)
}

/// The program itself, its libraries and the allocator's slack, measured as the peak resident
/// set of a run whose weights are negligible (pursuit 1v1, 4 trials: 9 MiB on the CPU path,
/// 120 MiB on the GPU path with lavapipe), with room to spare.
const PROGRAM_BYTES: u64 = 48 << 20;
const GPU_PROGRAM_BYTES: u64 = 192 << 20;

/// The engine a memory estimate is for.
#[derive(Clone, Copy, Debug)]
pub enum EngineMemory {
    /// The CPU path.
    Cpu {
        /// Its worker threads.
        threads: usize,
    },
    /// The GPU path.
    Gpu {
        /// What one batch's device buffers take of host memory (a software adapter's device
        /// memory is host memory; a GPU's is not: 0).
        host_device_bytes: u64,
    },
}

impl EngineMemory {
    /// The least any engine needs: the CPU path on one thread. Checked before anything is
    /// written; training checks again for the engine that runs.
    pub fn least() -> Self {
        Self::Cpu { threads: 1 }
    }

    /// What is known of the engine before it is chosen: the CPU path's threads when `backend`
    /// asks for it, else the least (a GPU is opened only to train).
    pub fn before(backend: Backend) -> Self {
        match backend {
            Backend::Cpu => Self::cpu(),
            Backend::Auto | Backend::Gpu => Self::least(),
        }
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
/// weights, episode records, recorded trajectories and bookkeeping (held until written; files
/// are written from them, a trial at a time), and what does not grow with the trials: the
/// engine's working copies (a trial's start being built, a finished trial's table being handed
/// over), staging, and the program.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemoryNeed {
    /// What every job holds.
    pub trials_bytes: u64,
    /// What the largest job holds.
    pub per_trial: u64,
    /// What does not grow with the trials.
    pub fixed: u64,
}

impl MemoryNeed {
    /// The memory `jobs` need on `engine`.
    pub fn of(jobs: &[TrialJob], engine: EngineMemory) -> Self {
        let trial = |job: &TrialJob| {
            trial_bytes(job.task)
                .saturating_add(trajectory_bytes(job.task).saturating_mul(job.record.len() as u64))
        };
        let trials_bytes = jobs.iter().map(trial).fold(0, u64::saturating_add);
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

    /// The most the jobs hold at once: every trial's state and what does not grow with them.
    pub fn peak(&self) -> u64 {
        self.trials_bytes.saturating_add(self.fixed)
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
        EngineMemory::Cpu { threads } => PROGRAM_BYTES
            .saturating_add(largest_weights.saturating_mul(2 * threads.min(jobs) as u64)),
        EngineMemory::Gpu { host_device_bytes } => (GPU_PROGRAM_BYTES
            + 2 * gpu::WEIGHT_STAGING_BYTES)
            .saturating_add(largest_weights.saturating_mul(2))
            .saturating_add(host_device_bytes.min(weights)),
    }
}

/// One count a user sets, as the memory check weighs it: `value` units of `per_unit` bytes
/// beside `rest` bytes that do not grow with it.
#[derive(Clone, Copy, Debug)]
pub struct Count<'a> {
    /// The key or flag that sets the count (`run.trials`, `--trials`).
    pub key: &'a str,
    /// Its value.
    pub value: u64,
    /// Bytes each unit of it takes.
    pub per_unit: u64,
    /// Bytes beside it that do not grow with it.
    pub rest: u64,
}

impl Count<'_> {
    /// Bytes in all: `value × per_unit + rest`, saturating.
    pub fn need(&self) -> u64 {
        self.value
            .saturating_mul(self.per_unit)
            .saturating_add(self.rest)
    }

    /// The largest value that fits in `available` bytes.
    pub fn fitting(&self, available: u64) -> u64 {
        available.saturating_sub(self.rest) / self.per_unit.max(1)
    }
}

/// Refuses, from the counts alone and before anything that grows with them is allocated, a
/// request that needs more memory than is available. `counts` are the ways of asking for the
/// same bytes (trials, episodes, steps), each with what it costs given the others, the one a
/// user scales first (trials) first: the first that can fit is named, with its largest value
/// that fits, and the others after it (a `--trials 10000000` names `run.trials`, not the
/// episodes it did not change). `what` names the request ("4 trials of 1,000 episodes"),
/// `parts` what its `need` bytes are.
pub fn refuse_counts(
    file: &Path,
    what: &str,
    parts: &str,
    need: u64,
    counts: &[Count],
) -> Result<()> {
    match count_refusal(what, parts, need, counts) {
        Some(e) => Err(e.in_file(file)),
        None => Ok(()),
    }
}

/// `refuse_counts`'s refusal, keyed by the count it names, for a caller that names the file.
pub fn count_refusal(what: &str, parts: &str, need: u64, counts: &[Count]) -> Option<KeyError> {
    let available = available_memory()?;
    let first = counts.first()?;
    if need <= available.bytes {
        return None;
    }
    let fitting = |c: &Count| c.fitting(available.bytes);
    let named = counts.iter().find(|c| fitting(c) > 0).unwrap_or(first);
    let mut fits = match fitting(named) {
        0 => format!("even {} = 1 does not fit", named.key),
        n => format!("{} can be at most {}", named.key, grouped(n)),
    };
    for other in counts
        .iter()
        .filter(|c| c.key != named.key && fitting(c) > 0)
    {
        fits += &format!(", or {} at most {}", other.key, grouped(fitting(other)));
    }
    Some(KeyError::new(
        named.key,
        format!(
            "{what} need {} ({parts}) but {available}; {fits}",
            text::bytes(need)
        ),
    ))
}

/// The trials a command will train, by count: `run.trials` of `task` times `conditions` trained
/// together (an experiment's target conditions), `recorded` episodes of them whose trajectories
/// are recorded, and `held_per_trial` bytes held beside each value of `run.trials` (an
/// experiment's source results) and `held` bytes more.
#[derive(Clone, Copy, Debug)]
pub struct TrialCounts<'a> {
    /// The task trained.
    pub task: &'a Task,
    /// Conditions trained side by side (an experiment's target conditions), each `run.trials`.
    pub conditions: u64,
    /// Episodes whose trajectories are recorded.
    pub recorded: u64,
    /// Bytes held beside each trial (an experiment's source results).
    pub held_per_trial: u64,
    /// Bytes held beside all of them.
    pub held: u64,
}

impl<'a> TrialCounts<'a> {
    /// Every trial of `task`, recording nothing, holding nothing else.
    pub fn of(task: &'a Task) -> Self {
        Self {
            task,
            conditions: 1,
            recorded: 0,
            held_per_trial: 0,
            held: 0,
        }
    }
}

/// Refuses, before any job is built, trials whose memory on `engine` (as `MemoryNeed` counts it)
/// does not fit: computed from `run.trials`, `run.episodes` and `run.max_steps` alone, so a
/// request of 2^32 − 1 trials is refused as fast as one of 10^5.
pub fn check_counts(counts: &TrialCounts, engine: EngineMemory) -> Result<()> {
    let TrialCounts {
        task,
        conditions,
        recorded,
        held_per_trial,
        held,
    } = *counts;
    let run = task.run();
    let trials = u64::from(run.trials);
    let jobs = trials.saturating_mul(conditions);
    let weights = trial_weight_bytes(task);
    let records = trial_record_bytes(task);
    let per_condition_trial = trial_bytes(task);
    let per_trial = per_condition_trial
        .saturating_mul(conditions)
        .saturating_add(held_per_trial);
    let trajectories = trajectory_bytes(task).saturating_mul(recorded);
    let fixed = fixed_bytes(
        engine,
        weights,
        usize::try_from(jobs).unwrap_or(usize::MAX),
        weights.saturating_mul(jobs),
    )
    .saturating_add(held);
    let all_trials = per_trial.saturating_mul(trials);
    let episode_bytes = episode_record_bytes(task).saturating_mul(jobs);
    let step_bytes = trajectory_step_bytes(task).saturating_mul(recorded);
    let mut ways = vec![
        Count {
            key: "run.trials",
            value: trials,
            per_unit: per_trial,
            rest: fixed.saturating_add(trajectories),
        },
        Count {
            key: "run.episodes",
            value: u64::from(run.episodes),
            per_unit: episode_bytes,
            rest: (all_trials - records.saturating_mul(jobs).min(all_trials))
                .saturating_add(fixed)
                .saturating_add(trajectories),
        },
    ];
    if recorded > 0 {
        // A recorded episode holds its start and up to `max_steps` steps.
        ways.push(Count {
            key: "run.max_steps",
            value: u64::from(run.max_steps),
            per_unit: step_bytes,
            rest: all_trials.saturating_add(fixed).saturating_add(step_bytes),
        });
    }
    let mut parts = format!(
        "{} of weights, {} of episode records, ",
        text::bytes(weights.saturating_mul(jobs)),
        text::bytes(records.saturating_mul(jobs))
    );
    if recorded > 0 {
        parts += &format!("{} of recorded trajectories, ", text::bytes(trajectories));
    }
    if held > 0 || held_per_trial > 0 {
        parts += &format!(
            "{} of results held meanwhile, ",
            text::bytes(held_per_trial.saturating_mul(trials).saturating_add(held))
        );
    }
    parts += &format!("{} of working memory", text::bytes(fixed - held.min(fixed)));
    let trials_named = if conditions > 1 {
        // An experiment trains `run.trials` in each target condition at once.
        format!(
            "{} in each of {conditions} conditions ({})",
            counted(usize::try_from(trials).unwrap_or(usize::MAX), "trial"),
            counted(usize::try_from(jobs).unwrap_or(usize::MAX), "trial")
        )
    } else {
        counted(usize::try_from(jobs).unwrap_or(usize::MAX), "trial")
    };
    let what = format!(
        "{trials_named} of {} episodes",
        grouped(u64::from(run.episodes))
    );
    let need = ways[0].need();
    refuse_counts(&task.file, &what, &parts, need, &ways)
}

/// Refuses, before training, a set of jobs whose peak memory (`MemoryNeed`) on `engine`
/// exceeds the memory available: the check for the engine that runs, the jobs built after
/// `check_counts` passed.
pub fn check_memory(jobs: &[TrialJob], engine: EngineMemory) -> Result<()> {
    let Some(first) = jobs.first() else {
        return Ok(());
    };
    let need = MemoryNeed::of(jobs, engine);
    let records: u64 = jobs.iter().map(|job| trial_record_bytes(job.task)).sum();
    let per_episode: u64 = jobs.iter().map(|job| episode_record_bytes(job.task)).sum();
    let ways = [
        Count {
            key: "run.trials",
            value: jobs.len() as u64,
            per_unit: need.per_trial,
            rest: need.fixed,
        },
        Count {
            key: "run.episodes",
            value: u64::from(first.task.run().episodes),
            per_unit: per_episode,
            rest: need.peak() - records.min(need.peak()),
        },
    ];
    let parts = format!(
        "{} of weights, {} of episode records, {} of working memory",
        text::bytes(weight_bytes(jobs)),
        text::bytes(records),
        text::bytes(need.fixed)
    );
    let what = format!(
        "{} of {} episodes",
        counted(jobs.len(), "trial"),
        grouped(u64::from(first.task.run().episodes))
    );
    refuse_counts(&first.task.file, &what, &parts, need.peak(), &ways)
}

/// [`train_with`] with the default GPU options.
pub fn train(
    jobs: &[TrialJob],
    backend: Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    train_with(jobs, backend, &GpuOptions::default(), progress)
}

/// Trains `jobs` on `backend`: `cpu` and `gpu` as asked; `auto` on a hardware GPU where there is
/// one and it pays ([`train_auto_on`]), else on the CPU path, saying why in the note.
pub fn train_with(
    jobs: &[TrialJob],
    backend: Backend,
    gpu_options: &GpuOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    let start = Instant::now();
    match backend {
        Backend::Cpu => on_cpu(jobs, progress, start, None),
        Backend::Gpu => on_gpu(&Gpu::open()?, jobs, gpu_options, progress, start),
        Backend::Auto => match Gpu::open() {
            Ok(gpu) if !gpu.is_cpu() => auto_on(&gpu, jobs, gpu_options, progress, start),
            device => on_cpu(jobs, progress, start, without_hardware_gpu(&device)),
        },
    }
}

/// What `auto` does with the hardware GPU it found, `gpu`: the jobs train there unless they
/// would keep too few of its invocations busy or the GPU path's memory would not fit, and train
/// again on the CPU path if the GPU path fails for a reason of the device
/// ([`retries_on_cpu`]). Public so that a test can hand it a software adapter.
pub fn train_auto_on(
    gpu: &Gpu,
    jobs: &[TrialJob],
    gpu_options: &GpuOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    auto_on(gpu, jobs, gpu_options, progress, Instant::now())
}

fn auto_on(
    gpu: &Gpu,
    jobs: &[TrialJob],
    gpu_options: &GpuOptions,
    progress: &(dyn Fn(u64) + Sync),
    start: Instant,
) -> Result<Training> {
    let threads = rayon::current_num_threads();
    if let Some(why) = too_little_for_the_gpu(&gpu.model(), jobs, gpu_options, threads) {
        return on_cpu(jobs, progress, start, Some(why));
    }
    // The two paths hold different amounts of the host's memory (the GPU path its program and
    // staging, the CPU path a table per thread): too little for the GPU path is a reason to
    // choose the CPU path, which checks its own need, not an error of the request.
    if let Err(e) = check_memory(jobs, EngineMemory::gpu(gpu)) {
        let why = format!("the GPU path needs more memory ({e}); trained on the CPU path");
        return on_cpu(jobs, progress, start, Some(why));
    }
    match on_gpu(gpu, jobs, gpu_options, progress, start) {
        Err(e) if retries_on_cpu(&e) => on_cpu(
            jobs,
            progress,
            start,
            Some(format!(
                "the GPU path failed ({e}); trained on the CPU path"
            )),
        ),
        trained => trained,
    }
}

/// Whether `auto` trains on the CPU path after the GPU path failed with `error`: only where the
/// device is to blame (no adapter, too little memory, a lost device, its loops cut, a kernel it
/// refused, its limits). What the CPU path would meet as well (bad input, an unreadable file, an
/// interruption, a GPU option of 0) is the request's, and is reported instead.
pub fn retries_on_cpu(error: &Error) -> bool {
    match error {
        Error::Gpu(gpu) => gpu.kind.is_device_problem(),
        Error::BadInput { .. }
        | Error::BadArgument { .. }
        | Error::Io { .. }
        | Error::Run(_)
        | Error::Interrupted(_) => false,
    }
}

fn on_cpu(
    jobs: &[TrialJob],
    progress: &(dyn Fn(u64) + Sync),
    start: Instant,
    note: Option<String>,
) -> Result<Training> {
    check_memory(jobs, EngineMemory::cpu())?;
    Ok(Training {
        results: cpu::run(jobs, progress)?,
        backend: Backend::Cpu,
        adapter: None,
        note,
        wall: start.elapsed(),
    })
}

fn on_gpu(
    gpu: &Gpu,
    jobs: &[TrialJob],
    gpu_options: &GpuOptions,
    progress: &(dyn Fn(u64) + Sync),
    start: Instant,
) -> Result<Training> {
    check_memory(jobs, EngineMemory::gpu(gpu))?;
    let results = gpu::run_on(gpu, jobs, progress, gpu_options)?;
    Ok(Training {
        results,
        backend: Backend::Gpu,
        adapter: Some(gpu.report.clone()),
        note: None,
        wall: start.elapsed(),
    })
}

/// Why `auto` trains on the CPU path whatever the jobs, given what opening the device gave:
/// no usable GPU, or only a software adapter (lavapipe, llvmpipe: the same cores, far slower).
/// `None` where a hardware GPU is there.
fn without_hardware_gpu(device: &Result<Gpu>) -> Option<String> {
    match device {
        Ok(gpu) if gpu.is_cpu() => Some(format!(
            "the only adapter is the software one `{}`; trained on the CPU path (--backend gpu uses it)",
            gpu.report.name
        )),
        Ok(_) => None,
        Err(e) => Some(format!("no usable GPU ({e}); trained on the CPU path")),
    }
}

/// [`without_hardware_gpu`] of this machine's device: what `auto` says of a stage it resumes on
/// the CPU path.
pub fn why_auto_is_cpu() -> Option<String> {
    without_hardware_gpu(&Gpu::open())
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
    target: &gpu::profile::DeviceModel,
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
    fn the_cgroup_files_give_the_least_room_of_the_process_and_its_ancestors() {
        // /proc/self/cgroup on a hybrid host: v1 controllers, then the v2 line.
        let own = "12:pids:/user.slice\n4:cpuset,memory:/slurm/uid_1/job_7/step_0\n0::/slurm/job_7/step_0\n";
        assert_eq!(cgroup_path(own, None), Some("/slurm/job_7/step_0"));
        assert_eq!(
            cgroup_path(own, Some("memory")),
            Some("/slurm/uid_1/job_7/step_0")
        );
        assert_eq!(cgroup_path("0::/\n", Some("memory")), None);
        // v2: `max` is no limit; v1 writes a number near 2^63 for none.
        assert_eq!(limit_room("max\n", "123\n"), None);
        assert_eq!(
            limit_room("1073741824\n", "73741824\n"),
            Some(1_000_000_000)
        );
        assert_eq!(limit_room("9223372036854771712\n", "4096\n"), None);
        assert_eq!(limit_room("4096\n", "8192\n"), Some(0));
        // The job's limit (8 GiB, 1 GiB used) binds its step (no limit of its own); the root
        // holds no files.
        let files = |dir: &Path| -> Option<(String, String)> {
            let dir = dir.to_str().unwrap();
            match dir {
                "/cg/slurm/job_7/step_0" => Some(("max".into(), "1024".into())),
                "/cg/slurm/job_7" => Some(((8u64 << 30).to_string(), (1u64 << 30).to_string())),
                "/cg/slurm" => Some(("max".into(), "0".into())),
                _ => None,
            }
        };
        let mount = Path::new("/cg");
        assert_eq!(
            cgroup_room(mount, "/slurm/job_7/step_0", files),
            Some(7 << 30)
        );
        assert_eq!(cgroup_room(mount, "/", files), None);
        // /proc/meminfo in KiB.
        let meminfo = "MemTotal:       24000000 kB\nMemAvailable:   1000 kB\n";
        assert_eq!(mem_available(meminfo), Some(1_024_000));
    }

    #[test]
    fn auto_retrains_on_the_cpu_only_for_a_problem_of_the_device() {
        use crate::error::{GpuError, GpuErrorKind as Kind};
        let on_gpu = |kind| Error::Gpu(GpuError::new(kind).on("NVIDIA H100 80GB HBM3"));
        for device in [
            Kind::NoAdapter("no usable GPU adapter; adapters seen: none".into()),
            Kind::OutOfMemory {
                bytes: Some(3 << 30),
                message: "Out of Memory".into(),
            },
            Kind::DeviceLost("Unknown: the driver reset the device".into()),
            Kind::Timeout {
                after: Duration::from_secs(600),
            },
            Kind::LoopsCut {
                steps_per_dispatch: 250,
            },
            Kind::LanesOutOfOrder,
            Kind::Validation("Validation Error: Caused by: In a pass".into()),
            Kind::Limits("one trial holds 9 GiB of weights".into()),
        ] {
            assert!(retries_on_cpu(&on_gpu(device.clone())), "{device:?}");
        }
        let file = Path::new("configs/pursuit_1v1.toml");
        for request in [
            on_gpu(Kind::BadOption {
                option: "steps_per_dispatch",
            }),
            Error::bad_input(
                file,
                "run.trials",
                "4 trials need 9 GiB but 1 GiB are available",
            ),
            Error::BadArgument {
                argument: "--set run.trials=x".into(),
                message: "expected a whole number ≥ 0".into(),
            },
            Error::io(
                Path::new("init.safetensors"),
                std::io::ErrorKind::UnexpectedEof.into(),
            ),
            Error::Run("FRT: target.inputs: no source input".into()),
            Error::Interrupted("stopped by a signal after 10 of 20 episodes".into()),
        ] {
            assert!(!retries_on_cpu(&request), "{request}");
        }
    }

    #[test]
    fn auto_leaves_a_gpu_that_would_run_fewer_lanes_than_the_cpu() {
        let h100 = gpu::profile::named("h100").unwrap().model();
        let task = |config: &str, trials: u32| {
            let path = crate::shipped_config(config);
            let mut spec = Task::load(&path).unwrap().spec;
            spec.run.trials = trials;
            Task::from_spec(&path, spec).unwrap()
        };
        let options = GpuOptions::default();
        let verdict = |task: &Task, threads| {
            too_little_for_the_gpu(&h100, &TrialJob::every_trial(task), &options, threads)
        };
        // 10 trials of 1v1: 80 invocations (8 lanes each) against 128 lanes on 16 threads.
        let few = task("pursuit_1v1.toml", 10);
        let why = verdict(&few, 16).expect("the CPU path");
        assert!(
            why.contains("keep 80 invocations busy, fewer than the CPU path's 128"),
            "{why}"
        );
        assert_eq!(verdict(&few, 8), None);
        // 64 trials of 1v1 (512 invocations) and 10 of 1v3 (1,280) go to the GPU.
        assert_eq!(verdict(&task("pursuit_1v1.toml", 64), 16), None);
        assert_eq!(verdict(&task("pursuit_1v3.toml", 10), 16), None);
    }
}
