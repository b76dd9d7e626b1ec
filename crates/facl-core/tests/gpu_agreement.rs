//! The GPU path against the CPU reference on the same seeds: whole episodes, learning curves,
//! and a run split over many buffers and batches against an unsplit one.

mod common;

use facl_core::engine::cpu;
use facl_core::engine::gpu::{self, GpuOptions};

/// Positions agree within 1e-4 (absolute, in arena units of ±40; lavapipe gives about 4e-6)
/// for the first 50 steps of recorded episodes, also with turn-rate actions, relative bearings
/// and periodic inputs (`territory_1v2_relative.toml`), a car's clamped turn rate and the aspect
/// feature (`chauffeur_1v1.toml`) and a body the game moves itself (`lake.toml`). The two paths differ only in f32 rounding (the GPU's cos/sin/atan2/log,
/// FMA contraction and the tree order of the u/V sums); the dynamics are chaotic, so the
/// tolerance is stated for a bounded horizon.
#[test]
fn episodes_follow_the_cpu_trajectory_for_fifty_steps() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        // The turn-rate territory variant: relative bearings on periodic MF grids.
        for config in [
            "pursuit_1v1.toml",
            "territory_1v2.toml",
            "territory_1v2_relative.toml",
            "chauffeur_1v1.toml",
            "lake.toml",
        ] {
            let task = common::task(config, 4, 3, 60);
            let record = [0, 1, 2];
            let jobs = common::jobs(&task, &record);
            let expected = cpu::run(&jobs, &|_| {}).unwrap();
            let got = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
            let mut worst = 0f32;
            for (e, g) in expected.iter().zip(&got) {
                assert_eq!(e.trajectories.len(), 3);
                assert_eq!(g.trajectories.len(), 3, "{config} trial {}", g.trial);
                for (te, tg) in e.trajectories.iter().zip(&g.trajectories) {
                    assert_eq!(te.episode, tg.episode);
                    let horizon = te.steps.len().min(51);
                    assert!(
                        tg.steps.len() >= horizon,
                        "{config}: GPU episode ended early"
                    );
                    for step in 0..horizon {
                        for (be, bg) in te.steps[step].iter().zip(&tg.steps[step]) {
                            let gap = (be.x - bg.x).abs().max((be.y - bg.y).abs());
                            worst = worst.max(gap);
                            assert!(
                                gap < 1e-4,
                                "{config} trial {} episode {} step {step}: cpu {be:?} gpu {bg:?}",
                                e.trial,
                                te.episode
                            );
                        }
                    }
                }
            }
            eprintln!("{config}: largest position gap over 50 steps: {worst:e}");
        }
    }
}

/// Bindings capped at 8,000 bytes: a pursuit 1v1 trial's 980 weights (3,920 bytes) straddle
/// the four weight bindings, and 20 trials need at least three batches. Trials are
/// independent and the kernel's arithmetic per trial does not depend on where its weights
/// live, nor on how many records a trial may leave per drain (16 here, so that the records of
/// 8 trials fit a binding; one per burst unsplit), so the results are identical, bit for bit,
/// to an unsplit run.
#[test]
fn a_split_run_equals_an_unsplit_one() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        let task = common::task("pursuit_1v1.toml", 20, 6, 150);
        let jobs = common::jobs(&task, &[]);
        let split = GpuOptions {
            max_binding_bytes: Some(8_000),
            one_weight_binding: false,
            records_per_drain: Some(16),
            ..options.clone()
        };
        let plans = gpu::plans(&gpu, &jobs, &split).unwrap();
        assert_eq!(plans.len(), 1);
        assert!(plans[0].batches.len() >= 3, "{:?}", plans[0]);
        // A batch's weights fill all four bindings, and trials straddle binding boundaries.
        let trial_words = 2 * task.learners[0].rule_base.rules as u64;
        let largest_batch = plans[0]
            .batches
            .iter()
            .map(|b| b.len() as u64)
            .max()
            .unwrap();
        assert!(largest_batch * trial_words > 3 * plans[0].words_per_binding);
        assert_ne!(plans[0].words_per_binding % trial_words, 0);
        let unsplit = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
        assert_eq!(
            gpu::plans(&gpu, &jobs, &options).unwrap()[0].batches.len(),
            1
        );
        let split = gpu::run_on(&gpu, &jobs, &|_| {}, &split).unwrap();
        assert_eq!(split, unsplit);
    }
}

