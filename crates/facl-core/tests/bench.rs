//! `facl bench`'s numbers: the roofline from the rule bases and each path's measured limits,
//! each point's agent-steps counted from the episodes it trained, and GPU results that do not
//! depend on steps per dispatch.

mod common;

use facl_core::bench::{self, BenchOptions, BenchReport, EnginePath};
use facl_core::engine::cpu::{self, StepBuild};
use facl_core::engine::{TrialJob, gpu};

fn options(tasks: &[&str], paths: Vec<EnginePath>, dispatch_steps: Vec<u32>) -> BenchOptions {
    BenchOptions {
        tasks: tasks.iter().map(|t| common::configs().join(t)).collect(),
        max_trials: 4,
        trial_counts: Some(vec![1, 4]),
        repetitions: 2,
        min_agent_steps: 1,
        memory_budget: 1 << 30,
        paths,
        dispatch_steps,
        dispatch_trials: 4,
        frt: None,
        lanes: None,
    }
}

fn run(options: &BenchOptions) -> BenchReport {
    let mut hooks = bench::BenchHooks {
        progress: &|_| {},
        point: &mut |_| Ok(()),
        stop: None,
    };
    bench::run(options, &mut hooks).expect("bench runs")
}

#[test]
fn the_roofline_counts_each_learners_fired_rules() {
    let report = run(&options(
        &["pursuit_1v1.toml", "pursuit_1v2.toml", "territory_1v2.toml"],
        vec![EnginePath::Cpu {
            threads: Some(1),
            build: StepBuild::best(),
        }],
        Vec::new(),
    ));
    // (inputs, rules, fired rules per agent-step): 2^3; 2^5; territory's invader fires 2^5
    // and its two guards 2^3 each, one agent-step each per game step: 48 / 3.
    let expected = [
        (vec![3], vec![490], 8.0),
        (vec![5], vec![24_010], 32.0),
        (vec![5, 3, 3], vec![24_010, 490, 490], 16.0),
    ];
    for (task, (inputs, rules, fired)) in report.tasks.iter().zip(expected) {
        assert_eq!(task.inputs, inputs, "{}", task.task);
        assert_eq!(task.rules, rules, "{}", task.task);
        let weight_bytes: usize = rules.iter().map(|r| 8 * r).sum();
        assert_eq!(task.weight_bytes_per_trial, weight_bytes as u64);
        let roof = &task.roofline;
        assert_eq!(roof.fired_rules_per_agent_step, fired, "{}", task.task);
        // Per fired rule: (actor, critic) read and written, 16 bytes; 12 flops.
        assert_eq!(roof.bytes_per_agent_step, 16.0 * fired);
        assert_eq!(roof.flops_per_agent_step, 12.0 * fired);
        let m = &report.machine;
        assert_eq!(
            roof.compute_bound,
            m.gflops_all_threads * 1e9 / (12.0 * fired)
        );
        assert_eq!(
            roof.memory_bound,
            m.bandwidth_all_threads_gbs * 1e9 / (16.0 * fired)
        );
        assert!(roof.bound == roof.compute_bound || roof.bound == roof.memory_bound);
    }
    assert!(report.machine.bandwidth_all_threads_gbs > 0.1);
    assert!(report.machine.gflops_all_threads > 0.1);
    // No GPU path asked for: no adapter measured, no GPU bound.
    assert!(report.machine.gpus.is_empty());
    assert!(report.tasks.iter().all(|t| t.gpu_rooflines.is_empty()));
}

