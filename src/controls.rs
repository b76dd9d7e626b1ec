//! The references a reader needs beside a learner, so that "it learned" can be told from "any
//! policy does this well":
//!
//! - the no-learning control: the same task with β0 = 0, so the actor keeps its initial
//!   weights (zeros from scratch, FRT's from the source) while exploring as the learner does;
//!   an experiment's `[controls] no_learning = true` trains it beside both target conditions,
//!   on the same seeds, in the same batch;
//! - the partial and shuffled transfers (`actor_only`, `critic_only`, `shuffled`): FRT's
//!   initial weights with the critic or the actor left at zeros, or with each learner's
//!   transferred rules placed on a seeded random permutation of its rules, so that a gain can
//!   be traced to the actor, the critic, or to the mapping itself rather than to the values;
//! - where the runner (the evader, the invader) is the task's only learner, its straight
//!   lines: never turning (a turn-rate runner with ω = 0) and every fixed heading on a 0.5°
//!   grid, without noise, from the starts of the task's first `REFERENCE_EPISODES` episodes,
//!   each run by the engine itself (a heading-action runner whose every consequent is the
//!   heading). The best heading by the runner's return and the fastest to the runner's goal
//!   (`Game::runner_goal`) are reported.

use std::borrow::Cow;
use std::f32::consts::PI;

use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::config::{LearningSection, Task};
use crate::engine::{LearnerWeights, StartWeights, TrialJob, TrialResult};
use crate::error::Result;
use crate::games::{ActionMode, Outcome};
use crate::summary::{self, WindowStats};
use crate::train::{self, Backend};

/// `[controls]` of an experiment file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlsSection {
    /// Train both target conditions a second time with β0 = 0.
    pub no_learning: bool,
    /// FRT's actor with the critic from zeros. The later keys are left out of the written
    /// configuration when off, so an experiment without them keeps its checkpoint identity.
    #[serde(skip_serializing_if = "is_false")]
    pub actor_only: bool,
    /// FRT's critic with the actor from zeros.
    #[serde(skip_serializing_if = "is_false")]
    pub critic_only: bool,
    /// FRT's values on a seeded random permutation of each learner's rules.
    #[serde(skip_serializing_if = "is_false")]
    pub shuffled: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl ControlsSection {
    /// The control conditions switched on, in training and report order.
    pub fn conditions(&self) -> Vec<Control> {
        let mut on = Vec::new();
        if self.no_learning {
            on.extend([Control::FrtNoLearning, Control::ScratchNoLearning]);
        }
        for (key, control) in [
            (self.actor_only, Control::ActorOnly),
            (self.critic_only, Control::CriticOnly),
            (self.shuffled, Control::Shuffled),
        ] {
            if key {
                on.push(control);
            }
        }
        on
    }
}

/// A control condition of an experiment's target, trained beside FRT and scratch on the same
/// seeds and compared with FRT with learning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    FrtNoLearning,
    ScratchNoLearning,
    ActorOnly,
    CriticOnly,
    Shuffled,
}

impl Control {
    /// The condition's name: its directory and its `condition` in `episodes.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Self::FrtNoLearning => "frt_no_learning",
            Self::ScratchNoLearning => "scratch_no_learning",
            Self::ActorOnly => "actor_only",
            Self::CriticOnly => "critic_only",
            Self::Shuffled => "shuffled",
        }
    }

    /// How a report names it.
    pub fn label(self) -> &'static str {
        match self {
            Self::FrtNoLearning => "frt, no learning (β0 = 0)",
            Self::ScratchNoLearning => "scratch, no learning (β0 = 0)",
            Self::ActorOnly => "actor-only transfer (critic from zeros)",
            Self::CriticOnly => "critic-only transfer (actor from zeros)",
            Self::Shuffled => "shuffled mapping (FRT's values on permuted rules)",
        }
    }

    /// Trained on `without_learning(task)` rather than the task itself.
    pub fn frozen(self) -> bool {
        matches!(self, Self::FrtNoLearning | Self::ScratchNoLearning)
    }

    /// Starts from FRT's mapped weights (altered by [`Self::alter`]) rather than zeros.
    pub fn transferred(self) -> bool {
        self != Self::ScratchNoLearning
    }

    /// FRT's initial weights of target trial `trial` as this control starts from them; `seed`
    /// is the target's `run.seed`, which the shuffled mapping's permutations derive from.
    pub fn alter(self, weights: &mut [LearnerWeights], seed: u64, trial: u32) {
        for (learner, w) in weights.iter_mut().enumerate() {
            match self {
                Self::ActorOnly => w.critic.fill(0.0),
                Self::CriticOnly => w.actor.fill(0.0),
                Self::Shuffled => {
                    *w = shuffled(w, shuffle_seed(seed, trial, learner as u32));
                }
                Self::FrtNoLearning | Self::ScratchNoLearning => {}
            }
        }
    }
}

