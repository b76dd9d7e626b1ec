//! Counter-based random stream: Philox4x32-10 (Salmon et al., "Parallel random numbers: as easy as
//! 1, 2, 3", SC 2011), keyed by the run's seed and counted by (trial, body, episode, step).
//!
//! Why Philox: every draw is a pure function of its key and counter, so the CPU engine, the GPU
//! kernel and any number of threads produce the same noise without sharing state. It needs only
//! 32-bit multiplies, adds and xors; WGSL has no 64-bit integers, so `shaders/noise.wgsl` builds
//! the high half of a 32×32 product from 16-bit halves, where Rust uses one 64-bit multiply —
//! the same function, checked bit for bit by the GPU tests.
//!
//! Gaussian draws use the Box–Muller transform on the first two words of a block:
//! `u1 = ((w0 >> 8) + 1) / 2^24 ∈ (0, 1]`, `u2 = (w1 >> 8) / 2^24 ∈ [0, 1)`,
//! `z = sqrt(-2 ln u1) · cos(2π u2)`.

use crate::math;

/// Philox round multipliers and Weyl key increments (Random123 defaults).
const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// The `step` counter word used for per-episode start jitter, so that it never collides with the
/// exploration draws of a real step.
pub const JITTER_STEP: u32 = u32::MAX;

/// High and low 32 bits of the 64-bit product `a·b`.
#[inline]
fn mul_hi_lo(a: u32, b: u32) -> (u32, u32) {
    let product = a as u64 * b as u64;
    ((product >> 32) as u32, product as u32)
}

/// One Philox4x32 round.
#[inline]
fn philox_round(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let (hi0, lo0) = mul_hi_lo(PHILOX_M0, ctr[0]);
    let (hi1, lo1) = mul_hi_lo(PHILOX_M1, ctr[2]);
    [hi1 ^ ctr[1] ^ key[0], lo1, hi0 ^ ctr[3] ^ key[1], lo0]
}

/// Philox4x32 with 10 rounds: four random words for one (key, counter).
#[inline]
pub fn philox4x32_10(mut ctr: [u32; 4], mut key: [u32; 2]) -> [u32; 4] {
    for round in 0..10 {
        if round > 0 {
            key = [
                key[0].wrapping_add(PHILOX_W0),
                key[1].wrapping_add(PHILOX_W1),
            ];
        }
        ctr = philox_round(ctr, key);
    }
    ctr
}

/// The key words of a run seed.
#[inline]
pub fn seed_key(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// A seed for another stream, drawn from `seed`'s own key with `purpose` as the counter (no two
/// purposes, and no purpose and the seed itself, share a stream).
pub fn derived_seed(seed: u64, purpose: [u32; 2]) -> u64 {
    let words = philox4x32_10([purpose[0], purpose[1], u32::MAX, u32::MAX], seed_key(seed));
    u64::from(words[0]) | u64::from(words[1]) << 32
}

/// The four random words of one (trial, body, episode, step) cell of a run's stream.
#[inline]
pub fn stream_block(key: [u32; 2], trial: u32, body: u32, episode: u32, step: u32) -> [u32; 4] {
    philox4x32_10([trial, body, episode, step], key)
}

/// Uniform in (0, 1]: the top 24 bits, shifted off zero so that `ln` is finite.
#[inline]
pub fn unit_open_closed(word: u32) -> f32 {
    ((word >> 8) + 1) as f32 * (1.0 / 16_777_216.0)
}

/// Uniform in [0, 1): the top 24 bits.
#[inline]
pub fn unit_closed_open(word: u32) -> f32 {
    (word >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Uniform in [-1, 1).
#[inline]
pub fn symmetric_unit(word: u32) -> f32 {
    2.0 * unit_closed_open(word) - 1.0
}

/// A standard normal draw from the first two words of a block (Box–Muller, cosine branch).
#[inline]
pub fn gaussian(block: [u32; 4]) -> f32 {
    let u1 = unit_open_closed(block[0]);
    let u2 = unit_closed_open(block[1]);
    (-2.0 * math::ln(u1)).sqrt() * math::sin_cos(std::f32::consts::TAU * u2).1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known-answer vectors of Philox4x32-10 from Random123's `kat_vectors`.
    #[test]
    fn philox_matches_random123_known_answers() {
        assert_eq!(
            philox4x32_10([0, 0, 0, 0], [0, 0]),
            [0x6627_e8d5, 0xe169_c58d, 0xbc57_ac4c, 0x9b00_dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f_276d, 0x41c8_3b0e, 0xa20b_c7c6, 0x6d54_51fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f_6a88, 0x85a3_08d3, 0x1319_8a2e, 0x0370_7344],
                [0xa409_3822, 0x299f_31d0]
            ),
            [0xd16c_fe09, 0x94fd_cceb, 0x5001_e420, 0x2412_6ea1]
        );
    }
}
