//! Interrupted work resumes to the files an uninterrupted run writes: `facl run` and `facl
//! experiment` killed (SIGKILL) at random moments, stopped by SIGTERM (and on the GPU path), a
//! `facl sweep` stopped by SIGTERM in the middle of a chunk, and resumed with `--resume`, which
//! also starts a run that has no directory yet and leaves a completed one as it is.
//!
//! Unix only: the interruptions are signals sent with `kill`.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};

const INTERRUPTED: i32 = facl::error::INTERRUPTED_EXIT;

fn facl(args: &[&str], out: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_facl"));
    command
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

/// Runs to the end; panics with its stderr unless it succeeds.
fn finish(args: &[&str], out: &Path) -> Output {
    let output = facl(args, out).output().unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// Starts the command, sends `signal` after `delay`, and returns how it exited. A signal that
/// can be caught is sent `delay` after the run directory appears (it is made once the signal is
/// caught, and training starts right after), so that `delay` places it within the training.
fn interrupt(args: &[&str], out: &Path, delay: Duration, signal: i32) -> Output {
    let mut started = Instant::now();
    let child = facl(args, out).spawn().unwrap();
    if signal != libc::SIGKILL {
        while !out.join("status.json").exists() && started.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(5));
        }
        started = Instant::now();
    }
    std::thread::sleep(delay.saturating_sub(started.elapsed()));
    // SAFETY: kill() only sends a signal to the child, which has not been waited for yet.
    unsafe { libc::kill(child.id() as i32, signal) };
    child.wait_with_output().unwrap()
}

/// A run long enough that no machine finishes it while a test waits, saving every 200 episodes.
const LONG_RUN: [&str; 10] = [
    "run",
    "configs/pursuit_1v1.toml",
    "--backend",
    "cpu",
    "--trials",
    "8",
    "--episodes",
    "1000000",
    "--checkpoint-every",
    "200ep",
];

/// Starts `args` and stops it with SIGTERM once its record says it has saved work: the moment
/// depends on the work done, not on this machine's speed.
fn stop_after_first_save(args: &[&str], out: &Path) -> Output {
    let child = facl(args, out).spawn().unwrap();
    let started = Instant::now();
    let saved = || {
        facl::output::Record::load(out)
            .is_ok_and(|record| record.saved_episodes.values().any(|&n| n > 0))
    };
    while !saved() && started.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kill() only sends a signal to the child, which has not been waited for yet.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    child.wait_with_output().unwrap()
}

/// The training time a finished run's `run.json` reports (without its setup and file writing).
fn training_time(dir: &Path) -> Duration {
    let text = std::fs::read_to_string(dir.join("run.json")).unwrap();
    let info: serde_json::Value = serde_json::from_str(&text).unwrap();
    Duration::from_secs_f64(info["wall_seconds"].as_f64().unwrap())
}

/// The files below `dir`, relative to it, sorted; `skip` names files that record timings.
fn files(dir: &Path, skip: &[&str]) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, skip: &[&str], out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, skip, out);
            } else if !skip.iter().any(|s| path.ends_with(s)) {
                out.push(path.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, skip, &mut out);
    out.sort();
    out
}

/// `got` holds exactly the files of `expected`, byte for byte (but the timings).
fn assert_same_files(expected: &Path, got: &Path, context: &str) {
    let skip = ["run.json", "report.md", "status.json"];
    let names = files(expected, &skip);
    assert_eq!(names, files(got, &skip), "{context}: other files");
    for name in &names {
        let same =
            std::fs::read(expected.join(name)).unwrap() == std::fs::read(got.join(name)).unwrap();
        assert!(same, "{context}: {} differs", name.display());
    }
    let status = facl::output::Record::load(got).unwrap();
    assert_eq!(status.state, facl::output::State::Complete, "{context}");
}

