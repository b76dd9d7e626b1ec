//! Peak resident memory of whole `facl` commands on a large rule base (pursuit 1v3, 9 MiB of
//! weights per trial) with few trials, measured by `wait4` of the child: at most 1.25 × the
//! weights the command holds + 256 MiB, and never above the estimate of the memory check
//! (`train::MemoryNeed`), on both engines.
//!
//! Unix only: the measure is `wait4`'s and the limit `setrlimit`'s.
#![cfg(unix)]

#[path = "../crates/facl-core/tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use facl::config::Task;
use facl::engine::TrialJob;
use facl::train::{self, EngineMemory, MemoryNeed};

const MIB: u64 = 1 << 20;

/// Runs `facl args…` and returns its peak resident set in bytes; panics with its stderr if it
/// fails.
#[expect(
    clippy::zombie_processes,
    reason = "the child is reaped by wait4, which also reports its resource usage"
)]
fn peak_resident(args: &[&str]) -> u64 {
    let dir = tempfile::tempdir().unwrap();
    let stderr_path = dir.path().join("stderr");
    let child = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&stderr_path).unwrap())
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid, and wait4 writes only into `status` and `usage`.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as libc::pid_t, "wait4");
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "facl {args:?} failed ({status}): {stderr}"
    );
    // Linux reports ru_maxrss in KiB.
    usage.ru_maxrss as u64 * 1024
}

fn pursuit_1v3(trials: u32, episodes: u32) -> Task {
    let path = Path::new("configs/pursuit_1v3.toml");
    let mut spec = Task::load(path).unwrap().spec;
    (spec.run.trials, spec.run.episodes) = (trials, episodes);
    Task::from_spec(path, spec).unwrap()
}

/// Asserts the bound and the estimate for a command that held `held` bytes of weights.
fn check(what: &str, peak: u64, held: u64, estimate: u64) {
    let bound = held + held / 4 + 256 * MIB;
    eprintln!(
        "{what}: peak {} MiB, weights {} MiB, bound {} MiB, estimate {} MiB",
        peak / MIB,
        held / MIB,
        bound / MIB,
        estimate / MIB
    );
    assert!(peak <= bound, "{what}: peak {peak} > bound {bound}");
    assert!(
        peak <= estimate,
        "{what}: peak {peak} > the memory check's estimate {estimate}"
    );
}

fn run_args<'a>(out: &'a str, backend: &'a str) -> Vec<&'a str> {
    let args = "run configs/pursuit_1v3.toml --trials 48 --episodes 2 --out";
    let mut args: Vec<&str> = args.split(' ').collect();
    args.extend([out, "--backend", backend]);
    args
}

#[test]
fn a_cpu_run_holds_its_weights_about_once() {
    let task = pursuit_1v3(48, 2);
    let jobs = TrialJob::every_trial(&task);
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("run");
    let peak = peak_resident(&run_args(out.to_str().unwrap(), "cpu"));
    let estimate = MemoryNeed::of(&jobs, EngineMemory::cpu()).peak();
    check("run, CPU", peak, train::weight_bytes(&jobs), estimate);
}

#[test]
fn a_gpu_run_stages_its_weights_in_bounded_pieces() {
    let Some(gpu) = common::gpu() else {
        return;
    };
    let task = pursuit_1v3(48, 2);
    let jobs = TrialJob::every_trial(&task);
    let engine = EngineMemory::gpu(&gpu);
    drop(gpu);
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("run");
    let peak = peak_resident(&run_args(out.to_str().unwrap(), "gpu"));
    let estimate = MemoryNeed::of(&jobs, engine).peak();
    check("run, GPU", peak, train::weight_bytes(&jobs), estimate);
}

