//! `facl plan`: how the GPU path spreads trials over a device, here on the H100 profile (public
//! figures: 132 SMs × 2,048 resident threads), whatever adapter this machine has.

use std::process::Command;

fn plan(args: &[&str]) -> serde_json::Value {
    let output = Command::new(env!("CARGO_BIN_EXE_facl"))
        .arg("plan")
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// The one shape group of a task's plan.
fn group(config: &str, trials: u32) -> serde_json::Value {
    let report = plan(&[config, "--trials", &trials.to_string(), "--profile", "h100"]);
    assert_eq!(report["resident_invocations"], 270_336);
    report["groups"][0].clone()
}

fn number(group: &serde_json::Value, key: &str) -> f64 {
    group[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in {group}"))
}

#[test]
fn many_trials_give_work_to_every_sm_of_an_h100() {
    // (config, trials, the least fraction of resident threads busy)
    for (config, trials, resident) in [
        ("configs/pursuit_1v1.toml", 65_536, 0.9),
        ("configs/territory_1v2.toml", 8_192, 0.45),
        ("configs/pursuit_1v3.toml", 1_024, 0.45),
    ] {
        let g = group(config, trials);
        assert_eq!(number(&g, "sm_busy_fraction"), 1.0, "{config}: {g}");
        assert!(number(&g, "resident_fraction") >= resident, "{config}: {g}");
        assert_eq!(g["submissions"], 1, "{config}: {g}");
        assert_eq!(g["split_weights"], false, "{config}: {g}");
    }
    // 1,024 trials of 1v3 (9.4 MB of weights each) hold more than four 2 GiB bindings: five
    // batches of one binding each, dispatched side by side, a lane per fired rule.
    let g = group("configs/pursuit_1v3.toml", 1_024);
    assert_eq!(g["lanes_per_trial"], 128, "{g}");
    assert_eq!(
        (g["batches"].clone(), g["weight_bindings"].clone()),
        (5.into(), 1.into()),
        "{g}"
    );
}

#[test]
fn ten_trials_of_pursuit_1v3_use_every_rule_lane() {
    let g = group("configs/pursuit_1v3.toml", 10);
    assert_eq!(g["lanes_per_trial"], 128, "{g}");
    assert_eq!(
        number(&g, "trials") * number(&g, "lanes_per_trial"),
        1_280.0
    );
    assert_eq!(g["submissions"], 1);
}

/// `--wgsl` writes the kernel the plan compiles, which naga accepts.
#[test]
fn the_planned_kernel_is_written_and_valid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kernel.wgsl");
    let report = plan(&[
        "configs/territory_1v2.toml",
        "--trials",
        "100",
        "--profile",
        "a100",
        "--wgsl",
        path.to_str().unwrap(),
    ]);
    let lanes = &report["groups"][0]["lanes_per_trial"];
    let source = std::fs::read_to_string(&path).unwrap();
    assert!(source.contains(&format!("const LANES_PER_TRIAL: u32 = {lanes}u;")));
    let module = naga::front::wgsl::parse_str(&source).unwrap();
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap();
}

#[test]
fn an_unknown_profile_is_refused_with_the_known_ones() {
    let output = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(["plan", "configs/pursuit_1v1.toml", "--profile", "h200x"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("unknown device `h200x`; known: h100, a100"),
        "{stderr}"
    );
}

/// A wave (the batches dispatched together) stays within 80% of the device's memory: 1,024
/// trials of 1v3 (9.4 MB each) on an 8 GiB card (the default profile) run in two waves of at
/// most 6.4 GiB, on a 24 GB L4 in one.
#[test]
fn batches_fit_the_device_memory() {
    let report = plan(&[
        "configs/pursuit_1v3.toml",
        "--trials",
        "1024",
        "--profile",
        "unknown-gpu",
    ]);
    let g = &report["groups"][0];
    assert!(
        number(g, "device_bytes") <= 0.8 * 8.0 * f64::from(1u32 << 30),
        "{g}"
    );
    assert_eq!(
        (g["batches"].clone(), g["submissions"].clone()),
        (5.into(), 2.into()),
        "{g}"
    );
    let small = plan(&[
        "configs/pursuit_1v3.toml",
        "--trials",
        "1024",
        "--profile",
        "l4",
    ]);
    let g = &small["groups"][0];
    assert!(
        number(g, "device_bytes") <= 0.8 * 24.0 * f64::from(1u32 << 30),
        "{g}"
    );
    assert_eq!(g["submissions"], 1, "{g}");
}

/// The cost model is the roofline of `engine::cost` (16 bytes and 12 flops per fired rule and
/// agent-step) times the busy fraction: pursuit 1v1 (8 fired rules) at 65,536 trials takes 4
/// lanes per trial (the planner's choice), 262,144 of an H100's 270,336 resident invocations,
/// bound by its 3.35 TB/s at that fraction of 3.35e12 / 128 agent-steps/s; 10 trials of 1v3
/// (128 fired rules, 1,280 lanes) get their fraction of 3.35e12 / 2,048.
#[test]
fn the_cost_model_is_the_roofline_times_the_busy_fraction() {
    let g = group("configs/pursuit_1v1.toml", 65_536);
    assert_eq!(g["bound"], "memory", "{g}");
    let predicted = number(&g, "predicted_agent_steps_per_s");
    assert_eq!(g["lanes_per_trial"], 4, "{g}");
    let expected = 3.35e12 / 128.0 * 262_144.0 / 270_336.0;
    assert!((predicted / expected - 1.0).abs() < 1e-9, "{g}");
    let g = group("configs/pursuit_1v3.toml", 10);
    let predicted = number(&g, "predicted_agent_steps_per_s");
    let expected = 3.35e12 / 2_048.0 * 1_280.0 / 270_336.0;
    assert!((predicted / expected - 1.0).abs() < 1e-9, "{g}");
}

/// `--lanes N` forces the lanes per trial; N must be a power of two from 1 to the fired rules
/// of the task's largest controller (8 for pursuit 1v1), else the plan exits 2 naming the flag
/// and the allowed values.
#[test]
fn lanes_are_forced_within_the_fired_rules() {
    for lanes in [1, 2, 8] {
        let report = plan(&[
            "configs/pursuit_1v1.toml",
            "--trials",
            "65536",
            "--profile",
            "h100",
            "--lanes",
            &lanes.to_string(),
        ]);
        assert_eq!(report["groups"][0]["lanes_per_trial"], lanes, "{report}");
    }
    for bad in ["0", "3", "16"] {
        let output = Command::new(env!("CARGO_BIN_EXE_facl"))
            .args(["plan", "configs/pursuit_1v1.toml", "--profile", "h100"])
            .args(["--lanes", bad])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(&format!(
                "--lanes: {bad} lanes per trial: allowed are powers of two from 1 to the 8 rules \
                 this task's largest controller fires (1, 2, 4, 8)"
            )),
            "{stderr}"
        );
    }
}
