//! The transfer report: each metric per condition and the paired FRT-vs-scratch effect, one row
//! per metric.

use serde::Serialize;

use super::bootstrap::{
    Estimate, MIN_PAIRS, bootstrap_mean, holm, sign_flip_mean_p, studentized_with_p,
};
use super::catalogue::{Evaluation, Measure, Metric, Window, transfer_metrics};
use super::curve::{CurveSummary, time_to_threshold};
use super::options::{Better, CurveSpec, MetricsOptions, resolve_curve};
use super::survival::{self, SurvivalMedian, TrialTime};
use crate::config::Task;
use crate::engine::TrialResult;
use crate::error::KeyError;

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
    /// The name without its window or definition (`Metric::label`), and the window.
    #[serde(skip)]
    pub label: String,
    #[serde(skip)]
    pub window: Option<Window>,
    pub better: Better,
    /// The FRT condition's estimate (`frt` in `metrics.json`, as every output names it).
    #[serde(rename = "frt")]
    pub transfer: Option<Estimate>,
    pub scratch: Option<Estimate>,
    pub effect_kind: Effect,
    pub effect: Option<Estimate>,
    /// Two-sided p of the paired sign-flip test of no effect (of the log ratio for a ratio).
    pub p: Option<f64>,
    /// `p` adjusted by Holm over every row of the report that has one.
    pub p_holm: Option<f64>,
    /// `p_holm` is at most 1 − `confidence` and the effect rests on at least `MIN_PAIRS` pairs.
    /// The interval is reported beside it but does not decide it.
    pub significant: bool,
    #[serde(rename = "frt_values")]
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
    #[serde(rename = "frt_trials")]
    pub transfer_trials: usize,
    pub scratch_trials: usize,
    pub pairs: usize,
    /// Trials left out because they diverged (their curves stop early).
    #[serde(rename = "diverged_frt")]
    pub diverged_transfer: Vec<u32>,
    pub diverged_scratch: Vec<u32>,
    /// The resolved threshold level, in the curve's units.
    pub threshold: f64,
    #[serde(rename = "reached_frt")]
    pub reached_transfer: usize,
    pub reached_scratch: usize,
    /// Time to threshold as survival data (trials that never reach it censored at the run's
    /// length): each condition's Kaplan–Meier median and the paired restricted-mean test.
    pub survival: Survival,
    /// The common baseline `b` of the transfer ratio, in the curve's units.
    pub ratio_baseline: f64,
    /// The game's capture point of rational play (`Game::capture_point`), for the capture-distance
    /// row.
    pub capture_point: Option<[f64; 2]>,
    /// How the game finds it (`Game::capture_point_rule`), for the report's definition.
    #[serde(skip)]
    pub capture_point_rule: &'static str,
    pub rows: Vec<MetricRow>,
}

/// Time to threshold of both conditions as survival data.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Survival {
    pub frt: SurvivalMedian,
    pub scratch: SurvivalMedian,
    /// The paired test of the restricted mean survival time at the run's length: a trial's time
    /// to threshold capped at the run's length is its restricted survival time, so this is the
    /// `time_to_threshold` row's effect and sign-flip test, pairs kept by seed.
    pub rmst: Option<RmstTest>,
}

/// The paired RMST comparison (FRT − scratch, episodes).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RmstTest {
    /// The restriction: the run's length.
    pub horizon: f64,
    pub difference: Estimate,
    pub p: f64,
    pub p_holm: Option<f64>,
}

/// The trials whose curves are complete, and the indices of those that diverged.
fn complete(trials: &[TrialResult], episodes: usize) -> (Vec<&TrialResult>, Vec<u32>) {
    let (kept, dropped): (Vec<&TrialResult>, Vec<&TrialResult>) = trials
        .iter()
        .partition(|t| t.diverged.is_none() && t.episodes.len() == episodes);
    (kept, dropped.iter().map(|t| t.trial).collect())
}

/// A metric's values per trial of one condition.
fn values_of(
    trials: &[&TrialResult],
    value: impl Fn(&TrialResult) -> Option<f64>,
) -> Vec<TrialValue> {
    trials
        .iter()
        .filter_map(|t| {
            value(t).map(|value| TrialValue {
                trial: t.trial,
                value,
            })
        })
        .collect()
}

