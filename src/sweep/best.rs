//! The best point by the sweep's criterion, and how sure that choice is.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::Sweep;
use super::spec::Goal;
use super::stats::PointStats;
use crate::metrics::{Estimate, Measure};
/// The best point and how sure the choice is.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// Points meeting the requirement with a value of the metric.
    pub eligible: Vec<usize>,
    pub best: Option<usize>,
    /// How often each eligible point is best when trials are resampled (jointly across points),
    /// in the order of `eligible`.
    pub probability: Vec<f64>,
    /// Eligible points whose interval of the metric overlaps the best one's.
    pub overlapping: Vec<usize>,
    /// The best point against the runner-up on fresh trials, once the sweep is complete
    /// (`confirm::confirm`); `None` until then, or where there is nothing to confirm.
    pub confirmation: Option<Confirmation>,
}

/// The best point against the runner-up on fresh trials.
#[derive(Clone, Debug, PartialEq)]
pub struct Confirmation {
    pub best: usize,
    pub runner_up: usize,
    /// The fresh trials' stream indices: `first_trial..first_trial + trials`, after the search's.
    pub first_trial: u32,
    pub trials: u32,
    /// Best − runner-up on the fresh trials, paired by trial index, signed so that a positive
    /// difference favours the best point (for a `min` goal, runner-up − best).
    pub lead: Option<Estimate>,
    /// Two-sided sign-flip p of no lead.
    pub p: Option<f64>,
    /// The best point still meets the requirement on the fresh trials.
    pub meets_requirement: bool,
    pub confirmed: bool,
}

pub fn metric_index(sweep: &Sweep, key: &str) -> usize {
    sweep
        .metrics
        .iter()
        .position(|m| m.key == key)
        .expect("metric keys are checked when the sweep is built")
}

/// Whether metric `m` of a point leaves out trials: a time to threshold of a trial that never
/// reached it is censored, not a value, so the point's mean is over the trials that did.
pub fn censored(sweep: &Sweep, point: &PointStats, m: usize) -> bool {
    sweep.metrics[m].metric.measure == Measure::TimeToThreshold
        && point.reached.iter().any(|&r| r < point.complete)
}

/// Picks the best point by `sweep.best`. The probability that it is best is a paired bootstrap:
/// each resample draws trial indices with replacement and uses the same indices at every point
/// (trial k shares its random numbers across points), then finds the best eligible point by the
/// resampled means; eligibility itself is fixed by the full-sample means.
pub fn choose(sweep: &Sweep, stats: &[PointStats]) -> Choice {
    let best = &sweep.best;
    let m = metric_index(sweep, &best.metric);
    let sign = if best.goal == Goal::Min { -1.0 } else { 1.0 };
    // A point with censored trials is not ranked on the metric.
    let eligible: Vec<usize> = (0..stats.len())
        .filter(|&p| stats[p].estimates[m].is_some())
        .filter(|&p| !censored(sweep, &stats[p], m))
        .filter(|&p| {
            best.require.as_ref().is_none_or(|r| {
                stats[p].estimates[metric_index(sweep, &r.metric)]
                    .is_some_and(|e| e.mean >= r.at_least)
            })
        })
        .collect();
    let score = |p: usize| sign * stats[p].estimates[m].map_or(f64::NAN, |e| e.mean);
    let chosen = eligible
        .iter()
        .copied()
        .max_by(|&a, &b| score(a).total_cmp(&score(b)).then(b.cmp(&a)));
    let trials = sweep.trials as usize;
    let options = &sweep.options;
    let mut wins = vec![0usize; eligible.len()];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let mut picks = vec![0usize; trials];
    for _ in 0..options.resamples {
        for k in picks.iter_mut() {
            *k = rng.random_range(0..trials);
        }
        let resampled = |p: usize| {
            let values: Vec<f64> = picks
                .iter()
                .filter_map(|&k| stats[p].per_trial[m][k])
                .collect();
            if values.is_empty() {
                f64::NEG_INFINITY
            } else {
                sign * values.iter().sum::<f64>() / values.len() as f64
            }
        };
        let scores: Vec<f64> = eligible.iter().map(|&p| resampled(p)).collect();
        if let Some(winner) = (0..eligible.len())
            .filter(|&i| scores[i] > f64::NEG_INFINITY)
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
        {
            wins[winner] += 1;
        }
    }
    let probability = wins
        .iter()
        .map(|&w| w as f64 / options.resamples as f64)
        .collect();
    let overlapping = match chosen.and_then(|b| stats[b].estimates[m]) {
        Some(b) => eligible
            .iter()
            .copied()
            .filter(|&p| Some(p) != chosen)
            .filter(|&p| stats[p].estimates[m].is_some_and(|e| e.lo <= b.hi && e.hi >= b.lo))
            .collect(),
        None => Vec::new(),
    };
    Choice {
        eligible,
        best: chosen,
        probability,
        overlapping,
        confirmation: None,
    }
}
