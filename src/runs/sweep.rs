//! A sweep's chunks into a directory, started or resumed, whole or one shard: the chunk files,
//! `timing.json` and `run.json`, and once every chunk is there `sweep.csv`, the figures and
//! `report.md`.

use std::path::Path;
use std::time::Instant;

use super::{Checkpointing, Engine, Finished, Progress};
use crate::checkpoint;
use crate::config::Task;
use crate::engine::gpu;
use crate::error::{Error, Result};
use crate::output::run_info::{DivergedTrial, Ran};
use crate::output::{Command, OutDir, episodes};
use crate::study::{Opened, Outputs, Record, Study, Work};
use crate::sweep::{
    self, CHUNKS, Choice, ChunkIndex, ChunkKind, ChunkState, Invocation, MANIFEST, Manifest,
    PointStats, Shard, Sweep, TIMING, Timing,
};
use crate::text::{self, counted};
use crate::train::{self, Backend};

/// Which part of a sweep to run, where.
pub struct SweepRequest<'a> {
    pub sweep: &'a Sweep,
    pub dir: &'a Path,
    /// Empty a non-empty directory facl wrote (a fresh start only).
    pub force: bool,
    /// How often the chunk in progress is checkpointed, and whether to keep the directory's
    /// finished chunks and go on from the checkpoint of the one in progress.
    pub checkpointing: Checkpointing,
    /// Only the chunks of this shard.
    pub shard: Option<Shard>,
}

/// What a sweep invocation ran and, once the sweep is complete, what it found.
pub struct SweepRun {
    pub plan: sweep::ChunkPlan,
    /// Chunks and trials this invocation ran, and the source trials they needed first.
    pub chunks: usize,
    pub trials: usize,
    pub source_trials: usize,
    /// The engine that ran (the requested one when nothing ran), and why `auto` chose it.
    pub backend: Backend,
    pub note: Option<String>,
    pub wall_seconds: f64,
    pub agent_steps: u64,
    pub diverged: Vec<DivergedTrial>,
    /// The statistics and the best point, when every chunk of the sweep is in the directory.
    pub results: Option<(Vec<PointStats>, Choice)>,
    /// A shard's run: the directories of the sweep's shards found beside this one (this one
    /// included), for the merge command.
    pub shards: Vec<std::path::PathBuf>,
}

/// What this invocation writes: the files of the chunks `chunks` and the source chunks
/// `sources` it trains, the checkpoint of the chunk in progress (one at a time: each goes once
/// its chunk file is written), the rows of those chunks again in the final `episodes.csv`, the
/// figures and the reports.
fn planned_outputs(
    sweep: &Sweep,
    plan: &sweep::ChunkPlan,
    (chunks, sources): (&[usize], &[usize]),
    checkpointing: &Checkpointing,
) -> Result<Outputs> {
    let grid_columns = sweep.points.first().map_or(0, |p| p.values.len() as u64);
    let episodes = u64::from(sweep.episodes);
    let row_bytes = |c: usize| -> u64 {
        plan.chunks[c]
            .clone()
            .map(|j| {
                episodes::estimated_bytes(sweep.job(j).task, episodes, true)
                    + 17 * grid_columns * episodes
            })
            .sum()
    };
    let mut outputs = Outputs::new();
    let here = Path::new("");
    for &c in chunks {
        outputs.add(
            sweep::chunk_path(here, c).display().to_string(),
            row_bytes(c),
        );
    }
    for &c in sources {
        // A weight file's header takes a few KiB besides its rows.
        let weights: u64 = plan.source_chunks[c]
            .clone()
            .map(|i| train::trial_weight_bytes(sweep.source_task(i)))
            .sum();
        outputs.add(
            sweep::source_path(here, c).display().to_string(),
            weights + 16 * 1024,
        );
    }
    outputs.add("episodes.csv", chunks.iter().map(|&c| row_bytes(c)).sum());
    outputs.figures(4 + sweep.points.len() as u64);
    let stages = chunks
        .iter()
        .map(|&c| {
            (
                sweep::chunk_path(here, c),
                sweep.job(plan.chunks[c].start).task,
                plan.chunks[c].len(),
            )
        })
        .chain(sources.iter().map(|&c| {
            let range = plan.source_chunks[c].clone();
            (
                sweep::source_path(here, c),
                sweep.source_task(range.start),
                range.len(),
            )
        }));
    let mut largest: Option<(u64, String, &Task, usize)> = None;
    for (path, task, jobs) in stages {
        let bytes = checkpoint::estimated_bytes(task, jobs)?;
        if largest.as_ref().is_none_or(|(most, ..)| bytes > *most) {
            let name = sweep::stage_name(&path);
            largest = Some((bytes, name, task, jobs));
        }
    }
    if let Some((_, name, task, jobs)) = largest {
        checkpointing.plan(&mut outputs, &name, task, jobs)?;
    }
    Ok(outputs)
}

