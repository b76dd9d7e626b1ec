// Zero-order TSK controller on a full grid of triangular MFs, the twin of `src/fuzzy.rs`.
// Rust's `fire` fills all 2^n corners of the fired-rule hypercube at once; here a corner is
// computed on its own (`corner_rule`, from the n memberships), so that the kernel layouts
// (`shaders/layouts/`) can hand one corner to each lane or loop over the corners in one
// invocation without holding 2^n rules in an array (the layouts sum the lanes' parts).
// Needs from the composed header: INPUTS (the most inputs of the kernel's controllers) and
// LEARNERS.

const MAX_INPUTS: u32 = 8u;

// `periodic`: the range is one period and MF `mfs − 1` neighbours MF 0 (Rust's `InputGrid`).
struct InputGrid {
    mfs: u32,
    lo: f32,
    hi: f32,
    periodic: bool,
}

struct RuleBase {
    inputs: u32,
    grids: array<InputGrid, MAX_INPUTS>,
    strides: array<u32, MAX_INPUTS>,
}

fn fired_count(rule_base: RuleBase) -> u32 {
    return 1u << rule_base.inputs;
}

// Lower MF index and the degree of the upper MF of one clamped input.
struct Membership {
    lower: u32,
    upper_degree: f32,
}

// Clamped to the range, or wrapped into it when periodic. `periodic` comes from the structure,
// a constant: the compiler folds the branch.
fn membership(input: InputGrid, x: f32) -> Membership {
    if input.periodic {
        return periodic_membership(input, x);
    }
    return bounded_membership(input, x);
}

fn bounded_membership(input: InputGrid, x: f32) -> Membership {
    let t = (clamp(x, input.lo, input.hi) - input.lo) * f32(input.mfs - 1u) / (input.hi - input.lo);
    let lower = min(u32(floor(t)), input.mfs - 2u);
    return Membership(lower, clamp(t - f32(lower), 0.0, 1.0));
}

// `x` wrapped into [lo, hi) by whole periods, then on the ring of `mfs` MFs (Rust's order).
fn periodic_membership(input: InputGrid, x: f32) -> Membership {
    let period = input.hi - input.lo;
    let wrapped = x - period * floor((x - input.lo) / period);
    let t = (clamp(wrapped, input.lo, input.hi) - input.lo) * f32(input.mfs) / period;
    let lower = min(u32(floor(t)), input.mfs - 1u);
    return Membership(lower, clamp(t - f32(lower), 0.0, 1.0));
}

// The rule offset of the upper MF from the lower one's: `stride`, or `stride·(1 − mfs)` (wrapping
// u32 arithmetic) across a periodic input's seam.
fn upper_offset(input: InputGrid, lower: u32, stride: u32) -> u32 {
    let seam = stride * (1u - input.mfs);
    return select(stride, seam, input.periodic && lower == input.mfs - 1u);
}

// One fired rule: its index and firing strength (eq. 5).
struct FiredRule {
    index: u32,
    strength: f32,
}

// The membership of every input of state `x`. Loops run to the header's INPUTS (the most
// inputs of the kernel's controllers), not to the learner's own count: the composer writes a
// loop with a constant trip count out (unroll.rs), so that the arrays stay in registers (a
// software adapter turns a dynamically indexed array into a chain of selects over all its
// elements, or keeps it in memory).
fn memberships(rule_base: RuleBase, x: array<f32, MAX_INPUTS>) -> array<Membership, MAX_INPUTS> {
    var m: array<Membership, MAX_INPUTS>;
    for (var i = 0u; i < INPUTS; i += 1u) {
        if i < rule_base.inputs {
            m[i] = membership(rule_base.grids[i], x[i]);
        }
    }
    return m;
}

// The memberships of each learner's state (x_t, or x_{t+1} once the bodies moved), which a
// trial's lead computes and its rule lanes fire from (trials.wgsl); `valid` once they belong to
// a stepping trial.
struct StateMemberships {
    m: array<array<Membership, MAX_INPUTS>, LEARNERS>,
    valid: bool,
}

// Corner `corner` of the 2^n hypercube of a state with memberships `m`: it takes the upper MF
// of input i when bit n − 1 − i is set, as Rust's `fire` puts it at `corner`.
fn corner_index(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, corner: u32) -> u32 {
    let n = rule_base.inputs;
    var index = 0u;
    for (var i = 0u; i < INPUTS; i += 1u) {
        if i < n {
            let upper = ((corner >> (n - 1u - i)) & 1u) == 1u;
            let stride = rule_base.strides[i];
            index += m[i].lower * stride + select(0u, upper_offset(rule_base.grids[i], m[i].lower, stride), upper);
        }
    }
    return index;
}

// The rule index of corner `corner + 1` from corner `corner`'s (memberships `m`): the inputs
// whose bit flips move one MF up or down (by `upper_offset`: across a periodic input's seam,
// from MF mfs − 1 to MF 0 and back). A loop over the corners carries the index this way instead of
// recomputing it: a software adapter computes the address of every per-lane access once per
// SIMD lane, so an index computed from the n memberships there costs n multiplies per lane.
fn next_corner_index(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, index: u32, corner: u32) -> u32 {
    let n = rule_base.inputs;
    let flipped = corner ^ (corner + 1u);
    var next = index;
    for (var i = 0u; i < INPUTS; i += 1u) {
        if i < n {
            let bit = 1u << (n - 1u - i);
            if (flipped & bit) != 0u {
                let step = upper_offset(rule_base.grids[i], m[i].lower, rule_base.strides[i]);
                next = select(next - step, next + step, ((corner + 1u) & bit) != 0u);
            }
        }
    }
    return next;
}

// The firing strength (eq. 5) of corner `corner`: the product `1·μ_{n−1}·…·μ_1·μ_0`, last
// input first, Rust's order.
fn corner_strength(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, corner: u32) -> f32 {
    let n = rule_base.inputs;
    var strength = 1.0;
    for (var k = 1u; k <= INPUTS; k += 1u) {
        let i = INPUTS - k;
        if i < n {
            let upper = ((corner >> (n - 1u - i)) & 1u) == 1u;
            strength *= select(1.0 - m[i].upper_degree, m[i].upper_degree, upper);
        }
    }
    return strength;
}

fn corner_rule(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, corner: u32) -> FiredRule {
    return FiredRule(corner_index(rule_base, m, corner), corner_strength(rule_base, m, corner));
}

fn fire_corner(rule_base: RuleBase, x: array<f32, MAX_INPUTS>, corner: u32) -> FiredRule {
    return corner_rule(rule_base, memberships(rule_base, x), corner);
}
