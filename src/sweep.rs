//! Parameter sweeps: a grid over any task keys × trials per point, trained in batches through
//! `train::train`, resumable chunk by chunk and shardable over machines.
//!
//! A sweep file names a base task, the trials per point and a grid (`"game.penalty" = [0.0, 0.5]`).
//! The points are the cartesian product of the grid's value lists, keys in sorted order, the last
//! key varying fastest. Every (point, trial) pair is one job; jobs are listed point-major and cut
//! into chunks of at most `sweep.chunk_trials` jobs (fewer when memory allows fewer), a chunk never
//! mixing rule-base shapes. Each chunk is one `train::train` call, so a batched backend steps all
//! of its points in the same dispatches.
//!
//! Common random numbers: trial k of every point uses stream index k of the same seed, so the
//! points see the same start jitter and exploration noise draws and differ only in their
//! parameters. The best-point probability exploits that pairing: it resamples trial indices jointly
//! across points.
//!
//! Output directory: `sweep.json` (what is being swept, to refuse resuming a different sweep),
//! `chunks/chunk-NNNNN.csv` (the episode rows of one chunk, written atomically when it finishes,
//! so a chunk file present is a chunk done), and, once every chunk is present, `sweep.csv`,
//! `episodes.csv`, `report.md` and figures, which are computed from the chunk files alone: a
//! resumed, an uninterrupted and a merged sweep give the same bytes.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::config::{self, Task};
use crate::engine::TrialJob;
use crate::error::{Error, Result};
use crate::games::Outcome;
use crate::metrics::{self, Better, CurveSpec, Estimate, MetricsOptions, Threshold};
use crate::output::{episodes, write_atomic};
use crate::report::markdown::number;
use crate::train::{self, Backend};

pub const FORMAT: &str = "facl-sweep/1";
pub const MANIFEST: &str = "sweep.json";
pub const CHUNKS: &str = "chunks";

/// Keys the sweep itself sets (trials, episodes) or must keep shared (the seed: common random
/// numbers across points).
const RESERVED_KEYS: [&str; 3] = ["run.trials", "run.episodes", "run.seed"];

fn default_chunk_trials() -> u32 {
    256
}

/// `[sweep]`: the base task and the trials per point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSection {
    /// Task file, relative to the sweep file.
    pub base: PathBuf,
    /// Trials per point (overrides the base's `run.trials`; `--trials` overrides this).
    pub trials: u32,
    /// Most jobs (point × trial) of one batch; a chunk is the unit of resuming and sharding.
    #[serde(default = "default_chunk_trials")]
    pub chunk_trials: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    Min,
    Max,
}

/// Only points whose `metric` mean is at least `at_least` compete for best.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Requirement {
    pub metric: String,
    pub at_least: f64,
}

/// `[best]`: how the report picks the best point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BestSection {
    /// A metric key of `sweep.csv` (without `_mean`).
    pub metric: String,
    pub goal: Goal,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub require: Option<Requirement>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    pub sweep: SweepSection,
    /// Dotted task key → the values it takes.
    pub grid: BTreeMap<String, Vec<toml::Value>>,
    #[serde(default)]
    pub metrics: MetricsOptions,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<BestSection>,
}

/// One grid point: its values (in key order) and its validated task.
pub struct Point {
    pub values: Vec<toml::Value>,
    pub task: Task,
}

/// A validated sweep: every point's task, the metrics and the best-point criterion.
pub struct Sweep {
    pub file: PathBuf,
    pub spec: SweepFile,
    pub base_file: PathBuf,
    /// The base task table after the sweep's trials and the command-line overrides.
    pub base: toml::Table,
    pub keys: Vec<String>,
    pub points: Vec<Point>,
    pub trials: u32,
    pub episodes: u32,
    pub best: BestSection,
    pub metrics: Vec<MetricDef>,
}

/// A grid value as a CSV field and report text: strings bare, anything else as TOML writes it.
pub fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn value_number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The cartesian product of the value lists, the last list varying fastest.
pub fn cartesian(lists: &[Vec<toml::Value>]) -> Vec<Vec<toml::Value>> {
    lists.iter().fold(vec![Vec::new()], |points, values| {
        points
            .iter()
            .flat_map(|prefix| {
                values.iter().map(move |v| {
                    let mut point = prefix.clone();
                    point.push(v.clone());
                    point
                })
            })
            .collect()
    })
}

