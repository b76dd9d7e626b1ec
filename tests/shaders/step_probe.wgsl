// Test probe: one FACL step of one controller from a given state and weights, with the kernel's
// functions, for `tests/gpu_step.rs`. Composed after a header (WORKGROUP_SIZE = LANES_PER_TRIAL
// = 2^n), shaders/fuzzy.wgsl and shaders/facl.wgsl.
//
// input: n, then per input (mfs, stride, lo, hi), then x_t[8], x_{t+1}[8], reward, gamma,
// alpha, beta, noise (floats as bits). weights: actor[rules] then critic[rules], updated in
// place. out: per lane (fired index, strength), then u, V, V(x_{t+1}), δ.

@group(0) @binding(0) var<storage, read> input: array<u32>;
@group(0) @binding(1) var<storage, read_write> weights: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;

fn input_f32(i: u32) -> f32 {
    return bitcast<f32>(input[i]);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lane: u32) {
    var rule_base: RuleBase;
    rule_base.inputs = input[0];
    var x: array<f32, MAX_INPUTS>;
    var x_next: array<f32, MAX_INPUTS>;
    for (var i = 0u; i < MAX_INPUTS; i += 1u) {
        let at = 1u + 4u * i;
        rule_base.grids[i] = InputGrid(input[at], input_f32(at + 2u), input_f32(at + 3u));
        rule_base.strides[i] = input[at + 1u];
        x[i] = input_f32(1u + 4u * MAX_INPUTS + i);
        x_next[i] = input_f32(1u + 5u * MAX_INPUTS + i);
    }
    let scalars = 1u + 6u * MAX_INPUTS;
    let rules = arrayLength(&weights) / 2u;

    let fired = fire(rule_base, x, lane);
    let before = vec2<f32>(weights[fired.index], weights[rules + fired.index]);
    let output = evaluate(lane, fired.strength * before);
    let fired_next = fire(rule_base, x_next, lane);
    let next_value = evaluate(lane, vec2<f32>(0.0, fired_next.strength * weights[rules + fired_next.index])).y;
    let delta = td_error(input_f32(scalars), input_f32(scalars + 1u), next_value, output.y);
    let rates = Rates(input_f32(scalars + 2u), input_f32(scalars + 3u), 0.0);
    // Every lane has read what it needs (the barriers of `evaluate`) before any lane writes.
    let updated = update(fired, rates, delta, input_f32(scalars + 4u), before);
    weights[fired.index] = updated.x;
    weights[rules + fired.index] = updated.y;

    out[2u * lane] = fired.index;
    out[2u * lane + 1u] = bitcast<u32>(fired.strength);
    if lane == 0u {
        let at = 2u * WORKGROUP_SIZE;
        out[at] = bitcast<u32>(output.x);
        out[at + 1u] = bitcast<u32>(output.y);
        out[at + 2u] = bitcast<u32>(next_value);
        out[at + 3u] = bitcast<u32>(delta);
    }
}
