//! `facl bench`: agent-steps per second of every engine path over trial counts, the machine's
//! measured memory bandwidth and arithmetic rate, and the roofline bound they put on each task.
//!
//! An agent-step is one FACL step of one learner (fire, evaluate actor and critic, step the game,
//! evaluate the next state, update): a task with three learners makes three per game step.
//!
//! Scaling is measured three ways: against trials (every path, the trial counts asked for),
//! against steps per dispatch (GPU paths, at one trial count), and against the inputs n of the
//! controllers, across tasks (`pursuit_1v1`, `pursuit_1v2`, `pursuit_1v3`: n = 3, 5, 7).
//!
//! Each path's points are divided by that path's own roofline: the CPU's for the CPU paths, the
//! adapter's (measured by `machine::measure_gpu`) for a GPU path.
//!
//! A bench can be stopped (`BenchHooks::stop`, raised by a signal): the point in progress is
//! abandoned and the report holds every point measured before it, each of which its caller has
//! also been handed as it completed (`BenchHooks::point`), so a time limit loses at most one point.

mod machine;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

pub use machine::{GpuMachine, Machine, measure_gpu, measure_machine};

use crate::config::Task;
use crate::engine::cost::Binding;
pub use crate::engine::cost::Roofline;
use crate::engine::cpu::{self, StepBuild};
use crate::engine::gpu::{self, AdapterReport, Gpu, GpuOptions};
use crate::engine::{LearnerWeights, SetupClock, TrialJob};
use crate::error::{Error, GpuErrorKind, NamedBy, Result};
use crate::frt::{FrtOptions, RuleTransfer, Search};
use crate::train::{self, trial_weight_bytes};

/// Fewest episodes per trial of a benchmark point.
const MIN_EPISODES: u64 = 10;
/// Most episodes per trial of a benchmark point.
const MAX_EPISODES: u64 = 1000;
/// The steps of a timed repetition should take at least this many times its setup (setup at
/// most 10% of it): a point whose first repetition spent more on setup runs more episodes.
const STEPS_PER_SETUP: f64 = 9.0;

/// What `facl bench` measures: the tasks, engine paths and trial counts, and how long and how often
/// each point runs.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Task files to measure, in order, each at every trial count on every path (`pursuit_1v1`,
    /// `_1v2`, `_1v3` give the scaling with the inputs n).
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
    /// Trial count of the steps-per-dispatch sweep (`dispatch_steps`); skipped when their weights
    /// exceed `memory_budget`.
    pub dispatch_trials: u32,
    /// Time FRT from `frt_source` to `frt_target` (task files), fast path and, if set, naive.
    pub frt: Option<(PathBuf, PathBuf, bool)>,
    /// Lanes per trial the GPU paths are forced to (`--lanes`; `None`: the planner's choice).
    pub lanes: Option<usize>,
}

/// One engine configuration to measure.
#[derive(Clone, Debug, PartialEq)]
pub enum EnginePath {
    /// The CPU path on this many threads (`None`: all), with the step compiled as `build`.
    Cpu {
        /// Threads of the path's pool; `None`: all of rayon's.
        threads: Option<usize>,
        /// The instruction set the step is compiled for; `StepBuild::best` is what a run uses.
        build: StepBuild,
    },
    /// The GPU path on adapter `i` of `gpu::list_adapters()`.
    Gpu(usize),
}

impl EnginePath {
    fn label(&self, adapter: Option<&AdapterReport>) -> String {
        match self {
            Self::Cpu { threads, build } => {
                let threads = match threads.unwrap_or_else(rayon::current_num_threads) {
                    1 => "cpu-1-thread".to_string(),
                    n => format!("cpu-{n}-threads"),
                };
                // The best build is what a run uses, and goes unnamed.
                if *build == StepBuild::best() {
                    threads
                } else {
                    format!("{threads} {}", build.name())
                }
            }
            Self::Gpu(_) => match adapter {
                Some(a) => format!("gpu {} ({})", a.name, a.backend),
                None => "gpu (no adapter)".into(),
            },
        }
    }
}

