//! The sweep file: `[sweep]`, `[grid]`, `[metrics]` and `[best]`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::experiment::Condition;
use crate::metrics::MetricsOptions;

fn default_chunk_trials() -> u32 {
    256
}

/// `[sweep]`: the base task or experiment and the trials per point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSection {
    /// Task or experiment file, relative to the sweep file.
    pub base: PathBuf,
    /// Trials per point (overrides the base's `run.trials`; `--trials` overrides this).
    pub trials: u32,
    /// Most jobs (point × trial, × condition for an experiment) of one batch; a chunk is the
    /// unit of resuming and sharding.
    #[serde(default = "default_chunk_trials")]
    pub chunk_trials: u32,
    /// With an experiment base: the target conditions trained at every point (default both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditions: Option<Vec<Condition>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Goal {
    Min,
    Max,
}

/// Only points whose `metric` mean is at least `at_least` compete for best.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Requirement {
    pub metric: String,
    pub at_least: f64,
}

/// `[best]`: how the report picks the best point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BestSection {
    /// A metric key of `sweep.csv` (without `_mean`).
    pub metric: String,
    pub goal: Goal,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub require: Option<Requirement>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    pub sweep: SweepSection,
    /// Dotted key → the values it takes (task keys; `source.`/`target.`/`transfer.` keys for an
    /// experiment base).
    pub grid: BTreeMap<String, Vec<toml::Value>>,
    /// Absent: the defaults for a task base, the experiment's `[metrics]` for an experiment base.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<MetricsOptions>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<BestSection>,
}
