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

mod bootstrap;
mod catalogue;
mod curve;
mod options;
mod report;
mod survival;

pub use bootstrap::{Estimate, MIN_PAIRS, bootstrap_mean};
pub use catalogue::{Evaluation, Measure, Metric, Window, task_metrics, transfer_metrics};
pub use curve::{
    CurveBand, asymptotic_performance, initial_performance, learning_curve, moving_average,
    stays_from, time_to_threshold, total_reward, transfer_ratio,
};
pub use options::{
    Better, Curve, CurveSpec, MetricsOptions, Threshold, ThresholdBase, resolve_curve,
};
pub use report::{Effect, MetricRow, Survival, TransferReport, TrialValue, compare};
pub use survival::{LogRank, SurvivalMedian, TrialTime, log_rank, median as survival_median};