/// The paths this machine offers: the CPU on one and on all threads (where there are more) with
/// the step's best build and on all threads with each of `cpu_builds` narrower than the best,
/// and the GPU path on every usable adapter wgpu offers.
pub fn default_paths(cpu_builds: &[StepBuild]) -> Vec<EnginePath> {
    let best = StepBuild::best();
    let mut paths = vec![EnginePath::Cpu {
        threads: Some(1),
        build: best,
    }];
    // On one core, all threads is one thread.
    if rayon::current_num_threads() > 1 {
        paths.push(EnginePath::Cpu {
            threads: None,
            build: best,
        });
    }
    for &build in cpu_builds.iter().filter(|&&b| b < best) {
        paths.push(EnginePath::Cpu {
            threads: None,
            build,
        });
    }
    for (i, adapter) in gpu::list_adapters().iter().enumerate() {
        if adapter.unusable.is_none() {
            paths.push(EnginePath::Gpu(i));
        }
    }
    paths
}

/// One measurement: one path at one trial count (and, on a GPU path, one steps per dispatch), over
/// its timed repetitions.
#[derive(Clone, Debug, Serialize)]
pub struct Measurement {
    /// The engine path's label: `cpu-1-thread`, `cpu-16-threads avx2`, `gpu NAME (BACKEND)`.
    pub path: String,
    /// Trials trained together in each repetition.
    pub trials: u32,
    /// GPU paths only.
    pub steps_per_dispatch: Option<u32>,
    /// Episodes per trial of each repetition: enough for `min_agent_steps`, more where setup would
    /// take over a tenth of a repetition.
    pub episodes: u32,
    /// Agent-steps of the last repetition: each episode's steps times the learners, summed over
    /// trials.
    pub agent_steps: u64,
    /// The steady state: agent-steps over the time of the steps (a repetition's wall clock less
    /// its setup), median over repetitions, with the slowest and fastest.
    pub agent_steps_per_s: f64,
    /// The slowest repetition's agent-steps per second of stepping (setup excluded).
    pub agent_steps_per_s_min: f64,
    /// The fastest repetition's agent-steps per second of stepping (setup excluded).
    pub agent_steps_per_s_max: f64,
    /// Seconds of a repetition (median) spent on setup (`engine::SetupClock`: allocation,
    /// first touch and starts, handing weights over, kernel compilation, upload, readback).
    pub setup_s: f64,
    /// Seconds of a repetition (median) spent stepping.
    pub steps_s: f64,
    /// GPU paths only: seconds of a repetition's steps (median) that the host spent in drains,
    /// mapping the records the device left and parsing them (`SetupClock::drain_seconds`).
    pub drain_s: Option<f64>,
    /// Agent-steps over a repetition's whole wall clock, setup included (median): what a run
    /// of these trials and episodes trains at.
    pub agent_steps_per_s_with_setup: f64,
    /// `agent_steps_per_s` times the task's fired rules per agent-step (2^n): rule consequents
    /// updated per second.
    pub fired_rule_updates_per_s: f64,
    /// `agent_steps_per_s` over the path's roofline bound (the CPU's, or its adapter's for a GPU
    /// path): at most about 1.
    pub fraction_of_bound: f64,
    /// GPU paths only: what `facl plan` predicts for this point on the adapter's profile.
    pub prediction: Option<Prediction>,
}

/// The cost model's prediction of a GPU point (`engine::cost::KernelCost` of its plan), beside
/// what was measured.
#[derive(Clone, Debug, Serialize)]
pub struct Prediction {
    /// The profile the plan used (`facl plan` on the adapter gives the same; a software adapter's
    /// instruction rate and bandwidth are the bench's measurements).
    pub profile: &'static str,
    /// Instructions per agent-step, counted from the composed kernel.
    pub instructions_per_agent_step: f64,
    /// Predicted agent-steps per second, every trial stepping to the end.
    pub agent_steps_per_s: f64,
    /// What the model says binds.
    pub binds: Binding,
    /// The measured steady rate over the predicted.
    pub measured_over_predicted: f64,
    /// The share of the plan's trial slots the point's trials kept busy, from each trial's
    /// agent-steps (`GroupPlan::trial_occupancy`): below 1 where trials end apart, as when some
    /// learn to end their episodes sooner, and the device waits for the longest. A masked lane
    /// costing as much as a busy one, the rate falls to the prediction times this; one costing
    /// nothing, it stays at the prediction.
    pub trial_occupancy: f64,
    /// The measured steady rate over the predicted times the trials' occupancy.
    pub measured_over_predicted_at_occupancy: f64,
}

