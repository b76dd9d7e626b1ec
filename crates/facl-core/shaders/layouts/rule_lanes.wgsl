// Kernel layout "L lanes per trial" (LANES_PER_TRIAL = L, a power of two from 2 to FIRED_RULES).
// A workgroup holds TRIALS_PER_GROUP trials and two kinds of work:
// - a trial's shared work, once per step: lane j (j < TRIALS_PER_GROUP) leads the workgroup's
//   trial j: it observes, computes the memberships, draws the exploration noise, moves the
//   bodies, takes rewards and outcome, the TD error and the update steps, and keeps the trial's
//   state and records (trials.wgsl). The leads are the workgroup's first lanes, side by side,
//   so that a SIMD machine (a GPU's warp, lavapipe's 8-wide vectors) runs the shared work of
//   up to a vector's width of trials in one vector while the other vectors wait;
// - a trial's rule work: lane `corner` of trial j's segment of L lanes (lanes jL … jL + L − 1)
//   fires, sums and updates corners corner, corner + L, corner + 2L, … of each controller's
//   fired-rule hypercube (FIRED_RULES / L of them), firing each state once where it keeps
//   its fired rules (`fire_lane`).
// They meet in workgroup memory: the lead hands its segment the memberships of the state
// (`share_memberships`) and the update steps (`share_updates`); the segment sums u and V for its
// lead, every learner at once (`sum_lanes` of one of sums/*.wgsl: shuffles within a subgroup
// where the adapter has subgroup operations, else a tree in workgroup memory). With L = 2^n each lane
// holds one fired rule: few trials of a many-input task fill a large GPU; a smaller L (the
// planner's choice for more trials) spreads a trial over fewer lanes.
//
// Every lane of a workgroup runs every step: `sum_lanes`, the two shares and
// `await_weight_updates` hold barriers. A lane whose trial stopped never leaves the step loops
// early, whatever `stopped` says. The result is a constant, so the loops stay in uniform control
// flow by construction: WGSL's uniformity analysis (Tint enforces it) sees that the result does
// not depend on `stopped`, while a condition `stopped && false` still counts as non-uniform
// (`stopped` comes from storage), and Tint then rejects the barriers after it.
fn leaves_early(stopped: bool) -> bool {
    return false;
}

// The corners of each controller's fired-rule hypercube a lane holds: corner, corner + L, …
// (FIRED_RULES / L; one where the cost model counts a learner that fires fewer than L rules).
const LANE_CORNERS: u32 = (FIRED_RULES + LANES_PER_TRIAL - 1u) / LANES_PER_TRIAL;

// A lane fires each state once and keeps its fired rules (cpu.rs `FiredRules`, the lane's share)
// where it holds at most 8 corners: 16 words a learner and state, which stay in registers. With
// more (few lanes on many rules) the kept rules would go to memory (a SIMD adapter's scratch:
// pursuit 1v3 at 2 lanes, 64 corners, ran 9× slower), so the lane keeps the memberships and fires
// its corners at each use.
const KEEPS_FIRED_RULES: bool = LANE_CORNERS <= 8u;
const KEPT_CORNERS: u32 = select(1u, LANE_CORNERS, KEEPS_FIRED_RULES);

// This lane's share of one learner's state: its memberships, and its fired rules where it keeps
// them.
struct LaneRules {
    m: array<Membership, MAX_INPUTS>,
    rules: array<FiredRule, KEPT_CORNERS>,
}

fn fire_lane(rule_base: RuleBase, m: array<Membership, MAX_INPUTS>, corner: u32) -> LaneRules {
    var fired: LaneRules;
    fired.m = m;
    if KEEPS_FIRED_RULES {
        // To the constant KEPT_CORNERS, so that the compiler unrolls the loop and the rules stay
        // in registers; corners past the learner's own fired rules stay empty.
        for (var j = 0u; j < KEPT_CORNERS; j += 1u) {
            let k = corner + j * LANES_PER_TRIAL;
            if k < fired_count(rule_base) {
                fired.rules[j] = corner_rule(rule_base, m, k);
            }
        }
    }
    return fired;
}

// The lane's j-th fired rule, corner + jL: kept, or fired now.
fn lane_rule(rule_base: RuleBase, fired: LaneRules, corner: u32, j: u32) -> FiredRule {
    // Both arms return, so that the cost model's count, which folds the constant, sees one.
    if KEEPS_FIRED_RULES {
        return fired.rules[j];
    } else {
        return corner_rule(rule_base, fired.m, corner + j * LANES_PER_TRIAL);
    }
}

// This lane's part of (u, V): its fired rules' consequents (from weight slot `rules_at`) summed,
// weighted by their strengths.
fn lane_sum(rule_base: RuleBase, fired: LaneRules, corner: u32, rules_at: u32) -> vec2<f32> {
    var sum = vec2<f32>(0.0);
    for (var j = 0u; j < LANE_CORNERS; j += 1u) {
        if corner + j * LANES_PER_TRIAL >= fired_count(rule_base) {
            break;
        }
        let rule = lane_rule(rule_base, fired, corner, j);
        sum += rule.strength * consequents_load(rules_at + rule.index);
    }
    return sum;
}

// A state's memberships as workgroup memory holds them: to INPUTS, not MAX_INPUTS.
struct GroupMemberships {
    m: array<array<Membership, INPUTS>, LEARNERS>,
    valid: bool,
}

var<workgroup> shared_memberships: array<GroupMemberships, TRIALS_PER_GROUP>;
var<workgroup> shared_updates: array<array<RuleUpdate, LEARNERS>, TRIALS_PER_GROUP>;

// The memberships lead lane `lane` computed, for the lanes of its segment: each lane gets its
// own trial's. Every lane of the workgroup calls it.
fn share_memberships(lane: u32, state: StateMemberships) -> StateMemberships {
    if lane < TRIALS_PER_GROUP {
        for (var l = 0u; l < LEARNERS; l += 1u) {
            for (var i = 0u; i < INPUTS; i += 1u) {
                shared_memberships[lane].m[l][i] = state.m[l][i];
            }
        }
        shared_memberships[lane].valid = state.valid;
    }
    workgroupBarrier();
    let slot = lane / LANES_PER_TRIAL;
    var received: StateMemberships;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        for (var i = 0u; i < INPUTS; i += 1u) {
            received.m[l][i] = shared_memberships[slot].m[l][i];
        }
    }
    received.valid = shared_memberships[slot].valid;
    return received;
}

// The update steps lead lane `lane` computed, for the lanes of its segment, as
// `share_memberships`.
fn share_updates(lane: u32, updates: array<RuleUpdate, LEARNERS>) -> array<RuleUpdate, LEARNERS> {
    if lane < TRIALS_PER_GROUP {
        shared_updates[lane] = updates;
    }
    workgroupBarrier();
    return shared_updates[lane / LANES_PER_TRIAL];
}

// Updates this lane's fired rules by `steps` (facl.wgsl `td_steps`).
fn update_fired_rules(corner: u32, rule_base: RuleBase, fired: LaneRules, steps: vec2<f32>, rules_at: u32) {
    for (var j = 0u; j < LANE_CORNERS; j += 1u) {
        if corner + j * LANES_PER_TRIAL >= fired_count(rule_base) {
            break;
        }
        update_rule(lane_rule(rule_base, fired, corner, j), steps, rules_at);
    }
}

// The next step reads rules that other lanes of the trial have just written.
fn await_weight_updates() {
    storageBarrier();
}
