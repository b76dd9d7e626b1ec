//! What every engine takes and gives: jobs (one trial of a task each) and their results.
//! `cpu` is the reference path; `gpu` runs the same algorithm in WGSL.

pub mod cost;
pub mod cpu;
pub mod gpu;
pub mod table;
pub mod vector;

use std::borrow::Cow;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::Task;
use crate::error::Result;
use crate::fuzzy::Consequents;
use crate::games::{Body, Outcome};

/// The learned consequents of one learner: critic `ζ` and actor `w`, one value per rule.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnerWeights {
    /// Critic consequents `ζ_l`, one per rule in row-major rule order (`RuleBase::rule_index`).
    pub critic: Vec<f32>,
    /// Actor consequents `w_l`, one per rule in the same order, in the unit of the learner's action
    /// (rad/s or rad).
    pub actor: Vec<f32>,
}

impl LearnerWeights {
    /// Every consequent of `rules` rules zero: Algorithm 1's start, a learner that knows nothing
    /// yet.
    pub fn zeros(rules: usize) -> Self {
        Self {
            critic: vec![0.0; rules],
            actor: vec![0.0; rules],
        }
    }

    /// The rules' (actor, critic) pairs, the layout both engines train in.
    pub fn consequents(&self) -> Vec<Consequents> {
        self.actor
            .iter()
            .zip(&self.critic)
            .map(|(&actor, &critic)| Consequents { actor, critic })
            .collect()
    }

    /// Splits the engines' (actor, critic) pairs into the two tables of the weight files: the
    /// inverse of `consequents`.
    pub fn from_consequents(rules: &[Consequents]) -> Self {
        let part = |of: fn(&Consequents) -> f32| {
            let mut values = Vec::with_capacity(rules.len());
            table::advise_huge_pages(&mut values);
            values.extend(rules.iter().map(of));
            values
        };
        Self {
            critic: part(|k| k.critic),
            actor: part(|k| k.actor),
        }
    }
}

/// Where a trial's starting weights come from. Engines ask when the trial starts, so that a run
/// never holds every trial's starting weights beside the weights being trained: a row of a weight
/// file is read, or an FRT mapping computed, one trial at a time.
pub trait StartWeights: Sync {
    /// The trial's starting weights, one per learner in the task's learner order.
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>>;
}

impl StartWeights for Vec<LearnerWeights> {
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>> {
        Ok(Cow::Borrowed(self))
    }
}

impl<const N: usize> StartWeights for [LearnerWeights; N] {
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>> {
        Ok(Cow::Borrowed(self))
    }
}

/// One trial to train: `trial` keys the random stream (with the task's seed), so two jobs with the
/// same task and trial index see the same starts and exploration noise. The stream is keyed by
/// episode too, and the rates are a function of the episode, so a trial resumed at an episode
/// boundary with the weights it had there goes on exactly as if it had never stopped.
#[derive(Clone)]
pub struct TrialJob<'a> {
    /// The task the trial belongs to: its game, learners, seed and run settings.
    pub task: &'a Task,
    /// The trial's index in its task; with the task's seed it keys the random stream (start jitter,
    /// exploration noise), so the same index replays the same stream.
    pub trial: u32,
    /// Weights per learner at `episodes.start` (FRT, a file, a checkpoint); zeros (Algorithm 1)
    /// when `None`.
    pub initial: Option<&'a dyn StartWeights>,
    /// Episodes whose trajectories are recorded.
    pub record: &'a [u32],
    /// The episodes to train, never empty: all of the task's, or the rest of them from a
    /// checkpoint, or those up to the next checkpoint.
    pub episodes: Range<u32>,
    /// Raised when a checkpoint is due (a signal, a timer): the trial then stops at the end of
    /// its episode, and one not yet started does not start.
    pub pause: Option<&'a AtomicBool>,
}

impl<'a> TrialJob<'a> {
    /// Trial `trial` of `task`: every episode, from zero weights, recording nothing.
    pub fn new(task: &'a Task, trial: u32) -> Self {
        Self {
            task,
            trial,
            initial: None,
            record: &[],
            episodes: 0..task.run().episodes,
            pause: None,
        }
    }

    /// Every trial of `task` (`run.trials` of them), from zero weights, recording nothing.
    pub fn every_trial(task: &'a Task) -> Vec<Self> {
        (0..task.run().trials)
            .map(|trial| Self::new(task, trial))
            .collect()
    }

    /// Whether the trial should stop at the end of its episode.
    pub fn pausing(&self) -> bool {
        self.pause.is_some_and(|p| p.load(Ordering::Relaxed))
    }
}

