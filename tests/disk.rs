//! Full filesystems: a command whose files do not fit is refused before any work, and a write
//! that fails all the same leaves no partial file and says what to do. Each test mounts a small
//! tmpfs (as root, which CI is); elsewhere it is skipped.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A tmpfs of `size` mounted on a fresh directory, unmounted when dropped.
struct SmallFilesystem {
    dir: tempfile::TempDir,
}

impl SmallFilesystem {
    fn mount(size: &str) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !mounted {
            assert!(
                std::env::var("CI").is_err(),
                "CI runs as root and must be able to mount a tmpfs"
            );
            eprintln!("skipped: cannot mount a tmpfs (not root)");
            return None;
        }
        Some(Self { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for SmallFilesystem {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

fn facl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_run_that_does_not_fit_is_refused_before_training() {
    let Some(fs) = SmallFilesystem::mount("2m") else {
        return;
    };
    let out = fs.path().join("run");
    let started = Instant::now();
    // Two 1v3 trials write 18 MiB of weights.
    let run = facl(&[
        "run",
        "configs/pursuit_1v3.toml",
        "--trials",
        "2",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("writes about 19.4 MiB (20366848 bytes)")
            && stderr.contains("free; free space there or choose another --out")
            && stderr.contains("(the largest outputs: `weights.safetensors` 18 MiB, "),
        "{stderr}"
    );
    // Refused up front: 1,000 episodes of training never started, nothing was written.
    assert!(started.elapsed() < Duration::from_secs(5));
    assert!(!out.exists());

    let experiment = facl(&[
        "experiment",
        "configs/experiment_pursuit.toml",
        "--out",
        fs.path().join("experiment").to_str().unwrap(),
    ]);
    assert_eq!(experiment.status.code(), Some(2));
    // A sweep refused for space writes nothing either, so the same retry is refused the same
    // way (not as a directory holding a sweep already).
    let sweep_out = fs.path().join("sweep");
    for _ in 0..2 {
        let sweep = facl(&[
            "sweep",
            "configs/sweep_penalty.toml",
            "--out",
            sweep_out.to_str().unwrap(),
        ]);
        assert_eq!(sweep.status.code(), Some(2));
        let stderr = String::from_utf8_lossy(&sweep.stderr);
        assert!(stderr.contains("free space there"), "{stderr}");
        assert!(!sweep_out.exists());
    }
}

#[test]
fn a_write_that_fails_leaves_no_partial_file_and_says_what_to_do() {
    // Room for the run's estimate (9.4 MiB of weights), which the check sees free; the disk is
    // filled while the run trains.
    let Some(fs) = SmallFilesystem::mount("12m") else {
        return;
    };
    let out = fs.path().join("run");
    let child = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(["run", "configs/pursuit_1v3.toml", "--trials", "1"])
        .args(["--episodes", "2000", "--backend", "cpu", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The marker is the first file: the run has passed the space check and is training.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !out.join("status.json").exists() {
        assert!(Instant::now() < deadline, "the run never started");
        std::thread::sleep(Duration::from_millis(5));
    }
    let filler = fs.path().join("filler");
    let _ = std::fs::write(&filler, vec![0u8; 12 << 20]);
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("No space left on device")
            && stderr.contains("free space on that filesystem"),
        "{stderr}"
    );
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(
        left.iter().all(|name| !name.contains(".tmp-")),
        "a partial file is left: {left:?}"
    );
    assert!(!left.iter().any(|name| name == "weights.safetensors"));
    let status = facl::output::Record::load(&out).unwrap();
    assert_eq!(status.state, facl::output::State::Running);
    // With space again, `--force` recognises the directory and the run completes.
    std::fs::remove_file(&filler).unwrap();
    let again = facl(&[
        "run",
        "configs/pursuit_1v3.toml",
        "--trials",
        "1",
        "--episodes",
        "3",
        "--backend",
        "cpu",
        "--force",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let status = facl::output::Record::load(&out).unwrap();
    assert_eq!(status.state, facl::output::State::Complete);
}

/// A filesystem that fills up while a run writes its checkpoints: the checkpoint that does not
/// fit fails the run (exit 1, saying what to do), the one before it stays whole, and with space
/// again `--resume` goes on from it to the uninterrupted run's files.
#[test]
fn a_checkpoint_that_does_not_fit_leaves_the_last_one_to_resume_from() {
    // Room for the run's estimate (two 1v3 trials: 19 MiB of weights, twice that of
    // checkpoints); the disk is filled once the first checkpoint is saved.
    let Some(fs) = SmallFilesystem::mount("96m") else {
        return;
    };
    let args = [
        "run",
        "configs/pursuit_1v3.toml",
        "--trials",
        "2",
        "--episodes",
        "1500",
        "--backend",
        "cpu",
        "--checkpoint-every",
        "50ep",
        "--out",
    ];
    let whole = tempfile::tempdir().unwrap();
    let expected = facl(&[&args[..], &[whole.path().to_str().unwrap()]].concat());
    assert!(expected.status.success());
    let out = fs.path().join("run");
    let child = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(args)
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let progress = out.join("checkpoint/run/progress.bin");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !progress.exists() {
        assert!(Instant::now() < deadline, "no checkpoint was saved");
        std::thread::sleep(Duration::from_millis(2));
    }
    let filler = fs.path().join("filler");
    let _ = std::fs::write(&filler, vec![0u8; 96 << 20]);
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("No space left on device") && stderr.contains("--resume to go on"),
        "{stderr}"
    );
    std::fs::remove_file(&filler).unwrap();
    let resumed = facl(&[&args[..], &[out.to_str().unwrap(), "--resume"]].concat());
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    for file in ["episodes.csv", "weights.safetensors"] {
        let same = std::fs::read(whole.path().join(file)).unwrap()
            == std::fs::read(out.join(file)).unwrap();
        assert!(same, "{file} differs from the uninterrupted run's");
    }
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(
        !left
            .iter()
            .any(|n| n.contains(".tmp-") || n == "checkpoint"),
        "{left:?}"
    );
}
