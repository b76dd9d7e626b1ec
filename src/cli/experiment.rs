//! `facl experiment CONFIG`: source → FRT → target with and without transfer, then the report.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use clap::Args;

use super::{CheckpointArgs, OutArgs, TrainArgs, json_error, print, progress_bar};
use crate::checkpoint::Preemption;
use crate::config::Task;
use crate::engine::TrialResult;
use crate::error::{Error, Result};
use crate::experiment::{self, Experiment};
use crate::metrics;
use crate::output::{self, episodes, run_info, weights, write_atomic};
use crate::report::{markdown, plots};
use crate::summary;

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Experiment file (see configs/experiment_*.toml).
    pub config: PathBuf,
    #[command(flatten)]
    pub train: TrainArgs,
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub checkpoint: CheckpointArgs,
}

/// Writes one condition's `episodes.csv` and `weights.safetensors` into `dir`.
fn write_condition(dir: &Path, task: &Task, results: &[TrialResult]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let condition = episodes::Condition {
        name: None,
        task,
        results,
    };
    episodes::write(&dir.join("episodes.csv"), &[condition])?;
    let trials: Vec<_> = results.iter().map(|r| r.weights.as_slice()).collect();
    weights::write(&dir.join("weights.safetensors"), task, &trials)
}

/// An upper estimate of the bytes an experiment writes: each condition's weights and episodes,
/// the target's episodes again in the combined `episodes.csv`, the figures and the reports.
fn written_bytes(exp: &Experiment) -> Result<u64> {
    let mut bytes = output::SMALL_FILES_BYTES;
    for (task, conditions) in [(&exp.source, 1), (&exp.target, 2)] {
        let run = task.run();
        let episodes = run.trials as u64 * run.episodes as u64;
        let weights = weights::Schema::of(task, run.trials as usize)
            .0
            .file_bytes()?;
        bytes += conditions * (weights + episodes::estimated_bytes(task, episodes, false));
    }
    let target = exp.target.run();
    let target_episodes = 2 * target.trials as u64 * target.episodes as u64;
    bytes += episodes::estimated_bytes(&exp.target, target_episodes, true);
    // Learning curves, and the trajectories of the plotted episodes in each condition.
    let figures = 2 + 3 * exp.plot_episodes.len() as u64;
    Ok(bytes + figures * output::FIGURE_BYTES)
}

