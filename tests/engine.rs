//! The CPU engine: Algorithm 1 on a hand-checked step, per-episode decay, determinism across
//! thread counts, divergence handling, and learning judged against a no-learning control.

use std::path::Path;

use facl::config::Task;
use facl::engine::cpu::{self, StepBuild};
use facl::engine::{SetupClock, TrialJob, TrialResult};
use facl::facl::{Hyper, episode_rates, td_error, td_steps, update};
use facl::fuzzy::{self, Consequents, FiredRules};
use facl::games::Outcome;
use facl::summary;

fn task(name: &str, trials: u32, episodes: u32) -> Task {
    let mut spec = Task::load(&Path::new("configs").join(name))
        .expect("config")
        .spec;
    spec.run.trials = trials;
    spec.run.episodes = episodes;
    Task::from_spec(Path::new(name), spec).expect("valid")
}

fn train(task: &Task) -> Vec<TrialResult> {
    let jobs: Vec<TrialJob> = TrialJob::every_trial(task);
    cpu::run(&jobs, &|_| {}).unwrap()
}

#[test]
fn rates_decay_per_episode_as_the_paper_states() {
    let h = Hyper::default();
    let r0 = episode_rates(&h, 0);
    assert_eq!((r0.alpha, r0.beta, r0.sigma), (0.1, 0.05, 3.0));
    let r = episode_rates(&h, 500);
    assert!((r.alpha - 0.1 * 0.999f32.powi(500)).abs() < 1e-7);
    assert!((r.beta - 0.05 * 0.995f32.powi(500)).abs() < 1e-8);
    assert!((r.sigma - 3.0 * 0.994f32.powi(500)).abs() < 1e-6);
}

#[test]
fn one_facl_step_by_hand() {
    let t = task("pursuit_1v1.toml", 1, 1);
    let rb = &t.learners[0].rule_base;
    let mut fired = FiredRules::for_rule_base(rb);
    fuzzy::fire(rb, &[10.0, -30.0, 1.0], &mut fired);
    let mut rules = vec![Consequents::default(); rb.rules];
    for (k, &l) in fired.index.iter().enumerate() {
        rules[l as usize] = Consequents {
            actor: -(k as f32),
            critic: k as f32, // V_t = Σ Φ_l · k
        };
    }
    let [outputs] = fuzzy::evaluate(&fired, &rules);
    let expected_value: f32 = fired
        .strength
        .iter()
        .enumerate()
        .map(|(k, s)| s * k as f32)
        .sum();
    assert!((outputs.critic - expected_value).abs() < 1e-6);
    assert!((outputs.actor + expected_value).abs() < 1e-6);
    let value = outputs.critic;
    // δ = r + γ V' − V with r = −0.2, γ = 0.25, V' = 2.
    let delta = td_error(-0.2, 0.25, 2.0, value);
    assert!((delta - (-0.2 + 0.5 - value)).abs() < 1e-6);
    let rates = episode_rates(&Hyper::default(), 0);
    let noise = 0.7;
    let before = rules.clone();
    update(&fired, &[td_steps(&rates, delta, noise)], &mut rules);
    for l in 0..rb.rules {
        let (k, k0) = (rules[l], before[l]);
        match fired.index.iter().position(|&f| f as usize == l) {
            Some(c) => {
                let phi = fired.strength[c];
                assert!((k.critic - (k0.critic + 0.1 * delta * phi)).abs() < 1e-6); // eq. 12
                assert!((k.actor - (k0.actor + 0.05 * delta * noise * phi)).abs() < 1e-6); // eq. 8
            }
            None => assert_eq!(k, Consequents::default(), "only fired rules change"),
        }
    }
}

/// One-step episodes from critic weights of 1: a capture (terminal) gives δ = r − 1, the step
/// cap (truncation) gives δ = r + γ·V(x₁) − 1 with V(x₁) = 1. Since the fired strengths sum to 1,
/// the critic's total change is α·δ.
#[test]
fn terminal_transitions_do_not_bootstrap_and_the_cap_does() {
    use facl::engine::LearnerWeights;
    let base = task("pursuit_1v1.toml", 1, 1);
    let mut captured = base.spec.clone();
    let facl::config::GameSection::Pursuit(p) = &mut captured.game else {
        unreachable!()
    };
    p.capture_radius = 14.0; // the pursuer starts √50 ≈ 7.07 away: captured after one step
    let mut capped = base.spec.clone();
    capped.run.max_steps = 1;
    for (spec, outcome, bootstrap) in [
        (captured, Outcome::Capture, 0.0),
        (capped, Outcome::Cap, 0.25),
    ] {
        let t = Task::from_spec(Path::new("x"), spec).unwrap();
        let rules = t.learners[0].rule_base.rules;
        let initial = [LearnerWeights {
            critic: vec![1.0; rules],
            actor: vec![0.0; rules],
        }];
        let job = TrialJob {
            initial: Some(&initial),
            ..TrialJob::new(&t, 0)
        };
        let result = cpu::run(&[job], &|_| {}).unwrap().remove(0);
        let episode = &result.episodes[0];
        assert_eq!((episode.outcome, episode.steps), (outcome, 1));
        let change: f32 = result.weights[0].critic.iter().map(|c| c - 1.0).sum();
        let delta = episode.returns[0] + bootstrap - 1.0;
        assert!(
            (change - 0.1 * delta).abs() < 1e-5,
            "{outcome:?}: {change} vs {}",
            0.1 * delta
        );
    }
}

