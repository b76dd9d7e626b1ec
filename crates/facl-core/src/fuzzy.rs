//! Zero-order TSK fuzzy controller on a full grid of uniform triangular membership functions
//! (paper §2.3, §3.2). Twin: `shaders/fuzzy.wgsl`, with the same `membership` (and its
//! `bounded_membership`, `periodic_membership`) and `upper_offset`; there `fire` is
//! split into `memberships` + `corner_rule` (one corner at a time, for one lane; a loop over the
//! corners carries the index with `next_corner_index` and computes `corner_strength`; same
//! indices and product order) and `evaluate` is a lane reduction (`evaluate_lanes`).
//!
//! Here every function works on `W` states at once, one per lane of the CPU engine's batch
//! (trials stepped in lockstep), lane-minor so that the loops over lanes become SIMD; `W = 1` is
//! a single state (`FiredRules::for_rule_base`).
//!
//! Rules are the full grid, `L = Π h_i` (eq. 14), stored row-major: the last input varies fastest,
//! so the index of a rule is the dot product of its MF-index vector with `strides`, and a NumPy
//! user can `reshape(trials, *mf_counts)` a saved weight tensor. Because each input is clamped to
//! its range and has two adjacent MFs whose degrees sum to 1, exactly `2^n` rules fire and their
//! strengths sum to 1 (so eq. 4's normaliser is 1 and eq. 5 holds).
//!
//! A periodic input (an angle) has no ends: its range `[lo, hi)` is one period, `hi` is `lo`, the
//! state is wrapped into the range instead of clamped, and its MFs lie on a ring, centres
//! `lo + k·(hi − lo)/mfs`: the last MF and the first are neighbours across the seam, where the
//! fired pair is `(mfs − 1, 0)`.

use serde::{Deserialize, Serialize};

use crate::math;

/// Largest number of inputs a controller may have: `2^8 = 256` fired rules per state.
pub const MAX_INPUTS: usize = 8;

/// One input variable: `mfs` uniform triangular MFs with centres `lo + k·(hi − lo)/(mfs − 1)`,
/// or, periodic, `lo + k·(hi − lo)/mfs` on a ring whose period is the range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputGrid {
    /// The input's name in the task file (`dx_pursuer1`): how FRT matches variables between tasks,
    /// and the variable's name in exported FLL and .fis files.
    pub name: String,
    /// Number of triangular MFs on this input, `h_i` of eq. 14 (at least 2).
    pub mfs: u32,
    /// Lower end of the input's range and the first MF's centre; a state below it is clamped to it
    /// (periodic: wrapped by whole periods).
    pub lo: f32,
    /// Upper end of the range: the last MF's centre, or, periodic, the end of the period, where
    /// MF 0 fires again.
    pub hi: f32,
    /// The range is one period (`hi` is `lo`) and MF `mfs − 1` neighbours MF 0.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub periodic: bool,
}

impl InputGrid {
    /// Gaps between adjacent MF centres: `mfs − 1` on a line, `mfs` (the seam's included) on a
    /// ring.
    pub fn gaps(&self) -> u32 {
        if self.periodic {
            self.mfs
        } else {
            self.mfs - 1
        }
    }

    /// Distance between adjacent MF centres.
    pub fn spacing(&self) -> f32 {
        (self.hi - self.lo) / self.gaps() as f32
    }

    /// The MFs' centres in MF-index order, `lo + k·spacing` for `k = 0 … mfs − 1`.
    pub fn centres(&self) -> Vec<f32> {
        (0..self.mfs)
            .map(|k| self.lo + k as f32 * self.spacing())
            .collect()
    }
}

/// The rule-base schema: inputs in order and the row-major strides. Saved with every weight file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuleBase {
    /// The input variables in rule order: the last varies fastest in the rule index.
    pub inputs: Vec<InputGrid>,
    /// Rule-index stride of each input: the product of the MF counts of the inputs after it (1 for
    /// the last).
    pub strides: Vec<u32>,
    /// Rules of the full grid, `L = Π h_i` (eq. 14): the length of each controller's weight table.
    pub rules: usize,
}

