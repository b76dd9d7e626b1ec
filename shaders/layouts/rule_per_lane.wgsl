// Kernel layout "one lane per fired rule": lane `corner` of a trial's segment of
// LANES_PER_TRIAL = 2^n lanes holds corner `corner` of each controller's fired-rule hypercube,
// and u, V are summed over the segment in shared memory (fuzzy.wgsl `evaluate_lanes`). Every
// lane steps the same game state in its own registers. For a big GPU with few trials of a
// many-input task. `act` and `next_value` hold barriers: every lane of the workgroup calls them.

// Every lane of a workgroup runs every step: `act`, `next_value` and `end_step` hold barriers.
// A lane whose trial stopped never leaves the step loops early, whatever `stopped` says. The
// result is a constant, so the loops stay in uniform control flow by construction: WGSL's
// uniformity analysis (Tint enforces it) sees that the result does not depend on `stopped`,
// while a condition `stopped && false` still counts as non-uniform (`stopped` comes from
// storage), and Tint then rejects the barriers after it.
fn leaves_early(stopped: bool) -> bool {
    return false;
}

// The rule this lane holds of each learner's current state.
var<private> fired: array<FiredRule, LEARNERS>;

fn holds_rule(rule_base: RuleBase, corner: u32) -> bool {
    return corner < fired_count(rule_base);
}

// Fires learner `l`'s rules (from weight slot `rules_at`) at `x` and returns (u, V) with the
// current weights.
fn act(lane: u32, corner: u32, l: u32, rule_base: RuleBase, x: array<f32, MAX_INPUTS>, rules_at: u32, live: bool) -> vec2<f32> {
    var contribution = vec2<f32>(0.0);
    if live && holds_rule(rule_base, corner) {
        fired[l] = fire_corner(rule_base, x, corner);
        contribution = fired[l].strength * consequents_load(rules_at + fired[l].index);
    }
    return evaluate_lanes(lane, contribution);
}

// V at `x` with the rules at slot `rules_at` (0 unless `wanted`).
fn next_value(lane: u32, corner: u32, rule_base: RuleBase, x: array<f32, MAX_INPUTS>, rules_at: u32, wanted: bool) -> f32 {
    var contribution = vec2<f32>(0.0);
    if wanted && holds_rule(rule_base, corner) {
        let rule = fire_corner(rule_base, x, corner);
        contribution = vec2<f32>(0.0, rule.strength * consequents_load(rules_at + rule.index).y);
    }
    return evaluate_lanes(lane, contribution).y;
}

// Updates the rule of learner `l` that `act` fired on this lane.
fn learn(corner: u32, l: u32, rule_base: RuleBase, rates: Rates, delta: f32, noise: f32, rules_at: u32) {
    if holds_rule(rule_base, corner) {
        update_rule(fired[l], td_steps(rates, delta, noise), rules_at);
    }
}

// The next step reads rules that other lanes of the trial have just written.
fn end_step() {
    storageBarrier();
}
