//! The CPU reference engine: trials in parallel on all cores (rayon), each trial stepped by the
//! same algorithm as `shaders/trials.wgsl`. Results depend only on the seed and trial index,
//! never on the thread count. Nothing is allocated per step.

use rayon::prelude::*;

use super::{Divergence, EpisodeRecord, LearnerWeights, Trajectory, TrialJob, TrialResult};
use crate::config::Task;
use crate::facl::{self, Rates};
use crate::fuzzy::{self, Consequents, FiredRules};
use crate::games::{self, Body, Game, Outcome};
use crate::noise;

/// Runs every job; `progress(episodes)` is called as episodes finish, from any thread.
pub fn run(jobs: &[TrialJob], progress: &(dyn Fn(u64) + Sync)) -> Vec<TrialResult> {
    jobs.par_iter()
        .map(|job| {
            let mut trial = Trial::new(job);
            while trial.step(progress) {}
            trial.finish()
        })
        .collect()
}

/// Per-learner working state of a trial. `rules` holds each rule's (actor, critic) pair, the
/// layout of the GPU kernel's weight slots.
struct LearnerState {
    rules: Vec<Consequents>,
    inputs: Vec<f32>,
    fired: FiredRules,
    fired_next: FiredRules,
    rates: Rates,
    value: f32,
    noise: f32,
    episode_return: f32,
}

/// The stream draws of one trial.
struct TrialStream {
    key: [u32; 2],
    trial: u32,
}

impl TrialStream {
    fn jitter(&self, body: usize, episode: u32) -> [f32; 2] {
        let block = noise::stream_block(
            self.key,
            self.trial,
            body as u32,
            episode,
            noise::JITTER_STEP,
        );
        [
            noise::symmetric_unit(block[0]),
            noise::symmetric_unit(block[1]),
        ]
    }

    fn exploration(&self, body: usize, episode: u32, step: u32) -> f32 {
        noise::gaussian(noise::stream_block(
            self.key,
            self.trial,
            body as u32,
            episode,
            step,
        ))
    }
}

/// Observation of learner `l` from `bodies` into its input buffer, then its fired rules.
fn observe_and_fire(
    task: &Task,
    game: &dyn Game,
    l: usize,
    bodies: &[Body],
    inputs: &mut [f32],
    fired: &mut FiredRules,
) {
    let learner = &task.learners[l];
    for (x, &feature) in inputs.iter_mut().zip(&learner.features) {
        *x = games::observe(feature, learner.body, bodies, game.landmarks());
    }
    fuzzy::fire(&learner.rule_base, inputs, fired);
}

/// One trial in flight: its learners, the bodies, the episode and step it is at, and what it
/// has produced so far.
struct Trial<'a> {
    job: &'a TrialJob<'a>,
    task: &'a Task,
    game: &'a dyn Game,
    stream: TrialStream,
    learners: Vec<LearnerState>,
    bodies: Vec<Body>,
    next: Vec<Body>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    episode: u32,
    steps: u32,
    outcome: Outcome,
    trajectory: Option<Vec<Vec<Body>>>,
    episodes: Vec<EpisodeRecord>,
    trajectories: Vec<Trajectory>,
    diverged: Option<Divergence>,
}

impl<'a> Trial<'a> {
    fn new(job: &'a TrialJob<'a>) -> Self {
        let task = job.task;
        let game = task.game.as_game();
        let run = task.run();
        let learners = task
            .learners
            .iter()
            .enumerate()
            .map(|(l, learner)| LearnerState {
                rules: job.initial.map_or_else(
                    || vec![Consequents::default(); learner.rule_base.rules],
                    |w| w[l].consequents(),
                ),
                inputs: vec![0.0; learner.features.len()],
                fired: FiredRules::for_rule_base(&learner.rule_base),
                fired_next: FiredRules::for_rule_base(&learner.rule_base),
                rates: facl::episode_rates(&learner.hyper, 0),
                value: 0.0,
                noise: 0.0,
                episode_return: 0.0,
            })
            .collect();
        let body_count = game.bodies().len();
        let mut trial = Self {
            job,
            task,
            game,
            stream: TrialStream {
                key: noise::seed_key(run.seed),
                trial: job.trial,
            },
            learners,
            bodies: vec![Body::default(); body_count],
            next: vec![Body::default(); body_count],
            actions: vec![0.0; body_count],
            rewards: vec![0.0; task.learners.len()],
            episode: 0,
            steps: 0,
            outcome: Outcome::Running,
            trajectory: None,
            episodes: Vec::with_capacity(run.episodes as usize),
            trajectories: Vec::new(),
            diverged: None,
        };
        trial.start_episode();
        trial
    }

