//! The three searches for the most similar source rules: Algorithm 2's literal loop, the general
//! search per target projection, and the grid fast path. They share the distance tables and the
//! tie accumulator, and visit tied source rules in increasing index, so their results agree bit for
//! bit.

use crate::engine::LearnerWeights;
use crate::fuzzy::{InputGrid, RuleBase};

use super::options::{Distance, Pair, TiePolicy};

/// The learned consequents of one rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Consequent {
    pub critic: f32,
    pub actor: f32,
}

/// One view, ready to search: its shared variables and their distance tables.
#[derive(Clone, Debug)]
pub(crate) struct ViewPlan {
    pub pairs: Vec<Pair>,
    /// Per pair, the squared distance of target MF `i` and source MF `j` at `i · source_mfs + j`.
    squared: Vec<Vec<f64>>,
    source_mfs: Vec<usize>,
    target_mfs: Vec<usize>,
    /// Row-major strides of the grid of target projections (the target's shared MFs only).
    cell_strides: Vec<usize>,
    pub cells: usize,
    /// Every shared variable has the same MF count, range and periodicity in source and target.
    pub identical: bool,
}

/// Squared distance of target MF `i` and source MF `j` of one shared variable. On a periodic target
/// input the distance is circular: on the ring of the target's `m` MFs, `min(|d| mod m, m − |d|
/// mod m)` of the index difference or of the centres' offset in target spacings (for the centres,
/// the angular distance: the period is `m` spacings), whether or not the source's input is
/// periodic too — the target's geometry says what is near.
fn squared_distance(
    distance: Distance,
    target: &InputGrid,
    source: &InputGrid,
    i: u32,
    j: u32,
) -> f64 {
    let d = match distance {
        Distance::MfIndex => i as f64 - j as f64,
        Distance::Centre => {
            // In units of the target's spacing: for identical MF sets the offset is exactly 0 and the
            // ratio exactly 1, so this is the MF-index distance without rounding.
            let spacing = |g: &InputGrid| (g.hi as f64 - g.lo as f64) / g.gaps() as f64;
            let target_spacing = spacing(target);
            let offset = (source.lo as f64 - target.lo as f64) / target_spacing;
            let ratio = spacing(source) / target_spacing;
            i as f64 - offset - j as f64 * ratio
        }
    };
    let d = if target.periodic {
        circular(d, target.mfs as f64)
    } else {
        d
    };
    d * d
}

/// `|d|` on a ring of circumference `m`: the shorter way round. Exact for integers `d`.
fn circular(d: f64, m: f64) -> f64 {
    let r = d.abs() % m;
    r.min(m - r)
}

impl ViewPlan {
    pub fn new(source: &RuleBase, target: &RuleBase, pairs: Vec<Pair>, distance: Distance) -> Self {
        let squared = pairs
            .iter()
            .map(|p| {
                let (t, s) = (&target.inputs[p.target], &source.inputs[p.source]);
                (0..t.mfs)
                    .flat_map(|i| (0..s.mfs).map(move |j| squared_distance(distance, t, s, i, j)))
                    .collect()
            })
            .collect();
        let source_mfs = pairs
            .iter()
            .map(|p| source.inputs[p.source].mfs as usize)
            .collect();
        let target_mfs: Vec<usize> = pairs
            .iter()
            .map(|p| target.inputs[p.target].mfs as usize)
            .collect();
        let mut cell_strides = vec![1usize; pairs.len()];
        for k in (0..pairs.len().saturating_sub(1)).rev() {
            cell_strides[k] = cell_strides[k + 1] * target_mfs[k + 1];
        }
        let cells = target_mfs.iter().product();
        let identical = pairs.iter().all(|p| {
            let (t, s) = (&target.inputs[p.target], &source.inputs[p.source]);
            t.mfs == s.mfs && t.lo == s.lo && t.hi == s.hi && t.periodic == s.periodic
        });
        Self {
            pairs,
            squared,
            source_mfs,
            target_mfs,
            cell_strides,
            cells,
            identical,
        }
    }

