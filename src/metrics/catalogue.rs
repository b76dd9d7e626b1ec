//! The metric catalogue: every per-trial metric the reports and sweeps tabulate, each defined
//! once by its key, its name, the direction that is better and the function of a trial it is.
//!
//! Two studies read it: a transfer study (`facl experiment`, a sweep over an experiment) reports
//! [`transfer_metrics`] per condition with the paired FRT-vs-scratch effect; a task sweep reports
//! [`task_metrics`] of each point's trials.

use nalgebra::Vector2;

use super::bootstrap::mean;
use super::curve::{
    asymptotic_performance, initial_performance, time_to_threshold, total_reward, transfer_ratio,
};
use super::options::{Better, CurveSpec, MetricsOptions};
use crate::config::Task;
use crate::engine::TrialResult;
use crate::games::Outcome;

/// Which `window` episodes a windowed metric averages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    First,
    Last,
}

impl Window {
    pub fn name(self) -> &'static str {
        match self {
            Self::First => "first",
            Self::Last => "last",
        }
    }

    fn episodes(self, episodes: usize, window: usize) -> std::ops::Range<usize> {
        match self {
            Self::First => 0..window,
            Self::Last => episodes - window..episodes,
        }
    }
}

/// The function of a trial (or, for the transfer ratio, of a trial pair) a metric is.
#[derive(Clone, Debug, PartialEq)]
pub enum Measure {
    /// Mean of the curve over the first window (its FRT − scratch difference is the jumpstart).
    Initial,
    /// Mean of the curve over the last window.
    Asymptotic,
    /// Area under the curve.
    Total,
    /// Episodes until the smoothed curve reaches the threshold and stays; a trial that never
    /// reaches it counts the full episode count.
    TimeToThreshold,
    /// Ratio of a trial pair's areas above the common worst level (FRT over scratch).
    TransferRatio,
    /// The same ratio with the areas measured above a level the options state.
    TransferRatioFixed { reference: f64 },
    /// Share of a window's episodes that end in `outcome`.
    Rate { outcome: Outcome, window: Window },
    /// Mean steps per episode over a window.
    Steps { window: Window },
    /// Mean steps of the last window's episodes that end in `outcome`; none if no episode does.
    StepsPer { outcome: Outcome },
    /// Mean return of a learner (by index) over the last window.
    Return { learner: usize },
    /// Mean distance of the last window's captures from the rational capture point (the
    /// runner's final position); none if no episode ends in a capture.
    CaptureDistance { point: [f64; 2], runner: usize },
}

/// One metric of the catalogue.
#[derive(Clone, Debug, PartialEq)]
pub struct Metric {
    /// Stable identifier, e.g. `jumpstart`, `rate_escape_last`: the column of `sweep.csv`, the
    /// key of `metrics.json`'s rows.
    pub key: String,
    /// The name a report prints; the part before " (" is its short name.
    pub name: String,
    /// The name without its window or definition, for a table whose sections give the window.
    pub label: String,
    pub better: Better,
    pub measure: Measure,
}

impl Metric {
    /// The name without its parenthesis, short enough for an axis or a title.
    pub fn short_name(&self) -> &str {
        self.name.split(" (").next().unwrap_or(&self.name)
    }

    /// Some trials may have no value (no episode ended that way); tables give the count.
    pub fn partial(&self) -> bool {
        matches!(
            self.measure,
            Measure::StepsPer { .. } | Measure::CaptureDistance { .. }
        )
    }

    /// The unit of the metric's values (and of its FRT − scratch difference), for an axis.
    pub fn unit(&self, curve: &CurveSpec) -> &'static str {
        match self.measure {
            Measure::Initial | Measure::Asymptotic | Measure::Total => match curve.learner {
                Some(_) => "sum of rewards",
                None => "steps",
            },
            Measure::TimeToThreshold => "episodes",
            Measure::TransferRatio | Measure::TransferRatioFixed { .. } => "ratio",
            Measure::Rate { .. } => "share of episodes",
            Measure::Steps { .. } | Measure::StepsPer { .. } => "steps",
            Measure::Return { .. } => "sum of rewards",
            Measure::CaptureDistance { .. } => "units",
        }
    }

    /// The window a windowed metric averages.
    pub fn window(&self) -> Option<Window> {
        match self.measure {
            Measure::Rate { window, .. } | Measure::Steps { window } => Some(window),
            Measure::StepsPer { .. } | Measure::Return { .. } | Measure::CaptureDistance { .. } => {
                Some(Window::Last)
            }
            _ => None,
        }
    }

    /// Compared as a ratio of a trial pair rather than a difference of per-trial values.
    pub fn paired(&self) -> bool {
        matches!(
            self.measure,
            Measure::TransferRatio | Measure::TransferRatioFixed { .. }
        )
    }
}

