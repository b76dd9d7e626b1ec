//! Parameter sweeps: a grid over any task keys × trials per point, trained in batches through
//! `train::train`, resumable (a chunk is a checkpointed stage, as a run is) and shardable over
//! machines.
//!
//! A sweep file names a base task (or experiment), the trials per point and a grid
//! (`"game.penalty" = [0.0, 0.5]`). The points are the cartesian product of the grid's value
//! lists, keys in sorted order, the last key varying fastest. Every (point, trial) pair is one
//! job; jobs are listed point-major and cut into chunks of at most `sweep.chunk_trials` jobs (fewer
//! when memory allows fewer), a chunk never mixing rule-base shapes. Each chunk is one
//! `train::train` call, so a batched backend steps all of its points in the same dispatches.
//!
//! With an experiment base ([`transfer`]) every point is a transfer study: the jobs are
//! (point, condition, trial) target jobs, condition `frt` starting from its source trial's
//! weights mapped by FRT, `scratch` from zeros; the source runs are jobs of their own, one per
//! (distinct source task, trial), trained in source chunks before the target chunks need them.
//!
//! Common random numbers: trial k of every point uses stream index k of the same seed, so the
//! points see the same start jitter and exploration noise draws and differ only in their
//! parameters. The best-point probability exploits that pairing: it resamples trial indices jointly
//! across points.
//!
//! Output directory: `sweep.json` (what is being swept, to refuse resuming a different sweep),
//! `chunks/chunk-NNNNN.csv` (the episode rows of one chunk, written atomically when it finishes
//! and committed by `chunks/index.json`; `chunks/source-NNNNN.safetensors` likewise holds a
//! source chunk's final weights), `checkpoint/chunk-NNNNN/` (the chunk in progress, as
//! `checkpoint::train_stage` saves a stage: at `--checkpoint-every` and on SIGTERM or SIGINT;
//! removed once its chunk file is committed), `timing.json` (wall time and agent-steps of every
//! invocation), and, once every chunk is present, `sweep.csv`, `episodes.csv`, `report.md` and
//! figures, which are computed from the chunk files alone: a resumed, an uninterrupted and a
//! merged sweep give the same bytes.

pub mod best;
pub mod chunks;
pub mod confirm;
pub mod grid;
pub mod manifest;
pub mod metric;
pub mod plan;
pub mod report;
pub mod spec;
pub mod stats;
pub mod transfer;

use std::path::{Path, PathBuf};

pub use best::{Choice, Confirmation, choose, metric_index};
pub use chunks::{
    ChunkIndex, ChunkRun, ChunkState, Runner, Stage, chunk_path, chunk_states,
    set_aside_bad_chunks, source_path, sources_to_run, stage_name,
};
pub use confirm::confirm;
pub use grid::{cartesian, describe_point, numeric_axis, value_text};
pub use manifest::{
    Gathered, Invocation, Manifest, TIMING, Timing, check_same, gather_shards, record_identity,
    sweep_hash,
};
pub use metric::SweepMetric;
pub use plan::{Plan, Shard};
pub use report::{figures, finish, report_markdown, write_results};
pub use spec::{BestSection, Goal, Requirement, SweepFile, SweepSection};
pub use stats::{PointStats, statistics, sweep_csv};

use crate::config::{self, FileKind, Task};
use crate::engine::TrialJob;
use crate::error::{Error, NamedBy, Result};
use crate::experiment::{self, Condition, DefaultWindows};
use crate::metrics::{self, MetricsOptions};
use crate::output::episodes;
use crate::study::{JobGrid, JobKey};
use crate::train::Backend;

pub const FORMAT: &str = "facl-sweep/1";
pub use crate::output::SWEEP_MANIFEST as MANIFEST;
pub const CHUNKS: &str = "chunks";

/// Keys the sweep itself sets (trials, episodes) or must keep shared (the seed: common random
/// numbers across points).
const RESERVED_KEYS: [&str; 3] = ["run.trials", "run.episodes", "run.seed"];

/// One grid point: its values (in key order) and its validated task.
pub struct Point {
    pub values: Vec<toml::Value>,
    /// The task trained: the base task with the point's values, or an experiment's target.
    pub task: Task,
    /// With an experiment base: the point's source and FRT plan.
    pub transfer: Option<transfer::PointTransfer>,
}

