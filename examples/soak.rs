//! Soak test: trains a large batch (thousands of trials, many GPU dispatches) several times in
//! one process and checks that every trial's episode count is complete and that resident memory
//! stays flat from round to round.
//!
//!     cargo run --release --example soak -- [CONFIG] [TRIALS] [EPISODES] [ROUNDS] [cpu|gpu]

use std::path::Path;

use facl::config::Task;
use facl::engine::TrialJob;
use facl::train::{self, Backend};

/// Resident set size of this process in MiB (Linux).
fn resident_mib() -> f64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: f64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0.0);
    pages * 4096.0 / (1 << 20) as f64
}

fn main() -> Result<(), facl::error::Error> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let config = arg(0, "configs/pursuit_1v1.toml");
    let trials: u32 = arg(1, "4096").parse().expect("TRIALS");
    let episodes: u32 = arg(2, "20").parse().expect("EPISODES");
    let rounds: usize = arg(3, "5").parse().expect("ROUNDS");
    let backend = if arg(4, "cpu") == "gpu" {
        Backend::Gpu
    } else {
        Backend::Cpu
    };
    let mut spec = Task::load(Path::new(&config))?.spec;
    spec.run.trials = trials;
    spec.run.episodes = episodes;
    let task = Task::from_spec(Path::new(&config), spec)?;
    let jobs: Vec<TrialJob> = TrialJob::every_trial(&task);
    let mut resident = Vec::new();
    for round in 0..rounds {
        let training = train::train(&jobs, backend, &|_| {})?;
        let incomplete = training
            .results
            .iter()
            .filter(|r| r.episodes.len() != episodes as usize && r.diverged.is_none())
            .count();
        let steps = training.agent_steps(&jobs);
        drop(training.results);
        resident.push(resident_mib());
        println!(
            "round {round}: {trials} trials × {episodes} episodes on {:?} in {:.1} s ({:.2} M agent-steps/s), incomplete trials {incomplete}, resident {:.1} MiB",
            training.backend,
            training.wall.as_secs_f64(),
            steps as f64 / training.wall.as_secs_f64() / 1e6,
            resident[round]
        );
        assert_eq!(incomplete, 0, "every trial ran every episode");
    }
    let growth = resident[rounds - 1] - resident[1.min(rounds - 1)];
    println!("resident memory growth after the first round: {growth:+.1} MiB");
    assert!(
        growth.abs() < 0.05 * resident[0] + 16.0,
        "memory stays flat"
    );
    Ok(())
}
