//! Counter-based random stream: Philox4x32-10 (Salmon et al., "Parallel random numbers: as easy as
//! 1, 2, 3", SC 2011), keyed by the run's seed and counted by (trial, body, episode, step).
//!
//! Why Philox: every draw is a pure function of its key and counter, so the CPU engine, the GPU
//! kernel and any number of threads produce the same noise without sharing state. It needs only
//! 32-bit multiplies, adds and xors; WGSL has no 64-bit integers, so `shaders/noise.wgsl` builds
//! the high half of a 32×32 product from 16-bit halves, where Rust uses one 64-bit multiply —
//! the same function, checked bit for bit by the GPU tests.
//!
//! Gaussian draws use the Box–Muller transform on both word pairs of a block, both branches:
//! for the pair (w0, w1), `u1 = ((w0 >> 8) + 1) / 2^24 ∈ (0, 1]`, `u2 = (w1 >> 8) / 2^24 ∈ [0, 1)`,
//! `z0 = sqrt(-2 ln u1) · cos(2π u2)`, `z1 = sqrt(-2 ln u1) · sin(2π u2)`; (w2, w3) give z2, z3
//! alike. One block per trial and step serves four learners' exploration (`exploration_block`).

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

/// The random stream's name and version, part of a checkpoint's identity: a run resumes only
/// into the stream it started with. Version 2: one block per trial and step, four Gaussians of
/// it, one per learner (version 1 drew one block per learner and used its first two words).
pub const STREAM: &str = "philox4x32-10 v2: one block per trial and step";

/// The exploration draws one block serves: two word pairs, both Box–Muller branches of each.
pub const GAUSSIANS_PER_BLOCK: usize = 4;

/// The block of learner `learner`'s exploration draw in a trial's step: learners 0–3 share block
/// 0, learners 4–7 block 1 (drawn only by a task with more than four learners), and so on.
#[inline]
pub fn exploration_block(learner: usize) -> u32 {
    (learner / GAUSSIANS_PER_BLOCK) as u32
}

/// The four random words of one (trial, body, episode, step) cell of a run's stream. The
/// exploration draws of a step take the cell (trial, `exploration_block`, episode, step); start
/// jitter the cell (trial, body, episode, `JITTER_STEP`).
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

/// Two independent standard normal draws from a pair of words (Box–Muller): the cosine branch,
/// then the sine branch.
#[inline]
pub fn box_muller(radius_word: u32, angle_word: u32) -> [f32; 2] {
    let u1 = unit_open_closed(radius_word);
    let u2 = unit_closed_open(angle_word);
    let radius = (-2.0 * math::ln(u1)).sqrt();
    let (sin, cos) = math::sin_cos(std::f32::consts::TAU * u2);
    [radius * cos, radius * sin]
}

/// Four independent standard normal draws from a block: `box_muller` of (w0, w1), then of
/// (w2, w3).
#[inline]
pub fn gaussians(block: [u32; 4]) -> [f32; GAUSSIANS_PER_BLOCK] {
    let [z0, z1] = box_muller(block[0], block[1]);
    let [z2, z3] = box_muller(block[2], block[3]);
    [z0, z1, z2, z3]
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
