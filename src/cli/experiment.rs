//! `facl experiment CONFIG`: source → FRT → target with and without transfer, then the report.

use std::fmt::Write;
use std::path::PathBuf;

use clap::Args;

use super::progress::Display;
use super::{CheckpointArgs, OutArgs, TrainArgs, completed, print};
use crate::error::Result;
use crate::experiment::{Experiment, ExperimentResults};
use crate::report::transfer_metrics;
use crate::runs::{self, Finished};
use crate::text::number;
use crate::{controls, metrics};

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

pub fn main(args: ExperimentArgs) -> Result<()> {
    args.train.set_threads()?;
    crate::config::FileKind::Experiment.read_config(&args.config, "facl experiment")?;
    let overrides = args.train.task.overrides(&args.config)?;
    let exp =
        Experiment::load(&args.config, &overrides).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    if let Some(note) = &exp.note {
        eprintln!("note: {note}");
    }
    let out = args.out.output(&args.config);
    let finished = runs::run_experiment(
        &exp,
        &args.train.engine(),
        &out,
        &args.checkpoint.checkpointing(),
        &Display::new(&args.train.display),
    )?;
    let Finished::Ran(ran) = finished else {
        completed(&out);
        return Ok(());
    };
    if let Some(note) = &ran.results.source.note {
        eprintln!("note: {note}");
    }
    print(&format!(
        "experiment in {:.1} s ({:.2} M agent-steps/s) → {}\n\n",
        ran.wall_seconds,
        ran.agent_steps as f64 / ran.wall_seconds / 1e6,
        out.dir.display()
    ));
    print(&headline(&ran.results.report));
    print(&references(&exp, &ran.results));
    for d in &ran.diverged {
        eprintln!(
            "warning: {} trial {} diverged (learner {}, episode {}, step {}); it was stopped",
            d.condition.as_deref().unwrap_or(""),
            d.trial,
            d.learner,
            d.episode,
            d.step
        );
    }
    Ok(())
}

/// The no-learning control's last window and the runner's straight lines, for the terminal.
fn references(exp: &Experiment, results: &ExperimentResults) -> String {
    let mut out = String::new();
    let outcomes = exp.target.game.as_game().outcomes();
    if let Some(windows) = results.no_learning_windows(exp) {
        let _ = writeln!(
            out,
            "no-learning control (β0 = 0, same seeds), last {} episodes:",
            exp.spec.metrics.window
        );
        for (name, stats) in ["FRT", "scratch"].iter().zip(windows) {
            out.push_str(&controls::window_line(
                &format!("  {name}"),
                &stats,
                outcomes,
            ));
        }
    }
    if let Some(lines) = &results.straight_lines {
        let _ = writeln!(
            out,
            "straight lines, without noise (first {} starts):",
            controls::REFERENCE_EPISODES.min(exp.target.run().episodes)
        );
        for line in controls::straight_lines_text(lines).lines() {
            let _ = writeln!(out, "  {line}");
        }
    }
    out
}

/// The significant lines of the report, for the terminal.
fn headline(report: &metrics::TransferReport) -> String {
    let mut out = String::new();
    if report.pairs < metrics::MIN_PAIRS {
        let _ = writeln!(
            out,
            "only {} trial pairs: none is marked significant below {}; use --trials {} or more",
            report.pairs,
            metrics::MIN_PAIRS,
            metrics::MIN_PAIRS
        );
    }
    let _ = writeln!(
        out,
        "{} ({} is better), {} trial pairs:",
        report.curve.label,
        if report.curve.better == metrics::Better::Lower {
            "lower"
        } else {
            "higher"
        },
        report.pairs
    );
    let _ = writeln!(
        out,
        "{:<31} {:>8} {:>8}  FRT − scratch [{:.0}% interval]",
        "",
        "FRT",
        "scratch",
        report.options.confidence * 100.0
    );
    let mut section = None;
    for row in &report.rows {
        let (Some(t), Some(s)) = (row.transfer, row.scratch) else {
            continue;
        };
        // Windowed rows under a heading naming their window, so that each name stays short.
        if row.window != section {
            section = row.window;
            if let Some(window) = section {
                let _ = writeln!(out, "{} {} episodes:", window.name(), report.options.window);
            }
        }
        let effect = row.effect.map(effect_text).unwrap_or_default();
        let indent = if section.is_some() { "  " } else { "" };
        let name = format!("{indent}{}", row.label);
        let _ = writeln!(
            out,
            "{name:<31} {:>8} {:>8}  {effect}{}",
            number(t.mean),
            number(s.mean),
            if row.significant { " *" } else { "" }
        );
    }
    let _ = writeln!(
        out,
        "{}",
        textwrap::fill(&transfer_metrics::survival_text(report), 80)
    );
    out.push_str(&controls_headline(report));
    let mut rows = report
        .rows
        .iter()
        .chain(report.controls.iter().flat_map(|c| &c.rows));
    if rows.any(|r| r.significant) {
        let _ = writeln!(
            out,
            "* Holm-adjusted paired p ≤ {}: trial k against trial k, on the same seeds, adjusted\n  \
             over the report's {} tested rows{}. Every p and its test: report.md",
            number(1.0 - report.options.confidence),
            report.holm_family,
            if report.controls.is_empty() {
                ""
            } else {
                " (its controls' included)"
            }
        );
    }
    out
}

/// Each control's effect against FRT with learning on the two rows that tell a head start from
/// learning: time to threshold and asymptotic performance.
fn controls_headline(report: &metrics::TransferReport) -> String {
    let mut out = String::new();
    if report.controls.is_empty() {
        return out;
    }
    let _ = writeln!(
        out,
        "controls − FRT with learning, same seeds (every row: report.md):\n{:<21} {:>28} {:>28}",
        "", "time to threshold", "asymptotic performance"
    );
    for control in &report.controls {
        let effect = |key: &str| {
            let Some(row) = control.rows.iter().find(|r| r.key == key) else {
                return String::new();
            };
            row.effect.map_or("—".into(), |e| {
                format!(
                    "{}{}",
                    effect_text(e),
                    if row.significant { " *" } else { "" }
                )
            })
        };
        let _ = writeln!(
            out,
            "  {:<19} {:>28} {:>28}",
            control.name,
            effect("time_to_threshold"),
            effect("asymptotic")
        );
    }
    out
}

/// An effect with its interval, every number signed: `+2.6 [+1.25, +3.95]`.
fn effect_text(e: metrics::Estimate) -> String {
    format!("{} [{}, {}]", signed(e.mean), signed(e.lo), signed(e.hi))
}

fn signed(x: f64) -> String {
    let text = number(x);
    if x > 0.0 { format!("+{text}") } else { text }
}
