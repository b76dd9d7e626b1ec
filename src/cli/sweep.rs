//! `facl sweep CONFIG`: a grid of task parameters × trials, in resumable, shardable chunks.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::{OutArgs, TrainArgs, print};
use crate::engine::gpu;
use crate::error::Result;
use crate::output::{self, episodes, run_info};
use crate::sweep::{self, Invocation, Manifest, Shard, Stage, Start, Sweep, Timing};
use crate::train::{self, Backend};

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Sweep file (see configs/sweep_*.toml).
    pub config: PathBuf,
    #[command(flatten)]
    pub train: TrainArgs,
    #[command(flatten)]
    pub out: OutArgs,
    /// Run only chunks c with c % N == I (0 ≤ I < N), e.g. `$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`;
    /// combine the shard directories with `facl merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Continue the sweep in the output directory: finished chunks are kept, the rest are run.
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
}

/// A bar over episodes with ETA; its message shows the measured agent-steps per second.
fn sweep_bar(total: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "sweep [{bar:40}] {pos}/{len} episodes  eta {eta}  {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar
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

pub fn main(args: SweepArgs) -> Result<()> {
    args.train.set_threads()?;
    let edit = |path: &std::path::Path, table: &mut toml::Table| args.train.task.apply(path, table);
    let table =
        crate::config::read_table(&args.config).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    crate::config::FileKind::Sweep.expect(&args.config, &table, "facl sweep")?;
    let sweep = Sweep::load(&args.config, &edit).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    refuse_set_of_grid_keys(&sweep, &args.train)?;
    let plan = sweep.plan()?;
    let backend = args.train.backend;
    let gpu_options = args.train.gpu_options();
    let mine = plan.shard_chunks(args.shard);
    if let Some(s) = args.shard
        && s.count > plan.chunks.len()
    {
        return Err(crate::error::Error::bad_input(
            &args.config,
            "--shard",
            format!(
                "{} shards for {} chunks; use at most {} shards or a smaller sweep.chunk_trials",
                s.count,
                plan.chunks.len(),
                plan.chunks.len()
            ),
        ));
    }
    let dir = args.out.dir(&args.config);
    let manifest = Manifest::new(&sweep, backend, &plan, args.shard);
    let start = if args.resume {
        Start::Resume
    } else {
        Start::Fresh {
            force: args.out.force,
        }
    };
    sweep::open_dir(&dir, &manifest, start)?;
    eprintln!("{}", plan.describe(&sweep, args.shard));
    if let Some(line) = device_batches(&sweep, &plan, backend, &gpu_options) {
        eprintln!("{line}");
    }
    let done = sweep::finished_chunks(&dir, &plan);
    let todo: Vec<usize> = mine.iter().copied().filter(|&c| !done[c]).collect();
    if args.resume {
        eprintln!(
            "resume: {} of {} chunks already done, {} to run",
            mine.len() - todo.len(),
            mine.len(),
            todo.len()
        );
    }
    let source_jobs: Vec<usize> = sweep::chunks::sources_to_run(&sweep, &plan, &dir, &todo)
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
    output::check_space(
        &dir,
        false,
        written_bytes(&sweep, &plan, &todo, &source_jobs),
    )?;
    let bar = sweep_bar(episodes);
    let started = Instant::now();
    // Every invocation is kept, so a resumed sweep's run.json reports all of its work.
    let mut timing = if args.resume {
        Timing::load(&dir)?
    } else {
        Timing::default()
    };
    timing.invocations.push(Invocation::default());
    let mut diverged = Vec::new();
    let mut finished = 0;
    let mut ran_on = None;
    let runner = sweep::Runner {
        sweep: &sweep,
        plan: &plan,
        dir: &dir,
        backend,
        gpu_options: &gpu_options,
    };
    runner.run(&todo, &|n| bar.inc(n), &mut |run| {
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
        timing.save(&dir)?;
        bar.set_message(format!(
            "chunk {finished}/{}  {:.2} M agent-steps/s",
            todo.len(),
            total as f64 / started.elapsed().as_secs_f64() / 1e6
        ));
        Ok(())
    })?;
    bar.finish_and_clear();
    let (ran_backend, adapter, note) = ran_on.unwrap_or((backend, None, None));
    if let Some(note) = &note {
        eprintln!("facl: note: {note}");
    }
    let wall = started.elapsed().as_secs_f64();
    let this = timing.invocations.last_mut().expect("pushed above");
    this.wall_seconds = wall;
    let agent_steps = this.agent_steps;
    timing.save(&dir)?;
    print(&format!(
        "{} ({} trials{}) on {} in {:.1} s ({:.2} M agent-steps/s) → {}\n",
        sweep::plan::counted(todo.len(), "chunk"),
        todo.iter().map(|&c| plan.chunks[c].len()).sum::<usize>(),
        if source_jobs.is_empty() {
            String::new()
        } else {
            format!(", after {} source trials", source_jobs.len())
        },
        ran_backend,
        wall,
        agent_steps as f64 / wall.max(1e-9) / 1e6,
        dir.display()
    ));
    for d in &diverged {
        eprintln!(
            "facl: warning: trial {} at {} diverged (learner {}, episode {}, step {}); it was stopped and sweep.csv leaves it out",
            d.trial,
            d.condition.as_deref().unwrap_or(""),
            d.learner,
            d.episode,
            d.step
        );
    }
    // Written by every invocation, a shard's too: `facl merge` combines the shards' run.json.
    let identity = sweep.identity(backend);
    run_info::RunInfo::of_this_command(
        &args.config,
        &identity,
        sweep.points[0].task.run().seed,
        run_info::Ran {
            backend: ran_backend.to_string(),
            adapter,
            backend_note: note,
            // Summed over every invocation on the directory (resumes included; see timing.json).
            wall_seconds: timing.wall_seconds(),
            agent_steps: timing.agent_steps(),
        },
        diverged,
    )
    .save(&dir.join(run_info::RUN_INFO))?;
    let complete = sweep::finished_chunks(&dir, &plan).iter().all(|&d| d);
    if !complete {
        print(&format!(
            "shard {} done; combine all shards with `facl merge DIR...`\n",
            args.shard.map_or("-".into(), |s| s.to_string())
        ));
        return Ok(());
    }
    let (stats, choice) = sweep::finish(&sweep, &plan, &dir)?;
    print(&best_line(&sweep, &stats, &choice));
    Ok(())
}

/// Refuses a `--set` of a key the grid sets (or of a table holding one, or a key inside one):
/// every point's value would override it without a word.
fn refuse_set_of_grid_keys(sweep: &Sweep, train: &super::TrainArgs) -> Result<()> {
    let nested = |outer: &str, inner: &str| {
        inner
            .strip_prefix(outer)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with('.'))
    };
    for (key, value) in train.task.assignments(&sweep.file)? {
        if let Some(grid_key) = sweep
            .keys
            .iter()
            .find(|g| nested(g, &key) || nested(&key, g))
        {
            return Err(crate::error::Error::bad_input(
                &sweep.file,
                format!("grid.\"{grid_key}\""),
                format!(
                    "is also set by --set {key}={value}; the grid's values would override it at \
                     every point: drop the --set or the grid key"
                ),
            ));
        }
    }
    Ok(())
}

