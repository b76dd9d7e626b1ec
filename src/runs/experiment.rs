//! A transfer study into a directory: the source, FRT and both target conditions, each
//! condition's episodes and weights, `metrics.json`, the figures, `report.md` and `run.json`.

use std::fmt::Write;
use std::path::Path;

use super::{Checkpointing, Engine, Finished, Output, Progress, to_json};
use crate::checkpoint::Preemption;
use crate::config::Task;
use crate::controller::{ActorOrCritic, Controller, Surface};
use crate::controls;
use crate::engine::{LearnerWeights, TrialJob, TrialResult};
use crate::error::{Error, Result};
use crate::experiment::{self, Experiment, ExperimentResults};
use crate::games;
use crate::metrics;
use crate::output::run_info::{self, DivergedTrial, Ran, RunInfo};
use crate::output::{self, Command, OutDir, episodes, weights, write_atomic};
use crate::report::{markdown, plots};
use crate::study::{Outputs, Study};
use crate::summary;

/// What a transfer study trained and found.
pub struct ExperimentRun {
    pub results: ExperimentResults,
    /// Both stages: the source, then both target conditions.
    pub wall_seconds: f64,
    pub agent_steps: u64,
    pub diverged: Vec<DivergedTrial>,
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

/// What an experiment writes: each condition's weights and episodes, the target's episodes again
/// in the combined `episodes.csv`, the figures, the reports and its stages' checkpoints.
fn planned_outputs(exp: &Experiment, checkpointing: &Checkpointing) -> Result<Outputs> {
    let mut outputs = Outputs::new();
    let controls = exp.spec.controls.conditions();
    let targets = ["frt", "scratch"]
        .into_iter()
        .chain(controls.iter().map(|c| c.name()))
        .map(|name| (name, &exp.target));
    for (name, task) in std::iter::once(("source", &exp.source)).chain(targets) {
        let run = task.run();
        let weights = weights::Schema::of(task, run.trials as usize).0;
        outputs.add(format!("{name}/weights.safetensors"), weights.file_bytes()?);
        let episodes = run.trials as u64 * run.episodes as u64;
        outputs.add(
            format!("{name}/episodes.csv"),
            episodes::estimated_bytes(task, episodes, false),
        );
    }
    let target = exp.target.run();
    let target_episodes =
        exp.target_conditions() as u64 * target.trials as u64 * target.episodes as u64;
    outputs.add(
        "episodes.csv",
        episodes::estimated_bytes(&exp.target, target_episodes, true),
    );
    // Learning curves, outcome rates, and the trajectories of the plotted episodes in each
    // condition.
    outputs.figures(3 + 3 * exp.plot_episodes.len() as u64);
    let trials = exp.source.run().trials as usize;
    // The source's checkpoint is kept when it finishes, interval or not: the target builds on it.
    outputs.add(
        format!("{}/source", output::CHECKPOINT_DIR),
        crate::checkpoint::estimated_bytes(&exp.source, trials)?,
    );
    checkpointing.plan(
        &mut outputs,
        "target",
        &exp.target,
        exp.target_conditions() * trials,
    )?;
    Ok(outputs)
}

/// Runs `exp` into `out`, with checkpoints stage by stage as `checkpointing` says.
pub fn run_experiment(
    exp: &Experiment,
    engine: &Engine,
    out: &Output,
    checkpointing: &Checkpointing,
    progress: &dyn Progress,
) -> Result<Finished<ExperimentRun>> {
    let (source_run, target_run) = (exp.source.run(), exp.target.run());
    exp.check_memory(crate::train::EngineMemory::before(engine.backend))?;
    let study = Study {
        command: Command::Experiment,
        identity: serde_json::json!({
            "experiment": to_json(&exp.spec)?,
            "source": to_json(&exp.source.spec)?,
            "target": to_json(&exp.target.spec)?,
        }),
        total_episodes: u64::from(source_run.trials) * u64::from(source_run.episodes)
            + exp.target_conditions() as u64
                * u64::from(target_run.trials)
                * u64::from(target_run.episodes),
        outputs: planned_outputs(exp, checkpointing)?,
        entries: &[],
        work_missing: false,
    };
    let Some(opened) = study.open(&out.dir, out.force, checkpointing.resume)? else {
        return Ok(Finished::AlreadyComplete);
    };
    let ran = train_into(
        &opened.dir,
        exp,
        engine,
        checkpointing,
        &opened.preemption,
        progress,
    );
    opened.close(ran).map(Finished::Ran)
}

/// Trains `exp`'s stages with checkpoints in `dir` and writes the study's files.
fn train_into(
    dir: &OutDir,
    exp: &Experiment,
    engine: &Engine,
    checkpointing: &Checkpointing,
    preemption: &Preemption,
    progress: &dyn Progress,
) -> Result<ExperimentRun> {
    let (source_run, target_run) = (exp.source.run(), exp.target.run());
    // The target conditions train side by side, the larger stage: its layout is what -v shows.
    let target_jobs: Vec<TrialJob> =
        std::iter::repeat_n(TrialJob::every_trial(&exp.target), exp.target_conditions())
            .flatten()
            .collect();
    super::device_layout(&target_jobs, engine, progress);
    progress.start(
        "source",
        source_run.trials as u64 * source_run.episodes as u64,
    );
    progress.start(
        "target",
        exp.target_conditions() as u64 * target_run.trials as u64 * target_run.episodes as u64,
    );
    let results = experiment::run_with(
        exp,
        engine.backend,
        &engine.gpu,
        Some(&checkpointing.checkpoints(dir, preemption, &|line| progress.note(line))),
        &|stage, n| progress.advance(stage, n),
    );
    progress.finish();
    let results = results?;

    write_condition(&dir.file("source")?, &exp.source, &results.source.results)?;
    write_condition(&dir.file("frt")?, &exp.target, &results.transfer)?;
    write_condition(&dir.file("scratch")?, &exp.target, &results.scratch)?;
    // A frozen control's weights are those of β0 = 0 training: the task's layout all the same.
    for (control, trials) in &results.controls {
        write_condition(&dir.file(control.name())?, &exp.target, trials)?;
    }
    let mut conditions = vec![("frt", &results.transfer), ("scratch", &results.scratch)];
    conditions.extend(results.controls.iter().map(|(c, t)| (c.name(), t)));
    let conditions: Vec<episodes::Condition> = conditions
        .into_iter()
        .map(|(name, results)| episodes::Condition {
            name: Some(name),
            task: &exp.target,
            results,
        })
        .collect();
    episodes::write(&dir.file("episodes.csv")?, &conditions)?;
    if let Some(references) = references_json(exp, &results) {
        write_atomic(&dir.file("references.json")?, |out| {
            out.write_all(&references)
        })?;
    }

    let json =
        serde_json::to_vec_pretty(&results.report).map_err(|e| Error::Run(format!("JSON: {e}")))?;
    write_atomic(&dir.file("metrics.json")?, |out| out.write_all(&json))?;
    let figures = draw_figures(dir, exp, &results)?;
    let text = report_markdown(exp, &results, &figures);
    write_atomic(&dir.file("report.md")?, |out| {
        out.write_all(text.as_bytes())
    })?;

    let mut diverged = summary::diverged(Some("source"), &results.source.results);
    diverged.extend(summary::diverged(Some("frt"), &results.transfer));
    diverged.extend(summary::diverged(Some("scratch"), &results.scratch));
    for (control, trials) in &results.controls {
        diverged.extend(summary::diverged(Some(control.name()), trials));
    }
    let wall_seconds = (results.source.wall + results.target_wall).as_secs_f64();
    let agent_steps = results.target_agent_steps
        + results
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
        source: crate::config::TaskFile,
        target: crate::config::TaskFile,
    }
    let configs = Configs {
        experiment: &exp.spec,
        source: exp.source.resolved_spec(),
        target: exp.target.resolved_spec(),
    };
    RunInfo::of_this_command(
        &exp.file,
        &configs,
        target_run.seed,
        Ran {
            backend: results.target_backend.to_string(),
            adapter: results.source.adapter.clone(),
            backend_note: results.source.note.clone(),
            wall_seconds,
            agent_steps,
        },
        diverged.clone(),
    )
    .save(&dir.file(run_info::RUN_INFO)?)?;
    Ok(ExperimentRun {
        results,
        wall_seconds,
        agent_steps,
        diverged,
    })
}

