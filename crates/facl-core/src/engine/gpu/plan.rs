//! Memory planning: how many trials go into one batch so that every buffer of the batch fits
//! the adapter's binding and buffer limits, how a batch's weights are spread over the kernel's
//! weight bindings, and which batches run together. A batch too large for one binding is
//! split, never truncated.
//!
//! A batch whose trials' weights fit one binding holds as many whole trials as that binding
//! takes: its kernel addresses weights with no division and no switch. The batches of one wave
//! (as many as the device's memory holds) are dispatched side by side in the same submissions,
//! each with its own buffers and bind group, so that a task too large for one binding still
//! fills the device at once. Only a trial larger than one binding needs the split accessor.

use std::ops::Range;

use super::GpuOptions;
use super::buffers::RECORD_CURSOR_WORDS;
pub use super::buffers::WEIGHT_BINDINGS;
use super::layout::{KernelLayout, STEPS_PER_BURST, Shape};
use super::profile::DeviceModel;
use crate::engine::TrialJob;
use crate::error::{GpuErrorKind, Result};
use crate::noise;

/// Record sets of a batch, which take turns: the device runs a drain on one while the host
/// parses the other.
pub const RECORD_SETS: usize = 2;
/// Words of a record set's head per trial, after the record slots: the trial's record count
/// in the drain and its pause flag (`shaders/trials.wgsl`).
const RECORD_HEAD_WORDS: usize = 2;

/// The words of a batch's buffers for the trials of one shape group, drained as `Drains` says:
/// derived once, read by the planner (each trial's share, before the batches are formed) and by
/// the allocator (`kernel::Batch::new`, the buffers of a batch of so many trials).
#[derive(Clone, Debug, PartialEq)]
pub struct BatchLayout {
    /// f32 words of one trial's weights.
    pub trial_weight_words: u64,
    /// Words of one trial's parameter block.
    pub param_words: usize,
    /// Words of the longest list of a trial's recorded episodes.
    pub longest_record_list: usize,
    /// Words of one trial's state.
    pub state_words: usize,
    /// Record slots of one trial per drain.
    pub record_slots: usize,
    /// Words of one episode record.
    pub record_words: usize,
    /// Words of one recorded trial's trajectory (the longest episode's).
    pub trajectory_words: usize,
    /// Whether any trial records a trajectory.
    pub trajectories: bool,
}

impl BatchLayout {
    /// The layout of `jobs` (all of `shape`) drained as `drains` says.
    pub fn of(shape: &Shape, jobs: &[&TrialJob], drains: &Drains) -> Self {
        let max_steps = jobs
            .iter()
            .map(|j| j.task.run().max_steps)
            .max()
            .unwrap_or(1);
        Self {
            trial_weight_words: shape.trial_weight_words(),
            param_words: shape.params_layout().words,
            longest_record_list: jobs.iter().map(|j| j.record.len()).max().unwrap_or(0),
            state_words: shape.state_layout().words,
            record_slots: drains.records_per_drain as usize,
            record_words: shape.record_layout().words,
            trajectory_words: shape.trajectory_stride(max_steps),
            trajectories: records_trajectories(jobs),
        }
    }

    /// Record slots of a batch of `trials` trials per drain, which its trials fill in the order
    /// their episodes end: as many as all of them can leave.
    pub fn batch_record_slots(&self, trials: usize) -> usize {
        trials * self.record_slots
    }

    /// Word of a record set's records (`Records::words`) where the heads of `trials` trials
    /// begin, after the slots (`Control::record_heads`).
    pub fn record_heads(&self, trials: usize) -> usize {
        self.batch_record_slots(trials) * self.record_words
    }

    /// Words of one record set of `trials` trials: the cursor, the slots, the heads.
    pub fn record_set_words(&self, trials: usize) -> usize {
        RECORD_CURSOR_WORDS + self.record_heads(trials) + RECORD_HEAD_WORDS * trials
    }

    /// Words at the start of a record set that hold the cursor and the first `slots` records:
    /// what a drain copies back.
    pub fn record_prefix_words(&self, slots: usize) -> usize {
        RECORD_CURSOR_WORDS + slots * self.record_words
    }

