//! Fuzzy Rule Transfer (paper §3, Algorithm 2): initialise a target task's consequents from a
//! trained source task. Every target rule takes the critic and actor consequents of the source rule
//! most similar to it, `S = 1/(1 + ‖v'_target − v'_source‖₂)` (eq. 23), where `v'` is a rule's
//! zero-based MF-index vector restricted to the variables that source and target share (eq. 21),
//! matched by name. On a variable that is periodic in the target (an angle on a ring of MFs) the
//! distance is circular, on the target's ring: the last MF and the first are 1 apart.
//!
//! `S` depends on a target rule only through its projection `v'_target`, and there are only
//! `Π h_i` of those over the shared variables (490 for pursuit 1v1 → 1v3, against 1,176,490 target
//! rules), so the general search finds the match once per projection and copies it to every target
//! rule with that projection. When every shared variable has the same MF set in source and target,
//! the grid fast path does better: the source rules at distance 0 from a projection are exactly those
//! whose shared MF indices equal it, gathered in one pass over the source. Both visit tied rules in
//! increasing index and give the same bits as Algorithm 2's literal loop (`Search::Naive`).
//!
//! When every target variable is shared and its MF set is the source's (the guards of §4.2), every
//! target rule has exactly one source rule at distance 0, so FRT copies the weights (permuted if
//! the inputs are listed in another order).

mod options;
mod search;

pub use options::{
    Distance, FrtOptions, LearnerTransfer, OptionsFile, Search, Selection, TiePolicy,
    TransferSection, View,
};

use crate::engine::LearnerWeights;
use crate::error::KeyError;
use crate::fuzzy::RuleBase;

use search::{SearchInput, ViewMean, ViewPlan};

/// FRT from one source rule base to one target rule base, validated and ready to apply to any number
/// of trained source weights (one per trial).
#[derive(Clone, Debug)]
pub struct RuleTransfer {
    source: RuleBase,
    target: RuleBase,
    views: Vec<ViewPlan>,
    options: FrtOptions,
}

impl RuleTransfer {
    /// Matches the variables of the views (by name when `options.views` is empty). Errors name the key
    /// within `options` and the allowed values.
    pub fn new(
        source: &RuleBase,
        target: &RuleBase,
        options: &FrtOptions,
    ) -> Result<Self, KeyError> {
        let views = options::correspondences(source, target, &options.views)?
            .into_iter()
            .map(|pairs| ViewPlan::new(source, target, pairs, options.distance))
            .collect();
        Ok(Self {
            source: source.clone(),
            target: target.clone(),
            views,
            options: options.clone(),
        })
    }

    /// Views searched: one when variables are matched by name, else as many as `FrtOptions::views`
    /// lists (a target rule takes the mean over them).
    pub fn view_count(&self) -> usize {
        self.views.len()
    }

    /// Names of view `view`'s shared variables as (target, source) pairs, in target order.
    pub fn shared(&self, view: usize) -> Vec<(&str, &str)> {
        self.views[view]
            .pairs
            .iter()
            .map(|p| {
                (
                    self.target.inputs[p.target].name.as_str(),
                    self.source.inputs[p.source].name.as_str(),
                )
            })
            .collect()
    }

    /// Whether view `view` takes the grid fast path under `Search::Auto`.
    pub fn fast_path(&self, view: usize) -> bool {
        self.views[view].identical
    }

    /// Similarity (eq. 23, with the configured distance) of a target rule and a source rule in one view.
    pub fn similarity(&self, view: usize, target_rule: usize, source_rule: usize) -> f64 {
        let v = &self.views[view];
        let (mut t, mut s) = (Vec::new(), Vec::new());
        v.project_target(&self.target, target_rule, &mut t);
        v.project_source(&self.source, source_rule, &mut s);
        1.0 / (1.0 + v.distance2(&t, &s).sqrt())
    }

    /// The target's initial weights from trained source weights.
    pub fn apply(&self, weights: &LearnerWeights) -> Result<LearnerWeights, KeyError> {
        for (key, values) in [("critic", &weights.critic), ("actor", &weights.actor)] {
            if values.len() != self.source.rules {
                return Err(KeyError::new(
                    key,
                    format!(
                        "has {} values, the source rule base has {} rules",
                        values.len(),
                        self.source.rules
                    ),
                ));
            }
        }
        let candidates: Vec<usize> = match self.options.selection {
            Selection::All => (0..self.source.rules).collect(),
            Selection::Updated => (0..self.source.rules)
                .filter(|&s| weights.critic[s] != 0.0 || weights.actor[s] != 0.0)
                .collect(),
        };
        let input = SearchInput {
            source: &self.source,
            weights,
            candidates: &candidates,
            ties: self.options.ties,
        };
        if self.options.search == Search::Naive {
            let consequents = search::naive(&self.views, &self.target, &input);
            return Ok(LearnerWeights {
                critic: consequents.iter().map(|c| c.critic).collect(),
                actor: consequents.iter().map(|c| c.actor).collect(),
            });
        }
        let per_view: Vec<_> = self
            .views
            .iter()
            .map(|view| {
                if self.options.search == Search::Auto && view.identical {
                    search::fast(view, &input)
                } else {
                    search::general(view, &input)
                }
            })
            .collect();
        Ok(self.broadcast(&per_view))
    }

