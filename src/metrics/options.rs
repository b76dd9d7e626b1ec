//! What the metrics are computed on and how: the options of `[metrics]`, the learning curve
//! (a learner's return or the steps per episode), its better direction and the threshold rule.

use serde::{Deserialize, Serialize};

use crate::config::Task;
use crate::engine::TrialResult;
use crate::error::KeyError;
use crate::games::{DefaultCurve, Outcome};
use crate::text::grouped;
use crate::train;

/// Most bootstrap resamples per interval: the work bound. At 10^6 the resampling error of a 95%
/// bound is far below the sampling error of any trial count, and one interval over 1,000 trials
/// is already 10^9 draws (seconds); the default is 10,000.
pub const MAX_RESAMPLES: usize = 1_000_000;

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
    /// Where a fraction threshold's way starts; `None` takes the study's rule
    /// ([`ThresholdBase::default_for`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threshold_from: Option<ThresholdBase>,
    /// A fixed level, in the curve's units, for a second transfer ratio beside the data-chosen
    /// one (`transfer_ratio_fixed`): areas above a level the experiment states compare across
    /// experiments, where the common worst level depends on each one's data.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_reference: Option<f64>,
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
            threshold_from: None,
            ratio_reference: None,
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
                        "{value} is not allowed: must be between 1 and the {episodes} episodes per \
                         trial (e.g. --set metrics.{key}={episodes})"
                    ),
                ))
            } else {
                Ok(())
            }
        };
        within("window", self.window)?;
        within("smoothing", self.smoothing)?;
        if self.resamples == 0 || self.resamples > MAX_RESAMPLES {
            return Err(KeyError::new(
                "resamples",
                format!(
                    "{} is not allowed: must be between 1 and {} (set metrics.resamples to at \
                     most {})",
                    self.resamples,
                    grouped(MAX_RESAMPLES as u64),
                    grouped(MAX_RESAMPLES as u64)
                ),
            ));
        }
        // Each resample holds its mean (a bootstrap interval) or its winner (a sweep's best
        // point) until the quantiles are taken.
        let resamples = train::Count {
            key: "resamples",
            value: self.resamples as u64,
            per_unit: size_of::<f64>() as u64,
            rest: 0,
        };
        let what = format!("{} bootstrap resamples", grouped(resamples.value));
        if let Some(e) = train::count_refusal(&what, "8 B each", resamples.need(), &[resamples]) {
            return Err(e);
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
        if let Threshold::Outcome { rate, .. } = self.threshold
            && !(0.0..=1.0).contains(&rate)
        {
            return Err(KeyError::new(
                "threshold.rate",
                format!("{rate} is not allowed: must lie between 0 and 1 (a share of episodes)"),
            ));
        }
        if self.ratio_reference.is_some_and(|r| !r.is_finite()) {
            return Err(KeyError::new("ratio_reference", "must be a finite number"));
        }
        if !matches!(self.threshold, Threshold::Fraction(_)) && self.threshold_from.is_some() {
            return Err(KeyError::new(
                "threshold_from",
                "applies to a fraction threshold only; a fixed level (threshold = { value = … } \
                 or { outcome = …, rate = … }) has no way to start from",
            ));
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
#[serde(try_from = "ThresholdTable", into = "ThresholdTable")]
pub enum Threshold {
    /// `B + f·(F − B)` over a reference set of trials (the scratch condition in a transfer
    /// study, the point's own trials in a task sweep): `F` their asymptotic performance averaged
    /// over the trials and `B` the level given by `threshold_from`. With f ≤ 1 the reference
    /// demonstrably reaches it.
    Fraction(f64),
    /// A fixed level in the curve's units.
    Value(f64),
    /// A share of episodes ending in `outcome`: time to threshold then reads that outcome's
    /// per-episode indicator, smoothed as the curve is, instead of the learning curve.
    Outcome { outcome: Outcome, rate: f64 },
}

/// `threshold` as written: one of `{ fraction }`, `{ value }`, `{ outcome, rate }`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    fraction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    value: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    outcome: Option<Outcome>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rate: Option<f64>,
}

impl TryFrom<ThresholdTable> for Threshold {
    type Error = String;

    fn try_from(t: ThresholdTable) -> Result<Self, String> {
        match (t.fraction, t.value, t.outcome, t.rate) {
            (Some(f), None, None, None) => Ok(Self::Fraction(f)),
            (None, Some(v), None, None) => Ok(Self::Value(v)),
            (None, None, Some(outcome), Some(rate)) => Ok(Self::Outcome { outcome, rate }),
            _ => Err("give exactly one of { fraction = F }, { value = V } or \
                      { outcome = \"escape\", rate = R } (outcome and rate together)"
                .into()),
        }
    }
}

impl From<Threshold> for ThresholdTable {
    fn from(t: Threshold) -> Self {
        let mut table = Self {
            fraction: None,
            value: None,
            outcome: None,
            rate: None,
        };
        match t {
            Threshold::Fraction(f) => table.fraction = Some(f),
            Threshold::Value(v) => table.value = Some(v),
            Threshold::Outcome { outcome, rate } => {
                table.outcome = Some(outcome);
                table.rate = Some(rate);
            }
        }
        table
    }
}

/// Where a fraction threshold's way starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdBase {
    /// The worst level of the reference's mean smoothed curve: a curve with step penalties can
    /// start high (quick captures) and dip before it improves, and the way is measured from the
    /// dip.
    Worst,
    /// The reference's initial performance averaged over its trials: how fast the trials learn
    /// what they learn.
    First,
}