#[test]
fn an_experiment_holds_each_condition_once_and_maps_frt_per_trial() {
    let (trials, episodes) = (24, 2);
    let target = pursuit_1v3(trials, episodes);
    let source = {
        let path = Path::new("configs/pursuit_1v1.toml");
        let mut spec = Task::load(path).unwrap().spec;
        (spec.run.trials, spec.run.episodes) = (trials, episodes);
        Task::from_spec(path, spec).unwrap()
    };
    // Both conditions' target trials and the five controls the shipped experiment runs (no
    // learning for each condition, actor-only, critic-only, shuffled) train together, beside the
    // source's final weights.
    let jobs: Vec<TrialJob> = std::iter::repeat_n(TrialJob::every_trial(&target), 7)
        .flatten()
        .collect();
    let held = train::weight_bytes(&jobs) + train::weight_bytes(&TrialJob::every_trial(&source));
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("experiment");
    let (trials, episodes) = (trials.to_string(), episodes.to_string());
    let peak = peak_resident(&[
        "experiment",
        "configs/experiment_pursuit.toml",
        "--trials",
        &trials,
        "--episodes",
        &episodes,
        "--set",
        "metrics.window=1",
        "--set",
        "metrics.smoothing=1",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    let estimate = MemoryNeed::of(&jobs, EngineMemory::cpu()).peak()
        + train::weight_bytes(&TrialJob::every_trial(&source));
    check("experiment, CPU", peak, held, estimate);
}

/// Runs `facl args…` (with `limit` bytes of address space, `ulimit -v`, when given) and returns
/// its exit status and stderr.
fn refused(args: &[&str], address_space: Option<u64>) -> (Option<i32>, String) {
    use std::os::unix::process::CommandExt;
    let mut command = Command::new(env!("CARGO_BIN_EXE_facl"));
    command.args(args).stdout(Stdio::null());
    if let Some(bytes) = address_space {
        let limit = libc::rlimit {
            rlim_cur: bytes,
            rlim_max: bytes,
        };
        // SAFETY: setrlimit is async-signal-safe and touches nothing of the parent's.
        unsafe {
            command.pre_exec(move || {
                if libc::setrlimit(libc::RLIMIT_AS, &limit) == 0 {
                    Ok(())
                } else {
                    Err(std::io::Error::last_os_error())
                }
            });
        }
    }
    let output = command.output().unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Asserts a refusal: exit status 2 and one line on stderr naming `key`.
fn assert_refused((code, stderr): (Option<i32>, String), key: &str) -> String {
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(&format!(": {key}: ")), "{stderr}");
    stderr
}

#[test]
fn trials_beyond_memory_are_refused_from_the_count_for_run_and_plan() {
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("run");
    let run = [
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "4294967295",
        "--out",
        out.to_str().unwrap(),
    ];
    let stderr = assert_refused(refused(&run, None), "run.trials");
    assert!(stderr.contains("run.trials can be at most"), "{stderr}");
    assert!(!out.exists(), "refused before the directory is made");
    let plan = [
        "plan",
        "configs/pursuit_1v1.toml",
        "--trials",
        "4294967295",
        "--profile",
        "h100",
    ];
    assert_refused(refused(&plan, None), "run.trials");
}

#[test]
fn trials_beyond_memory_in_a_task_file_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("configs/pursuit_1v1.toml").unwrap();
    let mut table: toml::Table = text.parse().unwrap();
    table["run"]["trials"] = toml::Value::Integer(1_000_000_000);
    let file = dir.path().join("big.toml");
    std::fs::write(&file, toml::to_string(&table).unwrap()).unwrap();
    let out = dir.path().join("run");
    let args = [
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    assert_refused(refused(&args, None), "run.trials");
}

#[test]
fn a_run_beyond_ulimit_v_is_refused_up_front_naming_the_limit() {
    // 200 trials of pursuit 1v3 hold 1.8 GiB of weights; in 1 GiB of address space the run
    // is refused before training, and the refusal itself must fit there (an allocation that
    // grows with the trials would abort the process instead).
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("run");
    let args = [
        "run",
        "configs/pursuit_1v3.toml",
        "--trials",
        "200",
        "--episodes",
        "2",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    let stderr = assert_refused(refused(&args, Some(1 << 30)), "run.trials");
    assert!(stderr.contains("ulimit -v (RLIMIT_AS)"), "{stderr}");
    assert!(!out.exists(), "refused before the directory is made");
}

#[test]
fn resamples_beyond_the_bound_are_refused_at_validation() {
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("experiment");
    let args = [
        "experiment",
        "configs/experiment_pursuit.toml",
        "--set",
        "metrics.resamples=4000000000000",
        "--out",
        out.to_str().unwrap(),
    ];
    let stderr = assert_refused(refused(&args, None), "metrics.resamples");
    assert!(stderr.contains("at most 1,000,000"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn an_experiment_and_a_sweep_of_too_many_trials_are_refused_from_the_count() {
    let dir = tempfile::tempdir().unwrap();
    for (command, config, key) in [
        (
            "experiment",
            "configs/experiment_pursuit.toml",
            "run.trials",
        ),
        ("sweep", "configs/sweep_transfer.toml", "sweep.trials"),
    ] {
        let out = dir.path().join(command);
        let args = [
            command,
            config,
            "--trials",
            "4294967295",
            "--out",
            out.to_str().unwrap(),
        ];
        let stderr = assert_refused(refused(&args, None), key);
        assert!(
            stderr.contains(&format!("{key} can be at most")),
            "{stderr}"
        );
        assert!(
            !out.exists(),
            "{command}: refused before the directory is made"
        );
    }
}

/// Too many trials are blamed on the trials, not on the episodes the user did not change, and an
/// experiment's refusal says its trials are per condition (the `--trials` typed, not 4× it).
#[test]
fn a_refusal_for_trials_names_the_trials_and_an_experiments_conditions() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = [
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "10000000",
        "--out",
        out.to_str().unwrap(),
    ];
    // 2 GiB of address space: 10^7 trials' 37 GiB of weights fit in no memory the test runs on.
    let stderr = assert_refused(refused(&run, Some(2 << 30)), "run.trials");
    assert!(
        stderr.contains("10,000,000 trials of 1,000 episodes need"),
        "{stderr}"
    );
    assert!(stderr.contains("; run.trials can be at most"), "{stderr}");
    let experiment = [
        "experiment",
        "configs/experiment_pursuit.toml",
        "--trials",
        "5000",
        "--out",
        out.to_str().unwrap(),
    ];
    let stderr = assert_refused(refused(&experiment, Some(2 << 30)), "run.trials");
    assert!(
        stderr.contains(
            "5,000 trials in each of 7 conditions (35,000 trials) of 1,000 episodes need"
        ),
        "{stderr}"
    );
}
