//! Checkpoints: training that a signal, a time limit or a crash interrupts goes on later from
//! where it was, to the same bytes.
//!
//! A stage of training (a run; an experiment's source, then its two target conditions; a sweep's
//! chunk) trains its jobs in segments. Between segments every trial is at an episode boundary, where its state
//! is its weights and the episodes it has produced; a checkpoint holds both. The random stream is
//! keyed by trial, episode and step and the rates are a function of the episode, so a trial
//! resumed there goes on exactly as if it had not stopped (`TrialJob`): a resumed stage ends with
//! the results, bit for bit, of one that never stopped, on the same engine.
//!
//! A segment ends when every trial has reached the next multiple of N episodes
//! (`Interval::Episodes`), or, once the interval's time has passed (`Interval::Time`) or SIGTERM
//! or SIGINT came (`Preemption`), when each running trial has finished the episode it is in: at
//! most `run.max_steps` steps later.
//!
//! `checkpoint/<stage>/` holds `weights-<generation>.safetensors` (one row per job: the weights of
//! every job that has started) and `progress.bin` (postcard: what the stage trains, the
//! generation, and each job's episodes, trajectories and divergence). `progress.bin` is renamed
//! into place after its weight file is on disk, so it is the commit point: a kill at any moment
//! leaves the last complete checkpoint readable, and at worst the work since it is lost.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::config::Task;
use crate::engine::gpu::{AdapterReport, GpuOptions};
use crate::engine::{StartWeights, TrialJob, TrialResult};
use crate::error::{Error, Result};
use crate::output::weights::{FileRow, FileStarts, Schema, WeightReader, WeightWriter};
use crate::output::{OutDir, write_atomic};
use crate::train::{self, Backend, Training};

pub use crate::output::CHECKPOINT_DIR;
const PROGRESS: &str = "progress.bin";
const FORMAT: &str = "facl-checkpoint/1";

/// How often a stage writes a checkpoint (`--checkpoint-every`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interval {
    /// Whenever every trial has reached a multiple of this many episodes (`50ep`).
    Episodes(u32),
    /// Once this long has passed since the last checkpoint (`10m`, `1h 30m`, `90s`).
    Time(Duration),
}

impl FromStr for Interval {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        if let Some(count) = text.strip_suffix("ep") {
            return match count.trim().parse::<u32>() {
                Ok(n) if n > 0 => Ok(Self::Episodes(n)),
                _ => Err(format!(
                    "`{text}`: a count of episodes is a positive whole number before `ep`, e.g. 50ep"
                )),
            };
        }
        match humantime::parse_duration(text) {
            Ok(d) if !d.is_zero() => Ok(Self::Time(d)),
            Ok(_) => Err(format!("`{text}`: the interval must be longer than zero")),
            Err(e) => Err(format!(
                "`{text}`: {e}; give a duration (90s, 10m, 1h 30m) or a count of episodes (50ep)"
            )),
        }
    }
}

/// SIGTERM (a batch system's preemption) and SIGINT (Ctrl-C) caught: training pauses at the end
/// of its episodes and the command exits with a checkpoint written. A second signal ends the
/// process at once, unless it comes within `ECHO` of the first: GNU `timeout` sends its signal
/// twice, to the command and to its process group. A clone raises and reads the same flags.
#[derive(Clone, Debug)]
pub struct Preemption {
    signalled: Arc<AtomicBool>,
    /// The signal that came first (0: none).
    signal: Arc<AtomicUsize>,
    /// Raised by a signal or by the interval's timer; what trials watch (`TrialJob::pause`).
    pause: Arc<AtomicBool>,
}

/// A signal this soon after the first is taken for its echo, not for a second one.
const ECHO: Duration = Duration::from_secs(1);

