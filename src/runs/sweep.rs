//! A sweep's chunks into a directory, started or resumed, whole or one shard: the chunk files,
//! `timing.json` and `run.json`, and once every chunk is there `sweep.csv`, the figures and
//! `report.md`.

use std::path::Path;
use std::time::Instant;

use super::{Engine, Progress};
use crate::engine::gpu;
use crate::error::{Error, Result};
use crate::output::run_info::{self, DivergedTrial, Ran, RunInfo};
use crate::output::{self, episodes};
use crate::sweep::{
    self, Choice, Invocation, Manifest, PointStats, Shard, Stage, Start, Sweep, Timing,
};
use crate::text::{self, counted};
use crate::train::{self, Backend};

/// Which part of a sweep to run, where.
pub struct SweepRequest<'a> {
    pub sweep: &'a Sweep,
    pub dir: &'a Path,
    /// Empty a non-empty directory facl wrote (a fresh start only).
    pub force: bool,
    /// Keep the directory's finished chunks and run the rest.
    pub resume: bool,
    /// Only the chunks of this shard.
    pub shard: Option<Shard>,
}

/// What a sweep invocation ran and, once the sweep is complete, what it found.
pub struct SweepRun {
    pub plan: sweep::Plan,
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

/// An upper estimate of the bytes this invocation writes: the rows of its chunks (in their chunk
/// files and again in the final `episodes.csv`), the weights of its source chunks, the figures
/// and the reports.
fn written_bytes(
    sweep: &Sweep,
    plan: &sweep::Plan,
    chunks: &[usize],
    source_jobs: &[usize],
) -> u64 {
    let grid_columns = sweep.points.first().map_or(0, |p| p.values.len() as u64);
    let mut rows = 0;
    for &c in chunks {
        for j in plan.chunks[c].clone() {
            let task = sweep.job(j).task;
            let episodes = u64::from(sweep.episodes);
            rows += episodes::estimated_bytes(task, episodes, true) + 17 * grid_columns * episodes;
        }
    }
    // Each source chunk file adds a header of a few KiB to its rows.
    let weights: u64 = source_jobs
        .iter()
        .map(|&i| train::trial_weight_bytes(sweep.source_task(i)))
        .sum::<u64>()
        + 16 * 1024 * plan.source_chunks.len() as u64;
    let figures = 4 + sweep.points.len() as u64;
    2 * rows + weights + figures * output::FIGURE_BYTES + output::SMALL_FILES_BYTES
}

/// How the GPU path would batch the first chunk on the adapter it would use (`None` on the CPU
/// path or without a usable adapter).
fn device_batches(sweep: &Sweep, plan: &sweep::Plan, engine: &Engine) -> Option<String> {
    if engine.backend == Backend::Cpu {
        return None;
    }
    let gpu = gpu::Gpu::open().ok()?;
    if engine.backend == Backend::Auto && gpu.is_cpu() {
        return None;
    }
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
pub fn run_sweep(
    request: &SweepRequest,
    engine: &Engine,
    progress: &dyn Progress,
) -> Result<SweepRun> {
    let SweepRequest {
        sweep, dir, shard, ..
    } = *request;
    let plan = sweep.plan()?;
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
    // What the sweep is run with, as resolved: `auto` on a machine without a hardware GPU is
    // `cpu`, so that either resumes the other.
    let settled = train::settled(engine.backend);
    let manifest = Manifest::new(sweep, settled, &plan, shard);
    let start = if request.resume {
        Start::Resume
    } else {
        Start::Fresh {
            force: request.force,
        }
    };
    sweep::open_dir(dir, &manifest, start)?;
    progress.note(&plan.describe(sweep, shard));
    if let Some(line) = device_batches(sweep, &plan, engine) {
        progress.detail(&line);
    }
    let done = sweep::finished_chunks(dir, &plan);
    let todo: Vec<usize> = mine.iter().copied().filter(|&c| !done[c]).collect();
    if request.resume {
        progress.note(&format!(
            "resume: {} of {} chunks already done, {} to run",
            mine.len() - todo.len(),
            mine.len(),
            todo.len()
        ));
    }
    let source_jobs: Vec<usize> = sweep::chunks::sources_to_run(sweep, &plan, dir, &todo)
        .into_iter()
        .flat_map(|c| plan.source_chunks[c].clone())
        .collect();
    let source_episodes: u64 = source_jobs
        .iter()
        .map(|&i| u64::from(sweep.source_task(i).run().episodes))
        .sum();
    let episodes: u64 = todo
        .iter()
        .map(|&c| plan.chunks[c].len() as u64 * u64::from(sweep.episodes))
        .sum::<u64>()
        + source_episodes;
    output::check_space(dir, false, written_bytes(sweep, &plan, &todo, &source_jobs))?;
    progress.start("sweep", episodes);
    let started = Instant::now();
    // Every invocation is kept, so a resumed sweep's run.json reports all of its work.
    let mut timing = if request.resume {
        Timing::load(dir)?
    } else {
        Timing::default()
    };
    timing.invocations.push(Invocation::default());
    let mut diverged = Vec::new();
    let mut finished = 0;
    let mut ran_on = None;
    let runner = sweep::Runner {
        sweep,
        plan: &plan,
        dir,
        backend: engine.backend,
        gpu_options: &engine.gpu,
    };
    let ran = runner.run(&todo, &|n| progress.advance("sweep", n), &mut |run| {
        if run.stage == Stage::Target {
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
        timing.save(dir)?;
        progress.status(
            "sweep",
            format!(
                "chunk {finished}/{}  {:.2} M agent-steps/s",
                todo.len(),
                total as f64 / started.elapsed().as_secs_f64() / 1e6
            ),
        );
        Ok(())
    });
    progress.finish();
    ran?;
    let (backend, adapter, note) = ran_on.unwrap_or((engine.backend, None, None));
    let wall_seconds = started.elapsed().as_secs_f64();
    let this = timing.invocations.last_mut().expect("pushed above");
    this.wall_seconds = wall_seconds;
    let agent_steps = this.agent_steps;
    timing.save(dir)?;
    // Written by every invocation, a shard's too: merging combines the shards' run.json.
    let identity = sweep.identity(settled);
    RunInfo::of_this_command(
        &sweep.file,
        &identity,
        sweep.points[0].task.run().seed,
        Ran {
            backend: backend.to_string(),
            adapter,
            backend_note: note.clone(),
            // Summed over every invocation on the directory (resumes included; see timing.json).
            wall_seconds: timing.wall_seconds(),
            agent_steps: timing.agent_steps(),
        },
        diverged.clone(),
    )
    .save(&dir.join(run_info::RUN_INFO))?;
    let complete = sweep::finished_chunks(dir, &plan).iter().all(|&d| d);
    let results = if complete {
        Some(sweep::finish(sweep, &plan, dir)?)
    } else {
        None
    };
    let shards = manifest.sibling_shards(dir);
    Ok(SweepRun {
        chunks: todo.len(),
        trials: todo.iter().map(|&c| plan.chunks[c].len()).sum(),
        source_trials: source_jobs.len(),
        plan,
        backend,
        note,
        wall_seconds,
        agent_steps,
        diverged,
        results,
        shards,
    })
}
