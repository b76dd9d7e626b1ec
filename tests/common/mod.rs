//! Shared helpers of the GPU tests.

use std::path::Path;

use facl::config::Task;
use facl::engine::gpu::Gpu;

/// The adapter the engine picks. Without one the test is skipped, except in CI (`CI=true`),
/// where a missing adapter (lavapipe is installed there) is a failure.
pub fn gpu() -> Option<Gpu> {
    match Gpu::open() {
        Ok(gpu) => Some(gpu),
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("CI=true but no GPU adapter is usable (install mesa-vulkan-drivers for lavapipe): {e}")
        }
        Err(e) => {
            eprintln!("skipping: no GPU adapter ({e})");
            None
        }
    }
}

/// A paper config with `[run]` overridden.
pub fn task(config: &str, trials: u32, episodes: u32, max_steps: u32) -> Task {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(config);
    let mut spec = Task::load(&path).expect("config loads").spec;
    spec.run.trials = trials;
    spec.run.episodes = episodes;
    spec.run.max_steps = max_steps;
    Task::from_spec(&path, spec).expect("overridden config validates")
}

/// One job per trial of `task`.
pub fn jobs<'a>(task: &'a Task, record: &'a [u32]) -> Vec<facl::engine::TrialJob<'a>> {
    (0..task.run().trials)
        .map(|trial| facl::engine::TrialJob {
            task,
            trial,
            initial: None,
            record,
        })
        .collect()
}
