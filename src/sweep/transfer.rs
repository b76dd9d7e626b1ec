//! Sweeps whose base is an experiment: every point is a transfer study (source → FRT → target
//! with and without transfer on the same seeds), its numbers those of `facl experiment`.
//!
//! The base table is the experiment file's table with its two task tables inlined as `source`
//! and `target` (after the sweep's trials and the command-line overrides), so a grid key is a
//! dotted key of that table: `source.KEY` and `target.KEY` set task keys, `transfer.KEY` sets FRT
//! options. Points whose source tables are equal share one source task, trained once per trial.

use std::path::Path;

use super::metric::{Part, SweepMetric};
use super::spec::{BestSection, Goal, SweepFile};
use super::stats::PointStats;
use super::{Point, Sweep, point_error};
use crate::config::keys::Layered;
use crate::config::{self, Task};
use crate::engine::TrialResult;
use crate::error::{Error, Result};
use crate::experiment::{self, Condition, ExperimentFile};
use crate::frt::TaskPlan;
use crate::metrics::{self, CurveSpec, Effect, MetricsOptions, Threshold};

/// The experiment settings of a base table (without its inlined task tables).
fn experiment_file(base_file: &Path, base: &toml::Table) -> Result<ExperimentFile> {
    let mut table = base.clone();
    table.remove("source");
    table.remove("target");
    config::deserialize(base_file, table)
}

/// Where one point's FRT starts from.
pub struct PointTransfer {
    /// Index into the stage's distinct source tasks.
    pub source: usize,
    pub plan: TaskPlan,
}

/// The source stage and target conditions of an experiment sweep.
pub struct TransferSetup {
    pub conditions: Vec<Condition>,
    /// The distinct source tasks, in order of first use by the points.
    pub sources: Vec<Task>,
    /// Each distinct source's inlined table, by which points share it.
    source_tables: Vec<Option<toml::Value>>,
    /// The experiment's `[metrics]`, used when the sweep file has none.
    pub metrics: MetricsOptions,
}

impl TransferSetup {
    pub fn new(path: &Path, spec: &SweepFile, base: &Layered) -> Result<Self> {
        let conditions = spec
            .sweep
            .conditions
            .clone()
            .unwrap_or_else(|| Condition::BOTH.to_vec());
        let distinct = Condition::BOTH
            .iter()
            .filter(|c| conditions.contains(c))
            .count();
        if conditions.is_empty() || distinct != conditions.len() {
            return Err(Error::bad_input(
                path,
                "sweep.conditions",
                "lists each of \"frt\" and \"scratch\" at most once, and at least one of them",
            ));
        }
        Ok(Self {
            conditions,
            sources: Vec::new(),
            source_tables: Vec::new(),
            metrics: experiment_file(base.origins().file(), base.table())?.metrics,
        })
    }

    /// The source tasks that are trained: all of them when `frt` runs, none otherwise.
    pub fn sources_trained(&self) -> &[Task] {
        if self.conditions.contains(&Condition::Frt) {
            &self.sources
        } else {
            &[]
        }
    }

    /// Validates one point from the base with its grid values set, built as `facl experiment`
    /// builds its experiment; `describe` names the point.
    pub fn point(
        &mut self,
        path: &Path,
        point: Layered,
        describe: &str,
        values: Vec<toml::Value>,
    ) -> Result<Point> {
        let source_table = point.table().get("source").cloned();
        let (_, parts) = experiment::Parts::of_inlined(point, |point, within, e| {
            point_error(path, point, describe, within, e)
        })?;
        let source = match self.source_tables.iter().position(|t| *t == source_table) {
            Some(s) => s,
            None => {
                self.sources.push(parts.source);
                self.source_tables.push(source_table);
                self.sources.len() - 1
            }
        };
        Ok(Point {
            values,
            task: parts.target,
            transfer: Some(PointTransfer {
                source,
                plan: parts.plan,
            }),
        })
    }

    /// A fraction threshold is measured on the scratch condition (as `facl experiment` does).
    pub fn check_threshold(&self, path: &Path, options: &MetricsOptions) -> Result<()> {
        if matches!(options.threshold, Threshold::Fraction(_))
            && !self.conditions.contains(&Condition::Scratch)
        {
            return Err(Error::bad_input(
                path,
                "metrics.threshold",
                "a fraction threshold is a fraction of the scratch condition's way; add \"scratch\" \
                 to sweep.conditions or give a fixed level, threshold = { value = … }",
            ));
        }
        Ok(())
    }

