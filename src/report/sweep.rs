//! A complete sweep's report: its figures (metrics against the parameter for one key, heat maps
//! for two) and `report.md`, a function per section. The numbers are the sweep's own
//! (`sweep::stats`, `sweep::best`); nothing here depends on timings, so resumed, sharded and
//! whole runs agree.

use plotters::style::full_palette::GREEN_800;

use super::document::{Document, Figure, Table};
use super::{figures_section, plots};
use crate::error::Result;
use crate::metrics::{Estimate, Measure};
use crate::output::{OutDir, write_atomic};
use crate::sweep::best::{Choice, Confirmation, censored, metric_index};
use crate::sweep::grid::{axis_name, describe_point, episodes_text, numeric_axis, value_text};
use crate::sweep::{Goal, PointStats, Sweep, SweepMetric};
use crate::text::{counted, number};

/// Draws the figures of a complete sweep into `dir` and writes `report.md` there.
pub fn write(dir: &OutDir, sweep: &Sweep, stats: &[PointStats], choice: &Choice) -> Result<()> {
    let figures = draw_figures(dir, sweep, stats, choice)?;
    let text = markdown(sweep, stats, choice, &figures);
    write_atomic(&dir.file("report.md")?, |out| {
        out.write_all(text.as_bytes())
    })
}

/// `report.md`: the setup, the criterion, the best point and how sure it is, a table of the
/// points and the figures.
fn markdown(sweep: &Sweep, stats: &[PointStats], choice: &Choice, figures: &[Figure]) -> String {
    let mut doc = Document::new();
    doc.heading(1, &format!("Sweep: {}", sweep.file.display()));
    setup(&mut doc, sweep);
    best_point(&mut doc, sweep, stats, choice);
    points(&mut doc, sweep, stats, choice);
    figures_section(&mut doc, figures);
    doc.into_markdown()
}

/// The base, the grid, trials and seed; the common random numbers; with an experiment base
/// what each point runs; the intervals.
fn setup(doc: &mut Document, sweep: &Sweep) {
    let run = sweep.points[0].task.run();
    doc.paragraph(&format!(
        "Base {} `{}`; {} points ({}); {} trials per point, {} episodes each; seed {}.",
        if sweep.experiment.is_some() {
            "experiment"
        } else {
            "task"
        },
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
    ));
    doc.paragraph(&format!(
        "Common random numbers: trial k of every point uses stream index k of seed {}, so all points \
         see the same start jitter and exploration noise draws and differ only in their parameters.",
        run.seed
    ));
    if let Some(stage) = &sweep.experiment {
        doc.paragraph(&format!(
            "Every point is a transfer study, as `facl experiment` runs it: target trial k of \
             condition `frt` starts from source trial k's final weights mapped by FRT, `scratch` \
             from zeros, on the same seed. Conditions: {}. {} trained \
             ({} episodes per trial); points with the same `source.*` values share one. Every \
             number is `metrics::compare`'s: per-condition means and the paired FRT − scratch \
             effect (`effect_*`; the transfer ratio is a mean of per-pair ratios), the threshold \
             measured on the point's scratch condition.",
            stage
                .conditions
                .iter()
                .map(|c| format!("`{}`", c.name()))
                .collect::<Vec<_>>()
                .join(", "),
            counted(stage.sources_trained().len(), "distinct source task"),
            episodes_text(&stage.sources)
        ));
    }
    let options = &sweep.options;
    doc.paragraph(&format!(
        "Intervals are {:.0}% studentized-bootstrap intervals of the mean over trials \
         ({} resamples, seed {}; docs/statistics.md); diverged trials are left out.",
        options.confidence * 100.0,
        options.resamples,
        options.seed
    ));
}

