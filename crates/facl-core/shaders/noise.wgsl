// Counter-based random stream: Philox4x32-10, the twin of `src/noise.rs` (same functions, same
// order). Every draw is a pure function of (key, counter), so the GPU kernel and the CPU engine
// see the same noise. WGSL has no 64-bit integers: the high half of a 32×32 product is built
// from 16-bit halves (`mul_hi`), exactly as in Rust. `seed_key` has no twin here: the host splits
// the 64-bit seed into the two key words. Composed after `shaders/math.wgsl` (`ln`, `sin_cos`,
// `TAU` for the Gaussian).

const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W0: u32 = 0x9E3779B9u;
const PHILOX_W1: u32 = 0xBB67AE85u;

// The `step` counter word of per-episode start jitter (never a real step).
const JITTER_STEP: u32 = 0xFFFFFFFFu;

const GAUSSIANS_PER_BLOCK: u32 = 4u;

fn exploration_block(learner: u32) -> u32 {
    return learner / GAUSSIANS_PER_BLOCK;
}

fn mul_hi(a: u32, b: u32) -> u32 {
    let a_lo = a & 0xFFFFu;
    let a_hi = a >> 16u;
    let b_lo = b & 0xFFFFu;
    let b_hi = b >> 16u;
    let lo_lo = a_lo * b_lo;
    let hi_lo = a_hi * b_lo;
    let lo_hi = a_lo * b_hi;
    let hi_hi = a_hi * b_hi;
    let cross = (lo_lo >> 16u) + (hi_lo & 0xFFFFu) + (lo_hi & 0xFFFFu);
    return hi_hi + (hi_lo >> 16u) + (lo_hi >> 16u) + (cross >> 16u);
}

fn philox_round(ctr: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    let hi0 = mul_hi(PHILOX_M0, ctr.x);
    let lo0 = PHILOX_M0 * ctr.x;
    let hi1 = mul_hi(PHILOX_M1, ctr.z);
    let lo1 = PHILOX_M1 * ctr.z;
    return vec4<u32>(hi1 ^ ctr.y ^ key.x, lo1, hi0 ^ ctr.w ^ key.y, lo0);
}

fn philox4x32_10(counter: vec4<u32>, seed_key: vec2<u32>) -> vec4<u32> {
    var ctr = counter;
    var key = seed_key;
    for (var round = 0u; round < 10u; round += 1u) {
        if round > 0u {
            key = vec2<u32>(key.x + PHILOX_W0, key.y + PHILOX_W1);
        }
        ctr = philox_round(ctr, key);
    }
    return ctr;
}

fn stream_block(key: vec2<u32>, trial: u32, body: u32, episode: u32, step: u32) -> vec4<u32> {
    return philox4x32_10(vec4<u32>(trial, body, episode, step), key);
}

fn unit_open_closed(word: u32) -> f32 {
    return f32((word >> 8u) + 1u) * (1.0 / 16777216.0);
}

fn unit_closed_open(word: u32) -> f32 {
    return f32(word >> 8u) * (1.0 / 16777216.0);
}

fn symmetric_unit(word: u32) -> f32 {
    return 2.0 * unit_closed_open(word) - 1.0;
}

fn box_muller(radius_word: u32, angle_word: u32) -> vec2<f32> {
    let u1 = unit_open_closed(radius_word);
    let u2 = unit_closed_open(angle_word);
    let radius = sqrt(-2.0 * ln(u1));
    let sin_and_cos = sin_cos(TAU * u2);
    return vec2<f32>(radius * sin_and_cos.y, radius * sin_and_cos.x);
}

fn gaussians(block: vec4<u32>) -> vec4<f32> {
    return vec4<f32>(box_muller(block.x, block.y), box_muller(block.z, block.w));
}