/// What the per-trial values are measured against: the curve, the options, the run length, the
/// resolved threshold level and the transfer ratio's common baseline.
pub struct Evaluation<'a> {
    pub curve: &'a CurveSpec,
    pub options: &'a MetricsOptions,
    pub episodes: usize,
    pub threshold: f64,
    pub ratio_baseline: f64,
}

impl Evaluation<'_> {
    /// Trial `t`'s value of `metric` (`None` for a trial without one, and for a paired metric).
    pub fn value(&self, metric: &Metric, t: &TrialResult) -> Option<f64> {
        let w = self.options.window;
        let last = &t.episodes[Window::Last.episodes(self.episodes, w)];
        let mean_over = |values: Vec<f64>| (!values.is_empty()).then(|| mean(&values));
        match &metric.measure {
            Measure::Initial => Some(initial_performance(&self.curve.values(t), w)),
            Measure::Asymptotic => Some(asymptotic_performance(&self.curve.values(t), w)),
            Measure::Total => Some(total_reward(&self.curve.values(t))),
            Measure::TimeToThreshold => {
                let curve = self.curve.for_threshold(self.options);
                Some(
                    time_to_threshold(
                        &curve.values(t),
                        self.options.smoothing,
                        self.threshold,
                        curve.better,
                    )
                    .unwrap_or(self.episodes) as f64,
                )
            }
            Measure::TransferRatio | Measure::TransferRatioFixed { .. } => None,
            Measure::Rate { outcome, window } => {
                let episodes = &t.episodes[window.episodes(self.episodes, w)];
                let hits = episodes.iter().filter(|e| e.outcome == *outcome).count();
                Some(hits as f64 / w as f64)
            }
            Measure::Steps { window } => {
                let episodes = &t.episodes[window.episodes(self.episodes, w)];
                mean_over(episodes.iter().map(|e| f64::from(e.steps)).collect())
            }
            Measure::StepsPer { outcome } => mean_over(
                last.iter()
                    .filter(|e| e.outcome == *outcome)
                    .map(|e| f64::from(e.steps))
                    .collect(),
            ),
            Measure::Return { learner } => mean_over(
                last.iter()
                    .map(|e| f64::from(e.returns[*learner]))
                    .collect(),
            ),
            Measure::CaptureDistance { point, runner } => {
                let point = Vector2::new(point[0], point[1]);
                mean_over(
                    last.iter()
                        .filter(|e| e.outcome == Outcome::Capture)
                        .map(|e| {
                            let b = e.final_bodies[*runner];
                            (Vector2::new(f64::from(b.x), f64::from(b.y)) - point).norm()
                        })
                        .collect(),
                )
            }
        }
    }

    /// A paired metric's value of a trial pair: the transfer ratio above the common worst level
    /// or above the stated one (`None` where scratch's area is zero).
    pub fn pair_value(
        &self,
        metric: &Metric,
        transfer: &TrialResult,
        scratch: &TrialResult,
    ) -> Option<f64> {
        let baseline = match metric.measure {
            Measure::TransferRatioFixed { reference } => reference,
            _ => self.ratio_baseline,
        };
        transfer_ratio(
            &self.curve.values(transfer),
            &self.curve.values(scratch),
            baseline,
            self.curve.better,
        )
    }
}

/// The metric definitions of one task; each study lists its metrics from these.
struct Definitions<'a> {
    task: &'a Task,
    curve: &'a CurveSpec,
    window: usize,
}

