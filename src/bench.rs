//! `facl bench`: agent-steps per second of every engine path over trial counts, the machine's
//! measured memory bandwidth and arithmetic rate, and the roofline bound they put on each task.
//!
//! An agent-step is one FACL step of one learner (fire, evaluate actor and critic, step the game,
//! evaluate the next state, update): a task with three learners makes three per game step.
//!
//! Scaling is measured three ways: against trials (every path, the trial counts asked for),
//! against steps per dispatch (GPU paths, at one trial count), and against the inputs n of the
//! controllers, across tasks (`pursuit_1v1`, `pursuit_1v2`, `pursuit_1v3`: n = 3, 5, 7).

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::config::Task;
use crate::engine::gpu::{self, AdapterReport, Gpu, GpuOptions};
use crate::engine::{LearnerWeights, TrialJob, cpu};
use crate::error::{Error, Result};
use crate::frt::{FrtOptions, Plan, Search};
use crate::train::trial_weight_bytes;

/// Fewest episodes per trial of a benchmark point.
const MIN_EPISODES: u64 = 10;

#[derive(Clone, Debug)]
pub struct BenchOptions {
    pub tasks: Vec<PathBuf>,
    /// Largest trial count measured (powers of 4 from 1).
    pub max_trials: u32,
    /// Trial counts to measure instead of the powers of 4.
    pub trial_counts: Option<Vec<u32>>,
    /// Timed repetitions per point, after one untimed warm-up.
    pub repetitions: usize,
    /// Agent-steps each repetition should run at least (episodes are chosen to reach it).
    pub min_agent_steps: u64,
    /// Bytes of weights all trials of one point may hold.
    pub memory_budget: u64,
    /// Engines to measure.
    pub paths: Vec<EnginePath>,
    /// Steps per dispatch to measure the GPU paths at, with `dispatch_trials` trials (empty:
    /// none; the trial sweep runs at the engine's default).
    pub dispatch_steps: Vec<u32>,
    pub dispatch_trials: u32,
    /// Time FRT from `frt_source` to `frt_target` (task files), fast path and, if set, naive.
    pub frt: Option<(PathBuf, PathBuf, bool)>,
}

/// One engine configuration to measure.
#[derive(Clone, Debug, PartialEq)]
pub enum EnginePath {
    /// The CPU path on this many threads (`None`: all).
    Cpu(Option<usize>),
    /// The GPU path on adapter `i` of `gpu::list_adapters()`.
    Gpu(usize),
}

impl EnginePath {
    fn label(&self, adapter: Option<&AdapterReport>) -> String {
        match self {
            Self::Cpu(Some(1)) => "cpu-1-thread".into(),
            Self::Cpu(Some(n)) => format!("cpu-{n}-threads"),
            Self::Cpu(None) => format!("cpu-{}-threads", rayon::current_num_threads()),
            Self::Gpu(_) => match adapter {
                Some(a) => format!("gpu {} ({})", a.name, a.backend),
                None => "gpu (no adapter)".into(),
            },
        }
    }
}

/// The paths this machine offers: the CPU on one and on all threads, and the GPU path on every
/// usable adapter wgpu offers.
pub fn default_paths() -> Vec<EnginePath> {
    let mut paths = vec![EnginePath::Cpu(Some(1)), EnginePath::Cpu(None)];
    for (i, adapter) in gpu::list_adapters().iter().enumerate() {
        if adapter.unusable.is_none() {
            paths.push(EnginePath::Gpu(i));
        }
    }
    paths
}

