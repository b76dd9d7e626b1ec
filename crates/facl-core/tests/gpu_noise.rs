//! The WGSL random stream against the Rust one.

mod common;

use facl_core::noise;

const DRAWS: usize = 100_000;
/// Words the probe writes per draw (`PROBE_WORDS`): the block, three uniforms, four Gaussians.
const WORDS: usize = 11;

/// Integers and uniforms are bit for bit equal on 100,000 blocks, as WGSL requires of any GPU:
/// Philox is integer arithmetic, a uniform is an integer below 2^24 + 1 converted to f32
/// (exact) times `1.0 / 16777216.0`, a const-expression the compiler folds to 2^-24 (a
/// correctly rounded product by a power of two is exact), and
/// `symmetric_unit`'s `2u − 1` is an exact product and one correctly rounded subtraction, the
/// same whether or not it is contracted. Gaussians (all four of each block: both Box–Muller
/// branches of both word pairs) use the shared
/// polynomials of `math.rs` / `math.wgsl`, but Vulkan lets a driver fuse multiply-adds and round
/// division and square roots within 2.5 ulp, so they agree within a few ulp: 2e-6 absolute
/// (|z| < 6); lavapipe's largest difference is about 4.8e-7 (1.1e-5 with the platforms' own
/// log and cos).
#[test]
fn wgsl_stream_equals_rust_stream() {
    let Some(gpu) = common::gpu() else { return };
    let source = [
        include_str!("../shaders/math.wgsl"),
        include_str!("../shaders/noise.wgsl"),
        include_str!("shaders/noise_probe.wgsl"),
    ]
    .join("\n");
    let key = noise::seed_key(0x9ABC_DEF0_1234_5678);
    let out = common::run_probe(
        &gpu,
        &source,
        &[&key],
        &[&vec![0u32; WORDS * DRAWS]],
        DRAWS.div_ceil(64) as u32,
    );
    let out = &out[0];
    let mut worst_gaussian = 0f32;
    for i in 0..DRAWS {
        let n = i as u32;
        let block = noise::stream_block(key, n, n % 3, n / 7, n.wrapping_mul(13));
        let got = &out[WORDS * i..WORDS * (i + 1)];
        assert_eq!(got[..4], block, "block {i}");
        assert_eq!(
            f32::from_bits(got[4]),
            noise::unit_open_closed(block[0]),
            "unit_open_closed {i}"
        );
        assert_eq!(
            f32::from_bits(got[5]),
            noise::unit_closed_open(block[1]),
            "unit_closed_open {i}"
        );
        assert_eq!(
            f32::from_bits(got[6]),
            noise::symmetric_unit(block[2]),
            "symmetric_unit {i}"
        );
        for (k, z) in noise::gaussians(block).into_iter().enumerate() {
            worst_gaussian = worst_gaussian.max((f32::from_bits(got[7 + k]) - z).abs());
        }
    }
    eprintln!("largest gaussian difference: {worst_gaussian:e}");
    assert!(
        worst_gaussian < 2e-6,
        "gaussians differ by up to {worst_gaussian}"
    );
}