/// The criterion, then the best point, how sure the choice is, its rivals, its confirmation on
/// fresh trials and the points it cannot be told from.
fn best_point(doc: &mut Document, sweep: &Sweep, stats: &[PointStats], choice: &Choice) {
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
    doc.heading(2, "Best point");
    doc.paragraph(&format!(
        "Criterion: {} `{}` ({metric_name}){requirement}.",
        match best.goal {
            Goal::Min => "lowest mean",
            Goal::Max => "highest mean",
        },
        best.metric
    ));
    if sweep.metrics[m].metric.measure == Measure::TimeToThreshold {
        doc.paragraph(
            "A trial that never reaches the threshold is censored, not a time: a point with such \
             trials is not ranked on it (the table's \"reached\" column counts them).",
        );
    }
    let Some(b) = choice.best else {
        doc.paragraph("No point meets the criterion.");
        return;
    };
    doc.paragraph(&format!(
        "**{}**: {metric_name} {}.",
        describe_point(sweep, b),
        estimate_text(stats[b].estimates[m])
    ));
    let position = choice
        .eligible
        .iter()
        .position(|&p| p == b)
        .expect("eligible");
    doc.paragraph(&format!(
        "How sure: it is best in {:.1}% of {} paired bootstrap resamples (trial indices drawn \
         jointly for all points; {} of {} points eligible).",
        100.0 * choice.probability[position],
        sweep.options.resamples,
        choice.eligible.len(),
        sweep.points.len()
    ));
    let too_few = (sweep.trials as usize) < crate::metrics::MIN_PAIRS;
    if too_few {
        doc.paragraph(&format!(
            "**Too few trials to trust this:** {} per point; a bootstrap of so few \
             resamples the same values, so the share above says how alike they are, not \
             how sure the choice is. Run {} or more.",
            counted(sweep.trials as usize, "trial"),
            crate::metrics::MIN_PAIRS
        ));
    }
    let rivals = rivals(sweep, choice, b);
    if !rivals.is_empty() {
        doc.list(rivals);
    }
    doc.paragraph(&confirmation_text(sweep, choice));
    doc.paragraph(&if choice.overlapping.is_empty() {
        "No other eligible point's interval overlaps the best one's.".to_string()
    } else {
        format!(
            "Eligible points whose interval overlaps the best one's: {}.",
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
        )
    });
}

/// The five eligible points other than `best` most often best in the resamples, as
/// `point: best in x%`.
fn rivals(sweep: &Sweep, choice: &Choice, best: usize) -> Vec<String> {
    let mut rivals: Vec<(usize, f64)> = choice
        .eligible
        .iter()
        .zip(&choice.probability)
        .filter(|&(&p, &q)| p != best && q > 0.0)
        .map(|(&p, &q)| (p, q))
        .collect();
    rivals.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    rivals
        .iter()
        .take(5)
        .map(|&(p, q)| format!("{}: best in {:.1}%", describe_point(sweep, p), 100.0 * q))
        .collect()
}

/// A row per point: its values, the shown metrics, its trials and how many reached the
/// threshold; then where every number is, and why there is no figure over more than two keys.
fn points(doc: &mut Document, sweep: &Sweep, stats: &[PointStats], choice: &Choice) {
    doc.heading(2, "Points");
    let shown: Vec<usize> = shown_metrics(sweep)
        .iter()
        .map(|key| metric_index(sweep, key))
        .collect();
    let mut header: Vec<String> = sweep.keys.iter().map(|k| format!("`{k}`")).collect();
    header.extend(shown.iter().map(|&i| sweep.metrics[i].name.clone()));
    header.push("trials (diverged)".into());
    header.push(match &sweep.experiment {
        Some(stage) => format!(
            "threshold reached ({})",
            stage
                .conditions
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(" / ")
        ),
        None => "threshold reached".into(),
    });
    let mut table = Table::new(header);
    for (p, s) in stats.iter().enumerate() {
        let mut cells: Vec<String> = sweep.points[p].values.iter().map(value_text).collect();
        cells.extend(shown.iter().map(|&i| estimate_text(s.estimates[i])));
        cells.push(format!("{} ({})", s.complete, s.diverged));
        cells.push(
            s.reached
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(" / "),
        );
        if Some(p) == choice.best {
            cells[0] = format!("**{}**", cells[0]);
        }
        table.row(cells);
    }
    doc.table(&table);
    doc.paragraph(&format!(
        "Every metric with its interval is in `sweep.csv` (windows: the last {} episodes); \
         every episode, with the point's parameters as columns, in `episodes.csv`.",
        sweep.options.window
    ));
    if sweep.keys.len() > 2 {
        doc.paragraph(&format!(
            "No figure: a sweep over {} keys has no single line or heatmap; plot `sweep.csv`.",
            sweep.keys.len()
        ));
    }
}

