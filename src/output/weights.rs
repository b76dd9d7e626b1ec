//! `weights.safetensors`: tensors `<learner>.actor` and `<learner>.critic`, f32, shape
//! `[trials, rules]`, rows in trial order. The metadata key `schema` holds the rule-base schema
//! as JSON (game, trials, and per learner its inputs with MF counts and ranges, strides, rule
//! count), so FRT, resuming and Python (`safetensors.numpy.load_file`) can read it.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

use super::write_atomic;
use crate::config::{self, InputSection, Task};
use crate::engine::LearnerWeights;
use crate::error::{Error, Result};
use crate::fuzzy::{InputGrid, RuleBase};

pub const FORMAT: &str = "facl-weights/1";
/// The conventions a reader needs to interpret rule indices and inputs.
pub const CONVENTIONS: &str = "rules are row-major over the inputs (last input fastest): index = sum(mf_index[i] * strides[i]); \
dx = x_other - x_self, dy = y_other - y_self; angles in radians w.r.t. the x-axis";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerSchema {
    pub inputs: Vec<InputSection>,
    pub strides: Vec<u32>,
    pub rules: usize,
}

impl LearnerSchema {
    pub fn rule_base(&self) -> RuleBase {
        RuleBase::new(
            self.inputs
                .iter()
                .map(|i| InputGrid {
                    name: i.name.clone(),
                    mfs: i.mfs,
                    lo: i.range[0],
                    hi: i.range[1],
                })
                .collect(),
        )
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schema {
    pub format: String,
    pub conventions: String,
    pub game: String,
    pub trials: usize,
    pub learners: BTreeMap<String, LearnerSchema>,
}

/// Weights of every trial of every learner, with their schema.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightFile {
    pub schema: Schema,
    /// `per_trial[t][l]`: trial `t`, learner `l` in the order of `schema.learners`.
    pub per_trial: Vec<Vec<LearnerWeights>>,
}

impl WeightFile {
    /// The weights of `trials` (each holding one `LearnerWeights` per learner of `task`, in the
    /// task's learner order).
    pub fn from_trials(task: &Task, trials: Vec<Vec<LearnerWeights>>) -> Self {
        let learners = task
            .learners
            .iter()
            .map(|l| {
                let section = &task.spec.learners[&l.name];
                (
                    l.name.clone(),
                    LearnerSchema {
                        inputs: section.inputs.clone(),
                        strides: l.rule_base.strides.clone(),
                        rules: l.rule_base.rules,
                    },
                )
            })
            .collect::<BTreeMap<_, _>>();
        // Reorder each trial's learners into the schema's (name) order.
        let order: Vec<usize> = learners
            .keys()
            .map(|name| {
                task.learners
                    .iter()
                    .position(|l| &l.name == name)
                    .expect("learner")
            })
            .collect();
        let per_trial = trials
            .into_iter()
            .map(|w| order.iter().map(|&l| w[l].clone()).collect())
            .collect::<Vec<_>>();
        Self {
            schema: Schema {
                format: FORMAT.into(),
                conventions: CONVENTIONS.into(),
                game: task.game.kind().into(),
                trials: per_trial.len(),
                learners,
            },
            per_trial,
        }
    }

    /// Index of a learner in `schema.learners` order.
    pub fn learner_index(&self, name: &str) -> Option<usize> {
        self.schema.learners.keys().position(|n| n == name)
    }

    /// The weights of each of `task`'s trials, in the task's learner order, for starting a run
    /// from this file (`path` names it in errors). Every learner must match by name and schema.
    pub fn initial_for(&self, path: &Path, task: &Task) -> Result<Vec<Vec<LearnerWeights>>> {
        let trials = task.run().trials as usize;
        if self.per_trial.len() < trials {
            return Err(Error::bad_input(
                path,
                "schema.trials",
                format!(
                    "holds {} trials; the run needs {trials}",
                    self.per_trial.len()
                ),
            ));
        }
        let columns = self.columns_for(path, task)?;
        Ok(self.per_trial[..trials]
            .iter()
            .map(|trial| columns.iter().map(|&l| trial[l].clone()).collect())
            .collect())
    }

    /// Where each of `task`'s learners is in this file's learner order (`path` names the file in
    /// errors). Every learner must match by name and schema.
    pub fn columns_for(&self, path: &Path, task: &Task) -> Result<Vec<usize>> {
        let mut columns = Vec::new();
        for learner in &task.learners {
            let Some(index) = self.learner_index(&learner.name) else {
                return Err(Error::bad_input(
                    path,
                    "schema.learners",
                    format!(
                        "has no learner `{}` (holds: {})",
                        learner.name,
                        self.learner_names()
                    ),
                ));
            };
            let ours = &self.schema.learners[&learner.name].inputs;
            if ours != &task.spec.learners[&learner.name].inputs {
                return Err(Error::bad_input(
                    path,
                    format!("schema.learners.{}.inputs", learner.name),
                    format!(
                        "do not match the inputs of [learners.{}] in {}; use `facl transfer` to map between rule bases",
                        learner.name,
                        task.file.display()
                    ),
                ));
            }
            columns.push(index);
        }
        Ok(columns)
    }

