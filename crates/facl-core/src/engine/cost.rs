//! What one agent-step costs at the least, and the ceiling a device's bandwidth and arithmetic
//! rate put on agent-steps per second: the roofline `facl bench` divides by and the cost model
//! `facl plan` predicts with.
//!
//! An agent-step is one FACL step of one learner. Its fuzzy work is every fired rule's critic
//! and actor read once and written once (16 bytes) and 12 flops (strength, two evaluations,
//! the next value, two updates); the game step, the noise and the fuzzification come on top,
//! so a measured rate stays below the ceiling (`docs/performance.md` states by how much).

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

/// Mean over the task's learners of 2^n: each learner makes one agent-step per game step, at
/// its own fired-rule count.
pub fn fired_rules_per_agent_step(task: &Task) -> f64 {
    task.learners
        .iter()
        .map(|l| l.rule_base.fired_count() as f64)
        .sum::<f64>()
        / task.learners.len().max(1) as f64
}