impl Definitions<'_> {
    fn metric(
        key: impl Into<String>,
        label: impl Into<String>,
        name: String,
        better: Better,
        measure: Measure,
    ) -> Metric {
        Metric {
            key: key.into(),
            name,
            label: label.into(),
            better,
            measure,
        }
    }

    fn initial(&self) -> Metric {
        let (c, w) = (self.curve, self.window);
        Self::metric(
            "jumpstart",
            "jumpstart",
            format!("jumpstart (mean {} over the first {w} episodes)", c.label),
            c.better,
            Measure::Initial,
        )
    }

    fn asymptotic(&self) -> Metric {
        let (c, w) = (self.curve, self.window);
        Self::metric(
            "asymptotic",
            "asymptotic performance",
            format!(
                "asymptotic performance (mean {} over the last {w} episodes)",
                c.label
            ),
            c.better,
            Measure::Asymptotic,
        )
    }

    fn total(&self) -> Metric {
        let c = self.curve;
        let what = if c.learner.is_some() {
            "total reward"
        } else {
            "total steps"
        };
        Self::metric(
            "total",
            what,
            format!("{what} (area under the {} curve)", c.label),
            c.better,
            Measure::Total,
        )
    }

    fn time_to_threshold(&self) -> Metric {
        Self::metric(
            "time_to_threshold",
            "time to threshold, mean",
            "time to threshold (episodes; a trial that never reaches it counts the run's length)"
                .into(),
            Better::Lower,
            Measure::TimeToThreshold,
        )
    }

    fn transfer_ratio(&self) -> Metric {
        Self::metric(
            "transfer_ratio",
            "transfer ratio",
            format!(
                "transfer ratio (areas of the {} curve above the common worst level)",
                self.curve.label
            ),
            Better::Higher,
            Measure::TransferRatio,
        )
    }

    fn transfer_ratio_fixed(&self, reference: f64) -> Metric {
        Self::metric(
            "transfer_ratio_fixed",
            "transfer ratio, fixed level",
            format!(
                "transfer ratio against a fixed level (areas of the {} curve above {reference})",
                self.curve.label
            ),
            Better::Higher,
            Measure::TransferRatioFixed { reference },
        )
    }

    fn rates(&self, window: Window) -> impl Iterator<Item = Metric> + '_ {
        let (which, w) = (window.name(), self.window);
        self.task.game.as_game().outcomes().iter().map(move |&o| {
            Self::metric(
                format!("rate_{}_{which}", o.name()),
                format!("{} rate", o.name()),
                format!("{} rate, {which} {w} episodes", o.name()),
                Better::Neither,
                Measure::Rate { outcome: o, window },
            )
        })
    }

    /// Fewer steps is better only where the curve is the steps themselves; with a return curve
    /// how long an episode should last depends on whose side one takes.
    fn steps(&self, window: Window) -> Metric {
        let (which, w) = (window.name(), self.window);
        Self::metric(
            format!("steps_{which}"),
            "steps per episode",
            format!("steps per episode, {which} {w} episodes"),
            if self.curve.learner.is_none() {
                Better::Lower
            } else {
                Better::Neither
            },
            Measure::Steps { window },
        )
    }

    /// Steps of the episodes that end in each terminal outcome, to judge learned play against
    /// the analytic optimum (e.g. the straight-line escape of pursuit 1 vs 1).
    fn steps_per_outcome(&self) -> impl Iterator<Item = Metric> + '_ {
        let w = self.window;
        let outcomes = self.task.game.as_game().outcomes();
        outcomes.iter().filter(|o| o.is_terminal()).map(move |&o| {
            Self::metric(
                format!("steps_per_{}_last", o.name()),
                format!("steps per {}", o.name()),
                format!("steps per {} episode, last {w} episodes", o.name()),
                Better::Neither,
                Measure::StepsPer { outcome: o },
            )
        })
    }

    fn first_learner_return(&self) -> Metric {
        Self::metric(
            "return_last",
            format!("return of {}", self.task.learners[0].name),
            format!(
                "return of {}, last {} episodes",
                self.task.learners[0].name, self.window
            ),
            Better::Neither,
            Measure::Return { learner: 0 },
        )
    }

    fn capture_distance(&self) -> Option<Metric> {
        let game = self.task.game.as_game();
        let point = game.capture_point()?;
        Some(Self::metric(
            "capture_distance_last",
            "distance from capture point",
            format!(
                "distance of captures from the rational capture point, last {} episodes",
                self.window
            ),
            Better::Lower,
            Measure::CaptureDistance {
                point,
                runner: game.runner(),
            },
        ))
    }
}

/// The metrics of a transfer study of the target `task`, in report order.
pub fn transfer_metrics(task: &Task, curve: &CurveSpec, options: &MetricsOptions) -> Vec<Metric> {
    let d = Definitions {
        task,
        curve,
        window: options.window,
    };
    let mut metrics = vec![
        d.initial(),
        d.asymptotic(),
        d.total(),
        d.time_to_threshold(),
        d.transfer_ratio(),
    ];
    metrics.extend(options.ratio_reference.map(|r| d.transfer_ratio_fixed(r)));
    for window in [Window::First, Window::Last] {
        metrics.extend(d.rates(window));
        metrics.push(d.steps(window));
    }
    metrics.extend(d.steps_per_outcome());
    metrics.extend(d.capture_distance());
    metrics
}

/// The metrics of a task sweep's points, in `sweep.csv` order.
pub fn task_metrics(task: &Task, curve: &CurveSpec, options: &MetricsOptions) -> Vec<Metric> {
    let d = Definitions {
        task,
        curve,
        window: options.window,
    };
    let mut metrics: Vec<Metric> = d.rates(Window::Last).collect();
    metrics.push(d.steps(Window::Last));
    metrics.extend(d.steps_per_outcome());
    metrics.extend([d.first_learner_return(), d.total(), d.time_to_threshold()]);
    metrics
}