    /// Record slots the next drain of a batch of `trials` trials copies back, after one that
    /// wrote `written`: half as many more and one trial's slots (episodes shorten while the
    /// trials learn, and a small batch's counts vary most), at most all. A drain that wrote
    /// more is copied again (`kernel::drain`): a second round trip, which waits for the other
    /// record set's drain, so the margin is wide. A batch's first drains, before any count,
    /// copy all.
    pub fn copied_slots(&self, written: usize, trials: usize) -> usize {
        (written + written / 2 + self.record_slots).min(self.batch_record_slots(trials))
    }

    /// Bytes of one trial's parameters, with the longest list of recorded episodes.
    fn trial_param_bytes(&self) -> u64 {
        4 * (self.param_words + self.longest_record_list) as u64
    }

    fn trial_state_bytes(&self) -> u64 {
        4 * self.state_words as u64
    }

    /// Bytes of one trial's share of one record set.
    fn trial_record_bytes(&self) -> u64 {
        4 * (RECORD_HEAD_WORDS + self.record_slots * self.record_words) as u64
    }

    fn trial_trajectory_bytes(&self) -> u64 {
        if self.trajectories {
            4 * self.trajectory_words as u64
        } else {
            0
        }
    }

    /// Device bytes of one trial, weights included.
    pub fn trial_bytes(&self) -> u64 {
        4 * self.trial_weight_words
            + self.trial_param_bytes()
            + self.trial_state_bytes()
            + RECORD_SETS as u64 * self.trial_record_bytes()
            + self.trial_trajectory_bytes()
    }
}

/// How the trials of one shape group run: their batches, the batches' weight bindings and
/// buffers, and the waves of batches dispatched together.
#[derive(Clone, Debug, PartialEq)]
pub struct DevicePlan {
    /// Trial ranges, in job order, one per batch.
    pub batches: Vec<Range<usize>>,
    /// f32 words per weight binding; a batch's weights fill binding 0 first, then 1, …
    pub words_per_binding: u64,
    /// Weight bindings the largest batch fills (1 to `WEIGHT_BINDINGS`).
    pub weight_bindings: u64,
    /// Batch ranges (indices into `batches`) run together, in the same submissions.
    pub waves: Vec<Range<usize>>,
    /// The words of the batches' buffers.
    pub layout: BatchLayout,
}

