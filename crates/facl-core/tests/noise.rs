//! The exploration stream: pinned first values (the WGSL twin must give the same words) and the
//! Gaussian transform's moments.

use facl_core::noise::{gaussian, seed_key, stream_block};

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
    assert!((gaussian(stream_block(key, 0, 0, 0, 0)) - 0.380_400_7).abs() < 1e-6);
    assert!((gaussian(stream_block(key, 0, 0, 0, 1)) - 1.698_130_6).abs() < 1e-6);
}

#[test]
fn gaussian_draws_have_unit_moments() {
    let key = seed_key(7);
    let n = 200_000u32;
    let draws: Vec<f64> = (0..n)
        .map(|s| gaussian(stream_block(key, 0, 0, s / 1000, s % 1000)) as f64)
        .collect();
    let mean = draws.iter().sum::<f64>() / n as f64;
    let var = draws.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
    let kurt = draws.iter().map(|z| (z - mean).powi(4)).sum::<f64>() / n as f64 / var.powi(2);
    // Standard errors: mean 1/√n ≈ 0.0022, variance √(2/n) ≈ 0.0032, kurtosis √(24/n) ≈ 0.011.
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!((var - 1.0).abs() < 0.015, "variance {var}");
    assert!((kurt - 3.0).abs() < 0.06, "kurtosis {kurt}");
    assert!(draws.iter().all(|z| z.is_finite()));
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