impl Preemption {
    /// Catches SIGTERM and SIGINT for the rest of the process.
    pub fn install() -> Result<Self> {
        let preemption = Self::none();
        let origin = Instant::now();
        // Milliseconds from `origin` to the first signal, plus one (0: none yet).
        let first_at = Arc::new(AtomicU64::new(0));
        for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
            let first = Arc::clone(&preemption.signal);
            let first_at = Arc::clone(&first_at);
            // SAFETY: the action reads the monotonic clock (clock_gettime, async-signal-safe),
            // stores to atomics, or ends the process with signal_hook's async-signal-safe exit.
            let registered = unsafe {
                signal_hook::low_level::register(signal, move || {
                    let now = origin.elapsed().as_millis() as u64 + 1;
                    match first_at.compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst) {
                        Ok(_) => {
                            first.store(signal as usize, Ordering::SeqCst);
                        }
                        Err(at) if now.saturating_sub(at) >= ECHO.as_millis() as u64 => {
                            signal_hook::low_level::exit(128 + signal)
                        }
                        Err(_) => {}
                    }
                })
            }
            .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&preemption.signalled)))
            .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&preemption.pause)));
            registered.map_err(|e| Error::Run(format!("catching signal {signal}: {e}")))?;
        }
        Ok(preemption)
    }

    /// No signal is caught: training pauses only for its checkpoint interval (or `stop`).
    pub fn none() -> Self {
        Self {
            signalled: Arc::new(AtomicBool::new(false)),
            signal: Arc::new(AtomicUsize::new(0)),
            pause: Arc::new(AtomicBool::new(false)),
        }
    }

    /// The name of the signal that stopped the command (`SIGTERM`, `SIGINT`), if one did.
    pub fn signal_name(&self) -> Option<&'static str> {
        match self.signal.load(Ordering::SeqCst) as i32 {
            signal_hook::consts::SIGTERM => Some("SIGTERM"),
            signal_hook::consts::SIGINT => Some("SIGINT"),
            _ => None,
        }
    }

    /// What a signal does: asks the training to stop at its next episode boundaries.
    pub fn stop(&self) {
        self.signalled.store(true, Ordering::SeqCst);
        self.pause.store(true, Ordering::SeqCst);
    }

    /// What trials watch to stop at the end of their episodes (`TrialJob::pause`).
    pub fn pause(&self) -> &AtomicBool {
        &self.pause
    }

    fn signalled(&self) -> bool {
        self.signalled.load(Ordering::SeqCst)
    }
}

/// Where and when a stage writes checkpoints.
pub struct Checkpoints<'a> {
    /// The run's output directory; a stage's checkpoint goes to `checkpoint/<stage>/` in it.
    pub dir: &'a Path,
    /// How often; `None`: only when a signal stops the run.
    pub every: Option<Interval>,
    /// Go on from the stage's checkpoint where there is one.
    pub resume: bool,
    pub preemption: &'a Preemption,
    /// The directory's record, told of each checkpoint's episodes (for what a later command
    /// says a `--force` would discard).
    pub record: Option<&'a OutDir>,
    /// Hears a line when a stage goes on from its checkpoint.
    pub note: &'a (dyn Fn(&str) + Sync),
}

impl Checkpoints<'_> {
    /// Removes the checkpoint of the stage `name`, whose results are now in files of their own
    /// (a sweep's chunk), and tells the record that it holds no saved work any more.
    pub fn discard(&self, name: &str) -> Result<()> {
        let dir = self.dir.join(CHECKPOINT_DIR).join(name);
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        }
        match self.record {
            Some(record) => record.saved(name, 0),
            None => Ok(()),
        }
    }
}

/// One stage of training, every job of one task.
pub struct Stage<'a> {
    /// Its checkpoint's directory name (`run`, `source`, `target`, a sweep's `chunk-00003`).
    pub name: &'a str,
    pub task: &'a Task,
    /// The configuration the jobs come from, after every override (`task`, or `experiment`,
    /// `source` and `target`, and the crate's `version`); a checkpoint written for another is
    /// refused, naming the first key that differs.
    pub identity: serde_json::Map<String, serde_json::Value>,
    /// Save the stage when it finishes even without an interval: a later stage builds on it.
    pub keep_when_done: bool,
}

/// `progress.bin` as written (borrowing the results) and as read.
#[derive(Serialize)]
struct ProgressOut<'a> {
    format: &'a str,
    identity: &'a str,
    generation: u64,
    engine: Backend,
    /// Training time of the saved episodes, over every invocation.
    wall_seconds: f64,
    results: &'a [TrialResult],
}

#[derive(Deserialize)]
struct ProgressIn {
    format: String,
    identity: String,
    generation: u64,
    engine: Backend,
    wall_seconds: f64,
    results: Vec<TrialResult>,
}

/// What a stage has trained so far: each job's results, and where its present weights are.
struct Stand {
    results: Vec<TrialResult>,
    /// Job j's weights are row j of the checkpoint's weight file (its result holds none).
    saved: Vec<bool>,
    generation: u64,
    /// The weight file of checkpoint `generation`, opened for the stage's task.
    file: Option<FileStarts>,
    /// The engine that trained the results: later segments use it too.
    engine: Option<Backend>,
    /// Trained since the last checkpoint.
    unsaved: bool,
    /// Training time of the results, over every invocation (so that a resumed run's rate is the
    /// whole run's, not its last part's).
    wall: Duration,
}

