//! Transfer-learning metrics (paper §2.2, SPEC §4) of a target task trained with FRT against the
//! same task trained from scratch, each computed per trial and summarised over trials as a mean
//! with a studentized-bootstrap confidence interval (docs/statistics.md).
//!
//! Trials are paired by trial index: target trial k with and without FRT share their seeds, so the
//! FRT-vs-scratch effect of a metric is the mean of the per-trial differences (or ratios), which
//! removes the variance the two conditions share; it is tested by the paired sign-flip test and
//! marked only where Holm's adjustment over the report's rows keeps it below 1 − confidence.
//!
//! The learning curve every metric reads is a [`Curve`]: the per-episode return of one learner, or
//! the steps per episode (the paper's Figs. 13/14 for the territory game). Metrics are reported in
//! the curve's own units; whether higher or lower is better is the curve's [`Better`] (fewer steps
//! is better), and every comparison against a threshold or baseline uses that orientation.

mod bootstrap;
mod catalogue;
mod curve;
mod options;
mod report;
mod survival;

pub use bootstrap::{
    EXACT_PAIRS, Estimate, MIN_PAIRS, bootstrap_mean, holm, sign_flip_mean_p, studentized,
    studentized_with_p,
};
pub use catalogue::{Evaluation, Measure, Metric, Window, task_metrics, transfer_metrics};
pub use curve::{
    CurveBand, CurveSummary, OutcomeRates, asymptotic_performance, initial_performance,
    learning_curve, moving_average, outcome_rates, stays_from, time_to_threshold, total_reward,
    transfer_ratio,
};
pub use options::{
    Better, Curve, CurveSpec, MetricsOptions, Threshold, ThresholdBase, resolve_curve,
};
pub use report::{
    ControlReport, ControlTrials, Effect, MetricRow, RmstTest, Survival, TransferReport,
    TrialValue, compare, compare_all,
};
pub use survival::{SurvivalMedian, TrialTime, median as survival_median};
