//! The GPU engine: the same algorithm as `engine::cpu`, in WGSL compute shaders (`shaders/`),
//! on whatever adapter wgpu finds (software adapters included).
//!
//! Jobs are grouped by kernel shape (same game, bodies, drives, learner inputs and MF counts;
//! numbers such as ranges, rates, speeds and rewards may differ per trial). Each group gets one
//! kernel; its trials are split into batches that fit the adapter's binding limits
//! (`plan`), and each batch runs to the end of its episodes on the device (`kernel`).
//!
//! Kernel layouts (`Layout`, `shaders/layouts/`): L lanes per trial, L a power of two from 2 to
//! the 2^n fired rules, each lane looping over 2^n / L of them (u and V summed over the L lanes
//! in shared memory), or one invocation per trial looping over them all; a trial's shared work
//! (game step, observation, memberships, exploration draw) is done once, by its lead lane. On a
//! GPU the planner picks the L whose step takes the fewest estimated cycles, issue or latency
//! bound (`plan::lanes_per_trial`); on a software adapter, one invocation per trial. Every
//! layout composes the same shader functions and shares all host code.
//!
//! Agreement with the CPU path (tests `gpu_*`, on lavapipe, every layout): the random stream is
//! bit-exact (Gaussians within 2e-6: shared polynomials, a driver may fuse multiply-adds); one step's fired rules are exact and its
//! strengths, u, V, δ and weights agree within WGSL's error bounds; over 50 steps each GPU
//! position stays within 0.1% of the median distance between two trials' positions (7e-6
//! measured); learning curves agree within the trials' 95% confidence interval; divergence
//! stops a trial at the same learner and episode, within one step.

mod buffers;
pub mod count;
pub mod device;
mod kernel;
pub mod layout;
pub mod plan;
pub mod profile;
mod staging;
mod unroll;

use std::time::Duration;

pub use buffers::{Access, BatchBuffer, Binding};
pub use device::{AdapterLimits, AdapterReport, Gpu, list_adapters};
use layout::Shape;
pub use layout::{KernelLayout, Variant};
pub use plan::SOFTWARE_LOOP_LIMIT;
use profile::DeviceModel;
pub use staging::WEIGHT_STAGING_BYTES;

use super::cost::{KernelCost, Workload};
use super::{SetupClock, TrialJob, TrialResult};
use crate::config::Task;
use crate::error::{GpuErrorKind, Result};

/// Which kernel layout runs a group of trials (`layout::KernelLayout`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Layout {
    /// One invocation per trial on a CPU adapter; on a GPU, the lanes per trial whose step
    /// takes the fewest estimated cycles (`plan::lanes_per_trial`).
    #[default]
    Auto,
    /// One lane per fired rule.
    RulePerLane,
    /// One invocation per trial, looping over all its fired rules with no barriers
    /// (`trial_per_invocation.wgsl`).
    TrialPerInvocation,
    /// This many lanes per trial (a power of two; at most one per fired rule).
    LanesPerTrial(usize),
}

impl From<KernelLayout> for Layout {
    fn from(layout: KernelLayout) -> Self {
        match layout {
            KernelLayout::RuleLanes(lanes) => Self::LanesPerTrial(lanes),
            KernelLayout::TrialPerInvocation => Self::TrialPerInvocation,
        }
    }
}

impl Layout {
    /// The layout with `lanes` lanes per trial for `task` (`--lanes`), or what is allowed: a
    /// power of two from 1 to the rules the task's largest controller fires.
    pub fn forced(lanes: usize, task: &Task) -> std::result::Result<Self, String> {
        let fired_rules = Shape::of(task).fired_rules;
        if lanes.is_power_of_two() && lanes <= fired_rules {
            return Ok(Self::LanesPerTrial(lanes));
        }
        let allowed: Vec<String> = KernelLayout::all(fired_rules)
            .iter()
            .map(|l| l.lanes_per_trial().to_string())
            .collect();
        Err(format!(
            "{lanes} lanes per trial: allowed are powers of two from 1 to the {fired_rules} rules \
             this task's largest controller fires ({})",
            allowed.join(", ")
        ))
    }

