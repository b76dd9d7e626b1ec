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

/// The busy and resident fractions count what runs at once. On an H100 (Vulkan) the five
/// batches of 1,024 trials of 1v3 are dispatched round by round, a round's dispatches side by
/// side: 1,024 workgroups, 48% of the resident threads. On an M2 Max, whose Metal compute
/// encoder runs dispatches one after another, only the largest batch (228 trials) runs at a
/// time: 228 workgroups of 64 lanes, 228 × 64 of 38,912 resident threads.
#[test]
fn the_fractions_count_the_batches_that_run_at_once() {
    let h100 = group("configs/pursuit_1v3.toml", 1_024);
    assert_eq!(
        (h100["batches"].clone(), h100["workgroups"].clone()),
        (5.into(), 1_024.into())
    );
    assert_eq!(
        number(&h100, "resident_fraction"),
        1_024.0 * 128.0 / 270_336.0
    );
    let report = plan(&[
        "configs/pursuit_1v3.toml",
        "--trials",
        "1024",
        "--profile",
        "apple-m2-max",
    ]);
    let m2 = &report["groups"][0];
    assert_eq!(
        (
            m2["batches"].clone(),
            m2["lanes_per_trial"].clone(),
            m2["workgroups"].clone()
        ),
        (5.into(), 64.into(), 228.into()),
        "{m2}"
    );
    assert_eq!(number(m2, "resident_fraction"), 228.0 * 64.0 / 38_912.0);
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
        stderr.contains("unknown device `h200x`; known: h100-pcie, h100, a100"),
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

/// The cost model's fields are in the JSON, and its bounds follow from the profile's figures:
/// the issue bound is the H100's 132 SMs × 1.98 GHz × 128 instructions per clock times the busy
/// fraction over the counted instructions (and spilled words at one instruction each); the
/// predicted rate is below every bound and the bound it names is the lowest.
#[test]
fn the_cost_model_prices_the_counted_kernel_on_the_profile() {
    let report = plan(&[
        "configs/pursuit_1v1.toml",
        "--trials",
        "65536",
        "--profile",
        "h100",
    ]);
    assert_eq!(report["calibrated"], false);
    let rates = &report["rates"];
    let h100_rate = 132.0 * 1.98e9 * 128.0;
    assert!((number(rates, "instructions_per_s") / h100_rate - 1.0).abs() < 1e-12);
    let g = &report["groups"][0];
    let cost = &g["cost"];
    for key in [
        "instructions_per_agent_step",
        "local_words_per_agent_step",
        "cache_bytes_per_agent_step",
        "issue_bound",
        "l2_bound",
        "drain_bound",
        "working_set_bytes",
        "drain_bytes",
        "predicted_agent_steps_per_s",
    ] {
        assert!(number(cost, key) > 0.0, "{key} in {cost}");
    }
    let instructions = number(cost, "instructions_per_agent_step");
    // Today's kernel runs thousands of instructions per agent-step (eight lanes repeating the
    // step); a count of a few, or of millions, would be a counting error.
    assert!((1e3..1e6).contains(&instructions), "{cost}");
    let busy = number(g, "resident_fraction");
    let spilled = number(cost, "local_words_per_agent_step");
    let issue = h100_rate * busy / (instructions + spilled);
    assert!(
        (number(cost, "issue_bound") / issue - 1.0).abs() < 1e-9,
        "{cost}"
    );
    let mut bounds = vec![
        ("issue", number(cost, "issue_bound")),
        ("l2", number(cost, "l2_bound")),
        ("drain", number(cost, "drain_bound")),
    ];
    // 65,536 trials' weights (3.8 KiB each) exceed the 50 MiB L2: the memory bound applies.
    assert!(
        number(cost, "working_set_bytes") > f64::from(50u32 << 20),
        "{cost}"
    );
    bounds.push(("memory", number(cost, "memory_bound")));
    let lowest = bounds.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert_eq!(cost["binds"], lowest.0, "{cost}");
    let predicted = number(cost, "predicted_agent_steps_per_s");
    assert!(predicted <= lowest.1, "{cost}");
    // Ten trials fit the L2: no memory bound.
    let small = group("configs/pursuit_1v1.toml", 10);
    assert!(small["cost"]["memory_bound"].is_null(), "{small}");
}

/// The cost model's working set holds the weights a dispatch can touch: each trial's fired rules
/// (two words a rule) at every step, at most its whole table, with its parameters and state.
/// Ten 1v3 trials hold 9 MiB of weights each but fire at most 128 rules a step, so they fit
/// the L2; 65,536 1v1 trials fire more rules a dispatch than their 490 and count them all.
#[test]
fn the_working_set_is_the_rules_a_dispatch_fires() {
    let (per_trial_extra, rule_bytes) = (4096.0, 8.0);
    let few = group("configs/pursuit_1v3.toml", 10);
    let fired = 10.0 * 128.0 * rule_bytes * number(&few, "steps_per_dispatch");
    let working_set = number(&few["cost"], "working_set_bytes");
    assert!(
        fired <= working_set && working_set < fired + 10.0 * per_trial_extra,
        "{few}"
    );
    assert!(fired < 0.1 * 10.0 * 9.0 * f64::from(1u32 << 20), "{few}");
    assert!(few["cost"]["memory_bound"].is_null(), "{few}");
    let many = group("configs/pursuit_1v1.toml", 65_536);
    let tables = 65_536.0 * 490.0 * rule_bytes;
    let working_set = number(&many["cost"], "working_set_bytes");
    assert!(
        tables <= working_set && working_set < tables + 65_536.0 * per_trial_extra,
        "{many}"
    );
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
