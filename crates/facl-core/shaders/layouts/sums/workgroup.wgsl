// How the rule-lanes layout sums over a trial's segment without subgroup operations: a tree in
// workgroup memory, one barrier per level (log2 LANES_PER_TRIAL + 1 in all).

// Every lane is in order: no subgroup holds the sums.
fn lanes_in_order(lane: u32) -> bool {
    return true;
}

var<workgroup> reduction: array<array<vec2<f32>, LEARNERS>, WORKGROUP_SIZE>;

// Σ over the lanes of each trial's segment of their `parts` (every learner's (u, V) at once),
// returned to the trial's lead (other lanes get a lead's sums, unused). Every lane of the
// workgroup calls it.
fn sum_lanes(lane: u32, parts: array<vec2<f32>, LEARNERS>) -> array<vec2<f32>, LEARNERS> {
    let corner = lane % LANES_PER_TRIAL;
    reduction[lane] = parts;
    workgroupBarrier();
    for (var stride = LANES_PER_TRIAL / 2u; stride > 0u; stride /= 2u) {
        if corner < stride {
            for (var l = 0u; l < LEARNERS; l += 1u) {
                reduction[lane][l] += reduction[lane + stride][l];
            }
        }
        workgroupBarrier();
    }
    // The next write to `reduction` comes after a share's barrier.
    return reduction[min(lane, TRIALS_PER_GROUP - 1u) * LANES_PER_TRIAL];
}