    /// The layout for `trials` trials of a kernel doing `work` on a device with `resident`
    /// resident invocations (`None`: a CPU-type adapter) and workgroups of at most `max_lanes`
    /// invocations. A software adapter runs each workgroup as SIMD loops and spills all lanes'
    /// state at every barrier, so sharing a trial among lanes is slower there than one
    /// invocation per trial (docs/performance.md).
    pub fn resolve(
        self,
        resident: Option<usize>,
        work: plan::LaneWork,
        trials: usize,
        max_lanes: usize,
    ) -> KernelLayout {
        let most = work.fired_rules.min(max_lanes);
        match (self, resident) {
            (Self::RulePerLane, _) => KernelLayout::with_lanes(most),
            (Self::TrialPerInvocation, _) | (Self::Auto, None) => KernelLayout::TrialPerInvocation,
            (Self::LanesPerTrial(lanes), _) => KernelLayout::with_lanes(lanes.min(most)),
            (Self::Auto, Some(resident)) => {
                KernelLayout::with_lanes(plan::lanes_per_trial(work, trials, resident, max_lanes))
            }
        }
    }
}

/// How the GPU engine runs.
#[derive(Clone, Debug, PartialEq)]
pub struct GpuOptions {
    /// How trials are spread over invocations.
    pub layout: Layout,
    /// Steps one dispatch runs at most. Bounds a dispatch's duration (desktop drivers reset a
    /// GPU that is busy for seconds).
    pub steps_per_dispatch: u32,
    /// Dispatches submitted between two drains of the episode records.
    pub dispatches_per_drain: u32,
    /// Episode records each trial can hold between drains; a trial waits when its slots are
    /// full. `None`: one per burst of steps of a drain, so that none ever waits.
    pub records_per_drain: Option<u32>,
    /// Caps the bytes of one storage binding below the adapter's limit (forces splitting).
    pub max_binding_bytes: Option<u64>,
    /// Caps the trials dispatched side by side (in batches of one wave). `None`: as many as
    /// the device's memory holds; one batch at a time on a software adapter.
    pub max_wave_trials: Option<usize>,
    /// Keep each batch's weights in one binding when a trial fits one (more batches, run side
    /// by side, instead of the split accessor's division and switch at every access). `false`
    /// spreads a batch over four bindings wherever it exceeds one.
    pub one_weight_binding: bool,
    /// Sum a trial's rule lanes by subgroup operations where the adapter has them (wgpu's
    /// `SUBGROUP`); `false`: by the tree in workgroup memory on every adapter.
    pub subgroups: bool,
    /// Longest wait for the device at one drain.
    pub poll_timeout: Duration,
    /// The adapter's limit on one invocation's loop iterations, which bounds the steps of a
    /// dispatch. `None`: llvmpipe's (`SOFTWARE_LOOP_LIMIT`) on software adapters, none on GPUs.
    pub loop_limit: Option<u64>,
}

impl Default for GpuOptions {
    fn default() -> Self {
        Self {
            layout: Layout::Auto,
            steps_per_dispatch: 250,
            dispatches_per_drain: 4,
            records_per_drain: None,
            max_binding_bytes: None,
            max_wave_trials: None,
            one_weight_binding: true,
            subgroups: true,
            poll_timeout: Duration::from_secs(600),
            loop_limit: None,
        }
    }
}

/// Results in job order, as `engine::cpu::run` gives them, and the adapter that produced them.
#[derive(Clone, Debug)]
pub struct GpuRun {
    /// One result per job, in job order.
    pub results: Vec<TrialResult>,
    /// The adapter that trained them: name, backend, driver and limits.
    pub adapter: AdapterReport,
}

/// Trains every job on the adapter the engine picks; `progress(episodes)` is called as episode
/// records are drained.
pub fn run(
    jobs: &[TrialJob],
    progress: &(dyn Fn(u64) + Sync),
    options: &GpuOptions,
) -> Result<GpuRun> {
    let gpu = Gpu::open()?;
    let results = run_on(&gpu, jobs, progress, options)?;
    Ok(GpuRun {
        results,
        adapter: gpu.report.clone(),
    })
}