#[test]
fn a_cpu_point_counts_the_agent_steps_it_trained() {
    let report = run(&options(
        &["territory_1v2.toml"],
        vec![
            EnginePath::Cpu {
                threads: Some(1),
                build: StepBuild::best(),
            },
            EnginePath::Cpu {
                threads: None,
                build: StepBuild::best(),
            },
        ],
        vec![10],
    ));
    let task = &report.tasks[0];
    assert_eq!(task.points.len(), 4, "two trial counts × two paths");
    // No GPU path asked for: no dispatch points.
    assert!(task.dispatch_points.is_empty());
    for point in &task.points {
        assert_eq!(point.steps_per_dispatch, None);
        assert!(point.episodes >= 10, "at least 10 episodes per trial");
        // The same task trained again (the file's step cap of 1000): 3 learners, one
        // agent-step each per game step.
        let trained = common::task("territory_1v2.toml", point.trials, point.episodes, 1000);
        let steps: u64 = cpu::run(&TrialJob::every_trial(&trained), &|_| {})
            .unwrap()
            .iter()
            .flat_map(|r| &r.episodes)
            .map(|e| 3 * e.steps as u64)
            .sum();
        assert_eq!(point.agent_steps, steps, "{} trials", point.trials);
        assert!(point.agent_steps_per_s_min <= point.agent_steps_per_s);
        assert!(point.agent_steps_per_s <= point.agent_steps_per_s_max);
        // Setup is timed apart from the steps, so the steady state is at least the whole rate.
        assert!(point.setup_s >= 0.0 && point.steps_s > 0.0);
        assert!(point.agent_steps_per_s_with_setup <= point.agent_steps_per_s);
        assert_eq!(
            point.fired_rule_updates_per_s,
            16.0 * point.agent_steps_per_s
        );
        assert_eq!(
            point.fraction_of_bound,
            point.agent_steps_per_s / task.roofline.bound
        );
    }
}

#[test]
fn gpu_points_train_the_same_episodes_at_any_steps_per_dispatch() {
    if common::gpu().is_none() {
        return;
    }
    let adapter = gpu::list_adapters()
        .iter()
        .position(|a| a.selected)
        .expect("the engine picks an adapter");
    let report = run(&options(
        &["pursuit_1v1.toml"],
        vec![
            EnginePath::Cpu {
                threads: Some(1),
                build: StepBuild::best(),
            },
            EnginePath::Gpu(adapter),
        ],
        vec![7, 64, 250],
    ));
    let task = &report.tasks[0];
    let gpu_label = &task.points[1].path;
    assert!(gpu_label.starts_with("gpu "), "{gpu_label}");
    assert_eq!(task.points[1].steps_per_dispatch, Some(250), "the default");
    let dispatch: Vec<_> = task
        .dispatch_points
        .iter()
        .map(|p| (p.path.as_str(), p.trials, p.steps_per_dispatch))
        .collect();
    assert_eq!(
        dispatch,
        [7, 64, 250].map(|s| (gpu_label.as_str(), 4, Some(s)))
    );
    // Dispatch boundaries fall at different steps; the trials' episodes may not change.
    let steps: Vec<u64> = task.dispatch_points.iter().map(|p| p.agent_steps).collect();
    assert!(steps.iter().all(|&s| s == steps[0]), "{steps:?}");
    let four_trials = task
        .points
        .iter()
        .find(|p| p.trials == 4 && p.path == *gpu_label)
        .unwrap();
    assert_eq!(four_trials.agent_steps, steps[0]);

    // The GPU path is bounded by its own adapter's measured limits (lavapipe in CI), the CPU
    // path by the CPU's: 1v1 fires 8 rules per agent-step, 128 B and 96 flop.
    let [measured] = report.machine.gpus.as_slice() else {
        panic!(
            "one GPU path, one adapter measured: {:?}",
            report.machine.gpus
        );
    };
    assert_eq!(&measured.path, gpu_label);
    assert!(
        measured.bandwidth_gbs > 0.1 && measured.gflops > 0.1,
        "{measured:?}"
    );
    assert!(measured.triad_array_bytes >= 1 << 20);
    let [gpu_roof] = task.gpu_rooflines.as_slice() else {
        panic!("one GPU roofline: {:?}", task.gpu_rooflines);
    };
    assert_eq!(&gpu_roof.path, gpu_label);
    let r = &gpu_roof.roofline;
    assert_eq!(r.memory_bound, measured.bandwidth_gbs * 1e9 / 128.0);
    assert_eq!(r.compute_bound, measured.gflops * 1e9 / 96.0);
    assert!(!r.cache_resident, "wgpu reports no cache size");
    assert_eq!(r.bound, r.memory_bound.min(r.compute_bound));
    for point in task.points.iter().chain(&task.dispatch_points) {
        let bound = if point.path == *gpu_label {
            r.bound
        } else {
            task.roofline.bound
        };
        assert_eq!(
            point.fraction_of_bound,
            point.agent_steps_per_s / bound,
            "{}",
            point.path
        );
    }
}