impl ThresholdBase {
    /// The rule when `threshold_from` is not given: `worst` when FRT is compared with scratch
    /// (`facl experiment` and its sweeps), `first` for a task sweep's points.
    pub fn default_for(transfer_study: bool) -> Self {
        if transfer_study {
            Self::Worst
        } else {
            Self::First
        }
    }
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
    pub(super) fn sign(self) -> f64 {
        if self == Self::Lower { -1.0 } else { 1.0 }
    }
}

/// A curve resolved against a task: which learner's return (if any), its label and orientation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CurveSpec {
    /// Learner index for a return curve; `None` for steps per episode.
    #[serde(skip)]
    pub learner: Option<usize>,
    /// For an outcome's curve (1 where an episode ends so, else 0) the outcome; it overrides
    /// `learner`.
    #[serde(skip)]
    pub outcome: Option<Outcome>,
    pub label: String,
    pub better: Better,
}

impl CurveSpec {
    /// The curve of one trial, one value per episode.
    pub fn values(&self, trial: &TrialResult) -> Vec<f64> {
        trial
            .episodes
            .iter()
            .map(|e| match (self.outcome, self.learner) {
                (Some(o), _) => f64::from(u8::from(e.outcome == o)),
                (None, Some(l)) => f64::from(e.returns[l]),
                (None, None) => f64::from(e.steps),
            })
            .collect()
    }

    /// The per-episode indicator of `outcome`, whose moving average is its rate.
    pub fn rate_of(outcome: Outcome) -> Self {
        Self {
            learner: None,
            outcome: Some(outcome),
            label: format!("{} rate", outcome.name()),
            better: Better::Higher,
        }
    }

    /// The curve time to threshold reads: this learning curve, or with an outcome threshold
    /// that outcome's indicator.
    pub fn for_threshold(&self, options: &MetricsOptions) -> Self {
        match options.threshold {
            Threshold::Outcome { outcome, .. } => Self::rate_of(outcome),
            _ => self.clone(),
        }
    }
}

/// Resolves `options.curve` (or the game's default) against the target task, and checks that
/// an outcome threshold names an outcome of its game.
pub fn resolve_curve(task: &Task, options: &MetricsOptions) -> Result<CurveSpec, KeyError> {
    let outcomes = task.game.as_game().outcomes();
    if let Threshold::Outcome { outcome, .. } = options.threshold
        && !outcomes.contains(&outcome)
    {
        let names: Vec<_> = outcomes.iter().map(|o| o.name()).collect();
        return Err(KeyError::new(
            "threshold.outcome",
            format!(
                "\"{}\" is not an outcome of this game; allowed: {}",
                outcome.name(),
                names.join(", ")
            ),
        ));
    }
    let default = match task.game.as_game().default_curve() {
        DefaultCurve::FirstLearnerReturn => Curve::Return {
            learner: task.learners[0].name.clone(),
        },
        DefaultCurve::Steps => Curve::Steps,
    };
    match options.curve.clone().unwrap_or(default) {
        Curve::Steps => Ok(CurveSpec {
            learner: None,
            outcome: None,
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
                outcome: None,
                label: format!("return of {learner}"),
                better: Better::Higher,
            })
        }
    }
}
