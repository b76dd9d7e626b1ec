//! Per-point statistics: each metric's mean and interval, and the `sweep.csv` table.

use super::Sweep;
use super::chunks::Collected;
use super::grid::value_text;
use crate::engine::TrialResult;
use crate::error::{Error, Result};
use crate::experiment::Condition;
use crate::metrics::{self, Estimate, Evaluation, MetricsOptions, Survival};

/// One point's statistics: each metric's estimate, and its per-trial values (by trial index,
/// `None` where a trial diverged or has no value) for the paired best-point bootstrap.
#[derive(Clone, Debug, PartialEq)]
pub struct PointStats {
    /// Trials with every episode (for an experiment: trial indices complete in every condition).
    pub complete: usize,
    /// Trials stopped because they diverged (summed over conditions).
    pub diverged: usize,
    /// The time-to-threshold level, in the curve's units.
    pub threshold: f64,
    /// Trials whose curve reaches the threshold, per condition (one entry for a task sweep).
    pub reached: Vec<usize>,
    pub estimates: Vec<Option<Estimate>>,
    pub per_trial: Vec<Vec<Option<f64>>>,
    /// An experiment sweep's time to threshold as survival data: each condition's Kaplan–Meier
    /// median and the paired RMST test, as `facl experiment` reports them.
    pub survival: Option<Survival>,
}

/// The statistics of every point from the collected episodes.
pub fn statistics(sweep: &Sweep, collected: &Collected) -> Result<Vec<PointStats>> {
    collected
        .trials
        .points()
        .enumerate()
        .map(|(p, trials)| match &sweep.experiment {
            Some(stage) => stage.point_stats(sweep, p, trials),
            None => Ok(task_point_stats(sweep, &trials[0])),
        })
        .collect()
}

/// The statistics of a task sweep's point from its trials.
pub(super) fn task_point_stats(sweep: &Sweep, trials: &[TrialResult]) -> PointStats {
    let (options, curve) = (&sweep.options, &sweep.curve);
    let episodes = sweep.episodes as usize;
    let complete: Vec<Option<&TrialResult>> = trials
        .iter()
        .map(|t| (t.episodes.len() == episodes).then_some(t))
        .collect();
    // What time to threshold reads: the curve, or an outcome threshold's indicator.
    let threshold_curve = curve.for_threshold(options);
    let curves: Vec<Vec<f64>> = complete
        .iter()
        .flatten()
        .map(|t| threshold_curve.values(t))
        .collect();
    let threshold = options.threshold_level(&curves, threshold_curve.better, false);
    let evaluation = Evaluation {
        curve,
        options,
        episodes,
        threshold,
        ratio_baseline: f64::NAN,
    };
    let per_trial: Vec<Vec<Option<f64>>> = sweep
        .metrics
        .iter()
        .map(|m| {
            complete
                .iter()
                .map(|t| evaluation.value(&m.metric, (*t)?))
                .collect()
        })
        .collect();
    let reached = curves
        .iter()
        .filter(|c| {
            metrics::time_to_threshold(c, options.smoothing, threshold, threshold_curve.better)
                .is_some()
        })
        .count();
    PointStats {
        complete: curves.len(),
        diverged: trials.len() - curves.len(),
        threshold,
        reached: vec![reached],
        estimates: estimates(&per_trial, options),
        per_trial,
        survival: None,
    }
}

/// Each metric's mean and interval over the trials that have a value.
pub fn estimates(
    per_trial: &[Vec<Option<f64>>],
    options: &MetricsOptions,
) -> Vec<Option<Estimate>> {
    per_trial
        .iter()
        .map(|values| {
            let present: Vec<f64> = values.iter().flatten().copied().collect();
            metrics::bootstrap_mean(&present, options)
        })
        .collect()
}

/// `sweep.csv`: one row per point.
pub fn sweep_csv(sweep: &Sweep, stats: &[PointStats]) -> Result<Vec<u8>> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = sweep.keys.clone();
    header.extend(["trials", "diverged", "threshold"].map(String::from));
    header.extend(sweep.grid.conditions.iter().map(|c| match c {
        Some(c) => format!("threshold_reached_{}", c.name()),
        None => "threshold_reached".to_string(),
    }));
    // An experiment sweep: each condition's Kaplan–Meier median time to threshold with its
    // interval (an open end is empty), and with both conditions the paired RMST test
    // (unadjusted p: a sweep's points are not one report's family).
    let survival_conditions: Vec<Condition> = match sweep.experiment {
        Some(_) => sweep.grid.conditions.iter().flatten().copied().collect(),
        None => Vec::new(),
    };
    for c in &survival_conditions {
        for part in ["median", "lo", "hi"] {
            header.push(format!("{}_km_{part}", c.name()));
        }
    }
    let paired = survival_conditions.len() == Condition::BOTH.len();
    if paired {
        header.extend(["rmst_difference", "rmst_p"].map(String::from));
    }
    for m in &sweep.metrics {
        for part in ["mean", "lo", "hi"] {
            header.push(format!("{}_{part}", m.key));
        }
        if m.partial() {
            header.push(format!("{}_n", m.key));
        }
    }
    let csv_error = |e: csv::Error| Error::Run(format!("sweep.csv: {e}"));
    writer.write_record(&header).map_err(csv_error)?;
    for (point, s) in sweep.points.iter().zip(stats) {
        let mut row: Vec<String> = point.values.iter().map(value_text).collect();
        row.extend([
            s.complete.to_string(),
            s.diverged.to_string(),
            s.threshold.to_string(),
        ]);
        row.extend(s.reached.iter().map(usize::to_string));
        let text = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        if let Some(survival) = &s.survival {
            for c in &survival_conditions {
                let median = match c {
                    Condition::Frt => &survival.frt,
                    Condition::Scratch => &survival.scratch,
                };
                row.extend([median.median, median.lo, median.hi].map(text));
            }
            if paired {
                let test = survival.rmst.as_ref();
                row.extend([test.map(|t| t.difference.mean), test.map(|t| t.p)].map(text));
            }
        }
        for (m, e) in sweep.metrics.iter().zip(&s.estimates) {
            match e {
                Some(e) => row.extend([e.mean, e.lo, e.hi].map(|v| v.to_string())),
                None => row.extend(["", "", ""].map(String::from)),
            }
            if m.partial() {
                row.push(e.map_or(0, |e| e.n).to_string());
            }
        }
        writer.write_record(&row).map_err(csv_error)?;
    }
    writer
        .into_inner()
        .map_err(|e| Error::Run(format!("sweep.csv: {e}")))
}
