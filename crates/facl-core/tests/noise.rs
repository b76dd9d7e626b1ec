//! The exploration stream: pinned first values (the WGSL twin must give the same words) and the
//! Gaussian transform's moments.

use facl_core::noise::{GAUSSIANS_PER_BLOCK, exploration_block, gaussians, seed_key, stream_block};

#[test]
fn stream_first_values_are_pinned() {
    let key = seed_key(1);
    assert_eq!(
        stream_block(key, 0, 0, 0, 0),
        [0xe3e80670, 0xe50a0ebc, 0x95f222c0, 0xb615aa27]
    );
    assert_eq!(
        stream_block(key, 0, 0, 0, 1),
        [0x127bee41, 0x1e047488, 0x48842b20, 0x0a393496]
    );
    assert_eq!(
        stream_block(key, 3, 1, 7, 42),
        [0x235fc1aa, 0xd5221d47, 0xde79f005, 0x849a7a0f]
    );
    // The first of each block is version 1's only draw (the cosine branch of w0, w1).
    let first = gaussians(stream_block(key, 0, 0, 0, 0));
    let second = gaussians(stream_block(key, 0, 0, 0, 1));
    for (got, pinned) in [
        (
            first,
            [0.380_400_7, -0.296_277_8, -0.249_233_1, -1.003_837_3],
        ),
        (second, [1.698_130_6, 1.540_416_8, 1.538_571_6, 0.394_372]),
    ] {
        for (z, p) in got.into_iter().zip(pinned) {
            assert!((z - p).abs() < 1e-6, "{got:?} against {pinned:?}");
        }
    }
}

#[test]
fn one_block_serves_four_learners() {
    assert_eq!(GAUSSIANS_PER_BLOCK, 4);
    let blocks: Vec<u32> = (0..9).map(exploration_block).collect();
    assert_eq!(blocks, [0, 0, 0, 0, 1, 1, 1, 1, 2]);
}

#[test]
fn gaussian_draws_have_unit_moments_and_are_uncorrelated() {
    let key = seed_key(7);
    let n = 200_000u32;
    let blocks: Vec<[f64; 4]> = (0..n / 4)
        .map(|s| gaussians(stream_block(key, 0, 0, s / 1000, s % 1000)).map(f64::from))
        .collect();
    let draws: Vec<f64> = blocks.iter().flatten().copied().collect();
    let mean = draws.iter().sum::<f64>() / n as f64;
    let var = draws.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
    let kurt = draws.iter().map(|z| (z - mean).powi(4)).sum::<f64>() / n as f64 / var.powi(2);
    // Standard errors: mean 1/√n ≈ 0.0022, variance √(2/n) ≈ 0.0032, kurtosis √(24/n) ≈ 0.011.
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!((var - 1.0).abs() < 0.015, "variance {var}");
    assert!((kurt - 3.0).abs() < 0.06, "kurtosis {kurt}");
    assert!(draws.iter().all(|z| z.is_finite()));
    // The two branches of a pair share its radius but not its sign or size; the pairs share
    // nothing. Correlations over n/4 blocks: standard error 1/√(n/4) ≈ 0.0045. Squares catch a
    // shared radius, which a plain correlation misses (cos·sin averages 0 for any radius).
    let correlation = |a: usize, b: usize, square: bool| {
        let f = |z: f64| if square { z * z - 1.0 } else { z };
        let cross: f64 = blocks.iter().map(|z| f(z[a]) * f(z[b])).sum::<f64>();
        let norm = |k: usize| blocks.iter().map(|z| f(z[k]).powi(2)).sum::<f64>().sqrt();
        cross / (norm(a) * norm(b))
    };
    for (a, b) in [(0, 1), (2, 3), (0, 2), (1, 3)] {
        let r = correlation(a, b, false);
        assert!(r.abs() < 0.02, "draws {a} and {b} correlate: {r}");
    }
    // z0² + z1² = −2 ln u1 ~ χ²(2) = Exp(1/2), so z0², z1² are independent χ²(1)s: Box–Muller's
    // branches are independent normals, not merely uncorrelated.
    for (a, b) in [(0, 1), (0, 2)] {
        let r = correlation(a, b, true);
        assert!(
            r.abs() < 0.02,
            "squares of draws {a} and {b} correlate: {r}"
        );
    }
}

#[test]
fn streams_of_different_cells_differ() {
    let key = seed_key(1);
    let a = stream_block(key, 0, 0, 0, 0);
    for other in [
        stream_block(key, 1, 0, 0, 0),
        stream_block(key, 0, 1, 0, 0),
        stream_block(key, 0, 0, 1, 0),
        stream_block(seed_key(2), 0, 0, 0, 0),
    ] {
        assert_ne!(a, other);
    }
}