/// Bindings capped at 8,000 bytes with each batch in one binding: 20 trials of pursuit 1v1 are
/// batches of two trials, all dispatched side by side in one wave (one series of submissions,
/// each batch its own buffers; a software adapter would run them one at a time unless told),
/// and the results are those of one batch, bit for bit.
#[test]
fn the_batches_of_a_wave_equal_one_batch() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        let task = common::task("pursuit_1v1.toml", 20, 6, 150);
        let jobs = common::jobs(&task, &[]);
        let waved = GpuOptions {
            max_binding_bytes: Some(8_000),
            max_wave_trials: Some(20),
            ..options.clone()
        };
        let plans = gpu::plans(&gpu, &jobs, &waved).unwrap();
        assert_eq!(plans[0].batches.len(), 10, "{:?}", plans[0]);
        assert_eq!(plans[0].waves.len(), 1);
        assert_eq!(plans[0].waves[0], 0..10);
        assert_eq!(plans[0].weight_bindings, 1);
        let one = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
        assert_eq!(gpu::run_on(&gpu, &jobs, &|_| {}, &waved).unwrap(), one);
    }
}

/// Mean return per block of 25 episodes over 64 trials, CPU against GPU: the difference of the
/// two means stays inside the 95% confidence interval of that difference (1.96 standard
/// errors from the trials' spread) in every block. Episodes are capped at 100 steps to keep
/// the test short on a software adapter; the evader still learns within them.
#[test]
fn learning_curves_agree_statistically() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        let (trials, episodes, block) = (64, 300, 25);
        let task = common::task("pursuit_1v1.toml", trials, episodes, 100);
        let jobs = common::jobs(&task, &[]);
        let cpu_results = cpu::run(&jobs, &|_| {}).unwrap();
        let gpu_results = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
        let block_means = |results: &[facl_core::engine::TrialResult], b: usize| -> Vec<f64> {
            results
                .iter()
                .map(|r| {
                    let episodes = &r.episodes[b * block..(b + 1) * block];
                    episodes
                        .iter()
                        .map(|e| f64::from(e.returns[0]))
                        .sum::<f64>()
                        / block as f64
                })
                .collect()
        };
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let variance = |v: &[f64]| {
            let m = mean(v);
            v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64
        };
        let mut first_and_last = Vec::new();
        for b in 0..episodes as usize / block {
            let (c, g) = (block_means(&cpu_results, b), block_means(&gpu_results, b));
            let half_width = 1.96 * ((variance(&c) + variance(&g)) / trials as f64).sqrt();
            let gap = (mean(&c) - mean(&g)).abs();
            assert!(
                gap <= half_width,
                "block {b}: cpu {} gpu {} (95% CI half-width {half_width})",
                mean(&c),
                mean(&g)
            );
            first_and_last.push(mean(&g));
        }
        // The curve is a learning curve: returns improve from the first block to the last.
        assert!(
            first_and_last.last() > first_and_last.first(),
            "{first_and_last:?}"
        );
    }
}

/// Learning rates of 1e30 make the weights overflow within a few steps: both paths stop the
/// trial at the same learner, episode and step, and keep the same finished episodes.
#[test]
fn divergence_stops_the_trial_like_the_cpu() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        let mut task = common::task("territory_1v1.toml", 2, 5, 100);
        let mut spec = task.spec.clone();
        spec.learning.alpha0 = Some(1e30);
        spec.learning.beta0 = Some(1e30);
        task = facl_core::config::Task::from_spec(&task.file, spec).unwrap();
        let jobs = common::jobs(&task, &[]);
        let expected = cpu::run(&jobs, &|_| {}).unwrap();
        let got = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
        for (e, g) in expected.iter().zip(&got) {
            assert!(e.diverged.is_some(), "the CPU run should diverge");
            assert_eq!(g.diverged, e.diverged);
            assert_eq!(g.episodes.len(), e.episodes.len());
        }
    }
}

/// Jobs that bring their own initial weights (FRT, a file) start from them on the GPU too.
#[test]
fn initial_weights_are_used() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        let task = common::task("pursuit_1v1.toml", 2, 2, 80);
        let rules = task.learners[0].rule_base.rules;
        let initial = vec![facl_core::engine::LearnerWeights {
            critic: (0..rules).map(|r| (r % 7) as f32 - 3.0).collect(),
            actor: vec![2.0; rules],
        }];
        let mut jobs = common::jobs(&task, &[0]);
        for job in &mut jobs {
            job.initial = Some(&initial);
        }
        let expected = cpu::run(&jobs, &|_| {}).unwrap();
        let got = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
        let from_zeros = cpu::run(&common::jobs(&task, &[0]), &|_| {}).unwrap();
        for ((e, g), z) in expected.iter().zip(&got).zip(&from_zeros) {
            let (te, tg) = (&e.trajectories[0].steps, &g.trajectories[0].steps);
            // The initial actor turns the evader at 2 rad/s: its path leaves the zero-weight one.
            let (end, end_zero) = (te[20][0], z.trajectories[0].steps[20][0]);
            assert!((end.x - end_zero.x).abs() + (end.y - end_zero.y).abs() > 0.1);
            for step in 0..20 {
                let (be, bg) = (te[step][0], tg[step][0]);
                assert!(
                    (be.x - bg.x).abs() < 1e-3 && (be.y - bg.y).abs() < 1e-3,
                    "step {step}: {be:?} vs {bg:?}"
                );
            }
            let untouched = (0..rules)
                .filter(|&r| g.weights[0].critic[r] == initial[0].critic[r])
                .count();
            assert!(
                untouched > rules / 2,
                "unvisited rules keep their initial weights"
            );
        }
    }
}