impl Stand {
    fn position(&self, job: &TrialJob, j: usize) -> u32 {
        job.episodes.start + self.results[j].episodes.len() as u32
    }

    fn done(&self, job: &TrialJob, j: usize) -> bool {
        self.results[j].diverged.is_some() || self.position(job, j) >= job.episodes.end
    }

    fn episodes(&self) -> u64 {
        self.results.iter().map(|r| r.episodes.len() as u64).sum()
    }
}

/// Bytes a stage of `jobs` jobs of `task` keeps in its checkpoint at most: two weight files (a
/// new one is written before the old one goes) and every episode record.
pub fn estimated_bytes(task: &Task, jobs: usize) -> Result<u64> {
    let weights = Schema::of(task, jobs).0.file_bytes()?;
    Ok(2 * weights + jobs as u64 * train::trial_record_bytes(task))
}

/// Trains `jobs` (all of `stage.task`) as `train::train_with` does, writing checkpoints as
/// `checkpoints` says and going on from the stage's last one when resuming. A signal makes it
/// write a checkpoint and return `Error::Interrupted`.
pub fn train_stage(
    stage: &Stage,
    jobs: &[TrialJob],
    backend: Backend,
    gpu_options: &GpuOptions,
    checkpoints: &Checkpoints,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Training> {
    let dir = checkpoints.dir.join(CHECKPOINT_DIR).join(stage.name);
    let identity = identity(stage, jobs);
    let total: u64 = jobs.iter().map(|j| j.episodes.len() as u64).sum();
    let loaded = match checkpoints.resume {
        true => load(&dir, stage, &identity, jobs.len(), backend)?,
        false => None,
    };
    if let Some(stand) = &loaded {
        (checkpoints.note)(&format!(
            "resume: `{}` goes on from its checkpoint, {} of {} episodes saved",
            stage.name,
            crate::text::grouped(stand.episodes()),
            crate::text::grouped(total)
        ));
    }
    let mut stand = loaded.unwrap_or_else(|| Stand {
        results: jobs
            .iter()
            .map(|j| TrialResult::not_started(j.trial))
            .collect(),
        saved: vec![false; jobs.len()],
        generation: 0,
        file: None,
        engine: None,
        unsaved: false,
        wall: Duration::ZERO,
    });
    progress(stand.episodes());
    let preemption = checkpoints.preemption;
    // A stage resumed with `auto` trains on its checkpoint's engine; where that is the CPU
    // path for want of a hardware GPU, run.json keeps saying why, as the first invocation did.
    let resumed_note = (backend == Backend::Auto && stand.engine == Some(Backend::Cpu))
        .then(train::why_auto_is_cpu)
        .flatten();
    let (mut adapter, mut note) = (None::<AdapterReport>, None);
    loop {
        let todo: Vec<usize> = (0..jobs.len())
            .filter(|&j| !stand.done(&jobs[j], j))
            .collect();
        if todo.is_empty() {
            break;
        }
        if preemption.signalled() {
            if stand.unsaved {
                save(&dir, stage, &identity, &mut stand, checkpoints.record)?;
            }
            return Err(Error::Interrupted(format!(
                "stopped by a signal after {} of {} episodes of `{}`, saved in {}; run the same command with --resume to go on",
                crate::text::grouped(stand.episodes()),
                crate::text::grouped(total),
                stage.name,
                dir.display()
            )));
        }
        let engine = stand.engine.unwrap_or(backend);
        let train =
            |segment: &[TrialJob]| train::train_with(segment, engine, gpu_options, progress);
        let training = train_segment(&stand, jobs, &todo, checkpoints, &train)?;
        stand.engine = Some(training.backend);
        adapter = training.adapter.or(adapter);
        note = training.note.or(note);
        stand.wall += training.wall;
        for (&j, result) in todo.iter().zip(training.results) {
            if !result.started() {
                continue;
            }
            let held = &mut stand.results[j];
            held.episodes.extend(result.episodes);
            held.trajectories.extend(result.trajectories);
            held.diverged = result.diverged;
            held.weights = result.weights;
            stand.saved[j] = false;
            stand.unsaved = true;
        }
        let finished = (0..jobs.len()).all(|j| stand.done(&jobs[j], j));
        // A finished stage that nothing builds on is written as the run's files next; a kill
        // meanwhile loses at most the interval since the last checkpoint, as anywhere else.
        let keep = if finished {
            stage.keep_when_done
        } else {
            checkpoints.every.is_some()
        };
        if keep && stand.unsaved {
            save(&dir, stage, &identity, &mut stand, checkpoints.record)?;
            if !finished {
                // The next segment reads the starts from the file: the weights are held once.
                for (result, saved) in stand.results.iter_mut().zip(&mut stand.saved) {
                    if !result.weights.is_empty() {
                        result.weights = Vec::new();
                        *saved = true;
                    }
                }
            }
        }
        if !preemption.signalled() {
            preemption.pause.store(false, Ordering::SeqCst);
        }
    }
    let mut results = std::mem::take(&mut stand.results);
    for (j, result) in results.iter_mut().enumerate() {
        if stand.saved[j] {
            result.weights = saved_row(&stand, j)?;
        }
    }
    Ok(Training {
        results,
        backend: stand.engine.unwrap_or(backend),
        adapter,
        note: note.or(resumed_note),
        wall: stand.wall,
    })
}

/// Trains the jobs `todo` from where each stands to the next checkpoint (the next multiple of
/// an episode interval, the end of its episodes, or a pause by the timer or a signal).
fn train_segment(
    stand: &Stand,
    jobs: &[TrialJob],
    todo: &[usize],
    checkpoints: &Checkpoints,
    train: &dyn Fn(&[TrialJob]) -> Result<Training>,
) -> Result<Training> {
    let rows: Vec<Option<FileRow>> = (0..jobs.len())
        .map(|row| stand.file.as_ref().map(|file| file.row(row)))
        .collect();
    let pause = &*checkpoints.preemption.pause;
    let segment: Vec<TrialJob> = todo
        .iter()
        .map(|&j| {
            let job = &jobs[j];
            let position = stand.position(job, j);
            let held = &stand.results[j].weights;
            let initial: Option<&dyn StartWeights> = if !held.is_empty() {
                Some(held)
            } else if stand.saved[j] {
                rows[j].as_ref().map(|row| row as &dyn StartWeights)
            } else {
                job.initial
            };
            let end = match checkpoints.every {
                Some(Interval::Episodes(n)) => ((position / n + 1) * n).min(job.episodes.end),
                _ => job.episodes.end,
            };
            TrialJob {
                initial,
                episodes: position..end,
                pause: Some(pause),
                ..job.clone()
            }
        })
        .collect();
    std::thread::scope(|scope| {
        let (finished, wait) = std::sync::mpsc::channel::<()>();
        if let Some(Interval::Time(interval)) = checkpoints.every {
            scope.spawn(move || {
                if wait.recv_timeout(interval) == Err(std::sync::mpsc::RecvTimeoutError::Timeout) {
                    pause.store(true, Ordering::SeqCst);
                }
            });
        }
        let training = train(&segment);
        drop(finished);
        training
    })
}

/// What identifies a stage's work: its configuration, the random stream it draws from
/// (`noise::STREAM`: a checkpoint of another stream version would resume into other noise), and
/// every job's trial, episodes, recorded episodes and kind of start.
fn identity(stage: &Stage, jobs: &[TrialJob]) -> String {
    let jobs: Vec<serde_json::Value> = jobs
        .iter()
        .map(|j| {
            serde_json::json!({
                "trial": j.trial,
                "episodes": [j.episodes.start, j.episodes.end],
                "record": j.record,
                "initial": j.initial.is_some(),
            })
        })
        .collect();
    let mut identity = serde_json::Map::new();
    identity.insert("stage".into(), stage.name.into());
    identity.extend(stage.identity.clone());
    identity.insert("noise".into(), crate::noise::STREAM.into());
    identity.insert("jobs".into(), jobs.into());
    serde_json::Value::Object(identity).to_string()
}

/// Job j's weights in the stand's checkpoint file.
fn saved_row(stand: &Stand, j: usize) -> Result<Vec<crate::engine::LearnerWeights>> {
    let file = stand.file.as_ref().expect("saved weights have a file");
    Ok(file.row(j).weights()?.into_owned())
}

fn weights_path(dir: &Path, generation: u64) -> PathBuf {
    dir.join(format!("weights-{generation}.safetensors"))
}

/// Writes the stand as checkpoint `generation + 1`: its weight file, then `progress.bin` (the
/// commit), then removes the earlier weight files, and tells `record`.
fn save(
    dir: &Path,
    stage: &Stage,
    identity: &str,
    stand: &mut Stand,
    record: Option<&OutDir>,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let generation = stand.generation + 1;
    let path = weights_path(dir, generation);
    let (schema, order) = Schema::of(stage.task, stand.results.len());
    let writer = WeightWriter::create(&path, &schema, order)?;
    for (j, result) in stand.results.iter().enumerate() {
        if !result.weights.is_empty() {
            writer.write_trial(j, &result.weights)?;
        } else if stand.saved[j] {
            writer.write_trial(j, &saved_row(stand, j)?)?;
        }
    }
    writer.commit()?;
    let progress = ProgressOut {
        format: FORMAT,
        identity,
        generation,
        engine: stand.engine.expect("a segment ran before a checkpoint"),
        wall_seconds: stand.wall.as_secs_f64(),
        results: &stand.results,
    };
    let progress_path = dir.join(PROGRESS);
    write_atomic(&progress_path, |out| {
        postcard::to_io(&progress, out)
            .map(|_| ())
            .map_err(std::io::Error::other)
    })?;
    sync_dir(dir)?;
    stand.file = Some(WeightReader::open(&path)?.starts(stage.task, stand.results.len())?);
    stand.generation = generation;
    stand.unsaved = false;
    remove_other_weights(dir, generation);
    match record {
        Some(record) => record.saved(stage.name, stand.episodes()),
        None => Ok(()),
    }
}

/// Makes the renames in `dir` durable.
fn sync_dir(dir: &Path) -> Result<()> {
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| Error::io(dir, e))
}

