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
pub mod results;
pub mod spec;
pub mod stats;
pub mod transfer;

use std::path::{Path, PathBuf};

pub use best::{Choice, Confirmation, choose, metric_index};
pub use chunks::{
    ChunkIndex, ChunkKind, ChunkRun, ChunkState, Runner, chunk_path, chunk_states,
    set_aside_bad_chunks, source_path, sources_to_run, stage_name,
};
pub use confirm::confirm;
pub use grid::{cartesian, describe_point, numeric_axis, value_text};
pub use manifest::{
    Gathered, Invocation, Manifest, TIMING, Timing, check_same, gather_shards, record_identity,
    sweep_hash,
};
pub use metric::SweepMetric;
pub use plan::{ChunkPlan, Shard};
pub use results::write_results;
pub use spec::{BestSection, Goal, Requirement, SweepFile, SweepSection};
pub use stats::{PointStats, statistics, sweep_csv};

use crate::config::keys::{self, Definition, KeyPath, Layered, Origins, Overrides, Value};
use crate::config::{self, FileKind, Task};
use crate::engine::TrialJob;
use crate::error::{Error, KeyError, NamedBy, Result};
use crate::experiment::{self, Condition, DefaultWindows};
use crate::metrics::{self, MetricsOptions};
use crate::output::episodes;
use crate::study::{JobGrid, JobKey};
use crate::train::Backend;

pub const FORMAT: &str = "facl-sweep/1";
pub use crate::output::SWEEP_MANIFEST as MANIFEST;
pub const CHUNKS: &str = "chunks";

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

/// An error at a point, named by what set the key it is about (`within` is the part of the
/// base the error's keys are relative to, e.g. `target`): the grid entry, under its key; a
/// `--set` or flag, as typed; anything else (a value valid alone, not with the point's) is the
/// grid's.
fn point_error(path: &Path, point: &Layered, describe: &str, within: &str, e: Error) -> Error {
    match point.origins().origin_of_error(within, &e) {
        Some(Definition::Grid { file, key, .. }) => Error::bad_input(
            file,
            format!("grid.\"{key}\""),
            format!("at the point {describe}: {e}"),
        ),
        Some(_) => match point.blame(within, e) {
            Error::BadArgument { argument, message } => Error::BadArgument {
                argument,
                message: format!("{message}, at the point {describe}"),
            },
            other => other,
        },
        None => Error::bad_input(path, "grid", format!("at the point {describe}: {e}")),
    }
}