/// The counter word that derives the shuffled mapping's seeds ("shuf").
const SHUFFLE_STREAM: u32 = 0x7368_7566;

/// The seed of the permutation of one learner's rules in one target trial: drawn from the run's
/// seed, so each trial (and each learner) gets its own mapping, the same on every rerun.
pub fn shuffle_seed(seed: u64, trial: u32, learner: u32) -> u64 {
    let trial_seed = crate::noise::derived_seed(seed, [SHUFFLE_STREAM, trial]);
    crate::noise::derived_seed(trial_seed, [SHUFFLE_STREAM, learner])
}

/// `weights` with rule i's (critic, actor) pair moved to rule `permutation[i]`, a uniform
/// permutation drawn from `seed`: the same values, each on a rule FRT did not choose for it.
pub fn shuffled(weights: &LearnerWeights, seed: u64) -> LearnerWeights {
    let rules = weights.actor.len();
    let mut permutation: Vec<usize> = (0..rules).collect();
    permutation.shuffle(&mut Xoshiro256PlusPlus::seed_from_u64(seed));
    let mut out = LearnerWeights::zeros(rules);
    for (from, &to) in permutation.iter().enumerate() {
        out.actor[to] = weights.actor[from];
        out.critic[to] = weights.critic[from];
    }
    out
}

/// `task` with every learner's actor frozen (β0 = 0); everything else as given.
pub fn without_learning(task: &Task) -> Task {
    let mut frozen = task.clone();
    for learner in &mut frozen.learners {
        learner.hyper.beta0 = 0.0;
    }
    frozen
}

/// Episodes of each straight-line reference: the starts of the task's first episodes (one
/// start repeated when the task has no start jitter).
pub const REFERENCE_EPISODES: u32 = 20;
/// Fixed headings tried: every 0.5°.
const HEADINGS: usize = 720;

/// One straight line of the runner and how its episodes went.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StraightLine {
    /// `never turning`, `best fixed heading (return)`, `fastest fixed heading (escape)`.
    pub label: String,
    /// The heading in radians; `None` for never turning (the start heading, kept).
    pub heading: Option<f32>,
    #[serde(flatten, serialize_with = "serialize_window")]
    pub stats: (WindowStats, &'static [Outcome]),
}

fn serialize_window<S: serde::Serializer>(
    (stats, outcomes): &(WindowStats, &'static [Outcome]),
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    window_json(stats, outcomes).serialize(s)
}

/// A window's statistics as JSON: episodes, mean steps and return, and per outcome of the game
/// (`Game::outcomes`) its rate and mean steps (`rate_escape`, `steps_per_escape`).
pub fn window_json(stats: &WindowStats, outcomes: &[Outcome]) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    map.insert("episodes".into(), stats.episodes.into());
    map.insert("mean_steps".into(), stats.mean_steps.into());
    map.insert("mean_return".into(), stats.mean_return.into());
    for (outcome, rate, steps) in stats.ends.iter().filter(|e| outcomes.contains(&e.0)) {
        map.insert(format!("rate_{}", outcome.name()), (*rate).into());
        if let Some(steps) = steps {
            map.insert(format!("steps_per_{}", outcome.name()), (*steps).into());
        }
    }
    map.into()
}

/// Every consequent of the runner's actor at one value: the heading it always takes.
struct ConstantActor(Vec<LearnerWeights>);

impl StartWeights for ConstantActor {
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>> {
        Ok(Cow::Borrowed(&self.0))
    }
}

/// `task` replayed without noise or learning, `REFERENCE_EPISODES` episodes, the runner's
/// action replaced by `action`. Its controller keeps only its first input, at 2 MFs: every
/// consequent is equal, so what it observes does not matter, and 2 rules take no memory.
fn replay(task: &Task, action: ActionMode) -> Result<Task> {
    let mut spec = task.resolved_spec();
    spec.run.trials = 1;
    spec.run.episodes = REFERENCE_EPISODES.min(task.run().episodes);
    for learner in spec.learners.values_mut() {
        if learner.action != action {
            learner.max_turn_rate = None;
        }
        learner.action = action;
        learner.inputs.truncate(1);
        learner.inputs[0].mfs = 2;
        learner.learning = LearningSection {
            alpha0: Some(0.0),
            beta0: Some(0.0),
            sigma0: Some(0.0),
            ..learner.learning
        };
    }
    Task::from_spec(&task.file, spec)
}