/// One run may mix tasks: jobs of one shape share a kernel even when their numbers differ (a
/// penalty sweep), other shapes get their own, and results come back in job order.
#[test]
fn mixed_tasks_keep_their_parameters_and_order() {
    let Some(gpu) = common::gpu() else { return };
    for (layout, options) in common::layouts() {
        eprintln!("layout {layout:?}");
        let low = common::task("pursuit_1v1.toml", 1, 3, 120);
        let mut spec = low.spec.clone();
        if let facl_core::config::GameSection::Pursuit(p) = &mut spec.game {
            p.penalty = 0.9;
            p.evader_speed = 1.5;
        }
        let high = facl_core::config::Task::from_spec(&low.file, spec).unwrap();
        let territory = common::task("territory_1v1.toml", 1, 3, 120);
        let job = facl_core::engine::TrialJob::new;
        let jobs = [
            job(&low, 0),
            job(&territory, 5),
            job(&high, 1),
            job(&low, 2),
        ];
        let expected = cpu::run(&jobs, &|_| {}).unwrap();
        let got = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
        for (e, g) in expected.iter().zip(&got) {
            assert_eq!(e.trial, g.trial);
            assert_eq!(e.episodes.len(), g.episodes.len());
            // The first episode: the same steps and outcome, returns within 1e-4 relative.
            let (fe, fg) = (&e.episodes[0], &g.episodes[0]);
            assert_eq!(
                (fe.steps, fe.outcome),
                (fg.steps, fg.outcome),
                "trial {}",
                e.trial
            );
            for (re, rg) in fe.returns.iter().zip(&fg.returns) {
                assert!(
                    (re - rg).abs() <= 1e-4 * re.abs().max(1.0),
                    "trial {}: {re} vs {rg}",
                    e.trial
                );
            }
        }
    }
}

/// A trial's results depend only on the seed and its index, never on the other trials of its
/// batch. llvmpipe ends every loop of an invocation, silently, once its loops have run 65,535
/// iterations in all (counted for its whole SIMD vector): a 1v3 dispatch of 250 steps of one
/// invocation per trial (about 400 loop iterations a step) used to be cut short at a point that
/// depended on how long the neighbouring trials kept their lanes busy, and trial 0 ran a 4th
/// episode of 77 steps alone and of 1,000 beside a trial with large weights. The engine keeps a
/// dispatch within the limit and the kernel checks that it did.
#[test]
fn a_trial_does_not_depend_on_the_other_trials_of_its_batch() {
    let Some(gpu) = common::gpu() else { return };
    let task = common::task("pursuit_1v3.toml", 2, 4, 1000);
    let rules = task.learners[0].rule_base.rules;
    let busy = [facl_core::engine::LearnerWeights {
        critic: vec![1e6; rules],
        actor: vec![3.0; rules],
    }];
    let alone = [facl_core::engine::TrialJob::new(&task, 0)];
    let beside_busy = [
        facl_core::engine::TrialJob::new(&task, 0),
        facl_core::engine::TrialJob {
            initial: Some(&busy),
            ..facl_core::engine::TrialJob::new(&task, 1)
        },
    ];
    for (layout, options) in common::layouts() {
        let solo = gpu::run_on(&gpu, &alone, &|_| {}, &options).unwrap();
        let paired = gpu::run_on(&gpu, &beside_busy, &|_| {}, &options).unwrap();
        assert_eq!(solo[0], paired[0], "{layout:?}");
    }
}

/// Past llvmpipe's limit on loop iterations the kernel's own check fails the run, naming the
/// way out, instead of returning wrong results. Only a software adapter has that limit.
#[test]
fn a_dispatch_past_the_adapters_loop_limit_fails() {
    let Some(gpu) = common::gpu() else { return };
    if !gpu.is_cpu() {
        return;
    }
    let task = common::task("pursuit_1v3.toml", 1, 2, 1000);
    let options = GpuOptions {
        layout: gpu::Layout::TrialPerInvocation,
        // As if the limit were far higher: dispatches of the full 1,000 steps.
        loop_limit: Some(1 << 40),
        steps_per_dispatch: 1000,
        ..GpuOptions::default()
    };
    let jobs = facl_core::engine::TrialJob::every_trial(&task);
    let Err(error) = gpu::run_on(&gpu, &jobs, &|_| {}, &options) else {
        panic!("a dispatch past the loop limit returned results");
    };
    let error = error.to_string();
    assert!(error.contains("ended the kernel's loops early"), "{error}");
    assert!(error.contains("--steps-per-dispatch"), "{error}");
}
