//! `shaders/math.wgsl` against `src/math.rs`: the same polynomials on both engines.

mod common;

use facl_core::math;

/// 20,000 points covering the headings and noise angles (x in [−4π, 4π]) and every quadrant
/// (y of both signs, small and large). Vulkan lets a driver fuse multiply-adds and round a
/// division within 2.5 ulp, so the engines agree within a few ulp rather than bit for bit:
/// 5e-7 absolute (|values| ≤ π, |ln| < 7); lavapipe's largest difference is 1.2e-7 (1 ulp);
/// `floor` is exact.
#[test]
fn wgsl_math_equals_rust_math() {
    let Some(gpu) = common::gpu() else { return };
    let source = [
        include_str!("../shaders/math.wgsl"),
        include_str!("shaders/math_probe.wgsl"),
    ]
    .join("\n");
    let points: Vec<[f32; 2]> = (0..20_000)
        .map(|i| {
            let t = i as f32 / 20_000.0;
            let x = (t - 0.5) * 8.0 * std::f32::consts::PI;
            let y = (i as f32 * 0.618_034).fract() * 30.0 - 15.0 + 1e-3;
            [x, y]
        })
        .collect();
    let words: Vec<u32> = points.iter().flatten().map(|v| v.to_bits()).collect();
    let out = common::run_probe(
        &gpu,
        &source,
        &[&words],
        &[&vec![0u32; 5 * points.len()]],
        points.len().div_ceil(64) as u32,
    );
    let got: Vec<f32> = out[0].iter().map(|&w| f32::from_bits(w)).collect();
    let mut worst = 0f32;
    for (i, &[x, y]) in points.iter().enumerate() {
        let (sin, cos) = math::sin_cos(x);
        let expected = [
            sin,
            cos,
            math::polar_angle(x, y),
            math::ln(y.abs()),
            math::floor(x),
        ];
        let g = &got[5 * i..5 * i + 5];
        assert_eq!(g[4], expected[4], "floor({x})");
        for (k, (&a, &b)) in g.iter().zip(&expected).enumerate() {
            let difference = (a - b).abs();
            assert!(
                difference < 5e-7,
                "point {i} ({x}, {y}) output {k}: {a} vs {b}"
            );
            worst = worst.max(difference);
        }
    }
    eprintln!("largest difference: {worst:e}");
}

/// A test process without a desktop session (as `cargo test` on a server or in CI) enumerates
/// adapters without libwayland's "error: XDG_RUNTIME_DIR is invalid…" line, and lavapipe gets
/// the process's cores when `LP_NUM_THREADS` is unset: the library settles both, not `main`.
#[test]
fn enumerating_adapters_in_a_test_prints_no_error_and_lavapipe_gets_the_cores() {
    if std::env::var_os("FACL_ENUMERATE_CHILD").is_some() {
        let _ = facl_core::engine::gpu::list_adapters();
        let cores = std::thread::available_parallelism().unwrap().get();
        assert_eq!(std::env::var("LP_NUM_THREADS").unwrap(), cores.to_string());
        return;
    }
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "enumerating_adapters_in_a_test_prints_no_error_and_lavapipe_gets_the_cores",
            "--nocapture",
        ])
        .env("FACL_ENUMERATE_CHILD", "1")
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("LP_NUM_THREADS")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{stderr}");
    let alarms: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert!(alarms.is_empty(), "{alarms:?}");
}
