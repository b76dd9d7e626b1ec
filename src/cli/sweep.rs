//! `facl sweep CONFIG`: a grid of task parameters × trials, in resumable, shardable chunks.

use std::path::PathBuf;

use clap::Args;

use super::progress::Display;
use super::{OutArgs, TrainArgs, print};
use crate::error::Result;
use crate::runs::{self, Finished, SweepRequest};
use crate::sweep::{self, Shard, Sweep};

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
    // The chunk in progress is checkpointed as a run is; `--resume` keeps the finished chunks
    // and goes on from that checkpoint.
    #[command(flatten)]
    pub checkpoint: super::CheckpointArgs,
}

pub fn main(args: SweepArgs) -> Result<()> {
    args.train.set_threads()?;
    crate::config::FileKind::Sweep.read_config(&args.config, "facl sweep")?;
    let overrides = args.train.task.overrides(&args.config)?;
    let sweep = Sweep::load(&args.config, &overrides).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    if let Some(note) = &sweep.note {
        eprintln!("note: {note}");
    }
    let out = args.out.output(&args.config);
    let request = SweepRequest {
        sweep: &sweep,
        dir: &out.dir,
        force: out.force,
        checkpointing: args.checkpoint.checkpointing(),
        shard: args.shard,
    };
    let finished = runs::run_sweep(
        &request,
        &args.train.engine(),
        &Display::new(&args.train.display),
    )?;
    let Finished::Ran(ran) = finished else {
        super::completed(&out);
        return Ok(());
    };
    if let Some(note) = &ran.note {
        eprintln!("note: {note}");
    }
    print(&format!(
        "{} ({} trials{}) on {} in {:.1} s ({:.2} M agent-steps/s) → {}\n",
        crate::text::counted(ran.chunks, "chunk"),
        ran.trials,
        if ran.source_trials == 0 {
            String::new()
        } else {
            format!(", after {} source trials", ran.source_trials)
        },
        ran.backend,
        ran.wall_seconds,
        ran.agent_steps as f64 / ran.wall_seconds.max(1e-9) / 1e6,
        out.dir.display()
    ));
    for d in &ran.diverged {
        eprintln!(
            "warning: trial {} at {} diverged (learner {}, episode {}, step {}); it was stopped and sweep.csv leaves it out",
            d.trial,
            d.condition.as_deref().unwrap_or(""),
            d.learner,
            d.episode,
            d.step
        );
    }
    match &ran.results {
        None => print(&shard_done(&args, &ran)),
        Some((stats, choice)) => print(&best_line(&sweep, stats, choice)),
    }
    Ok(())
}

/// What a finished shard says: the merge command to run once every shard is done, with the
/// shard directories found beside this one.
fn shard_done(args: &SweepArgs, ran: &runs::SweepRun) -> String {
    let Some(shard) = args.shard else {
        return "some chunks are missing; run the sweep again with --resume\n".into();
    };
    let dirs: Vec<String> = ran.shards.iter().map(|d| d.display().to_string()).collect();
    let stem = args
        .config
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    let merged = ran.shards.first().and_then(|d| d.parent()).map_or_else(
        || format!("runs/{stem}"),
        |p| p.join(&stem).display().to_string(),
    );
    if dirs.len() == shard.count {
        format!(
            "shard {shard} done; with every shard done, combine them:\n  facl merge {} --out {merged}\n",
            dirs.join(" ")
        )
    } else {
        format!(
            "shard {shard} done; {} of the {} shard directories are here so far ({}); once all \
             are done, combine them:\n  facl merge SHARD_DIR… --out {merged}\n",
            dirs.len(),
            shard.count,
            dirs.join(", ")
        )
    }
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
            let mut line = format!(
                "best: {}  {} = {:.3} [{:.3}, {:.3}], best in {:.1}% of resamples\n",
                sweep::describe_point(sweep, b),
                sweep.best.metric,
                e.mean,
                e.lo,
                e.hi,
                100.0 * choice.probability[position]
            );
            if let Some(c) = &choice.confirmation {
                line += &format!(
                    "  {} on {} fresh trials against {}: lead {}, p = {}\n",
                    if c.confirmed {
                        "confirmed"
                    } else {
                        "NOT confirmed"
                    },
                    c.trials,
                    sweep::describe_point(sweep, c.runner_up),
                    c.lead.map_or("—".into(), |l| format!(
                        "{:.3} [{:.3}, {:.3}]",
                        l.mean, l.lo, l.hi
                    )),
                    c.p.map_or("—".into(), |p| format!("{p:.3}")),
                );
            }
            // A bootstrap of one or two trials resamples the same few values: it is as sure as
            // they are alike, not as the sweep is.
            if (sweep.trials as usize) < crate::metrics::MIN_PAIRS {
                line += &format!(
                    "  only {} per point: too few to trust this; use --trials {} or more\n",
                    crate::text::counted(sweep.trials as usize, "trial"),
                    crate::metrics::MIN_PAIRS
                );
            }
            line
        }
    }
}
