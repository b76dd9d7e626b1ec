// Test probe: math.wgsl at the inputs of `tests/gpu_math.rs`. Composed after shaders/math.wgsl.
// Input i is (x, y); the outputs are sin_cos(x), polar_angle(x, y), ln(|y|) and floor(x).

@group(0) @binding(0) var<storage, read> inputs: array<vec2<f32>>;
@group(0) @binding(1) var<storage, read_write> out: array<f32>;

const PROBE_WORDS: u32 = 5u;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= arrayLength(&inputs) {
        return;
    }
    let p = inputs[i];
    let at = i * PROBE_WORDS;
    let sc = sin_cos(p.x);
    out[at] = sc.x;
    out[at + 1u] = sc.y;
    out[at + 2u] = polar_angle(p.x, p.y);
    out[at + 3u] = ln(abs(p.y));
    out[at + 4u] = floor(p.x);
}