/// Jobs grouped by kernel shape, in order of first appearance; members are job indices.
fn group_by_shape(jobs: &[TrialJob]) -> Vec<(Shape, Vec<usize>)> {
    let mut groups: Vec<(Shape, Vec<usize>)> = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        let shape = Shape::of(job.task);
        match groups.iter_mut().find(|(s, _)| *s == shape) {
            Some((_, members)) => members.push(i),
            None => groups.push((shape, vec![i])),
        }
    }
    groups
}

/// The batches `run_on` would use, one plan per shape group (for tests and benchmarks).
pub fn plans(gpu: &Gpu, jobs: &[TrialJob], options: &GpuOptions) -> Result<Vec<plan::DevicePlan>> {
    let model = gpu.model();
    group_by_shape(jobs)
        .into_iter()
        .map(|(shape, members)| {
            let group_jobs: Vec<&TrialJob> = members.iter().map(|&i| &jobs[i]).collect();
            Ok(plan_group(&model, options, &shape, &group_jobs)?.2)
        })
        .collect()
}

/// The kernel variant, drains and batches of one shape group's jobs on `target`.
/// A task the adapter's limits refuse is an error naming the adapter.
fn plan_group(
    target: &DeviceModel,
    options: &GpuOptions,
    shape: &Shape,
    jobs: &[&TrialJob],
) -> Result<(Variant, plan::Drains, plan::DevicePlan)> {
    plan_group_within_limits(target, options, shape, jobs).map_err(|e| e.on_adapter(&target.name))
}

fn plan_group_within_limits(
    target: &DeviceModel,
    options: &GpuOptions,
    shape: &Shape,
    jobs: &[&TrialJob],
) -> Result<(Variant, plan::Drains, plan::DevicePlan)> {
    let layout = options.layout.resolve(
        target.resident(),
        plan::LaneWork::of(shape),
        jobs.len(),
        plan::max_lanes(&target.limits),
    );
    let trials_per_group = plan::trials_per_group(
        layout,
        &target.limits,
        jobs.len(),
        target.profile.compute_units as usize,
    )?;
    let drains = plan::drains(shape, layout, target.software, options);
    let mut plan = plan::plan_batches(shape, trials_per_group, target, jobs, &drains, options)?;
    // Workgroups spread over the compute units by the trials dispatched together, which a
    // wave may hold fewer of than the jobs (1,024 trials of 1v3 on lavapipe are waves of 14).
    let wave_trials = plan
        .waves
        .iter()
        .map(|wave| plan.batches[wave.clone()].iter().map(|b| b.len()).sum())
        .max()
        .unwrap_or(jobs.len());
    let spread = plan::trials_per_group(
        layout,
        &target.limits,
        wave_trials,
        target.profile.compute_units as usize,
    )?;
    let trials_per_group = if spread < trials_per_group {
        plan = plan::plan_batches(shape, spread, target, jobs, &drains, options)?;
        spread
    } else {
        trials_per_group
    };
    let variant = Variant {
        layout,
        trials_per_group,
        split_weights: plan.weight_bindings > 1,
        trajectories: plan::records_trajectories(jobs),
        subgroup_cluster: Variant::subgroup_cluster(
            layout,
            target.subgroup_size.filter(|_| options.subgroups),
        ),
    };
    Ok((variant, drains, plan))
}

