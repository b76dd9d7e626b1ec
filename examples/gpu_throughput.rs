//! Agent-steps per second of the CPU engine and of the GPU engine in each kernel layout, on
//! the same jobs; the GPU's kernel compiled before its time starts.
//!
//! `cargo run --release --example gpu_throughput -- CONFIG TRIALS EPISODES [MAX_STEPS [LAYOUT]]`
//! LAYOUT (`rule-per-lane`, `trial-per-invocation` or `lanes-N`, N lanes per trial) measures one
//! kernel layout; the first two by default. A `-tree` suffix (`lanes-8-tree`) sums the rule lanes
//! by the workgroup tree where the adapter has subgroups.
//! An agent-step is one learner's act-and-learn step; a multi-agent game counts each learner.

use std::path::Path;
use std::time::Instant;

use facl::config::Task;
use facl::engine::gpu::{self, GpuOptions, Layout};
use facl::engine::{TrialJob, TrialResult, cpu};

fn agent_steps(task: &Task, results: &[TrialResult]) -> u64 {
    let steps: u64 = results
        .iter()
        .flat_map(|r| &r.episodes)
        .map(|e| u64::from(e.steps))
        .sum();
    steps * task.learners.len() as u64
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [config, trials, episodes, rest @ ..] = args.as_slice() else {
        return Err(
            "usage: gpu_throughput CONFIG TRIALS EPISODES [MAX_STEPS [rule-per-lane|trial-per-invocation|lanes-N]]"
                .into(),
        );
    };
    let path = Path::new(config);
    let mut spec = Task::load(path)?.spec;
    spec.run.trials = trials.parse()?;
    spec.run.episodes = episodes.parse()?;
    if let Some(max_steps) = rest.first() {
        spec.run.max_steps = max_steps.parse()?;
    }
    let layout_arg = rest.get(1).map(String::as_str);
    let subgroups = !layout_arg.is_some_and(|l| l.ends_with("-tree"));
    let layouts = match layout_arg.map(|l| l.trim_end_matches("-tree")) {
        None => vec![Layout::RulePerLane, Layout::TrialPerInvocation],
        Some("rule-per-lane") => vec![Layout::RulePerLane],
        Some("trial-per-invocation") => vec![Layout::TrialPerInvocation],
        Some(other) => match other.strip_prefix("lanes-").map(str::parse) {
            Some(Ok(lanes)) => vec![Layout::LanesPerTrial(lanes)],
            _ => return Err(format!("unknown layout {other:?}").into()),
        },
    };
    let task = Task::from_spec(path, spec)?;
    let jobs: Vec<TrialJob> = TrialJob::every_trial(&task);

    let started = Instant::now();
    let cpu_results = cpu::run(&jobs, &|_| {})?;
    let cpu_seconds = started.elapsed().as_secs_f64();
    let cpu_steps = agent_steps(&task, &cpu_results);

    let gpu = gpu::Gpu::open()?;
    print!(
        "{config} trials={trials} episodes={episodes} adapter=\"{}\" ({}) | cpu: {cpu_steps} agent-steps in {cpu_seconds:.2} s = {:.3e}/s",
        gpu.report.name,
        gpu.report.backend,
        cpu_steps as f64 / cpu_seconds,
    );
    // Each layout's kernel runs the same trials for one episode first, so that its pipeline (a
    // software adapter compiles it at its first dispatch, for seconds) is built before the timed
    // run.
    let first_episodes: Vec<TrialJob> = jobs
        .iter()
        .map(|job| TrialJob {
            episodes: job.episodes.start..job.episodes.start + 1,
            ..job.clone()
        })
        .collect();
    for layout in layouts {
        let options = GpuOptions {
            layout,
            subgroups,
            ..GpuOptions::default()
        };
        gpu::run_on(&gpu, &first_episodes, &|_| {}, &options)?;
        let started = Instant::now();
        let gpu_results = gpu::run_on(&gpu, &jobs, &|_| {}, &options)?;
        let gpu_seconds = started.elapsed().as_secs_f64();
        let gpu_steps = agent_steps(&task, &gpu_results);
        print!(
            " | gpu {layout:?}{}: {gpu_steps} agent-steps in {gpu_seconds:.2} s = {:.3e}/s",
            if subgroups { "" } else { " tree" },
            gpu_steps as f64 / gpu_seconds,
        );
    }
    println!();
    Ok(())
}
