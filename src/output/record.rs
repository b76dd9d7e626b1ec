//! The record of an output directory, `status.json`: which command writes it, for what
//! configuration, in what state it is, and which of its entries facl wrote; and the lock,
//! `.facl.lock`, held by the one command writing there.
//!
//! Invariants:
//! - the record is the first file a command writes in a directory, and an entry's name is in
//!   the record before the entry is created, so whatever facl writes there is listed;
//! - `--force` removes only listed entries, and a directory without a record is never emptied;
//! - at most one process holds a directory's lock; a record saying `running` whose lock nobody
//!   holds was left by a process that died (SIGKILL, power loss), and is read as interrupted;
//! - `--resume` goes on only with the command and configuration that wrote the directory.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::{CHECKPOINT_DIR, is_temporary, write_atomic};
use crate::error::{Error, Result};
use crate::text::grouped;

/// The record's file name.
pub const STATUS: &str = "status.json";
/// The lock's file name: kept once made (removing it would let two processes lock two files).
pub const LOCK: &str = ".facl.lock";
const FORMAT: &str = "facl-status/2";

/// The command that writes a directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Command {
    Run,
    Experiment,
    Sweep,
    Merge,
}

impl std::fmt::Display for Command {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let name = match self {
            Self::Run => "run",
            Self::Experiment => "experiment",
            Self::Sweep => "sweep",
            Self::Merge => "merge",
        };
        write!(f, "`facl {name}`")
    }
}

/// Where the command writing a directory is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// Writing now (or killed: see [`Record::state_now`]).
    Running,
    /// Stopped by a signal after saving its work (`signal`).
    Interrupted,
    /// Stopped by an error (`error`); what it saved before is kept.
    Failed,
    /// Every file is written.
    Complete,
}

/// `status.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    pub format: String,
    pub command: Command,
    /// What the command was asked to produce (its configuration after every override): a
    /// resume with any other is refused, naming the first key that differs.
    pub identity: serde_json::Value,
    pub state: State,
    /// The signal that interrupted it (`SIGTERM`, `SIGINT`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<String>,
    /// The error that stopped it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The process writing it, while it runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
    /// When the last command writing it started, UTC (RFC 3339).
    pub started: String,
    /// When the record was last written, UTC (RFC 3339).
    pub updated: String,
    /// The command line of the last command that wrote it.
    pub argv: Vec<String>,
    /// Episodes of work saved so far (in checkpoints or finished chunks), by stage.
    pub saved_episodes: BTreeMap<String, u64>,
    /// Episodes the whole command trains.
    pub total_episodes: u64,
    /// The entries of the directory facl writes (created, or about to be).
    pub entries: BTreeSet<String>,
}

/// What a directory holds, as a command about to write there finds it.
enum Found {
    /// Nothing (or only a lock).
    Empty,
    /// Files, but no record of facl's: never emptied, never resumed.
    Foreign(String),
    Record(Box<Record>),
}

impl Record {
    /// The record in `dir`, if it has one.
    pub fn load(dir: &Path) -> Result<Self> {
        match found(dir)? {
            Found::Record(record) => Ok(*record),
            Found::Empty | Found::Foreign(_) => {
                Err(Error::bad_input(dir, STATUS, "holds no record of facl's"))
            }
        }
    }

    /// The state, reading a `running` record whose lock nobody holds as the interrupted work of
    /// a process that died.
    fn state_now(&self, locked_by_other: bool) -> State {
        match self.state {
            State::Running if !locked_by_other => State::Interrupted,
            state => state,
        }
    }

    fn saved(&self) -> u64 {
        self.saved_episodes.values().sum()
    }