/// The runner's straight lines in `task`, or `None` when someone else learns too (a straight
/// line against learning guards says nothing about the game).
pub fn straight_lines(task: &Task) -> Result<Option<Vec<StraightLine>>> {
    let game = task.game.as_game();
    let runner = game.runner();
    let [learner] = task.learners.as_slice() else {
        return Ok(None);
    };
    if learner.body != runner {
        return Ok(None);
    }
    let fixed = replay(task, ActionMode::Heading)?;
    let rules = fixed.learners[0].rule_base.rules;
    let headings: Vec<f32> = (0..HEADINGS)
        .map(|k| -PI + k as f32 * 2.0 * PI / HEADINGS as f32)
        .collect();
    let actors: Vec<ConstantActor> = headings
        .iter()
        .map(|&heading| {
            ConstantActor(vec![LearnerWeights {
                actor: vec![heading; rules],
                critic: vec![0.0; rules],
            }])
        })
        .collect();
    let never_turning = (learner.action == ActionMode::TurnRate)
        .then(|| replay(task, ActionMode::TurnRate))
        .transpose()?;
    let mut jobs: Vec<TrialJob> = actors
        .iter()
        .map(|actor| TrialJob {
            initial: Some(actor as &dyn StartWeights),
            ..TrialJob::new(&fixed, 0)
        })
        .collect();
    if let Some(task) = &never_turning {
        jobs.push(TrialJob::new(task, 0));
    }
    // Deterministic and small (a few million steps): the CPU engine, whatever the run's.
    let results = train::train(&jobs, Backend::Cpu, &|_| {})?.results;
    let stats = |result: &TrialResult| summary::window(std::slice::from_ref(result), 0..u32::MAX);
    let outcomes = game.outcomes();
    let mut lines = Vec::new();
    if never_turning.is_some() {
        lines.push(StraightLine {
            label: "never turning".into(),
            heading: None,
            stats: (stats(&results[HEADINGS]), outcomes),
        });
    }
    let fixed: Vec<(f32, WindowStats)> = headings
        .iter()
        .zip(&results)
        .map(|(&h, r)| (h, stats(r)))
        .collect();
    if let Some((heading, best)) = fixed
        .iter()
        .max_by(|a, b| a.1.mean_return.total_cmp(&b.1.mean_return))
    {
        lines.push(StraightLine {
            label: "best fixed heading (return)".into(),
            heading: Some(*heading),
            stats: (best.clone(), outcomes),
        });
    }
    let goal = game.runner_goal();
    if let Some((heading, fastest)) = fixed
        .iter()
        .filter(|(_, s)| s.rate(goal) == 1.0)
        .min_by(|a, b| a.1.mean_steps.total_cmp(&b.1.mean_steps))
    {
        lines.push(StraightLine {
            label: format!("fastest fixed heading ({})", goal.name()),
            heading: Some(*heading),
            stats: (fastest.clone(), outcomes),
        });
    }
    Ok(Some(lines))
}

/// One line per straight line: its heading in degrees, outcome rates, steps and return.
pub fn straight_lines_text(lines: &[StraightLine]) -> String {
    lines
        .iter()
        .map(|line| {
            let heading = line
                .heading
                .map(|h| format!(" {:+.1}°", h.to_degrees()))
                .unwrap_or_default();
            window_line(
                &format!("{}{heading}", line.label),
                &line.stats.0,
                line.stats.1,
            )
        })
        .collect()
}

/// `label: escape 100%, capture 0.5%, 699.0 steps, return -394.40`: the outcomes that happened, mean steps
/// and mean return of a window.
pub fn window_line(label: &str, stats: &WindowStats, outcomes: &[Outcome]) -> String {
    let ends: Vec<String> = outcomes
        .iter()
        .filter(|&&o| stats.rate(o) > 0.0)
        .map(|&o| {
            format!(
                "{} {}%",
                o.name(),
                crate::text::number(100.0 * stats.rate(o))
            )
        })
        .collect();
    format!(
        "{label}: {}, {:.1} steps, return {:.2}\n",
        ends.join(", "),
        stats.mean_steps,
        stats.mean_return
    )
}