/// Draws the figures: the main metrics against the parameter (one key; one line per condition
/// for an experiment sweep), heatmaps of the best and required metrics (two keys); nothing for
/// more keys.
fn draw_figures(
    dir: &OutDir,
    sweep: &Sweep,
    stats: &[PointStats],
    choice: &Choice,
) -> Result<Vec<Figure>> {
    match sweep.keys.len() {
        1 => Ok(vec![metrics_figure(dir, sweep, stats, choice)?]),
        2 => heatmaps(dir, sweep, stats, choice),
        _ => Ok(Vec::new()),
    }
}

/// The tick labels of key `k`'s values.
fn ticks(sweep: &Sweep, k: usize) -> Vec<String> {
    sweep.spec.grid[&sweep.keys[k]]
        .iter()
        .map(value_text)
        .collect()
}

/// `sweep.png`: a panel per metric against the one swept key, the best point ringed; a panel
/// that says nothing new is named in the caption instead of drawn.
fn metrics_figure(
    dir: &OutDir,
    sweep: &Sweep,
    stats: &[PointStats],
    choice: &Choice,
) -> Result<Figure> {
    let colour = |label: &str| match label {
        "scratch" => plots::SCRATCH_COLOUR,
        DIFFERENCE | RATIO => GREEN_800,
        _ => plots::TRANSFER_COLOUR,
    };
    let percent = sweep.options.confidence * 100.0;
    let numeric = numeric_axis(sweep, 0);
    let x = |p: usize| numeric.as_ref().map_or(p as f64, |xs| xs[p]);
    let best = metric_index(sweep, &sweep.best.metric);
    let mut panels: Vec<plots::IntervalPanel> = Vec::new();
    let mut left_out: Vec<String> = Vec::new();
    for (title, series) in panel_metrics(sweep) {
        let first = metric_index(sweep, &series[0].1);
        let reference = series.iter().find_map(|(label, _)| match label.as_str() {
            DIFFERENCE => Some(0.0),
            RATIO => Some(1.0),
            _ => None,
        });
        let panel = plots::IntervalPanel {
            reference,
            title: title.clone(),
            y_label: sweep.metrics[first].metric.unit(&sweep.curve).to_string(),
            rings_best: series
                .iter()
                .any(|(_, key)| metric_index(sweep, key) == best),
            series: series
                .into_iter()
                .map(|(label, key)| {
                    let m = metric_index(sweep, &key);
                    plots::IntervalSeries {
                        colour: colour(&label),
                        label,
                        points: (0..stats.len())
                            .filter_map(|p| stats[p].estimates[m].map(|e| (x(p), e)))
                            .collect(),
                    }
                })
                .collect(),
        };
        // A panel that says nothing new is named in the caption instead of drawn: one
        // equal at every point, or one that repeats a panel already drawn.
        let estimates = |panel: &plots::IntervalPanel| -> Vec<[f64; 3]> {
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|(_, e)| [e.mean, e.lo, e.hi]))
                .collect()
        };
        let values = estimates(&panel);
        let flat = values.windows(2).all(|w| w[0] == w[1]) && !values.is_empty();
        let repeats = panels.iter().find(|p| estimates(p) == values);
        if panel.rings_best {
            panels.push(panel);
        } else if flat {
            left_out.push(format!("{title}: {} at every point", number(values[0][0])));
        } else if let Some(shown) = repeats {
            left_out.push(format!("{title}: the same as {}", shown.title));
        } else {
            panels.push(panel);
        }
    }
    let tick_names = ticks(sweep, 0);
    let file = "sweep.png";
    plots::metric_vs_parameter(
        &dir.file(file)?,
        &format!(
            "{} per point: mean and {percent:.0}% bootstrap interval{}",
            counted(sweep.trials as usize, "trial"),
            if choice.best.is_some() {
                " (ring: best point)"
            } else {
                ""
            }
        ),
        &axis_name(&sweep.keys[0]),
        numeric.is_none().then_some(tick_names.as_slice()),
        &panels,
        choice.best.map(x),
        if panels.len() > 4 { 3 } else { 2 },
    )?;
    let mut caption = format!(
        "Per-point metrics against {} with {percent:.0}% intervals{}",
        sweep.keys[0],
        if choice.best.is_some() {
            "; the ring marks the best point"
        } else {
            ""
        }
    );
    if !left_out.is_empty() {
        caption += &format!(" (not drawn: {})", left_out.join("; "));
    }
    Ok(Figure {
        file: file.into(),
        caption,
    })
}

