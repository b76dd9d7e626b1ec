//! The transfer report: each metric per condition and the paired FRT-vs-scratch effect, one row
//! per metric; each control's rows with its paired effect against FRT with learning; and every
//! condition's outcome rates over the run.

use serde::Serialize;

use super::bootstrap::{
    Estimate, MIN_PAIRS, bootstrap_mean, holm, sign_flip_mean_p, studentized_with_p,
};
use super::catalogue::{Evaluation, Measure, Metric, Window, transfer_metrics};
use super::curve::{CurveSummary, OutcomeRates, outcome_rates, time_to_threshold};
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
    /// Each control's table against FRT with learning (none without `[controls]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub controls: Vec<ControlReport>,
    /// Rows with a test over all tables, the family Holm adjusts over.
    pub holm_family: usize,
    /// Per condition and outcome of the game, its rate per block of `smoothing` episodes.
    pub outcome_rates: Vec<OutcomeRates>,
}

/// A control condition's trials, to be compared with FRT with learning.
pub struct ControlTrials<'a> {
    /// The condition's name (`actor_only`), and how a report names it.
    pub name: &'a str,
    pub label: &'a str,
    pub trials: &'a [TrialResult],
}

/// One control's table: every metric of the FRT-vs-scratch table, for the control and for FRT
/// with learning, and the paired effect control − FRT (a ratio row: the control's area over
/// FRT's, above their common worst level). Time to threshold uses the report's threshold (from
/// the scratch condition).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ControlReport {
    pub name: String,
    pub label: String,
    pub trials: usize,
    /// Trial indices present in the control and with FRT.
    pub pairs: usize,
    pub diverged: Vec<u32>,
    pub reached: usize,
    pub survival: SurvivalMedian,
    /// Rows as `MetricRow`s whose first condition is the control and whose second is FRT with
    /// learning; written with those names.
    #[serde(serialize_with = "control_rows")]
    pub rows: Vec<MetricRow>,
}

/// A control's row as `metrics.json` names it.
#[derive(Serialize)]
struct ControlRow<'a> {
    key: &'a str,
    name: &'a str,
    better: Better,
    control: Option<Estimate>,
    frt: Option<Estimate>,
    effect_kind: Effect,
    /// Control − FRT with learning.
    effect: Option<Estimate>,
    p: Option<f64>,
    p_holm: Option<f64>,
    significant: bool,
    control_values: &'a [TrialValue],
    frt_values: &'a [TrialValue],
}

fn control_rows<S: serde::Serializer>(
    rows: &[MetricRow],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    s.collect_seq(rows.iter().map(|r| ControlRow {
        key: &r.key,
        name: &r.name,
        better: r.better,
        control: r.transfer,
        frt: r.scratch,
        effect_kind: r.effect_kind,
        effect: r.effect,
        p: r.p,
        p_holm: r.p_holm,
        significant: r.significant,
        control_values: &r.transfer_values,
        frt_values: &r.scratch_values,
    }))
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
    /// Where neither member of a pair is the scratch trial (a control against FRT), the scratch
    /// trial of each pair's index (if complete): a resample re-estimates the threshold from
    /// those it draws.
    references: Option<Vec<Option<CurveSummary>>>,
    better: Better,
    episodes: usize,
    options: &'a MetricsOptions,
}

impl PairedTimes<'_> {
    /// `a` − `b` times of the `drawn` pairs (by index), the threshold estimated from their
    /// scratch trials (`b`, or `references` where given).
    fn differences(&self, drawn: &[usize]) -> Vec<f64> {
        let references: Vec<&CurveSummary> = match &self.references {
            None => drawn.iter().map(|&i| &self.pairs[i].1).collect(),
            Some(scratch) => drawn.iter().filter_map(|&i| scratch[i].as_ref()).collect(),
        };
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
    compare_all(task, transfer, scratch, &[], options)
}

/// The trial of each of `trials` with the same index in `others`.
fn matched<'a>(
    trials: &[&TrialResult],
    others: &[&'a TrialResult],
) -> Vec<Option<&'a TrialResult>> {
    trials
        .iter()
        .map(|t| others.iter().find(|o| o.trial == t.trial).copied())
        .collect()
}

/// What one table compares: trials `a` against `b`, paired by index.
struct Table<'a> {
    a: &'a [&'a TrialResult],
    b: &'a [&'a TrialResult],
    /// The scratch trials the threshold is re-estimated from when neither `a` nor `b` is scratch.
    references: Option<&'a [&'a TrialResult]>,
}

/// Everything every table of one report shares.
struct Study<'a> {
    task: &'a Task,
    curve: &'a CurveSpec,
    /// The curve time to threshold reads (`CurveSpec::for_threshold`).
    threshold_curve: CurveSpec,
    options: &'a MetricsOptions,
    episodes: usize,
    threshold: f64,
}