/// Splits `trials` trials of `layout` into batches and the batches into waves. `binding_bytes` is the most
/// one storage binding may hold (the adapter's limit, or less to force splitting);
/// `max_trials_per_batch` is the most trials one dispatch can reach (workgroups per dimension²
/// × trials per workgroup); `device_trials` the most the device's memory holds at once, or
/// `None` for a software adapter, whose memory is the host's: there each wave is one batch, as
/// its dispatches run one after another anyway and each batch held at once costs host memory.
/// With `one_weight_binding`, a batch's weights stay in one
/// binding whenever a trial fits one: more batches instead of the split accessor, which
/// divides and switches at every access (a SIMD adapter executes all four arms).
pub fn plan(
    trials: usize,
    layout: &BatchLayout,
    binding_bytes: u64,
    max_trials_per_batch: usize,
    device_trials: Option<usize>,
    one_weight_binding: bool,
) -> Result<DevicePlan> {
    // Word addresses are u32 in the kernel: the four bindings together stay below 2^32 words.
    // Even, so that no rule's (actor, critic) pair straddles two bindings.
    let words_per_binding = (binding_bytes / 4).min(u64::from(u32::MAX) / WEIGHT_BINDINGS) & !1;
    let weight_capacity = WEIGHT_BINDINGS * words_per_binding;
    let weight_words = layout.trial_weight_words;
    if weight_words > weight_capacity {
        return Err(GpuErrorKind::Limits(format!(
            "one trial holds {} MiB of weights, more than the {} weight bindings of this adapter can hold ({} MiB each); \
             use the CPU backend for this rule base",
            (weight_words * 4) >> 20,
            WEIGHT_BINDINGS,
            (words_per_binding * 4) >> 20
        ))
        .into());
    }
    let mut per_batch = (weight_capacity / weight_words.max(1)) as usize;
    if one_weight_binding && weight_words <= words_per_binding {
        per_batch = per_batch.min((words_per_binding / weight_words.max(1)) as usize);
    }
    let param_bytes = layout.trial_param_bytes();
    if param_bytes > binding_bytes {
        return Err(GpuErrorKind::Limits(format!(
            "one trial's parameters take {param_bytes} bytes, more than one storage binding of this adapter holds",
        ))
        .into());
    }
    per_batch = per_batch.min((binding_bytes / param_bytes.max(1)) as usize);
    // A record set holds its cursor beside the trials' shares.
    let cursor_bytes = 4 * RECORD_CURSOR_WORDS as u64;
    for (what, bytes, fixed) in [
        ("state", layout.trial_state_bytes(), 0),
        ("episode records", layout.trial_record_bytes(), cursor_bytes),
        ("trajectory", layout.trial_trajectory_bytes(), 0),
    ] {
        if bytes == 0 {
            continue;
        }
        if bytes + fixed > binding_bytes {
            return Err(GpuErrorKind::Limits(format!(
                "one trial's {what} take {bytes} bytes, more than one storage binding of this adapter ({binding_bytes} bytes)"
            ))
            .into());
        }
        per_batch = per_batch.min(((binding_bytes - fixed) / bytes) as usize);
    }
    let per_batch = per_batch
        .min(max_trials_per_batch)
        .min(device_trials.unwrap_or(usize::MAX))
        .max(1);
    let batches: Vec<Range<usize>> = (0..trials)
        .step_by(per_batch)
        .map(|start| start..(start + per_batch).min(trials))
        .collect();
    let batches_per_wave = device_trials.map_or(1, |n| (n / per_batch).max(1));
    let waves = (0..batches.len())
        .step_by(batches_per_wave)
        .map(|start| start..(start + batches_per_wave).min(batches.len()))
        .collect();
    let batch_words = per_batch.min(trials) as u64 * weight_words;
    Ok(DevicePlan {
        batches,
        words_per_binding,
        weight_bindings: batch_words.div_ceil(words_per_binding).max(1),
        waves,
        layout: layout.clone(),
    })
}

/// Workgroup size the engine aims for when it packs several small trials into one workgroup.
const TARGET_WORKGROUP: usize = 64;

/// llvmpipe's limit on an invocation's loop iterations in all (gallivm's
/// `LP_MAX_TGSI_LOOP_ITERATIONS`), past which it ends every loop.
pub const SOFTWARE_LOOP_LIMIT: u64 = 65_535;

/// How a batch's steps are submitted: steps per dispatch, dispatches per drain, and the episode
/// records a trial can leave between two drains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drains {
    /// Steps one dispatch runs (bounds a dispatch's duration).
    pub steps_per_dispatch: u32,
    /// Dispatches between two drains of the records.
    pub dispatches_per_drain: u32,
    /// Episode records a trial can leave between two drains.
    pub records_per_drain: u32,
}

/// The drains of `shape` in `layout`. On a software adapter, a dispatch's steps stay within
/// half of llvmpipe's limit on loop iterations (a 1v3 step of one invocation per trial runs
/// about 400), and dispatches per drain grow to keep the steps per drain. A trial ends at most
/// one episode per burst of steps (the next starts at the burst's end), so one record slot per
/// burst of the drain means that no trial ever waits for record space.
pub fn drains(shape: &Shape, layout: KernelLayout, software: bool, options: &GpuOptions) -> Drains {
    let requested = options.steps_per_dispatch;
    let limit = options
        .loop_limit
        .or(software.then_some(SOFTWARE_LOOP_LIMIT));
    let (steps_per_dispatch, dispatches_per_drain) = match limit {
        None => (requested, options.dispatches_per_drain),
        Some(limit) => {
            let per_step = shape.loop_iterations_per_step(layout);
            let fitting = (limit / 2 / per_step).clamp(1, u64::from(u32::MAX)) as u32;
            let steps = requested.min(fitting);
            let per_drain = u64::from(requested) * u64::from(options.dispatches_per_drain);
            (steps, per_drain.div_ceil(u64::from(steps)) as u32)
        }
    };
    let bursts = steps_per_dispatch.div_ceil(STEPS_PER_BURST) * dispatches_per_drain;
    Drains {
        steps_per_dispatch,
        dispatches_per_drain,
        records_per_drain: options.records_per_drain.unwrap_or(bursts),
    }
}