    /// "a completed `facl run`", "an interrupted `facl sweep` (stopped by SIGTERM; 1,200 of
    /// 4,000 episodes saved)".
    fn describe(&self, state: State) -> String {
        let saved = format!(
            "{} of {} episodes saved",
            grouped(self.saved()),
            grouped(self.total_episodes)
        );
        match state {
            State::Complete => format!("a completed {}", self.command),
            State::Running => format!("a running {}", self.command),
            State::Interrupted => {
                let how = match &self.signal {
                    Some(signal) => format!("stopped by {signal}"),
                    None if self.state == State::Running => {
                        "killed while running, by SIGKILL or a crash".to_string()
                    }
                    None => "stopped".to_string(),
                };
                format!("an interrupted {} ({how}; {saved})", self.command)
            }
            State::Failed => format!(
                "a failed {} ({}; {saved})",
                self.command,
                self.error.as_deref().unwrap_or("an error")
            ),
        }
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&dir.join(STATUS), |out| out.write_all(&json))
    }

    /// This process's record of `command` writing `identity`.
    fn new(command: Command, identity: serde_json::Value, total_episodes: u64) -> Self {
        Self {
            format: FORMAT.into(),
            command,
            identity,
            state: State::Running,
            signal: None,
            error: None,
            pid: None,
            host: None,
            started: String::new(),
            updated: String::new(),
            argv: Vec::new(),
            saved_episodes: BTreeMap::new(),
            total_episodes,
            entries: BTreeSet::from([STATUS.to_string(), LOCK.to_string()]),
        }
        .running()
    }

    /// Marked as running in this process.
    fn running(mut self) -> Self {
        self.state = State::Running;
        self.signal = None;
        self.error = None;
        self.pid = Some(std::process::id());
        self.host = hostname();
        self.argv = std::env::args().collect();
        self = self.stamped();
        self.started = self.updated.clone();
        self
    }

    fn stamped(mut self) -> Self {
        self.updated = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
        self
    }
}

/// What `dir` holds; a `status.json` that is not a record of this facl's is foreign.
fn found(dir: &Path) -> Result<Found> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Found::Empty),
        Err(e) => return Err(unwritable(dir, e)),
    };
    let mut any = false;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        any |= entry.file_name() != LOCK;
    }
    if !any {
        return Ok(Found::Empty);
    }
    let path = dir.join(STATUS);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(_) => return Ok(Found::Foreign(format!("it holds no {STATUS}"))),
    };
    match serde_json::from_str::<Record>(&text) {
        Ok(record) if record.format == FORMAT => Ok(Found::Record(Box::new(record))),
        Ok(record) => Ok(Found::Foreign(format!(
            "its {STATUS} is of format `{}`, not `{FORMAT}`",
            record.format
        ))),
        Err(_) => Ok(Found::Foreign(format!(
            "its {STATUS} is not a record of this version of facl (an earlier version's, or \
             another program's)"
        ))),
    }
}

fn hostname() -> Option<String> {
    #[cfg(unix)]
    {
        let mut name = [0u8; 256];
        // SAFETY: gethostname writes at most `len` bytes into the buffer.
        if unsafe { libc::gethostname(name.as_mut_ptr().cast(), name.len()) } != 0 {
            return None;
        }
        let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
        Some(String::from_utf8_lossy(&name[..end]).into_owned())
    }
    // Windows names the machine in the environment of every process.
    #[cfg(not(unix))]
    std::env::var("COMPUTERNAME").ok()
}

/// The first place two JSON values differ: its key path (`run.episodes`, `jobs.1`) and both
/// values.
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    pub path: String,
    pub there: String,
    pub here: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        // A value of a whole table or list is long: its path says enough.
        let short = |v: &str| v.len() <= 60;
        if short(&self.there) && short(&self.here) {
            write!(f, "{}: {} there, {} here", self.path, self.there, self.here)
        } else {
            write!(f, "{} differs", self.path)
        }
    }
}

/// Where `there` and `here` first differ (keys in sorted order), or `None` where they are equal.
pub fn first_difference(there: &serde_json::Value, here: &serde_json::Value) -> Option<Difference> {
    use serde_json::Value;
    fn walk(a: &Value, b: &Value, path: &mut Vec<String>) -> Option<Difference> {
        let at = |path: &[String], a: Option<&Value>, b: Option<&Value>| {
            let show = |v: Option<&Value>| v.map_or("(absent)".into(), Value::to_string);
            Some(Difference {
                path: if path.is_empty() {
                    "(the whole configuration)".into()
                } else {
                    path.join(".")
                },
                there: show(a),
                here: show(b),
            })
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys: BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                keys.into_iter().find_map(|key| {
                    path.push(key.clone());
                    let found = match (x.get(key), y.get(key)) {
                        (Some(p), Some(q)) => walk(p, q, path),
                        (p, q) => at(path, p, q),
                    };
                    path.pop();
                    found
                })
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                x.iter().zip(y).enumerate().find_map(|(i, (p, q))| {
                    path.push(i.to_string());
                    let found = walk(p, q, path);
                    path.pop();
                    found
                })
            }
            _ if a == b => None,
            _ => at(path, Some(a), Some(b)),
        }
    }
    walk(there, here, &mut Vec::new())
}

