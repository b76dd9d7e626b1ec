//! FRT options as an experiment file embeds them, and their validation against the rule bases.
//!
//! A `[transfer]` table (`TransferSection`) sets the defaults for every target learner; each
//! `[transfer.learners.NAME]` table (`LearnerTransfer`) may name the learner's source and override
//! them. Validation errors name the key relative to the table they came from (`learners.evader.
//! views[1].dx_pursuer4`); the caller prefixes the table's own path and the file.
//!
//! ```toml
//! [transfer]
//! ties = "first"          # first | mean
//! distance = "mf_index"   # mf_index | centre
//! selection = "all"       # all | updated
//! search = "auto"         # auto | general | naive
//!
//! # Multi-source: each of the target's pursuers in turn stands for the source's pursuer.
//! [transfer.learners.evader]
//! views = [
//!   { dx_pursuer1 = "dx_pursuer1", dy_pursuer1 = "dy_pursuer1", heading = "heading" },
//!   { dx_pursuer2 = "dx_pursuer1", dy_pursuer2 = "dy_pursuer1", heading = "heading" },
//!   { dx_pursuer3 = "dx_pursuer1", dy_pursuer3 = "dy_pursuer1", heading = "heading" },
//! ]
//!
//! # A learner the source task lacks names the one it starts from.
//! [transfer.learners.guard2]
//! source = "guard1"
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::KeyError;
use crate::fuzzy::RuleBase;

/// What a target rule gets when several source rules are equally similar, e.g. when the source has
/// variables the target lacks (every source rule that differs only in those is at the same distance).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TiePolicy {
    /// The tied source rule of lowest index: Algorithm 2's loop keeps the first best it meets.
    #[default]
    First,
    /// The mean of the tied source rules' consequents (critic and actor separately).
    Mean,
}

/// How far apart two rules are over the shared variables.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distance {
    /// Eq. 23 as the paper writes it: the Euclidean distance of the zero-based MF-index vectors.
    /// Indices are compared as numbers even where a shared variable's MF sets differ in count or
    /// range (index 3 of 7 MFs is then "near" index 3 of 4 MFs, whatever their centres).
    #[default]
    MfIndex,
    /// The distance of the MF centres, per variable in units of the target's MF spacing. Where the
    /// MF sets are identical this equals `mf_index` exactly; where they differ it compares what
    /// the MFs mean, not where they sit in their lists.
    ///
    /// Either distance is circular on a variable that is periodic in the target: on the ring of the
    /// target's `m` MFs, `min(|d| mod m, m − |d| mod m)` (for centres, the angular distance in
    /// target spacings), whether or not the source's variable is periodic.
    Centre,
}

/// Which source rules take part in the search.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// Every source rule (the paper).
    #[default]
    All,
    /// Only source rules that were ever updated: non-zero critic or actor consequent. A target rule
    /// whose most similar source rules were never updated takes the most similar *updated* rules
    /// instead (eq. 23 over the updated rules only); plain FRT would copy their zeros. When no source
    /// rule was updated at all the target keeps Algorithm 1's zeros. A learner whose state space is
    /// unchanged is then no longer a plain copy: its never-updated rules take their nearest updated
    /// neighbours' consequents.
    Updated,
}

/// Which implementation searches; all three give bit-identical results.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Search {
    /// The grid fast path for every view whose shared variables have identical MF sets in source and
    /// target, the general search for the others.
    #[default]
    Auto,
    /// Eq. 23 against every source rule, once per distinct projection of the target rules onto the
    /// shared variables (every target rule with the same projection has the same match).
    General,
    /// Algorithm 2's literal loop: every target rule against every source rule,
    /// `L_source × L_target` distances. For checking and benchmarking.
    Naive,
}

/// One correspondence for multi-source transfer: target variable name → source variable name. Only
/// the listed pairs are shared; a target variable left out plays no part in this view.
pub type View = BTreeMap<String, String>;

/// FRT options for one pair of rule bases.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrtOptions {
    /// What a target rule takes when several source rules are equally similar: the first
    /// (Algorithm 2) or their mean.
    pub ties: TiePolicy,
    /// The distance inside eq. 23's similarity: between MF indices (the paper) or between MF
    /// centres.
    pub distance: Distance,
    /// The source rules searched: all of them (the paper) or only those ever updated.
    pub selection: Selection,
    /// The implementation that searches: the grid fast path where it applies, the general search,
    /// or Algorithm 2's naive loop; all give the same bits.
    pub search: Search,
    /// Empty: one view that matches variables by name (the paper). Several: each view is searched on
    /// its own and a target rule gets the mean, over the views, of what each view gives it; e.g. each
    /// of three pursuers mapped in turn onto the source's single pursuer.
    pub views: Vec<View>,
}

