//! The per-point metrics of a task sweep: outcome rates, steps, return, area, time to threshold.

use super::spec::{BestSection, Goal, Requirement};
use crate::config::Task;
use crate::experiment::Condition;
use crate::metrics::{self, CurveSpec, Metric, MetricsOptions};

/// Pursuit: fewest steps per escape among points that (nearly) always escape. Territory: fewest
/// steps per capture among points whose guards (nearly) always capture.
pub fn default_best(task: &Task) -> BestSection {
    let outcome = task.game.as_game().outcomes()[0].name();
    BestSection {
        metric: format!("steps_per_{outcome}_last"),
        goal: Goal::Min,
        require: Some(Requirement {
            metric: format!("rate_{outcome}_last"),
            at_least: 0.99,
        }),
    }
}

/// Which part of an experiment point's transfer report a metric is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    /// The row's estimate in one target condition.
    Condition(Condition),
    /// The row's paired FRT − scratch effect (a ratio for the transfer ratio).
    Effect,
}

/// One per-point metric: its `sweep.csv` key, its description, and the catalogue's metric it
/// reads (for an experiment point, in one condition or as the paired effect).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepMetric {
    pub key: String,
    pub name: String,
    pub metric: Metric,
    /// `None` in a task sweep, whose points have one condition.
    pub part: Option<Part>,
}

impl SweepMetric {
    /// Metrics that some trials may lack (no episode ended that way), reported with their count.
    pub fn partial(&self) -> bool {
        self.metric.partial()
    }

    /// The name for a figure title: the metric's short name, with its condition (or
    /// "FRT − scratch") in an experiment sweep.
    pub fn title(&self) -> String {
        let short = self.metric.short_name();
        match self.part {
            None => self.name.clone(),
            Some(Part::Condition(c)) => format!("{short}, {}", c.name()),
            Some(Part::Effect) if self.metric.paired() => short.to_string(),
            Some(Part::Effect) => format!("{short}, FRT − scratch"),
        }
    }
}

/// A task sweep's metrics: the catalogue's task metrics, one column each.
pub fn task_sweep_metrics(
    task: &Task,
    curve: &CurveSpec,
    options: &MetricsOptions,
) -> Vec<SweepMetric> {
    metrics::task_metrics(task, curve, options)
        .into_iter()
        .map(|metric| SweepMetric {
            key: metric.key.clone(),
            name: metric.name.clone(),
            metric,
            part: None,
        })
        .collect()
}
