//! A transfer study's report: its figures (learning curves, outcome rates, trajectories, control
//! surfaces) and `report.md`, a function per section.

use super::document::{Document, Figure};
use super::{figures_section, plots, transfer_metrics};
use crate::config::Task;
use crate::controller::{ActorOrCritic, Controller, Surface};
use crate::controls;
use crate::engine::{LearnerWeights, TrialResult};
use crate::error::Result;
use crate::experiment::{self, Experiment, ExperimentResults};
use crate::games;
use crate::metrics;
use crate::output::{OutDir, write_atomic};
use crate::summary;
use crate::text::number;

/// Draws the figures of `results` into `dir` and writes `report.md` there.
pub fn write(dir: &OutDir, exp: &Experiment, results: &ExperimentResults) -> Result<()> {
    let figures = draw_figures(dir, exp, results)?;
    let text = markdown(exp, results, &figures);
    write_atomic(&dir.file("report.md")?, |out| {
        out.write_all(text.as_bytes())
    })
}

/// `report.md`: the verdict, the setup, each condition's summary, the references, the transfer
/// metrics and the figures.
fn markdown(exp: &Experiment, results: &ExperimentResults, figures: &[Figure]) -> String {
    let mut doc = Document::new();
    doc.heading(1, &format!("Transfer experiment: {}", exp.file.display()));
    doc.paragraph(&transfer_metrics::verdict(&results.report));
    doc.paragraph(&setup(exp, results));
    doc.paragraph(
        "Target trial k starts from source trial k's weights mapped by FRT (`frt`), or from zeros \
         (`scratch`); both use the same seeds, so the same start jitter and exploration stream.",
    );
    conditions(&mut doc, exp, results);
    references(&mut doc, exp, results);
    transfer_metrics::section(&mut doc, &results.report);
    figures_section(&mut doc, figures);
    doc.into_markdown()
}

/// The tasks, trials, episodes, seed, engine and training times.
fn setup(exp: &Experiment, results: &ExperimentResults) -> String {
    let run = exp.target.run();
    format!(
        "Source `{}` → target `{}`; {} trials; {} source and {} target episodes per trial; seed {}; \
         trained on `{}` in {:.1} s (source) + {:.1} s (the target conditions, side by side).",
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
    )
}

/// Each condition's outcome rates, steps and return over its first and last episodes.
fn conditions(doc: &mut Document, exp: &Experiment, results: &ExperimentResults) {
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
        doc.paragraph(&format!(
            "**{name}** — outcome rates, steps and return of the first learner:"
        ));
        doc.code(&summary::table(task, results));
    }
}

/// The target's runner on straight lines, where the experiment ran them.
fn references(doc: &mut Document, exp: &Experiment, results: &ExperimentResults) {
    let Some(lines) = &results.straight_lines else {
        return;
    };
    let game = exp.target.game.as_game();
    doc.paragraph(&format!(
        "**References** — the {} running straight, without noise or learning, from the starts of \
         the target's first {} episodes (the best and fastest of 720 fixed headings):",
        game.bodies()[game.runner()].name,
        controls::REFERENCE_EPISODES.min(exp.target.run().episodes),
    ));
    doc.code(&controls::straight_lines_text(lines));
}

/// Draws every figure, in the order the report shows them.
fn draw_figures(
    dir: &OutDir,
    exp: &Experiment,
    results: &ExperimentResults,
) -> Result<Vec<Figure>> {
    let mut figures = vec![
        learning_curves(dir, exp, results)?,
        outcome_rates(dir, exp, results)?,
    ];
    for (task, trials, condition) in [
        (
            &exp.source,
            &results.source.results,
            ("source", "source task"),
        ),
        (&exp.target, &results.transfer, ("frt", "target with FRT")),
        (
            &exp.target,
            &results.scratch,
            ("scratch", "target from scratch"),
        ),
    ] {
        figures.extend(trajectories(
            dir,
            task,
            trials,
            exp.spec.plots.trial,
            condition,
        )?);
    }
    figures.extend(surfaces(dir, exp, results)?);
    Ok(figures)
}

/// An outcome threshold is a rate: drawn on the outcome-rate figure, not on the learning curves.
fn outcome_threshold(exp: &Experiment) -> Option<(games::Outcome, f64)> {
    match exp.spec.metrics.threshold {
        metrics::Threshold::Outcome { outcome, rate } => Some((outcome, rate)),
        _ => None,
    }
}