/// How a command starts in its output directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new start; a directory holding anything is refused unless `force`, which removes what
    /// facl's record lists there (and only that).
    Fresh { force: bool },
    /// Go on with the work the directory holds, which must be this command's, of this
    /// configuration; a missing or empty directory starts fresh.
    Resume,
}

/// What a command will write into its directory.
pub struct Request<'a> {
    pub command: Command,
    pub identity: serde_json::Value,
    pub total_episodes: u64,
    pub start: Start,
    /// Entries to list before any is created: those the command's lower layers write without
    /// asking for a name (`checkpoint`, `chunks`).
    pub entries: &'a [&'a str],
    /// A resume goes on even where the record says complete: the command found work missing
    /// (a sweep chunk file set aside or removed since).
    pub work_missing: bool,
}

/// How a directory was opened.
pub enum Opened {
    /// Ready for the command's files; `resumed` when it goes on from earlier work.
    Ready { dir: Box<OutDir>, resumed: bool },
    /// A resume found the same command's completed work: nothing to do.
    Complete,
}

/// An output directory held by this process: its lock, and its record kept up to date.
pub struct OutDir {
    path: PathBuf,
    record: Mutex<Record>,
    /// Held for the directory's lock; released when dropped (also by the process's death).
    _lock: File,
}

