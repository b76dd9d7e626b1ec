//! Training chunks and reading them back: a chunk is one stage of batched training, checkpointed
//! and resumed as a run is (`checkpoint::train_stage`), whose episode rows (or, for a source
//! chunk, final weights) are written atomically when it finishes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::grid::{describe_point, value_text};
use super::plan::ChunkPlan;
use super::{CHUNKS, Sweep};
use crate::checkpoint::{self, Checkpoints};
use crate::engine::gpu::GpuOptions;
use crate::engine::{LearnerWeights, StartWeights, TrialJob, TrialResult};
use crate::error::{Error, Result};
use crate::experiment::{Condition, Transferred};
use crate::output::run_info::DivergedTrial;
use crate::output::weights::{self, WeightReader};
use crate::output::{episodes, write_atomic};
use crate::study::Cells;
use crate::train::{self, Backend};

pub fn chunk_path(dir: &Path, chunk: usize) -> PathBuf {
    dir.join(CHUNKS).join(format!("chunk-{chunk:05}.csv"))
}

/// The final weights of a source chunk's trials, in source job order.
pub fn source_path(dir: &Path, chunk: usize) -> PathBuf {
    dir.join(CHUNKS)
        .join(format!("source-{chunk:05}.safetensors"))
}

/// `chunks/index.json`: what each finished chunk file is, written after the file (the commit
/// point of a chunk), so that a file cut short, copied over another chunk's or brought from
/// another sweep is told from a finished chunk: its sweep, stage, chunk, rows and SHA-256.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ChunkIndex {
    /// SHA-256 of the sweep's identity (`sweep.json`'s `identity`).
    pub sweep: String,
    /// Each finished chunk file, by file name.
    pub files: BTreeMap<String, ChunkEntry>,
}

/// One finished chunk file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChunkEntry {
    pub stage: ChunkKind,
    pub chunk: usize,
    /// Episode rows of a target chunk; trials of a source chunk.
    pub rows: u64,
    pub bytes: u64,
    pub sha256: String,
}

/// What a chunk's file in a directory is.
#[derive(Clone, Debug, PartialEq)]
pub enum ChunkState {
    /// The finished chunk, as its index entry says.
    Done,
    /// No file, or a file the index does not list (a kill before the index was written).
    Absent,
    /// A file that is not the finished chunk: why.
    Bad(String),
}

const INDEX: &str = "index.json";

/// The SHA-256 of `bytes`, in hex.
pub fn sha256(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    format!("{:x}", Sha256::digest(bytes))
}

impl ChunkIndex {
    /// An index of no chunks of the sweep `sweep`.
    pub fn new(sweep: &str) -> Self {
        Self {
            sweep: sweep.to_string(),
            files: BTreeMap::new(),
        }
    }

