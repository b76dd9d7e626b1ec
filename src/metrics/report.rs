//! The transfer report: each metric per condition and the paired FRT-vs-scratch effect, one row
//! per metric.

use nalgebra::Vector2;
use serde::Serialize;

use super::bootstrap::{Estimate, bootstrap_mean, mean};
use super::curve::{
    asymptotic_performance, initial_performance, moving_average, time_to_threshold, total_reward,
    transfer_ratio,
};
use super::options::{Better, CurveSpec, MetricsOptions, Threshold, resolve_curve};
use crate::config::Task;
use crate::engine::TrialResult;
use crate::error::KeyError;
use crate::games::Outcome;

/// How a metric's two conditions are compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Effect {
    /// Mean of the per-trial differences FRT − scratch; no effect is 0.
    Difference,
    /// Mean of a per-pair ratio; no effect is 1.
    Ratio,
}

impl Effect {
    pub fn null(self) -> f64 {
        match self {
            Self::Difference => 0.0,
            Self::Ratio => 1.0,
        }
    }
}

/// One metric's value of one trial.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrialValue {
    pub trial: u32,
    pub value: f64,
}

/// One row of the report: a metric per condition, and the paired effect.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MetricRow {
    /// Stable identifier, e.g. `jumpstart`, `rate_escape_last`.
    pub key: String,
    pub name: String,
    pub better: Better,
    pub transfer: Option<Estimate>,
    pub scratch: Option<Estimate>,
    pub effect_kind: Effect,
    pub effect: Option<Estimate>,
    /// The effect's interval excludes its null value (0 for a difference, 1 for a ratio) and
    /// rests on at least `MIN_PAIRS` trial pairs.
    pub significant: bool,
    pub transfer_values: Vec<TrialValue>,
    pub scratch_values: Vec<TrialValue>,
}

/// Everything a report says about one FRT-vs-scratch comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TransferReport {
    pub curve: CurveSpec,
    pub episodes: usize,
    pub options: MetricsOptions,
    /// Trials used per condition and pairs (trial indices present in both).
    pub transfer_trials: usize,
    pub scratch_trials: usize,
    pub pairs: usize,
    /// Trials left out because they diverged (their curves stop early).
    pub diverged_transfer: Vec<u32>,
    pub diverged_scratch: Vec<u32>,
    /// The resolved threshold level, in the curve's units.
    pub threshold: f64,
    pub reached_transfer: usize,
    pub reached_scratch: usize,
    /// The common baseline `b` of the transfer ratio, in the curve's units.
    pub ratio_baseline: f64,
    /// The game's capture point of rational play (`Game::capture_point`), for the capture-distance
    /// row.
    pub capture_point: Option<[f64; 2]>,
    pub rows: Vec<MetricRow>,
}

/// The trials whose curves are complete, and the indices of those that diverged.
fn complete(trials: &[TrialResult], episodes: usize) -> (Vec<&TrialResult>, Vec<u32>) {
    let (kept, dropped): (Vec<&TrialResult>, Vec<&TrialResult>) = trials
        .iter()
        .partition(|t| t.diverged.is_none() && t.episodes.len() == episodes);
    (kept, dropped.iter().map(|t| t.trial).collect())
}

/// Per-trial values of one condition, and the builder of rows from two conditions' values.
struct Rows<'a> {
    transfer: Vec<&'a TrialResult>,
    scratch: Vec<&'a TrialResult>,
    options: &'a MetricsOptions,
    rows: Vec<MetricRow>,
}

impl<'a> Rows<'a> {
    /// A metric computed per trial by `metric` (`None` where a trial has no value), compared by
    /// the paired difference.
    fn push(
        &mut self,
        key: String,
        name: String,
        better: Better,
        metric: impl Fn(&TrialResult) -> Option<f64>,
    ) {
        let values = |trials: &[&TrialResult]| -> Vec<TrialValue> {
            trials
                .iter()
                .filter_map(|t| {
                    metric(t).map(|value| TrialValue {
                        trial: t.trial,
                        value,
                    })
                })
                .collect()
        };
        let transfer_values = values(&self.transfer);
        let scratch_values = values(&self.scratch);
        let differences: Vec<f64> = transfer_values
            .iter()
            .filter_map(|t| {
                scratch_values
                    .iter()
                    .find(|s| s.trial == t.trial)
                    .map(|s| t.value - s.value)
            })
            .collect();
        let plain = |v: &[TrialValue]| v.iter().map(|t| t.value).collect::<Vec<_>>();
        let effect = bootstrap_mean(&differences, self.options);
        self.rows.push(MetricRow {
            key,
            name,
            better,
            transfer: bootstrap_mean(&plain(&transfer_values), self.options),
            scratch: bootstrap_mean(&plain(&scratch_values), self.options),
            effect_kind: Effect::Difference,
            significant: effect.is_some_and(|e| e.significant_against(Effect::Difference.null())),
            effect,
            transfer_values,
            scratch_values,
        });
    }
}