    /// Projection `v'` of a rule onto the shared variables (eq. 21), for one side.
    fn project(
        rule_base: &RuleBase,
        rule: usize,
        inputs: impl Iterator<Item = usize>,
        out: &mut Vec<u32>,
    ) {
        out.clear();
        out.extend(inputs.map(|i| (rule as u32 / rule_base.strides[i]) % rule_base.inputs[i].mfs));
    }

    pub fn project_target(&self, target: &RuleBase, rule: usize, out: &mut Vec<u32>) {
        Self::project(target, rule, self.pairs.iter().map(|p| p.target), out);
    }

    pub fn project_source(&self, source: &RuleBase, rule: usize, out: &mut Vec<u32>) {
        Self::project(source, rule, self.pairs.iter().map(|p| p.source), out);
    }

    /// Squared distance of two projections.
    pub fn distance2(&self, target: &[u32], source: &[u32]) -> f64 {
        (0..self.pairs.len())
            .map(|k| self.squared[k][target[k] as usize * self.source_mfs[k] + source[k] as usize])
            .sum()
    }

    /// Per target input, how far one step of its MF index moves the projection cell (0 for the
    /// inputs this view does not share).
    pub fn cell_steps(&self, target: &RuleBase) -> Vec<usize> {
        let mut steps = vec![0; target.inputs.len()];
        for (p, &stride) in self.pairs.iter().zip(&self.cell_strides) {
            steps[p.target] = stride;
        }
        steps
    }

    fn cell_projection(&self, cell: usize, out: &mut Vec<u32>) {
        out.clear();
        out.extend(
            self.cell_strides
                .iter()
                .zip(&self.target_mfs)
                .map(|(&stride, &mfs)| ((cell / stride) % mfs) as u32),
        );
    }
}

/// Projections of the candidates onto one view's shared variables, `k` values per candidate.
struct Projections {
    values: Vec<u32>,
    k: usize,
}

impl Projections {
    fn new(view: &ViewPlan, source: &RuleBase, candidates: &[usize]) -> Self {
        let k = view.pairs.len();
        let mut values = Vec::with_capacity(candidates.len() * k);
        let mut one = Vec::with_capacity(k);
        for &s in candidates {
            view.project_source(source, s, &mut one);
            values.extend_from_slice(&one);
        }
        Self { values, k }
    }

    fn get(&self, candidate: usize) -> &[u32] {
        &self.values[candidate * self.k..(candidate + 1) * self.k]
    }
}

/// The most similar source rules seen so far; offered rules must come in increasing index.
#[derive(Clone, Debug)]
struct Ties {
    best: f64,
    first: usize,
    critic_sum: f64,
    actor_sum: f64,
    count: u32,
}

impl Ties {
    fn new() -> Self {
        Self {
            best: f64::INFINITY,
            first: 0,
            critic_sum: 0.0,
            actor_sum: 0.0,
            count: 0,
        }
    }

    fn offer(&mut self, distance2: f64, rule: usize, weights: &LearnerWeights) {
        if distance2 < self.best {
            *self = Self {
                best: distance2,
                first: rule,
                critic_sum: 0.0,
                actor_sum: 0.0,
                count: 0,
            };
        }
        if distance2 == self.best {
            self.critic_sum += weights.critic[rule] as f64;
            self.actor_sum += weights.actor[rule] as f64;
            self.count += 1;
        }
    }

    fn result(&self, ties: TiePolicy, weights: &LearnerWeights) -> Option<Consequent> {
        (self.count > 0).then(|| match ties {
            TiePolicy::First => Consequent {
                critic: weights.critic[self.first],
                actor: weights.actor[self.first],
            },
            TiePolicy::Mean => Consequent {
                critic: (self.critic_sum / self.count as f64) as f32,
                actor: (self.actor_sum / self.count as f64) as f32,
            },
        })
    }
}