/// Whether any of `jobs` records a trajectory: the kernel then has trajectory writes and a
/// trajectory buffer.
pub fn records_trajectories(jobs: &[&TrialJob]) -> bool {
    jobs.iter().any(|job| !job.record.is_empty())
}

/// The batches and waves of `jobs` (all of `shape`) on this adapter.
pub fn plan_batches(
    shape: &Shape,
    trials_per_group: usize,
    target: &DeviceModel,
    jobs: &[&TrialJob],
    drains: &Drains,
    options: &GpuOptions,
) -> Result<DevicePlan> {
    let layout = BatchLayout::of(shape, jobs, drains);
    let mut binding = target
        .limits
        .max_storage_buffer_binding_size
        .min(target.limits.max_buffer_size);
    if let Some(forced) = options.max_binding_bytes {
        binding = binding.min(forced);
    }
    let max_dim = target.limits.max_compute_workgroups_per_dimension as usize;
    // A wave's buffers take at most 80% of the device's memory (its profile's: wgpu does not
    // report it), the rest left to the driver; an 8 GiB card gets waves of 6.4 GiB, not one
    // of 9.6 GB that fails. A software adapter's memory is the host's, which `check_memory`
    // covers.
    let device_trials = (!target.software).then(|| {
        ((target.profile.memory_gib << 30) / 5 * 4 / layout.trial_bytes().max(1)).max(1) as usize
    });
    let device_trials = match options.max_wave_trials {
        Some(cap) => Some(device_trials.map_or(cap, |n| n.min(cap)).max(1)),
        None => device_trials,
    };
    plan(
        jobs.len(),
        &layout,
        binding,
        max_dim * max_dim * trials_per_group,
        device_trials,
        options.one_weight_binding,
    )
}

/// The most invocations a workgroup of the kernel may have on an adapter with `limits` (each
/// holds a (u, V) pair of the reduction in workgroup memory).
pub fn max_lanes(limits: &wgpu::Limits) -> usize {
    (limits
        .max_compute_invocations_per_workgroup
        .min(limits.max_compute_workgroup_size_x) as usize)
        .min(limits.max_compute_workgroup_storage_size as usize / 8)
}

/// The most trials a workgroup holds: as many as fit `TARGET_WORKGROUP` lanes and the
/// adapter's limits, at least one.
pub fn most_trials_per_group(layout: KernelLayout, limits: &wgpu::Limits) -> Result<usize> {
    let lanes_per_trial = layout.lanes_per_trial();
    let max_lanes = max_lanes(limits);
    if lanes_per_trial > max_lanes {
        return Err(GpuErrorKind::Limits(format!(
            "a controller fires {lanes_per_trial} rules per state, more than this adapter's {max_lanes} invocations per workgroup",
        ))
        .into());
    }
    Ok((TARGET_WORKGROUP.min(max_lanes) / lanes_per_trial).max(1))
}

/// What one trial's step costs in the kernel, in lane-instructions, by the parts the choice of
/// lanes per trial weighs (static SPIR-V op counts of composed kernels, rounded: issue 33's
/// review). The lead's shared work, once per trial and step: each input observed and its
/// membership taken, one Philox4x32-10 block per four learners (its `mul_hi` built from 16-bit
/// halves), each body's RK2 step, each learner's reward, TD error and update steps. Each fired
/// rule: its corner's index and strength from the n memberships, its consequents loaded, fired
/// and summed twice (x_t, x_{t+1}) and updated once, wherever it lies. Each lane: its loops'
/// control and reading the shares; each level of the two sums' trees, per learner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneWork {
    /// Fired rules of the largest controller.
    pub fired_rules: usize,
    /// Learners of the task.
    pub learners: usize,
    /// Bodies of the game.
    pub bodies: usize,
}