    /// Start state of `self.episode`, the episode's rates and each learner's fired rules.
    fn start_episode(&mut self) {
        let (stream, episode) = (&self.stream, self.episode);
        self.game
            .start(&mut |body| stream.jitter(body, episode), &mut self.bodies);
        self.trajectory = self
            .job
            .record
            .contains(&episode)
            .then(|| vec![self.bodies.clone()]);
        for (l, state) in self.learners.iter_mut().enumerate() {
            state.rates = facl::episode_rates(&self.task.learners[l].hyper, episode);
            state.episode_return = 0.0;
            observe_and_fire(
                self.task,
                self.game,
                l,
                &self.bodies,
                &mut state.inputs,
                &mut state.fired,
            );
        }
        self.steps = 0;
        self.outcome = Outcome::Running;
    }

    /// One step of every learner; false once the trial has run all its episodes or diverged.
    fn step(&mut self, progress: &(dyn Fn(u64) + Sync)) -> bool {
        self.act();
        self.advance();
        self.learn();
        self.end_step(progress)
    }

    /// u and V with the current weights and the exploration noise: the actions of the step.
    fn act(&mut self) {
        for (state, learner) in self.learners.iter_mut().zip(&self.task.learners) {
            let outputs = fuzzy::evaluate(&state.fired, &state.rules);
            state.value = outputs.critic;
            state.noise = state.rates.sigma
                * self
                    .stream
                    .exploration(learner.body, self.episode, self.steps);
            self.actions[learner.body] = outputs.actor + state.noise;
        }
    }

    /// Moves the bodies; the rewards and the outcome of the transition.
    fn advance(&mut self) {
        games::advance_bodies(
            self.game.bodies(),
            &self.task.drives,
            &self.actions,
            self.task.run().dt,
            &self.bodies,
            &mut self.next,
        );
        self.game
            .rewards(&self.bodies, &self.next, &mut self.rewards);
        self.outcome = self.game.outcome(&self.next);
        self.steps += 1;
    }

    /// V(x_{t+1}) with the weights not yet updated, δ, then the fired rules of x_t; stops the
    /// trial at the first non-finite δ, return or action.
    fn learn(&mut self) {
        let terminal = self.outcome.is_terminal();
        for (l, state) in self.learners.iter_mut().enumerate() {
            let learner = &self.task.learners[l];
            let next_value = if terminal {
                0.0
            } else {
                observe_and_fire(
                    self.task,
                    self.game,
                    l,
                    &self.next,
                    &mut state.inputs,
                    &mut state.fired_next,
                );
                fuzzy::evaluate_critic(&state.fired_next, &state.rules)
            };
            let reward = self.rewards[l];
            let delta = facl::td_error(reward, learner.hyper.gamma, next_value, state.value);
            facl::update(
                &state.fired,
                &state.rates,
                delta,
                state.noise,
                &mut state.rules,
            );
            state.episode_return += reward;
            std::mem::swap(&mut state.fired, &mut state.fired_next);
            if !(delta.is_finite()
                && state.episode_return.is_finite()
                && self.actions[learner.body].is_finite())
            {
                self.diverged = Some(Divergence {
                    learner: learner.name.clone(),
                    episode: self.episode,
                    step: self.steps,
                });
                return;
            }
        }
    }

    /// Takes the step; at the end of an episode records it and starts the next. False once the
    /// trial has run all its episodes or diverged.
    fn end_step(&mut self, progress: &(dyn Fn(u64) + Sync)) -> bool {
        if self.diverged.is_some() {
            return false;
        }
        std::mem::swap(&mut self.bodies, &mut self.next);
        if let Some(t) = self.trajectory.as_mut() {
            t.push(self.bodies.clone());
        }
        if self.outcome == Outcome::Running && self.steps < self.task.run().max_steps {
            return true;
        }
        self.record_episode();
        progress(1);
        self.episode += 1;
        if self.episode == self.task.run().episodes {
            return false;
        }
        self.start_episode();
        true
    }

    fn record_episode(&mut self) {
        let outcome = match self.outcome {
            Outcome::Running => Outcome::Cap,
            ended => ended,
        };
        let mut distances = Vec::new();
        self.game.distances(&self.bodies, &mut distances);
        self.episodes.push(EpisodeRecord {
            episode: self.episode,
            steps: self.steps,
            outcome,
            returns: self.learners.iter().map(|s| s.episode_return).collect(),
            distances,
            final_bodies: self.bodies.clone(),
        });
        if let Some(steps) = self.trajectory.take() {
            self.trajectories.push(Trajectory {
                episode: self.episode,
                steps,
            });
        }
    }

    fn finish(self) -> TrialResult {
        TrialResult {
            trial: self.job.trial,
            episodes: self.episodes,
            weights: self
                .learners
                .iter()
                .map(|s| LearnerWeights::from_consequents(&s.rules))
                .collect(),
            trajectories: self.trajectories,
            diverged: self.diverged,
        }
    }
}