/// `learning_curves.png`: with FRT and from scratch side by side, with the threshold and the
/// Kaplan–Meier medians the report gives.
fn learning_curves(dir: &OutDir, exp: &Experiment, results: &ExperimentResults) -> Result<Figure> {
    let options = &exp.spec.metrics;
    let curve = metrics::resolve_curve(&exp.target, options).map_err(|e| e.in_file(&exp.file))?;
    let transfer = metrics::learning_curve(&results.transfer, &curve, options);
    let scratch = metrics::learning_curve(&results.scratch, &curve, options);
    let title = format!(
        "{}, mean of {} trials (moving average of {} episodes)\nTarget task: {}",
        capitalised(&curve.label),
        exp.target.run().trials,
        options.smoothing,
        exp.target.game.as_game().describe(),
    );
    let dt = exp.target.run().dt;
    let y_label = match curve.learner {
        Some(_) => format!("{} (sum of rewards)", curve.label),
        None => format!("{} (1 step = {dt} s)", curve.label),
    };
    let marker = |median: &metrics::SurvivalMedian, colour| {
        let at = median.median?;
        let bound = |b: Option<f64>| b.map_or("…".to_string(), number);
        Some(plots::TimeMarker {
            episode: at,
            label: format!(
                "Kaplan–Meier median {} [{}, {}]",
                number(at),
                bound(median.lo),
                bound(median.hi)
            ),
            colour,
        })
    };
    let survival = &results.report.survival;
    let threshold = outcome_threshold(exp)
        .is_none()
        .then(|| plots::ThresholdMarks {
            level: results.report.threshold,
            reached: [
                marker(&survival.frt, plots::TRANSFER_COLOUR),
                marker(&survival.scratch, plots::SCRATCH_COLOUR),
            ],
        });
    let file = "learning_curves.png";
    plots::transfer_curves(
        &dir.file(file)?,
        &title,
        &y_label,
        &transfer,
        &scratch,
        threshold,
        (1400, 560),
    )?;
    Ok(Figure {
        file: file.into(),
        caption: "Learning curves with FRT (left) and from scratch (right), as the paper's Figs. \
                  7/8 and 13/14"
            .into(),
    })
}

/// `outcome_rates.png`: a panel per outcome of the game, a line per condition.
fn outcome_rates(dir: &OutDir, exp: &Experiment, results: &ExperimentResults) -> Result<Figure> {
    let options = &exp.spec.metrics;
    let target = exp.target.game.as_game();
    let panels = target.outcomes().len().max(1) as u32;
    let file = "outcome_rates.png";
    plots::outcome_rates(
        &dir.file(file)?,
        &format!(
            "Outcome rates per {}-episode block, mean of {} trials with {}% CI bands\nTarget task: {}",
            options.smoothing,
            exp.target.run().trials,
            number(100.0 * options.confidence),
            target.describe(),
        ),
        &results.report.outcome_rates,
        outcome_threshold(exp),
        (480 * panels, 620),
    )?;
    Ok(Figure {
        file: file.into(),
        caption: "How the episodes end: the share of each block's episodes ending in each \
                  outcome, per condition"
            .into(),
    })
}

/// The plotted trial's recorded episodes of one condition, as
/// `trajectory_{condition}_episode{e}.png`, titled in words (`what`).
fn trajectories(
    dir: &OutDir,
    task: &Task,
    results: &[TrialResult],
    trial: u32,
    (condition, what): (&str, &str),
) -> Result<Vec<Figure>> {
    let Some(result) = results.iter().find(|r| r.trial == trial) else {
        return Ok(Vec::new());
    };
    let mut figures = Vec::new();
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
        let file = format!("trajectory_{condition}_episode{}.png", trajectory.episode);
        plots::trajectory(
            &dir.file(&file)?,
            &plots::TrajectoryFigure::for_task(task, trajectory, title.clone()),
            (800, 800),
        )?;
        figures.push(Figure {
            file,
            caption: title,
        });
    }
    Ok(figures)
}

/// Panel size of `surfaces.png`, pixels.
const SURFACE_PANEL: (u32, u32) = (430, 440);
/// Samples per axis of each surface panel.
const SURFACE_SAMPLES: usize = 120;

/// `surfaces.png`: the runner's actor (the evader, the invader) over its first two inputs in
/// the plots trial, as the source learned it, as FRT initialised the target, and as each target
/// condition ended, on one colour scale; every other input is held at its value at the game's
/// start. A runner the source lacks, or whose two inputs it lacks, has no source panel.
fn surfaces(dir: &OutDir, exp: &Experiment, results: &ExperimentResults) -> Result<Option<Figure>> {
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
    let file = "surfaces.png";
    plots::surfaces(
        &dir.file(file)?,
        &title,
        &panels,
        &format!("u ({})", learner.action.unit()),
        SURFACE_PANEL,
    )?;
    Ok(Some(Figure {
        file: file.into(),
        caption: title,
    }))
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