/// Fuzzy work of one agent-step at the least: every fired rule's critic and actor read once and
/// written once (16 bytes), and 12 flops (strength, two evaluations, the next value, two updates).
#[derive(Clone, Debug, Serialize)]
pub struct Roofline {
    /// Mean over the task's learners (each makes one agent-step per game step) of 2^n.
    pub fired_rules_per_agent_step: f64,
    pub bytes_per_agent_step: f64,
    pub flops_per_agent_step: f64,
    /// Bound from the measured all-core memory bandwidth (weights not cache-resident).
    pub memory_bound: f64,
    /// Bound from the measured all-core arithmetic rate.
    pub compute_bound: f64,
    /// Weights of one trial fit the last-level cache, so the memory bound does not bind.
    pub cache_resident: bool,
    pub bound: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Point {
    pub path: String,
    pub trials: u32,
    /// GPU paths only.
    pub steps_per_dispatch: Option<u32>,
    pub episodes: u32,
    pub agent_steps: u64,
    /// Median over repetitions, with the slowest and fastest.
    pub agent_steps_per_s: f64,
    pub agent_steps_per_s_min: f64,
    pub agent_steps_per_s_max: f64,
    pub fired_rule_updates_per_s: f64,
    pub fraction_of_bound: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct TaskBench {
    pub task: String,
    pub learners: usize,
    /// Per learner: inputs n and rules.
    pub inputs: Vec<usize>,
    pub rules: Vec<usize>,
    pub weight_bytes_per_trial: u64,
    pub roofline: Roofline,
    /// Against trials, every path.
    pub points: Vec<Point>,
    /// Against steps per dispatch, GPU paths.
    pub dispatch_points: Vec<Point>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub threads: usize,
    /// STREAM-style triad over three 64 MiB arrays, GB/s.
    pub bandwidth_one_thread_gbs: f64,
    pub bandwidth_all_threads_gbs: f64,
    /// Independent multiply-add chains in f32, GFLOP/s.
    pub gflops_one_thread: f64,
    pub gflops_all_threads: f64,
    pub last_level_cache_bytes: u64,
}

/// The FRT pass of the paper's largest transfer (pursuit evader, 490 → 1,176,490 rules).
#[derive(Clone, Debug, Serialize)]
pub struct FrtBench {
    pub source_rules: usize,
    pub target_rules: usize,
    /// Median of five runs, seconds.
    pub fast_path_s: f64,
    /// One run of Algorithm 2's literal `L_source × L_target` loop, seconds (`None` if skipped).
    pub naive_s: Option<f64>,
    pub identical: Option<bool>,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub machine: Machine,
    pub adapters: Vec<AdapterReport>,
    pub tasks: Vec<TaskBench>,
    pub frt: Option<FrtBench>,
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

fn last_level_cache() -> u64 {
    (0..8)
        .filter_map(|i| {
            std::fs::read_to_string(format!("/sys/devices/system/cpu/cpu0/cache/index{i}/size"))
                .ok()
        })
        .filter_map(|s| {
            let s = s.trim();
            let (num, mult) = match s.strip_suffix('K') {
                Some(n) => (n, 1024),
                None => match s.strip_suffix('M') {
                    Some(n) => (n, 1024 * 1024),
                    None => (s, 1),
                },
            };
            num.parse::<u64>().ok().map(|n| n * mult)
        })
        .max()
        .unwrap_or(32 << 20)
}

/// Triad `a = b + s·c` over 64 MiB arrays per worker: 12 bytes per element moved.
fn triad_gbs(workers: usize) -> f64 {
    const N: usize = 16 << 20;
    let mut arrays: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = (0..workers)
        .map(|_| (vec![0.0; N], vec![1.0; N], vec![2.0; N]))
        .collect();
    let mut best = 0.0f64;
    for _ in 0..4 {
        let start = Instant::now();
        arrays.par_iter_mut().for_each(|(a, b, c)| {
            for ((a, b), c) in a.iter_mut().zip(b.iter()).zip(c.iter()) {
                *a = b + 0.5 * c;
            }
            std::hint::black_box(&a);
        });
        best = best.max((workers * N * 12) as f64 / start.elapsed().as_secs_f64() / 1e9);
    }
    best
}

/// 16 independent multiply-add lanes per worker, 2 flops each per iteration.
fn gflops(workers: usize) -> f64 {
    const ITERS: usize = 20_000_000;
    let start = Instant::now();
    let sums: f32 = (0..workers)
        .into_par_iter()
        .map(|w| {
            let mut acc = [w as f32 * 1e-3; 16];
            let (m, a) = std::hint::black_box((0.999_999f32, 1e-7f32));
            for _ in 0..ITERS {
                for x in &mut acc {
                    *x = *x * m + a;
                }
            }
            acc.iter().sum::<f32>()
        })
        .sum();
    std::hint::black_box(sums);
    (workers * ITERS * 16 * 2) as f64 / start.elapsed().as_secs_f64() / 1e9
}

pub fn measure_machine() -> Machine {
    let threads = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    Machine {
        cpu: cpu_name(),
        threads,
        bandwidth_one_thread_gbs: one.install(|| triad_gbs(1)),
        bandwidth_all_threads_gbs: triad_gbs(threads),
        gflops_one_thread: one.install(|| gflops(1)),
        gflops_all_threads: gflops(threads),
        last_level_cache_bytes: last_level_cache(),
    }
}

fn roofline(task: &Task, machine: &Machine) -> Roofline {
    // Each learner makes one agent-step per game step, at its own 2^n fired rules.
    let fired = task
        .learners
        .iter()
        .map(|l| l.rule_base.fired_count() as f64)
        .sum::<f64>()
        / task.learners.len().max(1) as f64;
    let bytes = 16.0 * fired;
    let flops = 12.0 * fired;
    let cache_resident =
        trial_weight_bytes(task) * machine.threads as u64 <= machine.last_level_cache_bytes;
    let memory_bound = machine.bandwidth_all_threads_gbs * 1e9 / bytes;
    let compute_bound = machine.gflops_all_threads * 1e9 / flops;
    Roofline {
        fired_rules_per_agent_step: fired,
        bytes_per_agent_step: bytes,
        flops_per_agent_step: flops,
        memory_bound,
        compute_bound,
        cache_resident,
        bound: if cache_resident {
            compute_bound
        } else {
            memory_bound.min(compute_bound)
        },
    }
}

/// A task with `trials` trials of `episodes` episodes, from its file.
fn sized(path: &Path, trials: u32, episodes: u32) -> Result<Task> {
    let mut spec = Task::load(path)?.spec;
    spec.run.trials = trials;
    spec.run.episodes = episodes;
    Task::from_spec(path, spec)
}

fn time_point(
    task: &Task,
    path: &EnginePath,
    gpu: Option<&Gpu>,
    gpu_options: &GpuOptions,
    repetitions: usize,
) -> Result<(u64, Vec<f64>)> {
    let jobs: Vec<TrialJob> = TrialJob::every_trial(task);
    let threads = match path {
        EnginePath::Cpu(threads) => *threads,
        EnginePath::Gpu(_) => None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
    let mut rates = Vec::new();
    let mut steps = 0;
    for rep in 0..=repetitions {
        let start = Instant::now();
        let results = match (path, gpu) {
            (EnginePath::Gpu(_), Some(gpu)) => gpu::run_on(gpu, &jobs, &|_| {}, gpu_options)?,
            (EnginePath::Gpu(_), None) => return Err(Error::Run("no GPU adapter".into())),
            (EnginePath::Cpu(_), _) => pool.install(|| cpu::run(&jobs, &|_| {})),
        };
        let wall = start.elapsed().as_secs_f64();
        steps = results
            .iter()
            .flat_map(|r| &r.episodes)
            .map(|e| e.steps as u64 * task.learners.len() as u64)
            .sum();
        if rep > 0 {
            rates.push(steps as f64 / wall);
        }
    }
    rates.sort_by(f64::total_cmp);
    Ok((steps, rates))
}

/// Times FRT between the first learners of two task files.
pub fn time_frt(source: &Path, target: &Path, naive: bool) -> Result<FrtBench> {
    let (source, target) = (Task::load(source)?, Task::load(target)?);
    let (s, t) = (&source.learners[0].rule_base, &target.learners[0].rule_base);
    let weights = LearnerWeights {
        critic: (0..s.rules).map(|r| r as f32).collect(),
        actor: (0..s.rules).map(|r| -(r as f32)).collect(),
    };
    let plan = |search| {
        let options = FrtOptions {
            search,
            ..FrtOptions::default()
        };
        Plan::new(s, t, &options).map_err(|e| Error::Run(format!("FRT: {}: {}", e.key, e.message)))
    };
    let fast = plan(Search::Auto)?;
    let apply = |p: &Plan| {
        p.apply(&weights)
            .map_err(|e| Error::Run(format!("FRT: {}: {}", e.key, e.message)))
    };
    let mut times = Vec::new();
    let mut result = None;
    for _ in 0..5 {
        let start = Instant::now();
        result = Some(apply(&fast)?);
        times.push(start.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let (naive_s, identical) = if naive {
        let start = Instant::now();
        let slow = apply(&plan(Search::Naive)?)?;
        (
            Some(start.elapsed().as_secs_f64()),
            Some(Some(slow) == result),
        )
    } else {
        (None, None)
    };
    Ok(FrtBench {
        source_rules: s.rules,
        target_rules: t.rules,
        fast_path_s: times[2],
        naive_s,
        identical,
    })
}

/// The median of ascending `sorted` (the mean of the middle two for an even count).
fn median(sorted: &[f64]) -> f64 {
    let half = sorted.len() / 2;
    if sorted.len().is_multiple_of(2) {
        (sorted[half - 1] + sorted[half]) / 2.0
    } else {
        sorted[half]
    }
}

/// Episodes per trial for a point of `trials` trials to run at least `min_agent_steps`.
fn episodes_for(probe: &Task, trials: u32, min_agent_steps: u64) -> u32 {
    // Early episodes run to the step cap often; size the run from the cap. At least
    // MIN_EPISODES per trial, so that a point with many trials measures training, not the
    // first episode's start and its slowest trial's tail.
    let per_episode =
        trials as u64 * probe.learners.len() as u64 * probe.run().max_steps as u64 / 2;
    min_agent_steps
        .div_ceil(per_episode.max(1))
        .clamp(MIN_EPISODES, 1000) as u32
}

pub fn run(options: &BenchOptions, progress: &dyn Fn(&str)) -> Result<BenchReport> {
    progress("measuring memory bandwidth and arithmetic rate");
    let machine = measure_machine();
    let mut devices = Vec::new();
    for path in &options.paths {
        if let EnginePath::Gpu(i) = path {
            devices.push((*i, Gpu::open_index(*i)?));
        }
    }
    let device = |path: &EnginePath| match path {
        EnginePath::Gpu(i) => devices.iter().find(|(j, _)| j == i).map(|(_, g)| g),
        EnginePath::Cpu(_) => None,
    };
    let mut tasks = Vec::new();
    for path in &options.tasks {
        let probe = sized(path, 1, 1)?;
        let weight_bytes = trial_weight_bytes(&probe);
        let fits = |trials: u32| trials as u64 * weight_bytes <= options.memory_budget;
        let roof = roofline(&probe, &machine);
        let timed = |trials: u32, engine: &EnginePath, gpu_options: &GpuOptions| {
            let episodes = episodes_for(&probe, trials, options.min_agent_steps);
            let task = sized(path, trials, episodes)?;
            let gpu = device(engine);
            let steps_per_dispatch = gpu.map(|_| gpu_options.steps_per_dispatch);
            let label = engine.label(gpu.map(|g| &g.report));
            progress(&match steps_per_dispatch {
                Some(steps) => format!(
                    "{} · {label} · {trials} trials · {steps} steps per dispatch",
                    path.display()
                ),
                None => format!("{} · {label} · {trials} trials", path.display()),
            });
            let (agent_steps, rates) =
                time_point(&task, engine, gpu, gpu_options, options.repetitions)?;
            let median = median(&rates);
            Ok::<_, Error>(Point {
                path: label,
                trials,
                steps_per_dispatch,
                episodes,
                agent_steps,
                agent_steps_per_s: median,
                agent_steps_per_s_min: rates[0],
                agent_steps_per_s_max: rates[rates.len() - 1],
                fired_rule_updates_per_s: median * roof.fired_rules_per_agent_step,
                fraction_of_bound: median / roof.bound,
            })
        };
        let counts = options.trial_counts.clone().unwrap_or_else(|| {
            std::iter::successors(Some(1u32), |t| t.checked_mul(4))
                .take_while(|&t| t <= options.max_trials)
                .collect()
        });
        let mut points = Vec::new();
        for trials in counts.into_iter().filter(|&t| fits(t)) {
            for engine in &options.paths {
                points.push(timed(trials, engine, &GpuOptions::default())?);
            }
        }
        let mut dispatch_points = Vec::new();
        if fits(options.dispatch_trials) {
            for engine in options
                .paths
                .iter()
                .filter(|e| matches!(e, EnginePath::Gpu(_)))
            {
                for &steps_per_dispatch in &options.dispatch_steps {
                    let gpu_options = GpuOptions {
                        steps_per_dispatch,
                        ..GpuOptions::default()
                    };
                    dispatch_points.push(timed(options.dispatch_trials, engine, &gpu_options)?);
                }
            }
        }
        tasks.push(TaskBench {
            task: path.display().to_string(),
            learners: probe.learners.len(),
            inputs: probe
                .learners
                .iter()
                .map(|l| l.rule_base.inputs.len())
                .collect(),
            rules: probe.learners.iter().map(|l| l.rule_base.rules).collect(),
            weight_bytes_per_trial: weight_bytes,
            roofline: roof,
            points,
            dispatch_points,
        });
    }
    let frt = match &options.frt {
        Some((source, target, naive)) => {
            progress("FRT pass: fast path and naive loop");
            Some(time_frt(source, target, *naive)?)
        }
        None => None,
    };
    Ok(BenchReport {
        machine,
        adapters: gpu::list_adapters(),
        tasks,
        frt,
    })
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&[4.0]), 4.0);
        assert_eq!(median(&[1.0, 2.0]), 1.5);
        assert_eq!(median(&[1.0, 2.0, 7.0]), 2.0);
        assert_eq!(median(&[1.0, 2.0, 4.0, 7.0]), 3.0);
    }
}
