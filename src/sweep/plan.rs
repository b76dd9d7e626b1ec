//! How a sweep is cut into batches (chunks) and what memory they need; shards of the chunks.

use std::fmt::Write as _;
use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::Sweep;
use crate::config::Task;
use crate::error::{Error, Result};
use crate::output::episodes;
use crate::text::{bytes, counted, grouped};
use crate::train;

/// `I/N`: this process runs chunk c when `c % N == I` (I from 0, as Slurm's array task ids).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let parse = |s: &str| s.trim().parse::<usize>().ok();
        match text.split_once('/').map(|(i, n)| (parse(i), parse(n))) {
            Some((Some(index), Some(count))) if count >= 1 && index < count => {
                Ok(Self { index, count })
            }
            _ => Err(format!(
                "expected I/N with 0 ≤ I < N (e.g. 0/4, as $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT), got `{text}`"
            )),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// How the sweep is cut into batches and what memory it needs.
#[derive(Clone, Debug, PartialEq)]
pub struct ChunkPlan {
    pub jobs: usize,
    /// Bytes of weights of the largest trial (a transfer job's with its source weights).
    pub bytes_per_trial: u64,
    /// Source jobs of an experiment sweep (distinct source × trial; none without `frt`).
    pub source_jobs: usize,
    pub source_bytes_per_trial: u64,
    pub available: Option<u64>,
    /// Trials that fit in the available memory at once (`train::MemoryNeed`: weights, episode
    /// records and the engine's working memory).
    pub fit: Option<u64>,
    /// Most trials of one batch.
    pub batch: usize,
    /// Job ranges, in order.
    pub chunks: Vec<Range<usize>>,
    /// Source job ranges: source job `i` is trial `i % trials` of source task `i / trials`.
    pub source_chunks: Vec<Range<usize>>,
}

/// Ranges of at most `batch` consecutive jobs, a new range wherever `shape` changes.
fn cut<S: PartialEq>(jobs: usize, batch: usize, shape: impl Fn(usize) -> S) -> Vec<Range<usize>> {
    let mut chunks = Vec::new();
    let mut start = 0;
    for j in 1..=jobs {
        if j == jobs || j - start == batch || shape(j) != shape(start) {
            chunks.push(start..j);
            start = j;
        }
    }
    chunks
}

impl Sweep {
    /// Cuts the jobs into chunks of at most `chunk_trials` jobs (fewer if memory allows fewer),
    /// a new chunk wherever the rule-base shapes change; the source jobs of an experiment sweep
    /// likewise, a new source chunk wherever the source's inputs change (a weight file holds
    /// one schema). Refuses a sweep of which not even one trial fits, or whose counts do not
    /// (`check_counts`).
    pub fn plan(&self) -> Result<ChunkPlan> {
        self.check_counts()?;
        self.plan_chunks()
    }

    /// The plan of a sweep whose counts `check_counts` has passed.
    pub fn plan_chunks(&self) -> Result<ChunkPlan> {
        let jobs = self.grid.len();
        let t = self.trials as usize;
        let sources: &[Task] = self
            .experiment
            .as_ref()
            .map_or(&[], |stage| stage.sources_trained());
        let source_jobs = self.source_grid.len();
        let source_bytes_per_trial = sources
            .iter()
            .map(train::trial_weight_bytes)
            .max()
            .unwrap_or(0);
        let bytes = |j: usize| {
            let source = self
                .frt_source(j)
                .map_or(0, |(i, _)| train::trial_weight_bytes(self.source_task(i)));
            train::weight_bytes(&[self.job(j)]) + source
        };
        let bytes_per_trial = (0..jobs)
            .step_by(t)
            .map(bytes)
            .max()
            .unwrap_or(0)
            .max(source_bytes_per_trial);
        let records_per_trial = (0..jobs)
            .step_by(t)
            .map(|j| train::trial_record_bytes(self.job(j).task))
            .max()
            .unwrap_or(0);
        let limit = train::available_memory();
        let available = limit.map(|a| a.bytes);
        // The estimate of `train::train`'s memory check, for a chunk of `chunk_trials` trials.
        let need = train::MemoryNeed {
            trials_bytes: 0,
            per_trial: bytes_per_trial + records_per_trial,
            fixed: train::fixed_bytes(
                train::EngineMemory::cpu(),
                bytes_per_trial,
                self.spec.sweep.chunk_trials as usize,
                u64::MAX,
            ),
        };
        let fit = available.map(|a| need.trials_fitting(a));
        if fit == Some(0) {
            return Err(Error::bad_input(
                &self.file,
                "grid",
                format!(
                    "one trial needs {} of weights and episode records, and training {} more, but {}; \
                     use fewer membership functions or inputs, or a machine with more memory",
                    crate::text::bytes(need.per_trial),
                    crate::text::bytes(need.fixed),
                    limit.expect("a fit was computed"),
                ),
            ));
        }
        let batch = fit.map_or(self.spec.sweep.chunk_trials as u64, |f| {
            f.min(u64::from(self.spec.sweep.chunk_trials))
        }) as usize;
        let shape = |j: usize| -> Vec<usize> {
            self.job(j)
                .task
                .learners
                .iter()
                .map(|l| l.rule_base.rules)
                .collect()
        };
        let source_inputs = |i: usize| &self.source_task(i).spec.learners;
        Ok(ChunkPlan {
            jobs,
            bytes_per_trial,
            source_jobs,
            source_bytes_per_trial,
            available,
            fit,
            batch,
            chunks: cut(jobs, batch, shape),
            source_chunks: cut(source_jobs, batch, source_inputs),
        })
    }
}

impl Sweep {
    /// Refuses, from the counts alone and before any job or chunk is listed, a sweep whose
    /// results cannot fit in memory when it finishes: every job's episode records and its rows
    /// of `episodes.csv` are held together then (`report::write_results`), and every job and
    /// source job has its place in the chunk lists.
    pub fn check_counts(&self) -> Result<()> {
        let conditions = self.grid.conditions.len() as u64;
        let sources = self
            .experiment
            .as_ref()
            .map_or(0, |stage| stage.sources_trained().len()) as u64;
        let grid_columns = self.keys.len() as u64;
        let per_episode = self
            .points
            .iter()
            .map(|p| {
                train::episode_record_bytes(&p.task) + episodes::estimated_bytes(&p.task, 1, true)
                    - episodes::estimated_bytes(&p.task, 0, true)
                    + 17 * grid_columns
            })
            .max()
            .unwrap_or(0);
        let per_trial_job = per_episode
            .saturating_mul(u64::from(self.episodes))
            .saturating_add(train::TRIAL_BOOKKEEPING_BYTES);
        let per_point_trial = (self.points.len() as u64)
            .saturating_mul(conditions)
            .saturating_mul(per_trial_job)
            .saturating_add(sources.saturating_mul(train::TRIAL_BOOKKEEPING_BYTES));
        let trials = u64::from(self.trials);
        let jobs = trials.saturating_mul(self.points.len() as u64 * conditions);
        let program = train::fixed_bytes(train::EngineMemory::least(), 0, 0, 0);
        let ways = [
            train::Count {
                key: "sweep.trials",
                value: trials,
                per_unit: per_point_trial,
                rest: program,
            },
            train::Count {
                key: "run.episodes",
                value: u64::from(self.episodes),
                per_unit: per_episode.saturating_mul(jobs),
                rest: program.saturating_add(
                    (train::TRIAL_BOOKKEEPING_BYTES).saturating_mul(jobs + sources * trials),
                ),
            },
        ];
        let what = format!(
            "{} of {} episodes",
            counted(usize::try_from(jobs).unwrap_or(usize::MAX), "trial"),
            grouped(u64::from(self.episodes))
        );
        let parts = format!(
            "their episode records and rows, held together to write sweep.csv and episodes.csv, \
             and {} of the program",
            bytes(program)
        );
        train::refuse_counts(&self.file, &what, &parts, ways[0].need(), &ways)
    }
}

impl ChunkPlan {
    /// The chunks a shard runs (all of them without one).
    pub fn shard_chunks(&self, shard: Option<Shard>) -> Vec<usize> {
        (0..self.chunks.len())
            .filter(|c| shard.is_none_or(|s| c % s.count == s.index))
            .collect()
    }

    /// The source chunks whose weights chunk `chunk`'s FRT jobs start from, in order.
    pub fn sources_needed(&self, sweep: &Sweep, chunk: usize) -> Vec<usize> {
        let mut needed: Vec<usize> = self.chunks[chunk]
            .clone()
            .filter_map(|j| {
                let (i, _) = sweep.frt_source(j)?;
                Some(self.source_chunks.partition_point(|r| r.end <= i))
            })
            .collect();
        needed.sort_unstable();
        needed.dedup();
        needed
    }

    /// The plan in words, for the terminal before a sweep starts.
    pub fn describe(&self, sweep: &Sweep, shard: Option<Shard>) -> String {
        let mine = self.shard_chunks(shard);
        let my_jobs: usize = mine.iter().map(|&c| self.chunks[c].len()).sum();
        let conditions = match &sweep.experiment {
            Some(stage) => format!(
                " × {} conditions ({})",
                stage.conditions.len(),
                stage
                    .conditions
                    .iter()
                    .map(|c| c.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => String::new(),
        };
        let mut out = format!(
            "sweep: {}{conditions} × {} = {} {}trials of {} episodes",
            counted(sweep.points.len(), "point"),
            counted(sweep.trials as usize, "trial"),
            grouped(self.jobs as u64),
            if sweep.experiment.is_some() {
                "target "
            } else {
                ""
            },
            sweep.episodes
        );
        if let Some(s) = shard {
            let _ = write!(out, "; shard {s} runs {my_jobs} of them");
        }
        if let Some(stage) = sweep.experiment.as_ref().filter(|_| self.source_jobs > 0) {
            let sources = stage.sources_trained();
            let _ = write!(
                out,
                "\nsource: {} × {} = {} source trials of {} episodes \
                 (points with the same source.* values share one source run)",
                counted(sources.len(), "distinct source task"),
                counted(sweep.trials as usize, "trial"),
                grouped(self.source_jobs as u64),
                super::grid::episodes_text(sources)
            );
        }
        let _ = write!(
            out,
            "\nmemory: {} of weights per trial",
            bytes(self.bytes_per_trial)
        );
        if self.source_jobs > 0 {
            let _ = write!(
                out,
                " (an FRT target trial with its source weights; {} per source trial)",
                bytes(self.source_bytes_per_trial)
            );
        }
        out.push_str("; ");
        match (self.fit, self.available) {
            (Some(fit), Some(a)) => {
                let _ = write!(
                    out,
                    "{} fit in the {} available",
                    counted(fit as usize, "trial"),
                    bytes(a)
                );
            }
            _ => out.push_str("available memory unknown"),
        }
        let _ = write!(
            out,
            "\nchunks: at most {} trials each (sweep.chunk_trials = {}) → {}{}",
            self.batch,
            sweep.spec.sweep.chunk_trials,
            counted(self.chunks.len(), "chunk"),
            if shard.is_some() {
                format!(", {} in this shard", mine.len())
            } else {
                String::new()
            }
        );
        if self.source_jobs > 0 {
            let _ = write!(
                out,
                " of target trials, {} (a shard trains the source chunks its target chunks \
                 start from)",
                counted(self.source_chunks.len(), "source chunk")
            );
        }
        out
    }
}
