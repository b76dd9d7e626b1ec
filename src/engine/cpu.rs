//! The CPU reference engine: trials in parallel on all cores (rayon), each trial stepped by the
//! same algorithm as `shaders/trials.wgsl`. Results depend only on the seed and trial index,
//! never on the thread count. Nothing is allocated per step.

use rayon::prelude::*;

use super::{Divergence, EpisodeRecord, LearnerWeights, Trajectory, TrialJob, TrialResult};
use crate::config::Task;
use crate::facl::{self, Rates};
use crate::fuzzy::{self, FiredRules};
use crate::games::{self, Body, Game, Outcome};
use crate::noise;

/// Runs every job; `progress(episodes)` is called as episodes finish, from any thread.
pub fn run(jobs: &[TrialJob], progress: &(dyn Fn(u64) + Sync)) -> Vec<TrialResult> {
    jobs.par_iter()
        .map(|job| run_trial(job, progress))
        .collect()
}

/// Per-learner working state of a trial.
struct LearnerState {
    weights: LearnerWeights,
    inputs: Vec<f32>,
    fired: FiredRules,
    fired_next: FiredRules,
    rates: Rates,
    value: f32,
    noise: f32,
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

pub fn run_trial(job: &TrialJob, progress: &(dyn Fn(u64) + Sync)) -> TrialResult {
    let task = job.task;
    let game = task.game.as_game();
    let run = task.run();
    let stream = TrialStream {
        key: noise::seed_key(run.seed),
        trial: job.trial,
    };
    let mut learners: Vec<LearnerState> = task
        .learners
        .iter()
        .enumerate()
        .map(|(l, learner)| LearnerState {
            weights: job
                .initial
                .map(|w| w[l].clone())
                .unwrap_or_else(|| LearnerWeights::zeros(learner.rule_base.rules)),
            inputs: vec![0.0; learner.features.len()],
            fired: FiredRules::for_rule_base(&learner.rule_base),
            fired_next: FiredRules::for_rule_base(&learner.rule_base),
            rates: facl::episode_rates(&learner.hyper, 0),
            value: 0.0,
            noise: 0.0,
        })
        .collect();
    let body_count = game.bodies().len();
    let mut bodies = vec![Body::default(); body_count];
    let mut next = vec![Body::default(); body_count];
    let mut actions = vec![0.0f32; body_count];
    let mut rewards = vec![0.0f32; learners.len()];
    let mut episodes = Vec::with_capacity(run.episodes as usize);
    let mut trajectories = Vec::new();
    let mut diverged = None;

    'episodes: for episode in 0..run.episodes {
        game.start(&mut |body| stream.jitter(body, episode), &mut bodies);
        let mut trajectory = job.record.contains(&episode).then(|| vec![bodies.clone()]);
        for (l, state) in learners.iter_mut().enumerate() {
            state.rates = facl::episode_rates(&task.learners[l].hyper, episode);
            observe_and_fire(task, game, l, &bodies, &mut state.inputs, &mut state.fired);
        }
        let mut returns = vec![0.0f32; learners.len()];
        let mut outcome = Outcome::Running;
        let mut steps = 0;
        while steps < run.max_steps && outcome == Outcome::Running {
            for (l, state) in learners.iter_mut().enumerate() {
                let u = fuzzy::evaluate(&state.fired, &state.weights.actor);
                state.value = fuzzy::evaluate(&state.fired, &state.weights.critic);
                state.noise =
                    state.rates.sigma * stream.exploration(task.learners[l].body, episode, steps);
                actions[task.learners[l].body] = u + state.noise;
            }
            games::advance_bodies(
                game.bodies(),
                &task.drives,
                &actions,
                run.dt,
                &bodies,
                &mut next,
            );
            game.rewards(&bodies, &next, &mut rewards);
            outcome = game.outcome(&next);
            steps += 1;
            for (l, state) in learners.iter_mut().enumerate() {
                let next_value = if outcome.is_terminal() {
                    0.0
                } else {
                    observe_and_fire(
                        task,
                        game,
                        l,
                        &next,
                        &mut state.inputs,
                        &mut state.fired_next,
                    );
                    fuzzy::evaluate(&state.fired_next, &state.weights.critic)
                };
                let delta = facl::td_error(
                    rewards[l],
                    task.learners[l].hyper.gamma,
                    next_value,
                    state.value,
                );
                facl::update(
                    &state.fired,
                    &state.rates,
                    delta,
                    state.noise,
                    &mut state.weights.critic,
                    &mut state.weights.actor,
                );
                returns[l] += rewards[l];
                std::mem::swap(&mut state.fired, &mut state.fired_next);
                if !(delta.is_finite()
                    && returns[l].is_finite()
                    && actions[task.learners[l].body].is_finite())
                {
                    diverged = Some(Divergence {
                        learner: task.learners[l].name.clone(),
                        episode,
                        step: steps,
                    });
                    break 'episodes;
                }
            }
            std::mem::swap(&mut bodies, &mut next);
            if let Some(t) = trajectory.as_mut() {
                t.push(bodies.clone());
            }
        }
        if outcome == Outcome::Running {
            outcome = Outcome::Cap;
        }
        let mut distances = Vec::new();
        game.distances(&bodies, &mut distances);
        episodes.push(EpisodeRecord {
            episode,
            steps,
            outcome,
            returns,
            distances,
            final_bodies: bodies.clone(),
        });
        if let Some(steps) = trajectory {
            trajectories.push(Trajectory { episode, steps });
        }
        progress(1);
    }
    TrialResult {
        trial: job.trial,
        episodes,
        weights: learners.into_iter().map(|s| s.weights).collect(),
        trajectories,
        diverged,
    }
}
