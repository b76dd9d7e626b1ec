//! The key space of tasks, experiments and sweeps, in two halves.
//!
//! The registry: which keys each document has, which of them `--set` and a sweep's grid reach,
//! and which a sweep sets itself ([`Region`], read through [`FileKind::regions`]).
//!
//! Provenance: a document's table with every value set over its file's recorded with where it
//! came from ([`Layered`]; cargo's `Value<T>` with its `Definition`), so that an error in a key
//! names the `--set`, flag or grid entry that set it, the one that won where several did.

use std::fmt;
use std::path::{Path, PathBuf};

use super::{FileKind, set_key};
use crate::error::{Error, KeyError, Result};

/// A dotted key as its parts: `learners.evader.inputs.0.mfs`. A list item is named by its index,
/// and serde's spelling of one (`inputs[0]`) reads as the same key.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct KeyPath(Vec<String>);

impl KeyPath {
    /// The parts of `dotted`; empty: the whole document. An empty part is kept, for the
    /// table it is set in to refuse.
    pub fn parse(dotted: &str) -> Self {
        if dotted.is_empty() {
            return Self::default();
        }
        let spelled = dotted.replace('[', ".").replace(']', "");
        Self(spelled.split('.').map(str::to_string).collect())
    }

    /// `self.key`, or `key` itself where `self` is the whole document.
    pub fn join(&self, key: &KeyPath) -> Self {
        Self(self.0.iter().chain(&key.0).cloned().collect())
    }

    /// Whether `prefix` is this key or a table holding it.
    pub fn starts_with(&self, prefix: &KeyPath) -> bool {
        self.0.starts_with(&prefix.0)
    }

    /// Whether one key holds the other (or they are the same): setting either replaces a part
    /// of the other's value.
    pub fn overlaps(&self, other: &KeyPath) -> bool {
        self.starts_with(other) || other.starts_with(self)
    }

    fn strip_prefix(&self, prefix: &KeyPath) -> Option<Self> {
        self.0
            .strip_prefix(prefix.0.as_slice())
            .map(|rest| Self(rest.to_vec()))
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0.join("."))
    }
}

/// Where a value of a task, experiment or sweep came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Definition {
    /// Nothing set it: the default of the key.
    Default,
    /// A key of a task, experiment or sweep file.
    File {
        /// The file.
        path: PathBuf,
        /// The key in the file's own terms (a task's, not `target.` of an experiment's).
        key: KeyPath,
    },
    /// A command-line flag and its value: `--trials 64`.
    Flag {
        /// The flag, `--trials`.
        flag: &'static str,
        /// Its value as the command line gave it.
        value: String,
    },
    /// A `--set` as typed.
    Set {
        /// `KEY=VALUE`.
        text: String,
        /// Which `--set` of its command line it is, from 1.
        position: usize,
    },
    /// A sweep grid's value at one point.
    Grid {
        /// The sweep file.
        file: PathBuf,
        /// The `[grid]` key.
        key: String,
        /// The point's value of it.
        value: toml::Value,
    },
}

impl fmt::Display for Definition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Default => f.write_str("the default"),
            Self::File { path, key } => write!(f, "{}'s {key}", path.display()),
            Self::Flag { flag, value } => write!(f, "{flag} {value}"),
            Self::Set { text, .. } => write!(f, "--set {}", crate::text::echo(text)),
            Self::Grid { file, key, value } => {
                write!(f, "{}'s grid.\"{key}\" = {value}", file.display())
            }
        }
    }
}

impl Definition {
    /// An error about `key` (in the document's terms) as the command-line argument's that set
    /// it, named as typed; `None` where a file or the default set it (its own error says so).
    fn as_argument(&self, key: &KeyPath, message: &str) -> Option<Error> {
        let (argument, typed) = match self {
            Self::Flag { .. } => (self.to_string(), Vec::new()),
            Self::Set { text, .. } => {
                let (set, value) = text.split_once('=').unwrap_or((text, ""));
                (self.to_string(), vec![set, value])
            }
            Self::Default | Self::File { .. } | Self::Grid { .. } => return None,
        };
        Some(Error::BadArgument {
            argument,
            message: crate::text::echo_within(&format!("{key}: {message}"), &typed),
        })
    }