/// `[transfer]`: defaults for every target learner, and per-learner settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransferSection {
    /// Tie policy of every target learner whose own table sets none.
    pub ties: TiePolicy,
    /// Distance of every target learner whose own table sets none.
    pub distance: Distance,
    /// Source-rule selection of every target learner whose own table sets none.
    pub selection: Selection,
    /// Search implementation for every target learner (a learner's own table cannot set one).
    pub search: Search,
    /// Per target learner, by name: its source learner and overrides (`[transfer.learners.NAME]`).
    /// A learner not listed takes these defaults and the source learner of its own name.
    pub learners: BTreeMap<String, LearnerTransfer>,
}

/// A file of FRT options alone (`facl transfer --options`): its one table, `[transfer]`; any
/// other table is refused, so a misspelt one is not silently left out.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptionsFile {
    /// The `[transfer]` table; the defaults when the file has none.
    #[serde(default)]
    pub transfer: TransferSection,
}

/// `[transfer.learners.NAME]`: where one target learner's weights come from; any key left out takes
/// the value of `[transfer]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerTransfer {
    /// The source learner; by default the one of the same name.
    pub source: Option<String>,
    /// This learner's tie policy; `None` takes `[transfer]`'s.
    pub ties: Option<TiePolicy>,
    /// This learner's distance; `None` takes `[transfer]`'s.
    pub distance: Option<Distance>,
    /// This learner's source-rule selection; `None` takes `[transfer]`'s.
    pub selection: Option<Selection>,
    /// This learner's views (target variable → source variable, see `FrtOptions::views`); empty
    /// matches variables by name.
    pub views: Vec<View>,
}

impl TransferSection {
    /// The source learner's name and the options of target learner `name`.
    pub fn options_for(&self, name: &str) -> (String, FrtOptions) {
        let own = self.learners.get(name).cloned().unwrap_or_default();
        let options = FrtOptions {
            ties: own.ties.unwrap_or(self.ties),
            distance: own.distance.unwrap_or(self.distance),
            selection: own.selection.unwrap_or(self.selection),
            search: self.search,
            views: own.views,
        };
        (own.source.unwrap_or_else(|| name.to_string()), options)
    }
}

/// A shared variable: its input position in the target and in the source rule base.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Pair {
    pub target: usize,
    pub source: usize,
}

fn names(rule_base: &RuleBase) -> String {
    let names: Vec<&str> = rule_base.inputs.iter().map(|i| i.name.as_str()).collect();
    names.join(", ")
}

/// The shared variables of every view, each in target input order (eq. 21's transformation).
pub(crate) fn correspondences(
    source: &RuleBase,
    target: &RuleBase,
    views: &[View],
) -> Result<Vec<Vec<Pair>>, KeyError> {
    if views.is_empty() {
        let pairs: Vec<Pair> = (0..target.inputs.len())
            .filter_map(|t| {
                source.input_position(&target.inputs[t].name).map(|s| Pair {
                    target: t,
                    source: s,
                })
            })
            .collect();
        if pairs.is_empty() {
            return Err(KeyError::new(
                "views",
                format!(
                    "the source variables ({}) and the target variables ({}) share no name, so no rule is \
                     similar to any other; list the variables to match in `views`",
                    names(source),
                    names(target)
                ),
            ));
        }
        return Ok(vec![pairs]);
    }
    views
        .iter()
        .enumerate()
        .map(|(v, view)| view_pairs(source, target, v, view))
        .collect()
}

fn view_pairs(
    source: &RuleBase,
    target: &RuleBase,
    v: usize,
    view: &View,
) -> Result<Vec<Pair>, KeyError> {
    if view.is_empty() {
        return Err(KeyError::new(
            format!("views[{v}]"),
            "a view needs at least one `target_variable = \"source_variable\"` pair",
        ));
    }
    let mut pairs = Vec::with_capacity(view.len());
    for (target_name, source_name) in view {
        let key = format!("views[{v}].{target_name}");
        let t = target.input_position(target_name).ok_or_else(|| {
            KeyError::new(
                &key,
                format!(
                    "no target variable `{target_name}`; allowed: {}",
                    names(target)
                ),
            )
        })?;
        let s = source.input_position(source_name).ok_or_else(|| {
            KeyError::new(
                &key,
                format!(
                    "no source variable `{source_name}`; allowed: {}",
                    names(source)
                ),
            )
        })?;
        if let Some(other) = pairs.iter().find(|p: &&Pair| p.source == s) {
            return Err(KeyError::new(
                &key,
                format!(
                    "source variable `{source_name}` is already matched to `{}` in this view; each source \
                     variable may be matched once per view",
                    target.inputs[other.target].name
                ),
            ));
        }
        pairs.push(Pair {
            target: t,
            source: s,
        });
    }
    pairs.sort_by_key(|p| p.target);
    Ok(pairs)
}