impl Sweep {
    /// Reads a sweep file and its base task; `edit` applies command-line overrides to the base
    /// table before the points are made from it.
    pub fn load(path: &Path, edit: &dyn Fn(&Path, &mut toml::Table) -> Result<()>) -> Result<Self> {
        let spec: SweepFile = config::deserialize(path, config::read_table(path)?)?;
        let base_file = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&spec.sweep.base);
        let mut base = config::read_table(&base_file)?;
        config::set_key(
            &mut base,
            "run.trials",
            toml::Value::Integer(i64::from(spec.sweep.trials)),
        )
        .map_err(|e| e.in_file(&base_file))?;
        edit(&base_file, &mut base)?;
        Self::build(path, spec, &base_file, base)
    }

    /// Validates a sweep from its parts (also how `facl merge` rebuilds one from `sweep.json`).
    pub fn build(
        path: &Path,
        spec: SweepFile,
        base_file: &Path,
        base: toml::Table,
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
        for (key, values) in &spec.grid {
            if RESERVED_KEYS.contains(&key.as_str()) {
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
        let mut points = Vec::new();
        for values in cartesian(&lists) {
            let mut table = base.clone();
            for (key, value) in keys.iter().zip(&values) {
                config::set_key(&mut table, key, value.clone())
                    .map_err(|e| bad(&format!("grid.\"{key}\""), e.message))?;
            }
            let task = Task::from_table(base_file, table).map_err(|e| {
                let describe = keys
                    .iter()
                    .zip(&values)
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect::<Vec<_>>()
                    .join(", ");
                let key = match &e {
                    Error::BadInput { key, .. } => keys
                        .iter()
                        .find(|k| key.starts_with(k.as_str()))
                        .map_or("grid".to_string(), |k| format!("grid.\"{k}\"")),
                    _ => "grid".to_string(),
                };
                bad(&key, format!("at the point {describe}: {e}"))
            })?;
            points.push(Point { values, task });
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
        spec.metrics
            .validate(episodes as usize)
            .map_err(|e| bad(&format!("metrics.{}", e.key), e.message))?;
        let curve = metrics::resolve_curve(first, &spec.metrics)
            .map_err(|e| bad(&format!("metrics.{}", e.key), e.message))?;
        let metric_defs = metric_defs(first, spec.metrics.window, &curve);
        let best = spec.best.clone().unwrap_or_else(|| default_best(first));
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
        Ok(Self {
            file: path.to_path_buf(),
            spec,
            base_file: base_file.to_path_buf(),
            base,
            keys,
            points,
            trials,
            episodes,
            best,
            metrics: metric_defs,
        })
    }

    /// The jobs, point-major: job `j` is trial `j % trials` of point `j / trials`.
    pub fn job_count(&self) -> usize {
        self.points.len() * self.trials as usize
    }

    pub fn job(&self, j: usize) -> TrialJob<'_> {
        let t = self.trials as usize;
        TrialJob {
            task: &self.points[j / t].task,
            trial: (j % t) as u32,
            initial: None,
            record: &[],
        }
    }

    /// What identifies this sweep's results: its file, the base task after every override, and
    /// the backend. A directory holding another identity is refused on resume and merge.
    pub fn identity(&self, backend: Backend) -> serde_json::Value {
        serde_json::json!({
            "sweep": self.spec,
            "base": self.base,
            "backend": backend,
        })
    }
}

/// Pursuit: fewest steps per escape among points that (nearly) always escape. Territory: fewest
/// steps per capture among points whose guards (nearly) always capture.
fn default_best(task: &Task) -> BestSection {
    let outcome = metrics::outcomes_of(&task.game)[0].name();
    BestSection {
        metric: format!("steps_per_{outcome}_last"),
        goal: Goal::Min,
        require: Some(Requirement {
            metric: format!("rate_{outcome}_last"),
            at_least: 0.99,
        }),
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Rate(Outcome),
    Steps,
    StepsPer(Outcome),
    Return,
    Total,
    TimeToThreshold,
}

/// One per-point metric: its `sweep.csv` key, its description, and how a trial's value is found.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricDef {
    pub key: String,
    pub name: String,
    kind: Kind,
}

impl MetricDef {
    /// Metrics that some trials may lack (no episode ended that way), reported with their count.
    fn partial(&self) -> bool {
        matches!(self.kind, Kind::StepsPer(_))
    }
}

fn metric_defs(task: &Task, w: usize, curve: &CurveSpec) -> Vec<MetricDef> {
    let def = |key: String, name: String, kind| MetricDef { key, name, kind };
    let outcomes = metrics::outcomes_of(&task.game);
    let mut defs: Vec<MetricDef> = outcomes
        .iter()
        .map(|&o| {
            def(
                format!("rate_{}_last", o.name()),
                format!("{} rate, last {w} episodes", o.name()),
                Kind::Rate(o),
            )
        })
        .collect();
    defs.push(def(
        "steps_last".into(),
        format!("steps per episode, last {w} episodes"),
        Kind::Steps,
    ));
    for &o in outcomes.iter().filter(|o| o.is_terminal()) {
        defs.push(def(
            format!("steps_per_{}_last", o.name()),
            format!("steps per {} episode, last {w} episodes", o.name()),
            Kind::StepsPer(o),
        ));
    }
    defs.push(def(
        "return_last".into(),
        format!("return of {}, last {w} episodes", task.learners[0].name),
        Kind::Return,
    ));
    defs.push(def(
        "total".into(),
        format!("area under the {} curve", curve.label),
        Kind::Total,
    ));
    defs.push(def(
        "time_to_threshold".into(),
        format!(
            "episodes until the {} curve reaches the threshold",
            curve.label
        ),
        Kind::TimeToThreshold,
    ));
    defs
}

/// `I/N`: this process runs chunk c when `c % N == I` (I from 0, as Slurm's array task ids).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let parse = |s: &str| s.trim().parse::<usize>().ok();
        match text.split_once('/').map(|(i, n)| (parse(i), parse(n))) {
            Some((Some(index), Some(count))) if count >= 1 && index < count => {
                Ok(Self { index, count })
            }
            _ => Err(format!(
                "expected I/N with 0 ≤ I < N (e.g. 0/4, as $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT), got `{text}`"
            )),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// How the sweep is cut into batches and what memory it needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub jobs: usize,
    /// Bytes of weights of the largest trial.
    pub bytes_per_trial: u64,
    pub available: Option<u64>,
    /// Trials whose weights fit in the available memory at once.
    pub fit: Option<u64>,
    /// Most trials of one batch.
    pub batch: usize,
    /// Job ranges, in order.
    pub chunks: Vec<Range<usize>>,
}

impl Sweep {
    /// Cuts the jobs into chunks of at most `chunk_trials` jobs (fewer if memory allows fewer),
    /// a new chunk wherever the rule-base shapes change. Refuses a sweep of which not even one
    /// trial fits.
    pub fn plan(&self) -> Result<Plan> {
        let jobs = self.job_count();
        let bytes = |j: usize| train::weight_bytes(&[self.job(j)]);
        let bytes_per_trial = (0..self.points.len())
            .map(|p| bytes(p * self.trials as usize))
            .max()
            .unwrap_or(0);
        let available = train::available_memory();
        // The same margin as the memory check of `train::train`.
        let fit = available.map(|a| (a / 10 * 9) / bytes_per_trial.max(1));
        if fit == Some(0) {
            return Err(Error::bad_input(
                &self.file,
                "grid",
                format!(
                    "one trial needs {:.1} MiB of weights but only {:.1} MiB of memory is available; \
                     use fewer membership functions or inputs, or a machine with more memory",
                    bytes_per_trial as f64 / (1u64 << 20) as f64,
                    available.unwrap_or(0) as f64 / (1u64 << 20) as f64
                ),
            ));
        }
        let batch = fit.map_or(self.spec.sweep.chunk_trials as u64, |f| {
            f.min(u64::from(self.spec.sweep.chunk_trials))
        }) as usize;
        let shape = |j: usize| -> Vec<usize> {
            self.job(j)
                .task
                .learners
                .iter()
                .map(|l| l.rule_base.rules)
                .collect()
        };
        let mut chunks = Vec::new();
        let mut start = 0;
        for j in 1..=jobs {
            if j == jobs || j - start == batch || shape(j) != shape(start) {
                chunks.push(start..j);
                start = j;
            }
        }
        Ok(Plan {
            jobs,
            bytes_per_trial,
            available,
            fit,
            batch,
            chunks,
        })
    }
}

impl Plan {
    /// The chunks a shard runs (all of them without one).
    pub fn shard_chunks(&self, shard: Option<Shard>) -> Vec<usize> {
        (0..self.chunks.len())
            .filter(|c| shard.is_none_or(|s| c % s.count == s.index))
            .collect()
    }

    /// The plan in words, for the terminal before a sweep starts.
    pub fn describe(&self, sweep: &Sweep, shard: Option<Shard>) -> String {
        let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
        let mine = self.shard_chunks(shard);
        let my_jobs: usize = mine.iter().map(|&c| self.chunks[c].len()).sum();
        let mut out = format!(
            "sweep: {} points × {} trials = {} trials of {} episodes",
            sweep.points.len(),
            sweep.trials,
            self.jobs,
            sweep.episodes
        );
        if let Some(s) = shard {
            let _ = write!(out, "; shard {s} runs {my_jobs} of them");
        }
        let _ = write!(
            out,
            "\nmemory: {} bytes ({:.2} MiB) of weights per trial; ",
            self.bytes_per_trial,
            mib(self.bytes_per_trial)
        );
        match (self.fit, self.available) {
            (Some(fit), Some(a)) => {
                let _ = write!(
                    out,
                    "{fit} trials fit in the {:.1} GiB available",
                    a as f64 / (1u64 << 30) as f64
                );
            }
            _ => out.push_str("available memory unknown"),
        }
        let _ = write!(
            out,
            "\nbatches: at most {} trials each (sweep.chunk_trials = {}) → {} batches{}",
            self.batch,
            sweep.spec.sweep.chunk_trials,
            self.chunks.len(),
            if shard.is_some() {
                format!(", {} in this shard", mine.len())
            } else {
                String::new()
            }
        );
        out
    }
}

/// `sweep.json`: what a directory's chunks belong to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    /// The sweep file as given (for messages; its content is in `identity`).
    pub config_file: PathBuf,
    pub base_file: PathBuf,
    pub identity: serde_json::Value,
    pub chunks: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
}

