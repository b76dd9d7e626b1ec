// `facl bench`'s instruction probes (`src/bench/machine.rs` `measure_gpu`), whose instructions
// `engine/gpu/count.rs` counts as it counts the kernel's; timed, they calibrate the cost model.
// `instructions` does the kernel's kind of work (a Philox block, its four Gaussians through the
// shared polynomials, a gathered storage read and a multiply-add per iteration): the adapter's
// instruction rate. `spilled` reads and writes a private array at indices no compiler can fold:
// what a word of such an array costs in instructions. Composed after math.wgsl and noise.wgsl;
// the host prepends `const ITERATIONS: u32`.

const WORKGROUP: u32 = 64u;
// Gathers stay within 64 KiB of the table, as a trial's fired rules stay in the cache.
const GATHER_MASK: u32 = 4095u;

@group(0) @binding(0) var<storage, read_write> table: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP)
fn instructions(@builtin(global_invocation_id) id: vec3<u32>) {
    var sum = vec4<f32>(0.0);
    for (var i = 0u; i < ITERATIONS; i += 1u) {
        let block = stream_block(vec2<u32>(1u, 2u), id.x, 0u, 0u, i);
        sum += gaussians(block) * table[block.z & GATHER_MASK];
    }
    // Written where it can never be (the table holds zeros), so that the loop is not dead code;
    // every component is read, so that no Gaussian is.
    if sum.x + sum.y + sum.z + sum.w == 1.0 {
        table[id.x & GATHER_MASK] = sum;
    }
}

// Words of `spilled`'s array: a power of two.
const SPILLED_WORDS: u32 = 16u;

@compute @workgroup_size(WORKGROUP)
fn spilled(@builtin(global_invocation_id) id: vec3<u32>) {
    var words: array<f32, SPILLED_WORDS>;
    var x = id.x;
    for (var i = 0u; i < ITERATIONS; i += 1u) {
        // A linear congruential step (Numerical Recipes' constants) picks eight indices, a
        // word read and written at each.
        x = x * 1664525u + 1013904223u;
        for (var k = 0u; k < 8u; k += 1u) {
            let at = (x >> (4u * k)) & (SPILLED_WORDS - 1u);
            words[at] = words[at] + 1.0;
        }
    }
    let sum = words[x & (SPILLED_WORDS - 1u)];
    if sum == 1.0 {
        table[id.x & GATHER_MASK] = vec4<f32>(sum);
    }
}
