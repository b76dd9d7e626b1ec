// Kernel layout "L lanes per trial" (LANES_PER_TRIAL = L, a power of two from 2 to FIRED_RULES):
// lane `corner` of a trial's segment of L lanes fires, sums and updates corners corner,
// corner + L, corner + 2L, … of each controller's fired-rule hypercube (FIRED_RULES / L of
// them), and u, V are summed over the segment in shared memory (fuzzy.wgsl `evaluate_lanes`).
// With L = 2^n each lane holds one fired rule: few trials of a many-input task fill a large GPU;
// a smaller L (the planner's choice for more trials) spreads a trial over fewer lanes. Every lane
// steps the same game state in its own registers. `fire_and_evaluate` and `next_value` hold barriers: every
// lane of the workgroup calls them.

// Every lane of a workgroup runs every step: `fire_and_evaluate`, `next_value` and `await_weight_updates` hold barriers.
// A lane whose trial stopped never leaves the step loops early, whatever `stopped` says. The
// result is a constant, so the loops stay in uniform control flow by construction: WGSL's
// uniformity analysis (Tint enforces it) sees that the result does not depend on `stopped`,
// while a condition `stopped && false` still counts as non-uniform (`stopped` comes from
// storage), and Tint then rejects the barriers after it.
fn leaves_early(stopped: bool) -> bool {
    return false;
}

// The memberships of each learner's state x_t, whose rules `update_fired_rules` updates.
var<private> held: array<array<Membership, MAX_INPUTS>, LEARNERS>;

// This lane's part of (u, V): its corners' consequents (from weight slot `rules_at`) summed,
// weighted by their strengths at memberships `m`.
fn lane_sum(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, corner: u32, rules_at: u32) -> vec2<f32> {
    var sum = vec2<f32>(0.0);
    for (var k = corner; k < FIRED_RULES; k += LANES_PER_TRIAL) {
        if k >= fired_count(rule_base) {
            break;
        }
        let rule = corner_rule(rule_base, m, k);
        sum += rule.strength * consequents_load(rules_at + rule.index);
    }
    return sum;
}

// Fires learner `l`'s rules (from weight slot `rules_at`) at `x` and returns (u, V) with the
// current weights.
fn fire_and_evaluate(lane: u32, corner: u32, l: u32, rule_base: RuleBase, x: array<f32, MAX_INPUTS>, rules_at: u32, live: bool) -> vec2<f32> {
    var contribution = vec2<f32>(0.0);
    if live {
        held[l] = memberships(rule_base, x);
        contribution = lane_sum(rule_base, held[l], corner, rules_at);
    }
    return evaluate_lanes(lane, contribution);
}

// V at `x` with the rules at slot `rules_at` (0 unless `wanted`).
fn next_value(lane: u32, corner: u32, rule_base: RuleBase, x: array<f32, MAX_INPUTS>, rules_at: u32, wanted: bool) -> f32 {
    var contribution = vec2<f32>(0.0);
    if wanted {
        contribution = vec2<f32>(0.0, lane_sum(rule_base, memberships(rule_base, x), corner, rules_at).y);
    }
    return evaluate_lanes(lane, contribution).y;
}

// Updates the rules of learner `l` that `fire_and_evaluate` fired on this lane.
fn update_fired_rules(corner: u32, l: u32, rule_base: RuleBase, rates: Rates, delta: f32, noise: f32, rules_at: u32) {
    let steps = td_steps(rates, delta, noise);
    for (var k = corner; k < FIRED_RULES; k += LANES_PER_TRIAL) {
        if k >= fired_count(rule_base) {
            break;
        }
        update_rule(corner_rule(rule_base, held[l], k), steps, rules_at);
    }
}

// The next step reads rules that other lanes of the trial have just written.
fn await_weight_updates() {
    storageBarrier();
}