/// One task's measurements: its size, every path's roofline, and its points against trials and
/// against steps per dispatch.
#[derive(Clone, Debug, Serialize)]
pub struct TaskBench {
    /// The task file, as given on the command line.
    pub task: String,
    /// The task in words (`Game::describe`), for the figure.
    pub description: String,
    /// Learners of the task; each makes one agent-step per game step.
    pub learners: usize,
    /// Per learner: inputs n and rules.
    pub inputs: Vec<usize>,
    /// Per learner: the rules `Π h_i` of its full grid.
    pub rules: Vec<usize>,
    /// Bytes of weights one trial holds, 8 per rule (actor and critic, f32) of every learner: what
    /// `memory_budget` is divided by.
    pub weight_bytes_per_trial: u64,
    /// The CPU paths' bound.
    pub roofline: Roofline,
    /// Each GPU path's bound, from its adapter's measured limits.
    pub gpu_rooflines: Vec<PathRoofline>,
    /// Against trials, every path.
    pub points: Vec<Measurement>,
    /// Against steps per dispatch, GPU paths.
    pub dispatch_points: Vec<Measurement>,
}

/// A GPU path's roofline for one task, from its adapter's measured limits.
#[derive(Clone, Debug, Serialize)]
pub struct PathRoofline {
    /// The GPU path's label, as in `Measurement::path`.
    pub path: String,
    /// The bound that adapter's triad bandwidth and multiply-add rate put on the task.
    pub roofline: Roofline,
}

/// The FRT pass of the paper's largest transfer (pursuit evader, 490 → 1,176,490 rules).
#[derive(Clone, Debug, Serialize)]
pub struct FrtBench {
    /// Rules of the source learner's rule base (`L_source`).
    pub source_rules: usize,
    /// Rules of the target learner's rule base (`L_target`).
    pub target_rules: usize,
    /// Median of five runs, seconds.
    pub fast_path_s: f64,
    /// One run of Algorithm 2's literal `L_source × L_target` loop, seconds (`None` if skipped).
    pub naive_s: Option<f64>,
    /// Whether the naive loop gave the fast path's weights bit for bit (`None` if skipped).
    pub identical: Option<bool>,
}

/// Which of a task's sweeps a point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sweep {
    /// Against trials (`TaskBench::points`).
    Trials,
    /// Against steps per dispatch (`TaskBench::dispatch_points`).
    StepsPerDispatch,
}

/// A point as it completes, with the task and sweep it belongs to: one line of `--jsonl`.
#[derive(Clone, Debug, Serialize)]
pub struct CompletedPoint<'a> {
    /// The task file, as in `TaskBench::task`.
    pub task: &'a str,
    /// The sweep the point belongs to.
    pub sweep: Sweep,
    /// The point itself.
    #[serde(flatten)]
    pub point: &'a Measurement,
}

/// What a bench tells its caller while it runs, and what stops it.
pub struct BenchHooks<'a> {
    /// Hears a line before each stage.
    pub progress: &'a dyn Fn(&str),
    /// Gets each point as soon as it is measured; an error stops the bench with it.
    pub point: &'a mut dyn FnMut(&CompletedPoint) -> Result<()>,
    /// Once raised, the point in progress is abandoned (its trials stop at their episodes' ends)
    /// and the bench returns what it measured before it (`BenchReport::stopped`).
    pub stop: Option<&'a AtomicBool>,
}

impl BenchHooks<'_> {
    fn stopping(&self) -> bool {
        self.stop.is_some_and(|s| s.load(Ordering::SeqCst))
    }
}

/// Everything a `facl bench` run measured: the machine, the adapters wgpu sees, each task's points
/// and the FRT pass.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Whether a stop (`BenchHooks::stop`) ended the bench before all its points: the tasks then
    /// hold the points measured before it, and no FRT pass.
    pub stopped: bool,
    /// The CPU's and the measured GPU adapters' bandwidth and arithmetic rate.
    pub machine: Machine,
    /// Every adapter wgpu lists, usable or not, as `facl adapters` shows them.
    pub adapters: Vec<AdapterReport>,
    /// One entry per task file, in `BenchOptions::tasks` order.
    pub tasks: Vec<TaskBench>,
    /// The FRT pass, when `BenchOptions::frt` asks for one.
    pub frt: Option<FrtBench>,
}