/// How the GPU path would batch the first chunk on the adapter it would use (`None` on the CPU
/// path or without a usable adapter).
fn device_batches(sweep: &Sweep, plan: &sweep::ChunkPlan, engine: &Engine) -> Option<String> {
    let gpu = super::device_that_trains(engine)?;
    let first = plan.chunks.first()?;
    let jobs: Vec<_> = first.clone().map(|j| sweep.job(j)).collect();
    let plans = gpu::plans(&gpu, &jobs, &engine.gpu).ok()?;
    let batches: usize = plans.iter().map(|p| p.batches.len()).sum();
    let largest = plans
        .iter()
        .flat_map(|p| p.batches.iter().map(|b| b.len()))
        .max()
        .unwrap_or(0);
    Some(format!(
        "device: {} binds {} per storage buffer; a chunk of {} runs as {} of up to {}",
        gpu.report.name,
        text::bytes(gpu.report.limits.max_storage_buffer_binding_size),
        counted(jobs.len(), "trial"),
        counted(batches, "device batch"),
        counted(largest, "trial")
    ))
}

/// Runs the request's chunks that its directory lacks; finishes the sweep when they complete it.
/// A resume that finds the directory's work complete leaves it as it is.
pub fn run_sweep(
    request: &SweepRequest,
    engine: &Engine,
    progress: &dyn Progress,
) -> Result<Finished<SweepRun>> {
    let work = SweepWork {
        request,
        engine,
        progress,
    };
    let out = super::Output {
        dir: request.dir.to_path_buf(),
        force: request.force,
    };
    super::run(&work, &out, &request.checkpointing)
}

/// A sweep invocation as a study: a stage per chunk it lacks, the chunk files, `timing.json`,
/// and once every chunk is there the sweep's results.
struct SweepWork<'a> {
    request: &'a SweepRequest<'a>,
    engine: &'a Engine,
    progress: &'a dyn Progress,
}

/// A sweep's chunks, planned before its directory is opened.
struct Chunked {
    plan: sweep::ChunkPlan,
    manifest: Manifest,
    /// The chunks of this invocation's shard (every chunk without one).
    mine: Vec<usize>,
}

/// What an invocation's chunks ran, and whether the directory holds every chunk of the sweep.
struct ChunksRan {
    run: SweepRun,
    complete: bool,
}

