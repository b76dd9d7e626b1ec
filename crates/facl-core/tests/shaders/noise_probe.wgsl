// Test probe: draw i of the stream, for `tests/gpu_noise.rs`. Composed after shaders/noise.wgsl.

@group(0) @binding(0) var<storage, read> key: array<u32>;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;

const PROBE_WORDS: u32 = 11u;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= arrayLength(&out) / PROBE_WORDS {
        return;
    }
    let block = stream_block(vec2<u32>(key[0], key[1]), i, i % 3u, i / 7u, i * 13u);
    let at = i * PROBE_WORDS;
    out[at] = block.x;
    out[at + 1u] = block.y;
    out[at + 2u] = block.z;
    out[at + 3u] = block.w;
    out[at + 4u] = bitcast<u32>(unit_open_closed(block.x));
    out[at + 5u] = bitcast<u32>(unit_closed_open(block.y));
    out[at + 6u] = bitcast<u32>(symmetric_unit(block.z));
    let z = gaussians(block);
    out[at + 7u] = bitcast<u32>(z.x);
    out[at + 8u] = bitcast<u32>(z.y);
    out[at + 9u] = bitcast<u32>(z.z);
    out[at + 10u] = bitcast<u32>(z.w);
}