/// How the GPU path would batch the first chunk on the adapter it would use (`None` on the CPU
/// path or without a usable adapter).
fn device_batches(
    sweep: &Sweep,
    plan: &sweep::Plan,
    backend: Backend,
    gpu_options: &gpu::GpuOptions,
) -> Option<String> {
    if backend == Backend::Cpu {
        return None;
    }
    let gpu = gpu::Gpu::open().ok()?;
    if backend == Backend::Auto && gpu.is_cpu() {
        return None;
    }
    let first = plan.chunks.first()?;
    let jobs: Vec<_> = first.clone().map(|j| sweep.job(j)).collect();
    let plans = gpu::plans(&gpu, &jobs, gpu_options).ok()?;
    let batches: usize = plans.iter().map(|p| p.batches.len()).sum();
    let largest = plans
        .iter()
        .flat_map(|p| p.batches.iter().map(|b| b.len()))
        .max()
        .unwrap_or(0);
    Some(format!(
        "device: {} binds {} MiB per storage buffer; a chunk of {} trials runs as {batches} device batch(es) of up to {largest} trials",
        gpu.report.name,
        gpu.report.limits.max_storage_buffer_binding_size >> 20,
        jobs.len()
    ))
}

/// The chosen point in one line, for the terminal.
pub fn best_line(sweep: &Sweep, stats: &[sweep::PointStats], choice: &sweep::Choice) -> String {
    let m = sweep::metric_index(sweep, &sweep.best.metric);
    match choice.best {
        None => "no point meets the best-point criterion (see report.md)\n".to_string(),
        Some(b) => {
            let e = stats[b].estimates[m].expect("best has a value");
            let position = choice
                .eligible
                .iter()
                .position(|&p| p == b)
                .expect("eligible");
            format!(
                "best: {}  {} = {:.3} [{:.3}, {:.3}], best in {:.1}% of resamples\n",
                sweep::describe_point(sweep, b),
                sweep.best.metric,
                e.mean,
                e.lo,
                e.hi,
                100.0 * choice.probability[position]
            )
        }
    }
}
