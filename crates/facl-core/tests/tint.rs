//! Every composed kernel passes Dawn's Tint compiler (the WGSL front end of Chrome's WebGPU),
//! not only naga: Tint is stricter in places (f32 literals that round out of range, barriers
//! in control flow its uniformity analysis cannot prove uniform). The kernels are written to a
//! temporary directory and validated by `tests/tint/validate.mjs` on Dawn's null backend (no
//! GPU needed), from the npm package `webgpu` (`npm install` in `tests/tint`). Without node or
//! that package the test is skipped, except in CI (`CI=true`), where it fails. With
//! `FACL_TINT_DIR=DIR` the kernels are written to DIR and kept (Tint's line numbers refer to them).

mod common;

use std::path::Path;
use std::process::Command;

/// WGSL's directive for the subgroup functions, which Tint requires and naga 30 does not parse
/// yet (the engine's kernels go without it: wgpu's SUBGROUP feature enables the functions).
const SUBGROUPS_DIRECTIVE: &str = "enable subgroups;\n";
/// What the header of a kernel summing by subgroups declares.
const SUBGROUP_SUMS: &str = "const SUBGROUP_CLUSTER";

fn ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// Skips the test or, in CI, fails it, saying what is missing.
fn skip(why: &str) {
    if ci() {
        panic!("CI=true but Tint cannot run: {why}");
    }
    eprintln!("skipping: {why}");
}

#[test]
fn every_composed_kernel_passes_tint() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("tests/tint/validate.mjs");
    if Command::new("node").arg("--version").output().is_err() {
        skip("node is not on PATH");
        return;
    }
    if !root.join("tests/tint/node_modules/webgpu").is_dir() {
        skip("the npm package webgpu is not installed (cd tests/tint && npm install)");
        return;
    }

    let kernels = common::composed_kernels();
    // FACL_TINT_DIR keeps the kernels there (Tint's line numbers refer to those files).
    let temp = tempfile::tempdir().unwrap();
    let dir = std::env::var_os("FACL_TINT_DIR").map_or(temp.path().to_path_buf(), Into::into);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, source) in &kernels {
        let path = dir.join(name);
        assert!(!path.exists(), "two kernels named {name}");
        if source.contains(SUBGROUP_SUMS) {
            std::fs::write(path, format!("{SUBGROUPS_DIRECTIVE}{source}")).unwrap();
        } else {
            std::fs::write(path, source).unwrap();
        }
    }
    let output = Command::new("node")
        .arg(&script)
        .arg(&dir)
        .output()
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    if output.status.code() == Some(3) {
        skip(&format!("validate.mjs cannot load webgpu: {stderr}"));
        return;
    }
    let summary = stdout
        .lines()
        .find_map(|line| line.strip_prefix("tint: "))
        .unwrap_or_else(|| {
            panic!(
                "validate.mjs gave no summary ({}):\n{stdout}\n{stderr}",
                output.status
            )
        });
    let summary: serde_json::Value = serde_json::from_str(summary).unwrap();
    let (validated, failed) = (summary["validated"].as_u64(), summary["failed"].as_u64());
    // The failures with Tint's messages: each "FAIL name" line and its indented messages.
    let mut report = String::new();
    let mut in_failure = false;
    for line in stdout.lines() {
        if line.starts_with("FAIL ") {
            in_failure = true;
        } else if !line.starts_with("  ") {
            in_failure = false;
        }
        if in_failure {
            report.push_str(line);
            report.push('\n');
        }
    }
    assert_eq!(
        failed,
        Some(0),
        "Tint rejects {} of {} kernels:\n{report}",
        failed.unwrap_or(0),
        kernels.len()
    );
    assert_eq!(
        validated,
        Some(kernels.len() as u64),
        "Tint validated {validated:?} of {} kernels:\n{stdout}\n{stderr}",
        kernels.len()
    );
    assert!(
        output.status.success(),
        "{}:\n{stdout}\n{stderr}",
        output.status
    );
    eprintln!("Tint validated {} kernels", kernels.len());
}