impl Sweep {
    /// Reads a sweep file and its base task or experiment with the command line's `overrides`:
    /// a `--set` of the sweep file's own tables sets them, the rest set the base (an
    /// experiment's with its tasks inlined, the grid's key space) before the points are made
    /// from it. An error in a key an override set names the override.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self> {
        let (own, base_overrides) = overrides.split_sweep();
        let written = config::read_table(path)?;
        let mut sweep = Layered::new(path, written.clone());
        let (metrics, rest): (Vec<_>, Vec<_>) = own
            .into_iter()
            .partition(|(key, _)| key.starts_with(&KeyPath::parse("metrics")));
        for (key, value) in rest {
            sweep.set(&key, value)?;
        }
        let deserialize = |sweep: &Layered| {
            config::deserialize(path, sweep.table().clone()).map_err(|e| sweep.blame("", e))
        };
        let mut spec: SweepFile = deserialize(&sweep)?;
        let base_file = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&spec.sweep.base);
        let base_table = FileKind::read(
            &[FileKind::Task, FileKind::Experiment],
            &base_file,
            NamedBy::Key(path, "sweep.base"),
        )?;
        let base_kind = FileKind::of(&base_table);
        let mut base = if base_kind == FileKind::Experiment {
            experiment::read_inlined(&base_file)?
        } else {
            Task::check_as_written(&base_file, &base_table)?;
            Layered::new(&base_file, base_table)
        };
        let trials = Value {
            val: toml::Value::Integer(i64::from(spec.sweep.trials)),
            definition: sweep.definition("sweep.trials"),
        };
        let trials_key = KeyPath::parse(keys::TRIALS.key);
        for region in base_kind.task_regions() {
            base.set(&region.path().join(&trials_key), trials.clone())?;
        }
        // A metrics key sets the metrics the sweep uses: its own `[metrics]`, or with none the
        // experiment's it falls back on.
        let defaults = if base_kind == FileKind::Experiment && !written.contains_key("metrics") {
            for (key, value) in metrics {
                base.set(&key, value)?;
            }
            DefaultWindows::of(base.table().get("metrics"))
        } else {
            if !metrics.is_empty() {
                for (key, value) in metrics {
                    sweep.set(&key, value)?;
                }
                spec = deserialize(&sweep)?;
            }
            DefaultWindows::of(sweep.table().get("metrics"))
        };
        base_overrides.apply(base_kind, &mut base)?;
        Self::build(spec, sweep.origins(), base, defaults)
    }

    /// Validates a sweep from its parts: its file's table as `sweep` says where its values came
    /// from, and its base (also how `facl merge` rebuilds one from `sweep.json`, with every
    /// window as recorded: `DefaultWindows::NONE`); the `defaults` windows are fitted to the
    /// episodes. An error in a key an override set names the override.
    pub fn build(
        mut spec: SweepFile,
        sweep: &Origins,
        base: Layered,
        defaults: DefaultWindows,
    ) -> Result<Self> {
        let path = sweep.file();
        let base_file = base.origins().file();
        let bad =
            |key: &str, message: String| sweep.blame("", Error::bad_input(path, key, message));
        // The metrics a sweep over an experiment without its own `[metrics]` uses are the
        // experiment's, which the overrides of metrics keys set.
        let metrics_of_base = spec.metrics.is_none() && experiment::is_experiment(base.table());
        let bad_metrics = |e: Error| {
            if metrics_of_base {
                base.blame("", e)
            } else {
                sweep.blame("", e)
            }
        };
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
        let base_kind = FileKind::of(base.table());
        let over_experiment = base_kind == FileKind::Experiment;
        if spec.sweep.conditions.is_some() && !over_experiment {
            return Err(bad(
                "sweep.conditions",
                "only a sweep whose base is an experiment has target conditions".into(),
            ));
        }
        for (key, values) in &spec.grid {
            let grid_key = format!("grid.\"{key}\"");
            base_kind
                .check_grid_key(key)
                .map_err(|message| bad(&grid_key, message))?;
            if values.is_empty() {
                return Err(bad(&grid_key, "needs at least one value".into()));
            }
            // Every point's value would override it without a word.
            if let Some(set) = base.origins().overriding(&KeyPath::parse(key)) {
                return Err(bad(
                    &grid_key,
                    format!(
                        "is also set by {set}; the grid's values would override it at every \
                         point: drop it or the grid key"
                    ),
                ));
            }
        }
        let keys: Vec<String> = spec.grid.keys().cloned().collect();
        let lists: Vec<Vec<toml::Value>> = spec.grid.values().cloned().collect();
        let mut stage = over_experiment
            .then(|| transfer::TransferSetup::new(path, &spec, &base))
            .transpose()
            // The sweep file's `sweep.conditions`, or the base's own tables.
            .map_err(|e| match &e {
                Error::BadInput { file, .. } if file == path => sweep.blame("", e),
                _ => base.blame("", e),
            })?;
        let mut points = Vec::new();
        for values in cartesian(&lists) {
            let mut point = base.clone();
            for (key, value) in keys.iter().zip(&values) {
                let definition = Definition::Grid {
                    file: path.to_path_buf(),
                    key: key.clone(),
                    value: value.clone(),
                };
                let value = Value {
                    val: value.clone(),
                    definition,
                };
                point.set(&KeyPath::parse(key), value)?;
            }
            let describe = keys
                .iter()
                .zip(&values)
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ");
            let point = match stage.as_mut() {
                Some(stage) => stage.point(path, point, &describe, values)?,
                None => Point {
                    task: Task::from_table(base_file, point.table().clone())
                        .map_err(|e| point_error(path, &point, &describe, "", e))?,
                    values,
                    transfer: None,
                },
            };
            points.push(point);
        }
        let first = &points[0].task;
        let header = |task: &Task| {
            episodes::header(&episodes::ConditionRows {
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
        let metrics_error = |e: KeyError| {
            bad_metrics(Error::bad_input(
                path,
                format!("metrics.{}", e.key),
                e.message,
            ))
        };
        options.validate(episodes as usize).map_err(metrics_error)?;
        let curve = metrics::resolve_curve(first, &options).map_err(metrics_error)?;
        let (metric_defs, default_best) = match &stage {
            Some(stage) => {
                stage.check_threshold(path, &options).map_err(bad_metrics)?;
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
            base: base.table().clone(),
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
    pub fn episodes_of(&self, plan: &ChunkPlan, chunks: &[usize]) -> u64 {
        let jobs: usize = chunks.iter().map(|&c| plan.chunks[c].len()).sum();
        jobs as u64 * u64::from(self.episodes)
    }

    /// Episodes the source chunks `chunks` of `plan` train.
    pub fn source_episodes_of(&self, plan: &ChunkPlan, chunks: &[usize]) -> u64 {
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
