//! The per-trial metrics of one learning curve (initial and asymptotic performance, total
//! reward, time to threshold, transfer ratio) and the mean curves with their bands that the
//! figures draw.

use serde::Serialize;

use super::bootstrap::{Estimate, bootstrap_mean, mean};
use super::options::{Better, CurveSpec, MetricsOptions, Threshold, ThresholdBase};
use crate::engine::TrialResult;
use crate::games::Outcome;

/// Mean of the first `window` values: initial performance (its FRT − scratch difference is the
/// jumpstart).
pub fn initial_performance(curve: &[f64], window: usize) -> f64 {
    mean(&curve[..window])
}

/// Mean of the last `window` values: asymptotic performance.
pub fn asymptotic_performance(curve: &[f64], window: usize) -> f64 {
    mean(&curve[curve.len() - window..])
}

/// Area under the learning curve with unit episode width: the sum over all episodes.
pub fn total_reward(curve: &[f64]) -> f64 {
    curve.iter().sum()
}

/// Trailing moving average: value e is the mean of episodes `e − width + 1 ..= e`; the curve
/// starts at episode `width − 1`, the first with a full window.
pub fn moving_average(curve: &[f64], width: usize) -> Vec<f64> {
    curve.windows(width).map(mean).collect()
}

/// Episodes needed until the moving average (width `smoothing`) reaches `threshold` in the
/// direction `better` and stays there to the end of the run: `Some(e + 1)` for the first episode
/// e from which every later window is at the threshold, `None` if the last window is not. "Stays"
/// matters where a curve starts on the good side and leaves it (early quick captures can score
/// above a slow escape): crossing once on the way down is not learning.
pub fn time_to_threshold(
    curve: &[f64],
    smoothing: usize,
    threshold: f64,
    better: Better,
) -> Option<usize> {
    reached_at(
        &moving_average(curve, smoothing),
        smoothing,
        threshold,
        better,
    )
}

/// The episode count at which a curve smoothed with width `smoothing` reaches `threshold` and
/// stays (the first window ends `smoothing` episodes in).
fn reached_at(smoothed: &[f64], smoothing: usize, threshold: f64, better: Better) -> Option<usize> {
    stays_from(smoothed, threshold, better).map(|i| i + smoothing)
}

/// The first index from which every value of `values` is at `threshold` or better; `None` if
/// the last one is not (or there are none).
pub fn stays_from(values: &[f64], threshold: f64, better: Better) -> Option<usize> {
    let sign = better.sign();
    let from = values
        .iter()
        .rposition(|&v| sign * v < sign * threshold)
        .map_or(0, |last_miss| last_miss + 1);
    (from < values.len()).then_some(from)
}

/// What a fraction threshold reads of one reference trial, computed once so that a resample or
/// relabelling of trials re-estimates the threshold from these alone.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveSummary {
    /// Mean of the first `window` episodes.
    pub initial: f64,
    /// Mean of the last `window` episodes.
    pub asymptotic: f64,
    /// The trailing moving average of width `smoothing`.
    pub smoothed: Vec<f64>,
}

impl CurveSummary {
    pub fn of(curve: &[f64], options: &MetricsOptions) -> Self {
        Self {
            initial: initial_performance(curve, options.window),
            asymptotic: asymptotic_performance(curve, options.window),
            smoothed: moving_average(curve, options.smoothing),
        }
    }

    /// [`time_to_threshold`] of the curve this summarises.
    pub fn time_to(
        &self,
        threshold: f64,
        better: Better,
        options: &MetricsOptions,
    ) -> Option<usize> {
        reached_at(&self.smoothed, options.smoothing, threshold, better)
    }
}

impl MetricsOptions {
    /// The threshold level in the curve's units, from the reference trials' `curves` (the
    /// scratch condition in a transfer study, a task sweep point's own trials), by
    /// `threshold_from` or the study's rule.
    pub fn threshold_level<C: AsRef<[f64]>>(
        &self,
        curves: &[C],
        better: Better,
        transfer_study: bool,
    ) -> f64 {
        let summaries: Vec<CurveSummary> = curves
            .iter()
            .map(|c| CurveSummary::of(c.as_ref(), self))
            .collect();
        self.threshold_of(
            &summaries.iter().collect::<Vec<_>>(),
            better,
            transfer_study,
        )
    }