impl Work for SweepWork<'_> {
    type Prepared = Chunked;
    type Trained = ChunksRan;
    type Ran = SweepRun;
    type Config = serde_json::Value;

    fn check_memory(&self) -> Result<()> {
        self.request.sweep.check_counts()
    }

    fn prepare(&self) -> Result<(Study, Chunked)> {
        let SweepRequest {
            sweep, dir, shard, ..
        } = *self.request;
        let plan = sweep.plan_chunks()?;
        let mine = plan.shard_chunks(shard);
        if let Some(s) = shard
            && s.count > plan.chunks.len()
        {
            return Err(Error::bad_input(
                &sweep.file,
                "--shard",
                format!(
                    "{} for {}; use at most {} or a smaller sweep.chunk_trials",
                    counted(s.count, "shard"),
                    counted(plan.chunks.len(), "chunk"),
                    counted(plan.chunks.len(), "shard")
                ),
            ));
        }
        // What the sweep is run with, as resolved: `auto` on a machine without a hardware GPU
        // is `cpu`, so that either resumes the other.
        let settled = train::settled(self.engine.backend);
        let manifest = Manifest::new(sweep, settled, &plan, shard);
        let hash = sweep::sweep_hash(&manifest);
        // What this invocation would write, from what a resumed directory holds, checked
        // before anything is written.
        let checkpointing = &self.request.checkpointing;
        let index = match checkpointing.resume {
            true => ChunkIndex::load(dir, &hash)?,
            false => ChunkIndex::new(&hash),
        };
        let (todo, sources) = remaining(sweep, &plan, &mine, dir, &index);
        let all_sources = sweep::sources_to_run(sweep, &plan, dir, &ChunkIndex::new(&hash), &mine);
        let study = Study {
            command: Command::Sweep,
            identity: sweep::record_identity(&manifest),
            total_episodes: sweep.episodes_of(&plan, &mine)
                + sweep.source_episodes_of(&plan, &all_sources),
            outputs: planned_outputs(sweep, &plan, (&todo, &sources), checkpointing)?,
            entries: &[MANIFEST, TIMING, CHUNKS],
            work_missing: !todo.is_empty(),
        };
        let chunked = Chunked {
            plan,
            manifest,
            mine,
        };
        Ok((study, chunked))
    }

    fn train(
        &self,
        opened: &Opened,
        chunked: Chunked,
    ) -> Result<(ChunksRan, Record<serde_json::Value>)> {
        run_chunks(opened, self, &chunked)
    }

    /// Writes every result of a complete sweep directory.
    fn finish(&self, dir: &OutDir, ran: ChunksRan) -> Result<SweepRun> {
        let mut run = ran.run;
        if ran.complete {
            let backend = train::settled(self.engine.backend);
            let sweep = self.request.sweep;
            run.results = Some(finish(sweep, &run.plan, dir, backend, &self.engine.gpu)?);
        }
        Ok(run)
    }
}

/// The chunks of `mine` that `dir` lacks, and the source chunks they need that it lacks.
fn remaining(
    sweep: &Sweep,
    plan: &sweep::ChunkPlan,
    mine: &[usize],
    dir: &Path,
    index: &ChunkIndex,
) -> (Vec<usize>, Vec<usize>) {
    let states = sweep::chunk_states(dir, plan, index);
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|&c| states[c] != ChunkState::Done)
        .collect();
    let sources = sweep::sources_to_run(sweep, plan, dir, index, &todo);
    (todo, sources)
}