pub fn main(args: ExperimentArgs) -> Result<()> {
    args.train.set_threads()?;
    let edit = |path: &Path, table: &mut toml::Table| args.train.task.apply(path, table);
    let table =
        crate::config::read_table(&args.config).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    crate::config::FileKind::Experiment.expect(&args.config, &table, "facl experiment")?;
    let exp = Experiment::load(&args.config, &edit).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    let dir = args.out.dir(&args.config);
    let (source_run, target_run) = (exp.source.run(), exp.target.run());
    exp.check_memory()?;
    let trials = source_run.trials as usize;
    let checkpoint_bytes = args.checkpoint.checkpoint_bytes(&exp.source, trials)?
        + args.checkpoint.checkpoint_bytes(&exp.target, 2 * trials)?;
    output::check_space(
        &dir,
        args.out.force,
        written_bytes(&exp)? + checkpoint_bytes,
    )?;
    // Caught before the directory exists, so a signal that finds a run directory always
    // finds a run that saves its checkpoint and exits 75.
    let preemption = Preemption::install()?;
    if !args.checkpoint.open_dir(&dir, args.out.force)? {
        return Ok(());
    }

    let source_bar = progress_bar(
        source_run.trials as u64 * source_run.episodes as u64,
        "source",
    );
    let target_bar = progress_bar(
        2 * target_run.trials as u64 * target_run.episodes as u64,
        "target",
    );
    let outcome = experiment::run_with(
        &exp,
        args.train.backend,
        &args.train.gpu_options(),
        Some(&args.checkpoint.checkpoints(&dir, &preemption)),
        &|stage, n| match stage {
            "source" => source_bar.inc(n),
            _ => target_bar.inc(n),
        },
    );
    source_bar.finish_and_clear();
    target_bar.finish_and_clear();
    let outcome = outcome?;
    if let Some(note) = &outcome.source.note {
        eprintln!("facl: note: {note}");
    }

    write_condition(&dir.join("source"), &exp.source, &outcome.source.results)?;
    write_condition(&dir.join("frt"), &exp.target, &outcome.transfer)?;
    write_condition(&dir.join("scratch"), &exp.target, &outcome.scratch)?;
    let conditions =
        [("frt", &outcome.transfer), ("scratch", &outcome.scratch)].map(|(name, results)| {
            episodes::Condition {
                name: Some(name),
                task: &exp.target,
                results,
            }
        });
    episodes::write(&dir.join("episodes.csv"), &conditions)?;

    let report = &outcome.report;
    let json = serde_json::to_vec_pretty(report).map_err(json_error)?;
    write_atomic(&dir.join("metrics.json"), |out| out.write_all(&json))?;
    let figures = draw_figures(&dir, &exp, &outcome)?;
    let text = report_markdown(&exp, &outcome, &figures);
    write_atomic(&dir.join("report.md"), |out| out.write_all(text.as_bytes()))?;

    let mut diverged = summary::diverged(Some("source"), &outcome.source.results);
    diverged.extend(summary::diverged(Some("frt"), &outcome.transfer));
    diverged.extend(summary::diverged(Some("scratch"), &outcome.scratch));
    let wall = outcome.source.wall + outcome.target_wall;
    let agent_steps = outcome.target_agent_steps
        + outcome
            .source
            .results
            .iter()
            .flat_map(|r| &r.episodes)
            .map(|e| e.steps as u64)
            .sum::<u64>()
            * exp.source.learners.len() as u64;
    #[derive(serde::Serialize)]
    struct Configs<'a> {
        experiment: &'a experiment::ExperimentFile,
        source: &'a crate::config::TaskFile,
        target: &'a crate::config::TaskFile,
    }
    let configs = Configs {
        experiment: &exp.spec,
        source: &exp.source.spec,
        target: &exp.target.spec,
    };
    run_info::RunInfo::of_this_command(
        &args.config,
        &configs,
        target_run.seed,
        run_info::Ran {
            backend: outcome.target_backend.to_string(),
            adapter: outcome.source.adapter.clone(),
            backend_note: outcome.source.note.clone(),
            wall_seconds: wall.as_secs_f64(),
            agent_steps,
        },
        diverged.clone(),
    )
    .save(&dir.join(run_info::RUN_INFO))?;
    output::complete_run_dir(&dir)?;

    print(&format!(
        "experiment in {:.1} s ({:.2} M agent-steps/s) → {}\n\n",
        wall.as_secs_f64(),
        agent_steps as f64 / wall.as_secs_f64() / 1e6,
        dir.display()
    ));
    print(&headline(report));
    for d in &diverged {
        eprintln!(
            "facl: warning: {} trial {} diverged (learner {}, episode {}, step {}); it was stopped",
            d.condition.as_deref().unwrap_or(""),
            d.trial,
            d.learner,
            d.episode,
            d.step
        );
    }
    Ok(())
}

