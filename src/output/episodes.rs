//! `episodes.csv`: one row per (condition, trial, episode), written and read back.
//! Columns: `condition` (experiments only), `trial, episode, return` (the first learner's),
//! `return_<learner>` per learner when there are several, `steps, outcome`, the game's
//! end-of-episode distances, and the final position of every body (`x_<body>, y_<body>`).

use std::path::Path;

use super::write_atomic;
use crate::config::Task;
use crate::engine::{EpisodeRecord, TrialResult};
use crate::error::{Error, Result};
use crate::games::{Body, Outcome};

/// The rows of one condition's trials.
pub struct ConditionRows<'a> {
    pub name: Option<&'a str>,
    pub task: &'a Task,
    pub results: &'a [TrialResult],
}

pub fn header(condition: &ConditionRows) -> Vec<String> {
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
    condition: &ConditionRows,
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

/// One value of an episode's row, as typed: a count, a number or a name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Field {
    Count(u32),
    Number(f32),
    Name(&'static str),
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Count(n) => n.fmt(f),
            Self::Number(x) => x.fmt(f),
            Self::Name(name) => name.fmt(f),
        }
    }
}

/// The values of one episode's row from `trial` on (the columns of [`header`] after
/// `condition`); `multi` when the task has several learners.
pub fn values(multi: bool, trial: u32, e: &EpisodeRecord) -> Vec<Field> {
    let mut row = vec![
        Field::Count(trial),
        Field::Count(e.episode),
        Field::Number(e.returns[0]),
    ];
    if multi {
        row.extend(e.returns.iter().map(|&r| Field::Number(r)));
    }
    row.push(Field::Count(e.steps));
    row.push(Field::Name(e.outcome.name()));
    row.extend(e.distances.iter().map(|&d| Field::Number(d)));
    for b in &e.final_bodies {
        row.push(Field::Number(b.x));
        row.push(Field::Number(b.y));
    }
    row
}

/// [`values`] as the file writes them.
pub fn fields(multi: bool, trial: u32, e: &EpisodeRecord) -> Vec<String> {
    values(multi, trial, e)
        .iter()
        .map(ToString::to_string)
        .collect()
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
pub fn write(path: &Path, conditions: &[ConditionRows]) -> Result<()> {
    write_atomic(path, |out| {
        let mut writer = csv::Writer::from_writer(out);
        if let Some(first) = conditions.first() {
            writer.write_record(header(first)).map_err(csv_io)?;
        }
        for condition in conditions {
            write_rows(&mut writer, condition).map_err(csv_io)?;
        }
        writer.flush()
    })
}

/// One row read back: its condition (where the file has the column), trial and episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub condition: Option<String>,
    pub trial: u32,
    pub record: EpisodeRecord,
}

/// Where each of [`header`]'s columns is in a file's header, which may hold more columns (a
/// sweep's chunks put the point and its grid values first).
pub struct Columns {
    names: Vec<String>,
    condition: Option<usize>,
    trial: usize,
    episode: usize,
    returns: Vec<usize>,
    steps: usize,
    outcome: usize,
    distances: Vec<usize>,
    bodies: Vec<(usize, usize)>,
}

impl Columns {
    /// Finds the columns of `task`'s episodes (and `condition` where `with_condition`) in the
    /// header `names` of the file `path`.
    pub fn locate(
        path: &Path,
        names: &[String],
        task: &Task,
        with_condition: bool,
    ) -> Result<Self> {
        let column = |name: &str| {
            names.iter().position(|h| h == name).ok_or_else(|| {
                Error::bad_input(path, "(header)", format!("has no column `{name}`"))
            })
        };
        let game = task.game.as_game();
        let returns = if task.learners.len() > 1 {
            task.learners
                .iter()
                .map(|l| column(&format!("return_{}", l.name)))
                .collect::<Result<_>>()?
        } else {
            vec![column("return")?]
        };
        Ok(Self {
            names: names.to_vec(),
            condition: with_condition.then(|| column("condition")).transpose()?,
            trial: column("trial")?,
            episode: column("episode")?,
            returns,
            steps: column("steps")?,
            outcome: column("outcome")?,
            distances: game
                .distance_names()
                .iter()
                .map(|d| column(d))
                .collect::<Result<_>>()?,
            bodies: game
                .bodies()
                .iter()
                .map(|b| {
                    Ok((
                        column(&format!("x_{}", b.name))?,
                        column(&format!("y_{}", b.name))?,
                    ))
                })
                .collect::<Result<_>>()?,
        })
    }

    /// The position of another column, e.g. a sweep's `point`.
    pub fn position(&self, path: &Path, name: &str) -> Result<usize> {
        self.names
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| Error::bad_input(path, "(header)", format!("has no column `{name}`")))
    }

    /// An error naming column `c` of `path` and the value it could not read.
    pub fn unreadable(&self, path: &Path, record: &csv::StringRecord, c: usize) -> Error {
        Error::bad_input(
            path,
            self.names[c].clone(),
            format!("unreadable value `{}`", record.get(c).unwrap_or("")),
        )
    }

    /// Column `c` as an unsigned integer.
    pub fn integer(&self, path: &Path, record: &csv::StringRecord, c: usize) -> Result<u32> {
        let field = record.get(c).unwrap_or("");
        field.parse().map_err(|_| self.unreadable(path, record, c))
    }

    /// The episode in `record`, a row of the file `path`.
    pub fn row(&self, path: &Path, record: &csv::StringRecord) -> Result<Row> {
        let field = |c: usize| record.get(c).unwrap_or("");
        let number = |c: usize| {
            field(c)
                .parse::<f32>()
                .map_err(|_| self.unreadable(path, record, c))
        };
        let numbers = |columns: &[usize]| columns.iter().map(|&c| number(c)).collect::<Result<_>>();
        Ok(Row {
            condition: self.condition.map(|c| field(c).to_string()),
            trial: self.integer(path, record, self.trial)?,
            record: EpisodeRecord {
                episode: self.integer(path, record, self.episode)?,
                steps: self.integer(path, record, self.steps)?,
                outcome: Outcome::named(field(self.outcome))
                    .ok_or_else(|| self.unreadable(path, record, self.outcome))?,
                returns: numbers(&self.returns)?,
                distances: numbers(&self.distances)?,
                final_bodies: self
                    .bodies
                    .iter()
                    .map(|&(x, y)| {
                        Ok(Body {
                            x: number(x)?,
                            y: number(y)?,
                            ..Body::default()
                        })
                    })
                    .collect::<Result<_>>()?,
            },
        })
    }
}

/// Reads back an `episodes.csv` that [`write`] wrote for `task`: every row, in file order.
pub fn read(path: &Path, task: &Task) -> Result<Vec<Row>> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| csv_error(path, e))?;
    let names: Vec<String> = reader
        .headers()
        .map_err(|e| csv_error(path, e))?
        .iter()
        .map(String::from)
        .collect();
    let with_condition = names.first().is_some_and(|n| n == "condition");
    let columns = Columns::locate(path, &names, task, with_condition)?;
    reader
        .records()
        .map(|record| columns.row(path, &record.map_err(|e| csv_error(path, e))?))
        .collect()
}

/// A CSV writer's error as the I/O error it carries, so a full disk reads as one (and gets its
/// hint); any other kind (never met when writing strings) wrapped as it is.
pub fn csv_io(e: csv::Error) -> std::io::Error {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => io,
        other => std::io::Error::other(format!("{other:?}")),
    }
}

fn csv_error(path: &Path, e: csv::Error) -> Error {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => Error::io(path, io),
        other => Error::bad_input(path, "(row)", format!("{other:?}")),
    }
}
