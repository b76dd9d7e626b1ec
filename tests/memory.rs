//! Peak resident memory of whole `facl` commands on a large rule base (pursuit 1v3, 9 MiB of
//! weights per trial) with few trials, measured by `wait4` of the child: at most 1.25 × the
//! weights the command holds + 256 MiB, and never above the estimate of the memory check
//! (`train::MemoryNeed`), on both engines.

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
    // Both conditions' target trials and their no-learning controls (`[controls] no_learning`
    // is on in the shipped experiment) train together, beside the source's final weights.
    let jobs: Vec<TrialJob> = [
        TrialJob::every_trial(&target),
        TrialJob::every_trial(&target),
        TrialJob::every_trial(&target),
        TrialJob::every_trial(&target),
    ]
    .concat();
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