/// Runs the chunks of `work` that `opened` lacks (setting aside any that are not what they are
/// named for); returns what ran and its `run.json` record.
fn run_chunks(
    opened: &Opened,
    work: &SweepWork<'_>,
    chunked: &Chunked,
) -> Result<(ChunksRan, Record<serde_json::Value>)> {
    let SweepWork {
        request,
        engine,
        progress,
    } = *work;
    let Chunked {
        plan,
        manifest,
        mine,
    } = chunked;
    let out = &opened.dir;
    let SweepRequest { sweep, shard, .. } = *request;
    let dir = out.path();
    manifest.save(&out.file(MANIFEST)?)?;
    let chunks = out.file(CHUNKS)?;
    std::fs::create_dir_all(&chunks).map_err(|e| Error::io(&chunks, e))?;
    let mut index = ChunkIndex::load(dir, &sweep::sweep_hash(manifest))?;
    for line in sweep::set_aside_bad_chunks(dir, plan, &index)? {
        progress.warn(&line);
    }
    progress.note(&plan.describe(sweep, shard));
    if let Some(line) = device_batches(sweep, plan, engine) {
        progress.detail(&line);
    }
    let (todo, sources) = remaining(sweep, plan, mine, dir, &index);
    if request.checkpointing.resume {
        progress.note(&format!(
            "resume: {} of {} chunks already done, {} to run",
            mine.len() - todo.len(),
            mine.len(),
            todo.len()
        ));
    }
    let source_trials: usize = sources.iter().map(|&c| plan.source_chunks[c].len()).sum();
    let episodes = sweep.episodes_of(plan, &todo) + sweep.source_episodes_of(plan, &sources);
    let all_sources = sweep::sources_to_run(sweep, plan, dir, &ChunkIndex::new(""), mine);
    let mut saved =
        sweep.episodes_of(plan, mine) + sweep.source_episodes_of(plan, &all_sources) - episodes;
    progress.start("sweep", episodes);
    let started = Instant::now();
    // Every invocation is kept, so a resumed sweep's run.json reports all of its work.
    let mut timing = match request.checkpointing.resume {
        true => Timing::load(dir)?,
        false => Timing::default(),
    };
    timing.invocations.push(Invocation::default());
    let mut diverged = Vec::new();
    let mut finished = 0;
    let mut ran_on = None;
    let note = |line: &str| progress.note(line);
    let runner = sweep::Runner {
        sweep,
        plan,
        dir,
        backend: engine.backend,
        gpu_options: &engine.gpu,
        checkpoints: &request.checkpointing.checkpoints(opened, &note),
        identity: &manifest.identity,
    };
    let timing_path = out.file(TIMING)?;
    let ran = runner.run(
        &todo,
        &mut index,
        &|n| progress.advance("sweep", n),
        &mut |run| {
            if run.stage == ChunkKind::Target {
                finished += 1;
            }
            ran_on = Some((run.backend, run.adapter.clone(), run.note.clone()));
            diverged.extend(run.diverged.iter().cloned());
            let this = timing.invocations.last_mut().expect("pushed above");
            *this = Invocation {
                wall_seconds: started.elapsed().as_secs_f64(),
                agent_steps: this.agent_steps + run.agent_steps,
                chunks: this.chunks + 1,
            };
            let total = this.agent_steps;
            timing.save(&timing_path)?;
            saved += run.episodes;
            out.saved("chunks", saved)?;
            progress.status(
                "sweep",
                format!(
                    "chunk {finished}/{}  {:.2} M agent-steps/s",
                    todo.len(),
                    total as f64 / started.elapsed().as_secs_f64() / 1e6
                ),
            );
            Ok(())
        },
    );
    progress.finish();
    if let Err(Error::Interrupted(stopped)) = ran {
        // The chunk in progress went into its checkpoint: its time counts now, its agent-steps
        // when it finishes (they are counted from every episode it holds then).
        let this = timing.invocations.last_mut().expect("pushed above");
        this.wall_seconds = started.elapsed().as_secs_f64();
        timing.save(&timing_path)?;
        return Err(Error::Interrupted(format!(
            "{finished} of {} chunks finished, then {stopped}",
            todo.len()
        )));
    }
    ran?;
    let (backend, adapter, note) = ran_on.unwrap_or((engine.backend, None, None));
    let wall_seconds = started.elapsed().as_secs_f64();
    let this = timing.invocations.last_mut().expect("pushed above");
    this.wall_seconds = wall_seconds;
    let agent_steps = this.agent_steps;
    timing.save(&timing_path)?;
    // Written by every invocation, a shard's too: merging combines the shards' run.json.
    let record = Record {
        config_file: sweep.file.clone(),
        config: sweep.identity(train::settled(engine.backend)),
        seed: sweep.points[0].task.run().seed,
        ran: Ran {
            backend: backend.to_string(),
            adapter,
            backend_note: note.clone(),
            // Summed over every invocation on the directory (resumes included; see timing.json).
            wall_seconds: timing.wall_seconds(),
            agent_steps: timing.agent_steps(),
        },
        diverged: diverged.clone(),
    };
    let complete = sweep::chunk_states(dir, plan, &index)
        .iter()
        .all(|state| *state == ChunkState::Done);
    let run = SweepRun {
        chunks: todo.len(),
        trials: todo.iter().map(|&c| plan.chunks[c].len()).sum(),
        source_trials,
        plan: plan.clone(),
        backend,
        note,
        wall_seconds,
        agent_steps,
        diverged,
        results: None,
        shards: manifest.sibling_shards(dir),
    };
    Ok((ChunksRan { run, complete }, record))
}

/// Writes every result of a complete sweep directory: tables, figures and the report, with the
/// best point confirmed on fresh trials trained on `backend`.
pub(super) fn finish(
    sweep: &Sweep,
    plan: &crate::sweep::ChunkPlan,
    dir: &OutDir,
    backend: Backend,
    gpu_options: &crate::engine::gpu::GpuOptions,
) -> Result<(Vec<PointStats>, Choice)> {
    let (stats, mut choice) = crate::sweep::write_results(sweep, plan, dir)?;
    choice.confirmation = crate::sweep::confirm(sweep, &stats, &choice, backend, gpu_options)?;
    crate::report::sweep::write(dir, sweep, &stats, &choice)?;
    Ok((stats, choice))
}
