//! Shared helpers of the sweep tests (`tests/sweep.rs`, `tests/sweep_transfer.rs`): running the
//! binary, reading its files, killing a sweep mid-run, and sharding then merging one.
#![allow(dead_code)] // each test binary uses a different part of these helpers

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// The files a complete sweep computes from its chunks; resumed and merged sweeps must match
/// the uninterrupted one in every byte of them.
pub const OUTPUTS: [&str; 3] = ["sweep.csv", "episodes.csv", "report.md"];

pub fn facl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(args)
        .output()
        .expect("facl runs")
}

pub fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Runs `facl sweep CONFIG --out DIR EXTRA…` and insists that it succeeds.
pub fn sweep(config: &str, dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["sweep", config, "--out", dir.to_str().unwrap()];
    args.extend(extra);
    let out = facl(&args);
    assert!(out.status.success(), "{}", text(&out));
    out
}

/// Runs `facl sweep FILE` and checks that it is refused as bad input (exit 2) with a message
/// naming the file and holding `expected`.
pub fn assert_refused(file: &Path, out: &Path, expected: &str) {
    let output = facl(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let message = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(2),
        "{}: {message}",
        file.display()
    );
    let name = file.file_name().unwrap().to_str().unwrap();
    assert!(message.contains(name), "{message}");
    assert!(message.contains(expected), "{expected} not in {message}");
}

pub fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn csv_file(path: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().clone();
    (header, reader.records().map(Result::unwrap).collect())
}

/// The finished target chunks (`chunks/chunk-*.csv`) of a sweep directory, in order.
pub fn chunk_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("chunks"))
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("chunk-") && n.ends_with(".csv"))
                })
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

pub fn modified(files: &[PathBuf]) -> Vec<SystemTime> {
    files
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().modified().unwrap())
        .collect()
}

/// Starts `facl sweep CONFIG --out DIR EXTRA…`, kills it (SIGKILL) once `after` chunks are
/// written, and checks that it was killed before its `total` chunks and its results; returns
/// the finished chunks it left.
pub fn kill_sweep(
    config: &str,
    dir: &Path,
    extra: &[&str],
    after: usize,
    total: usize,
) -> Vec<PathBuf> {
    let mut args = vec!["sweep", config, "--out", dir.to_str().unwrap()];
    args.extend(extra);
    let mut child = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while chunk_files(dir).len() < after {
        assert!(Instant::now() < deadline, "no chunk written in time");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the sweep finished before it was killed");
    // A chunk is finished once its index lists it (a kill can fall between its file and that).
    let index: serde_json::Value =
        serde_json::from_slice(&read(&dir.join("chunks").join("index.json"))).unwrap();
    let written: Vec<PathBuf> = chunk_files(dir)
        .into_iter()
        .filter(|p| {
            index["files"]
                .get(p.file_name().unwrap().to_str().unwrap())
                .is_some()
        })
        .collect();
    assert!(written.len() < total, "killed after the last chunk");
    assert!(!dir.join("sweep.csv").exists());
    written
}

/// Resumes the killed sweep in `dir` and checks that it kept the `written` chunks and now
/// gives the bytes of the uninterrupted sweep in `whole`.
pub fn resume_matches(
    config: &str,
    dir: &Path,
    extra: &[&str],
    written: &[PathBuf],
    total: usize,
    whole: &Path,
) {
    let before = modified(written);
    let mut args = extra.to_vec();
    args.push("--resume");
    let out = sweep(config, dir, &args);
    assert!(
        text(&out).contains(&format!(
            "resume: {} of {total} chunks already done",
            written.len()
        )),
        "{}",
        text(&out)
    );
    assert_eq!(before, modified(written), "finished chunks were redone");
    assert_same_outputs(dir, whole, "after resume");
}

pub fn assert_same_outputs(dir: &Path, whole: &Path, what: &str) {
    for file in OUTPUTS {
        assert!(
            read(&dir.join(file)) == read(&whole.join(file)),
            "{file} differs {what}"
        );
    }
}

/// Runs the sweep as `count` shards in `parent/shard{i}` (each with `--resume`, as the Slurm
/// script does: nothing to resume on a first start, so it starts fresh) and returns their
/// directories; none of them holds results.
pub fn run_shards(config: &str, parent: &Path, extra: &[&str], count: usize) -> Vec<PathBuf> {
    (0..count)
        .map(|i| {
            let dir = parent.join(format!("shard{i}"));
            let shard = format!("{i}/{count}");
            let mut args = vec!["--shard", &shard, "--resume"];
            args.extend(extra);
            sweep(config, &dir, &args);
            assert!(!dir.join("sweep.csv").exists());
            dir
        })
        .collect()
}

/// `facl merge` of `shards` into `out`.
pub fn merge(shards: &[PathBuf], out: &Path) -> Output {
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(|s| s.to_str().unwrap()));
    args.extend(["--out", out.to_str().unwrap()]);
    facl(&args)
}