impl OutDir {
    /// Opens `dir` for `request`: locks it, checks what it holds against the request, and
    /// writes the record, before any other file.
    pub fn open(dir: &Path, request: Request) -> Result<Opened> {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::bad_input(
                dir,
                "--out",
                "exists and is not a directory",
            ));
        }
        // Refused without touching the directory: it is not facl's.
        if let Found::Foreign(why) = found(dir)? {
            let (flag, advice) = match request.start {
                Start::Fresh { force: true } => (
                    "--force",
                    "--force only removes what facl's record lists, so it empties no directory \
                     facl did not write: choose another --out or empty it yourself",
                ),
                Start::Fresh { force: false } => {
                    ("--out", "choose another --out, or empty it yourself")
                }
                Start::Resume => (
                    "--resume",
                    "so there is no work of facl's to go on with: choose another --out",
                ),
            };
            return Err(Error::bad_input(
                dir,
                flag,
                format!("directory is not empty and {why}; {advice}"),
            ));
        }
        std::fs::create_dir_all(dir).map_err(|e| unwritable(dir, e))?;
        let lock = lock(dir).map_err(|e| match e {
            Error::Io { source, .. } => unwritable(dir, source),
            other => other,
        })?;
        // Read again under the lock: another command may have written it meanwhile.
        let theirs = match found(dir)? {
            Found::Foreign(why) => {
                return Err(Error::bad_input(
                    dir,
                    "--out",
                    format!("directory is not empty and {why}; choose another --out"),
                ));
            }
            Found::Empty => None,
            Found::Record(theirs) => Some(theirs),
        };
        let Some(lock) = lock else {
            return Err(busy(dir, theirs.as_deref()));
        };
        let mine = Record::new(request.command, request.identity, request.total_episodes);
        let (record, resumed) = match theirs {
            None => (mine, false),
            Some(theirs) => {
                match check(dir, &theirs, &mine, request.start, request.work_missing)? {
                    Decision::Remove => {
                        remove_entries(dir, &theirs)?;
                        (mine, false)
                    }
                    Decision::GoOn => (
                        Record {
                            saved_episodes: theirs.saved_episodes,
                            entries: theirs.entries,
                            ..mine
                        },
                        true,
                    ),
                    Decision::Complete => {
                        // Killed after it was marked complete, before its checkpoints went.
                        remove_checkpoints(dir)?;
                        return Ok(Opened::Complete);
                    }
                }
            }
        };
        let mut record = record;
        record
            .entries
            .extend(request.entries.iter().map(|e| e.to_string()));
        let out = Self {
            path: dir.to_path_buf(),
            record: Mutex::new(record),
            _lock: lock,
        };
        if resumed {
            remove_temporaries(dir)?;
        }
        out.save()?;
        Ok(Opened::Ready {
            dir: Box::new(out),
            resumed,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path of entry `name` of the directory, listed in the record before it is created.
    pub fn file(&self, name: &str) -> Result<PathBuf> {
        let mut record = self.record.lock().expect("record lock");
        if record.entries.insert(name.to_string()) {
            record.clone().stamped().save(&self.path)?;
        }
        Ok(self.path.join(name))
    }

    /// Stage `stage` has `episodes` episodes of work saved.
    pub fn saved(&self, stage: &str, episodes: u64) -> Result<()> {
        let mut record = self.record.lock().expect("record lock");
        record.saved_episodes.insert(stage.to_string(), episodes);
        record.clone().stamped().save(&self.path)
    }

    fn save(&self) -> Result<()> {
        self.record
            .lock()
            .expect("record lock")
            .clone()
            .stamped()
            .save(&self.path)
    }

    /// Records how the command ended: complete (then its checkpoints go: a kill in between
    /// leaves a complete directory with a checkpoint, which a resume removes), interrupted by
    /// `signal` (the name of the one that stopped it), or failed with the error. The result passes through; where the
    /// record cannot be written, a completed command's error is that.
    pub fn close<T>(self, result: Result<T>, signal: Option<&str>) -> Result<T> {
        let mut record = self.record.lock().expect("record lock").clone();
        record.pid = None;
        record.host = None;
        match &result {
            Ok(_) => {
                record.state = State::Complete;
                record.stamped().save(&self.path)?;
                remove_checkpoints(&self.path)?;
            }
            Err(error) => {
                match error {
                    Error::Interrupted(_) => {
                        record.state = State::Interrupted;
                        record.signal = signal.map(String::from);
                    }
                    other => {
                        record.state = State::Failed;
                        record.error = Some(other.to_string());
                    }
                }
                // The error says what happened; a record that cannot be written adds nothing.
                let _ = record.stamped().save(&self.path);
            }
        }
        result
    }
}

/// Takes `dir`'s lock without waiting: `None` while another process holds it.
fn lock(dir: &Path) -> Result<Option<File>> {
    let path = dir.join(LOCK);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    // `flock` on Unix, `LockFileEx` on Windows: released when the process ends, however.
    match file.try_lock() {
        Ok(()) => Ok(Some(file)),
        Err(std::fs::TryLockError::WouldBlock) => Ok(None),
        Err(std::fs::TryLockError::Error(error)) => Err(Error::io(&path, error)),
    }
}

/// An output directory that cannot be made or written is the user's to fix (bad input, naming
/// `--out`); any other I/O error is a failure.
fn unwritable(dir: &Path, error: std::io::Error) -> Error {
    use std::io::ErrorKind;
    match error.kind() {
        ErrorKind::PermissionDenied | ErrorKind::ReadOnlyFilesystem | ErrorKind::NotADirectory => {
            Error::bad_input(
                dir,
                "--out",
                format!("cannot be written ({error}); choose another --out"),
            )
        }
        _ => Error::io(dir, error),
    }
}

/// The refusal of a directory another process is writing.
fn busy(dir: &Path, record: Option<&Record>) -> Error {
    let who = record.map_or_else(
        || "another facl command".to_string(),
        |r| {
            let pid = r.pid.map_or(String::new(), |p| format!(" pid {p}"));
            let host = r
                .host
                .as_ref()
                .map_or(String::new(), |h| format!(" on {h}"));
            format!("{}{pid}{host}, started {}", r.command, r.started)
        },
    );
    Error::bad_input(
        dir,
        "--out",
        format!("is being written by {who}; wait for it to end, or choose another --out"),
    )
}

enum Decision {
    /// Start over: remove what the record lists.
    Remove,
    /// Go on from the work there.
    GoOn,
    /// The same work, complete.
    Complete,
}

/// What `start` does with a directory holding `theirs`, refusing what would lose work or mix
/// two commands' files.
fn check(
    dir: &Path,
    theirs: &Record,
    mine: &Record,
    start: Start,
    work_missing: bool,
) -> Result<Decision> {
    let state = theirs.state_now(false);
    let what = theirs.describe(state);
    let same_command = theirs.command == mine.command;
    let difference = first_difference(&theirs.identity, &mine.identity);
    match start {
        Start::Fresh { force: true } => Ok(Decision::Remove),
        Start::Fresh { force: false } => {
            let saved = theirs.saved();
            let advice = match state {
                State::Complete => {
                    "pass --force to replace it, or choose another --out".to_string()
                }
                _ if same_command && difference.is_none() => format!(
                    "run the same command with --resume to go on; --force starts over and \
                     discards {} episodes of work",
                    grouped(saved)
                ),
                _ => format!(
                    "go on with it by {} … --resume, or pass --force to start over here, which \
                     discards {} episodes of work",
                    theirs.command.to_string().trim_matches('`'),
                    grouped(saved)
                ),
            };
            Err(Error::bad_input(
                dir,
                "--out",
                format!("holds {what}; {advice}"),
            ))
        }
        Start::Resume if !same_command => Err(Error::bad_input(
            dir,
            "--resume",
            format!(
                "holds {what}, not the work of {}: go on with it by {} … --resume, or choose \
                 another --out",
                mine.command,
                theirs.command.to_string().trim_matches('`')
            ),
        )),
        Start::Resume => match difference {
            Some(difference) => Err(Error::bad_input(
                dir,
                "--resume",
                format!(
                    "holds {what} of another configuration ({difference}); resume it with the \
                     configuration and overrides that wrote it, or choose another --out"
                ),
            )),
            None if state == State::Complete && !work_missing => Ok(Decision::Complete),
            None => Ok(Decision::GoOn),
        },
    }
}

/// Removes the entries `record` lists in `dir` (and temporary files of theirs a kill left),
/// keeping the lock and whatever else is there.
fn remove_entries(dir: &Path, record: &Record) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let listed = |n: &str| n != LOCK && record.entries.contains(n);
        // A kill leaves an entry's temporary file beside it: `report.md.tmp-<pid>`.
        let temporary_of_listed = is_temporary(entry.file_name().as_os_str())
            && record
                .entries
                .iter()
                .any(|e| e != LOCK && name.starts_with(&format!("{e}.")));
        if !(listed(name) || temporary_of_listed) {
            continue;
        }
        let path = entry.path();
        let is_dir = entry.file_type().map_err(|e| Error::io(&path, e))?.is_dir();
        let removed = if is_dir {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|e| Error::io(&path, e))?;
    }
    Ok(())
}

