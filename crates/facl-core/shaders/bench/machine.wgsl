// The GPU twin of `src/bench/machine.rs`: what an adapter can move and compute at most, which
// `facl bench`'s roofline divides by. `triad` is the CPU's `triad_gbs` (a = b + s·c, one
// element per invocation), `multiply_add` its `gflops` (16 independent chains per invocation,
// as four vec4s). Standalone: not composed with the kernel's files. The host prepends
// `const ITERATIONS: u32`, the multiply-adds per chain.

const SCALE: f32 = 0.5;
const WORKGROUP: u32 = 256u;

@group(0) @binding(0) var<storage, read_write> a: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read> b: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> c: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP)
fn triad(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x < arrayLength(&a) {
        a[id.x] = b[id.x] + SCALE * c[id.x];
    }
}

@compute @workgroup_size(WORKGROUP)
fn multiply_add(@builtin(global_invocation_id) id: vec3<u32>) {
    let start = f32(id.x) * 1e-9;
    var x0 = vec4<f32>(start, start + 1e-3, start + 2e-3, start + 3e-3);
    var x1 = x0 + 0.1;
    var x2 = x0 + 0.2;
    var x3 = x0 + 0.3;
    for (var i = 0u; i < ITERATIONS; i += 1u) {
        x0 = x0 * 0.999999 + 1e-7;
        x1 = x1 * 0.999999 + 1e-7;
        x2 = x2 * 0.999999 + 1e-7;
        x3 = x3 * 0.999999 + 1e-7;
    }
    // Written, so that the chains are not dead code.
    if id.x < arrayLength(&a) {
        a[id.x] = x0 + x1 + x2 + x3;
    }
}