impl MetricRow {
    /// The row of `metric` with its effect and test (marked later, from Holm's p), before any
    /// per-condition estimate or value is filled in.
    fn of(metric: &Metric, effect_kind: Effect, effect: Option<Estimate>, p: Option<f64>) -> Self {
        Self {
            key: metric.key.clone(),
            name: metric.name.clone(),
            label: metric.label.clone(),
            window: metric.window(),
            better: metric.better,
            transfer: None,
            scratch: None,
            effect_kind,
            effect,
            p,
            p_holm: None,
            significant: false,
            transfer_values: Vec::new(),
            scratch_values: Vec::new(),
        }
    }
}

/// A row compared by the paired difference of per-trial values; `times` gives the time to
/// threshold's effect and test with the threshold re-estimated in every resample.
fn difference_row(
    metric: &Metric,
    transfer: &[&TrialResult],
    scratch: &[&TrialResult],
    evaluation: &Evaluation,
    times: &PairedTimes,
) -> MetricRow {
    let transfer_values = values_of(transfer, |t| evaluation.value(metric, t));
    let scratch_values = values_of(scratch, |t| evaluation.value(metric, t));
    let differences: Vec<f64> = transfer_values
        .iter()
        .filter_map(|t| {
            scratch_values
                .iter()
                .find(|s| s.trial == t.trial)
                .map(|s| t.value - s.value)
        })
        .collect();
    let options = evaluation.options;
    let plain = |v: &[TrialValue]| v.iter().map(|t| t.value).collect::<Vec<_>>();
    let (effect, p) = if metric.measure == Measure::TimeToThreshold {
        times.effect_and_p(options)
    } else {
        (
            bootstrap_mean(&differences, options),
            sign_flip_mean_p(&differences, options),
        )
    };
    MetricRow {
        transfer: bootstrap_mean(&plain(&transfer_values), options),
        scratch: bootstrap_mean(&plain(&scratch_values), options),
        transfer_values,
        scratch_values,
        ..MetricRow::of(metric, Effect::Difference, effect, p)
    }
}

/// A row of a trial pair's ratio: one value per pair, no per-condition estimate.
fn ratio_row(
    metric: &Metric,
    transfer: &[&TrialResult],
    scratch: &[&TrialResult],
    evaluation: &Evaluation,
) -> MetricRow {
    let ratios = values_of(transfer, |t| {
        let s = scratch.iter().find(|s| s.trial == t.trial)?;
        evaluation.pair_value(metric, t, s)
    });
    let values: Vec<f64> = ratios.iter().map(|r| r.value).collect();
    let effect = bootstrap_mean(&values, evaluation.options);
    // Relabelling a pair inverts its ratio, so the test is of the log ratios (symmetric about 0
    // under no effect); a ratio of 0 has no log and leaves the row untested.
    let p = values
        .iter()
        .all(|&r| r > 0.0)
        .then(|| values.iter().map(|r| r.ln()).collect::<Vec<_>>())
        .and_then(|logs| sign_flip_mean_p(&logs, evaluation.options));
    MetricRow {
        transfer_values: ratios,
        ..MetricRow::of(metric, Effect::Ratio, effect, p)
    }
}

/// The time to threshold of each trial pair, as what its threshold is estimated from: the
/// threshold comes from the scratch trials, so a resample of pairs or a relabelling of FRT and
/// scratch within pairs changes it, and every resample and relabelling re-estimates it.
struct PairedTimes<'a> {
    pairs: Vec<(CurveSummary, CurveSummary)>,
    better: Better,
    episodes: usize,
    options: &'a MetricsOptions,
}