    /// The index of `dir`'s chunks for the sweep `sweep` (an identity's SHA-256): empty where
    /// there is none; an index of another sweep lists nothing of this one.
    pub fn load(dir: &Path, sweep: &str) -> Result<Self> {
        let path = dir.join(CHUNKS).join(INDEX);
        let empty = Self::new(sweep);
        let bytes = match std::fs::read(&path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(empty),
            Err(e) => return Err(Error::io(&path, e)),
        };
        let index: Self = serde_json::from_slice(&bytes).map_err(|e| {
            Error::bad_input(
                &path,
                crate::error::WHOLE_FILE,
                format!("not a chunk index: {e}"),
            )
        })?;
        Ok(if index.sweep == sweep { index } else { empty })
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&dir.join(CHUNKS).join(INDEX), |out| out.write_all(&json))
    }

    /// Lists the chunk file just written at `path` (the commit of the chunk), of `trials`
    /// trials.
    fn add(
        &mut self,
        dir: &Path,
        path: &Path,
        (stage, chunk): (ChunkKind, usize),
        trials: usize,
    ) -> Result<()> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let entry = ChunkEntry {
            stage,
            chunk,
            rows: match stage {
                ChunkKind::Target => csv_rows(&bytes),
                ChunkKind::Source => trials as u64,
            },
            bytes: bytes.len() as u64,
            sha256: sha256(&bytes),
        };
        self.files.insert(file_name(path), entry);
        self.save(dir)
    }

    /// What the file at `path` is, against its entry: the chunk `chunk` of `stage`.
    pub fn state(&self, path: &Path, stage: ChunkKind, chunk: usize) -> ChunkState {
        let Some(entry) = self.files.get(&file_name(path)) else {
            return ChunkState::Absent;
        };
        let bytes = match std::fs::read(path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return ChunkState::Absent,
            Err(e) => return ChunkState::Bad(format!("cannot be read: {e}")),
        };
        if (entry.stage, entry.chunk) != (stage, chunk) {
            return ChunkState::Bad(format!(
                "the index lists it as {:?} chunk {}",
                entry.stage, entry.chunk
            ));
        }
        if bytes.len() as u64 != entry.bytes || sha256(&bytes) != entry.sha256 {
            let rows = match stage {
                ChunkKind::Target => format!(" and {} of {} rows", csv_rows(&bytes), entry.rows),
                ChunkKind::Source => String::new(),
            };
            return ChunkState::Bad(format!(
                "its bytes differ from those the chunk was written with ({} of {} bytes{rows}; \
                 cut short, changed, or another chunk's file copied over it)",
                bytes.len(),
                entry.bytes,
            ));
        }
        ChunkState::Done
    }

    /// The entry of the file at `path`, for a merged index.
    pub fn entry(&self, path: &Path) -> Option<&ChunkEntry> {
        self.files.get(&file_name(path))
    }

    /// Adds an entry checked in another directory (`facl merge`) and saves the index in `dir`.
    pub fn adopt(&mut self, dir: &Path, path: &Path, entry: ChunkEntry) -> Result<()> {
        self.files.insert(file_name(path), entry);
        self.save(dir)
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned())
}

/// Episode rows of a target chunk's CSV: its lines after the header.
fn csv_rows(bytes: &[u8]) -> u64 {
    (bytes.iter().filter(|&&b| b == b'\n').count() as u64).saturating_sub(1)
}

/// The state of every chunk of `plan` in `dir`.
pub fn chunk_states(dir: &Path, plan: &ChunkPlan, index: &ChunkIndex) -> Vec<ChunkState> {
    (0..plan.chunks.len())
        .map(|c| index.state(&chunk_path(dir, c), ChunkKind::Target, c))
        .collect()
}

/// Renames every chunk file of `dir` that is not the finished chunk it is named for (cut short,
/// copied over, of another sweep) to `<name>.rejected`, so that it is run again and nothing is
/// lost; returns a line about each.
pub fn set_aside_bad_chunks(
    dir: &Path,
    plan: &ChunkPlan,
    index: &ChunkIndex,
) -> Result<Vec<String>> {
    let files = (0..plan.chunks.len())
        .map(|c| (chunk_path(dir, c), ChunkKind::Target, c))
        .chain((0..plan.source_chunks.len()).map(|c| (source_path(dir, c), ChunkKind::Source, c)));
    let mut lines = Vec::new();
    for (path, stage, chunk) in files {
        if let ChunkState::Bad(why) = index.state(&path, stage, chunk) {
            let aside = path.with_extension(format!(
                "{}.rejected",
                path.extension().and_then(|e| e.to_str()).unwrap_or("")
            ));
            std::fs::rename(&path, &aside).map_err(|e| Error::io(&path, e))?;
            lines.push(format!(
                "{} is not the finished chunk: {why}; it is kept as {} and the chunk runs again",
                path.display(),
                aside.display()
            ));
        }
    }
    Ok(lines)
}

/// The source chunks that `chunks` start from and `dir` lacks, in order.
pub fn sources_to_run(
    sweep: &Sweep,
    plan: &ChunkPlan,
    dir: &Path,
    index: &ChunkIndex,
    chunks: &[usize],
) -> Vec<usize> {
    let mut needed: Vec<usize> = chunks
        .iter()
        .flat_map(|&c| plan.sources_needed(sweep, c))
        .filter(|&s| index.state(&source_path(dir, s), ChunkKind::Source, s) != ChunkState::Done)
        .collect();
    needed.sort_unstable();
    needed.dedup();
    needed
}

