// Zero-order TSK controller on a full grid of triangular MFs, the twin of `src/fuzzy.rs`.
// On the GPU the 2^n fired rules of one state are spread over the lanes of a workgroup: lane
// `corner` of a trial's segment computes one corner of the hypercube (`fire`), and `evaluate`
// sums the lanes' contributions with a shared-memory tree reduction.
// Needs from the composed header: WORKGROUP_SIZE and LANES_PER_TRIAL (a power of two).

const MAX_INPUTS: u32 = 8u;

struct InputGrid {
    mfs: u32,
    lo: f32,
    hi: f32,
}

struct RuleBase {
    inputs: u32,
    grids: array<InputGrid, MAX_INPUTS>,
    strides: array<u32, MAX_INPUTS>,
}

fn spacing(input: InputGrid) -> f32 {
    return (input.hi - input.lo) / f32(input.mfs - 1u);
}

// Lower MF index and the degree of the upper MF of one clamped input.
struct Membership {
    lower: u32,
    upper_degree: f32,
}

fn membership(input: InputGrid, x: f32) -> Membership {
    let t = (clamp(x, input.lo, input.hi) - input.lo) / spacing(input);
    let lower = min(u32(floor(t)), input.mfs - 2u);
    return Membership(lower, clamp(t - f32(lower), 0.0, 1.0));
}

// One fired rule: its index and firing strength (eq. 5).
struct FiredRule {
    index: u32,
    strength: f32,
}

// Corner `corner` of the 2^n hypercube of state `x`: it takes the upper MF of input i when bit
// n − 1 − i is set, as in Rust.
fn fire(rule_base: RuleBase, x: array<f32, MAX_INPUTS>, corner: u32) -> FiredRule {
    let n = rule_base.inputs;
    var index = 0u;
    var strength = 1.0;
    for (var i = 0u; i < n; i += 1u) {
        let m = membership(rule_base.grids[i], x[i]);
        let upper = ((corner >> (n - 1u - i)) & 1u) == 1u;
        index += (m.lower + select(0u, 1u, upper)) * rule_base.strides[i];
        strength *= select(1.0 - m.upper_degree, m.upper_degree, upper);
    }
    return FiredRule(index, strength);
}

var<workgroup> reduction: array<vec2<f32>, WORKGROUP_SIZE>;

// Σ Φ_l k_l over the lanes of this lane's trial segment, for the actor and the critic at once
// (eq. 3 in .x, eq. 9 in .y). Every lane of the workgroup must call it (it holds barriers);
// a lane without a fired rule passes `contribution = vec2(0)`. All lanes of the segment get
// the sum.
fn evaluate(lane: u32, contribution: vec2<f32>) -> vec2<f32> {
    let base = lane - lane % LANES_PER_TRIAL;
    let corner = lane - base;
    reduction[lane] = contribution;
    workgroupBarrier();
    for (var stride = LANES_PER_TRIAL / 2u; stride > 0u; stride /= 2u) {
        if corner < stride {
            reduction[lane] += reduction[lane + stride];
        }
        workgroupBarrier();
    }
    let sum = reduction[base];
    workgroupBarrier();
    return sum;
}