/// How the engine runs one shape group's trials on a device (`facl plan`), for the largest
/// of its waves (the batches dispatched together).
#[derive(Clone, Debug, serde::Serialize)]
pub struct GroupPlan {
    /// Trials of the group, all its waves together.
    pub trials: usize,
    /// The kernel layout's name: `trial_per_invocation`, or `rule_lanes_L` with L lanes per trial.
    pub layout: String,
    /// Invocations that step one trial: 1, or L, a power of two up to the 2^n fired rules.
    pub lanes_per_trial: usize,
    /// Trials that share one workgroup (several when L is small).
    pub trials_per_workgroup: usize,
    /// Invocations per workgroup: `trials_per_workgroup × lanes_per_trial`.
    pub workgroup_size: usize,
    /// Workgroups that run at once in the largest wave: one round of its dispatches, a dispatch
    /// per batch, where the device overlaps them (`DeviceModel::dispatches_overlap`), else its
    /// largest batch's.
    pub workgroups: usize,
    /// Compute units (SMs, CUs) given at least one of the workgroups that run at once.
    pub sm_busy_fraction: f64,
    /// Resident invocations the lanes that run at once occupy (lanes beyond them wait: at
    /// most 1).
    pub resident_fraction: f64,
    /// Trials the device steps at once: those that run at once, at most the resident
    /// invocations over the lanes per trial.
    pub trial_slots: usize,
    /// Trials that step in lockstep, a subgroup's (its invocations over the lanes per trial),
    /// or a workgroup's where the device has no subgroup size: their slots stay taken until
    /// the longest of them ends.
    pub trials_in_lockstep: usize,
    /// Trial ranges of the batches that run at once (a wave's, where the device overlaps their
    /// dispatches, else one batch), one set after another, in the group's trial order.
    #[serde(skip)]
    pub concurrent_batches: Vec<Vec<std::ops::Range<usize>>>,
    /// Batches the group's trials are split into, sized by the adapter's binding limits, each with
    /// its own buffers and bind group.
    pub batches: usize,
    /// Waves run one after another, each its own series of queue submissions; the batches of
    /// a wave share its submissions.
    pub submissions: usize,
    /// Weight bindings of one batch.
    pub weight_bindings: u64,
    /// A weight access divides by the binding size and switches on the binding.
    pub split_weights: bool,
    /// Bytes of the wave's device buffers.
    pub device_bytes: u64,
    /// Steps one dispatch runs at most: `--steps-per-dispatch`, or fewer within a software
    /// adapter's loop limit.
    pub steps_per_dispatch: u32,
    /// Dispatches submitted between two drains of the episode records: more where a loop limit
    /// shortens each dispatch, so that a drain still covers the steps asked.
    pub dispatches_per_drain: u32,
    /// Episode records a trial can leave per drain (one per burst of steps).
    pub records_per_drain: u32,
    /// The cost model (`engine::cost::KernelCost`): instructions per agent-step counted from
    /// the kernel, each bound, which binds and the predicted agent-steps per second.
    pub cost: KernelCost,
    /// The kernel compiled for it (`kernel_source` composes it: `facl plan --wgsl`).
    #[serde(skip)]
    pub variant: Variant,
}