impl Manifest {
    pub fn new(sweep: &Sweep, backend: Backend, plan: &Plan, shard: Option<Shard>) -> Self {
        Self {
            format: FORMAT.into(),
            config_file: sweep.file.clone(),
            base_file: sweep.base_file.clone(),
            identity: sweep.identity(backend),
            chunks: plan.chunks.len(),
            shard,
        }
    }

    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST);
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let manifest: Self = serde_json::from_slice(&bytes)
            .map_err(|e| Error::bad_input(&path, "(file)", format!("not a sweep manifest: {e}")))?;
        if manifest.format != FORMAT {
            return Err(Error::bad_input(
                &path,
                "format",
                format!("expected `{FORMAT}`, got `{}`", manifest.format),
            ));
        }
        Ok(manifest)
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&dir.join(MANIFEST), |out| out.write_all(&json))
    }

    /// Rebuilds the sweep this manifest describes, without its original files.
    pub fn sweep(&self, dir: &Path) -> Result<Sweep> {
        let path = dir.join(MANIFEST);
        let part = |key: &str| {
            self.identity.get(key).cloned().ok_or_else(|| {
                Error::bad_input(&path, format!("identity.{key}"), "missing".to_string())
            })
        };
        let spec: SweepFile = serde_json::from_value(part("sweep")?)
            .map_err(|e| Error::bad_input(&path, "identity.sweep", e.to_string()))?;
        let base: toml::Table = serde_json::from_value(part("base")?)
            .map_err(|e| Error::bad_input(&path, "identity.base", e.to_string()))?;
        Sweep::build(&self.config_file, spec, &self.base_file, base)
    }
}

/// The first place two JSON values differ, as `path: a vs b`.
pub fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: &str,
) -> Option<String> {
    use serde_json::Value;
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(u, v, &join(k)),
                (u, v) => Some(format!(
                    "{}: {} vs {}",
                    join(k),
                    u.map_or("(absent)".into(), Value::to_string),
                    v.map_or("(absent)".into(), Value::to_string)
                )),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(u, v, &format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => Some(format!("{path}: {a} vs {b}")),
    }
}

pub fn chunk_path(dir: &Path, chunk: usize) -> PathBuf {
    dir.join(CHUNKS).join(format!("chunk-{chunk:05}.csv"))
}

/// Which chunks have their file in `dir`.
pub fn finished_chunks(dir: &Path, plan: &Plan) -> Vec<bool> {
    (0..plan.chunks.len())
        .map(|c| chunk_path(dir, c).is_file())
        .collect()
}

/// The `episodes.csv` header of a sweep: `point`, the grid keys, then a run's columns.
fn sweep_header(sweep: &Sweep) -> Vec<String> {
    let mut header = vec!["point".to_string()];
    header.extend(sweep.keys.iter().cloned());
    header.extend(episodes::header(&episodes::Condition {
        name: None,
        task: &sweep.points[0].task,
        results: &[],
    }));
    header
}

/// What one chunk's training took.
pub struct ChunkRun {
    pub chunk: usize,
    pub trials: usize,
    pub agent_steps: u64,
    pub wall: std::time::Duration,
    /// Trials stopped because they diverged, each named by its point.
    pub diverged: Vec<crate::output::run_info::DivergedTrial>,
    /// The engine that ran the chunk (never `Auto`), its adapter, and why `Auto` chose it.
    pub backend: Backend,
    pub adapter: Option<crate::engine::gpu::AdapterReport>,
    pub note: Option<String>,
}

