//! Zero-order TSK fuzzy controller on a full grid of uniform triangular membership functions
//! (paper §2.3, §3.2). Twin: `shaders/fuzzy.wgsl`, with the same `membership`; there `fire` is
//! split into `memberships` + `corner_rule` (one corner at a time, for one lane or one loop step,
//! same indices and product order) and `evaluate` is a lane reduction (`evaluate_lanes`).
//!
//! Rules are the full grid, `L = Π h_i` (eq. 14), stored row-major: the last input varies fastest,
//! so the index of a rule is the dot product of its MF-index vector with `strides`, and a NumPy
//! user can `reshape(trials, *mf_counts)` a saved weight tensor. Because each input is clamped to
//! its range and has two adjacent MFs whose degrees sum to 1, exactly `2^n` rules fire and their
//! strengths sum to 1 (so eq. 4's normaliser is 1 and eq. 5 holds).

use serde::{Deserialize, Serialize};

/// Largest number of inputs a controller may have: `2^8 = 256` fired rules per state.
pub const MAX_INPUTS: usize = 8;
/// Largest number of fired rules of any controller.
pub const MAX_FIRED: usize = 1 << MAX_INPUTS;

/// One input variable: `mfs` uniform triangular MFs with centres `lo + k·(hi − lo)/(mfs − 1)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputGrid {
    pub name: String,
    pub mfs: u32,
    pub lo: f32,
    pub hi: f32,
}

impl InputGrid {
    /// Distance between adjacent MF centres.
    pub fn spacing(&self) -> f32 {
        (self.hi - self.lo) / (self.mfs - 1) as f32
    }

    pub fn centres(&self) -> Vec<f32> {
        (0..self.mfs)
            .map(|k| self.lo + k as f32 * self.spacing())
            .collect()
    }
}

/// The rule-base schema: inputs in order and the row-major strides. Saved with every weight file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuleBase {
    pub inputs: Vec<InputGrid>,
    pub strides: Vec<u32>,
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

    pub fn input_position(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|input| input.name == name)
    }
}

/// Lower MF index and the degree of the upper MF for one clamped input.
/// Degrees: MF `lower` has `1 − upper_degree`, MF `lower + 1` has `upper_degree`.
pub fn membership(input: &InputGrid, x: f32) -> (u32, f32) {
    // In units of the MF spacing, with one division (not two through `spacing`).
    let t =
        (x.clamp(input.lo, input.hi) - input.lo) * (input.mfs - 1) as f32 / (input.hi - input.lo);
    // t ≥ 0 after clamping, so truncation is the floor (and cheaper than `floorf` on x86-64).
    let lower = (t as u32).min(input.mfs - 2);
    (lower, (t - lower as f32).clamp(0.0, 1.0))
}

/// The `2^n` fired rules of one state: rule indices and firing strengths (eq. 5).
/// Allocated once per controller and refilled every step.
#[derive(Clone, Debug)]
pub struct FiredRules {
    pub index: Vec<u32>,
    pub strength: Vec<f32>,
}

impl FiredRules {
    pub fn for_rule_base(rule_base: &RuleBase) -> Self {
        let count = rule_base.fired_count();
        Self {
            index: vec![0; count],
            strength: vec![0.0; count],
        }
    }
}

/// Fills `fired` for state `x`: corner `c` of the 2^n hypercube takes the upper MF of input `i`
/// when bit `n − 1 − i` of `c` is set, so consecutive corners differ in the last (fastest) input.
///
/// The corners are built by doubling, last input first: the block filled so far is copied into
/// the next block with the input's upper MF (2^(n+1) operations instead of n·2^n, and a loop
/// without bounds checks that the compiler vectorises). Each strength is the product
/// `1·μ_{n−1}·…·μ_1·μ_0`, the order of `corner_rule` in `shaders/fuzzy.wgsl`, so both engines
/// agree bit for bit.
pub fn fire(rule_base: &RuleBase, x: &[f32], fired: &mut FiredRules) {
    fired.index[0] = 0;
    fired.strength[0] = 1.0;
    let mut filled = 1;
    let inputs = rule_base.inputs.iter().zip(&rule_base.strides).zip(x);
    for ((input, &stride), &x) in inputs.rev() {
        let (lower, upper_degree) = membership(input, x);
        let base = lower * stride;
        let (low_index, high_index) = fired.index[..2 * filled].split_at_mut(filled);
        let (low_strength, high_strength) = fired.strength[..2 * filled].split_at_mut(filled);
        let corners = low_index
            .iter_mut()
            .zip(high_index)
            .zip(low_strength.iter_mut().zip(high_strength));
        for ((low_i, high_i), (low_s, high_s)) in corners {
            *high_i = *low_i + base + stride;
            *low_i += base;
            *high_s = *low_s * upper_degree;
            *low_s *= 1.0 - upper_degree;
        }
        filled *= 2;
    }
}

/// One rule's consequents in the two controllers that share the rule base: the actor's `w_l`
/// and the critic's `ζ_l`, side by side as in the GPU kernel's `vec2` weight slots (x = actor,
/// y = critic), so that one access moves both.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Consequents {
    pub actor: f32,
    pub critic: f32,
}

/// Outputs `Σ Φ_l k_l` of both controllers over the fired rules: the action `u` (eq. 3) in
/// `.actor` and the value `V` (eq. 9) in `.critic`.
pub fn evaluate(fired: &FiredRules, rules: &[Consequents]) -> Consequents {
    let mut sum = Consequents::default();
    for (&l, &phi) in fired.index.iter().zip(&fired.strength) {
        let k = rules[l as usize];
        sum.actor += phi * k.actor;
        sum.critic += phi * k.critic;
    }
    sum
}

/// The critic's output alone (the value of the next state in the TD error).
pub fn evaluate_critic(fired: &FiredRules, rules: &[Consequents]) -> f32 {
    fired
        .index
        .iter()
        .zip(&fired.strength)
        .map(|(&l, &phi)| phi * rules[l as usize].critic)
        .sum()
}