/// The plan of every shape group of `jobs` on `target`.
pub fn describe(
    target: &DeviceModel,
    jobs: &[TrialJob],
    options: &GpuOptions,
) -> Result<Vec<GroupPlan>> {
    options.check()?;
    group_by_shape(jobs)
        .into_iter()
        .map(|(shape, members)| {
            let group_jobs: Vec<&TrialJob> = members.iter().map(|&i| &jobs[i]).collect();
            let (variant, drains, plan) = plan_group(target, options, &shape, &group_jobs)?;
            let wave_batches = |wave: &std::ops::Range<usize>| &plan.batches[wave.clone()];
            let largest = plan
                .waves
                .iter()
                .max_by_key(|wave| wave_batches(wave).iter().map(|b| b.len()).sum::<usize>())
                .map(wave_batches)
                .unwrap_or_default();
            let trials: usize = largest.iter().map(|b| b.len()).sum();
            // What runs at once: a round of the wave's dispatches where they overlap, else
            // one batch's dispatch, the largest.
            let concurrent: Vec<usize> = if target.dispatches_overlap {
                largest.iter().map(|b| b.len()).collect()
            } else {
                largest.iter().map(|b| b.len()).max().into_iter().collect()
            };
            let lanes = variant.layout.lanes_per_trial();
            let workgroups: usize = concurrent
                .iter()
                .map(|trials| trials.div_ceil(variant.trials_per_group))
                .sum();
            let concurrent_trials: usize = concurrent.iter().sum();
            let profile = target.profile;
            let resident_fraction = ((concurrent_trials * lanes) as f64
                / profile.resident_invocations() as f64)
                .min(1.0);
            let trial_slots = concurrent_trials
                .min(profile.resident_invocations() / lanes)
                .max(1);
            let trials_in_lockstep = target
                .subgroup_size
                .map_or(variant.trials_per_group, |size| {
                    (size / lanes).clamp(1, variant.trials_per_group)
                });
            let concurrent_batches = plan
                .waves
                .iter()
                .flat_map(|wave| {
                    let batches = wave_batches(wave).to_vec();
                    if target.dispatches_overlap {
                        vec![batches]
                    } else {
                        batches.into_iter().map(|batch| vec![batch]).collect()
                    }
                })
                .collect();
            let device_bytes = trials as u64 * plan.layout.trial_bytes();
            let executed = count_per_learner(
                &shape,
                group_jobs[0].task,
                variant,
                drains.steps_per_dispatch,
            )?;
            let work = Workload {
                instructions_per_dispatch: executed.instructions,
                storage_accesses_per_dispatch: executed.storage_accesses,
                storage_bytes_per_dispatch: executed.storage_bytes,
                local_words_per_dispatch: executed.local_words,
                steps_per_dispatch: drains.steps_per_dispatch,
                lanes_per_trial: lanes,
                learners: shape.learners,
                busy_fraction: resident_fraction,
                working_set_bytes: 4
                    * trials as u64
                    * (dispatch_weight_words(
                        group_jobs[0].task,
                        plan.layout.trial_weight_words,
                        drains.steps_per_dispatch,
                    ) + (plan.layout.param_words + plan.layout.state_words) as u64),
                drain_bytes: largest
                    .iter()
                    .map(|b| 4 * plan.layout.record_set_words(b.len()) as u64)
                    .sum(),
                agent_steps_per_drain: (trials * shape.learners) as f64
                    * f64::from(drains.steps_per_dispatch)
                    * f64::from(drains.dispatches_per_drain),
            };
            Ok(GroupPlan {
                trials: members.len(),
                layout: variant.layout.name(),
                lanes_per_trial: lanes,
                trials_per_workgroup: variant.trials_per_group,
                workgroup_size: variant.trials_per_group * lanes,
                workgroups,
                sm_busy_fraction: (workgroups as f64 / profile.compute_units as f64).min(1.0),
                resident_fraction,
                trial_slots,
                trials_in_lockstep,
                concurrent_batches,
                batches: plan.batches.len(),
                submissions: plan.waves.len(),
                weight_bindings: plan.weight_bindings,
                split_weights: variant.split_weights,
                device_bytes,
                steps_per_dispatch: drains.steps_per_dispatch,
                dispatches_per_drain: drains.dispatches_per_drain,
                records_per_drain: drains.records_per_drain,
                cost: KernelCost::of(&work, &target.rates),
                variant,
            })
        })
        .collect()
}

/// The weight words one trial of `task` can touch in a dispatch of `steps` steps: its fired rules'
/// weights (two words a rule) at every step, at most all `trial_weight_words`. The cost model's
/// working set: a step's gathers fall on the rules around the trial's state, not spread over its
/// whole table, so a 1v3 trial's 9 MiB of weights do not compete for the cache, only the rules
/// its dispatch fires (measured on lavapipe: with the whole tables as the working set, memory-bound
/// plans ran 1.3–1.8 × their prediction).
fn dispatch_weight_words(task: &crate::config::Task, trial_weight_words: u64, steps: u32) -> u64 {
    let fired: usize = task
        .learners
        .iter()
        .map(|learner| learner.rule_base.fired_count())
        .sum();
    (2 * fired as u64 * u64::from(steps)).min(trial_weight_words)
}

/// What one invocation of `variant`'s kernel of `shape` executes per dispatch of `steps` steps
/// (`count::count`). The count takes every learner's loops to the kernel's most fired rules and
/// inputs (its longest path), while each learner's own loops stop at its own: the kernel is
/// counted once with every learner at each learner's fired rules, and those counts averaged
/// over the learners (the game step, the same in each, once; each learner's work once).
fn count_per_learner(
    shape: &Shape,
    task: &crate::config::Task,
    variant: Variant,
    steps: u32,
) -> Result<count::Count> {
    let mut counted: Vec<(usize, count::Count)> = Vec::new();
    let mut each = Vec::new();
    for learner in &task.learners {
        let fired = learner.rule_base.fired_count();
        let executed = match counted.iter().find(|(f, _)| *f == fired) {
            Some(&(_, executed)) => executed,
            None => {
                let mut as_learner = shape.clone();
                as_learner.fired_rules = fired;
                let executed = count::count(
                    &as_learner.kernel_source(variant),
                    "main",
                    &[("steps", steps.into())],
                )?;
                counted.push((fired, executed));
                executed
            }
        };
        each.push(executed);
    }
    Ok(count::Count::mean(&each))
}