/// The CPU's roofline for `task`: all threads; weights cache-resident when every thread's
/// trial fits the last-level cache together.
fn cpu_roofline(task: &Task, machine: &Machine) -> Roofline {
    let cache_resident =
        trial_weight_bytes(task) * machine.threads as u64 <= machine.last_level_cache_bytes;
    Roofline::of(
        task,
        machine.bandwidth_all_threads_gbs,
        machine.gflops_all_threads,
        cache_resident,
    )
}

/// A GPU adapter's roofline for `task`. wgpu does not report an adapter's cache sizes, so the
/// memory bound always applies.
fn gpu_roofline(task: &Task, gpu: &GpuMachine) -> Roofline {
    Roofline::of(task, gpu.bandwidth_gbs, gpu.gflops, false)
}

/// What `facl plan` predicts for `trials` trials of the task at `path` on `gpu`'s profile
/// (a software adapter's rates as this bench measured them, `adapter`), against the
/// `measured` rate of a run whose trials made `trial_agent_steps`. A bench task is one shape,
/// so its plan is one group.
fn predict(
    gpu: &Gpu,
    adapter: &GpuMachine,
    path: &Path,
    trials: u32,
    options: &GpuOptions,
    measured: f64,
    trial_agent_steps: &[u64],
) -> Result<Prediction> {
    let task = sized(path, trials, 1)?;
    let model = adapter.applied(gpu.model());
    let groups = gpu::describe(&model, &TrialJob::every_trial(&task), options)?;
    let cost = &groups[0].cost;
    let trial_occupancy = groups[0].trial_occupancy(trial_agent_steps);
    Ok(Prediction {
        profile: model.profile.name,
        instructions_per_agent_step: cost.instructions_per_agent_step,
        agent_steps_per_s: cost.predicted_agent_steps_per_s,
        binds: cost.binds,
        measured_over_predicted: measured / cost.predicted_agent_steps_per_s,
        trial_occupancy,
        measured_over_predicted_at_occupancy: measured
            / (cost.predicted_agent_steps_per_s * trial_occupancy),
    })
}

/// A task with `trials` trials of `episodes` episodes, from its file.
fn sized(path: &Path, trials: u32, episodes: u32) -> Result<Task> {
    let mut spec = Task::load(path)?.spec;
    spec.run.trials = trials;
    spec.run.episodes = episodes;
    Task::from_spec(path, spec)
}

/// One repetition of a point: its agent-steps in all and per trial, wall clock, setup and
/// drain seconds.
struct Repetition {
    agent_steps: u64,
    trial_agent_steps: Vec<u64>,
    wall_s: f64,
    setup_s: f64,
    drain_s: f64,
}

impl Repetition {
    fn steps_s(&self) -> f64 {
        (self.wall_s - self.setup_s).max(f64::MIN_POSITIVE)
    }
}

fn run_once(
    task: &Task,
    path: &EnginePath,
    gpu: Option<&Gpu>,
    gpu_options: &GpuOptions,
    pool: &rayon::ThreadPool,
    stop: Option<&AtomicBool>,
) -> Result<Option<Repetition>> {
    let jobs: Vec<TrialJob> = TrialJob::every_trial(task)
        .into_iter()
        .map(|job| TrialJob { pause: stop, ..job })
        .collect();
    let setup = SetupClock::default();
    let start = Instant::now();
    let results = match (path, gpu) {
        (EnginePath::Gpu(_), Some(gpu)) => {
            gpu::run_on_timed(gpu, &jobs, &|_| {}, gpu_options, &setup)?
        }
        (EnginePath::Gpu(_), None) => {
            return Err(GpuErrorKind::NoAdapter("no GPU adapter".into()).into());
        }
        (EnginePath::Cpu { build, .. }, _) => {
            pool.install(|| cpu::run_timed(&jobs, &|_| {}, &setup, *build))?
        }
    };
    let wall_s = start.elapsed().as_secs_f64();
    // A stop cut the repetition short: its timing is not the point's.
    if stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
        return Ok(None);
    }
    let trial_agent_steps: Vec<u64> = results
        .iter()
        .map(|r| {
            r.episodes.iter().map(|e| u64::from(e.steps)).sum::<u64>() * task.learners.len() as u64
        })
        .collect();
    Ok(Some(Repetition {
        agent_steps: trial_agent_steps.iter().sum(),
        trial_agent_steps,
        wall_s,
        setup_s: setup.seconds(),
        drain_s: setup.drain_seconds(),
    }))
}