impl Study<'_> {
    /// Each trial's time to threshold as survival data: censored at the run's length.
    fn times(&self, trials: &[&TrialResult]) -> Vec<TrialTime> {
        trials
            .iter()
            .map(|t| {
                let reached = time_to_threshold(
                    &self.threshold_curve.values(t),
                    self.options.smoothing,
                    self.threshold,
                    self.threshold_curve.better,
                );
                TrialTime {
                    time: reached.unwrap_or(self.episodes) as f64,
                    reached: reached.is_some(),
                }
            })
            .collect()
    }

    /// The worst oriented value of any episode of `a` or `b`: their transfer ratio's baseline.
    fn ratio_baseline(&self, table: &Table) -> f64 {
        let sign = self.curve.better.sign();
        sign * table
            .a
            .iter()
            .chain(table.b)
            .flat_map(|t| self.curve.values(t))
            .map(|y| sign * y)
            .fold(f64::INFINITY, f64::min)
    }

    /// The rows of every metric of `table`, with their tests (marked later, over all tables).
    fn rows(&self, table: &Table) -> (Vec<MetricRow>, f64) {
        let summary =
            |t: &TrialResult| CurveSummary::of(&self.threshold_curve.values(t), self.options);
        let partners = matched(table.a, table.b);
        let paired: Vec<(&TrialResult, &TrialResult)> = table
            .a
            .iter()
            .zip(&partners)
            .filter_map(|(a, b)| Some((*a, (*b)?)))
            .collect();
        let paired_a: Vec<&TrialResult> = paired.iter().map(|p| p.0).collect();
        let times = PairedTimes {
            pairs: paired
                .iter()
                .map(|(a, b)| (summary(a), summary(b)))
                .collect(),
            references: table.references.map(|scratch| {
                matched(&paired_a, scratch)
                    .into_iter()
                    .map(|s| s.map(summary))
                    .collect()
            }),
            better: self.threshold_curve.better,
            episodes: self.episodes,
            options: self.options,
        };
        let ratio_baseline = self.ratio_baseline(table);
        let evaluation = Evaluation {
            curve: self.curve,
            options: self.options,
            episodes: self.episodes,
            threshold: self.threshold,
            ratio_baseline,
        };
        let rows = transfer_metrics(self.task, self.curve, self.options)
            .iter()
            .map(|metric| {
                if metric.paired() {
                    ratio_row(metric, table.a, table.b, &evaluation)
                } else {
                    difference_row(metric, table.a, table.b, &evaluation, &times)
                }
            })
            .collect();
        (rows, ratio_baseline)
    }
}

/// [`compare`] with each control's table against FRT with learning; Holm adjusts over the
/// rows of every table together.
pub fn compare_all(
    task: &Task,
    transfer: &[TrialResult],
    scratch: &[TrialResult],
    controls: &[ControlTrials],
    options: &MetricsOptions,
) -> Result<TransferReport, KeyError> {
    let episodes = task.run().episodes as usize;
    options.validate(episodes)?;
    let curve = resolve_curve(task, options)?;
    let threshold_curve = curve.for_threshold(options);
    let (transfer, diverged_transfer) = complete(transfer, episodes);
    let (scratch, diverged_scratch) = complete(scratch, episodes);
    let scratch_curves: Vec<Vec<f64>> = scratch.iter().map(|t| threshold_curve.values(t)).collect();
    let threshold = options.threshold_level(&scratch_curves, threshold_curve.better, true);
    let study = Study {
        task,
        curve: &curve,
        threshold_curve,
        options,
        episodes,
        threshold,
    };
    let (frt_median, scratch_median) = (
        survival::median(&study.times(&transfer)),
        survival::median(&study.times(&scratch)),
    );
    let (reached_transfer, reached_scratch) = (frt_median.reached, scratch_median.reached);
    let (mut rows, ratio_baseline) = study.rows(&Table {
        a: &transfer,
        b: &scratch,
        references: None,
    });
    let outcomes = task.game.as_game().outcomes();
    let mut rates = outcome_rates("frt", &transfer, outcomes, options);
    rates.extend(outcome_rates("scratch", &scratch, outcomes, options));
    let mut control_reports = Vec::with_capacity(controls.len());
    for control in controls {
        let (trials, diverged) = complete(control.trials, episodes);
        let (control_rows, _) = study.rows(&Table {
            a: &trials,
            b: &transfer,
            references: Some(&scratch),
        });
        let survival = survival::median(&study.times(&trials));
        rates.extend(outcome_rates(control.name, &trials, outcomes, options));
        control_reports.push(ControlReport {
            name: control.name.into(),
            label: control.label.into(),
            trials: trials.len(),
            pairs: matched(&trials, &transfer).iter().flatten().count(),
            diverged,
            reached: survival.reached,
            survival,
            rows: control_rows,
        });
    }
    let holm_family = mark(
        rows.iter_mut()
            .chain(control_reports.iter_mut().flat_map(|c| c.rows.iter_mut())),
        options,
    );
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
        pairs: matched(&transfer, &scratch).iter().flatten().count(),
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
        controls: control_reports,
        holm_family,
        outcome_rates: rates,
    })
}

/// Holm's adjustment over every row with a test, and the marks from the adjusted p alone;
/// returns the family's size.
fn mark<'a>(rows: impl Iterator<Item = &'a mut MetricRow>, options: &MetricsOptions) -> usize {
    let mut rows: Vec<&mut MetricRow> = rows.collect();
    let adjusted = holm(&rows.iter().map(|r| r.p).collect::<Vec<_>>());
    let alpha = 1.0 - options.confidence;
    for (row, p_holm) in rows.iter_mut().zip(adjusted) {
        row.p_holm = p_holm;
        row.significant =
            p_holm.is_some_and(|p| p <= alpha) && row.effect.is_some_and(|e| e.n >= MIN_PAIRS);
    }
    rows.iter().filter(|r| r.p.is_some()).count()
}
