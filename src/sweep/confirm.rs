//! The best point judged again on fresh trials. The search chose it on its own trials, so its
//! lead there is biased upwards (the winner's curse); the report names it the best point only
//! when it still beats the runner-up on trials the search never saw.

use super::Sweep;
use super::best::{Choice, Confirmation, metric_index};
use super::spec::Goal;
use super::stats::{PointStats, task_point_stats};
use crate::engine::gpu::GpuOptions;
use crate::engine::{StartWeights, TrialJob, TrialResult};
use crate::error::Result;
use crate::experiment::{Condition, Transferred};
use crate::metrics;
use crate::train::{self, Backend};

/// Trains the chosen best point and the runner-up (the eligible point with the next best mean)
/// on `sweep.trials` fresh trials each, common to both, and tests the best point's lead there.
/// `None` when there is no best point or no other eligible point.
pub fn confirm(
    sweep: &Sweep,
    stats: &[PointStats],
    choice: &Choice,
    backend: Backend,
    gpu_options: &GpuOptions,
) -> Result<Option<Confirmation>> {
    let Some(best) = choice.best else {
        return Ok(None);
    };
    let m = metric_index(sweep, &sweep.best.metric);
    let sign = if sweep.best.goal == Goal::Min {
        -1.0
    } else {
        1.0
    };
    let score = |p: usize| sign * stats[p].estimates[m].map_or(f64::NAN, |e| e.mean);
    let Some(runner_up) = choice
        .eligible
        .iter()
        .copied()
        .filter(|&p| p != best)
        .max_by(|&a, &b| score(a).total_cmp(&score(b)).then(b.cmp(&a)))
    else {
        return Ok(None);
    };
    let first_trial = sweep.trials;
    let fresh = [best, runner_up].map(|p| fresh_stats(sweep, p, first_trial, backend, gpu_options));
    let [best_stats, runner_stats] = fresh;
    let fresh = [best_stats?, runner_stats?];
    let leads: Vec<f64> = fresh[0].per_trial[m]
        .iter()
        .zip(&fresh[1].per_trial[m])
        .filter_map(|(b, r)| Some(sign * (b.as_ref()? - r.as_ref()?)))
        .collect();
    let options = &sweep.options;
    let lead = metrics::bootstrap_mean(&leads, options);
    let p = metrics::sign_flip_mean_p(&leads, options);
    let meets_requirement = sweep.best.require.as_ref().is_none_or(|r| {
        fresh[0].estimates[metric_index(sweep, &r.metric)].is_some_and(|e| e.mean >= r.at_least)
    });
    let confirmed = meets_requirement
        && leads.len() >= metrics::MIN_PAIRS
        && lead.is_some_and(|l| l.mean > 0.0)
        && p.is_some_and(|p| p <= 1.0 - options.confidence);
    Ok(Some(Confirmation {
        best,
        runner_up,
        first_trial,
        trials: sweep.trials,
        lead,
        p,
        meets_requirement,
        confirmed,
    }))
}

/// Point `p`'s statistics over `sweep.trials` trials from stream index `first` on: for an
/// experiment sweep, its source trained on them, FRT from each source trial, and each condition
/// of the target, as the sweep trains its points.
fn fresh_stats(
    sweep: &Sweep,
    p: usize,
    first: u32,
    backend: Backend,
    gpu_options: &GpuOptions,
) -> Result<PointStats> {
    let point = &sweep.points[p];
    let trials = first..first + sweep.trials;
    let train = |jobs: &[TrialJob]| train::train_with(jobs, backend, gpu_options, &|_| {});
    let (Some(stage), Some(transfer)) = (&sweep.experiment, &point.transfer) else {
        let jobs: Vec<TrialJob> = trials.map(|k| TrialJob::new(&point.task, k)).collect();
        return Ok(task_point_stats(sweep, &train(&jobs)?.results));
    };
    let sources = match stage.conditions.contains(&Condition::Frt) {
        true => {
            let source = &stage.sources[transfer.source];
            let jobs: Vec<TrialJob> = trials.clone().map(|k| TrialJob::new(source, k)).collect();
            train(&jobs)?.results
        }
        false => Vec::new(),
    };
    let starts: Vec<Transferred> = sources
        .iter()
        .map(|r| Transferred {
            plan: &transfer.plan,
            source: &r.weights,
        })
        .collect();
    let mut jobs = Vec::new();
    for &condition in &stage.conditions {
        for (i, k) in trials.clone().enumerate() {
            jobs.push(TrialJob {
                initial: (condition == Condition::Frt).then(|| &starts[i] as &dyn StartWeights),
                ..TrialJob::new(&point.task, k)
            });
        }
    }
    // The statistics index trials from 0, as the search's are.
    let renumbered = |mut r: TrialResult| {
        r.trial -= first;
        r
    };
    let mut results = train(&jobs)?.results.into_iter().map(renumbered);
    let per_condition: Vec<Vec<TrialResult>> = stage
        .conditions
        .iter()
        .map(|_| results.by_ref().take(sweep.trials as usize).collect())
        .collect();
    stage.point_stats(sweep, p, &per_condition)
}