impl GroupPlan {
    /// The share of its trial slots a run of this group kept busy, from each trial's
    /// agent-steps in the group's order (`engine::cost::trial_occupancy`): what the predicted
    /// rate, which has every slot busy to the end, is to be scaled by.
    pub fn trial_occupancy(&self, agent_steps: &[u64]) -> f64 {
        crate::engine::cost::trial_occupancy(
            agent_steps,
            &self.concurrent_batches,
            self.trials_in_lockstep,
            self.trial_slots,
        )
    }

    /// The group's layout in words, four lines (`facl plan`, and `-v` of a run on the GPU).
    pub fn describe(&self) -> String {
        use crate::text::counted;
        format!(
            "{}: layout {} ({} per trial, {} per workgroup of {}), {}: {:.0}% of compute \
             units given work, {:.0}% of resident invocations busy\n  {} in {}, {} per \
             batch{}, {} of device buffers at once; {} steps per dispatch, {} per drain, {} per \
             trial and drain\n  cost model: {:.0} instructions, {:.0} words of spilled arrays and {:.0} cache bytes per agent-step \
             (counted from the kernel); bounds, M agent-steps/s: issue {:.1}, L2 {:.1}, memory {}, \
             drain {:.1} ({} per drain)\n  predicted {:.1} M agent-steps/s, bound by {}\n",
            counted(self.trials, "trial"),
            self.layout,
            counted(self.lanes_per_trial, "lane"),
            counted(self.trials_per_workgroup, "trial"),
            self.workgroup_size,
            counted(self.workgroups, "workgroup"),
            100.0 * self.sm_busy_fraction,
            100.0 * self.resident_fraction,
            counted(self.batches, "batch"),
            counted(self.submissions, "submission series"),
            counted(self.weight_bindings as usize, "weight binding"),
            if self.split_weights {
                " (a division and a switch at every weight access)"
            } else {
                ""
            },
            bytesize::ByteSize::b(self.device_bytes).display().iec(),
            self.steps_per_dispatch,
            counted(self.dispatches_per_drain as usize, "dispatch"),
            counted(self.records_per_drain as usize, "record"),
            self.cost.instructions_per_agent_step,
            self.cost.local_words_per_agent_step,
            self.cost.cache_bytes_per_agent_step,
            self.cost.issue_bound / 1e6,
            self.cost.l2_bound / 1e6,
            self.cost.memory_bound.map_or_else(
                || "none (the working set fits the cache)".to_string(),
                |b| format!("{:.1}", b / 1e6)
            ),
            self.cost.drain_bound / 1e6,
            bytesize::ByteSize::b(self.cost.drain_bytes).display().iec(),
            self.cost.predicted_agent_steps_per_s / 1e6,
            self.cost.binds.name(),
        )
    }
}

/// `run` on an open device.
pub fn run_on(
    gpu: &Gpu,
    jobs: &[TrialJob],
    progress: &(dyn Fn(u64) + Sync),
    options: &GpuOptions,
) -> Result<Vec<TrialResult>> {
    run_on_timed(gpu, jobs, progress, options, &SetupClock::default())
}

/// `run_on`, counting on `setup` the time outside the dispatches: compiling each kernel, making
/// each batch's buffers and uploading its starts, reading its weights back.
pub fn run_on_timed(
    gpu: &Gpu,
    jobs: &[TrialJob],
    progress: &(dyn Fn(u64) + Sync),
    options: &GpuOptions,
    setup: &SetupClock,
) -> Result<Vec<TrialResult>> {
    options.check()?;
    setup.add_timeline();
    let model = gpu.model();
    let mut results: Vec<Option<TrialResult>> = vec![None; jobs.len()];
    for (shape, members) in group_by_shape(jobs) {
        let group_jobs: Vec<&TrialJob> = members.iter().map(|&i| &jobs[i]).collect();
        let (variant, drains, plan) = plan_group(&model, options, &shape, &group_jobs)?;
        let kernel = setup.time(|| kernel::Kernel::new(gpu, shape, variant, drains))?;
        let group_results = kernel.run(gpu, &group_jobs, &plan, progress, options, setup)?;
        for (i, result) in members.into_iter().zip(group_results) {
            results[i] = Some(result);
        }
    }
    Ok(results
        .into_iter()
        .map(|r| r.expect("every job belongs to one group"))
        .collect())
}