/// Removes the weight files of every generation but `generation` (earlier ones, and a later one
/// a killed run wrote without committing).
fn remove_other_weights(dir: &Path, generation: u64) {
    let keep = weights_path(dir, generation);
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if path != keep && name.starts_with("weights-") {
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// The stage's checkpoint in `dir`, if it has one, checked against what this command trains.
fn load(
    dir: &Path,
    stage: &Stage,
    identity: &str,
    jobs: usize,
    backend: Backend,
) -> Result<Option<Stand>> {
    let path = dir.join(PROGRESS);
    let bytes = match std::fs::read(&path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(&path, e)),
    };
    let bad = |key: &str, message: String| Error::bad_input(&path, key, message);
    let progress: ProgressIn = postcard::from_bytes(&bytes).map_err(|e| {
        bad(
            crate::error::WHOLE_FILE,
            format!("not a readable checkpoint: {e}"),
        )
    })?;
    if progress.format != FORMAT {
        return Err(bad(
            "format",
            format!("expected `{FORMAT}`, got `{}`", progress.format),
        ));
    }
    if progress.identity != identity {
        let difference = crate::output::first_difference(
            &serde_json::from_str(&progress.identity).unwrap_or_default(),
            &serde_json::from_str(identity).unwrap_or_default(),
        );
        let difference =
            difference.map_or("the whole configuration differs".into(), |d| d.to_string());
        return Err(Error::bad_input(
            dir,
            "--resume",
            format!(
                "this checkpoint of `{}` was written for another configuration ({difference}); run the command that wrote it, or start over with --force",
                stage.name
            ),
        ));
    }
    if backend != Backend::Auto && backend != progress.engine {
        return Err(Error::bad_input(
            dir,
            "--backend",
            format!(
                "the checkpoint was trained on the {} path; resume it with --backend {} or auto, since the two engines agree within tolerances, not bit for bit",
                progress.engine, progress.engine
            ),
        ));
    }
    if progress.results.len() != jobs {
        return Err(bad(
            "results",
            format!("holds {} jobs, not {jobs}", progress.results.len()),
        ));
    }
    let file =
        WeightReader::open(&weights_path(dir, progress.generation))?.starts(stage.task, jobs)?;
    let saved = progress.results.iter().map(TrialResult::started).collect();
    remove_other_weights(dir, progress.generation);
    Ok(Some(Stand {
        results: progress.results,
        saved,
        generation: progress.generation,
        file: Some(file),
        engine: Some(progress.engine),
        unsaved: false,
        wall: Duration::try_from_secs_f64(progress.wall_seconds).unwrap_or_default(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_read_as_durations_or_episode_counts() {
        assert_eq!("50ep".parse(), Ok(Interval::Episodes(50)));
        assert_eq!("10m".parse(), Ok(Interval::Time(Duration::from_secs(600))));
        assert_eq!(
            "1h 30m".parse(),
            Ok(Interval::Time(Duration::from_secs(5400)))
        );
        for bad in ["0ep", "-3ep", "0s", "soon", ""] {
            assert!(bad.parse::<Interval>().is_err(), "{bad}");
        }
    }
}
