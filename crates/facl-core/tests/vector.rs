//! The batched environments (`engine::vector`): an environment starts where the trial engine's
//! trial of its index starts, its episode ends as the game's outcome and the step cap say, and
//! it starts again on the next step with reward 0.

mod common;

use std::path::Path;

use facl_core::config::Task;
use facl_core::engine::vector::{Environments, StepOutput};
use facl_core::engine::{TrialJob, cpu};
use facl_core::games::Outcome;

/// The shipped pursuit 1v1 with each `(from, to)` replaced once in its text.
fn pursuit(changes: &[(&str, &str)]) -> Task {
    let mut text = std::fs::read_to_string(common::configs().join("pursuit_1v1.toml")).unwrap();
    for (from, to) in changes {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    Task::from_table(Path::new("t.toml"), text.parse().unwrap()).unwrap()
}

/// What one step returns, owned.
struct Stepped {
    observations: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    outcome: Vec<u8>,
}

fn step(envs: &mut Environments, actions: &[f32]) -> Stepped {
    let n = envs.count();
    let mut s = Stepped {
        observations: vec![f32::NAN; n * envs.observation_width()],
        rewards: vec![f32::NAN; n],
        terminated: vec![true; n],
        truncated: vec![true; n],
        outcome: vec![9; n],
    };
    let out = StepOutput {
        observations: &mut s.observations,
        rewards: &mut s.rewards,
        terminated: &mut s.terminated,
        truncated: &mut s.truncated,
        outcome: &mut s.outcome,
    };
    envs.step(actions, out);
    s
}

#[test]
fn environment_e_starts_where_trial_e_of_the_same_seed_starts() {
    let task = pursuit(&[
        ("start_jitter = 0.0", "start_jitter = 2.0"),
        ("seed = 1 ", "seed = 9 "),
    ]);
    let record = [0];
    // 11 environments: a chunk of 8 and a last one of 3.
    let jobs: Vec<TrialJob> = (0..11)
        .map(|trial| TrialJob {
            record: &record,
            episodes: 0..1,
            ..TrialJob::new(&task, trial)
        })
        .collect();
    let trials = cpu::run(&jobs, &|_| {}).unwrap();
    let mut envs = Environments::new(&task, 11, 9);
    let mut observations = vec![0.0; 11 * 3];
    envs.reset(9, &mut observations);
    for (e, trial) in trials.iter().enumerate() {
        let start = &trial.trajectories[0].steps[0];
        let (evader, pursuer) = (start[0], start[1]);
        let expected = [pursuer.x - evader.x, pursuer.y - evader.y, evader.heading];
        assert_eq!(observations[e * 3..e * 3 + 3], expected, "environment {e}");
    }
    // The jitter moved the starts apart.
    assert_ne!(observations[0..3], observations[3..6]);
}

#[test]
fn an_escape_terminates_and_the_next_step_starts_again() {
    // 7.07 apart at the start; the evader, faster, runs east until pure pursuit falls behind.
    let task = pursuit(&[("escape_radius = 15.0", "escape_radius = 7.5")]);
    let mut envs = Environments::new(&task, 1, 1);
    let mut start = vec![0.0; 3];
    envs.reset(1, &mut start);
    let escaped = (1..1000).find(|_| {
        let s = step(&mut envs, &[0.0]);
        if s.terminated[0] {
            assert_eq!(s.outcome[0], Outcome::Escape.code() as u8);
        } else {
            assert_eq!(s.outcome[0], Outcome::Running.code() as u8);
            assert!(!s.truncated[0] && s.rewards[0].is_finite() && s.rewards[0] != 0.0);
        }
        s.terminated[0]
    });
    assert!(escaped.is_some(), "the evader escapes");
    let s = step(&mut envs, &[2.0]);
    assert_eq!(
        (s.rewards[0], s.terminated[0], s.truncated[0]),
        (0.0, false, false)
    );
    assert_eq!(
        s.observations, start,
        "the next step starts the next episode"
    );
}

#[test]
fn the_step_cap_truncates_without_terminating() {
    let task = pursuit(&[("max_steps = 1000", "max_steps = 3")]);
    let mut envs = Environments::new(&task, 9, 1);
    for k in 1..=3 {
        let s = step(&mut envs, &[0.5; 9]);
        assert!(s.terminated.iter().all(|&t| !t));
        assert!(s.truncated.iter().all(|&t| t == (k == 3)), "step {k}");
        let cap = Outcome::Cap.code() as u8;
        assert!(s.outcome.iter().all(|&o| (o == cap) == (k == 3)));
    }
}
