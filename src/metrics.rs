//! Transfer-learning metrics (paper §2.2, SPEC §4) of a target task trained with FRT against the
//! same task trained from scratch, each computed per trial and summarised over trials as a mean
//! with a percentile-bootstrap confidence interval.
//!
//! Trials are paired by trial index: target trial k with and without FRT share their seeds, so the
//! FRT-vs-scratch effect of a metric is the bootstrap mean of the per-trial differences (or ratios),
//! which removes the variance the two conditions share.
//!
//! The learning curve every metric reads is a [`Curve`]: the per-episode return of one learner, or
//! the steps per episode (the paper's Figs. 13/14 for the territory game). Metrics are reported in
//! the curve's own units; whether higher or lower is better is the curve's [`Better`] (fewer steps
//! is better), and every comparison against a threshold or baseline uses that orientation.

use nalgebra::Vector2;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::config::Task;
use crate::engine::TrialResult;
use crate::error::KeyError;
use crate::games::{DefaultCurve, Outcome};

/// Settings of the metrics, embeddable as a table of an experiment config; every key has a default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsOptions {
    /// The learning curve; `None` takes the game's default (`Game::default_curve`): the first
    /// learner's return for pursuit, steps per episode for the territory game.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curve: Option<Curve>,
    /// Episodes averaged for initial performance (the first `window`), asymptotic performance
    /// (the last `window`), and for outcome rates and steps per episode in those two windows.
    pub window: usize,
    /// Width of the trailing moving average applied before testing the threshold and for the
    /// plotted learning curves.
    pub smoothing: usize,
    pub threshold: Threshold,
    /// Bootstrap resamples per interval.
    pub resamples: usize,
    /// Coverage of the intervals, in (0, 1).
    pub confidence: f64,
    /// Seed of the bootstrap generator (Xoshiro256++), so a report is reproducible.
    pub seed: u64,
}

impl Default for MetricsOptions {
    fn default() -> Self {
        Self {
            curve: None,
            window: 50,
            smoothing: 20,
            threshold: Threshold::Fraction(0.9),
            resamples: 10_000,
            confidence: 0.95,
            seed: 1,
        }
    }
}

impl MetricsOptions {
    /// Checks the settings against an experiment of `episodes` episodes per trial; keys are
    /// relative to the metrics table.
    pub fn validate(&self, episodes: usize) -> Result<(), KeyError> {
        let within = |key: &str, value: usize| {
            if value == 0 || value > episodes {
                Err(KeyError::new(
                    key,
                    format!(
                        "{value} is not allowed: must be between 1 and the {episodes} episodes per trial"
                    ),
                ))
            } else {
                Ok(())
            }
        };
        within("window", self.window)?;
        within("smoothing", self.smoothing)?;
        if self.resamples == 0 {
            return Err(KeyError::new("resamples", "must be at least 1"));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(KeyError::new(
                "confidence",
                format!(
                    "{} is not allowed: must lie strictly between 0 and 1",
                    self.confidence
                ),
            ));
        }
        if let Threshold::Fraction(f) = self.threshold
            && !f.is_finite()
        {
            return Err(KeyError::new(
                "threshold.fraction",
                "must be a finite number",
            ));
        }
        if let Threshold::Value(v) = self.threshold
            && !v.is_finite()
        {
            return Err(KeyError::new("threshold.value", "must be a finite number"));
        }
        Ok(())
    }
}

/// Which per-episode quantity the transfer metrics read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Curve {
    /// Undiscounted return of the named learner (higher is better).
    Return { learner: String },
    /// Steps per episode (fewer is better: the game ends sooner).
    Steps,
}

/// The performance level that "time to threshold" waits for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Threshold {
    /// `W + f·(F − W)`, with `W` the worst level of the scratch condition's mean smoothed curve
    /// and `F` its asymptotic performance averaged over its trials: a level learning from
    /// scratch demonstrably reaches (f ≤ 1), measured from where it was worst (a curve with step
    /// penalties can start high, with quick captures, and dip before it improves).
    Fraction(f64),
    /// A fixed level in the curve's units.
    Value(f64),
}

/// Which direction of a metric is an improvement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Better {
    Higher,
    Lower,
    /// Depends on whose side one takes (e.g. capture rate when both sides learn).
    Neither,
}

impl Better {
    /// +1 when higher is better, −1 when lower is: multiplying by it turns "better" into "larger".
    fn sign(self) -> f64 {
        if self == Self::Lower { -1.0 } else { 1.0 }
    }
}

/// A curve resolved against a task: which learner's return (if any), its label and orientation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CurveSpec {
    /// Learner index for a return curve; `None` for steps per episode.
    #[serde(skip)]
    pub learner: Option<usize>,
    pub label: String,
    pub better: Better,
}