/// A validated sweep: every point's task, the metrics and the best-point criterion.
pub struct Sweep {
    pub file: PathBuf,
    pub spec: SweepFile,
    pub base_file: PathBuf,
    /// The base table after the sweep's trials and the command-line overrides: a task table, or
    /// an experiment table holding its two task tables as `source` and `target`.
    pub base: toml::Table,
    pub keys: Vec<String>,
    pub points: Vec<Point>,
    pub trials: u32,
    pub episodes: u32,
    pub options: MetricsOptions,
    /// The learning curve the metrics read, resolved against the first point's task.
    pub curve: metrics::CurveSpec,
    pub best: BestSection,
    pub metrics: Vec<SweepMetric>,
    /// With an experiment base: the distinct source tasks and the target conditions.
    pub experiment: Option<transfer::TransferSetup>,
    /// A default metrics window shortened to the episodes, for stderr.
    pub note: Option<String>,
    /// The target jobs: (point, condition, trial), the condition `None` for a task sweep.
    pub grid: JobGrid<Option<Condition>>,
    /// The source jobs of an experiment sweep: (trained source, trial); none without one.
    pub source_grid: JobGrid<()>,
}

/// An error at a point, keyed by the grid key it most likely comes from: the one the invalid
/// key lies under (`key_prefix` is the part of the grid keys before the task key, e.g. `target.`).
fn point_error(
    path: &Path,
    keys: &[String],
    values: &[toml::Value],
    key_prefix: &str,
    e: Error,
) -> Error {
    let describe = keys
        .iter()
        .zip(values)
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ");
    let key = match &e {
        Error::BadInput { key, .. } => keys
            .iter()
            .find(|k| {
                // The invalid key lies under the grid key, or (an unknown field) the grid key
                // under the table that holds it.
                k.strip_prefix(key_prefix)
                    .is_some_and(|rest| key.starts_with(rest) || rest.starts_with(key.as_str()))
            })
            .map_or("grid".to_string(), |k| format!("grid.\"{k}\"")),
        _ => "grid".to_string(),
    };
    Error::bad_input(path, key, format!("at the point {describe}: {e}"))
}