/// Trains one chunk in one `train::train` call and writes its rows atomically.
pub fn run_chunk(
    sweep: &Sweep,
    plan: &Plan,
    chunk: usize,
    dir: &Path,
    backend: Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ChunkRun> {
    let range = plan.chunks[chunk].clone();
    let jobs: Vec<TrialJob> = range.clone().map(|j| sweep.job(j)).collect();
    let training = train::train(&jobs, backend, progress)?;
    let path = chunk_path(dir, chunk);
    let header = sweep_header(sweep);
    let t = sweep.trials as usize;
    write_atomic(&path, |out| {
        let mut writer = csv::Writer::from_writer(out);
        writer.write_record(&header)?;
        for (j, result) in range.clone().zip(&training.results) {
            let point = &sweep.points[j / t];
            let multi = point.task.learners.len() > 1;
            let mut prefix = vec![(j / t).to_string()];
            prefix.extend(point.values.iter().map(value_text));
            for e in &result.episodes {
                let mut row = prefix.clone();
                row.extend(episodes::fields(multi, result.trial, e));
                writer.write_record(&row)?;
            }
        }
        writer.flush()
    })?;
    Ok(ChunkRun {
        backend: training.backend,
        adapter: training.adapter.clone(),
        note: training.note.clone(),
        chunk,
        trials: jobs.len(),
        agent_steps: training.agent_steps(&jobs),
        wall: training.wall,
        diverged: range
            .zip(&training.results)
            .flat_map(|(j, r)| {
                crate::summary::diverged(
                    Some(&describe_point(sweep, j / t)),
                    std::slice::from_ref(r),
                )
            })
            .collect(),
    })
}

/// What the metrics read of one episode.
#[derive(Clone, Copy, Debug)]
struct EpisodeRow {
    ret: f64,
    curve: f64,
    steps: u32,
    outcome: Outcome,
}

/// Everything read back from the chunk files: the header, the rows' bytes (for `episodes.csv`)
/// and each point's trials.
pub struct Collected {
    header: String,
    body: Vec<u8>,
    /// `trials[point][trial]`: the episodes in order.
    trials: Vec<Vec<Vec<EpisodeRow>>>,
}

fn outcome_named(name: &str) -> Option<Outcome> {
    [
        Outcome::Escape,
        Outcome::Capture,
        Outcome::Reach,
        Outcome::Cap,
    ]
    .into_iter()
    .find(|o| o.name() == name)
}

/// Reads every chunk file of `dir` (all must be present).
pub fn collect(sweep: &Sweep, plan: &Plan, dir: &Path) -> Result<Collected> {
    let header_fields = sweep_header(sweep);
    let column = |name: &str| header_fields.iter().position(|h| h == name);
    let learner = &sweep.points[0].task.learners;
    let return_column = |l: usize| {
        if learner.len() > 1 {
            column(&format!("return_{}", learner[l].name))
        } else {
            column("return")
        }
    };
    let curve = metrics::resolve_curve(&sweep.points[0].task, &sweep.spec.metrics)
        .map_err(|e| e.in_file(&sweep.file))?;
    let needed = [
        column("point"),
        column("trial"),
        column("return"),
        column("steps"),
        column("outcome"),
        match curve.learner {
            Some(l) => return_column(l),
            None => column("steps"),
        },
    ];
    let [
        Some(c_point),
        Some(c_trial),
        Some(c_return),
        Some(c_steps),
        Some(c_outcome),
        Some(c_curve),
    ] = needed
    else {
        return Err(Error::Run(
            "episodes.csv header lacks a needed column".into(),
        ));
    };
    let mut header = String::new();
    let mut body = Vec::new();
    let mut trials = vec![
        vec![Vec::with_capacity(sweep.episodes as usize); sweep.trials as usize];
        sweep.points.len()
    ];
    for chunk in 0..plan.chunks.len() {
        let path = chunk_path(dir, chunk);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let (first, rest) = text.split_once('\n').unwrap_or((&text, ""));
        if header.is_empty() {
            header = first.to_string();
        } else if first != header {
            return Err(Error::bad_input(
                &path,
                "(header)",
                "columns differ from the other chunks",
            ));
        }
        body.extend_from_slice(rest.as_bytes());
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(text.as_bytes());
        for record in reader.records() {
            let record = record.map_err(|e| Error::bad_input(&path, "(row)", e.to_string()))?;
            let field = |c: usize| record.get(c).unwrap_or("");
            let bad = |c: usize| {
                Error::bad_input(
                    &path,
                    header_fields[c].clone(),
                    format!("unreadable value `{}`", field(c)),
                )
            };
            let number = |c: usize| field(c).parse::<f64>().map_err(|_| bad(c));
            let point: usize = field(c_point).parse().map_err(|_| bad(c_point))?;
            let trial: usize = field(c_trial).parse().map_err(|_| bad(c_trial))?;
            let slot = trials
                .get_mut(point)
                .and_then(|p| p.get_mut(trial))
                .ok_or_else(|| bad(c_point))?;
            slot.push(EpisodeRow {
                ret: number(c_return)?,
                curve: number(c_curve)?,
                steps: field(c_steps).parse().map_err(|_| bad(c_steps))?,
                outcome: outcome_named(field(c_outcome)).ok_or_else(|| bad(c_outcome))?,
            });
        }
    }
    Ok(Collected {
        header,
        body,
        trials,
    })
}

/// One point's statistics: each metric's estimate, and its per-trial values (by trial index,
/// `None` where a trial diverged or has no value) for the paired best-point bootstrap.
#[derive(Clone, Debug, PartialEq)]
pub struct PointStats {
    pub complete: usize,
    pub diverged: usize,
    pub threshold: f64,
    pub reached: usize,
    pub estimates: Vec<Option<Estimate>>,
    pub per_trial: Vec<Vec<Option<f64>>>,
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// The statistics of every point from the collected episodes.
pub fn statistics(sweep: &Sweep, collected: &Collected) -> Result<Vec<PointStats>> {
    let options = &sweep.spec.metrics;
    let curve = metrics::resolve_curve(&sweep.points[0].task, options)
        .map_err(|e| e.in_file(&sweep.file))?;
    let (w, episodes) = (options.window, sweep.episodes as usize);
    let last = episodes - w..episodes;
    Ok(collected
        .trials
        .iter()
        .map(|trials| {
            let complete: Vec<Option<&Vec<EpisodeRow>>> = trials
                .iter()
                .map(|t| (t.len() == episodes).then_some(t))
                .collect();
            let curves: Vec<Vec<f64>> = complete
                .iter()
                .flatten()
                .map(|t| t.iter().map(|e| e.curve).collect())
                .collect();
            // A fraction threshold is the point's own way from its initial to its final level:
            // how fast a point learns what it learns.
            let threshold = match options.threshold {
                Threshold::Value(v) => v,
                Threshold::Fraction(_) if curves.is_empty() => f64::NAN,
                Threshold::Fraction(f) => {
                    let level = |m: fn(&[f64], usize) -> f64| {
                        mean(&curves.iter().map(|c| m(c, w)).collect::<Vec<_>>())
                    };
                    let initial = level(metrics::initial_performance);
                    initial + f * (level(metrics::asymptotic_performance) - initial)
                }
            };
            let reach = |c: &[f64]| {
                metrics::time_to_threshold(c, options.smoothing, threshold, curve.better)
            };
            let value = |kind: Kind, t: &[EpisodeRow]| -> Option<f64> {
                let window = &t[last.clone()];
                let curve_values = || t.iter().map(|e| e.curve).collect::<Vec<_>>();
                match kind {
                    Kind::Rate(o) => {
                        Some(window.iter().filter(|e| e.outcome == o).count() as f64 / w as f64)
                    }
                    Kind::Steps => Some(mean(
                        &window
                            .iter()
                            .map(|e| f64::from(e.steps))
                            .collect::<Vec<_>>(),
                    )),
                    Kind::StepsPer(o) => {
                        let steps: Vec<f64> = window
                            .iter()
                            .filter(|e| e.outcome == o)
                            .map(|e| f64::from(e.steps))
                            .collect();
                        (!steps.is_empty()).then(|| mean(&steps))
                    }
                    Kind::Return => Some(mean(&window.iter().map(|e| e.ret).collect::<Vec<_>>())),
                    Kind::Total => Some(metrics::total_reward(&curve_values())),
                    Kind::TimeToThreshold => {
                        Some(reach(&curve_values()).unwrap_or(episodes) as f64)
                    }
                }
            };
            let per_trial: Vec<Vec<Option<f64>>> = sweep
                .metrics
                .iter()
                .map(|m| {
                    complete
                        .iter()
                        .map(|t| t.and_then(|t| value(m.kind, t)))
                        .collect()
                })
                .collect();
            let estimates = per_trial
                .iter()
                .map(|values| {
                    let present: Vec<f64> = values.iter().flatten().copied().collect();
                    metrics::bootstrap_mean(&present, options)
                })
                .collect();
            PointStats {
                complete: curves.len(),
                diverged: trials.len() - curves.len(),
                threshold,
                reached: curves.iter().filter(|c| reach(c).is_some()).count(),
                estimates,
                per_trial,
            }
        })
        .collect())
}

/// `sweep.csv`: one row per point.
pub fn sweep_csv(sweep: &Sweep, stats: &[PointStats]) -> Result<Vec<u8>> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = sweep.keys.clone();
    header.extend(["trials", "diverged", "threshold", "threshold_reached"].map(String::from));
    for m in &sweep.metrics {
        for part in ["mean", "lo", "hi"] {
            header.push(format!("{}_{part}", m.key));
        }
        if m.partial() {
            header.push(format!("{}_n", m.key));
        }
    }
    let csv_error = |e: csv::Error| Error::Run(format!("sweep.csv: {e}"));
    writer.write_record(&header).map_err(csv_error)?;
    for (point, s) in sweep.points.iter().zip(stats) {
        let mut row: Vec<String> = point.values.iter().map(value_text).collect();
        row.extend([
            s.complete.to_string(),
            s.diverged.to_string(),
            s.threshold.to_string(),
            s.reached.to_string(),
        ]);
        for (m, e) in sweep.metrics.iter().zip(&s.estimates) {
            match e {
                Some(e) => row.extend([e.mean, e.lo, e.hi].map(|v| v.to_string())),
                None => row.extend(["", "", ""].map(String::from)),
            }
            if m.partial() {
                row.push(e.map_or(0, |e| e.n).to_string());
            }
        }
        writer.write_record(&row).map_err(csv_error)?;
    }
    writer
        .into_inner()
        .map_err(|e| Error::Run(format!("sweep.csv: {e}")))
}

/// The best point and how sure the choice is.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// Points meeting the requirement with a value of the metric.
    pub eligible: Vec<usize>,
    pub best: Option<usize>,
    /// How often each eligible point is best when trials are resampled (jointly across points),
    /// in the order of `eligible`.
    pub probability: Vec<f64>,
    /// Eligible points whose interval of the metric overlaps the best one's.
    pub overlapping: Vec<usize>,
}