impl RuleBase {
    /// Builds the grid; the caller (config validation) guarantees `2 ≤ mfs`, `lo < hi` and at most
    /// `MAX_INPUTS` inputs.
    pub fn new(inputs: Vec<InputGrid>) -> Self {
        let mut strides = vec![1u32; inputs.len()];
        for i in (0..inputs.len().saturating_sub(1)).rev() {
            strides[i] = strides[i + 1] * inputs[i + 1].mfs;
        }
        let rules = inputs.iter().map(|input| input.mfs as usize).product();
        Self {
            inputs,
            strides,
            rules,
        }
    }

    /// Rules that fire for any state, `2^n` for n inputs: the two adjacent MFs of each input.
    pub fn fired_count(&self) -> usize {
        1 << self.inputs.len()
    }

    /// Rule index of an MF-index vector (paper §3.2's vector form, zero-based).
    pub fn rule_index(&self, mf_indices: &[u32]) -> usize {
        mf_indices
            .iter()
            .zip(&self.strides)
            .map(|(&m, &s)| (m * s) as usize)
            .sum()
    }

    /// MF-index vector of a rule index.
    pub fn mf_indices(&self, rule: usize) -> Vec<u32> {
        self.inputs
            .iter()
            .zip(&self.strides)
            .map(|(input, &s)| (rule as u32 / s) % input.mfs)
            .collect()
    }

    /// Position in `inputs` of the input called `name`, if any: how FRT pairs variables by name.
    pub fn input_position(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|input| input.name == name)
    }
}

/// Lower MF index and the degree of the upper MF for one input, clamped to its range (or, periodic,
/// wrapped into it). Degrees: MF `lower` has `1 − upper_degree`, the upper MF (`lower + 1`; MF 0
/// across a periodic input's seam) has `upper_degree`.
#[inline]
pub fn membership(input: &InputGrid, x: f32) -> (u32, f32) {
    if input.periodic {
        periodic_membership(input, x)
    } else {
        bounded_membership(input, x)
    }
}

/// `membership` of an input with ends: clamped to `[lo, hi]`.
#[inline(always)]
pub fn bounded_membership(input: &InputGrid, x: f32) -> (u32, f32) {
    // In units of the MF spacing, with one division (not two through `spacing`).
    let t =
        (x.clamp(input.lo, input.hi) - input.lo) * (input.mfs - 1) as f32 / (input.hi - input.lo);
    // t ≥ 0 after clamping, so truncation is the floor (and cheaper than `floorf` on x86-64).
    let lower = (t as u32).min(input.mfs - 2);
    (lower, (t - lower as f32).clamp(0.0, 1.0))
}

/// `membership` of a periodic input: `x` wrapped into `[lo, hi)` by whole periods `hi − lo` (an
/// `x` already in the range is unchanged), then on the ring of `mfs` MFs; a state in the last gap
/// fires MFs `mfs − 1` and 0.
#[inline(always)]
pub fn periodic_membership(input: &InputGrid, x: f32) -> (u32, f32) {
    let period = input.hi - input.lo;
    let wrapped = x - period * math::floor((x - input.lo) / period);
    // Rounding may leave `wrapped` a hair outside the range: the clamp keeps `t` in [0, mfs].
    let t = (wrapped.clamp(input.lo, input.hi) - input.lo) * input.mfs as f32 / period;
    let lower = (t as u32).min(input.mfs - 1);
    (lower, (t - lower as f32).clamp(0.0, 1.0))
}

/// The rule offset of the upper MF from the lower one's, for an input of rule stride `stride`:
/// `stride`, except across a periodic input's seam (lower MF `mfs − 1`, upper MF 0), where it is
/// `stride·(1 − mfs)` (in wrapping `u32` arithmetic, as rule indices are added).
#[inline(always)]
pub fn upper_offset(input: &InputGrid, lower: u32, stride: u32) -> u32 {
    let seam = stride.wrapping_mul(1u32.wrapping_sub(input.mfs));
    if input.periodic && lower == input.mfs - 1 {
        seam
    } else {
        stride
    }
}