/// SIGKILL at ten moments spread at random over an uninterrupted run of `args`, each followed by
/// `--resume` (itself killed once more halfway for every other moment): every resumed directory
/// ends with the uninterrupted run's files.
fn killed_at_random_moments_resume_to_the_same_files(args: &[&str], seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let started = Instant::now();
    finish(args, &whole);
    let length = started.elapsed();
    let resume: Vec<&str> = args.iter().copied().chain(["--resume"]).collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut interrupted = 0;
    for k in 0..10 {
        let moment = length.mul_f64(rng.random_range(0.02..0.98));
        let out = dir.path().join(format!("killed{k}"));
        let killed = interrupt(args, &out, moment, libc::SIGKILL);
        let context = format!("{args:?} killed after {moment:?} of {length:?}");
        if killed.status.success() {
            // It finished first (the machine ran faster than the measured run).
            assert_same_files(&whole, &out, &context);
            continue;
        }
        interrupted += 1;
        let saved = out.join(facl::checkpoint::CHECKPOINT_DIR).exists();
        eprintln!(
            "{context}: checkpoint {}",
            if saved { "saved" } else { "not yet saved" }
        );
        if k % 2 == 1 {
            let again = interrupt(&resume, &out, moment / 2, libc::SIGKILL);
            assert!(
                again.status.success() || again.status.code().is_none(),
                "{context}, resume killed: {}",
                String::from_utf8_lossy(&again.stderr)
            );
        }
        finish(&resume, &out);
        assert_same_files(&whole, &out, &context);
    }
    // Moments fall within the measured run's length, so nearly all land before its end.
    assert!(
        interrupted >= 5,
        "only {interrupted} of 10 kills landed mid-run"
    );
}

const RUN: [&str; 10] = [
    "run",
    "configs/pursuit_1v1.toml",
    "--backend",
    "cpu",
    "--trials",
    "8",
    "--episodes",
    "3000",
    "--checkpoint-every",
    "200ep",
];

const EXPERIMENT: [&str; 10] = [
    "experiment",
    "configs/experiment_pursuit.toml",
    "--backend",
    "cpu",
    "--trials",
    "4",
    "--episodes",
    "200",
    "--checkpoint-every",
    "40ep",
];

#[test]
fn a_run_killed_at_random_moments_resumes_to_the_same_files() {
    killed_at_random_moments_resume_to_the_same_files(&RUN, 1);
}

#[test]
fn an_experiment_killed_at_random_moments_resumes_to_the_same_files() {
    killed_at_random_moments_resume_to_the_same_files(&EXPERIMENT, 2);
}

/// SIGTERM (a batch system's preemption) with no interval given: the command saves a
/// checkpoint, exits with status 75 saying how to go on, and `--resume` finishes it; `--resume`
/// again leaves the completed directory as it is.
fn stopped_by_sigterm_resumes_to_the_same_files(args: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    finish(args, &whole);
    let out = dir.path().join("stopped");
    let stopped = interrupt(args, &out, training_time(&whole) / 2, libc::SIGTERM);
    let stderr = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(
        stopped.status.code(),
        Some(INTERRUPTED),
        "{args:?}: {stderr}"
    );
    assert!(
        stderr.contains("stopped by a signal after") && stderr.contains("--resume to go on"),
        "{stderr}"
    );
    let resume: Vec<&str> = args.iter().copied().chain(["--resume"]).collect();
    finish(&resume, &out);
    assert_same_files(&whole, &out, &format!("{args:?} after SIGTERM"));
    assert!(!out.join(facl::checkpoint::CHECKPOINT_DIR).exists());
    let again = finish(&resume, &out);
    assert!(String::from_utf8_lossy(&again.stderr).contains("holds this command's completed work"));
    assert_same_files(&whole, &out, &format!("{args:?} resumed twice"));
}

#[test]
fn a_run_stopped_by_sigterm_resumes_to_the_same_files() {
    stopped_by_sigterm_resumes_to_the_same_files(&RUN[..8]);
}

#[test]
fn an_experiment_stopped_by_sigterm_resumes_to_the_same_files() {
    stopped_by_sigterm_resumes_to_the_same_files(&EXPERIMENT[..8]);
}

/// The new controls train in the target's stage: a stopped experiment resumes them with the
/// others, to the same files (their condition directories included).
#[test]
fn an_experiment_with_every_control_stopped_by_sigterm_resumes_to_the_same_files() {
    let args: Vec<&str> = EXPERIMENT[..8]
        .iter()
        .copied()
        .chain(["--set", "controls.actor_only=true"])
        .chain(["--set", "controls.critic_only=true"])
        .chain(["--set", "controls.shuffled=true"])
        .collect();
    stopped_by_sigterm_resumes_to_the_same_files(&args);
}