#[test]
fn a_diverging_trial_is_stopped_and_reported_while_the_others_go_on() {
    let healthy = task("pursuit_1v1.toml", 1, 50);
    let mut spec = healthy.spec.clone();
    spec.learning.alpha0 = Some(1e30);
    spec.learning.beta0 = Some(1e30);
    let absurd = Task::from_spec(Path::new("x"), spec).unwrap();
    let jobs = [TrialJob::new(&absurd, 0), TrialJob::new(&healthy, 1)];
    let results = cpu::run(&jobs, &|_| {}).unwrap();
    let d = results[0].diverged.as_ref().expect("absurd rates diverge");
    assert_eq!(d.learner, "evader");
    assert_eq!(
        results[0].episodes.len() as u32,
        d.episode,
        "stopped in the episode it diverged"
    );
    assert!(results[1].diverged.is_none());
    assert_eq!(results[1].episodes.len(), 50);
}

/// A window of episodes that no trial reached has nothing to average: the summary shows "—",
/// not a rate of 0 and a mean of −0.
#[test]
fn the_summary_of_episodes_no_trial_reached_is_blank() {
    let healthy = task("pursuit_1v1.toml", 1, 50);
    let mut spec = healthy.spec.clone();
    spec.learning.beta0 = Some(1e30);
    let absurd = Task::from_spec(Path::new("x"), spec).unwrap();
    let job = TrialJob::new(&absurd, 0);
    let results = cpu::run(&[job], &|_| {}).unwrap();
    assert!(results[0].episodes.len() < 25, "diverged early");
    let table = summary::table(&absurd, &results);
    let last = table.lines().last().expect("a row per window");
    assert!(last.starts_with("25–49"), "{table}");
    assert_eq!(
        last.split_whitespace().skip(1).collect::<Vec<_>>(),
        ["—"; 7],
        "{table}"
    );
    let healthy_results = cpu::run(&[TrialJob::new(&healthy, 0)], &|_| {}).unwrap();
    let table = summary::table(&healthy, &healthy_results);
    let rates: Vec<f64> = table
        .lines()
        .last()
        .unwrap()
        .split_whitespace()
        .skip(1)
        .take(3)
        .map(|r| r.parse().expect("a reached window has rates"))
        .collect();
    assert!((rates.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{table}");
}

/// A trial that diverges in a lane stops there, with its divergence reported, and its lane takes
/// the next trial of the queue; its neighbours in the batch are not disturbed.
#[test]
fn a_diverging_lane_leaves_its_batch_undisturbed() {
    use facl::engine::LearnerWeights;
    let t = task("pursuit_1v1.toml", 9, 30);
    let rules = t.learners[0].rule_base.rules;
    let mut absurd = LearnerWeights::zeros(rules);
    absurd.actor.fill(f32::MAX);
    let absurd = [absurd];
    let mut jobs = TrialJob::every_trial(&t);
    jobs[2].initial = Some(&absurd);
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    // Nine trials on one thread: one 8-lane batch, trial 8 waits for a lane.
    let results = single.install(|| cpu::run(&jobs, &|_| {}).unwrap());
    let d = results[2]
        .diverged
        .as_ref()
        .expect("an infinite action diverges");
    assert_eq!((d.learner.as_str(), d.episode, d.step), ("evader", 0, 1));
    assert!(results[2].episodes.is_empty());
    let healthy: Vec<TrialJob> = TrialJob::every_trial(&t)
        .into_iter()
        .filter(|job| job.trial != 2)
        .collect();
    let alone = single.install(|| cpu::run(&healthy, &|_| {}).unwrap());
    for (result, expected) in results.iter().filter(|r| r.trial != 2).zip(&alone) {
        assert!(result.diverged.is_none());
        assert_eq!(result, expected, "trial {}", result.trial);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let t = task("territory_1v2.toml", 6, 20);
    let many = train(&t);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| train(&t));
    assert_eq!(many, one);
    // Same seed, same results; another seed, other results.
    assert_eq!(train(&t), many);
    let mut spec = t.spec.clone();
    spec.run.seed = 99;
    let other = train(&Task::from_spec(Path::new("x"), spec).unwrap());
    assert_ne!(other, many);
}

/// The engine steps up to `cpu::LANES` trials in lockstep lanes (narrower batches for fewer
/// trials) and refills a lane from the queue when its trial ends: a trial's result is the same
/// whether it runs alone (one lane), among 3 (a 4-lane batch) or among 21 (8-lane batches, each
/// lane running several trials in turn), on one thread or on all.
#[test]
fn a_trial_is_the_same_in_any_lane_and_batch() {
    let t = task("territory_1v2.toml", 21, 12);
    let jobs = TrialJob::every_trial(&t);
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let all = single.install(|| cpu::run(&jobs, &|_| {}).unwrap());
    assert_eq!(all, cpu::run(&jobs, &|_| {}).unwrap());
    for picked in [vec![13], vec![0, 20, 7]] {
        let some: Vec<TrialJob> = picked.iter().map(|&k| jobs[k].clone()).collect();
        let alone = single.install(|| cpu::run(&some, &|_| {}).unwrap());
        for (result, &k) in alone.iter().zip(&picked) {
            assert_eq!(result, &all[k], "trial {k} among {picked:?}");
        }
    }
    assert!(all.iter().all(|r| r.episodes.len() == 12));
}

/// The step is compiled for every instruction set the CPU may have (`StepBuild`), and each
/// build this CPU runs trains the same bits as the baseline: pursuit 1v3 (7 inputs) and
/// territory 1v2 (three learners, every agent learning), 16 trials on one thread (a batch of
/// 16 lanes on AVX-512, 8 below it) and on all. A build this CPU cannot run is refused.
#[test]
fn every_step_build_this_cpu_runs_trains_the_same_bits() {
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for t in [
        task("pursuit_1v3.toml", 20, 3),
        task("territory_1v2.toml", 20, 12),
    ] {
        let jobs = TrialJob::every_trial(&t);
        let run = |build| cpu::run_timed(&jobs, &|_| {}, &SetupClock::default(), build).unwrap();
        let baseline = single.install(|| run(StepBuild::Baseline));
        for build in StepBuild::available() {
            assert!(
                single.install(|| run(build)) == baseline,
                "{}, one thread",
                build.name()
            );
            assert!(run(build) == baseline, "{}, all threads", build.name());
        }
    }
    if !StepBuild::available().contains(&StepBuild::Avx512) {
        let t = task("pursuit_1v1.toml", 1, 1);
        let refused = cpu::run_timed(
            &TrialJob::every_trial(&t),
            &|_| {},
            &SetupClock::default(),
            StepBuild::Avx512,
        );
        let error = refused.unwrap_err().to_string();
        assert!(
            error.contains("cannot run the step's avx512 build"),
            "{error}"
        );
    }
}

/// SPEC §4: learning is judged against a no-learning control (β0 = 0) and the straight-line
/// optimum (about 397 steps from the default start), not by escape rate alone.
#[test]
fn the_evader_learns_to_escape_faster_than_a_no_learning_control() {
    let learner = task("pursuit_1v1.toml", 10, 1000);
    let mut control_spec = learner.spec.clone();
    control_spec.learning.beta0 = Some(0.0);
    let control = Task::from_spec(Path::new("control"), control_spec).unwrap();
    let (learned, controlled) = (train(&learner), train(&control));

    let (late_l, late_c) = (
        summary::window(&learned, 900..1000),
        summary::window(&controlled, 900..1000),
    );
    let escape = |s: &summary::WindowStats| s.rate(Outcome::Escape);
    let steps = |s: &summary::WindowStats| s.steps_per(Outcome::Escape).expect("escapes");
    assert!(
        escape(&late_l) > 0.99 && escape(&late_c) > 0.99,
        "both escape once σ has decayed"
    );
    // Straight-line optimum: the gap grows 0.02 per step from √50 ≈ 7.07 to 15 → ≈ 397 steps.
    let optimum = ((15.0 - 50f64.sqrt()) / 0.02).ceil();
    assert!(
        (steps(&late_l) - optimum).abs() < 10.0,
        "learner {} vs optimum {optimum}",
        steps(&late_l)
    );
    assert!(
        steps(&late_c) > optimum + 40.0,
        "control {}",
        steps(&late_c)
    );
    assert!(steps(&late_l) < steps(&late_c) - 40.0);

    // It escapes earlier in training than the control does.
    let early_l = summary::window(&learned, 0..100);
    let early_c = summary::window(&controlled, 0..100);
    assert!(
        escape(&early_l) > escape(&early_c) + 0.2,
        "first 100: learner {} vs control {}",
        escape(&early_l),
        escape(&early_c)
    );
}