/// `Hyper`'s WGSL struct, generated from `facl::Hyper` (for probes of `shaders/facl.wgsl`).
pub fn hyper_wgsl() -> String {
    buffers::hyper_struct()
}

/// The composed kernel source for a task, as the engine would compile it (for validation).
pub fn kernel_source(task: &crate::config::Task, variant: Variant) -> String {
    Shape::of(task).kernel_source(variant)
}

/// The smallest subgroups the validated kernels are composed for: none (the workgroup tree),
/// lavapipe's 8 and a GPU's 32 (other sizes change only the cluster constant).
const VALIDATED_SUBGROUP_SIZES: [Option<usize>; 3] = [None, Some(8), Some(32)];

/// Every kernel variant the engine can compile for `task` (for validation): every layout (1, 2,
/// 4, … 2^n lanes per trial), every power of two of trials per workgroup up to what fits an
/// adapter with WebGPU's default limits or wgpu's downlevel ones (every adapter has at least
/// these; more invocations per workgroup give the same packings), one weight binding or four,
/// with and without trajectories, summing in workgroup memory or by subgroups.
pub fn kernel_variants(task: &crate::config::Task) -> Vec<Variant> {
    let shape = Shape::of(task);
    let mut variants = Vec::new();
    for layout in KernelLayout::all(shape.fired_rules) {
        for limits in [wgpu::Limits::default(), wgpu::Limits::downlevel_defaults()] {
            let Ok(most) = plan::most_trials_per_group(layout, &limits) else {
                continue;
            };
            let packings = (0..=most.ilog2()).map(|k| 1 << k);
            for (trials_per_group, split_weights) in packings.flat_map(|p| [(p, false), (p, true)])
            {
                for (trajectories, subgroup_size) in [false, true]
                    .into_iter()
                    .flat_map(|t| VALIDATED_SUBGROUP_SIZES.map(|size| (t, size)))
                {
                    let variant = Variant {
                        layout,
                        trials_per_group,
                        split_weights,
                        trajectories,
                        subgroup_cluster: Variant::subgroup_cluster(layout, subgroup_size),
                    };
                    if !variants.contains(&variant) {
                        variants.push(variant);
                    }
                }
            }
        }
    }
    variants
}

impl GpuOptions {
    /// Every count must be at least 1: a zero would never finish a batch.
    fn check(&self) -> Result<()> {
        for (name, value) in [
            ("steps_per_dispatch", self.steps_per_dispatch),
            ("dispatches_per_drain", self.dispatches_per_drain),
            ("records_per_drain", self.records_per_drain.unwrap_or(1)),
        ] {
            if value == 0 {
                return Err(GpuErrorKind::BadOption { option: name }.into());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_layout_weighs_the_step_and_is_per_trial_on_cpu_adapters() {
        let h100 = Some(profile::named("h100").unwrap().resident_invocations());
        let work = |fired_rules| plan::LaneWork {
            fired_rules,
            learners: 1,
            bodies: 2,
        };
        let lanes = |layout: Layout, resident, fired, trials| {
            layout
                .resolve(resident, work(fired), trials, 1024)
                .lanes_per_trial()
        };
        // (fired rules, trials, lanes per trial on an H100): `plan::lanes_per_trial`'s choice.
        for (fired, trials, expected) in [
            (8, 64, 8),
            (8, 65_536, 4),
            (8, 1 << 19, 1),
            (128, 1_024, 128),
            (128, 65_536, 2),
        ] {
            assert_eq!(lanes(Layout::Auto, h100, fired, trials), expected);
        }
        assert_eq!(lanes(Layout::Auto, None, 8, 1), 1);
        assert_eq!(lanes(Layout::RulePerLane, None, 8, 1 << 20), 8);
        assert_eq!(lanes(Layout::LanesPerTrial(4), None, 8, 1), 4);
        assert_eq!(lanes(Layout::TrialPerInvocation, h100, 8, 1), 1);
    }
}