/// The GPU path pauses its trials at their episodes' ends as the CPU path does (lavapipe in CI;
/// elsewhere skipped without an adapter).
#[test]
fn a_gpu_run_stopped_by_sigterm_resumes_to_the_same_files() {
    let args = [
        "run",
        "configs/pursuit_1v3.toml",
        "--backend",
        "gpu",
        "--trials",
        "4",
        "--episodes",
        "60",
    ];
    let probe = tempfile::tempdir().unwrap();
    let short: Vec<&str> = args[..6]
        .iter()
        .copied()
        .chain(["--episodes", "1"])
        .collect();
    let output = facl(&short, &probe.path().join("probe")).output().unwrap();
    if !output.status.success() {
        assert!(
            std::env::var("CI").is_err(),
            "CI has lavapipe: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        eprintln!("skipped: no GPU adapter");
        return;
    }
    stopped_by_sigterm_resumes_to_the_same_files(&args);
}

/// A sweep stopped by SIGTERM in the middle of a chunk saves that chunk's checkpoint and exits
/// 75; `--resume` goes on from the checkpoint, not from the chunk's start, to the bytes of the
/// uninterrupted sweep: `sweep.csv`, `episodes.csv`, every chunk file and the chunk index.
#[test]
fn a_sweep_stopped_mid_chunk_by_sigterm_resumes_from_the_chunks_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sweep.toml");
    let base = std::env::current_dir()
        .unwrap()
        .join("configs/pursuit_1v1.toml");
    // 3 points × 2 trials in chunks of 4 trials: chunk 0 holds points 0 and 1, chunk 1 point 2.
    std::fs::write(
        &file,
        format!(
            "[sweep]\nbase = \"{}\"\ntrials = 2\nchunk_trials = 4\n\
             [grid]\n\"game.penalty\" = [0.0, 0.5, 1.0]\n\
             [metrics]\nwindow = 5\nsmoothing = 3\nresamples = 200\n",
            base.display()
        ),
    )
    .unwrap();
    let args = [
        "sweep",
        file.to_str().unwrap(),
        "--backend",
        "cpu",
        "--threads",
        "1",
        "--episodes",
        "4000",
        "--seed",
        "3",
        "--checkpoint-every",
        "100ep",
    ];
    let whole = dir.path().join("whole");
    finish(&args, &whole);
    let out = dir.path().join("stopped");
    let stopped = stop_after_first_save(&args, &out);
    assert_eq!(
        stopped.status.code(),
        Some(INTERRUPTED),
        "{}",
        stderr(&stopped)
    );
    assert!(
        stderr(&stopped).contains("0 of 2 chunks finished, then stopped by a signal after"),
        "{}",
        stderr(&stopped)
    );
    // Stopped inside chunk 0: no chunk file yet, its checkpoint holding part of its episodes.
    assert!(!out.join("chunks").join("chunk-00000.csv").exists());
    let checkpoint = out
        .join(facl::checkpoint::CHECKPOINT_DIR)
        .join("chunk-00000");
    assert!(checkpoint.join("progress.bin").is_file());
    let record = facl::output::Record::load(&out).unwrap();
    let saved = record.saved_episodes["chunk-00000"];
    assert!(saved > 0 && saved < 4 * 4000, "{record:?}");

    let resume: Vec<&str> = args.iter().copied().chain(["--resume"]).collect();
    let resumed = finish(&resume, &out);
    assert!(
        stderr(&resumed).contains(&format!(
            "resume: `chunk-00000` goes on from its checkpoint, {} of 16,000 episodes saved",
            facl::text::grouped(saved)
        )),
        "{}",
        stderr(&resumed)
    );
    let chunks = std::path::Path::new("chunks");
    for name in [
        "sweep.csv".into(),
        "episodes.csv".into(),
        chunks.join("chunk-00000.csv"),
        chunks.join("chunk-00001.csv"),
        chunks.join("index.json"),
    ] {
        let same =
            std::fs::read(whole.join(&name)).unwrap() == std::fs::read(out.join(&name)).unwrap();
        assert!(same, "{} differs after the resume", name.display());
    }
    assert!(!out.join(facl::checkpoint::CHECKPOINT_DIR).exists());
    assert_eq!(
        facl::output::Record::load(&out).unwrap().state,
        facl::output::State::Complete
    );
}

/// A checkpoint is for the command that wrote it: another configuration is refused, naming the
/// key that differs, and so is another engine.
#[test]
fn a_checkpoint_of_another_configuration_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped");
    let args = &LONG_RUN[..];
    let stopped = stop_after_first_save(&LONG_RUN, &out);
    assert_eq!(stopped.status.code(), Some(INTERRUPTED));
    let other: Vec<&str> = args
        .iter()
        .copied()
        .chain(["--seed", "9", "--resume"])
        .collect();
    let refused = facl(&other, &out).output().unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("of another configuration (task.run.seed: 1 there, 9 here)"),
        "{stderr}"
    );
    let mut gpu: Vec<&str> = args.to_vec();
    gpu[3] = "gpu";
    gpu.push("--resume");
    let refused = facl(&gpu, &out).output().unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--backend: the checkpoint was trained on the cpu path"),
        "{stderr}"
    );
}