    /// `error` of a value this definition gave, before it reached a document of `file`: the
    /// command-line argument's, the grid entry's, or the file's.
    pub fn blame(&self, error: KeyError, file: &Path) -> Error {
        let key = KeyPath::parse(&error.key);
        if let Some(blamed) = self.as_argument(&key, &error.message) {
            return blamed;
        }
        match self {
            Self::Grid { file, key, .. } => {
                Error::bad_input(file, format!("grid.\"{key}\""), error.message)
            }
            _ => error.in_file(file),
        }
    }
}

/// A value with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Value<T> {
    /// The value.
    pub val: T,
    /// Where it came from.
    pub definition: Definition,
}

impl Value<toml::Value> {
    /// A flag's value: `--trials 64` sets 64.
    pub fn flag(flag: &'static str, value: i64) -> Self {
        Self {
            val: toml::Value::Integer(value),
            definition: Definition::Flag {
                flag,
                value: value.to_string(),
            },
        }
    }
}

/// What a command line sets over a document: the keys its flags set in every task of it
/// (`--trials` sets `run.trials` of both an experiment's tasks), then its `--set`s, in the
/// order given (a later one wins).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Task keys (`run.trials`) set in every task of the document.
    pub every_task: Vec<(KeyPath, Value<toml::Value>)>,
    /// Keys of the document.
    pub set: Vec<(KeyPath, Value<toml::Value>)>,
}

impl Overrides {
    /// Sets every override in `document`, a file of kind `kind`; a `--set` of a key no region of
    /// the kind holds is refused, saying which keys it takes.
    pub fn apply(&self, kind: FileKind, document: &mut Layered) -> Result<()> {
        for (key, value) in &self.every_task {
            for region in kind.task_regions() {
                document.set(&region.path().join(key), value.clone())?;
            }
        }
        for (key, value) in &self.set {
            if kind.region_of(key).is_none() {
                let refusal = KeyError::new(key.to_string(), kind.set_advice());
                return Err(value.definition.blame(refusal, document.origins.file()));
            }
            document.set(key, value.clone())?;
        }
        Ok(())
    }

    /// A sweep's overrides parted: (the `--set`s of the sweep file's own tables, the rest, which
    /// go to its base).
    pub fn split_sweep(&self) -> (Vec<(KeyPath, Value<toml::Value>)>, Overrides) {
        let (own, base) = self
            .set
            .iter()
            .cloned()
            .partition(|(key, _)| FileKind::Sweep.region_of(key).is_some());
        (
            own,
            Overrides {
                every_task: self.every_task.clone(),
                set: base,
            },
        )
    }
}

/// A sweep sets these keys of every task of its base itself.
#[derive(Debug)]
pub struct Reserved {
    /// The task key.
    pub key: &'static str,
    /// Why the sweep sets it, for the refusal of a grid key of it.
    pub why: &'static str,
}

/// The trials per point, `sweep.trials`.
pub const TRIALS: Reserved = Reserved {
    key: "run.trials",
    why: "trials per point: sweep.trials",
};
const SEED: Reserved = Reserved {
    key: "run.seed",
    why: "one seed gives every point common random numbers",
};
const EPISODES: Reserved = Reserved {
    key: "run.episodes",
    why: "one length gives every point the same metric windows",
};

/// What a region of a document holds.
#[derive(Debug)]
pub enum Holds {
    /// A task: every key of a task file, less `reserved` in a sweep.
    Task {
        /// What a sweep sets itself.
        reserved: &'static [Reserved],
    },
    /// A table of the document's own.
    Table,
    /// One key.
    Key,
}

/// A part of a document that `--set` reaches, and a sweep's grid where `grid`.
#[derive(Debug)]
pub struct Region {
    /// Its key in the document (`source`, `metrics`, `experiment.target_seed`); empty: the
    /// whole document.
    pub key: &'static str,
    /// What it holds.
    pub holds: Holds,
    /// Whether a sweep's grid reaches it.
    pub grid: bool,
}

impl Region {
    /// Its key as a path.
    pub fn path(&self) -> KeyPath {
        KeyPath::parse(self.key)
    }