/// The `2^n` fired rules of one state in each of `W` lanes (trials stepped together by the CPU
/// engine): rule indices and firing strengths (eq. 5), corner-major and lane-minor, so corner
/// `c` of lane `l` is at `c·W + l` and with one lane (`FiredRules` alone) at `c`.
/// Allocated once per controller and refilled every step.
#[derive(Clone, Debug)]
pub struct FiredRules<const W: usize = 1> {
    /// Rule index of each fired rule, corner `c` of lane `l` at `c·W + l`.
    pub index: Vec<u32>,
    /// Firing strength of each fired rule (eq. 5), beside its index; one lane's strengths sum to 1.
    pub strength: Vec<f32>,
    /// Corners `2j` and `2j + 1` fire rules `r` and `r + 1` in every lane: they differ in the
    /// last input, whose stride is 1, and that input has ends (a periodic one's upper MF across
    /// the seam is rule `r − (m − 1)`). Then the CPU engine moves both rules' consequents in one
    /// access (`facl::update`).
    pub adjacent_pairs: bool,
}

impl FiredRules {
    /// The fired rules of one state.
    pub fn for_rule_base(rule_base: &RuleBase) -> Self {
        Self::for_lanes(rule_base)
    }
}

impl<const W: usize> FiredRules<W> {
    /// The fired rules of `W` states, one per lane.
    pub fn for_lanes(rule_base: &RuleBase) -> Self {
        let count = rule_base.fired_count() * W;
        Self {
            index: vec![0; count],
            strength: vec![0.0; count],
            adjacent_pairs: rule_base.inputs.last().is_some_and(|last| !last.periodic),
        }
    }
}

/// Fills `fired` for the states `x` (input `i` of lane `l` at `x[i·W + l]`): corner `c` of the
/// 2^n hypercube takes the upper MF of input `i` when bit `n − 1 − i` of `c` is set, so
/// consecutive corners differ in the last (fastest) input.
///
/// The corners are built by doubling, last input first: the block filled so far is copied into
/// the next block with the input's upper MF (2^(n+1) operations instead of n·2^n). Each strength
/// is the product `1·μ_{n−1}·…·μ_1·μ_0`, the order of `corner_strength` in `shaders/fuzzy.wgsl`, so
/// both engines agree bit for bit. Every loop runs over the lanes innermost, on local copies,
/// which the compiler turns into SIMD.
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
pub fn fire<const W: usize>(rule_base: &RuleBase, x: &[f32], fired: &mut FiredRules<W>) {
    let (x, _) = x.as_chunks::<W>();
    let (index, _) = fired.index.as_chunks_mut::<W>();
    let (strength, _) = fired.strength.as_chunks_mut::<W>();
    index[0] = [0; W];
    strength[0] = [1.0; W];
    let mut filled = 1;
    let inputs = rule_base.inputs.iter().zip(&rule_base.strides).zip(x);
    for ((input, &stride), x) in inputs.rev() {
        let mut base = [0u32; W];
        let mut upper_degree = [0f32; W];
        // The branch is per input, outside the lane loops: an input with ends computes what it
        // always has (the upper MF `stride` on, a constant the compiler broadcasts), and every
        // loop vectorises.
        if input.periodic {
            // The upper MF's rule offset: `stride` but across the seam.
            let mut upper = [0u32; W];
            for l in 0..W {
                let (lower, degree) = periodic_membership(input, x[l]);
                base[l] = lower * stride;
                upper_degree[l] = degree;
                upper[l] = upper_offset(input, lower, stride);
            }
            double_corners(index, strength, filled, &base, &upper_degree, &upper);
        } else {
            for l in 0..W {
                let (lower, degree) = bounded_membership(input, x[l]);
                base[l] = lower * stride;
                upper_degree[l] = degree;
            }
            double_corners(index, strength, filled, &base, &upper_degree, &[stride; W]);
        }
        filled *= 2;
    }
}