impl LaneWork {
    const PER_INPUT: f64 = 55.0;
    const PHILOX_BLOCK: f64 = 480.0;
    const PER_BODY: f64 = 150.0;
    const PER_LEARNER: f64 = 30.0;
    const PER_RULE_PASS: f64 = 6.0;
    const PER_RULE_PASS_AND_INPUT: f64 = 4.0;
    const PER_LANE: f64 = 40.0;
    const PER_TREE_LEVEL: f64 = 10.0;

    /// The work of `shape`'s kernel.
    pub fn of(shape: &Shape) -> Self {
        Self {
            fired_rules: shape.fired_rules,
            learners: shape.learners,
            bodies: shape.bodies,
        }
    }

    fn inputs(&self) -> f64 {
        f64::from(self.fired_rules.trailing_zeros())
    }

    /// The lead's instructions per step.
    fn shared(&self) -> f64 {
        let learners = self.learners as f64;
        let blocks = self.learners.div_ceil(noise::GAUSSIANS_PER_BLOCK) as f64;
        learners * (self.inputs() * Self::PER_INPUT + Self::PER_LEARNER)
            + blocks * Self::PHILOX_BLOCK
            + self.bodies as f64 * Self::PER_BODY
    }

    /// Instructions per fired rule and step, over its three passes.
    fn per_rule(&self) -> f64 {
        3.0 * (Self::PER_RULE_PASS + Self::PER_RULE_PASS_AND_INPUT * self.inputs())
    }

    /// Instructions each of `lanes` lanes adds per step for being one.
    fn per_lane(&self, lanes: usize) -> f64 {
        let levels = f64::from(lanes.trailing_zeros());
        Self::PER_LANE + 2.0 * levels * Self::PER_TREE_LEVEL * self.learners as f64
    }

    /// Lane-instructions of one trial's step over `lanes` lanes: what the device issues.
    pub fn instructions(&self, lanes: usize) -> f64 {
        self.shared()
            + self.fired_rules as f64 * self.per_rule()
            + lanes as f64 * self.per_lane(lanes)
    }

    /// Instructions the lead runs one after another in a step over `lanes` lanes (the shared
    /// work, its own share of the rules, its lane's part): the step's critical path.
    pub fn critical_path(&self, lanes: usize) -> f64 {
        self.shared()
            + self.fired_rules.div_ceil(lanes) as f64 * self.per_rule()
            + self.per_lane(lanes)
    }
}

/// Resident invocations per lane-instruction a GPU issues each cycle (an H100 SM: 2,048 resident
/// threads, four schedulers issuing a 32-wide instruction each per cycle), and the cycles an
/// invocation waits between dependent instructions: with fewer than 6/16 = 37.5% of the resident
/// invocations busy, a step is as long as its critical path, however few instructions it issues.
const RESIDENT_PER_ISSUE: f64 = 16.0;
const DEPENDENT_LATENCY_CYCLES: f64 = 6.0;

/// Lanes per trial for `trials` trials of `work` on a GPU with `resident` resident invocations:
/// the power of two L from 1 to `work`'s fired rules and `max_lanes` whose step takes the
/// fewest estimated cycles, the larger of the issue bound (all trials' lane-instructions at the
/// device's issue rate) and the latency bound (the critical path, each instruction waiting
/// for the last); the fewer lanes on a tie. More lanes shorten the critical path but add their
/// own instructions, so L grows only while the device would otherwise wait on latency: few
/// trials of a many-rule task get many lanes, many trials one.
pub fn lanes_per_trial(work: LaneWork, trials: usize, resident: usize, max_lanes: usize) -> usize {
    let most = work.fired_rules.min(max_lanes).max(1);
    let issue_rate = resident as f64 / RESIDENT_PER_ISSUE;
    let cycles = |lanes: usize| {
        let issue = trials as f64 * work.instructions(lanes) / issue_rate;
        let latency = work.critical_path(lanes) * DEPENDENT_LATENCY_CYCLES;
        issue.max(latency)
    };
    (0..=most.ilog2())
        .map(|k| 1usize << k)
        .min_by(|&a, &b| cycles(a).total_cmp(&cycles(b)))
        .expect("one layout at least")
}