    /// Point `p`'s statistics: `metrics::compare` of its conditions' trials (`trials[c]` in the
    /// order of `conditions`), so every number is the one `facl experiment` reports.
    pub fn point_stats(
        &self,
        sweep: &Sweep,
        p: usize,
        trials: &[Vec<TrialResult>],
    ) -> Result<PointStats> {
        let of = |condition: Condition| -> &[TrialResult] {
            self.conditions
                .iter()
                .position(|&c| c == condition)
                .map_or(&[], |i| &trials[i])
        };
        let report = experiment::compare(
            &sweep.file,
            &sweep.points[p].task,
            of(Condition::Frt),
            of(Condition::Scratch),
            &sweep.options,
        )?;
        let count = sweep.trials as usize;
        let by_trial = |values: &[metrics::TrialValue]| -> Vec<Option<f64>> {
            let mut out = vec![None; count];
            for v in values {
                out[v.trial as usize] = Some(v.value);
            }
            out
        };
        let (estimates, per_trial): (Vec<_>, Vec<_>) = sweep
            .metrics
            .iter()
            .map(|m| {
                let Some(part) = m.part else {
                    return (None, vec![None; count]);
                };
                let Some(row) = report.rows.iter().find(|r| r.key == m.metric.key) else {
                    return (None, vec![None; count]);
                };
                match part {
                    Part::Condition(Condition::Frt) => {
                        (row.transfer, by_trial(&row.transfer_values))
                    }
                    Part::Condition(Condition::Scratch) => {
                        (row.scratch, by_trial(&row.scratch_values))
                    }
                    Part::Effect if row.effect_kind == Effect::Ratio => {
                        (row.effect, by_trial(&row.transfer_values))
                    }
                    Part::Effect => {
                        let (t, s) = (
                            by_trial(&row.transfer_values),
                            by_trial(&row.scratch_values),
                        );
                        let differences =
                            t.iter().zip(&s).map(|(t, s)| Some((*t)? - (*s)?)).collect();
                        (row.effect, differences)
                    }
                }
            })
            .unzip();
        let reached = self
            .conditions
            .iter()
            .map(|c| match c {
                Condition::Frt => report.reached_transfer,
                Condition::Scratch => report.reached_scratch,
            })
            .collect();
        let complete = match self.conditions.as_slice() {
            [Condition::Frt] => report.transfer_trials,
            [Condition::Scratch] => report.scratch_trials,
            _ => report.pairs,
        };
        Ok(PointStats {
            complete,
            diverged: report.diverged_transfer.len() + report.diverged_scratch.len(),
            threshold: report.threshold,
            reached,
            estimates,
            per_trial,
            survival: Some(report.survival),
        })
    }
}

/// Each metric of a transfer study in each condition (`frt_KEY`, `scratch_KEY`), and with both
/// conditions the paired effect (`effect_KEY`: FRT − scratch, or the transfer ratio).
pub fn sweep_metrics(
    target: &Task,
    curve: &CurveSpec,
    options: &MetricsOptions,
    conditions: &[Condition],
) -> Vec<SweepMetric> {
    let both = conditions.len() == Condition::BOTH.len();
    let mut out = Vec::new();
    for metric in metrics::transfer_metrics(target, curve, options) {
        if !metric.paired() {
            for &c in conditions {
                out.push(SweepMetric {
                    key: format!("{}_{}", c.name(), metric.key),
                    name: format!("{}, {}", metric.name, c.name()),
                    metric: metric.clone(),
                    part: Some(Part::Condition(c)),
                });
            }
        }
        if both {
            out.push(SweepMetric {
                key: format!("effect_{}", metric.key),
                name: if metric.paired() {
                    metric.name.clone()
                } else {
                    format!("{}, FRT − scratch", metric.name)
                },
                metric,
                part: Some(Part::Effect),
            });
        }
    }
    out
}

/// With both conditions: the largest time-to-threshold speed-up (most negative FRT − scratch
/// difference); with one: its fastest time to threshold.
pub fn default_best(conditions: &[Condition]) -> BestSection {
    let metric = match conditions {
        [only] => format!("{}_time_to_threshold", only.name()),
        _ => "effect_time_to_threshold".to_string(),
    };
    BestSection {
        metric,
        goal: Goal::Min,
        require: None,
    }
}