/// The `episodes.csv` header of a sweep: `point`, the grid keys, then a run's columns (with
/// `condition` first for an experiment sweep).
pub fn sweep_header(sweep: &Sweep) -> Vec<String> {
    let mut header = vec!["point".to_string()];
    header.extend(sweep.keys.iter().cloned());
    header.extend(episodes::header(&episodes::ConditionRows {
        name: sweep.experiment.as_ref().map(|_| "condition"),
        task: &sweep.points[0].task,
        results: &[],
    }));
    header
}

/// Which stage a chunk belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChunkKind {
    /// Source runs of an experiment sweep.
    Source,
    /// The sweep's own jobs: a task's trials, or an experiment's target trials.
    Target,
}

/// What one chunk's training took.
pub struct ChunkRun {
    pub stage: ChunkKind,
    pub episodes: u64,
    pub agent_steps: u64,
    /// Trials stopped because they diverged, each named by its point (or source).
    pub diverged: Vec<DivergedTrial>,
    /// The engine that ran the chunk (never `Auto`), its adapter, and why `Auto` chose it.
    pub backend: Backend,
    pub adapter: Option<crate::engine::gpu::AdapterReport>,
    pub note: Option<String>,
}

impl ChunkRun {
    fn new(
        stage: ChunkKind,
        jobs: &[TrialJob],
        training: &train::Training,
        name: &dyn Fn(usize) -> String,
    ) -> Self {
        Self {
            stage,
            episodes: training
                .results
                .iter()
                .map(|r| r.episodes.len() as u64)
                .sum(),
            agent_steps: training.agent_steps(jobs),
            diverged: training
                .results
                .iter()
                .enumerate()
                .flat_map(|(i, r)| {
                    crate::summary::diverged(Some(&name(i)), std::slice::from_ref(r))
                })
                .collect(),
            backend: training.backend,
            adapter: training.adapter.clone(),
            note: training.note.clone(),
        }
    }
}

/// Trains the chunks of one sweep directory on one backend.
pub struct Runner<'a> {
    pub sweep: &'a Sweep,
    pub plan: &'a ChunkPlan,
    pub dir: &'a Path,
    pub backend: Backend,
    pub gpu_options: &'a GpuOptions,
    /// Where and how often the chunk in progress is checkpointed; SIGTERM or SIGINT saves it
    /// and stops the sweep, and `--resume` goes on from that checkpoint.
    pub checkpoints: &'a Checkpoints<'a>,
    /// The sweep's identity (`sweep.json`'s): a chunk's checkpoint written for another sweep is
    /// refused, naming the first key that differs.
    pub identity: &'a serde_json::Value,
}

/// The checkpoint stage of the chunk whose file is `path`: its file name's stem
/// (`chunk-00003`, `source-00001`).
pub fn stage_name(path: &Path) -> String {
    path.file_stem()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned())
}

