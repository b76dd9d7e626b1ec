//! `weights.safetensors` is readable by Python/NumPy (`safetensors.numpy.load_file`), with a
//! schema that lets a reshape to `[trials, mfs…]` address rules by MF indices.
//! Needs python3 with numpy and safetensors; `.ci/run` installs them, so in CI it never skips.

use std::process::Command;

fn python_has_safetensors() -> bool {
    // Quietly: a missing module's traceback is an answer here, not an error to print.
    Command::new("python3")
        .args(["-c", "import numpy, safetensors"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn numpy_reads_weights_with_their_schema() {
    if !python_has_safetensors() {
        assert!(
            std::env::var("CI").is_err(),
            "CI must have python3 with numpy and safetensors"
        );
        eprintln!("skipped: python3 with numpy and safetensors not found");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args([
            "run",
            "configs/territory_1v2.toml",
            "--trials",
            "2",
            "--episodes",
            "20",
        ])
        .args(["--out", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(run.status.success());
    let path = dir.path().join("weights.safetensors");
    let weights = facl::output::weights::WeightFile::load(&path).unwrap();
    for name in ["invader", "guard1", "guard2"] {
        let l = weights.learner_index(name).unwrap();
        let actor = &weights.per_trial[1][l].actor;
        let (rule, value) = actor
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .unwrap();
        assert!(*value != 0.0, "{name}: some rule learned");
        let mf = weights.schema.learners[name].rule_base().mf_indices(rule);
        let out = Command::new("python3")
            .arg("tests/python/read_weights.py")
            .arg(&path)
            .args([name.to_string(), "1".to_string()])
            .args(mf.iter().map(|m| m.to_string()))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(
            json["tensors"]["invader.actor"],
            serde_json::json!(["float32", [2, 24010]])
        );
        assert_eq!(
            json["tensors"]["guard2.critic"],
            serde_json::json!(["float32", [2, 490]])
        );
        assert_eq!(
            json["by_mf_indices"].as_f64().unwrap() as f32,
            *value,
            "{name}"
        );
        assert_eq!(
            json["by_strides"].as_f64().unwrap() as f32,
            *value,
            "{name}"
        );
    }
}
