// Kernel layout "one invocation per trial" (LANES_PER_TRIAL = 1): each invocation leads its
// trial and fires, sums and updates all 2^n rules of it in loops, in the CPU engine's order; no
// shared memory and no barriers (sharing a value with the trial's lanes is handing it to
// oneself). A SIMD CPU adapter (llvmpipe) runs neighbouring trials in its vector lanes, and a
// GPU gets its parallelism from many trials.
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

// A lane's fired rules of one learner's state: all 2^n of them, walked from the state's
// memberships at each use (2^n rules would not stay in registers).
struct LaneRules {
    m: array<Membership, MAX_INPUTS>,
}

fn fire_lane(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, corner: u32) -> LaneRules {
    return LaneRules(m);
}

// (u, V): the fired rules' consequents (from weight slot `rules_at`) summed, weighted by their
// strengths; every corner (this lane holds them all).
fn lane_sum(rule_base: RuleBase, fired: LaneRules, corner: u32, rules_at: u32) -> vec2<f32> {
    var sum = vec2<f32>(0.0);
    var index = corner_index(rule_base, fired.m, 0u);
    for (var k = 0u; k < FIRED_RULES; k += 1u) {
        if k >= fired_count(rule_base) {
            break;
        }
        sum += corner_strength(rule_base, fired.m, k) * consequents_load(rules_at + index);
        index = next_corner_index(rule_base, fired.m, index, k);
    }
    return sum;
}

// No subgroup holds a trial's sums.
fn lanes_in_order(lane: u32) -> bool {
    return true;
}

// The trial's own sums: this lane's.
fn sum_lanes(lane: u32, parts: array<vec2<f32>, LEARNERS>) -> array<vec2<f32>, LEARNERS> {
    return parts;
}

fn share_memberships(lane: u32, state: StateMemberships) -> StateMemberships {
    return state;
}

fn share_updates(lane: u32, updates: array<RuleUpdate, LEARNERS>) -> array<RuleUpdate, LEARNERS> {
    return updates;
}

// Updates every fired rule by `steps` (facl.wgsl `td_steps`).
fn update_fired_rules(corner: u32, rule_base: RuleBase, fired: LaneRules, steps: vec2<f32>, rules_at: u32) {
    var index = corner_index(rule_base, fired.m, 0u);
    for (var k = 0u; k < FIRED_RULES; k += 1u) {
        if k >= fired_count(rule_base) {
            break;
        }
        update_rule(FiredRule(index, corner_strength(rule_base, fired.m, k)), steps, rules_at);
        index = next_corner_index(rule_base, fired.m, index, k);
    }
}

// Nothing to wait for: no other invocation touches this trial's weights.
fn await_weight_updates() {}
