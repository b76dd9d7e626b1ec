//! What an agent-step costs, two ways.
//!
//! `Roofline`: the least an agent-step's fuzzy work moves and computes, every fired rule's
//! critic and actor read once and written once (16 bytes) and 12 flops (strength, two
//! evaluations, the next value, two updates), and the ceiling a machine's measured bandwidth and
//! arithmetic rate put on agent-steps per second: what `facl bench` divides each point by.
//!
//! `KernelCost`: the cost model `facl plan` predicts with, from what the composed kernel executes
//! (`engine::gpu::count`: instructions and storage traffic per invocation) and a device's figures
//! (`DeviceRates`). Each of what can bind gives a bound in agent-steps per second: issuing the
//! instructions, gathering the storage accesses through the last-level cache, streaming them from
//! memory where the working set exceeds that cache, and draining the episode records to the host;
//! the lowest binds. An agent-step is one FACL step of one learner.

use std::ops::Range;

use serde::Serialize;

use crate::config::Task;

/// Bytes one fired rule moves per agent-step.
const BYTES_PER_FIRED_RULE: f64 = 16.0;
/// Flops one fired rule takes per agent-step.
const FLOPS_PER_FIRED_RULE: f64 = 12.0;

/// The bound a device puts on a task's agent-steps per second.
#[derive(Clone, Debug, Serialize)]
pub struct Roofline {
    /// Mean over the task's learners (each makes one agent-step per game step) of 2^n.
    pub fired_rules_per_agent_step: f64,
    /// Least bytes one agent-step moves: 16 per fired rule (its critic and actor read once and
    /// written once).
    pub bytes_per_agent_step: f64,
    /// Least flops of one agent-step's fuzzy work: 12 per fired rule.
    pub flops_per_agent_step: f64,
    /// Bound from the device's memory bandwidth.
    pub memory_bound: f64,
    /// Bound from the device's arithmetic rate.
    pub compute_bound: f64,
    /// The weights fit the device's last-level cache, so the memory bound does not bind
    /// (never set for a GPU: wgpu reports no cache sizes).
    pub cache_resident: bool,
    /// The ceiling in agent-steps per second: the lower of the two bounds, or `compute_bound` alone
    /// when the weights are cache-resident.
    pub bound: f64,
}

impl Roofline {
    /// The bound that `bandwidth_gbs` and `gflops` put on `task`; with `cache_resident` weights
    /// the memory bound does not bind.
    pub fn of(task: &Task, bandwidth_gbs: f64, gflops: f64, cache_resident: bool) -> Self {
        let fired = fired_rules_per_agent_step(task);
        let bytes = BYTES_PER_FIRED_RULE * fired;
        let flops = FLOPS_PER_FIRED_RULE * fired;
        let memory_bound = bandwidth_gbs * 1e9 / bytes;
        let compute_bound = gflops * 1e9 / flops;
        Self {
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

    /// Which of the two bounds sets `bound`.
    pub fn limit(&self) -> &'static str {
        if self.cache_resident || self.compute_bound < self.memory_bound {
            "compute"
        } else {
            "memory"
        }
    }
}

/// Bytes one gathered storage access moves through the cache at the least: a 32-byte sector
/// (a trial's fired rules lie a stride apart, and trials a trial's weights apart, so accesses are
/// not coalesced).
const SECTOR_BYTES: f64 = 32.0;
/// Bytes per second one host thread parses a drained record set at: 92.8 MB in 20–24 ms on this
/// project's 2-core EPYC VM (`docs/performance.md`, Drains).
const HOST_PARSE_BYTES_PER_S: f64 = 4.2e9;
/// Seconds a drain waits beyond its bytes: submitting the copy, mapping and polling.
const DRAIN_LATENCY_S: f64 = 1e-4;

/// What a device can do, as the cost model uses it (`engine::gpu::profile::DeviceProfile`).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct DeviceRates {
    /// Invocations' instructions the whole device issues per second.
    pub instructions_per_s: f64,
    /// Instructions one word of a spilled array costs (`engine::gpu::count::Count::local_words`).
    pub instructions_per_local_word: f64,
    /// Bytes of the last-level cache.
    pub l2_bytes: u64,
    /// The last-level cache's bandwidth, bytes per second.
    pub l2_bytes_per_s: f64,
    /// Device memory bandwidth, bytes per second.
    pub memory_bytes_per_s: f64,
    /// Host–device copy bandwidth, bytes per second.
    pub host_link_bytes_per_s: f64,
}

