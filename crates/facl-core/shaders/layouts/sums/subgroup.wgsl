// How the rule-lanes layout sums over a trial's segment with subgroup operations (wgpu's
// SUBGROUP feature): the segment's lanes sum in clusters of SUBGROUP_CLUSTER lanes (the
// segment, or the adapter's smallest subgroup if that is smaller) by a butterfly of shuffles,
// with no barrier; the first lane of each cluster writes its cluster's sum, and after one
// barrier the trial's lead adds its segment's LANES_PER_TRIAL / SUBGROUP_CLUSTER of them.
//
// The butterfly takes a cluster's lanes to be consecutive invocations of one subgroup, in order
// (lane k at subgroup invocation k mod the subgroup's size), which every known adapter does for
// a one-dimensional workgroup but neither Vulkan nor WGSL promises: `lanes_in_order` checks it,
// and the host fails a dispatch in which it did not hold.

const CLUSTERS_PER_TRIAL: u32 = LANES_PER_TRIAL / SUBGROUP_CLUSTER;

// Whether every shuffle partner of lane `lane` in the butterfly is the lane it should be. Every
// lane of the workgroup calls it (shuffles run in uniform control flow).
fn lanes_in_order(lane: u32) -> bool {
    var in_order = true;
    for (var mask = 1u; mask < SUBGROUP_CLUSTER; mask *= 2u) {
        // Not inside `&&`, which would call it only where the left side holds.
        let partner = subgroupShuffleXor(lane, mask);
        in_order = in_order && partner == (lane ^ mask);
    }
    return in_order;
}

var<workgroup> cluster_sums: array<array<vec2<f32>, LEARNERS>, WORKGROUP_SIZE / SUBGROUP_CLUSTER>;

// Σ over the lanes of each trial's segment of their `parts` (every learner's (u, V) at once),
// returned to the trial's lead (other lanes get a lead's sums, unused). Every lane of the
// workgroup calls it.
fn sum_lanes(lane: u32, parts: array<vec2<f32>, LEARNERS>) -> array<vec2<f32>, LEARNERS> {
    var sums = parts;
    for (var mask = 1u; mask < SUBGROUP_CLUSTER; mask *= 2u) {
        for (var l = 0u; l < LEARNERS; l += 1u) {
            sums[l] += subgroupShuffleXor(sums[l], mask);
        }
    }
    if lane % SUBGROUP_CLUSTER == 0u {
        cluster_sums[lane / SUBGROUP_CLUSTER] = sums;
    }
    workgroupBarrier();
    // The next write to `cluster_sums` comes after a share's barrier.
    let first = min(lane, TRIALS_PER_GROUP - 1u) * CLUSTERS_PER_TRIAL;
    var total = cluster_sums[first];
    for (var k = 1u; k < CLUSTERS_PER_TRIAL; k += 1u) {
        for (var l = 0u; l < LEARNERS; l += 1u) {
            total[l] += cluster_sums[first + k][l];
        }
    }
    return total;
}
