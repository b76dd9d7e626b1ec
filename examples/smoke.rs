use facl::config::Task;
use facl::engine::{TrialJob, cpu};
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let beta: Option<f32> = std::env::args().nth(2).map(|s| s.parse().unwrap());
    let mut task = Task::load(std::path::Path::new(&path)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    if let Some(b) = beta {
        for l in &mut task.learners {
            l.hyper.beta0 = b;
        }
    }
    let jobs: Vec<_> = (0..task.run().trials)
        .map(|t| TrialJob {
            task: &task,
            trial: t,
            initial: None,
            record: &[],
        })
        .collect();
    let t0 = std::time::Instant::now();
    let res = cpu::run(&jobs, &|_| {});
    let el = t0.elapsed().as_secs_f64();
    let steps: u64 = res
        .iter()
        .flat_map(|r| r.episodes.iter())
        .map(|e| e.steps as u64)
        .sum();
    println!("{:.2}s, {:.2} M steps/s", el, steps as f64 / el / 1e6);
    let n = task.run().episodes as usize;
    for (lo, hi) in [(0, 100), (n / 2 - 50, n / 2 + 50), (n - 100, n)] {
        let eps: Vec<_> = res.iter().flat_map(|r| r.episodes[lo..hi].iter()).collect();
        let mut counts = std::collections::BTreeMap::new();
        for e in &eps {
            *counts.entry(e.outcome.name()).or_insert(0) += 1;
        }
        let mean_steps = eps.iter().map(|e| e.steps as f64).sum::<f64>() / eps.len() as f64;
        let esc: Vec<_> = eps
            .iter()
            .filter(|e| e.outcome.name() == "escape")
            .collect();
        let esc_steps = esc.iter().map(|e| e.steps as f64).sum::<f64>() / esc.len().max(1) as f64;
        let ret = eps.iter().map(|e| e.returns[0] as f64).sum::<f64>() / eps.len() as f64;
        println!(
            "episodes {lo}-{hi}: {:?} mean steps {:.1} steps/escape {:.1} return {:.2}",
            counts, mean_steps, esc_steps, ret
        );
    }
}