/// `heatmap_{metric}.png` of the first two shown metrics over the two swept keys, the best
/// point framed.
fn heatmaps(
    dir: &OutDir,
    sweep: &Sweep,
    stats: &[PointStats],
    choice: &Choice,
) -> Result<Vec<Figure>> {
    let (xs, ys) = (ticks(sweep, 1), ticks(sweep, 0));
    let mut figures = Vec::new();
    for key in shown_metrics(sweep).iter().take(2) {
        let m = metric_index(sweep, key);
        // Points are key-0-major: row r holds the points of the r-th value of key 0.
        let cells: Vec<Vec<plots::HeatCell>> = stats
            .chunks(xs.len())
            .map(|row| {
                row.iter()
                    .map(|s| plots::HeatCell {
                        value: s.estimates[m].map(|e| e.mean),
                        censored: censored(sweep, s, m),
                    })
                    .collect()
            })
            .collect();
        let file = format!("heatmap_{key}.png");
        let unit = sweep.metrics[m].metric.unit(&sweep.curve);
        let mut notes = vec![format!(
            "mean over {}",
            counted(sweep.trials as usize, "trial")
        )];
        if cells.iter().flatten().any(|c| c.censored) {
            notes.push("*: over the trials that reached it".into());
        }
        if choice.best.is_some() {
            notes.push("framed: the best point".into());
        }
        plots::heatmap(
            &dir.file(&file)?,
            &format!(
                "{} ({unit})\n{}",
                sweep.metrics[m].title(),
                notes.join("; ")
            ),
            (&axis_name(&sweep.keys[1]), &xs),
            (&axis_name(&sweep.keys[0]), &ys),
            &cells,
            unit,
            choice.best.map(|b| (b / xs.len(), b % xs.len())),
        )?;
        figures.push(Figure {
            file,
            caption: format!("Mean {} per point", sweep.metrics[m].name),
        });
    }
    Ok(figures)
}

/// The metrics the report's table shows, best and required first.
fn shown_metrics(sweep: &Sweep) -> Vec<String> {
    let mut shown = vec![sweep.best.metric.clone()];
    shown.extend(sweep.best.require.iter().map(|r| r.metric.clone()));
    let more: Vec<String> = match &sweep.experiment {
        Some(stage) => stage
            .conditions
            .iter()
            .flat_map(|c| {
                ["time_to_threshold", "asymptotic"].map(|row| format!("{}_{row}", c.name()))
            })
            .chain(["effect_time_to_threshold", "effect_transfer_ratio"].map(String::from))
            .collect(),
        None => ["steps_last", "return_last"].map(String::from).to_vec(),
    };
    for key in more {
        if !shown.contains(&key) && sweep.metrics.iter().any(|m| m.key == key) {
            shown.push(key);
        }
    }
    shown
}