/// The figures drawn, as (file name, caption).
fn draw_figures(
    dir: &OutDir,
    exp: &Experiment,
    results: &ExperimentResults,
) -> Result<Vec<(String, String)>> {
    let options = &exp.spec.metrics;
    let curve = metrics::resolve_curve(&exp.target, options).map_err(|e| e.in_file(&exp.file))?;
    let transfer = metrics::learning_curve(&results.transfer, &curve, options);
    let scratch = metrics::learning_curve(&results.scratch, &curve, options);
    let mut figures = Vec::new();
    let target = exp.target.game.as_game();
    let title = format!(
        "{}, mean of {} trials (moving average of {} episodes)\nTarget task: {}",
        capitalised(&curve.label),
        exp.target.run().trials,
        options.smoothing,
        target.describe(),
    );
    let dt = exp.target.run().dt;
    let y_label = match curve.learner {
        Some(_) => format!("{} (sum of rewards)", curve.label),
        None => format!("{} (1 step = {dt} s)", curve.label),
    };
    // An outcome threshold is a rate: drawn on the outcome-rate figure, not on this curve.
    let outcome_threshold = match options.threshold {
        metrics::Threshold::Outcome { outcome, rate } => Some((outcome, rate)),
        _ => None,
    };
    // The Kaplan–Meier median the report gives, on the curve that carries the threshold (an
    // outcome threshold is drawn on the outcome-rate figure instead).
    let marker = |median: &metrics::SurvivalMedian, colour| {
        let at = median.median?;
        let bound = |b: Option<f64>| b.map_or("…".to_string(), crate::text::number);
        Some(plots::TimeMarker {
            episode: at,
            label: format!(
                "Kaplan–Meier median {} [{}, {}]",
                crate::text::number(at),
                bound(median.lo),
                bound(median.hi)
            ),
            colour,
        })
    };
    let survival = &results.report.survival;
    let threshold = outcome_threshold.is_none().then(|| plots::ThresholdMarks {
        level: results.report.threshold,
        reached: [
            marker(&survival.frt, plots::TRANSFER_COLOUR),
            marker(&survival.scratch, plots::SCRATCH_COLOUR),
        ],
    });
    plots::transfer_curves(
        &dir.file("learning_curves.png")?,
        &title,
        &y_label,
        &transfer,
        &scratch,
        threshold,
        (1400, 560),
    )?;
    figures.push((
        "learning_curves.png".to_string(),
        "Learning curves with FRT (left) and from scratch (right), as the paper's Figs. 7/8 and 13/14".to_string(),
    ));
    let rates = &results.report.outcome_rates;
    let panels = target.outcomes().len().max(1) as u32;
    plots::outcome_rates(
        &dir.file("outcome_rates.png")?,
        &format!(
            "Outcome rates per {}-episode block, mean of {} trials with {}% CI bands\nTarget task: {}",
            options.smoothing,
            exp.target.run().trials,
            crate::text::number(100.0 * options.confidence),
            target.describe(),
        ),
        rates,
        outcome_threshold,
        (480 * panels, 620),
    )?;
    figures.push((
        "outcome_rates.png".to_string(),
        "How the episodes end: the share of each block's episodes ending in each outcome, per condition".to_string(),
    ));
    let trial = exp.spec.plots.trial;
    // Each condition's trajectories, as `trajectory_{condition}_episode{e}.png`, titled in words.
    let mut draw =
        |task: &Task, results: &[TrialResult], condition: &str, what: &str| -> Result<()> {
            let Some(result) = results.iter().find(|r| r.trial == trial) else {
                return Ok(());
            };
            for trajectory in &result.trajectories {
                let record = result
                    .episodes
                    .iter()
                    .find(|e| e.episode == trajectory.episode);
                let dt = task.run().dt;
                let ending = record
                    .map(|e| {
                        let seconds = e.steps as f32 * dt;
                        format!(
                            "{} after {} steps ({seconds:.1} s)",
                            e.outcome.name(),
                            e.steps
                        )
                    })
                    .unwrap_or_default();
                let title = format!(
                    "{}, trial {trial}, episode {}: {ending}\n{}",
                    capitalised(what),
                    trajectory.episode,
                    task.game.as_game().describe(),
                );
                let name = format!("trajectory_{condition}_episode{}.png", trajectory.episode);
                plots::trajectory(
                    &dir.file(&name)?,
                    &plots::TrajectoryFigure::for_task(task, trajectory, title.clone()),
                    (800, 800),
                )?;
                figures.push((name, title));
            }
            Ok(())
        };
    draw(
        &exp.source,
        &results.source.results,
        "source",
        "source task",
    )?;
    draw(&exp.target, &results.transfer, "frt", "target with FRT")?;
    draw(
        &exp.target,
        &results.scratch,
        "scratch",
        "target from scratch",
    )?;
    figures.extend(draw_surfaces(dir, exp, results)?);
    Ok(figures)
}