/// The figures drawn, as (file name, caption).
fn draw_figures(
    dir: &Path,
    exp: &Experiment,
    outcome: &experiment::ExperimentResults,
) -> Result<Vec<(String, String)>> {
    let options = &exp.spec.metrics;
    let curve = metrics::resolve_curve(&exp.target, options).map_err(|e| e.in_file(&exp.file))?;
    let transfer = metrics::learning_curve(&outcome.transfer, &curve, options);
    let scratch = metrics::learning_curve(&outcome.scratch, &curve, options);
    let mut figures = Vec::new();
    let target_name = exp.spec.experiment.target.display().to_string();
    let title = format!(
        "{target_name}: {}, mean over trials (moving average of {} episodes)",
        curve.label, options.smoothing
    );
    plots::transfer_curves(
        &dir.join("learning_curves.png"),
        &title,
        &curve.label,
        &transfer,
        &scratch,
        (1400, 560),
    )?;
    figures.push((
        "learning_curves.png".to_string(),
        "Learning curves with FRT (left) and from scratch (right), as the paper's Figs. 7/8 and 13/14".to_string(),
    ));
    let trial = exp.spec.plots.trial;
    let mut draw = |task: &Task, results: &[TrialResult], condition: &str| -> Result<()> {
        let Some(result) = results.iter().find(|r| r.trial == trial) else {
            return Ok(());
        };
        for trajectory in &result.trajectories {
            let record = result
                .episodes
                .iter()
                .find(|e| e.episode == trajectory.episode);
            let ending = record
                .map(|e| format!("{} after {} steps", e.outcome.name(), e.steps))
                .unwrap_or_default();
            let title = format!(
                "{condition}, trial {trial}, episode {}: {ending}",
                trajectory.episode
            );
            let name = format!("trajectory_{condition}_episode{}.png", trajectory.episode);
            plots::trajectory(
                &dir.join(&name),
                &plots::TrajectoryFigure::for_task(task, trajectory, title.clone()),
                (800, 800),
            )?;
            figures.push((name, title));
        }
        Ok(())
    };
    draw(&exp.source, &outcome.source.results, "source")?;
    draw(&exp.target, &outcome.transfer, "frt")?;
    draw(&exp.target, &outcome.scratch, "scratch")?;
    Ok(figures)
}

/// The significant lines of the report, for the terminal.
fn headline(report: &metrics::TransferReport) -> String {
    let mut out = String::new();
    if report.pairs < metrics::MIN_PAIRS {
        let _ = writeln!(
            out,
            "only {} trial pairs: intervals are shown, but no effect is marked significant below {} (use --trials {} or more)",
            report.pairs,
            metrics::MIN_PAIRS,
            metrics::MIN_PAIRS
        );
    }
    for row in &report.rows {
        if let (Some(t), Some(s)) = (row.transfer, row.scratch) {
            let effect = row
                .effect
                .map(|e| format!("{:+.3} [{:+.3}, {:+.3}]", e.mean, e.lo, e.hi))
                .unwrap_or_default();
            let _ = writeln!(
                out,
                "{:<70} FRT {:>11.3}  scratch {:>11.3}  effect {}{}",
                row.name,
                t.mean,
                s.mean,
                effect,
                if row.significant { "  *" } else { "" }
            );
        }
    }
    if report.rows.iter().any(|r| r.significant) {
        let _ = writeln!(
            out,
            "* the effect's 95% bootstrap interval excludes no effect (FRT − scratch, paired by trial)"
        );
    }
    out
}

fn report_markdown(
    exp: &Experiment,
    outcome: &experiment::ExperimentResults,
    figures: &[(String, String)],
) -> String {
    let mut out = String::new();
    let run = exp.target.run();
    let _ = writeln!(out, "# Transfer experiment: {}\n", exp.file.display());
    let _ = writeln!(
        out,
        "Source `{}` → target `{}`; {} trials; {} source and {} target episodes per trial; seed {}; \
         trained on `{}` in {:.1} s (source) + {:.1} s (both target conditions).\n",
        exp.spec.experiment.source.display(),
        exp.spec.experiment.target.display(),
        run.trials,
        exp.source.run().episodes,
        run.episodes,
        run.seed,
        outcome.target_backend,
        outcome.source.wall.as_secs_f64(),
        outcome.target_wall.as_secs_f64()
    );
    let _ = writeln!(
        out,
        "Target trial k starts from source trial k's weights mapped by FRT (`frt`), or from zeros \
         (`scratch`); both use the same seeds, so the same start jitter and exploration stream.\n"
    );
    for (name, task, results) in [
        ("source", &exp.source, &outcome.source.results),
        ("frt", &exp.target, &outcome.transfer),
        ("scratch", &exp.target, &outcome.scratch),
    ] {
        let _ = writeln!(
            out,
            "**{name}** — outcome rates, steps and return of the first learner:\n\n```\n{}```\n",
            summary::table(task, results)
        );
    }
    out.push_str(&markdown::render(&outcome.report));
    let _ = writeln!(out, "\n## Figures\n");
    for (file, caption) in figures {
        let _ = writeln!(out, "![{caption}]({file})\n\n*{caption}*\n");
    }
    out
}
