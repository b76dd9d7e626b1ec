//! `episodes.csv`: one row per (condition, trial, episode).
//! Columns: `condition` (experiments only), `trial, episode, return` (the first learner's),
//! `return_<learner>` per learner when there are several, `steps, outcome`, the game's
//! end-of-episode distances, and the final position of every body (`x_<body>, y_<body>`).

use std::path::Path;

use super::write_atomic;
use crate::config::Task;
use crate::engine::{EpisodeRecord, TrialResult};
use crate::error::Result;

/// The rows of one condition's trials.
pub struct Condition<'a> {
    pub name: Option<&'a str>,
    pub task: &'a Task,
    pub results: &'a [TrialResult],
}

pub fn header(condition: &Condition) -> Vec<String> {
    let task = condition.task;
    let game = task.game.as_game();
    let mut header = Vec::new();
    if condition.name.is_some() {
        header.push("condition".to_string());
    }
    header.extend(["trial", "episode", "return"].map(String::from));
    if task.learners.len() > 1 {
        header.extend(task.learners.iter().map(|l| format!("return_{}", l.name)));
    }
    header.extend(["steps", "outcome"].map(String::from));
    header.extend(game.distance_names());
    for body in game.bodies() {
        header.push(format!("x_{}", body.name));
        header.push(format!("y_{}", body.name));
    }
    header
}

fn write_rows(
    writer: &mut csv::Writer<&mut dyn std::io::Write>,
    condition: &Condition,
) -> csv::Result<()> {
    let multi = condition.task.learners.len() > 1;
    for trial in condition.results {
        for e in &trial.episodes {
            let mut row: Vec<String> = Vec::new();
            if let Some(name) = condition.name {
                row.push(name.to_string());
            }
            row.extend(fields(multi, trial.trial, e));
            writer.write_record(&row)?;
        }
    }
    Ok(())
}

/// The fields of one episode's row from `trial` on (the columns of [`header`] after
/// `condition`); `multi` when the task has several learners.
pub fn fields(multi: bool, trial: u32, e: &EpisodeRecord) -> Vec<String> {
    let mut row = vec![
        trial.to_string(),
        e.episode.to_string(),
        e.returns[0].to_string(),
    ];
    if multi {
        row.extend(e.returns.iter().map(|r| r.to_string()));
    }
    row.push(e.steps.to_string());
    row.push(e.outcome.name().to_string());
    row.extend(e.distances.iter().map(|d| d.to_string()));
    for b in &e.final_bodies {
        row.push(b.x.to_string());
        row.push(b.y.to_string());
    }
    row
}

/// An upper estimate of the bytes of the rows of `episodes` episodes of `task`, with a
/// `condition` column or not: counts take at most 10 digits, a number as f32 prints at most 16
/// characters in the ranges the games produce, an outcome or condition name 8.
pub fn estimated_bytes(task: &Task, episodes: u64, with_condition: bool) -> u64 {
    let game = task.game.as_game();
    let learners = task.learners.len();
    let returns = if learners > 1 { 1 + learners } else { 1 };
    let numbers = returns + game.distance_names().len() + 2 * game.bodies().len();
    let row = 3 * 11 + 9 + 17 * numbers + if with_condition { 9 } else { 0 };
    let header = 64 * (numbers + 6);
    (header + row * episodes as usize) as u64
}

/// Writes the conditions (which must share a header) to one CSV file.
pub fn write(path: &Path, conditions: &[Condition]) -> Result<()> {
    write_atomic(path, |out| {
        let mut writer = csv::Writer::from_writer(out);
        if let Some(first) = conditions.first() {
            writer.write_record(header(first))?;
        }
        for condition in conditions {
            write_rows(&mut writer, condition)?;
        }
        writer.flush()
    })
}