    /// Gives every target rule the mean over the views of its projection cell's match, walking the
    /// target rules in row-major order with an odometer of MF indices so that each view's cell index
    /// is updated by additions only.
    fn broadcast(&self, per_view: &[Vec<Option<search::Consequent>>]) -> LearnerWeights {
        let target = &self.target;
        let steps: Vec<Vec<usize>> = self.views.iter().map(|v| v.cell_steps(target)).collect();
        let mut mf = vec![0u32; target.inputs.len()];
        let mut cells = vec![0usize; self.views.len()];
        let mut out = LearnerWeights {
            critic: Vec::with_capacity(target.rules),
            actor: Vec::with_capacity(target.rules),
        };
        for _ in 0..target.rules {
            let mut mean = ViewMean::new();
            for (matches, &cell) in per_view.iter().zip(&cells) {
                mean.add(matches[cell]);
            }
            let consequent = mean.finish();
            out.critic.push(consequent.critic);
            out.actor.push(consequent.actor);
            for i in (0..mf.len()).rev() {
                mf[i] += 1;
                let wrapped = mf[i] == target.inputs[i].mfs;
                for (cell, step) in cells.iter_mut().zip(&steps) {
                    *cell += step[i];
                    if wrapped {
                        *cell -= step[i] * target.inputs[i].mfs as usize;
                    }
                }
                if !wrapped {
                    break;
                }
                mf[i] = 0;
            }
        }
        out
    }
}

/// FRT for every learner of a target task, each from its source learner (by default the one of the
/// same name; `[transfer.learners.NAME] source` names another, e.g. a second guard from the first).
#[derive(Clone, Debug)]
pub struct TaskPlan {
    /// Per target learner, in target order: the index of its source learner and its plan.
    learners: Vec<(usize, RuleTransfer)>,
    source_names: Vec<String>,
}

fn join_names<'a>(names: impl Iterator<Item = &'a str>) -> String {
    names.collect::<Vec<_>>().join(", ")
}

impl TaskPlan {
    /// `sources` and `targets` are (learner name, rule base) in learner order. Errors name the key
    /// within `section` and the allowed values.
    pub fn new(
        sources: &[(&str, &RuleBase)],
        targets: &[(&str, &RuleBase)],
        section: &TransferSection,
    ) -> Result<Self, KeyError> {
        for name in section.learners.keys() {
            if !targets.iter().any(|(t, _)| t == name) {
                return Err(KeyError::new(
                    format!("learners.{name}"),
                    format!(
                        "no target learner `{name}`; allowed: {}",
                        join_names(targets.iter().map(|t| t.0))
                    ),
                ));
            }
        }
        let learners = targets
            .iter()
            .map(|&(name, target)| {
                let (source_name, options) = section.options_for(name);
                let source = sources
                    .iter()
                    .position(|(s, _)| *s == source_name)
                    .ok_or_else(|| {
                        KeyError::new(
                            format!("learners.{name}.source"),
                            format!(
                                "no source learner `{source_name}`; allowed: {}",
                                join_names(sources.iter().map(|s| s.0))
                            ),
                        )
                    })?;
                let plan = RuleTransfer::new(sources[source].1, target, &options)
                    .map_err(|e| KeyError::new(format!("learners.{name}.{}", e.key), e.message))?;
                Ok((source, plan))
            })
            .collect::<Result<_, KeyError>>()?;
        Ok(Self {
            learners,
            source_names: sources.iter().map(|s| s.0.to_string()).collect(),
        })
    }

    /// Per target learner, its source learner's index and its plan.
    pub fn learners(&self) -> impl Iterator<Item = (usize, &RuleTransfer)> {
        self.learners.iter().map(|(s, plan)| (*s, plan))
    }

    /// The target's initial weights, in target learner order, from one trial's source weights in
    /// source learner order. Errors name the source tensor (`NAME.critic`, `NAME.actor`).
    pub fn apply(
        &self,
        source_weights: &[LearnerWeights],
    ) -> Result<Vec<LearnerWeights>, KeyError> {
        if source_weights.len() != self.source_names.len() {
            return Err(KeyError::new(
                "learners",
                format!(
                    "got weights of {} source learners, the source task has {} ({})",
                    source_weights.len(),
                    self.source_names.len(),
                    self.source_names.join(", ")
                ),
            ));
        }
        self.learners
            .iter()
            .map(|(s, plan)| {
                plan.apply(&source_weights[*s]).map_err(|e| {
                    KeyError::new(format!("{}.{}", self.source_names[*s], e.key), e.message)
                })
            })
            .collect()
    }
}