/// Combines the views' matches of one target rule: their mean, or zeros where no view matched.
pub(crate) struct ViewMean {
    critic: f64,
    actor: f64,
    count: u32,
}

impl ViewMean {
    pub fn new() -> Self {
        Self {
            critic: 0.0,
            actor: 0.0,
            count: 0,
        }
    }

    pub fn add(&mut self, matched: Option<Consequent>) {
        if let Some(c) = matched {
            self.critic += c.critic as f64;
            self.actor += c.actor as f64;
            self.count += 1;
        }
    }

    pub fn finish(&self) -> Consequent {
        let n = self.count.max(1) as f64;
        Consequent {
            critic: (self.critic / n) as f32,
            actor: (self.actor / n) as f32,
        }
    }
}

/// Shared inputs of one search.
pub(crate) struct SearchInput<'a> {
    pub source: &'a RuleBase,
    pub weights: &'a LearnerWeights,
    /// The source rules taking part, in increasing index.
    pub candidates: &'a [usize],
    pub ties: TiePolicy,
}

fn best_of(
    view: &ViewPlan,
    input: &SearchInput,
    projections: &Projections,
    target: &[u32],
) -> Option<Consequent> {
    let mut ties = Ties::new();
    for (c, &s) in input.candidates.iter().enumerate() {
        ties.offer(view.distance2(target, projections.get(c)), s, input.weights);
    }
    ties.result(input.ties, input.weights)
}

/// Algorithm 2 as written: for every target rule, every view, every candidate source rule.
pub(crate) fn naive(views: &[ViewPlan], target: &RuleBase, input: &SearchInput) -> Vec<Consequent> {
    let projections: Vec<Projections> = views
        .iter()
        .map(|v| Projections::new(v, input.source, input.candidates))
        .collect();
    let mut projected = Vec::new();
    (0..target.rules)
        .map(|t| {
            let mut mean = ViewMean::new();
            for (view, projections) in views.iter().zip(&projections) {
                view.project_target(target, t, &mut projected);
                mean.add(best_of(view, input, projections, &projected));
            }
            mean.finish()
        })
        .collect()
}

/// The match of every projection cell of one view, by eq. 23 against every candidate.
pub(crate) fn general(view: &ViewPlan, input: &SearchInput) -> Vec<Option<Consequent>> {
    let projections = Projections::new(view, input.source, input.candidates);
    let mut projected = Vec::new();
    (0..view.cells)
        .map(|cell| {
            view.cell_projection(cell, &mut projected);
            best_of(view, input, &projections, &projected)
        })
        .collect()
}

/// The match of every projection cell of a view whose shared MF sets are identical. Then a source
/// rule is at distance 0 from exactly one cell, the one its own shared MF indices name, so one pass
/// over the candidates gathers every cell's tied rules in `O(L_source)`. Cells that no candidate
/// reaches (possible only under selective transfer) fall back to the general search.
pub(crate) fn fast(view: &ViewPlan, input: &SearchInput) -> Vec<Option<Consequent>> {
    debug_assert!(view.identical);
    let projections = Projections::new(view, input.source, input.candidates);
    let mut cells = vec![Ties::new(); view.cells];
    for (c, &s) in input.candidates.iter().enumerate() {
        let cell: usize = projections
            .get(c)
            .iter()
            .zip(&view.cell_strides)
            .map(|(&m, &stride)| m as usize * stride)
            .sum();
        cells[cell].offer(0.0, s, input.weights);
    }
    let mut projected = Vec::new();
    cells
        .iter()
        .enumerate()
        .map(|(cell, ties)| {
            if ties.count > 0 {
                ties.result(input.ties, input.weights)
            } else {
                view.cell_projection(cell, &mut projected);
                best_of(view, input, &projections, &projected)
            }
        })
        .collect()
}
