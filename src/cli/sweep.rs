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
    // `--set` of the sweep file's own tables goes to the sweep file, the rest to its base.
    let (own, base): (Vec<String>, Vec<String>) =
        args.train.task.set.iter().cloned().partition(|a| {
            Sweep::OWN_KEYS
                .iter()
                .any(|prefix| a.trim_start().starts_with(prefix))
        });
    let base_args = super::TaskArgs {
        set: base,
        ..args.train.task.clone()
    };
    let own = super::TaskArgs {
        set: own,
        ..args.train.task.clone()
    }
    .assignments(&args.config)?;
    let edit = |path: &std::path::Path, table: &mut toml::Table| base_args.apply(path, table);
    crate::config::FileKind::Sweep.read_config(&args.config, "facl sweep")?;
    let sweep = Sweep::load(&args.config, &own, &edit)
        .map_err(|e| args.train.task.blame_set(e.named_by(super::CONFIG_ARG)))?;
    refuse_set_of_grid_keys(&sweep, &args.train)?;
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
