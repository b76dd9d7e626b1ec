// Test probe: one FACL step of one controller from a given state and weights, with the kernel's
// functions and one kernel layout, for `tests/gpu_step.rs`: lane 0 leads the one trial, as in
// the kernel (trials.wgsl `act` and `learn`). Composed after a header (WORKGROUP_SIZE =
// LANES_PER_TRIAL, TRIALS_PER_GROUP = 1, INPUTS, LEARNERS = 1), shaders/fuzzy.wgsl,
// shaders/facl.wgsl and one of shaders/layouts/*.wgsl.
//
// input: n, then per input (mfs | periodic << 31, stride, lo, hi), then x_t[8], x_{t+1}[8], reward, gamma,
// alpha, beta, noise (floats as bits). weights: (actor, critic) of each rule, updated in place.
// out: u, V, V(x_{t+1}), δ.

@group(0) @binding(0) var<storage, read> input: array<u32>;
@group(0) @binding(1) var<storage, read_write> weights: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;

fn consequents_load(slot: u32) -> vec2<f32> {
    return weights[slot];
}

fn consequents_store(slot: u32, value: vec2<f32>) {
    weights[slot] = value;
}

fn input_f32(i: u32) -> f32 {
    return bitcast<f32>(input[i]);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lane: u32) {
    let corner = lane % LANES_PER_TRIAL;
    var rule_base: RuleBase;
    rule_base.inputs = input[0];
    var x: array<f32, MAX_INPUTS>;
    var x_next: array<f32, MAX_INPUTS>;
    for (var i = 0u; i < MAX_INPUTS; i += 1u) {
        let at = 1u + 4u * i;
        rule_base.grids[i] = InputGrid(input[at] & 0x7fffffffu, input_f32(at + 2u), input_f32(at + 3u), (input[at] >> 31u) == 1u);
        rule_base.strides[i] = input[at + 1u];
        x[i] = input_f32(1u + 4u * MAX_INPUTS + i);
        x_next[i] = input_f32(1u + 5u * MAX_INPUTS + i);
    }
    let scalars = 1u + 6u * MAX_INPUTS;

    var present: StateMemberships;
    present.m[0] = memberships(rule_base, x);
    present.valid = true;
    present = share_memberships(lane, present);
    let fired = fire_lane(rule_base, present.m[0], corner);
    var parts: array<vec2<f32>, LEARNERS>;
    parts[0] = lane_sum(rule_base, fired, corner, 0u);
    let output = sum_lanes(lane, parts)[0];
    var next_state: StateMemberships;
    next_state.m[0] = memberships(rule_base, x_next);
    next_state.valid = true;
    next_state = share_memberships(lane, next_state);
    parts[0] = vec2<f32>(0.0, lane_sum(rule_base, fire_lane(rule_base, next_state.m[0], corner), corner, 0u).y);
    let next = sum_lanes(lane, parts)[0].y;
    let delta = td_error(input_f32(scalars), input_f32(scalars + 1u), next, output.y);
    let rates = Rates(input_f32(scalars + 2u), input_f32(scalars + 3u), 0.0);
    var updates: array<RuleUpdate, LEARNERS>;
    updates[0] = RuleUpdate(td_steps(rates, delta, input_f32(scalars + 4u)), true);
    let mine = share_updates(lane, updates);
    update_fired_rules(corner, rule_base, fired, mine[0].steps, 0u);

    if lane == 0u {
        out[0] = bitcast<u32>(output.x);
        out[1] = bitcast<u32>(output.y);
        out[2] = bitcast<u32>(next);
        out[3] = bitcast<u32>(delta);
    }
}