/// Bytes of the entries a `--force` start would remove from `dir` (0 where it has no record).
pub fn removable_bytes(dir: &Path) -> u64 {
    let Ok(Found::Record(record)) = found(dir) else {
        return 0;
    };
    record
        .entries
        .iter()
        .filter(|e| e.as_str() != LOCK)
        .map(|e| super::bytes_below_or_of(&dir.join(e)))
        .sum()
}

fn remove_checkpoints(dir: &Path) -> Result<()> {
    let checkpoints = dir.join(CHECKPOINT_DIR);
    if checkpoints.exists() {
        std::fs::remove_dir_all(&checkpoints).map_err(|e| Error::io(&checkpoints, e))?;
    }
    Ok(())
}

/// Removes, in `dir` and below, the temporary files a killed command was writing (a kill leaves
/// them; every other exit removes them), so that a resumed command leaves none.
fn remove_temporaries(dir: &Path) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| Error::io(&path, e))?;
        if kind.is_dir() {
            remove_temporaries(&path)?;
        } else if kind.is_file() && is_temporary(&entry.file_name()) {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_difference_names_the_key_and_both_values() {
        let a = serde_json::json!({"task": {"run": {"episodes": 100, "seed": 1}}, "jobs": [1, 2]});
        let b = serde_json::json!({"task": {"run": {"episodes": 200, "seed": 1}}, "jobs": [1, 2]});
        let d = first_difference(&a, &b).unwrap();
        assert_eq!(d.path, "task.run.episodes");
        assert_eq!(d.to_string(), "task.run.episodes: 100 there, 200 here");
        let c = serde_json::json!({"task": {"run": {"episodes": 100, "seed": 1}}, "jobs": [1, 3]});
        assert_eq!(first_difference(&a, &c).unwrap().path, "jobs.1");
        let e = serde_json::json!({"task": {"run": {"episodes": 100}}, "jobs": [1, 2]});
        assert_eq!(
            first_difference(&a, &e).unwrap().to_string(),
            "task.run.seed: 1 there, (absent) here"
        );
        assert_eq!(first_difference(&a, &a.clone()), None);
    }
}