pub fn metric_index(sweep: &Sweep, key: &str) -> usize {
    sweep
        .metrics
        .iter()
        .position(|m| m.key == key)
        .expect("metric keys are checked when the sweep is built")
}

/// Picks the best point by `sweep.best`. The probability that it is best is a paired bootstrap:
/// each resample draws trial indices with replacement and uses the same indices at every point
/// (trial k shares its random numbers across points), then finds the best eligible point by the
/// resampled means; eligibility itself is fixed by the full-sample means.
pub fn choose(sweep: &Sweep, stats: &[PointStats]) -> Choice {
    let best = &sweep.best;
    let m = metric_index(sweep, &best.metric);
    let sign = if best.goal == Goal::Min { -1.0 } else { 1.0 };
    let eligible: Vec<usize> = (0..stats.len())
        .filter(|&p| stats[p].estimates[m].is_some())
        .filter(|&p| {
            best.require.as_ref().is_none_or(|r| {
                stats[p].estimates[metric_index(sweep, &r.metric)]
                    .is_some_and(|e| e.mean >= r.at_least)
            })
        })
        .collect();
    let score = |p: usize| sign * stats[p].estimates[m].map_or(f64::NAN, |e| e.mean);
    let chosen = eligible
        .iter()
        .copied()
        .max_by(|&a, &b| score(a).total_cmp(&score(b)).then(b.cmp(&a)));
    let trials = sweep.trials as usize;
    let options = &sweep.spec.metrics;
    let mut wins = vec![0usize; eligible.len()];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let mut picks = vec![0usize; trials];
    for _ in 0..options.resamples {
        for k in picks.iter_mut() {
            *k = rng.random_range(0..trials);
        }
        let resampled = |p: usize| {
            let values: Vec<f64> = picks
                .iter()
                .filter_map(|&k| stats[p].per_trial[m][k])
                .collect();
            if values.is_empty() {
                f64::NEG_INFINITY
            } else {
                sign * mean(&values)
            }
        };
        let scores: Vec<f64> = eligible.iter().map(|&p| resampled(p)).collect();
        if let Some(winner) = (0..eligible.len())
            .filter(|&i| scores[i] > f64::NEG_INFINITY)
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
        {
            wins[winner] += 1;
        }
    }
    let probability = wins
        .iter()
        .map(|&w| w as f64 / options.resamples as f64)
        .collect();
    let overlapping = match chosen.and_then(|b| stats[b].estimates[m]) {
        Some(b) => eligible
            .iter()
            .copied()
            .filter(|&p| Some(p) != chosen)
            .filter(|&p| stats[p].estimates[m].is_some_and(|e| e.lo <= b.hi && e.hi >= b.lo))
            .collect(),
        None => Vec::new(),
    };
    Choice {
        eligible,
        best: chosen,
        probability,
        overlapping,
    }
}