/// Episodes per trial with which the steps take `STEPS_PER_SETUP` times setup, from a
/// repetition of `episodes` episodes: setup is a cost per trial, the steps grow with the
/// episodes.
fn steady_episodes(episodes: u32, measured: &Repetition) -> u32 {
    let needed = f64::from(episodes) * STEPS_PER_SETUP * measured.setup_s / measured.steps_s();
    (needed.ceil() as u64).clamp(u64::from(episodes), MAX_EPISODES) as u32
}

/// A point's timed repetitions, after an untimed warm-up: the episodes per trial they ran, and
/// the repetitions. Unless `fixed`, the first repetition at `episodes` also sizes them: if setup
/// took more than a tenth of it, it is dropped and every repetition runs the episodes
/// `steady_episodes` asks. (The warm-up cannot size them: its first touch of fresh memory is slower than that of
/// the repetitions, which reuse what the one before freed.) `None` where `stop` was raised
/// before the last repetition ended.
#[allow(clippy::too_many_arguments)]
fn time_point(
    path: &Path,
    trials: u32,
    episodes: Episodes,
    engine: &EnginePath,
    gpu: Option<&Gpu>,
    gpu_options: &GpuOptions,
    repetitions: usize,
    stop: Option<&AtomicBool>,
) -> Result<Option<(u32, Vec<Repetition>)>> {
    let threads = match engine {
        EnginePath::Cpu { threads, .. } => *threads,
        EnginePath::Gpu(_) => None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Run(format!("thread pool: {e}")))?;
    let once = |task: &Task| run_once(task, engine, gpu, gpu_options, &pool, stop);
    let asked = match episodes {
        Episodes::Exactly(e) | Episodes::AtLeast(e) => e,
    };
    let task = sized(path, trials, asked)?;
    // From the counts, before the point's jobs are built (`--trials` and `--max-trials` are
    // bounded by `--memory-budget` in weights only).
    train::check_counts(&train::TrialCounts::of(&task), train::EngineMemory::least())?;
    if once(&task)?.is_none() {
        return Ok(None);
    }
    let Some(first) = once(&task)? else {
        return Ok(None);
    };
    let (episodes, steady) = match episodes {
        Episodes::Exactly(e) => (e, e),
        Episodes::AtLeast(e) => (e, steady_episodes(e, &first)),
    };
    let (task, mut reps) = if steady == episodes {
        (task, vec![first])
    } else {
        (sized(path, trials, steady)?, Vec::new())
    };
    while reps.len() < repetitions {
        match once(&task)? {
            Some(rep) => reps.push(rep),
            None => return Ok(None),
        }
    }
    Ok(Some((steady, reps)))
}

/// Episodes per trial of a point's repetitions.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Episodes {
    /// At least these, more where setup would take over a tenth of a repetition.
    AtLeast(u32),
    /// These, unsized (points compared on equal work).
    Exactly(u32),
}

/// Times FRT between the first learners of two tasks.
pub fn time_frt(source: &Task, target: &Task, naive: bool) -> Result<FrtBench> {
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
        RuleTransfer::new(s, t, &options)
            .map_err(|e| Error::Run(format!("FRT: {}: {}", e.key, e.message)))
    };
    let fast = plan(Search::Auto)?;
    let apply = |p: &RuleTransfer| {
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
        .clamp(MIN_EPISODES, MAX_EPISODES) as u32
}