/// One doubling step of `fire`: the `filled` corners so far take one more input's lower MF (rule
/// offset `base`, degree `1 − upper_degree`) in place and its upper MF (offset `base + upper`,
/// degree `upper_degree`) in the next `filled` corners.
#[inline(always)]
fn double_corners<const W: usize>(
    index: &mut [[u32; W]],
    strength: &mut [[f32; W]],
    filled: usize,
    base: &[u32; W],
    upper_degree: &[f32; W],
    upper: &[u32; W],
) {
    let (low_index, high_index) = index[..2 * filled].split_at_mut(filled);
    let (low_strength, high_strength) = strength[..2 * filled].split_at_mut(filled);
    let corners = low_index
        .iter_mut()
        .zip(high_index)
        .zip(low_strength.iter_mut().zip(high_strength));
    for ((low_i, high_i), (low_s, high_s)) in corners {
        let (i, s) = (*low_i, *low_s);
        let (mut low, mut high) = ([0u32; W], [0u32; W]);
        let (mut low_mu, mut high_mu) = ([0f32; W], [0f32; W]);
        for l in 0..W {
            low[l] = i[l] + base[l];
            high[l] = low[l].wrapping_add(upper[l]);
            low_mu[l] = s[l] * (1.0 - upper_degree[l]);
            high_mu[l] = s[l] * upper_degree[l];
        }
        (*low_i, *high_i, *low_s, *high_s) = (low, high, low_mu, high_mu);
    }
}

/// One rule's consequents in the two controllers that share the rule base: the actor's `w_l`
/// and the critic's `ζ_l`, side by side as in the GPU kernel's `vec2` weight slots (x = actor,
/// y = critic), so that one access moves both.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Consequents {
    /// The actor's consequent `w_l`: the rule's contribution to the action u, in rad/s or rad.
    pub actor: f32,
    /// The critic's consequent `ζ_l`: the rule's contribution to the value estimate V.
    pub critic: f32,
}

/// The rule table of lane `l` of `W` lanes whose tables lie one after another in `rules`.
#[inline]
pub fn lane_rules<const W: usize>(rules: &[Consequents], l: usize) -> &[Consequents] {
    let per_lane = rules.len() / W;
    &rules[l * per_lane..(l + 1) * per_lane]
}

/// `lane_rules`, to write.
#[inline]
pub fn lane_rules_mut<const W: usize>(rules: &mut [Consequents], l: usize) -> &mut [Consequents] {
    let per_lane = rules.len() / W;
    &mut rules[l * per_lane..(l + 1) * per_lane]
}

/// The consequents of each lane's fired rule, gathered from the lanes' tables in `rules` (one
/// after another, `lane_rules`).
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
fn gather<const W: usize>(rules: &[Consequents], index: &[u32; W]) -> [Consequents; W] {
    let per_lane = rules.len() / W;
    let mut k = [Consequents::default(); W];
    for l in 0..W {
        k[l] = rules[l * per_lane + index[l] as usize];
    }
    k
}

/// Outputs `Σ Φ_l k_l` of both controllers over the fired rules of each lane: the action `u`
/// (eq. 3) in `.actor` and the value `V` (eq. 9) in `.critic`. `rules` holds the lanes' rule
/// tables one after another (`lane_rules`).
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
pub fn evaluate<const W: usize>(fired: &FiredRules<W>, rules: &[Consequents]) -> [Consequents; W] {
    let (index, _) = fired.index.as_chunks::<W>();
    let (strength, _) = fired.strength.as_chunks::<W>();
    let (mut actor, mut critic) = ([0f32; W], [0f32; W]);
    for (index, strength) in index.iter().zip(strength) {
        let k = gather(rules, index);
        for l in 0..W {
            actor[l] += strength[l] * k[l].actor;
            critic[l] += strength[l] * k[l].critic;
        }
    }
    std::array::from_fn(|l| Consequents {
        actor: actor[l],
        critic: critic[l],
    })
}