impl Runner<'_> {
    /// Trains `jobs`, the chunk whose file is `path`, as a checkpointed stage of its own.
    fn train_chunk(
        &self,
        path: &Path,
        jobs: &[TrialJob],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<train::Training> {
        let name = stage_name(path);
        let stage = checkpoint::Stage {
            name: &name,
            // A chunk never mixes rule-base shapes, so its first task lays out every row of its
            // checkpoint's weight file.
            task: jobs[0].task,
            identity: serde_json::Map::from_iter([
                ("version".into(), env!("CARGO_PKG_VERSION").into()),
                ("sweep".into(), self.identity.clone()),
            ]),
            keep_when_done: false,
        };
        checkpoint::train_stage(
            &stage,
            jobs,
            self.backend,
            self.gpu_options,
            self.checkpoints,
            progress,
        )
    }

    /// Lists the chunk file just written at `path` in the index (the chunk's commit), then
    /// removes the chunk's checkpoint, which the file now supersedes.
    fn commit(
        &self,
        index: &mut ChunkIndex,
        path: &Path,
        chunk: (ChunkKind, usize),
        trials: usize,
    ) -> Result<()> {
        index.add(self.dir, path, chunk, trials)?;
        self.checkpoints.discard(&stage_name(path))
    }

    /// Trains source chunk `chunk` as one stage and writes its final weights atomically.
    fn source_chunk(
        &self,
        chunk: usize,
        index: &mut ChunkIndex,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<ChunkRun> {
        let (sweep, plan) = (self.sweep, self.plan);
        let range = plan.source_chunks[chunk].clone();
        let jobs: Vec<TrialJob> = range
            .clone()
            .map(|i| TrialJob::new(sweep.source_task(i), sweep.source_grid.key(i).trial))
            .collect();
        let path = source_path(self.dir, chunk);
        let training = self.train_chunk(&path, &jobs, progress)?;
        let trials: Vec<_> = training
            .results
            .iter()
            .map(|r| r.weights.as_slice())
            .collect();
        weights::write(&path, jobs[0].task, &trials)?;
        self.commit(index, &path, (ChunkKind::Source, chunk), jobs.len())?;
        Ok(ChunkRun::new(ChunkKind::Source, &jobs, &training, &|i| {
            format!("source {}", sweep.source_grid.key(range.start + i).point)
        }))
    }

    /// The final weights of every source job of the source chunks `chunks`, by source job index,
    /// each in its source task's learner order.
    fn load_sources(&self, chunks: &[usize]) -> Result<BTreeMap<usize, Vec<LearnerWeights>>> {
        let Self {
            sweep, plan, dir, ..
        } = *self;
        let mut weights = BTreeMap::new();
        for &chunk in chunks {
            let path = source_path(dir, chunk);
            let file = WeightReader::open(&path)?;
            let range = plan.source_chunks[chunk].clone();
            if file.schema.trials != range.len() {
                return Err(Error::bad_input(
                    &path,
                    "schema.trials",
                    format!(
                        "holds {} trials, the chunk has {}",
                        file.schema.trials,
                        range.len()
                    ),
                ));
            }
            // The file's learner columns in each source task's learner order, looked up once
            // per source task of the chunk (a chunk spans sources of the same inputs).
            let mut columns: Option<(usize, Vec<usize>)> = None;
            for (row, i) in range.enumerate() {
                let source = sweep.source_grid.key(i).point;
                if columns.as_ref().is_none_or(|(s, _)| *s != source) {
                    let task = sweep.source_task(i);
                    columns = Some((source, file.schema.columns_for(&path, task)?));
                }
                let (_, order) = columns.as_ref().expect("set above");
                weights.insert(i, file.read_trial(row, order)?);
            }
        }
        Ok(weights)
    }

    /// Trains target chunk `chunk` as one stage and writes its rows atomically. An FRT job starts
    /// from its source trial's weights (read from the source chunk files) mapped by its point's plan.
    fn target_chunk(
        &self,
        chunk: usize,
        index: &mut ChunkIndex,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<ChunkRun> {
        let (sweep, plan, dir) = (self.sweep, self.plan, self.dir);
        let range = plan.chunks[chunk].clone();
        let sources = self.load_sources(&plan.sources_needed(sweep, chunk))?;
        let initial: Vec<Option<Transferred>> = range
            .clone()
            .map(|j| {
                sweep.frt_source(j).map(|(i, transfer)| Transferred {
                    plan: &transfer.plan,
                    source: &sources[&i],
                })
            })
            .collect();
        let jobs: Vec<TrialJob> = range
            .clone()
            .zip(&initial)
            .map(|(j, start)| TrialJob {
                initial: start.as_ref().map(|s| s as &dyn StartWeights),
                ..sweep.job(j)
            })
            .collect();
        let path = chunk_path(dir, chunk);
        let training = self.train_chunk(&path, &jobs, progress)?;
        let header = sweep_header(sweep);
        write_atomic(&path, |out| {
            let mut writer = csv::Writer::from_writer(out);
            writer.write_record(&header).map_err(episodes::csv_io)?;
            for (j, result) in range.clone().zip(&training.results) {
                let key = sweep.grid.key(j);
                let point = &sweep.points[key.point];
                let multi = point.task.learners.len() > 1;
                let mut prefix = vec![key.point.to_string()];
                prefix.extend(point.values.iter().map(value_text));
                prefix.extend(key.condition.map(|c| c.name().to_string()));
                for e in &result.episodes {
                    let mut row = prefix.clone();
                    row.extend(episodes::fields(multi, result.trial, e));
                    writer.write_record(&row).map_err(episodes::csv_io)?;
                }
            }
            writer.flush()
        })?;
        self.commit(index, &path, (ChunkKind::Target, chunk), jobs.len())?;
        Ok(ChunkRun::new(ChunkKind::Target, &jobs, &training, &|i| {
            let key = sweep.grid.key(range.start + i);
            let point = describe_point(sweep, key.point);
            match key.condition {
                Some(c) => format!("{point} ({})", c.name()),
                None => point,
            }
        }))
    }

    /// Runs `chunks` (skipping those already written) one batch each, each after the source chunks
    /// it starts from (skipping those already written); `finished` hears of each.
    pub fn run(
        &self,
        chunks: &[usize],
        index: &mut ChunkIndex,
        progress: &(dyn Fn(u64) + Sync),
        finished: &mut dyn FnMut(&ChunkRun) -> Result<()>,
    ) -> Result<()> {
        for &chunk in chunks {
            if index.state(&chunk_path(self.dir, chunk), ChunkKind::Target, chunk)
                == ChunkState::Done
            {
                continue;
            }
            for source in sources_to_run(self.sweep, self.plan, self.dir, index, &[chunk]) {
                let run = self.source_chunk(source, index, progress)?;
                finished(&run)?;
            }
            let run = self.target_chunk(chunk, index, progress)?;
            finished(&run)?;
        }
        Ok(())
    }
}

/// Everything read back from the chunk files: the header, the rows' bytes (for `episodes.csv`)
/// and the trials of each (point, condition).
pub struct Collected {
    pub header: String,
    pub body: Vec<u8>,
    /// Each (point, condition)'s trials, by trial: the episodes in order (fewer than the run's
    /// episodes where the trial diverged).
    pub trials: Cells<Option<Condition>, TrialResult>,
}

/// Reads every chunk file of `dir` (all must be present).
pub fn collect(sweep: &Sweep, plan: &ChunkPlan, dir: &Path) -> Result<Collected> {
    let header_fields = sweep_header(sweep);
    let mut header = String::new();
    let mut body = Vec::new();
    let mut trials = sweep.grid.cells(sweep.grid.keys().map(|key| TrialResult {
        trial: key.trial,
        episodes: Vec::with_capacity(sweep.episodes as usize),
        weights: Vec::new(),
        trajectories: Vec::new(),
        diverged: None,
    }));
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
        let columns = episodes::Columns::locate(
            &path,
            &header_fields,
            &sweep.points[0].task,
            sweep.experiment.is_some(),
        )?;
        let point_column = columns.position(&path, "point")?;
        for record in reader.records() {
            let record = record.map_err(|e| Error::bad_input(&path, "(row)", e.to_string()))?;
            let row = columns.row(&path, &record)?;
            let condition = match &row.condition {
                Some(name) => Some(
                    sweep
                        .grid
                        .conditions
                        .iter()
                        .flatten()
                        .copied()
                        .find(|k| k.name() == name)
                        .ok_or_else(|| {
                            Error::bad_input(
                                &path,
                                "condition",
                                format!("unknown condition `{name}`"),
                            )
                        })?,
                ),
                None => None,
            };
            let point = columns.integer(&path, &record, point_column)? as usize;
            let trial = trials
                .get_mut(point, condition)
                .and_then(|p| p.get_mut(row.trial as usize))
                .ok_or_else(|| columns.unreadable(&path, &record, point_column))?;
            trial.episodes.push(row.record);
        }
    }
    Ok(Collected {
        header,
        body,
        trials,
    })
}