    /// Whether `key` lies in this region: under it, or for one key that key.
    fn holds(&self, key: &KeyPath) -> bool {
        let path = self.path();
        match self.holds {
            Holds::Key => *key == path,
            // The whole document holds every key; a table those in it, not itself.
            Holds::Task { .. } | Holds::Table => {
                key.starts_with(&path) && (path.0.is_empty() || *key != path)
            }
        }
    }
}

const TASK: [Region; 1] = [Region {
    key: "",
    holds: Holds::Task {
        reserved: &[TRIALS, EPISODES, SEED],
    },
    grid: true,
}];

/// An experiment's tasks are inlined as `source` and `target`; `[experiment]`'s task paths are
/// read before any override, its seed rule is settable.
const EXPERIMENT: [Region; 7] = [
    Region {
        key: "source",
        holds: Holds::Task {
            reserved: &[TRIALS, SEED],
        },
        grid: true,
    },
    Region {
        key: "target",
        holds: Holds::Task {
            reserved: &[TRIALS, SEED, EPISODES],
        },
        grid: true,
    },
    Region {
        key: "transfer",
        holds: Holds::Table,
        grid: true,
    },
    Region {
        key: "metrics",
        holds: Holds::Table,
        grid: false,
    },
    Region {
        key: "plots",
        holds: Holds::Table,
        grid: false,
    },
    Region {
        key: "controls",
        holds: Holds::Table,
        grid: false,
    },
    Region {
        key: "experiment.target_seed",
        holds: Holds::Key,
        grid: false,
    },
];

/// A sweep file's own tables; any other `--set` of a sweep goes to its base.
const SWEEP: [Region; 4] = [
    Region {
        key: "sweep",
        holds: Holds::Table,
        grid: false,
    },
    Region {
        key: "grid",
        holds: Holds::Table,
        grid: false,
    },
    Region {
        key: "metrics",
        holds: Holds::Table,
        grid: false,
    },
    Region {
        key: "best",
        holds: Holds::Table,
        grid: false,
    },
];

impl FileKind {
    /// The regions of a file of this kind that `--set` reaches (for a sweep, its own tables).
    pub fn regions(self) -> &'static [Region] {
        match self {
            Self::Task => &TASK,
            Self::Experiment => &EXPERIMENT,
            Self::Sweep => &SWEEP,
        }
    }

    /// The region that holds `key`; `None`: `--set` does not reach it.
    pub fn region_of(self, key: &KeyPath) -> Option<&'static Region> {
        self.regions().iter().find(|r| r.holds(key))
    }

    /// The tasks of a file of this kind: a task's one, an experiment's two.
    pub fn task_regions(self) -> impl Iterator<Item = &'static Region> {
        self.regions()
            .iter()
            .filter(|r| matches!(r.holds, Holds::Task { .. }))
    }

    /// The keys a sweep over a file of this kind sets itself, each under its task.
    fn reserved(self) -> impl Iterator<Item = (KeyPath, &'static Reserved)> {
        self.task_regions().flat_map(|region| {
            let Holds::Task { reserved } = region.holds else {
                unreachable!("a task region")
            };
            reserved
                .iter()
                .map(move |r| (region.path().join(&KeyPath::parse(r.key)), r))
        })
    }

    /// What a `--set` of this kind of file takes, for the refusal of one that names none of it
    /// (only an experiment's regions leave keys out: a task's is the whole file, and a sweep's
    /// other keys go to its base).
    fn set_advice(self) -> String {
        let tasks: Vec<String> = self
            .task_regions()
            .map(|r| format!("`{}.`", r.key))
            .collect();
        let tables: Vec<String> = self
            .regions()
            .iter()
            .filter(|r| matches!(r.holds, Holds::Table))
            .map(|r| format!("`{}.`", r.key))
            .collect();
        let keys: Vec<&str> = self
            .regions()
            .iter()
            .filter(|r| matches!(r.holds, Holds::Key))
            .map(|r| r.key)
            .collect();
        format!(
            "with an experiment a --set key starts with {} (one task, e.g. target.game.penalty; \
             give both to set both), names a table of the experiment file: {}, or is {}",
            tasks.join(" or "),
            tables.join(", "),
            keys.join(", ")
        )
    }

    /// Refuses a grid key of a sweep over a file of this kind: one outside the regions a grid
    /// reaches, or one the sweep sets itself.
    pub fn check_grid_key(self, key: &str) -> Result<(), String> {
        let path = KeyPath::parse(key);
        if !self.region_of(&path).is_some_and(|r| r.grid) {
            let reached: Vec<String> = self
                .regions()
                .iter()
                .filter(|r| r.grid)
                .map(|r| format!("`{}.`", r.key))
                .collect();
            return Err(format!(
                "with an experiment base a key starts with one of {}, e.g. \"target.game.penalty\" \
                 or \"transfer.ties\"",
                reached.join(", ")
            ));
        }
        if self.reserved().any(|(reserved, _)| reserved == path) {
            let keys: Vec<String> = self.reserved().map(|(k, _)| k.to_string()).collect();
            let mut why: Vec<&str> = Vec::new();
            for (_, reserved) in self.reserved() {
                if !why.contains(&reserved.why) {
                    why.push(reserved.why);
                }
            }
            return Err(format!(
                "cannot be swept: the sweep sets {} itself ({})",
                keys.join(", "),
                why.join("; ")
            ));
        }
        Ok(())
    }
}