/// A checkpoint written before the random stream's version 2 (its identity has no `noise`) is
/// refused, naming the key, and kept.
#[test]
fn a_checkpoint_of_the_old_random_stream_is_refused_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped");
    let stopped = stop_after_first_save(&LONG_RUN, &out);
    assert_eq!(stopped.status.code(), Some(INTERRUPTED));
    let progress = out
        .join(facl::checkpoint::CHECKPOINT_DIR)
        .join("run")
        .join("progress.bin");
    let written = std::fs::read(&progress).unwrap();
    // progress.bin (postcard): the format and the identity as length-prefixed strings, then the
    // rest. The identity is rewritten without its `noise` key, as version 1 wrote it.
    let (format, rest) = postcard_str(&written);
    let (identity, rest) = postcard_str(rest);
    let mut old: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(identity).unwrap();
    assert_eq!(old["noise"], facl::noise::STREAM);
    old.remove("noise");
    let old = serde_json::Value::Object(old).to_string();
    let mut rewritten = Vec::new();
    for text in [format, old.as_str()] {
        postcard_varint(text.len(), &mut rewritten);
        rewritten.extend_from_slice(text.as_bytes());
    }
    rewritten.extend_from_slice(rest);
    std::fs::write(&progress, &rewritten).unwrap();
    let resume: Vec<&str> = LONG_RUN.iter().copied().chain(["--resume"]).collect();
    let refused = facl(&resume, &out).output().unwrap();
    assert_refused(
        &refused,
        &format!(
            "checkpoint of `run` was written for another configuration (noise: (absent) there, {:?} here)",
            facl::noise::STREAM
        ),
    );
    assert_eq!(std::fs::read(&progress).unwrap(), rewritten);
}

/// A postcard string at the start of `bytes` (a varint length, then UTF-8), and what follows.
fn postcard_str(bytes: &[u8]) -> (&str, &[u8]) {
    let (mut len, mut shift, mut at) = (0usize, 0, 0);
    loop {
        let byte = bytes[at];
        len |= usize::from(byte & 0x7f) << shift;
        at += 1;
        shift += 7;
        if byte & 0x80 == 0 {
            break;
        }
    }
    let text = std::str::from_utf8(&bytes[at..at + len]).unwrap();
    (text, &bytes[at + len..])
}

fn postcard_varint(mut value: usize, out: &mut Vec<u8>) {
    while value >= 0x80 {
        out.push((value as u8 & 0x7f) | 0x80);
        value >>= 7;
    }
    out.push(value as u8);
}

/// A run killed after it was marked complete but before its checkpoints were removed is
/// complete: `--resume` says so and removes the leftover checkpoint.
#[test]
fn resuming_a_completed_run_removes_a_leftover_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("done");
    let args = &RUN[..8];
    finish(args, &out);
    let leftover = out.join(facl::checkpoint::CHECKPOINT_DIR).join("run");
    std::fs::create_dir_all(&leftover).unwrap();
    std::fs::write(leftover.join("progress.bin"), b"left by a kill").unwrap();
    let resume: Vec<&str> = args.iter().copied().chain(["--resume"]).collect();
    let again = finish(&resume, &out);
    assert!(String::from_utf8_lossy(&again.stderr).contains("holds this command's completed work"));
    assert!(!out.join(facl::checkpoint::CHECKPOINT_DIR).exists());
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// `output` is a refusal for bad input (exit 2) whose message holds `needle`.
fn assert_refused(output: &Output, needle: &str) {
    assert_eq!(output.status.code(), Some(2), "{}", stderr(output));
    assert!(stderr(output).contains(needle), "{}", stderr(output));
}

/// Every file below `dir`, with its bytes: what a refused command must leave as it was.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files: Vec<(PathBuf, Vec<u8>)> = files(dir, &[])
        .into_iter()
        .map(|name| {
            let bytes = std::fs::read(dir.join(&name)).unwrap();
            (name, bytes)
        })
        .collect();
    files.sort();
    files
}