/// The time an engine spends on a run's setup rather than on its steps: allocating a trial's
/// tables, first touching them as its start is written, handing its weights over to its result,
/// compiling a kernel, uploading and reading back. Summed over the engine's timelines, the
/// stretches of work that run side by side (a CPU batch each, the GPU path's host thread), so
/// that `seconds` is how much of the wall clock setup took and `facl bench` can time the steps
/// apart from it.
#[derive(Debug, Default)]
pub struct SetupClock {
    nanos: AtomicU64,
    timelines: AtomicUsize,
}

impl SetupClock {
    /// Runs `f`, counting its time as setup.
    pub fn time<T>(&self, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let value = f();
        let nanos = start.elapsed().as_nanos().try_into().unwrap_or(u64::MAX);
        self.nanos.fetch_add(nanos, Ordering::Relaxed);
        value
    }

    /// One more timeline runs beside the others.
    pub fn add_timeline(&self) {
        self.timelines.fetch_add(1, Ordering::Relaxed);
    }

    /// Setup seconds per timeline: the share of the wall clock that was setup.
    pub fn seconds(&self) -> f64 {
        let timelines = self.timelines.load(Ordering::Relaxed).max(1);
        self.nanos.load(Ordering::Relaxed) as f64 * 1e-9 / timelines as f64
    }
}

/// A few values, one per learner, distance or body: held inline up to `PER_EPISODE_INLINE`, so
/// that recording an episode allocates nothing (a drain of 65,536 GPU trials parses hundreds of
/// thousands of records).
pub type PerEpisode<T> = smallvec::SmallVec<[T; PER_EPISODE_INLINE]>;

/// Bodies (and so learners and distances) of the paper's largest task, pursuit 1 vs 3.
pub const PER_EPISODE_INLINE: usize = 4;

/// How one episode of a trial went: its length, how it ended, each learner's return and the game's
/// distances at its end (a row of `episodes.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index of the episode in its trial, from 0 (the `k` the rates decay by), counted across
    /// checkpoints.
    pub episode: u32,
    /// Steps the episode ran, 1 to `run.max_steps`.
    pub steps: u32,
    /// How it ended: one of the game's terminal outcomes, or `Cap` at the step limit.
    pub outcome: Outcome,
    /// Undiscounted return of each learner, in learner order.
    pub returns: PerEpisode<f32>,
    /// The game's end-of-episode distances (`Game::distance_names`).
    pub distances: PerEpisode<f32>,
    /// Every body at the end of the episode.
    pub final_bodies: PerEpisode<Body>,
}

/// Positions of every body at every step of one episode, start included.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Index of the recorded episode in its trial, from 0 (one of `TrialJob::record`).
    pub episode: u32,
    /// Every body, in `Game::bodies` order, at each step: `steps[0]` is the start, so there is one
    /// entry more than the episode's steps.
    pub steps: Vec<Vec<Body>>,
}

/// A trial stopped because a learner's values stopped being finite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// Name of the learner whose TD error, return or action was not finite.
    pub learner: String,
    /// Episode of the trial, from 0, in which it happened.
    pub episode: u32,
    /// Step of that episode, counted from 1, at which it happened; the trial stopped there.
    pub step: u32,
}

/// What a job produced: the episodes of its range it ran, in order, and its weights after the
/// last of them. A job paused before it started has neither (`started`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// The job's trial index (`TrialJob::trial`).
    pub trial: u32,
    /// The episodes of the job's range that ran, in order; fewer than the range when a pause or a
    /// divergence stopped the trial.
    pub episodes: Vec<EpisodeRecord>,
    /// Each learner's weights where the trial stopped (after its last episode, or at a
    /// divergence), in learner order; not serialised with the rest (the weight file holds them).
    #[serde(skip)]
    pub weights: Vec<LearnerWeights>,
    /// The trajectories of the episodes that ran among `TrialJob::record`, in episode order.
    pub trajectories: Vec<Trajectory>,
    /// Where the trial stopped because a value was no longer finite; `None` when it did not
    /// diverge.
    pub diverged: Option<Divergence>,
}

impl TrialResult {
    /// The result of a job paused before its first step.
    pub fn not_started(trial: u32) -> Self {
        Self {
            trial,
            episodes: Vec::new(),
            weights: Vec::new(),
            trajectories: Vec::new(),
            diverged: None,
        }
    }

    /// Whether the job ran: a job that starts runs at least one episode (a pause waits for the
    /// episode's end) or diverges in its first.
    pub fn started(&self) -> bool {
        !self.episodes.is_empty() || self.diverged.is_some()
    }
}
