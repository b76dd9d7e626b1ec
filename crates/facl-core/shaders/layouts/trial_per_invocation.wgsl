// Kernel layout "one invocation per trial" (LANES_PER_TRIAL = 1): each invocation fires, sums
// and updates all 2^n rules of its trial in loops, in the CPU engine's order; no shared memory
// and no barriers. A SIMD CPU adapter (llvmpipe) runs neighbouring trials in its vector lanes,
// and a GPU gets its parallelism from many trials.
//
// The fired rules are not kept in an array (a software adapter turns a dynamically indexed
// array of 2^n entries into a chain of 2^n selects per access); each loop walks the corners in
// order, carrying the rule index from one to the next (fuzzy.wgsl `next_corner_index`) and
// computing the strength of each. The loops run to the header's constant FIRED_RULES (the most
// rules a controller of the kernel fires) so that the compiler can unroll them.

// No barriers: an invocation whose trial stopped leaves the step loops.
fn leaves_early(stopped: bool) -> bool {
    return stopped;
}

// The memberships of each learner's state x_t, whose rules `update_fired_rules` updates.
var<private> held: array<array<Membership, MAX_INPUTS>, LEARNERS>;

// (u, V): the fired rules' consequents (from weight slot `rules_at`) summed, weighted by their
// strengths at memberships `m`.
fn fired_sum(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, rules_at: u32) -> vec2<f32> {
    var sum = vec2<f32>(0.0);
    var index = corner_index(rule_base, m, 0u);
    for (var k = 0u; k < FIRED_RULES; k += 1u) {
        if k >= fired_count(rule_base) {
            break;
        }
        sum += corner_strength(rule_base, m, k) * consequents_load(rules_at + index);
        index = next_corner_index(rule_base, m, index, k);
    }
    return sum;
}

// Fires learner `l`'s rules (from weight slot `rules_at`) at `x` and returns (u, V) with the
// current weights.
fn fire_and_evaluate(lane: u32, corner: u32, l: u32, rule_base: RuleBase, x: array<f32, MAX_INPUTS>, rules_at: u32, live: bool) -> vec2<f32> {
    if !live {
        return vec2<f32>(0.0);
    }
    held[l] = memberships(rule_base, x);
    return fired_sum(rule_base, held[l], rules_at);
}

// V at `x` with the rules at slot `rules_at` (0 unless `wanted`).
fn next_value(lane: u32, corner: u32, rule_base: RuleBase, x: array<f32, MAX_INPUTS>, rules_at: u32, wanted: bool) -> f32 {
    if !wanted {
        return 0.0;
    }
    return fired_sum(rule_base, memberships(rule_base, x), rules_at).y;
}

// Updates every rule of learner `l` that `fire_and_evaluate` fired.
fn update_fired_rules(corner: u32, l: u32, rule_base: RuleBase, rates: Rates, delta: f32, noise: f32, rules_at: u32) {
    let steps = td_steps(rates, delta, noise);
    var index = corner_index(rule_base, held[l], 0u);
    for (var k = 0u; k < FIRED_RULES; k += 1u) {
        if k >= fired_count(rule_base) {
            break;
        }
        update_rule(FiredRule(index, corner_strength(rule_base, held[l], k)), steps, rules_at);
        index = next_corner_index(rule_base, held[l], index, k);
    }
}

// Nothing to wait for: no other invocation touches this trial's weights.
fn await_weight_updates() {}