/// What a plan runs, as the cost model uses it: one invocation's work per dispatch and how the
/// plan spreads it.
#[derive(Clone, Copy, Debug)]
pub struct Workload {
    /// Instructions one invocation executes per dispatch (its longest path).
    pub instructions_per_dispatch: f64,
    /// Storage accesses one invocation makes per dispatch.
    pub storage_accesses_per_dispatch: f64,
    /// Their bytes.
    pub storage_bytes_per_dispatch: f64,
    /// Words of arrays indexed where the compiler cannot fold the index, per dispatch.
    pub local_words_per_dispatch: f64,
    /// Steps one dispatch runs.
    pub steps_per_dispatch: u32,
    /// Invocations per trial.
    pub lanes_per_trial: usize,
    /// Learners per trial: agent-steps per game step.
    pub learners: usize,
    /// Fraction of the device's resident invocations the plan keeps busy.
    pub busy_fraction: f64,
    /// Bytes of the device buffers a dispatch's steps touch: every trial's parameters and state,
    /// and the weights of the rules its steps fire (at most all of them).
    pub working_set_bytes: u64,
    /// Bytes one drain copies to the host and parses.
    pub drain_bytes: u64,
    /// Agent-steps between two drains.
    pub agent_steps_per_drain: f64,
}

/// What binds a plan (`KernelCost::binds`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Binding {
    /// Issuing the kernel's instructions.
    Issue,
    /// Gathering its storage accesses through the last-level cache.
    L2,
    /// Streaming them from device memory (the working set exceeds the cache).
    Memory,
    /// Copying and parsing the episode records on the host.
    Drain,
}

impl Binding {
    /// The name `facl plan` prints.
    pub fn name(self) -> &'static str {
        match self {
            Self::Issue => "instruction issue",
            Self::L2 => "L2 gathers",
            Self::Memory => "memory",
            Self::Drain => "host drain",
        }
    }
}

/// The cost model's prediction for a plan: each bound in agent-steps per second and which binds.
#[derive(Clone, Debug, Serialize)]
pub struct KernelCost {
    /// Instructions per agent-step: one invocation's per dispatch (counted from the kernel),
    /// times the lanes of a trial, over the steps of a dispatch and the learners.
    pub instructions_per_agent_step: f64,
    /// Words per agent-step of arrays the compiler must keep in memory (dynamically indexed),
    /// counted the same way.
    pub local_words_per_agent_step: f64,
    /// Bytes per agent-step through the last-level cache: each storage access a sector at
    /// the least.
    pub cache_bytes_per_agent_step: f64,
    /// The device's instruction rate times the busy fraction, over the instructions and the
    /// local words at the device's cost per word.
    pub issue_bound: f64,
    /// The cache's bandwidth times the busy fraction, over the cache bytes.
    pub l2_bound: f64,
    /// The memory's bandwidth times the busy fraction, over the cache bytes that miss: only where
    /// the working set exceeds the cache, whose share of it (`l2_bytes / working_set_bytes`)
    /// hits.
    pub memory_bound: Option<f64>,
    /// Agent-steps per drain over a drain's copy, parse and latency.
    pub drain_bound: f64,
    /// Bytes of device buffers the steps touch.
    pub working_set_bytes: u64,
    /// Bytes one drain copies and parses.
    pub drain_bytes: u64,
    /// The lowest of the device's bounds (issue, L2, memory), with the drain's time added: a
    /// drain's copy runs on the queue between dispatches.
    pub predicted_agent_steps_per_s: f64,
    /// The lowest bound.
    pub binds: Binding,
}