    pub fn learner_names(&self) -> String {
        self.schema
            .learners
            .keys()
            .cloned()
            .collect::<Vec<_>>()
            .join(", ")
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let mut buffers = Vec::new();
        for (l, (name, learner)) in self.schema.learners.iter().enumerate() {
            for (part, pick) in [("actor", 0), ("critic", 1)] {
                let mut bytes = Vec::with_capacity(self.per_trial.len() * learner.rules * 4);
                for trial in &self.per_trial {
                    let values = if pick == 0 {
                        &trial[l].actor
                    } else {
                        &trial[l].critic
                    };
                    bytes.extend_from_slice(bytemuck::cast_slice(values));
                }
                buffers.push((
                    format!("{name}.{part}"),
                    vec![self.per_trial.len(), learner.rules],
                    bytes,
                ));
            }
        }
        let views = buffers
            .iter()
            .map(|(name, shape, bytes)| {
                TensorView::new(Dtype::F32, shape.clone(), bytes).map(|v| (name.clone(), v))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| Error::Run(format!("{}: {e}", path.display())))?;
        let schema = serde_json::to_string(&self.schema).map_err(|e| Error::Run(e.to_string()))?;
        let metadata = HashMap::from([("schema".to_string(), schema)]);
        let bytes = safetensors::serialize(views, Some(metadata))
            .map_err(|e| Error::Run(format!("{}: {e}", path.display())))?;
        write_atomic(path, |out| out.write_all(&bytes))
    }

    /// Reads and checks a weight file: schema present and consistent, every tensor f32 with
    /// shape `[trials, rules]`. The file's size bounds every allocation.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let bad = |key: &str, message: String| Error::bad_input(path, key, message);
        let (_, metadata) = SafeTensors::read_metadata(&bytes)
            .map_err(|e| bad("(file)", format!("not a readable safetensors file: {e}")))?;
        let schema_json = metadata
            .metadata()
            .as_ref()
            .and_then(|m| m.get("schema"))
            .ok_or_else(|| {
                bad(
                    "schema",
                    "metadata has no `schema` entry (not written by facl?)".into(),
                )
            })?;
        let schema: Schema = serde_json::from_str(schema_json)
            .map_err(|e| bad("schema", format!("unreadable schema JSON: {e}")))?;
        if schema.format != FORMAT {
            return Err(bad(
                "schema.format",
                format!("expected `{FORMAT}`, got `{}`", schema.format),
            ));
        }
        if schema.learners.is_empty() {
            return Err(bad("schema.learners", "holds no learner".into()));
        }
        for (name, learner) in &schema.learners {
            let key = format!("schema.learners.{name}");
            let rule_base = config::rule_base_of(&format!("{key}.inputs"), &learner.inputs)
                .map_err(|e| Error::bad_input(path, e.key, e.message))?;
            if rule_base.rules != learner.rules || rule_base.strides != learner.strides {
                return Err(bad(
                    &key,
                    "rule count or strides disagree with the inputs' MF counts".into(),
                ));
            }
        }
        let tensors = SafeTensors::deserialize(&bytes)
            .map_err(|e| bad("(file)", format!("not a readable safetensors file: {e}")))?;
        // Every tensor is checked against the schema before anything is allocated: safetensors has
        // checked that each tensor's bytes lie in the file, so `trials` is bounded by its size.
        let mut views = Vec::new();
        for (name, learner) in &schema.learners {
            for part in ["actor", "critic"] {
                let key = format!("{name}.{part}");
                let view = tensors
                    .tensor(&key)
                    .map_err(|_| bad(&key, "tensor missing".into()))?;
                if view.dtype() != Dtype::F32 {
                    return Err(bad(
                        &key,
                        format!("dtype must be F32, got {:?}", view.dtype()),
                    ));
                }
                if view.shape() != [schema.trials, learner.rules] {
                    return Err(bad(
                        &key,
                        format!(
                            "shape must be [{}, {}] (trials, rules), got {:?}",
                            schema.trials,
                            learner.rules,
                            view.shape()
                        ),
                    ));
                }
                views.push(view);
            }
        }
        let floats = |data: &[u8]| -> Vec<f32> {
            data.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        };
        let mut per_trial = vec![Vec::with_capacity(schema.learners.len()); schema.trials];
        for (learner, pair) in schema.learners.values().zip(views.chunks_exact(2)) {
            let (actor, critic) = (floats(pair[0].data()), floats(pair[1].data()));
            for (t, trial) in per_trial.iter_mut().enumerate() {
                let rows = t * learner.rules..(t + 1) * learner.rules;
                trial.push(LearnerWeights {
                    critic: critic[rows.clone()].to_vec(),
                    actor: actor[rows].to_vec(),
                });
            }
        }
        Ok(Self { schema, per_trial })
    }
}