/// Where the values of one document's table came from: its file, tables inlined from other
/// files, and every value set over theirs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Origins {
    file: PathBuf,
    /// Tables read from other files, under their keys: an experiment's `source` and `target`.
    inlined: Vec<(KeyPath, PathBuf)>,
    /// Every value set over the files', in the order set: a later one wins.
    overrides: Vec<(KeyPath, Definition)>,
}

impl Origins {
    /// A document all of whose values are its file's.
    pub fn of(file: &Path) -> Self {
        Self {
            file: file.to_path_buf(),
            ..Self::default()
        }
    }

    /// The document's file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The override that set `key` or a table holding it (or, where the error is about a table,
    /// a key in it), the latest where several did, with its index.
    fn override_of(&self, key: &KeyPath) -> Option<(usize, &Definition)> {
        self.overrides
            .iter()
            .enumerate()
            .rev()
            .find(|(_, (set, _))| set.overlaps(key))
            .map(|(i, (_, definition))| (i, definition))
    }

    /// The latest override that set `key`, a table holding it or a key in it.
    pub fn overriding(&self, key: &KeyPath) -> Option<&Definition> {
        self.override_of(key).map(|(_, d)| d)
    }

    /// The override of the key an error names, `within` the part of the document the error's
    /// keys are relative to (`target` for an experiment's target task; empty: the document).
    pub fn origin_of_error(&self, within: &str, error: &Error) -> Option<&Definition> {
        let Error::BadInput { key, .. } = error else {
            return None;
        };
        self.overriding(&KeyPath::parse(within).join(&KeyPath::parse(key)))
    }

    /// `error` as the flag's or `--set`'s that set the key it names (see
    /// [`Origins::origin_of_error`]), saying which earlier ones it won over; any other error is
    /// returned as it is.
    pub fn blame(&self, within: &str, error: Error) -> Error {
        let Error::BadInput { key, message, .. } = &error else {
            return error;
        };
        let key = KeyPath::parse(within).join(&KeyPath::parse(key));
        let Some((i, definition)) = self.override_of(&key) else {
            return error;
        };
        let set_key = &self.overrides[i].0;
        let overridden: Vec<String> = self.overrides[..i]
            .iter()
            .filter(|(k, _)| k == set_key)
            .map(|(_, d)| d.to_string())
            .collect();
        let message = match (definition, overridden.is_empty()) {
            (Definition::Set { position, .. }, false) => format!(
                "{message} (this is --set number {position}, which wins over {})",
                overridden.join(" and ")
            ),
            _ => message.clone(),
        };
        definition.as_argument(&key, &message).unwrap_or(error)
    }

    /// Where the value of `key` came from, given whether the table holds it.
    fn definition(&self, key: &KeyPath, present: bool) -> Definition {
        // Only a value set at the key or above it is the key's; one below is a part of it.
        let above = self
            .overrides
            .iter()
            .rev()
            .find(|(set, _)| key.starts_with(set));
        if let Some((_, definition)) = above {
            return definition.clone();
        }
        if !present {
            return Definition::Default;
        }
        let inlined = self
            .inlined
            .iter()
            .find_map(|(under, file)| Some((key.strip_prefix(under)?, file)));
        match inlined {
            Some((key, path)) => Definition::File {
                path: path.clone(),
                key,
            },
            None => Definition::File {
                path: self.file.clone(),
                key: key.clone(),
            },
        }
    }
}