impl KernelCost {
    /// The bounds `device` puts on `work`.
    pub fn of(work: &Workload, device: &DeviceRates) -> Self {
        let per_agent_step = work.lanes_per_trial as f64
            / (f64::from(work.steps_per_dispatch.max(1)) * work.learners.max(1) as f64);
        let instructions = work.instructions_per_dispatch * per_agent_step;
        let local_words = work.local_words_per_dispatch * per_agent_step;
        let cache_bytes = work
            .storage_bytes_per_dispatch
            .max(work.storage_accesses_per_dispatch * SECTOR_BYTES)
            * per_agent_step;
        let busy = work.busy_fraction;
        let bound = |rate: f64, per_step: f64| rate * busy / per_step.max(f64::MIN_POSITIVE);
        let issue_bound = bound(
            device.instructions_per_s,
            instructions + device.instructions_per_local_word * local_words,
        );
        let l2_bound = bound(device.l2_bytes_per_s, cache_bytes);
        // Gathers spread over the working set miss the cache in the share of it the cache
        // cannot hold.
        let miss = 1.0 - device.l2_bytes as f64 / work.working_set_bytes.max(1) as f64;
        let memory_bound = (work.working_set_bytes > device.l2_bytes)
            .then(|| bound(device.memory_bytes_per_s, cache_bytes * miss));
        let drain_bytes = work.drain_bytes as f64;
        let drain_s = DRAIN_LATENCY_S
            + drain_bytes / device.host_link_bytes_per_s
            + drain_bytes / HOST_PARSE_BYTES_PER_S;
        let drain_bound = work.agent_steps_per_drain / drain_s;
        let mut bounds = vec![(Binding::Issue, issue_bound), (Binding::L2, l2_bound)];
        bounds.extend(memory_bound.map(|b| (Binding::Memory, b)));
        let device_bound = bounds.iter().map(|b| b.1).fold(f64::INFINITY, f64::min);
        bounds.push((Binding::Drain, drain_bound));
        let binds = bounds
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|b| b.0)
            .expect("the issue bound is always there");
        Self {
            instructions_per_agent_step: instructions,
            local_words_per_agent_step: local_words,
            cache_bytes_per_agent_step: cache_bytes,
            issue_bound,
            l2_bound,
            memory_bound,
            drain_bound,
            working_set_bytes: work.working_set_bytes,
            drain_bytes: work.drain_bytes,
            predicted_agent_steps_per_s: 1.0 / (1.0 / device_bound + 1.0 / drain_bound),
            binds,
        }
    }
}

/// The share of a plan's trial slots that a run's trials kept busy, from each trial's
/// agent-steps (`agent_steps`, in the plan's trial order). `KernelCost` predicts a rate with
/// every slot busy to the end; trials that end at different steps leave slots idle, because
/// trials that step in lockstep (`trials_in_lockstep` consecutive ones, a subgroup's) hold
/// their slots until the longest of them ends, and each set of batches run at once
/// (`concurrent_batches`: trial ranges, one set after another) lasts at least as long as its
/// longest trial at the rate of one of the `trial_slots` the device steps at once. 1 when
/// every trial runs the same steps and the sets fill the slots.
pub fn trial_occupancy(
    agent_steps: &[u64],
    concurrent_batches: &[Vec<Range<usize>>],
    trials_in_lockstep: usize,
    trial_slots: usize,
) -> f64 {
    let longest = |trials: &[u64]| trials.iter().copied().max().unwrap_or(0);
    let span: u64 = concurrent_batches
        .iter()
        .map(|set| {
            let batches = || set.iter().map(|batch| &agent_steps[batch.clone()]);
            let held: u64 = batches()
                .flat_map(|batch| batch.chunks(trials_in_lockstep.max(1)))
                .map(|lockstep| lockstep.len() as u64 * longest(lockstep))
                .sum();
            let set_longest = batches().map(longest).max().unwrap_or(0);
            held.max(trial_slots as u64 * set_longest)
        })
        .sum();
    agent_steps.iter().sum::<u64>() as f64 / span.max(1) as f64
}

