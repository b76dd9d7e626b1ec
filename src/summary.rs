//! A quick look at a run: outcome rates, steps and returns over the first and last episodes,
//! and the trials that diverged. The full statistics (intervals, transfer metrics) live in
//! `metrics`.

use std::fmt::Write;
use std::ops::Range;

use crate::config::Task;
use crate::engine::TrialResult;
use crate::games::Outcome;
use crate::output::run_info::DivergedTrial;

/// Means over a window of episodes of every trial.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowStats {
    pub episodes: usize,
    /// Fractions of episodes ending in escape, capture, reach and cap.
    pub escape: f64,
    pub capture: f64,
    pub reach: f64,
    pub cap: f64,
    pub mean_steps: f64,
    /// Mean steps of the episodes that ended in an escape (NaN when none did).
    pub steps_per_escape: f64,
    /// Mean return of the first learner.
    pub mean_return: f64,
}

pub fn window(results: &[TrialResult], range: Range<u32>) -> WindowStats {
    let episodes: Vec<_> = results
        .iter()
        .flat_map(|r| r.episodes.iter().filter(|e| range.contains(&e.episode)))
        .collect();
    let n = episodes.len().max(1) as f64;
    let rate = |o: Outcome| episodes.iter().filter(|e| e.outcome == o).count() as f64 / n;
    let escapes: Vec<_> = episodes
        .iter()
        .filter(|e| e.outcome == Outcome::Escape)
        .collect();
    WindowStats {
        episodes: episodes.len(),
        escape: rate(Outcome::Escape),
        capture: rate(Outcome::Capture),
        reach: rate(Outcome::Reach),
        cap: rate(Outcome::Cap),
        mean_steps: episodes.iter().map(|e| e.steps as f64).sum::<f64>() / n,
        steps_per_escape: escapes.iter().map(|e| e.steps as f64).sum::<f64>()
            / escapes.len() as f64,
        mean_return: episodes.iter().map(|e| e.returns[0] as f64).sum::<f64>() / n,
    }
}

/// First and last `min(100, episodes / 2)` episodes, as a small text table.
pub fn table(task: &Task, results: &[TrialResult]) -> String {
    let total = task.run().episodes;
    let w = (total / 2).clamp(1, 100);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<18} {:>7} {:>7} {:>7} {:>7} {:>9} {:>11} {:>10}",
        "episodes", "escape", "capture", "reach", "cap", "steps", "steps/esc", "return"
    );
    for range in [0..w, total - w..total] {
        let s = window(results, range.clone());
        let _ = writeln!(
            out,
            "{:<18} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>9.1} {:>11.1} {:>10.2}",
            format!("{}–{}", range.start, range.end - 1),
            s.escape,
            s.capture,
            s.reach,
            s.cap,
            s.mean_steps,
            s.steps_per_escape,
            s.mean_return
        );
    }
    out
}

pub fn diverged(condition: Option<&str>, results: &[TrialResult]) -> Vec<DivergedTrial> {
    results
        .iter()
        .filter_map(|r| {
            r.diverged.as_ref().map(|d| DivergedTrial {
                condition: condition.map(String::from),
                trial: r.trial,
                learner: d.learner.clone(),
                episode: d.episode,
                step: d.step,
            })
        })
        .collect()
}
