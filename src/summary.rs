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
    /// Per ending outcome (every outcome but `Running`): the fraction of episodes that ended
    /// so, and their mean steps (`None` when none did).
    pub ends: Vec<(Outcome, f64, Option<f64>)>,
    pub mean_steps: f64,
    /// Mean return of the first learner.
    pub mean_return: f64,
}

impl WindowStats {
    /// Fraction of the episodes that ended in `outcome`.
    pub fn rate(&self, outcome: Outcome) -> f64 {
        self.end(outcome).map_or(0.0, |e| e.1)
    }

    /// Mean steps of the episodes that ended in `outcome`; `None` when none did.
    pub fn steps_per(&self, outcome: Outcome) -> Option<f64> {
        self.end(outcome).and_then(|e| e.2)
    }

    fn end(&self, outcome: Outcome) -> Option<&(Outcome, f64, Option<f64>)> {
        self.ends.iter().find(|e| e.0 == outcome)
    }
}

pub fn window(results: &[TrialResult], range: Range<u32>) -> WindowStats {
    let episodes: Vec<_> = results
        .iter()
        .flat_map(|r| r.episodes.iter().filter(|e| range.contains(&e.episode)))
        .collect();
    let n = episodes.len().max(1) as f64;
    let ends = Outcome::ALL
        .into_iter()
        .filter(|&o| o != Outcome::Running)
        .map(|o| {
            let steps: Vec<f64> = episodes
                .iter()
                .filter(|e| e.outcome == o)
                .map(|e| e.steps as f64)
                .collect();
            let mean = (!steps.is_empty()).then(|| steps.iter().sum::<f64>() / steps.len() as f64);
            (o, steps.len() as f64 / n, mean)
        })
        .collect();
    WindowStats {
        episodes: episodes.len(),
        ends,
        mean_steps: episodes.iter().map(|e| e.steps as f64).sum::<f64>() / n,
        mean_return: episodes.iter().map(|e| e.returns[0] as f64).sum::<f64>() / n,
    }
}

/// First and last `min(100, episodes / 2)` episodes, as a small text table: the rate of each
/// outcome the game can end in, the mean steps, the mean steps per terminal outcome ("—" where
/// no episode ended so) and the first learner's mean return; a window no trial reached (all
/// diverged before it) is all "—".
pub fn table(task: &Task, results: &[TrialResult]) -> String {
    let total = task.run().episodes;
    let w = (total / 2).clamp(1, 100);
    let outcomes = task.game.as_game().outcomes();
    let terminal: Vec<Outcome> = outcomes
        .iter()
        .copied()
        .filter(|o| o.is_terminal())
        .collect();
    // (header, width) of each column after the window's, in the order `cells` fills them; the
    // narrowest that hold their header and values, so that the table fits 80 columns.
    let header = |text: String, least: usize| {
        let width = text.len().max(least);
        (text, width)
    };
    let mut columns: Vec<(String, usize)> = outcomes
        .iter()
        .map(|o| header(o.name().to_string(), 5))
        .collect();
    columns.push(header("steps".into(), 6));
    columns.extend(
        terminal
            .iter()
            .map(|o| header(format!("steps/{}", o.name()), 6)),
    );
    columns.push(header("return".into(), 8));
    let cells = |s: &WindowStats| -> Vec<Option<String>> {
        let mut cells: Vec<_> = outcomes
            .iter()
            .map(|&o| Some(format!("{:.3}", s.rate(o))))
            .collect();
        cells.push(Some(format!("{:.1}", s.mean_steps)));
        cells.extend(
            terminal
                .iter()
                .map(|&o| s.steps_per(o).map(|steps| format!("{steps:.1}"))),
        );
        cells.push(Some(format!("{:.2}", s.mean_return)));
        cells
    };
    let mut out = format!("{:<11}", "episodes");
    for (header, width) in &columns {
        let _ = write!(out, " {header:>width$}");
    }
    out.push('\n');
    for range in [0..w, total - w..total] {
        let s = window(results, range.clone());
        let _ = write!(out, "{:<11}", format!("{}–{}", range.start, range.end - 1));
        // A window every trial stopped (diverged) before has nothing to average.
        let reached = s.episodes > 0;
        for (cell, (_, width)) in cells(&s).iter().zip(&columns) {
            let text = cell.as_deref().filter(|_| reached).unwrap_or("—");
            let _ = write!(out, " {text:>width$}");
        }
        out.push('\n');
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