/// `key = value, …` of a point.
pub fn describe_point(sweep: &Sweep, p: usize) -> String {
    sweep
        .keys
        .iter()
        .zip(&sweep.points[p].values)
        .map(|(k, v)| format!("{k} = {}", value_text(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A point's grid values as numbers, when every value of that key is a number.
pub fn numeric_axis(sweep: &Sweep, key: usize) -> Option<Vec<f64>> {
    sweep.spec.grid[&sweep.keys[key]]
        .iter()
        .map(value_number)
        .collect()
}

/// The orientation of a best metric, for readers of the report.
pub fn goal_better(goal: Goal) -> Better {
    match goal {
        Goal::Min => Better::Lower,
        Goal::Max => Better::Higher,
    }
}

/// Writes `sweep.csv` and `episodes.csv` from the chunk files; returns the statistics and choice.
pub fn write_results(sweep: &Sweep, plan: &Plan, dir: &Path) -> Result<(Vec<PointStats>, Choice)> {
    let collected = collect(sweep, plan, dir)?;
    let stats = statistics(sweep, &collected)?;
    let table = sweep_csv(sweep, &stats)?;
    write_atomic(&dir.join("sweep.csv"), |out| out.write_all(&table))?;
    write_atomic(&dir.join("episodes.csv"), |out| {
        out.write_all(collected.header.as_bytes())?;
        out.write_all(b"\n")?;
        out.write_all(&collected.body)
    })?;
    let choice = choose(sweep, &stats);
    Ok((stats, choice))
}

/// How a sweep starts in its directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new sweep; an existing non-empty directory is refused unless `force`.
    Fresh { force: bool },
    /// Continue the sweep the directory holds, which must be this one.
    Resume,
}

/// Makes `dir` ready for `manifest`'s chunks: a fresh start writes the manifest (clearing the
/// chunks of an overwritten sweep); a resume checks that the directory holds the same sweep and
/// names the first difference when it does not.
pub fn open_dir(dir: &Path, manifest: &Manifest, start: Start) -> Result<()> {
    let manifest_path = dir.join(MANIFEST);
    match start {
        // Nothing to resume yet (e.g. a requeued job that never started): start fresh.
        Start::Resume if !manifest_path.is_file() => {
            crate::output::prepare_dir(dir, false).map_err(|_| {
                Error::bad_input(
                    dir,
                    "--resume",
                    format!("holds files but no {MANIFEST}: not a sweep directory"),
                )
            })?;
        }
        Start::Resume => {
            let existing = Manifest::load(dir)?;
            check_same(&manifest_path, &existing, manifest)?;
            remove_partial_chunks(&dir.join(CHUNKS))?;
            if existing.shard != manifest.shard {
                let show = |s: Option<Shard>| s.map_or("none".to_string(), |s| s.to_string());
                return Err(Error::bad_input(
                    &manifest_path,
                    "shard",
                    format!(
                        "the directory holds shard {}, this command runs shard {}",
                        show(existing.shard),
                        show(manifest.shard)
                    ),
                ));
            }
        }
        Start::Fresh { force } => {
            if manifest_path.is_file() && !force {
                return Err(Error::bad_input(
                    dir,
                    "--out",
                    "holds a sweep already: pass --resume to continue it or --force to start over",
                ));
            }
            crate::output::prepare_dir(dir, force)?;
            let chunks = dir.join(CHUNKS);
            if chunks.exists() {
                std::fs::remove_dir_all(&chunks).map_err(|e| Error::io(&chunks, e))?;
            }
        }
    }
    let chunks = dir.join(CHUNKS);
    std::fs::create_dir_all(&chunks).map_err(|e| Error::io(&chunks, e))?;
    manifest.save(dir)
}

/// Refuses `theirs` (read from `path`) unless it describes the same sweep as `ours`.
pub fn check_same(path: &Path, theirs: &Manifest, ours: &Manifest) -> Result<()> {
    match first_difference(&theirs.identity, &ours.identity, "") {
        None if theirs.chunks == ours.chunks => Ok(()),
        None => Err(Error::bad_input(
            path,
            "chunks",
            format!(
                "{} chunks there, {} here (available memory changed the batch size); \
                 lower sweep.chunk_trials so the batches agree",
                theirs.chunks, ours.chunks
            ),
        )),
        Some(difference) => Err(Error::bad_input(
            path,
            "identity",
            format!(
                "holds a different sweep configuration: {difference} (there vs here); \
                 use another --out, or the same configuration and overrides"
            ),
        )),
    }
}

/// Runs `chunks` (skipping those already written) one batch each; `finished` hears of each.
pub fn run_chunks(
    sweep: &Sweep,
    plan: &Plan,
    dir: &Path,
    backend: Backend,
    chunks: &[usize],
    progress: &(dyn Fn(u64) + Sync),
    finished: &mut dyn FnMut(&ChunkRun),
) -> Result<()> {
    for &chunk in chunks {
        if chunk_path(dir, chunk).is_file() {
            continue;
        }
        let run = run_chunk(sweep, plan, chunk, dir, backend, progress)?;
        finished(&run);
    }
    Ok(())
}

/// Draws the figures: each main metric against the parameter (one key), heatmaps of the best
/// and required metrics (two keys); nothing for more keys. Returns (file, caption) pairs.
pub fn figures(
    sweep: &Sweep,
    stats: &[PointStats],
    choice: &Choice,
    dir: &Path,
) -> Result<Vec<(String, String)>> {
    use crate::report::plots;
    let mut shown = vec![sweep.best.metric.clone()];
    if let Some(r) = &sweep.best.require {
        shown.push(r.metric.clone());
    }
    for key in ["steps_last", "return_last"] {
        if !shown.iter().any(|k| k == key) {
            shown.push(key.to_string());
        }
    }
    let name = |key: &str| sweep.metrics[metric_index(sweep, key)].name.clone();
    let ticks = |k: usize| -> Vec<String> {
        sweep.spec.grid[&sweep.keys[k]]
            .iter()
            .map(value_text)
            .collect()
    };
    let mut out = Vec::new();
    match sweep.keys.len() {
        1 => {
            let numeric = numeric_axis(sweep, 0);
            let x = |p: usize| numeric.as_ref().map_or(p as f64, |xs| xs[p]);
            let panels: Vec<plots::IntervalPanel> = shown
                .iter()
                .map(|key| {
                    let m = metric_index(sweep, key);
                    plots::IntervalPanel {
                        y_label: name(key),
                        points: (0..stats.len())
                            .filter_map(|p| stats[p].estimates[m].map(|e| (x(p), e)))
                            .collect(),
                    }
                })
                .collect();
            let tick_names = ticks(0);
            let file = "sweep.png".to_string();
            let percent = sweep.spec.metrics.confidence * 100.0;
            plots::metric_vs_parameter(
                &dir.join(&file),
                &format!(
                    "{} trials per point: mean and {percent:.0}% bootstrap interval (ring: best point)",
                    sweep.trials
                ),
                &sweep.keys[0],
                numeric.is_none().then_some(tick_names.as_slice()),
                &panels,
                choice.best.map(x),
                2,
            )?;
            out.push((
                file,
                format!(
                    "Per-point metrics against {} with {percent:.0}% intervals",
                    sweep.keys[0]
                ),
            ));
        }
        2 => {
            let (xs, ys) = (ticks(1), ticks(0));
            for key in shown.iter().take(2) {
                let m = metric_index(sweep, key);
                // Points are key-0-major: row r holds the points of the r-th value of key 0.
                let values: Vec<Vec<Option<f64>>> = stats
                    .chunks(xs.len())
                    .map(|row| row.iter().map(|s| s.estimates[m].map(|e| e.mean)).collect())
                    .collect();
                let file = format!("heatmap_{key}.png");
                plots::heatmap(
                    &dir.join(&file),
                    &format!("{}: mean over {} trials", name(key), sweep.trials),
                    (&sweep.keys[1], &xs),
                    (&sweep.keys[0], &ys),
                    &values,
                )?;
                out.push((file, format!("Mean {} per point", name(key))));
            }
        }
        _ => {}
    }
    Ok(out)
}

fn estimate_text(e: Option<Estimate>) -> String {
    e.map_or("—".into(), |e| {
        format!("{} [{}, {}]", number(e.mean), number(e.lo), number(e.hi))
    })
}

/// `report.md`: the setup, the criterion, the best point and how sure it is, a table of the
/// points and the figures. It holds no timings, so resumed, sharded and whole runs agree.
pub fn report_markdown(
    sweep: &Sweep,
    stats: &[PointStats],
    choice: &Choice,
    figures: &[(String, String)],
) -> String {
    let options = &sweep.spec.metrics;
    let percent = options.confidence * 100.0;
    let w = options.window;
    let mut out = String::new();
    let _ = writeln!(out, "# Sweep: {}\n", sweep.file.display());
    let run = sweep.points[0].task.run();
    let _ = writeln!(
        out,
        "Base task `{}`; {} points ({}); {} trials per point, {} episodes each; seed {}.\n",
        sweep.spec.sweep.base.display(),
        sweep.points.len(),
        sweep
            .keys
            .iter()
            .map(|k| format!(
                "`{k}` ∈ {{{}}}",
                sweep.spec.grid[k]
                    .iter()
                    .map(value_text)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
            .collect::<Vec<_>>()
            .join(" × "),
        sweep.trials,
        sweep.episodes,
        run.seed
    );
    let _ = writeln!(
        out,
        "Common random numbers: trial k of every point uses stream index k of seed {}, so all points \
         see the same start jitter and exploration noise draws and differ only in their parameters.\n",
        run.seed
    );
    let _ = writeln!(
        out,
        "Intervals are {percent:.0}% percentile-bootstrap intervals of the mean over trials \
         ({} resamples, seed {}); diverged trials are left out.\n",
        options.resamples, options.seed
    );
    let best = &sweep.best;
    let m = metric_index(sweep, &best.metric);
    let metric_name = &sweep.metrics[m].name;
    let requirement = best.require.as_ref().map_or(String::new(), |r| {
        format!(
            ", among points whose mean {} is at least {}",
            sweep.metrics[metric_index(sweep, &r.metric)].name,
            r.at_least
        )
    });
    let _ = writeln!(out, "## Best point\n");
    let _ = writeln!(
        out,
        "Criterion: {} `{}` ({metric_name}){requirement}.\n",
        match best.goal {
            Goal::Min => "lowest mean",
            Goal::Max => "highest mean",
        },
        best.metric
    );
    match choice.best {
        None => {
            let _ = writeln!(out, "No point meets the criterion.\n");
        }
        Some(b) => {
            let position = choice
                .eligible
                .iter()
                .position(|&p| p == b)
                .expect("eligible");
            let _ = writeln!(
                out,
                "**{}**: {metric_name} {}.\n",
                describe_point(sweep, b),
                estimate_text(stats[b].estimates[m])
            );
            let _ = writeln!(
                out,
                "How sure: it is best in {:.1}% of {} paired bootstrap resamples (trial indices drawn \
                 jointly for all points; {} of {} points eligible).",
                100.0 * choice.probability[position],
                options.resamples,
                choice.eligible.len(),
                sweep.points.len()
            );
            let mut rivals: Vec<(usize, f64)> = choice
                .eligible
                .iter()
                .zip(&choice.probability)
                .filter(|&(&p, &q)| p != b && q > 0.0)
                .map(|(&p, &q)| (p, q))
                .collect();
            rivals.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            for (p, q) in rivals.iter().take(5) {
                let _ = writeln!(
                    out,
                    "- {}: best in {:.1}%",
                    describe_point(sweep, *p),
                    100.0 * q
                );
            }
            if choice.overlapping.is_empty() {
                let _ = writeln!(
                    out,
                    "\nNo other eligible point's interval overlaps the best one's."
                );
            } else {
                let _ = writeln!(
                    out,
                    "\nEligible points whose interval overlaps the best one's: {}.",
                    choice
                        .overlapping
                        .iter()
                        .map(|&p| format!(
                            "{} ({})",
                            describe_point(sweep, p),
                            estimate_text(stats[p].estimates[m])
                        ))
                        .collect::<Vec<_>>()
                        .join("; ")
                );
            }
            let _ = writeln!(out);
        }
    }
    let _ = writeln!(out, "## Points\n");
    let mut shown: Vec<usize> = vec![m];
    if let Some(r) = &best.require {
        shown.push(metric_index(sweep, &r.metric));
    }
    for key in ["steps_last", "return_last"] {
        let i = metric_index(sweep, key);
        if !shown.contains(&i) {
            shown.push(i);
        }
    }
    let mut header: Vec<String> = sweep.keys.iter().map(|k| format!("`{k}`")).collect();
    header.extend(shown.iter().map(|&i| sweep.metrics[i].name.clone()));
    header.push("trials (diverged)".into());
    let _ = writeln!(out, "| {} |", header.join(" | "));
    let _ = writeln!(out, "|{}", "---|".repeat(header.len()));
    for (p, s) in stats.iter().enumerate() {
        let mut cells: Vec<String> = sweep.points[p].values.iter().map(value_text).collect();
        cells.extend(shown.iter().map(|&i| estimate_text(s.estimates[i])));
        cells.push(format!("{} ({})", s.complete, s.diverged));
        if Some(p) == choice.best {
            cells[0] = format!("**{}**", cells[0]);
        }
        let _ = writeln!(out, "| {} |", cells.join(" | "));
    }
    let _ = writeln!(
        out,
        "\nEvery metric with its interval is in `sweep.csv` (windows: the last {w} episodes); \
         every episode, with the point's parameters as columns, in `episodes.csv`."
    );
    if sweep.keys.len() > 2 {
        let _ = writeln!(
            out,
            "\nNo figure: a sweep over {} keys has no single line or heatmap; plot `sweep.csv`.",
            sweep.keys.len()
        );
    }
    if !figures.is_empty() {
        let _ = writeln!(out, "\n## Figures\n");
        for (file, caption) in figures {
            let _ = writeln!(out, "![{caption}]({file})\n\n*{caption}*\n");
        }
    }
    out
}

/// Writes every result of a complete sweep directory: tables, figures and the report.
pub fn finish(sweep: &Sweep, plan: &Plan, dir: &Path) -> Result<(Vec<PointStats>, Choice)> {
    let (stats, choice) = write_results(sweep, plan, dir)?;
    let drawn = figures(sweep, &stats, &choice, dir)?;
    let text = report_markdown(sweep, &stats, &choice, &drawn);
    write_atomic(&dir.join("report.md"), |out| out.write_all(text.as_bytes()))?;
    Ok((stats, choice))
}

/// Combines shard directories into `out`: every directory must hold the same sweep, and together
/// they must hold every chunk (a chunk found twice must be the same bytes).
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<(Sweep, Plan)> {
    let Some(first) = dirs.first() else {
        return Err(Error::bad_input(
            Path::new("."),
            "DIR",
            "name at least one directory",
        ));
    };
    if dirs.iter().any(|d| same_dir(d, out)) {
        return Err(Error::bad_input(
            out,
            "--out",
            "is one of the directories being merged; name a new directory",
        ));
    }
    let manifest = Manifest::load(first)?;
    let mut sources: Vec<Option<PathBuf>> = vec![None; manifest.chunks];
    for dir in dirs {
        let theirs = Manifest::load(dir)?;
        check_same(&dir.join(MANIFEST), &theirs, &manifest)?;
        for (chunk, source) in sources.iter_mut().enumerate() {
            let path = chunk_path(dir, chunk);
            if !path.is_file() {
                continue;
            }
            match source {
                Some(earlier) => {
                    let same = std::fs::read(&path).map_err(|e| Error::io(&path, e))?
                        == std::fs::read(&*earlier).map_err(|e| Error::io(earlier, e))?;
                    if !same {
                        return Err(Error::bad_input(
                            &path,
                            "(chunk)",
                            format!("differs from {} of the same chunk", earlier.display()),
                        ));
                    }
                }
                None => *source = Some(path),
            }
        }
    }
    let missing: Vec<String> = sources
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(c, _)| c.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(Error::bad_input(
            first,
            "chunks",
            format!(
                "the directories lack chunks {} of {}; run the missing shards (or --resume them) first",
                missing.join(", "),
                manifest.chunks
            ),
        ));
    }
    let sweep = manifest.sweep(first)?;
    let plan = sweep.plan()?;
    let merged = Manifest {
        shard: None,
        ..manifest.clone()
    };
    if plan.chunks.len() != manifest.chunks {
        return Err(Error::bad_input(
            &first.join(MANIFEST),
            "chunks",
            format!(
                "{} chunks there, {} on this machine (available memory changed the batch size); \
                 lower sweep.chunk_trials",
                manifest.chunks,
                plan.chunks.len()
            ),
        ));
    }
    open_dir(out, &merged, Start::Fresh { force })?;
    for (chunk, source) in sources.iter().enumerate() {
        let source = source.as_ref().expect("checked above");
        let bytes = std::fs::read(source).map_err(|e| Error::io(source, e))?;
        write_atomic(&chunk_path(out, chunk), |w| w.write_all(&bytes))?;
    }
    Ok((sweep, plan))
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Removes the temporary files of chunks a killed sweep was writing (never a finished chunk).
fn remove_partial_chunks(chunks: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(chunks) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let partial = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("chunk-") && n.contains(".tmp-"));
        if partial {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}