const SMALL_RUN: [&str; 8] = [
    "run",
    "configs/pursuit_1v1.toml",
    "--backend",
    "cpu",
    "--trials",
    "2",
    "--episodes",
    "20",
];

/// Work is resumed only by the command and the configuration that wrote it: `--resume` by the
/// other command, or with other arguments (on interrupted or completed work), is refused and
/// touches nothing; the same command without `--resume` offers it first and says how much work
/// `--force` discards.
#[test]
fn work_is_resumed_only_by_the_command_and_configuration_that_wrote_it() {
    let dir = tempfile::tempdir().unwrap();
    let experiment = dir.path().join("experiment");
    let stopped = stop_after_first_save(&EXPERIMENT, &experiment);
    assert_eq!(
        stopped.status.code(),
        Some(INTERRUPTED),
        "{}",
        stderr(&stopped)
    );
    let record = facl::output::Record::load(&experiment).unwrap();
    assert_eq!(record.state, facl::output::State::Interrupted);
    assert_eq!(record.signal.as_deref(), Some("SIGTERM"));
    assert_eq!(record.command, facl::output::Command::Experiment);
    let saved: u64 = record.saved_episodes.values().sum();
    assert!(saved > 0, "{record:?}");
    let before = snapshot(&experiment);
    assert!(
        before
            .iter()
            .any(|(name, _)| name.starts_with("checkpoint"))
    );

    let resume = |args: &[&str]| -> Vec<String> {
        args.iter()
            .copied()
            .chain(["--resume"])
            .map(String::from)
            .collect()
    };
    let run = |args: &[String], out: &Path| {
        facl(&args.iter().map(|a| a.as_str()).collect::<Vec<_>>(), out)
            .output()
            .unwrap()
    };
    // The other command's --resume.
    let refused = run(&resume(&SMALL_RUN), &experiment);
    assert_refused(
        &refused,
        &format!(
            "--resume: holds an interrupted `facl experiment` (stopped by SIGTERM; {} of {} \
             episodes saved), not the work of `facl run`",
            facl::text::grouped(saved),
            facl::text::grouped(record.total_episodes)
        ),
    );
    assert!(
        snapshot(&experiment) == before,
        "the refused run changed the directory"
    );
    // The same command without --resume.
    let again = facl(&EXPERIMENT, &experiment).output().unwrap();
    assert_refused(
        &again,
        &format!(
            "run the same command with --resume to go on; --force starts over and discards {} \
             episodes of work",
            facl::text::grouped(saved)
        ),
    );
    // Its --resume with other arguments.
    let mut other = resume(&EXPERIMENT);
    other[7] = "300".into();
    let refused = run(&other, &experiment);
    assert_refused(
        &refused,
        "of another configuration (source.run.episodes: 200 there, 300 here)",
    );
    assert!(
        snapshot(&experiment) == before,
        "a refused command changed the directory"
    );
    // The right one goes on.
    finish(
        &resume(&EXPERIMENT)
            .iter()
            .map(|a| a.as_str())
            .collect::<Vec<_>>(),
        &experiment,
    );
    assert_eq!(
        facl::output::Record::load(&experiment).unwrap().state,
        facl::output::State::Complete
    );

    // An interrupted run is not an experiment's to resume.
    let stopped_run = dir.path().join("run");
    let stopped = stop_after_first_save(&LONG_RUN, &stopped_run);
    assert_eq!(stopped.status.code(), Some(INTERRUPTED));
    let before = snapshot(&stopped_run);
    let refused = run(&resume(&EXPERIMENT), &stopped_run);
    assert_refused(
        &refused,
        "not the work of `facl experiment`: go on with it by facl run … --resume",
    );
    assert!(snapshot(&stopped_run) == before);

    // A completed run and a --resume of another task: refused, the results kept.
    let done = dir.path().join("done");
    finish(&SMALL_RUN, &done);
    let before = snapshot(&done);
    let other = [
        "run",
        "configs/territory_1v2.toml",
        "--backend",
        "cpu",
        "--trials",
        "64",
        "--resume",
    ];
    let refused = facl(&other, &done).output().unwrap();
    assert_refused(
        &refused,
        "--resume: holds a completed `facl run` of another configuration",
    );
    assert!(snapshot(&done) == before);
}