impl PairedTimes<'_> {
    /// FRT − scratch times of the `drawn` pairs (by index), the threshold estimated from their
    /// scratch trials.
    fn differences(&self, drawn: &[usize]) -> Vec<f64> {
        let references: Vec<&CurveSummary> = drawn.iter().map(|&i| &self.pairs[i].1).collect();
        let threshold = self.options.threshold_of(&references, self.better, true);
        let time = |c: &CurveSummary| {
            c.time_to(threshold, self.better, self.options)
                .unwrap_or(self.episodes) as f64
        };
        drawn
            .iter()
            .map(|&i| time(&self.pairs[i].0) - time(&self.pairs[i].1))
            .collect()
    }

    /// The effect with its interval and the bootstrap-t p, the threshold re-estimated in every
    /// resample (`studentized_with_p` says why not a sign flip).
    fn effect_and_p(&self, options: &MetricsOptions) -> (Option<Estimate>, Option<f64>) {
        studentized_with_p(self.pairs.len(), |drawn| self.differences(drawn), options).unzip()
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
    let curves =
        |trials: &[&TrialResult]| trials.iter().map(|t| curve.values(t)).collect::<Vec<_>>();
    let (transfer_curves, scratch_curves) = (curves(&transfer), curves(&scratch));

    let threshold = options.threshold_level(&scratch_curves, curve.better, true);
    let sign = curve.better.sign();
    let ratio_baseline = sign
        * transfer_curves
            .iter()
            .chain(&scratch_curves)
            .flatten()
            .map(|&y| sign * y)
            .fold(f64::INFINITY, f64::min);
    let times = |curves: &[Vec<f64>]| -> Vec<TrialTime> {
        curves
            .iter()
            .map(
                |c| match time_to_threshold(c, options.smoothing, threshold, curve.better) {
                    Some(e) => TrialTime {
                        time: e as f64,
                        reached: true,
                    },
                    None => TrialTime {
                        time: episodes as f64,
                        reached: false,
                    },
                },
            )
            .collect()
    };
    let (frt_times, scratch_times) = (times(&transfer_curves), times(&scratch_curves));
    let (frt_median, scratch_median) = (
        survival::median(&frt_times),
        survival::median(&scratch_times),
    );
    let (reached_transfer, reached_scratch) = (frt_median.reached, scratch_median.reached);
    let paired_times = PairedTimes {
        pairs: transfer
            .iter()
            .zip(&transfer_curves)
            .filter_map(|(t, tc)| {
                let k = scratch.iter().position(|s| s.trial == t.trial)?;
                Some((
                    CurveSummary::of(tc, options),
                    CurveSummary::of(&scratch_curves[k], options),
                ))
            })
            .collect(),
        better: curve.better,
        episodes,
        options,
    };

    let evaluation = Evaluation {
        curve: &curve,
        options,
        episodes,
        threshold,
        ratio_baseline,
    };
    let mut rows: Vec<MetricRow> = transfer_metrics(task, &curve, options)
        .iter()
        .map(|metric| {
            if metric.paired() {
                ratio_row(metric, &transfer, &scratch, &evaluation)
            } else {
                difference_row(metric, &transfer, &scratch, &evaluation, &paired_times)
            }
        })
        .collect();
    mark(&mut rows, options);
    let rmst = rows
        .iter()
        .find(|r| r.key == "time_to_threshold")
        .and_then(|r| {
            Some(RmstTest {
                horizon: episodes as f64,
                difference: r.effect?,
                p: r.p?,
                p_holm: r.p_holm,
            })
        });
    let survival = Survival {
        frt: frt_median,
        scratch: scratch_median,
        rmst,
    };

    Ok(TransferReport {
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
        survival,
        ratio_baseline,
        capture_point: task.game.as_game().capture_point(),
        capture_point_rule: task.game.as_game().capture_point_rule(),
        curve,
        episodes,
        rows,
    })
}

/// Holm's adjustment over every row with a test, and the marks from the adjusted p alone.
fn mark(rows: &mut [MetricRow], options: &MetricsOptions) {
    let adjusted = holm(&rows.iter().map(|r| r.p).collect::<Vec<_>>());
    let alpha = 1.0 - options.confidence;
    for (row, p_holm) in rows.iter_mut().zip(adjusted) {
        row.p_holm = p_holm;
        row.significant =
            p_holm.is_some_and(|p| p <= alpha) && row.effect.is_some_and(|e| e.n >= MIN_PAIRS);
    }
}