impl CurveSpec {
    /// The curve of one trial, one value per episode.
    pub fn values(&self, trial: &TrialResult) -> Vec<f64> {
        trial
            .episodes
            .iter()
            .map(|e| match self.learner {
                Some(l) => f64::from(e.returns[l]),
                None => f64::from(e.steps),
            })
            .collect()
    }
}

/// Resolves `options.curve` (or the game's default) against the target task.
pub fn resolve_curve(task: &Task, options: &MetricsOptions) -> Result<CurveSpec, KeyError> {
    let default = match task.game.as_game().default_curve() {
        DefaultCurve::FirstLearnerReturn => Curve::Return {
            learner: task.learners[0].name.clone(),
        },
        DefaultCurve::Steps => Curve::Steps,
    };
    match options.curve.clone().unwrap_or(default) {
        Curve::Steps => Ok(CurveSpec {
            learner: None,
            label: "steps per episode".into(),
            better: Better::Lower,
        }),
        Curve::Return { learner } => {
            let index = task
                .learners
                .iter()
                .position(|l| l.name == learner)
                .ok_or_else(|| {
                    let names: Vec<_> = task.learners.iter().map(|l| l.name.as_str()).collect();
                    KeyError::new(
                        "curve.return.learner",
                        format!(
                            "unknown learner \"{learner}\"; allowed: {}",
                            names.join(", ")
                        ),
                    )
                })?;
            Ok(CurveSpec {
                learner: Some(index),
                label: format!("return of {learner}"),
                better: Better::Higher,
            })
        }
    }
}

/// A mean over trials with its bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    /// Trials (or trial pairs) the estimate is made from.
    pub n: usize,
}

/// The fewest trial pairs whose bootstrap interval may mark an effect significant. Below it the
/// percentile bootstrap cannot be trusted: one pair's interval is a single point and two pairs'
/// resample means take three values, so an effect of one or two trials would always look certain.
pub const MIN_PAIRS: usize = 5;

impl Estimate {
    /// The interval excludes `null` and rests on at least `MIN_PAIRS` pairs.
    pub fn significant_against(&self, null: f64) -> bool {
        self.n >= MIN_PAIRS && self.excludes(null)
    }

    pub fn excludes(&self, value: f64) -> bool {
        value < self.lo || value > self.hi
    }
}

/// Mean of `values` with its percentile-bootstrap interval: `resamples` resamples of the values
/// with replacement, the interval being the (1 − c)/2 and (1 + c)/2 quantiles of their means
/// (linear interpolation between order statistics). `None` for no values. The generator is
/// seeded afresh from `options.seed` on every call, so an interval depends only on its values.
pub fn bootstrap_mean(values: &[f64], options: &MetricsOptions) -> Option<Estimate> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let mut means: Vec<f64> = (0..options.resamples)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let tail = (1.0 - options.confidence) / 2.0;
    Some(Estimate {
        mean,
        lo: quantile(&means, tail),
        hi: quantile(&means, 1.0 - tail),
        n,
    })
}

/// Quantile `p` of sorted values, interpolating linearly between order statistics.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let position = p * (sorted.len() - 1) as f64;
    let below = position.floor() as usize;
    let above = position.ceil() as usize;
    sorted[below] + (sorted[above] - sorted[below]) * (position - below as f64)
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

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
    let sign = better.sign();
    let smoothed = moving_average(curve, smoothing);
    match smoothed.iter().rposition(|&v| sign * v < sign * threshold) {
        None => (!smoothed.is_empty()).then_some(smoothing),
        Some(last_miss) if last_miss + 1 < smoothed.len() => Some(last_miss + 1 + smoothing),
        Some(_) => None,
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

/// Mean learning curve of a condition with its pointwise bootstrap band: each trial's curve is
/// smoothed by the trailing moving average of width `options.smoothing`, then, episode by episode,
/// the mean over trials and its interval are taken. `episode[i]` is the (0-based) last episode of
/// window i.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CurveBand {
    pub episode: Vec<f64>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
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
    let mut band = CurveBand {
        episode: Vec::with_capacity(length),
        mean: Vec::with_capacity(length),
        lo: Vec::with_capacity(length),
        hi: Vec::with_capacity(length),
    };
    for i in 0..length {
        let column: Vec<f64> = smoothed.iter().map(|c| c[i]).collect();
        if let Some(e) = bootstrap_mean(&column, options) {
            band.episode.push((i + options.smoothing - 1) as f64);
            band.mean.push(e.mean);
            band.lo.push(e.lo);
            band.hi.push(e.hi);
        }
    }
    band
}