/// `--force` removes what facl's record lists and nothing else: a file the user put beside a
/// run's outputs stays, and a directory whose status.json is not facl's record is refused whole.
#[test]
fn force_removes_only_what_facl_recorded() {
    let dir = tempfile::tempdir().unwrap();
    // The reproduction: a user's own run.json beside their notes and a folder.
    let theirs = dir.path().join("f2");
    std::fs::create_dir_all(theirs.join("thesis")).unwrap();
    std::fs::write(theirs.join("notes.txt"), "precious").unwrap();
    std::fs::write(theirs.join("thesis").join("ch1.tex"), "chapter").unwrap();
    std::fs::write(theirs.join("run.json"), r#"{"my":"own"}"#).unwrap();
    std::fs::write(theirs.join("status.json"), r#"{"state":"complete"}"#).unwrap();
    let before = snapshot(&theirs);
    let forced: Vec<&str> = SMALL_RUN.iter().copied().chain(["--force"]).collect();
    let refused = facl(&forced, &theirs).output().unwrap();
    assert_refused(
        &refused,
        "its status.json is not a record of this version of facl",
    );
    assert!(
        snapshot(&theirs) == before,
        "--force touched a directory facl did not write"
    );

    // facl's directory with the user's notes in it.
    let mine = dir.path().join("run");
    finish(&SMALL_RUN, &mine);
    std::fs::write(mine.join("notes.txt"), "precious").unwrap();
    std::fs::create_dir(mine.join("figures")).unwrap();
    std::fs::write(mine.join("figures").join("fig1.png"), "mine").unwrap();
    let mut other: Vec<&str> = forced.clone();
    other[7] = "5";
    finish(&other, &mine);
    assert_eq!(std::fs::read(mine.join("notes.txt")).unwrap(), b"precious");
    assert_eq!(
        std::fs::read(mine.join("figures").join("fig1.png")).unwrap(),
        b"mine"
    );
    let lines = std::fs::read_to_string(mine.join("episodes.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(lines, 1 + 2 * 5, "the new run's episodes");
    let record = facl::output::Record::load(&mine).unwrap();
    assert!(
        !record.entries.contains("notes.txt"),
        "{:?}",
        record.entries
    );
    assert!(record.entries.contains("episodes.csv"));
}

/// A second command on a directory a command is writing is refused, naming the process, and the
/// first one's results are its own; a record left `running` by a killed process is read as
/// interrupted.
#[test]
fn a_directory_being_written_is_locked_and_a_killed_one_is_read_as_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("busy");
    let first = facl(&RUN[..8], &out).spawn().unwrap();
    let started = Instant::now();
    while !out.join("status.json").exists() && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = first.id();
    for extra in [&["--resume"][..], &["--force"][..], &[][..]] {
        let args: Vec<&str> = RUN[..8]
            .iter()
            .copied()
            .chain(extra.iter().copied())
            .collect();
        let second = facl(&args, &out).output().unwrap();
        assert_eq!(
            second.status.code(),
            Some(2),
            "{extra:?}: {}",
            stderr(&second)
        );
        assert!(
            stderr(&second).contains(&format!("--out: is being written by `facl run` pid {pid}")),
            "{extra:?}: {}",
            stderr(&second)
        );
    }
    // SAFETY: kill() only sends a signal to the child, which has not been waited for yet.
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    let killed = first.wait_with_output().unwrap();
    assert!(killed.status.code().is_none());
    let again = facl(&RUN[..8], &out).output().unwrap();
    assert_refused(
        &again,
        "holds an interrupted `facl run` (killed while running, by SIGKILL or a crash;",
    );
    let resume: Vec<&str> = RUN[..8].iter().copied().chain(["--resume"]).collect();
    finish(&resume, &out);
}

/// A run resumed with `--backend auto` keeps its run.json's `backend_note` (why the CPU path,
/// on a machine without a hardware GPU): the resumed stage trains on the checkpoint's engine,
/// which said nothing of why.
#[test]
fn a_resumed_run_keeps_its_backend_note() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = [
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "2",
        "--episodes",
        "20000",
        "--checkpoint-every",
        "200ep",
    ];
    let stopped = stop_after_first_save(&args, &out);
    if stopped.status.success() {
        eprintln!("skipping: the run finished before the signal");
        return;
    }
    assert_eq!(
        stopped.status.code(),
        Some(INTERRUPTED),
        "{}",
        stderr(&stopped)
    );
    let resume: Vec<&str> = args.iter().copied().chain(["--resume"]).collect();
    finish(&resume, &out);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let note = facl::train::why_auto_is_cpu();
    if info["backend"] == "cpu" {
        assert_eq!(info["backend_note"].as_str(), note.as_deref(), "{info}");
    }
}