/// A document's table with where each of its values came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Layered {
    table: toml::Table,
    origins: Origins,
}

impl Layered {
    /// The table of `file` as written.
    pub fn new(file: &Path, table: toml::Table) -> Self {
        Self {
            table,
            origins: Origins::of(file),
        }
    }

    /// Puts another file's table under `key` (an experiment's task under `source`).
    pub fn inline(&mut self, key: &str, file: &Path, table: toml::Table) {
        self.table.insert(key.into(), toml::Value::Table(table));
        self.origins
            .inlined
            .push((KeyPath::parse(key), file.to_path_buf()));
    }

    /// Sets `key` to `value` and records where it came from; a key that cannot be set is that
    /// definition's error.
    pub fn set(&mut self, key: &KeyPath, value: Value<toml::Value>) -> Result<()> {
        set_key(&mut self.table, &key.to_string(), value.val)
            .map_err(|e| value.definition.blame(e, &self.origins.file))?;
        self.origins.overrides.push((key.clone(), value.definition));
        Ok(())
    }

    /// Where the value of `key` came from.
    pub fn definition(&self, key: &str) -> Definition {
        let key = KeyPath::parse(key);
        let present = lookup(&self.table, &key).is_some();
        self.origins.definition(&key, present)
    }

    /// The table, every override set.
    pub fn table(&self) -> &toml::Table {
        &self.table
    }

    /// Where its values came from.
    pub fn origins(&self) -> &Origins {
        &self.origins
    }

    /// The table of `key` (an inlined task), taken out of the document; `None` if it holds none.
    pub fn take_table(&mut self, key: &str) -> Option<toml::Table> {
        match self.table.remove(key) {
            Some(toml::Value::Table(t)) => Some(t),
            _ => None,
        }
    }

    /// See [`Origins::blame`].
    pub fn blame(&self, within: &str, error: Error) -> Error {
        self.origins.blame(within, error)
    }
}