/// The panels of the one-key figure, each (y label, [(series label, metric key)]): a task
/// sweep's shown metrics one per panel; an experiment sweep's report rows with one line per
/// condition, then the effects of the best metric's row and the transfer ratio.
fn panel_metrics(sweep: &Sweep) -> Vec<(String, Vec<(String, String)>)> {
    let name = |key: &str| sweep.metrics[metric_index(sweep, key)].name.clone();
    let Some(stage) = &sweep.experiment else {
        return shown_metrics(sweep)
            .into_iter()
            .map(|key| (name(&key), vec![(String::new(), key)]))
            .collect();
    };
    let row_of = |key: &str| sweep.metrics[metric_index(sweep, key)].metric.key.clone();
    let best_row = row_of(&sweep.best.metric);
    let mut rows = vec![best_row.clone()];
    for row in ["time_to_threshold", "asymptotic", "jumpstart"] {
        if !rows.iter().any(|r| r == row) {
            rows.push(row.to_string());
        }
    }
    let mut panels: Vec<(String, Vec<(String, String)>)> = rows
        .iter()
        .filter_map(|row| {
            let series: Vec<(String, String)> = stage
                .conditions
                .iter()
                .map(|c| (c.name().to_string(), format!("{}_{row}", c.name())))
                .filter(|(_, key)| sweep.metrics.iter().any(|m| &m.key == key))
                .collect();
            let first = series.first()?.1.clone();
            let label = sweep.metrics[metric_index(sweep, &first)]
                .metric
                .short_name()
                .to_string();
            Some((label, series))
        })
        .collect();
    let mut effects = vec![format!("effect_{best_row}"), "effect_transfer_ratio".into()];
    effects.dedup();
    for key in effects {
        if sweep.metrics.iter().any(|m| m.key == key) {
            let metric = &sweep.metrics[metric_index(sweep, &key)];
            panels.push((metric.title(), vec![(effect_label(metric).into(), key)]));
        }
    }
    panels
}

/// The series label of an effect: a difference of FRT and scratch, or (a transfer ratio) their
/// ratio.
const DIFFERENCE: &str = "FRT − scratch";
const RATIO: &str = "FRT / scratch";

fn effect_label(metric: &SweepMetric) -> &'static str {
    if metric.metric.paired() {
        RATIO
    } else {
        DIFFERENCE
    }
}

fn estimate_text(e: Option<Estimate>) -> String {
    e.map_or("—".into(), |e| {
        format!("{} [{}, {}]", number(e.mean), number(e.lo), number(e.hi))
    })
}

/// Whether the best point held on fresh trials, in one paragraph: the search chose it on its
/// own trials, so only this says it is the best rather than the luckiest.
fn confirmation_text(sweep: &Sweep, choice: &Choice) -> String {
    let Some(c) = &choice.confirmation else {
        return "**Not confirmed on fresh trials:** no other point is eligible to compare it with."
            .to_string();
    };
    let Confirmation {
        runner_up,
        first_trial,
        trials,
        lead,
        p,
        meets_requirement,
        confirmed,
        ..
    } = c;
    let verdict = if *confirmed {
        "**Confirmed on fresh trials**".to_string()
    } else {
        "**Not confirmed on fresh trials** (read it as one of the best points, not the best)"
            .to_string()
    };
    let requirement = match (sweep.best.require.as_ref(), meets_requirement) {
        (Some(_), false) => " It no longer meets the requirement there.",
        _ => "",
    };
    format!(
        "{verdict}: trained again beside the runner-up, {}, on trials {}–{} (stream indices the \
         search never used, {} each), it leads by {} in {} (paired by trial; positive favours it), \
         sign-flip p = {}.{requirement}",
        describe_point(sweep, *runner_up),
        first_trial,
        first_trial + trials - 1,
        trials,
        estimate_text(*lead),
        sweep.best.metric,
        p.map_or("—".to_string(), number),
    )
}