/// Mean over the task's learners of 2^n: each learner makes one agent-step per game step, at
/// its own fired-rule count.
pub fn fired_rules_per_agent_step(task: &Task) -> f64 {
    task.learners
        .iter()
        .map(|l| l.rule_base.fired_count() as f64)
        .sum::<f64>()
        / task.learners.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1,000 instructions and 100 storage accesses of 8 bytes per invocation and dispatch of 10
    /// steps, one lane, one learner, the whole device busy: 100 instructions and 10 sectors
    /// (320 bytes) per agent-step; drains of 1 MB each 10^9 agent-steps.
    fn work(working_set_bytes: u64) -> Workload {
        Workload {
            instructions_per_dispatch: 1_000.0,
            storage_accesses_per_dispatch: 100.0,
            storage_bytes_per_dispatch: 800.0,
            local_words_per_dispatch: 0.0,
            steps_per_dispatch: 10,
            lanes_per_trial: 1,
            learners: 1,
            busy_fraction: 1.0,
            working_set_bytes,
            drain_bytes: 1_000_000,
            agent_steps_per_drain: 1e9,
        }
    }

    fn device(
        instructions_per_s: f64,
        l2_bytes_per_s: f64,
        memory_bytes_per_s: f64,
    ) -> DeviceRates {
        DeviceRates {
            instructions_per_s,
            instructions_per_local_word: 4.0,
            l2_bytes: 50 << 20,
            l2_bytes_per_s,
            memory_bytes_per_s,
            host_link_bytes_per_s: 1e10,
        }
    }

    #[test]
    fn the_lowest_bound_binds() {
        // 10^12 instructions/s over 100: 10^10; 6.4 TB/s over 320 B: 2 × 10^10.
        let issue = KernelCost::of(&work(1 << 20), &device(1e12, 6.4e12, 3.2e12));
        assert_eq!(issue.instructions_per_agent_step, 100.0);
        assert_eq!(issue.cache_bytes_per_agent_step, 320.0);
        assert_eq!(issue.issue_bound, 1e10);
        assert_eq!(issue.l2_bound, 2e10);
        // The working set fits the cache: no memory bound.
        assert_eq!(issue.memory_bound, None);
        assert_eq!(issue.binds, Binding::Issue);
        // A slower cache binds.
        let l2 = KernelCost::of(&work(1 << 20), &device(1e12, 0.32e12, 3.2e12));
        assert_eq!((l2.l2_bound, l2.binds), (1e9, Binding::L2));
        // A working set of 100 MiB, twice the cache: half the gathers miss, from a memory here
        // slower than the cache.
        let memory = KernelCost::of(&work(100 << 20), &device(1e12, 6.4e12, 0.16e12));
        assert_eq!(memory.memory_bound, Some(1e9));
        assert_eq!(memory.binds, Binding::Memory);
        // A drain of 10^9 agent-steps per 0.1 ms + 0.1 ms (copy) + 0.238 ms (parse): 2.28 × 10^12
        // per second, below a device 1,000 times faster.
        let drain = KernelCost::of(&work(1 << 20), &device(1e15, 6.4e15, 3.2e15));
        assert_eq!(drain.binds, Binding::Drain);
        let expected = 1e9 / (1e-4 + 1e-4 + 1e6 / 4.2e9);
        assert!((drain.drain_bound / expected - 1.0).abs() < 1e-12);
        // The prediction adds the drain's time to the device's: below both.
        let expected = 1.0 / (1.0 / 1e10 + 1.0 / issue.drain_bound);
        assert!((issue.predicted_agent_steps_per_s / expected - 1.0).abs() < 1e-12);
        // Half the device busy halves every device bound.
        let half = KernelCost::of(
            &Workload {
                busy_fraction: 0.5,
                ..work(1 << 20)
            },
            &device(1e12, 6.4e12, 3.2e12),
        );
        assert_eq!((half.issue_bound, half.l2_bound), (5e9, 1e10));
        // 250 spilled words per dispatch, 25 per agent-step, at 4 instructions each: 200 in all.
        let spilled = KernelCost::of(
            &Workload {
                local_words_per_dispatch: 250.0,
                ..work(1 << 20)
            },
            &device(1e12, 6.4e12, 3.2e12),
        );
        assert_eq!(spilled.local_words_per_agent_step, 25.0);
        assert_eq!(spilled.issue_bound, 5e9);
    }

    #[test]
    fn trials_that_end_apart_leave_slots_idle() {
        let one_set = |trials: usize| vec![vec![0..trials]];
        // Equal trials filling the slots: every slot busy to the end.
        assert_eq!(trial_occupancy(&[100; 16], &one_set(16), 8, 16), 1.0);
        // Sixteen trials on sixteen slots, one of them three times as long as the rest: the run
        // lasts 300 steps of 16 slots, of which 15 × 100 + 300 are worked.
        let mut steps = [100; 16];
        steps[3] = 300;
        assert_eq!(
            trial_occupancy(&steps, &one_set(16), 8, 16),
            1800.0 / 4800.0
        );
        // 256 trials queued on those slots: the long trial's subgroup of 8 holds 8 slots for
        // 300 steps, the other 31 subgroups 100 each; idle only inside its subgroup.
        let mut many = [100; 256];
        many[3] = 300;
        let worked = 255.0 * 100.0 + 300.0;
        assert_eq!(
            trial_occupancy(&many, &one_set(256), 8, 16),
            worked / (8.0 * 300.0 + 31.0 * 8.0 * 100.0)
        );
        // Batches run one after another (a device whose dispatches do not overlap): each set
        // lasts its own longest trial, a set of 8 on 16 slots half of them idle.
        let sets = vec![vec![0..8], vec![8..16]];
        assert_eq!(trial_occupancy(&[100; 16], &sets, 8, 16), 0.5);
        // Trials of several batches run together in one set.
        assert_eq!(
            trial_occupancy(&[100; 16], &[vec![0..8, 8..16]], 8, 16),
            1.0
        );
    }
}