/// The value at `key` in `table`, through tables and list items.
fn lookup<'a>(table: &'a toml::Table, key: &KeyPath) -> Option<&'a toml::Value> {
    let (first, rest) = key.0.split_first()?;
    rest.iter()
        .try_fold(table.get(first)?, |value, part| match value {
            toml::Value::Table(t) => t.get(part),
            toml::Value::Array(items) => items.get(part.parse::<usize>().ok()?),
            _ => None,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str, position: usize) -> (KeyPath, Value<toml::Value>) {
        let (key, val) = crate::config::parse_assignment(text).unwrap();
        let definition = Definition::Set {
            text: text.into(),
            position,
        };
        (KeyPath::parse(&key), Value { val, definition })
    }

    fn task() -> Layered {
        let file = Path::new("task.toml");
        let table = "[run]\ntrials = 3\n[game]\npenalty = 0.2\n"
            .parse::<toml::Table>()
            .unwrap();
        Layered::new(file, table)
    }

    #[test]
    fn serde_and_set_spell_the_same_key() {
        let serde = KeyPath::parse("learners.evader.inputs[0].mfs");
        assert_eq!(serde, KeyPath::parse("learners.evader.inputs.0.mfs"));
        assert_eq!(serde.to_string(), "learners.evader.inputs.0.mfs");
        assert!(KeyPath::parse("learners.evader").overlaps(&serde));
        assert!(!KeyPath::parse("learners.evade").overlaps(&serde));
    }

    #[test]
    fn every_value_says_where_it_came_from_and_the_last_override_wins() {
        let mut doc = task();
        let overrides = Overrides {
            every_task: vec![(KeyPath::parse("run.trials"), Value::flag("--trials", 5))],
            set: vec![set("game.penalty=0.1", 1), set("game.penalty=0.4", 2)],
        };
        overrides.apply(FileKind::Task, &mut doc).unwrap();
        assert_eq!(doc.table()["game"]["penalty"].as_float(), Some(0.4));
        assert_eq!(
            doc.definition("game.penalty"),
            Definition::Set {
                text: "game.penalty=0.4".into(),
                position: 2
            }
        );
        assert_eq!(doc.definition("run.trials").to_string(), "--trials 5");
        assert_eq!(doc.definition("game").to_string(), "task.toml's game");
        assert_eq!(doc.definition("run.seed"), Definition::Default);
    }

    #[test]
    fn a_key_with_an_empty_part_is_refused_as_typed() {
        for text in ["game..penalty=1", "=1"] {
            let overrides = Overrides {
                every_task: Vec::new(),
                set: vec![set(text, 1)],
            };
            let error = overrides.apply(FileKind::Task, &mut task()).unwrap_err();
            assert_eq!(
                error.to_string(),
                format!(
                    "--set {text}: {}: a key has no empty parts",
                    text.split_once('=').unwrap().0
                )
            );
        }
    }

    #[test]
    fn an_inlined_tasks_value_is_its_task_files() {
        let mut doc = Layered::new(Path::new("exp.toml"), toml::Table::new());
        doc.inline("target", Path::new("t.toml"), task().table().clone());
        assert_eq!(
            doc.definition("target.game.penalty"),
            Definition::File {
                path: "t.toml".into(),
                key: KeyPath::parse("game.penalty")
            }
        );
    }

    #[test]
    fn an_error_names_the_override_that_won_within_its_task() {
        let mut doc = Layered::new(Path::new("exp.toml"), toml::Table::new());
        doc.inline("source", Path::new("s.toml"), task().table().clone());
        doc.inline("target", Path::new("t.toml"), task().table().clone());
        let overrides = Overrides {
            every_task: Vec::new(),
            set: vec![
                set("source.game.penalty=-1", 1),
                set("target.game.penalty=-2", 2),
                set("target.game.penalty=-3", 3),
            ],
        };
        overrides.apply(FileKind::Experiment, &mut doc).unwrap();
        let error = Error::bad_input(Path::new("t.toml"), "game.penalty", "must be ≥ 0");
        assert_eq!(
            doc.blame("target", error).to_string(),
            "--set target.game.penalty=-3: target.game.penalty: must be ≥ 0 (this is --set \
             number 3, which wins over --set target.game.penalty=-2)"
        );
        let unknown = Error::bad_input(Path::new("s.toml"), "game", "unknown field");
        assert_eq!(
            doc.blame("source", unknown).to_string(),
            "--set source.game.penalty=-1: source.game: unknown field"
        );
        // A key no override reached keeps its file's error.
        let file = Error::bad_input(Path::new("t.toml"), "run.trials", "must be at least 1");
        assert_eq!(
            doc.blame("target", file).to_string(),
            "t.toml: run.trials: must be at least 1"
        );
    }

    #[test]
    fn the_registry_says_what_set_and_grid_reach() {
        let region = |kind: FileKind, key: &str| kind.region_of(&KeyPath::parse(key));
        assert!(region(FileKind::Experiment, "target.game.penalty").is_some());
        assert!(region(FileKind::Experiment, "experiment.target_seed").is_some());
        assert!(region(FileKind::Experiment, "experiment.source").is_none());
        assert!(region(FileKind::Experiment, "game.penalty").is_none());
        assert!(region(FileKind::Sweep, "metrics.window").is_some());
        assert!(region(FileKind::Sweep, "game.penalty").is_none());
        assert_eq!(
            FileKind::Experiment.check_grid_key("metrics.window"),
            Err(
                "with an experiment base a key starts with one of `source.`, `target.`, \
                 `transfer.`, e.g. \"target.game.penalty\" or \"transfer.ties\""
                    .into()
            )
        );
        assert_eq!(
            FileKind::Experiment.check_grid_key("source.run.episodes"),
            Ok(())
        );
        assert_eq!(
            FileKind::Experiment.check_grid_key("target.run.episodes"),
            Err(
                "cannot be swept: the sweep sets source.run.trials, source.run.seed, \
                 target.run.trials, target.run.seed, target.run.episodes itself (trials per \
                 point: sweep.trials; one seed gives every point common random numbers; one \
                 length gives every point the same metric windows)"
                    .into()
            )
        );
        assert!(FileKind::Task.check_grid_key("run.seed").is_err());
        assert_eq!(FileKind::Task.check_grid_key("game.penalty"), Ok(()));
    }
}