impl Sweep {
    /// Reads a sweep file and its base task or experiment; `edit` applies command-line overrides
    /// to the base table (an experiment's with its tasks inlined, the grid's key space) before
    /// the points are made from it.
    pub fn load(
        path: &Path,
        own: &[(String, toml::Value)],
        edit: &dyn Fn(&Path, &mut toml::Table) -> Result<()>,
    ) -> Result<Self> {
        let written = config::read_table(path)?;
        let set_all = |table: &mut toml::Table, keys: &[&(String, toml::Value)]| {
            keys.iter().try_for_each(|(key, value)| {
                config::set_key(table, key, value.clone()).map_err(|e| e.in_file(path))
            })
        };
        let (metrics, rest): (Vec<_>, Vec<_>) =
            own.iter().partition(|(key, _)| key.starts_with("metrics."));
        let mut table = written.clone();
        set_all(&mut table, &rest)?;
        let mut spec: SweepFile = config::deserialize(path, table.clone())?;
        let base_file = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&spec.sweep.base);
        let mut base = FileKind::read(
            &[FileKind::Task, FileKind::Experiment],
            &base_file,
            NamedBy::Key(path, "sweep.base"),
        )?;
        let trials = toml::Value::Integer(i64::from(spec.sweep.trials));
        let over_experiment = experiment::is_experiment(&base);
        if over_experiment {
            base = transfer::read_base(&base_file, &trials)?;
        } else {
            Task::check_as_written(&base_file, &base)?;
            config::set_key(&mut base, "run.trials", trials).map_err(|e| e.in_file(&base_file))?;
        }
        // A metrics key sets the metrics the sweep uses: its own `[metrics]`, or with none the
        // experiment's it falls back on.
        let defaults = if over_experiment && !written.contains_key("metrics") {
            for (key, value) in metrics {
                config::set_key(&mut base, key, value.clone()).map_err(|e| e.in_file(path))?;
            }
            DefaultWindows::of(base.get("metrics"))
        } else {
            if !metrics.is_empty() {
                set_all(&mut table, &metrics)?;
                spec = config::deserialize(path, table.clone())?;
            }
            DefaultWindows::of(table.get("metrics"))
        };
        edit(&base_file, &mut base)?;
        Self::build(path, spec, &base_file, base, defaults)
    }

    /// The prefixes of the keys of a sweep file's own tables, which `--set` reaches.
    pub const OWN_KEYS: [&str; 4] = ["sweep.", "grid.", "metrics.", "best."];

    /// Validates a sweep from its parts (also how `facl merge` rebuilds one from `sweep.json`,
    /// with every window as recorded: `DefaultWindows::NONE`); the `defaults` windows are fitted
    /// to the episodes.
    pub fn build(
        path: &Path,
        mut spec: SweepFile,
        base_file: &Path,
        base: toml::Table,
        defaults: DefaultWindows,
    ) -> Result<Self> {
        let bad = |key: &str, message: String| Error::bad_input(path, key, message);
        if spec.sweep.trials == 0 {
            return Err(bad("sweep.trials", "must be at least 1".into()));
        }
        if spec.sweep.chunk_trials == 0 {
            return Err(bad("sweep.chunk_trials", "must be at least 1".into()));
        }
        if spec.grid.is_empty() {
            return Err(bad(
                "grid",
                "needs at least one key, e.g. \"game.penalty\" = [0.0, 0.5, 1.0]".into(),
            ));
        }
        let over_experiment = experiment::is_experiment(&base);
        if spec.sweep.conditions.is_some() && !over_experiment {
            return Err(bad(
                "sweep.conditions",
                "only a sweep whose base is an experiment has target conditions".into(),
            ));
        }
        for (key, values) in &spec.grid {
            if over_experiment {
                transfer::check_key(path, key)?;
            } else if RESERVED_KEYS.contains(&key.as_str()) {
                return Err(bad(
                    &format!("grid.\"{key}\""),
                    format!(
                        "cannot be swept: the sweep sets {} itself (trials per point: sweep.trials; \
                         one seed for all points gives them common random numbers)",
                        RESERVED_KEYS.join(", ")
                    ),
                ));
            }
            if values.is_empty() {
                return Err(bad(
                    &format!("grid.\"{key}\""),
                    "needs at least one value".into(),
                ));
            }
        }
        let keys: Vec<String> = spec.grid.keys().cloned().collect();
        let lists: Vec<Vec<toml::Value>> = spec.grid.values().cloned().collect();
        let mut stage = over_experiment
            .then(|| transfer::TransferSetup::new(path, &spec, base_file, &base))
            .transpose()?;
        let mut points = Vec::new();
        for values in cartesian(&lists) {
            let mut table = base.clone();
            for (key, value) in keys.iter().zip(&values) {
                config::set_key(&mut table, key, value.clone())
                    .map_err(|e| bad(&format!("grid.\"{key}\""), e.message))?;
            }
            let point = match stage.as_mut() {
                Some(stage) => stage.point(path, base_file, table, &keys, &values)?,
                None => Point {
                    task: Task::from_table(base_file, table)
                        .map_err(|e| point_error(path, &keys, &values, "", e))?,
                    values,
                    transfer: None,
                },
            };
            points.push(point);
        }
        let first = &points[0].task;
        let header = |task: &Task| {
            episodes::header(&episodes::Condition {
                name: None,
                task,
                results: &[],
            })
        };
        if let Some(p) = points.iter().find(|p| header(&p.task) != header(first)) {
            return Err(bad(
                "grid",
                format!(
                    "the point {} changes the bodies or learners of the game; every point must \
                     write the same episodes.csv columns",
                    p.values
                        .iter()
                        .map(value_text)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        let run = first.run();
        let (trials, episodes) = (run.trials, run.episodes);
        let mut options = match (&spec.metrics, &stage) {
            (Some(options), _) => options.clone(),
            (None, Some(stage)) => stage.metrics.clone(),
            (None, None) => MetricsOptions::default(),
        };
        let note = defaults.fit(&mut options, episodes);
        if note.is_some() {
            // Recorded as the sweep's own, so that sweep.json rebuilds the sweep that ran.
            spec.metrics = Some(options.clone());
        }
        options
            .validate(episodes as usize)
            .map_err(|e| bad(&format!("metrics.{}", e.key), e.message))?;
        let curve = metrics::resolve_curve(first, &options)
            .map_err(|e| bad(&format!("metrics.{}", e.key), e.message))?;
        let (metric_defs, default_best) = match &stage {
            Some(stage) => {
                stage.check_threshold(path, &options)?;
                (
                    transfer::sweep_metrics(first, &curve, &options, &stage.conditions),
                    transfer::default_best(&stage.conditions),
                )
            }
            None => (
                metric::task_sweep_metrics(first, &curve, &options),
                metric::default_best(first),
            ),
        };
        let best = spec.best.clone().unwrap_or(default_best);
        let known: Vec<&str> = metric_defs.iter().map(|m| m.key.as_str()).collect();
        let check_metric = |key: &str, name: &str| {
            if known.contains(&name) {
                Ok(())
            } else {
                Err(bad(
                    key,
                    format!("unknown metric `{name}`; allowed: {}", known.join(", ")),
                ))
            }
        };
        check_metric("best.metric", &best.metric)?;
        if let Some(r) = &best.require {
            check_metric("best.require.metric", &r.metric)?;
        }
        let conditions = match &stage {
            Some(stage) => stage.conditions.iter().copied().map(Some).collect(),
            None => vec![None],
        };
        let grid = JobGrid::new(points.len(), conditions, trials);
        let sources = stage.as_ref().map_or(0, |s| s.sources_trained().len());
        let source_grid = JobGrid::new(sources, vec![()], trials);
        Ok(Self {
            file: path.to_path_buf(),
            spec,
            base_file: base_file.to_path_buf(),
            base,
            keys,
            points,
            trials,
            episodes,
            options,
            curve,
            best,
            metrics: metric_defs,
            experiment: stage,
            note,
            grid,
            source_grid,
        })
    }

    /// The task of source job `i`.
    pub fn source_task(&self, i: usize) -> &Task {
        let stage = self.experiment.as_ref().expect("an experiment sweep");
        &stage.sources_trained()[self.source_grid.key(i).point]
    }

    /// The source job that target job `j` starts from, with its point's transfer: `None` unless
    /// `j` is an FRT job of an experiment sweep.
    pub fn frt_source(&self, j: usize) -> Option<(usize, &transfer::PointTransfer)> {
        let key = self.grid.key(j);
        let transfer = self.points[key.point].transfer.as_ref()?;
        if key.condition != Some(Condition::Frt) {
            return None;
        }
        let source = self.source_grid.index(JobKey {
            point: transfer.source,
            condition: (),
            trial: key.trial,
        })?;
        Some((source, transfer))
    }

    /// Job `j` from zeros (an FRT job's initial weights come from its source chunk).
    pub fn job(&self, j: usize) -> TrialJob<'_> {
        let key = self.grid.key(j);
        TrialJob::new(&self.points[key.point].task, key.trial)
    }

    /// What identifies this sweep's results: its file, the base after every override, and the
    /// backend. A directory holding another identity is refused on resume and merge.
    /// Episodes the target chunks `chunks` of `plan` train.
    pub fn episodes_of(&self, plan: &Plan, chunks: &[usize]) -> u64 {
        let jobs: usize = chunks.iter().map(|&c| plan.chunks[c].len()).sum();
        jobs as u64 * u64::from(self.episodes)
    }

    /// Episodes the source chunks `chunks` of `plan` train.
    pub fn source_episodes_of(&self, plan: &Plan, chunks: &[usize]) -> u64 {
        chunks
            .iter()
            .flat_map(|&c| plan.source_chunks[c].clone())
            .map(|i| u64::from(self.source_task(i).run().episodes))
            .sum()
    }

    pub fn identity(&self, backend: Backend) -> serde_json::Value {
        serde_json::json!({
            "sweep": self.spec,
            "base": self.base,
            "backend": backend,
        })
    }
}