/// Computes every metric of the target `task` trained with FRT (`transfer`) and from scratch.
/// Trials are paired by `TrialResult::trial`; diverged trials are left out and listed.
pub fn compare(
    task: &Task,
    transfer: &[TrialResult],
    scratch: &[TrialResult],
    options: &MetricsOptions,
) -> Result<TransferReport, KeyError> {
    let episodes = task.run().episodes as usize;
    options.validate(episodes)?;
    let curve = resolve_curve(task, options)?;
    let (transfer, diverged_transfer) = complete(transfer, episodes);
    let (scratch, diverged_scratch) = complete(scratch, episodes);
    let w = options.window;
    let curves =
        |trials: &[&TrialResult]| trials.iter().map(|t| curve.values(t)).collect::<Vec<_>>();
    let (transfer_curves, scratch_curves) = (curves(&transfer), curves(&scratch));

    let threshold = match options.threshold {
        Threshold::Value(v) => v,
        Threshold::Fraction(f) => {
            let level = |metric: fn(&[f64], usize) -> f64| {
                mean(
                    &scratch_curves
                        .iter()
                        .map(|c| metric(c, w))
                        .collect::<Vec<_>>(),
                )
            };
            // From the worst level of scratch's mean smoothed curve, not its first episodes: with
            // step penalties a curve can start high (quick captures) and dip before it improves.
            let sign = curve.better.sign();
            let smoothed: Vec<Vec<f64>> = scratch_curves
                .iter()
                .map(|c| moving_average(c, options.smoothing))
                .collect();
            let length = smoothed.iter().map(Vec::len).min().unwrap_or(0);
            let worst = (0..length)
                .map(|e| sign * mean(&smoothed.iter().map(|c| c[e]).collect::<Vec<_>>()))
                .fold(f64::INFINITY, f64::min)
                * sign;
            let last = level(asymptotic_performance);
            worst + f * (last - worst)
        }
    };
    let sign = curve.better.sign();
    let ratio_baseline = sign
        * transfer_curves
            .iter()
            .chain(&scratch_curves)
            .flatten()
            .map(|&y| sign * y)
            .fold(f64::INFINITY, f64::min);
    let reached = |curves: &[Vec<f64>]| {
        curves
            .iter()
            .filter(|c| time_to_threshold(c, options.smoothing, threshold, curve.better).is_some())
            .count()
    };
    let (reached_transfer, reached_scratch) = (reached(&transfer_curves), reached(&scratch_curves));

    let mut rows = Rows {
        transfer: transfer.clone(),
        scratch: scratch.clone(),
        options,
        rows: Vec::new(),
    };
    let c = &curve;
    rows.push(
        "jumpstart".into(),
        format!("jumpstart (mean {} over the first {w} episodes)", c.label),
        c.better,
        |t| Some(initial_performance(&c.values(t), w)),
    );
    rows.push(
        "asymptotic".into(),
        format!(
            "asymptotic performance (mean {} over the last {w} episodes)",
            c.label
        ),
        c.better,
        |t| Some(asymptotic_performance(&c.values(t), w)),
    );
    rows.push(
        "total".into(),
        format!(
            "{} (area under the {} curve)",
            if c.learner.is_some() {
                "total reward"
            } else {
                "total steps"
            },
            c.label
        ),
        c.better,
        |t| Some(total_reward(&c.values(t))),
    );
    rows.push(
        "time_to_threshold".into(),
        "time to threshold (episodes)".into(),
        Better::Lower,
        |t| {
            Some(
                time_to_threshold(&c.values(t), options.smoothing, threshold, c.better)
                    .unwrap_or(episodes) as f64,
            )
        },
    );
    rows.rows.push(ratio_row(
        &transfer,
        &scratch,
        &curve,
        ratio_baseline,
        options,
    ));

    let windows = [("first", 0..w), ("last", episodes - w..episodes)];
    for (which, range) in &windows {
        for &outcome in task.game.as_game().outcomes() {
            rows.push(
                format!("rate_{}_{which}", outcome.name()),
                format!("{} rate, {which} {w} episodes", outcome.name()),
                Better::Neither,
                |t| {
                    let hits = t.episodes[range.clone()]
                        .iter()
                        .filter(|e| e.outcome == outcome)
                        .count();
                    Some(hits as f64 / w as f64)
                },
            );
        }
        rows.push(
            format!("steps_{which}"),
            format!("steps per episode, {which} {w} episodes"),
            if curve.learner.is_none() {
                Better::Lower
            } else {
                Better::Neither
            },
            |t| {
                Some(mean(
                    &t.episodes[range.clone()]
                        .iter()
                        .map(|e| f64::from(e.steps))
                        .collect::<Vec<_>>(),
                ))
            },
        );
    }

    // Steps of the episodes that end in each terminal outcome, to judge learned play against the
    // analytic optimum (e.g. the straight-line escape of pursuit 1 vs 1).
    let last = episodes - w..episodes;
    let game = task.game.as_game();
    for &outcome in game.outcomes().iter().filter(|o| o.is_terminal()) {
        rows.push(
            format!("steps_per_{}_last", outcome.name()),
            format!("steps per {} episode, last {w} episodes", outcome.name()),
            Better::Neither,
            |t| {
                let steps: Vec<f64> = t.episodes[last.clone()]
                    .iter()
                    .filter(|e| e.outcome == outcome)
                    .map(|e| f64::from(e.steps))
                    .collect();
                (!steps.is_empty()).then(|| mean(&steps))
            },
        );
    }

    let capture_point = game.capture_point();
    if let Some(point) = capture_point.map(|[x, y]| Vector2::new(x, y)) {
        rows.push(
            "capture_distance_last".into(),
            format!("distance of captures from the rational capture point, last {w} episodes"),
            Better::Lower,
            |t| {
                let distances: Vec<f64> = t.episodes[last.clone()]
                    .iter()
                    .filter(|e| e.outcome == Outcome::Capture)
                    .map(|e| {
                        let b = e.final_bodies[game.runner()];
                        (Vector2::new(f64::from(b.x), f64::from(b.y)) - point).norm()
                    })
                    .collect();
                (!distances.is_empty()).then(|| mean(&distances))
            },
        );
    }

    Ok(TransferReport {
        curve,
        episodes,
        options: options.clone(),
        transfer_trials: transfer.len(),
        scratch_trials: scratch.len(),
        pairs: transfer
            .iter()
            .filter(|t| scratch.iter().any(|s| s.trial == t.trial))
            .count(),
        diverged_transfer,
        diverged_scratch,
        threshold,
        reached_transfer,
        reached_scratch,
        ratio_baseline,
        capture_point,
        rows: rows.rows,
    })
}

fn ratio_row(
    transfer: &[&TrialResult],
    scratch: &[&TrialResult],
    curve: &CurveSpec,
    baseline: f64,
    options: &MetricsOptions,
) -> MetricRow {
    let ratios: Vec<TrialValue> = transfer
        .iter()
        .filter_map(|t| {
            let s = scratch.iter().find(|s| s.trial == t.trial)?;
            transfer_ratio(&curve.values(t), &curve.values(s), baseline, curve.better).map(
                |value| TrialValue {
                    trial: t.trial,
                    value,
                },
            )
        })
        .collect();
    let effect = bootstrap_mean(&ratios.iter().map(|r| r.value).collect::<Vec<_>>(), options);
    MetricRow {
        key: "transfer_ratio".into(),
        name: format!(
            "transfer ratio (areas of the {} curve above the common worst level)",
            curve.label
        ),
        better: Better::Higher,
        transfer: None,
        scratch: None,
        effect_kind: Effect::Ratio,
        significant: effect.is_some_and(|e| e.significant_against(Effect::Ratio.null())),
        effect,
        transfer_values: ratios,
        scratch_values: Vec::new(),
    }
}