    /// [`Self::threshold_level`] from the references' summaries (NaN for a fraction of none).
    pub fn threshold_of(
        &self,
        references: &[&CurveSummary],
        better: Better,
        transfer_study: bool,
    ) -> f64 {
        let f = match self.threshold {
            Threshold::Value(v) | Threshold::Outcome { rate: v, .. } => return v,
            Threshold::Fraction(_) if references.is_empty() => return f64::NAN,
            Threshold::Fraction(f) => f,
        };
        let over = |value: fn(&CurveSummary) -> f64| {
            references.iter().map(|r| value(r)).sum::<f64>() / references.len() as f64
        };
        let base = self
            .threshold_from
            .unwrap_or(ThresholdBase::default_for(transfer_study));
        let start = match base {
            ThresholdBase::First => over(|r| r.initial),
            ThresholdBase::Worst => {
                let sign = better.sign();
                let length = references
                    .iter()
                    .map(|r| r.smoothed.len())
                    .min()
                    .unwrap_or(0);
                let count = references.len() as f64;
                (0..length)
                    .map(|e| sign * references.iter().map(|r| r.smoothed[e]).sum::<f64>() / count)
                    .fold(f64::INFINITY, f64::min)
                    * sign
            }
        };
        start + f * (over(|r| r.asymptotic) - start)
    }
}

/// Transfer ratio of one trial pair: the ratio of the areas between each curve and a common
/// baseline, `Σ (s_T − b) / Σ (s_S − b)` with `s = sign·y` oriented so larger is better and `b`
/// the worst oriented value of any episode of either condition. Raw returns are negative here
/// (step penalties), so a plain ratio of areas would invert (a better, less negative area gives a
/// ratio below 1); measuring both areas above one common worst level keeps them non-negative and
/// keeps "ratio > 1" meaning "FRT accumulated more". `None` when the scratch area is zero.
pub fn transfer_ratio(
    transfer: &[f64],
    scratch: &[f64],
    baseline: f64,
    better: Better,
) -> Option<f64> {
    let sign = better.sign();
    let area = |curve: &[f64]| {
        curve
            .iter()
            .map(|&y| sign * y - sign * baseline)
            .sum::<f64>()
    };
    let denominator = area(scratch);
    (denominator > 0.0).then(|| area(transfer) / denominator)
}

/// Mean learning curve of a condition with its pointwise bootstrap band: each trial's curve is
/// smoothed by the trailing moving average of width `options.smoothing`, then, episode by episode,
/// the mean over trials and its interval are taken. `episode[i]` is the (0-based) last episode of
/// window i.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CurveBand {
    pub episode: Vec<f64>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// The rate of each outcome of a condition, per block of `options.smoothing` episodes, with
/// its bootstrap band over trials: the share of the block's episodes that end so.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutcomeRates {
    pub condition: String,
    pub outcome: Outcome,
    /// `episode[i]` is the (0-based) last episode of block i.
    #[serde(flatten)]
    pub band: CurveBand,
}

/// The outcome-rate bands of one condition's complete trials, one per outcome of the game. Non-
/// overlapping blocks, so each point rests on its own episodes (and the figure on a few dozen
/// bootstrap intervals per outcome, not one per episode).
pub fn outcome_rates(
    condition: &str,
    trials: &[&TrialResult],
    outcomes: &[Outcome],
    options: &MetricsOptions,
) -> Vec<OutcomeRates> {
    let width = options.smoothing;
    let episodes = trials.iter().map(|t| t.episodes.len()).min().unwrap_or(0);
    outcomes
        .iter()
        .map(|&outcome| {
            let indicator = CurveSpec::rate_of(outcome);
            let curves: Vec<Vec<f64>> = trials.iter().map(|t| indicator.values(t)).collect();
            let mut band = CurveBand::default();
            for block in 0..episodes / width {
                let span = block * width..(block + 1) * width;
                let rates: Vec<f64> = curves.iter().map(|c| mean(&c[span.clone()])).collect();
                if let Some(e) = bootstrap_mean(&rates, options) {
                    band.push(span.end as f64 - 1.0, e);
                }
            }
            OutcomeRates {
                condition: condition.to_string(),
                outcome,
                band,
            }
        })
        .collect()
}

impl CurveBand {
    fn push(&mut self, episode: f64, e: Estimate) {
        self.episode.push(episode);
        self.mean.push(e.mean);
        self.lo.push(e.lo);
        self.hi.push(e.hi);
    }
}

/// The band of one condition's complete (non-diverged) trials; see [`CurveBand`].
pub fn learning_curve(
    trials: &[TrialResult],
    curve: &CurveSpec,
    options: &MetricsOptions,
) -> CurveBand {
    let smoothed: Vec<Vec<f64>> = trials
        .iter()
        .filter(|t| t.diverged.is_none())
        .map(|t| moving_average(&curve.values(t), options.smoothing))
        .collect();
    let length = smoothed.iter().map(Vec::len).min().unwrap_or(0);
    let mut band = CurveBand::default();
    for i in 0..length {
        let column: Vec<f64> = smoothed.iter().map(|c| c[i]).collect();
        if let Some(e) = bootstrap_mean(&column, options) {
            band.push((i + options.smoothing - 1) as f64, e);
        }
    }
    band
}