/// `references.json`: the target's straight lines and the no-learning control's last window,
/// where the experiment has them.
fn references_json(exp: &Experiment, results: &ExperimentResults) -> Option<Vec<u8>> {
    let outcomes = exp.target.game.as_game().outcomes();
    let no_learning = results.no_learning_windows(exp).map(|[frt, scratch]| {
        serde_json::json!({
            "beta0": 0.0,
            "last_episodes": exp.spec.metrics.window,
            "frt": controls::window_json(&frt, outcomes),
            "scratch": controls::window_json(&scratch, outcomes),
        })
    });
    if no_learning.is_none() && results.straight_lines.is_none() {
        return None;
    }
    serde_json::to_vec_pretty(&serde_json::json!({
        "straight_lines": results.straight_lines,
        "no_learning": no_learning,
    }))
    .ok()
}

/// Panel size of `surfaces.png`, pixels.
const SURFACE_PANEL: (u32, u32) = (430, 440);
/// Samples per axis of each surface panel.
const SURFACE_SAMPLES: usize = 120;

/// `surfaces.png`: the runner's actor (the evader, the invader) over its first two inputs in
/// the plots trial, as the source learned it, as FRT initialised the target, and as each target
/// condition ended, on one colour scale; every other input is held at its value at the game's
/// start. A runner the source lacks, or whose two inputs it lacks, has no source panel.
fn draw_surfaces(
    dir: &OutDir,
    exp: &Experiment,
    results: &ExperimentResults,
) -> Result<Option<(String, String)>> {
    let (target, source) = (&exp.target, &exp.source);
    let runner = target.game.as_game().runner();
    let Some(index) = target.learners.iter().position(|l| l.body == runner) else {
        return Ok(None);
    };
    let learner = &target.learners[index];
    let inputs = &target.spec.learners[&learner.name].inputs;
    let trial = exp.spec.plots.trial;
    let (Some(source_weights), Some(frt), Some(scratch)) = (
        trial_weights(&results.source.results, trial),
        trial_weights(&results.transfer, trial),
        trial_weights(&results.scratch, trial),
    ) else {
        return Ok(None);
    };
    let (x, y) = (0, (inputs.len() > 1).then_some(1));
    let target_at =
        games::start_observation(target.game.as_game(), learner.body, &learner.features);
    let controller = |inputs: &[crate::config::InputSection], weights, what: &str| {
        Controller::new(
            &learner.name,
            inputs,
            weights,
            format!("{what}, trial {trial}"),
        )
    };
    let initial = experiment::transferred(&exp.plan, source_weights)?;
    let mut controllers = Vec::new();
    if let Some(s) = source.learners.iter().position(|l| l.name == learner.name) {
        let source_inputs = &source.spec.learners[&learner.name].inputs;
        let named = |i: usize| source_inputs.iter().position(|s| s.name == inputs[i].name);
        if let (Some(sx), Some(sy)) = (named(x), y.map(named).unwrap_or(Some(0))) {
            let at = games::start_observation(
                source.game.as_game(),
                source.learners[s].body,
                &source.learners[s].features,
            );
            let c = controller(source_inputs, &source_weights[s], "source");
            controllers.push((c, sx, y.map(|_| sy), at));
        }
    }
    for (weights, what) in [
        (&initial[index], "target, FRT's initial weights"),
        (&frt[index], "target with FRT, final"),
        (&scratch[index], "target from scratch, final"),
    ] {
        controllers.push((controller(inputs, weights, what), x, y, target_at.clone()));
    }
    let sampled: Vec<Surface> = controllers
        .iter()
        .map(|(c, x, y, at)| Surface::sample(c, ActorOrCritic::Actor, *x, *y, at, SURFACE_SAMPLES))
        .collect();
    let panels: Vec<plots::SurfacePanel> = controllers
        .iter()
        .zip(&sampled)
        .map(|((c, ..), surface)| plots::SurfacePanel {
            // A flat panel is not a drawing error: say why it has one colour.
            caption: if surface.is_flat() {
                format!(
                    "{} (flat: no rule of this slice was updated)",
                    capitalised(&c.provenance)
                )
            } else {
                capitalised(&c.provenance)
            },
            surface,
        })
        .collect();
    let held = sampled
        .last()
        .map(|s| s.held_text(&controllers[controllers.len() - 1].0))
        .unwrap_or_default();
    let title = format!(
        "Actor of the {} (u, {}), trial {trial}; other inputs held at the start\n{}",
        learner.name,
        learner.action.unit(),
        if held.is_empty() {
            target.game.as_game().describe()
        } else {
            format!("target: {held}")
        }
    );
    let name = "surfaces.png";
    plots::surfaces(
        &dir.file(name)?,
        &title,
        &panels,
        &format!("u ({})", learner.action.unit()),
        SURFACE_PANEL,
    )?;
    Ok(Some((name.to_string(), title)))
}

