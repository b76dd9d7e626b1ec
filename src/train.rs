//! Trains a set of trial jobs on the chosen backend and says what ran them.

use std::time::{Duration, Instant};

use crate::engine::{TrialJob, TrialResult, cpu};
use crate::error::Result;

/// Which engine trains the trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    Cpu,
}

pub struct Training {
    pub results: Vec<TrialResult>,
    pub backend: Backend,
    pub adapter: Option<serde_json::Value>,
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

pub fn train(
    jobs: &[TrialJob],
    backend: Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    let start = Instant::now();
    let results = match backend {
        Backend::Cpu => cpu::run(jobs, progress),
    };
    Ok(Training {
        results,
        backend,
        adapter: None,
        wall: start.elapsed(),
    })
}
