//! The per-point metrics of a task sweep: outcome rates, steps, return, area, time to threshold.

use super::spec::{BestSection, Goal, Requirement};
use crate::config::Task;
use crate::experiment::Condition;
use crate::games::Outcome;
use crate::metrics::CurveSpec;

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

#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    Rate(Outcome),
    Steps,
    StepsPer(Outcome),
    Return,
    Total,
    TimeToThreshold,
    /// A row of `metrics::compare`'s report (by its key) of an experiment point.
    Transfer {
        row: String,
        part: Part,
    },
}

/// One per-point metric: its `sweep.csv` key, its description, and how a trial's value is found.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricDef {
    pub key: String,
    pub name: String,
    pub kind: Kind,
}

impl MetricDef {
    /// Metrics that some trials may lack (no episode ended that way), reported with their count.
    pub fn partial(&self) -> bool {
        match &self.kind {
            Kind::StepsPer(_) => true,
            Kind::Transfer { row, .. } => {
                row.starts_with("steps_per_") || row.starts_with("capture_distance")
            }
            _ => false,
        }
    }
}

pub fn metric_defs(task: &Task, w: usize, curve: &CurveSpec) -> Vec<MetricDef> {
    let def = |key: String, name: String, kind| MetricDef { key, name, kind };
    let outcomes = task.game.as_game().outcomes();
    let mut defs: Vec<MetricDef> = outcomes
        .iter()
        .map(|&o| {
            def(
                format!("rate_{}_last", o.name()),
                format!("{} rate, last {w} episodes", o.name()),
                Kind::Rate(o),
            )
        })
        .collect();
    defs.push(def(
        "steps_last".into(),
        format!("steps per episode, last {w} episodes"),
        Kind::Steps,
    ));
    for &o in outcomes.iter().filter(|o| o.is_terminal()) {
        defs.push(def(
            format!("steps_per_{}_last", o.name()),
            format!("steps per {} episode, last {w} episodes", o.name()),
            Kind::StepsPer(o),
        ));
    }
    defs.push(def(
        "return_last".into(),
        format!("return of {}, last {w} episodes", task.learners[0].name),
        Kind::Return,
    ));
    defs.push(def(
        "total".into(),
        format!("area under the {} curve", curve.label),
        Kind::Total,
    ));
    defs.push(def(
        "time_to_threshold".into(),
        format!(
            "episodes until the {} curve reaches the threshold",
            curve.label
        ),
        Kind::TimeToThreshold,
    ));
    defs
}