fn trial_weights(results: &[TrialResult], trial: u32) -> Option<&[LearnerWeights]> {
    results
        .iter()
        .find(|r| r.trial == trial)
        .map(|r| r.weights.as_slice())
}

fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars.next().map_or_else(String::new, |first| {
        first.to_uppercase().chain(chars).collect()
    })
}

fn report_markdown(
    exp: &Experiment,
    results: &ExperimentResults,
    figures: &[(String, String)],
) -> String {
    let mut out = String::new();
    let run = exp.target.run();
    let _ = writeln!(out, "# Transfer experiment: {}\n", exp.file.display());
    let _ = writeln!(out, "{}\n", markdown::verdict(&results.report));
    let _ = writeln!(
        out,
        "Source `{}` → target `{}`; {} trials; {} source and {} target episodes per trial; seed {}; \
         trained on `{}` in {:.1} s (source) + {:.1} s (the target conditions, side by side).\n",
        exp.spec.experiment.source.display(),
        exp.spec.experiment.target.display(),
        run.trials,
        exp.source.run().episodes,
        run.episodes,
        match exp.spec.experiment.target_seed {
            experiment::TargetSeed::Same => run.seed.to_string(),
            experiment::TargetSeed::Derived => format!(
                "{} (source; the target's, {}, derived from it)",
                exp.source.run().seed,
                run.seed
            ),
        },
        results.target_backend,
        results.source.wall.as_secs_f64(),
        results.target_wall.as_secs_f64()
    );
    let _ = writeln!(
        out,
        "Target trial k starts from source trial k's weights mapped by FRT (`frt`), or from zeros \
         (`scratch`); both use the same seeds, so the same start jitter and exploration stream.\n"
    );
    let mut conditions = vec![
        ("source", &exp.source, &results.source.results),
        ("frt", &exp.target, &results.transfer),
        ("scratch", &exp.target, &results.scratch),
    ];
    conditions.extend(
        results
            .controls
            .iter()
            .map(|(c, t)| (c.label(), &exp.target, t)),
    );
    for (name, task, results) in conditions {
        let _ = writeln!(
            out,
            "**{name}** — outcome rates, steps and return of the first learner:\n\n```\n{}```\n",
            summary::table(task, results)
        );
    }
    if let Some(lines) = &results.straight_lines {
        let _ = writeln!(
            out,
            "**References** — the {} running straight, without noise or learning, from the starts of \
             the target's first {} episodes (the best and fastest of 720 fixed headings):\n\n```\n{}```\n",
            exp.target.game.as_game().bodies()[exp.target.game.as_game().runner()].name,
            controls::REFERENCE_EPISODES.min(run.episodes),
            controls::straight_lines_text(lines)
        );
    }
    out.push_str(&markdown::render(&results.report));
    let _ = writeln!(out, "\n## Figures\n");
    for (file, caption) in figures {
        let _ = writeln!(out, "![{caption}]({file})\n\n*{caption}*\n");
    }
    out
}