/// Runs the benchmark: reads every task file, measures the machine and each GPU path's adapter,
/// then times every task at every trial count on every path, the steps-per-dispatch sweep and the
/// FRT pass, telling `hooks` as it goes; a raised `hooks.stop` ends it with what it has.
pub fn run(options: &BenchOptions, hooks: &mut BenchHooks) -> Result<BenchReport> {
    let progress = hooks.progress;
    // Every task file is read and validated before the machine is measured (seconds).
    let probes = options
        .tasks
        .iter()
        .map(|path| sized(path, 1, 1).map_err(|e| e.named_by(NamedBy::Arg("--tasks"))))
        .collect::<Result<Vec<_>>>()?;
    let layouts = options
        .tasks
        .iter()
        .zip(&probes)
        .map(|(path, probe)| match options.lanes {
            Some(lanes) => gpu::Layout::forced(lanes, probe)
                .map_err(|message| Error::bad_input(path, "--lanes", message)),
            None => Ok(gpu::Layout::Auto),
        })
        .collect::<Result<Vec<_>>>()?;
    let frt_tasks = match &options.frt {
        Some((source, target, naive)) => {
            let load =
                |path: &Path, arg| Task::load(path).map_err(|e| e.named_by(NamedBy::Arg(arg)));
            Some((
                load(source, "--frt-source")?,
                load(target, "--frt-target")?,
                *naive,
            ))
        }
        None => None,
    };
    progress("measuring memory bandwidth and arithmetic rate");
    let mut machine = measure_machine();
    let mut devices = Vec::new();
    for path in &options.paths {
        if hooks.stopping() {
            break;
        }
        if let EnginePath::Gpu(i) = path {
            let gpu = Gpu::open_index(*i)?;
            let label = path.label(Some(&gpu.report));
            progress(&format!("measuring {label}: bandwidth and arithmetic rate"));
            machine.gpus.push(measure_gpu(&gpu, label)?);
            devices.push((*i, gpu));
        }
    }
    let device = |path: &EnginePath| match path {
        EnginePath::Gpu(i) => devices.iter().find(|(j, _)| j == i).map(|(_, g)| g),
        EnginePath::Cpu { .. } => None,
    };
    let stop = hooks.stop;
    let mut stopped = hooks.stopping();
    let mut tasks = Vec::new();
    for ((path, probe), layout) in options.tasks.iter().zip(probes).zip(layouts) {
        if stopped {
            break;
        }
        let task_name = path.display().to_string();
        let weight_bytes = trial_weight_bytes(&probe);
        let fits = |trials: u32| trials as u64 * weight_bytes <= options.memory_budget;
        let roof = cpu_roofline(&probe, &machine);
        let gpu_rooflines: Vec<PathRoofline> = machine
            .gpus
            .iter()
            .map(|g| PathRoofline {
                path: g.path.clone(),
                roofline: gpu_roofline(&probe, g),
            })
            .collect();
        // `fixed`: run these episodes per trial, unsized (the dispatch sweep compares steps per
        // dispatch on equal work: the episodes of its trial count's point).
        let timed = |trials: u32,
                     engine: &EnginePath,
                     gpu_options: &GpuOptions,
                     fixed: Option<u32>| {
            let episodes = match fixed {
                Some(e) => Episodes::Exactly(e),
                None => Episodes::AtLeast(episodes_for(&probe, trials, options.min_agent_steps)),
            };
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
            let Some((episodes, reps)) = time_point(
                path,
                trials,
                episodes,
                engine,
                gpu,
                gpu_options,
                options.repetitions,
                stop,
            )?
            else {
                return Ok(None);
            };
            let sorted = |value: fn(&Repetition) -> f64| {
                let mut values: Vec<f64> = reps.iter().map(value).collect();
                values.sort_by(f64::total_cmp);
                values
            };
            let rates = sorted(|r| r.agent_steps as f64 / r.steps_s());
            let median = median(&rates);
            let prediction = match gpu {
                Some(gpu) => {
                    let measured = machine
                        .gpus
                        .iter()
                        .find(|g| g.path == label)
                        .expect("every GPU path's adapter is measured before the tasks");
                    let last = &reps[reps.len() - 1];
                    Some(predict(
                        gpu,
                        measured,
                        path,
                        trials,
                        gpu_options,
                        median,
                        &last.trial_agent_steps,
                    )?)
                }
                None => None,
            };
            let bound = match engine {
                EnginePath::Cpu { .. } => roof.bound,
                EnginePath::Gpu(_) => {
                    gpu_rooflines
                        .iter()
                        .find(|r| r.path == label)
                        .expect("every GPU path's adapter is measured before the tasks")
                        .roofline
                        .bound
                }
            };
            Ok::<_, Error>(Some(Measurement {
                trials,
                steps_per_dispatch,
                episodes,
                agent_steps: reps[reps.len() - 1].agent_steps,
                agent_steps_per_s: median,
                agent_steps_per_s_min: rates[0],
                agent_steps_per_s_max: rates[rates.len() - 1],
                setup_s: self::median(&sorted(|r| r.setup_s)),
                steps_s: self::median(&sorted(Repetition::steps_s)),
                drain_s: matches!(engine, EnginePath::Gpu(_))
                    .then(|| self::median(&sorted(|r| r.drain_s))),
                agent_steps_per_s_with_setup: self::median(&sorted(|r| {
                    r.agent_steps as f64 / r.wall_s
                })),
                fired_rule_updates_per_s: median * roof.fired_rules_per_agent_step,
                fraction_of_bound: median / bound,
                prediction,
                path: label,
            }))
        };
        // Hands a completed point to the caller before keeping it; `None`: the bench was stopped.
        let mut keep = |point: Option<Measurement>, sweep, into: &mut Vec<Measurement>| {
            let Some(point) = point else {
                return Ok::<_, Error>(false);
            };
            (hooks.point)(&CompletedPoint {
                task: &task_name,
                sweep,
                point: &point,
            })?;
            into.push(point);
            Ok(true)
        };
        let counts = options.trial_counts.clone().unwrap_or_else(|| {
            std::iter::successors(Some(1u32), |t| t.checked_mul(4))
                .take_while(|&t| t <= options.max_trials)
                .collect()
        });
        let trial_options = GpuOptions {
            layout,
            ..GpuOptions::default()
        };
        let mut points = Vec::new();
        'trials: for trials in counts.into_iter().filter(|&t| fits(t)) {
            for engine in &options.paths {
                let point = timed(trials, engine, &trial_options, None)?;
                if !keep(point, Sweep::Trials, &mut points)? {
                    stopped = true;
                    break 'trials;
                }
            }
        }
        let mut dispatch_points = Vec::new();
        if fits(options.dispatch_trials) && !stopped {
            'engines: for engine in options
                .paths
                .iter()
                .filter(|e| matches!(e, EnginePath::Gpu(_)))
            {
                let label = engine.label(device(engine).map(|g| &g.report));
                let mut episodes = points
                    .iter()
                    .find(|p: &&Measurement| p.trials == options.dispatch_trials && p.path == label)
                    .map(|p| p.episodes);
                for &steps_per_dispatch in &options.dispatch_steps {
                    let gpu_options = GpuOptions {
                        steps_per_dispatch,
                        ..trial_options.clone()
                    };
                    let point = timed(options.dispatch_trials, engine, &gpu_options, episodes)?;
                    let point_episodes = point.as_ref().map(|p| p.episodes);
                    if !keep(point, Sweep::StepsPerDispatch, &mut dispatch_points)? {
                        stopped = true;
                        break 'engines;
                    }
                    episodes = point_episodes;
                }
            }
        }
        tasks.push(TaskBench {
            task: task_name,
            description: probe.game.as_game().describe(),
            learners: probe.learners.len(),
            inputs: probe
                .learners
                .iter()
                .map(|l| l.rule_base.inputs.len())
                .collect(),
            rules: probe.learners.iter().map(|l| l.rule_base.rules).collect(),
            weight_bytes_per_trial: weight_bytes,
            roofline: roof,
            gpu_rooflines,
            points,
            dispatch_points,
        });
    }
    let frt = match &frt_tasks {
        Some((source, target, naive)) if !stopped => {
            progress(if *naive {
                "FRT pass: fast path and naive loop"
            } else {
                "FRT pass: fast path"
            });
            Some(time_frt(source, target, *naive)?)
        }
        _ => None,
    };
    Ok(BenchReport {
        stopped,
        machine,
        adapters: gpu::list_adapters(),
        tasks,
        frt,
    })
}

#[cfg(test)]
mod tests {
    use super::{Repetition, median, steady_episodes};

    #[test]
    fn episodes_grow_until_setup_is_a_tenth_of_a_repetition() {
        let measured = |wall_s, setup_s| Repetition {
            agent_steps: 0,
            trial_agent_steps: Vec::new(),
            wall_s,
            setup_s,
            drain_s: 0.0,
        };
        // 1 s of setup and 1 s of 10 episodes' steps: 90 episodes make 9 s of steps.
        assert_eq!(steady_episodes(10, &measured(2.0, 1.0)), 90);
        // Setup already under a tenth: as asked.
        assert_eq!(steady_episodes(10, &measured(2.0, 0.05)), 10);
        // At most MAX_EPISODES.
        assert_eq!(steady_episodes(10, &measured(1.0, 0.99)), 1000);
    }

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&[4.0]), 4.0);
        assert_eq!(median(&[1.0, 2.0]), 1.5);
        assert_eq!(median(&[1.0, 2.0, 7.0]), 2.0);
        assert_eq!(median(&[1.0, 2.0, 4.0, 7.0]), 3.0);
    }
}