/// How many of `trials` trials share a workgroup on a device of `compute_units` units: at most
/// `most_trials_per_group`, and few enough that every unit gets a workgroup where the trials
/// allow (a workgroup runs on one unit: 10 trials of 1v1 packed 8 to a workgroup would use two
/// of an H100's 132 SMs, or one of lavapipe's two threads). A power of two, so that the kernels
/// the planner can choose are few enough to validate.
pub fn trials_per_group(
    layout: KernelLayout,
    limits: &wgpu::Limits,
    trials: usize,
    compute_units: usize,
) -> Result<usize> {
    let most = most_trials_per_group(layout, limits)?;
    let spread = (trials / compute_units.max(1)).clamp(1, most);
    Ok(1 << spread.ilog2())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 400 bytes of parameters, 60 of state, 1,000 per record set.
    fn batch_layout(trial_weight_words: u64) -> BatchLayout {
        BatchLayout {
            trial_weight_words,
            param_words: 100,
            longest_record_list: 0,
            state_words: 15,
            record_slots: 2,
            record_words: 124,
            trajectory_words: 40,
            trajectories: false,
        }
    }

    #[test]
    fn a_trial_takes_its_share_of_every_buffer() {
        let layout = batch_layout(1_000);
        assert_eq!(layout.trial_record_bytes(), 1_000);
        assert_eq!(layout.trial_bytes(), 4_000 + 400 + 60 + 2 * 1_000);
        let recording = BatchLayout {
            trajectories: true,
            longest_record_list: 3,
            ..layout
        };
        assert_eq!(recording.trial_bytes(), 4_000 + 412 + 60 + 2 * 1_000 + 160);
        // The cursor, three trials' 2 × 124-word slots, then their heads (6 words).
        assert_eq!(layout.record_heads(3), 3 * 248);
        assert_eq!(layout.record_set_words(3), 1 + 3 * 248 + 6);
        assert_eq!(layout.record_prefix_words(2), 1 + 248);
    }

    #[test]
    fn a_drain_copies_back_a_little_more_than_the_last_one_wrote() {
        // 65,536 trials of 32 slots; the last drain wrote 170,000 records.
        let layout = BatchLayout {
            record_slots: 32,
            ..batch_layout(1_000)
        };
        assert_eq!(layout.copied_slots(170_000, 65_536), 170_000 + 85_000 + 32);
        // Never more than the batch's slots: a trial alone copies all 32.
        assert_eq!(layout.copied_slots(0, 1), 32);
        assert_eq!(layout.copied_slots(2_000_000, 65_536), 65_536 * 32);
    }

    #[test]
    fn pursuit_1v3_on_lavapipe_fits_fourteen_trials_per_binding() {
        // 2 × 1,176,490 f32 per trial; 128 MiB per binding → 14 trials per binding, 57 in four.
        let plan = plan(
            100,
            &batch_layout(2 * 1_176_490),
            128 << 20,
            usize::MAX,
            None,
            false,
        )
        .unwrap();
        assert_eq!(plan.words_per_binding, 32 << 20);
        assert_eq!(plan.batches, vec![0..57, 57..100]);
        assert_eq!(plan.weight_bindings, 4);
    }

    #[test]
    fn small_bindings_split_into_more_batches_without_losing_trials() {
        let plan = plan(20, &batch_layout(980), 8_000, usize::MAX, None, false).unwrap();
        // 2,000 words per binding, 8,000 in four: 8 trials by weights, 7 by records (a record
        // set holds its 4-byte cursor beside 1,000 bytes a trial).
        assert_eq!(plan.batches, vec![0..7, 7..14, 14..20]);
        assert_eq!(plan.weight_bindings, 4);
        assert_eq!(
            super::plan(8, &batch_layout(980), 64_000, usize::MAX, None, false)
                .unwrap()
                .weight_bindings,
            1
        );
    }

    #[test]
    fn software_adapters_keep_each_batch_in_one_weight_binding() {
        // Territory 1v2: 2 × 25,000 f32 per trial; 128 MiB per binding → 671 trials per
        // binding: 1,024 trials run as two single-binding batches instead of one split batch.
        let split = plan(
            1024,
            &batch_layout(50_000),
            128 << 20,
            usize::MAX,
            None,
            false,
        )
        .unwrap();
        assert_eq!((split.batches.len(), split.weight_bindings), (1, 2));
        let one = plan(
            1024,
            &batch_layout(50_000),
            128 << 20,
            usize::MAX,
            None,
            true,
        )
        .unwrap();
        assert_eq!(one.batches, vec![0..671, 671..1024]);
        assert_eq!(one.waves, vec![0..1, 1..2]);
        assert_eq!(one.weight_bindings, 1);
        // A trial larger than one binding still splits.
        let big = plan(
            100,
            &batch_layout(2 * 1_176_490),
            8 << 20,
            usize::MAX,
            None,
            true,
        )
        .unwrap();
        assert_eq!(big.weight_bindings, 4);
    }

    #[test]
    fn batches_run_together_as_far_as_the_device_memory_allows() {
        // Pursuit 1v3 on an H100: 2 GiB per binding holds 228 trials; 1,024 trials are five
        // batches, one wave, when the memory holds them all.
        let trial = batch_layout(2 * 1_176_490);
        let one = plan(1024, &trial, 2 << 30, usize::MAX, Some(usize::MAX), true).unwrap();
        assert_eq!(one.batches.len(), 5);
        assert_eq!(one.batches[0], 0..228);
        assert_eq!((one.weight_bindings, one.waves.len()), (1, 1));
        assert_eq!(one.waves[0], 0..5);
        // Memory for 500 trials at once: two batches per wave.
        let two = plan(1024, &trial, 2 << 30, usize::MAX, Some(500), true).unwrap();
        assert_eq!(two.waves, vec![0..2, 2..4, 4..5]);
        // Less than one binding's worth: batches shrink to the memory.
        let small = plan(1024, &trial, 2 << 30, usize::MAX, Some(100), true).unwrap();
        assert_eq!(small.batches[0], 0..100);
        assert_eq!(small.waves.len(), 11);
    }

    #[test]
    fn lanes_grow_only_while_the_step_waits_on_latency() {
        let h100 = 270_336;
        let pursuit_1v1 = LaneWork {
            fired_rules: 8,
            learners: 1,
            bodies: 2,
        };
        let pursuit_1v3 = LaneWork {
            fired_rules: 128,
            learners: 1,
            bodies: 4,
        };
        let territory_1v2 = LaneWork {
            fired_rules: 32,
            learners: 3,
            bodies: 3,
        };
        // (work, trials, lanes): 1v3's 128 rules are 90% of its one-lane step, so 1,024 trials
        // (0.4% of the H100's resident invocations) take every rule its lane; 65,536 trials
        // issue enough to hide latency with 2 lanes, 2^20 with 1.
        for (work, trials, lanes) in [
            (pursuit_1v3, 10, 128),
            (pursuit_1v3, 1_024, 128),
            (pursuit_1v3, 65_536, 2),
            (pursuit_1v3, 1 << 20, 1),
            (pursuit_1v1, 1_024, 8),
            (pursuit_1v1, 65_536, 4),
            (pursuit_1v1, 1 << 20, 1),
            (territory_1v2, 1_024, 32),
            (territory_1v2, 65_536, 2),
        ] {
            assert_eq!(
                lanes_per_trial(work, trials, h100, 1024),
                lanes,
                "{work:?} at {trials} trials"
            );
        }
        // A workgroup of 64 invocations bounds the 128-rule controller.
        assert_eq!(lanes_per_trial(pursuit_1v3, 1, h100, 64), 64);
        // Sharing never makes a step issue fewer instructions, only wait less.
        for lanes in [2, 8, 32, 128] {
            assert!(pursuit_1v3.instructions(lanes) > pursuit_1v3.instructions(1));
            assert!(pursuit_1v3.critical_path(lanes) < pursuit_1v3.critical_path(lanes / 2));
        }
    }

    #[test]
    fn a_trial_larger_than_all_weight_bindings_is_an_error() {
        assert!(plan(1, &batch_layout(10_000), 8_000, usize::MAX, None, false).is_err());
    }
}
