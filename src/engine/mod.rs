//! What every engine takes and gives: jobs (one trial of a task each) and their results.
//! `cpu` is the reference path; `gpu` runs the same algorithm in WGSL.

pub mod cpu;
pub mod gpu;

use std::borrow::Cow;

use crate::config::Task;
use crate::error::Result;
use crate::fuzzy::Consequents;
use crate::games::{Body, Outcome};

/// The learned consequents of one learner: critic `ζ` and actor `w`, one value per rule.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnerWeights {
    pub critic: Vec<f32>,
    pub actor: Vec<f32>,
}

impl LearnerWeights {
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

    pub fn from_consequents(rules: &[Consequents]) -> Self {
        Self {
            critic: rules.iter().map(|k| k.critic).collect(),
            actor: rules.iter().map(|k| k.actor).collect(),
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
/// same task and trial index see the same starts and exploration noise.
#[derive(Clone)]
pub struct TrialJob<'a> {
    pub task: &'a Task,
    pub trial: u32,
    /// Initial weights per learner (FRT or a file); zeros (Algorithm 1) when `None`.
    pub initial: Option<&'a dyn StartWeights>,
    /// Episodes whose trajectories are recorded.
    pub record: &'a [u32],
}

impl<'a> TrialJob<'a> {
    /// Every trial of `task` (`run.trials` of them), from zero weights, recording nothing.
    pub fn every_trial(task: &'a Task) -> Vec<Self> {
        (0..task.run().trials)
            .map(|trial| Self {
                task,
                trial,
                initial: None,
                record: &[],
            })
            .collect()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRecord {
    pub episode: u32,
    pub steps: u32,
    pub outcome: Outcome,
    /// Undiscounted return of each learner, in learner order.
    pub returns: Vec<f32>,
    /// The game's end-of-episode distances (`Game::distance_names`).
    pub distances: Vec<f32>,
    /// Every body at the end of the episode.
    pub final_bodies: Vec<Body>,
}

/// Positions of every body at every step of one episode, start included.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub episode: u32,
    pub steps: Vec<Vec<Body>>,
}

/// A trial stopped because a learner's values stopped being finite.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub learner: String,
    pub episode: u32,
    pub step: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TrialResult {
    pub trial: u32,
    pub episodes: Vec<EpisodeRecord>,
    pub weights: Vec<LearnerWeights>,
    pub trajectories: Vec<Trajectory>,
    pub diverged: Option<Divergence>,
}
