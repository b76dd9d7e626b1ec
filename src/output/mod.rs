//! What a run writes: `status.json` first (so that the directory is known as facl's however the
//! run ends), then `episodes.csv`, `weights.safetensors`, `run.json`, and `status.json` again
//! saying the run completed. Every file is written to a temporary name in the same directory and
//! renamed into place, so a killed run leaves a file either complete or absent; an existing
//! non-empty output directory is kept unless the user asks to start over (`--force`), which
//! empties it only when facl wrote it. Before any work, a command checks that its files fit in
//! the free space of their filesystem (`check_space`).

pub mod episodes;
pub mod new_file;
pub mod run_info;
pub mod weights;

pub use new_file::NewFile;

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The files by which a directory is known to be facl's: a run or experiment writes
/// `status.json` before anything else (and `run.json` at its end); a sweep (and a merge) writes
/// `sweep.json` before anything else.
pub const MARKERS: [&str; 3] = [STATUS, run_info::RUN_INFO, SWEEP_MANIFEST];

/// A sweep's manifest (the `sweep` module writes and reads it).
pub const SWEEP_MANIFEST: &str = "sweep.json";

/// The directory, inside a run's output directory, that holds its stages' checkpoints (the
/// `checkpoint` module writes and reads them).
pub const CHECKPOINT_DIR: &str = "checkpoint";

/// The name of a run's or experiment's status file.
pub const STATUS: &str = "status.json";

/// Whether the run that writes a directory has finished writing it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    /// Started and not finished: still running, or interrupted.
    Running,
    /// Every file is written.
    Complete,
}

/// `status.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub state: RunState,
    pub command: String,
}

impl Status {
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(STATUS);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| Error::bad_input(&path, crate::error::WHOLE_FILE, e.to_string()))
    }

    /// The status of this invocation's run.
    fn of_this_command(state: RunState) -> Self {
        Self {
            state,
            command: std::env::args().collect::<Vec<_>>().join(" "),
        }
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&dir.join(STATUS), |out| out.write_all(&json))
    }
}

/// Makes `dir` ready for a run (`prepare_dir`) and marks it as facl's, running, before any other
/// file is written.
pub fn start_run_dir(dir: &Path, force: bool) -> Result<()> {
    prepare_dir(dir, force)?;
    Status::of_this_command(RunState::Running).save(dir)
}

/// Makes `dir` ready for a run that goes on where an earlier one stopped: a directory that does
/// not exist or is empty is started; one holding a run facl started goes on (the state its
/// `status.json` gives); any other is refused.
pub fn resume_run_dir(dir: &Path) -> Result<RunState> {
    let empty = std::fs::read_dir(dir).map_or(true, |mut entries| entries.next().is_none());
    if empty {
        start_run_dir(dir, false)?;
        return Ok(RunState::Running);
    }
    if !dir.join(STATUS).is_file() {
        return Err(Error::bad_input(
            dir,
            "--resume",
            format!("holds no {STATUS}, so no run or experiment of facl's to go on with"),
        ));
    }
    let status = Status::load(dir)?;
    remove_temporaries(dir)?;
    match status.state {
        RunState::Running => Status::of_this_command(RunState::Running).save(dir)?,
        // Killed after it was marked complete, before its checkpoints were removed.
        RunState::Complete => remove_checkpoints(dir)?,
    }
    Ok(status.state)
}

/// Whether `name` is an `AtomicFile`'s temporary name: a file a killed command was writing.
pub fn is_temporary(name: &std::ffi::OsStr) -> bool {
    name.to_str().is_some_and(|n| n.contains(".tmp-"))
}

/// Removes, in `dir` and below, the temporary files a killed command was writing (a kill
/// leaves them; every other exit removes them), so that a resumed run leaves none.
fn remove_temporaries(dir: &Path) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| Error::io(&path, e))?;
        if kind.is_dir() {
            remove_temporaries(&path)?;
        } else if kind.is_file() && is_temporary(&entry.file_name()) {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

/// Marks `dir`'s run complete, then removes its checkpoints: a run killed between the two is
/// complete, with a checkpoint left over, which `resume_run_dir` removes.
pub fn complete_run_dir(dir: &Path) -> Result<()> {
    Status::of_this_command(RunState::Complete).save(dir)?;
    remove_checkpoints(dir)
}

fn remove_checkpoints(dir: &Path) -> Result<()> {
    let checkpoints = dir.join(CHECKPOINT_DIR);
    if checkpoints.exists() {
        std::fs::remove_dir_all(&checkpoints).map_err(|e| Error::io(&checkpoints, e))?;
    }
    Ok(())
}

/// Room for a command's small files (`status.json`, `run.json`, `metrics.json`, reports) in the
/// estimates given to `check_space`.
pub const SMALL_FILES_BYTES: u64 = 1 << 20;

/// Room for one figure: the engine's PNGs take 40–120 KiB.
pub const FIGURE_BYTES: u64 = 1 << 20;

/// Refuses, before any work, a command whose files (`needed` bytes) do not fit in the free space
/// of the filesystem that will hold `dir` (with `force`, what emptying a directory facl wrote
/// would free counts as free). Where the free space cannot be known, nothing is refused.
pub fn check_space(dir: &Path, force: bool, needed: u64) -> Result<()> {
    let Some(free) = free_bytes(dir) else {
        return Ok(());
    };
    let reclaimable = if force && MARKERS.iter().any(|m| dir.join(m).is_file()) {
        bytes_below(dir)
    } else {
        0
    };
    if needed > free + reclaimable {
        let size = |b: u64| bytesize::ByteSize::b(b).display().iec().to_string();
        return Err(Error::bad_input(
            dir,
            "--out",
            format!(
                "the command writes about {} ({needed} bytes) but its filesystem has {} ({} bytes) free{}; free space there or choose another --out",
                size(needed),
                size(free + reclaimable),
                free + reclaimable,
                if reclaimable > 0 {
                    ", counting what --force deletes"
                } else {
                    ""
                }
            ),
        ));
    }
    Ok(())
}

/// Free bytes (for an unprivileged user) of the filesystem holding `path` or, where `path` does
/// not exist yet, its nearest existing ancestor.
fn free_bytes(path: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let existing = path
            .ancestors()
            .find(|p| p.exists() && !p.as_os_str().is_empty());
        let existing = existing.unwrap_or(Path::new("."));
        let name = std::ffi::CString::new(existing.as_os_str().as_bytes()).ok()?;
        // SAFETY: an all-zero statvfs is valid; statvfs writes only into it.
        let mut stats: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(name.as_ptr(), &mut stats) } != 0 {
            return None;
        }
        Some(stats.f_bavail as u64 * stats.f_frsize as u64)
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// Bytes of the files below `dir` (links not followed).
fn bytes_below(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|entry| match entry.file_type() {
            Ok(t) if t.is_dir() => bytes_below(&entry.path()),
            Ok(t) if t.is_file() => entry.metadata().map_or(0, |m| m.len()),
            _ => 0,
        })
        .sum()
}

/// Makes `dir` ready for a run's files: created if missing; refused if it is a file, or if it
/// holds anything and `force` is not set. `force` starts over: a directory facl wrote (it holds
/// one of [`MARKERS`]) is emptied, so no file of an earlier run is left beside the new ones; any
/// other non-empty directory is refused, so `--force` never deletes files facl did not write.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(Error::bad_input(
                dir,
                "--out",
                "exists and is not a directory",
            ));
        }
        let mut entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        if entries.next().is_some() {
            if !force {
                return Err(Error::bad_input(
                    dir,
                    "--out",
                    "directory exists and is not empty; pass --force to replace its contents",
                ));
            }
            if !MARKERS.iter().any(|m| dir.join(m).is_file()) {
                return Err(Error::bad_input(
                    dir,
                    "--force",
                    format!(
                        "directory is not empty and holds no {}, so facl did not write it; \
                         --force only empties facl's own output directories: choose another \
                         --out or empty it yourself",
                        MARKERS.join(" or ")
                    ),
                ));
            }
            empty_dir(dir)?;
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Removes everything inside `dir` (a link is removed, never followed), keeping `dir` itself.
fn empty_dir(dir: &Path) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        let is_dir = entry.file_type().map_err(|e| Error::io(&path, e))?.is_dir();
        let removed = if is_dir {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|e| Error::io(&path, e))?;
    }
    Ok(())
}

/// A file written under a temporary name beside `path` (`path.<ext>.tmp-<pid>`) and renamed
/// into place by `commit`, so that a killed run leaves `path` either complete or absent; dropped
/// uncommitted, the temporary file is removed.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    file: std::fs::File,
    committed: bool,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<Self> {
        let tmp = path.with_extension(format!(
            "{}.tmp-{}",
            path.extension().and_then(|e| e.to_str()).unwrap_or(""),
            std::process::id()
        ));
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            file,
            committed: false,
        })
    }

    pub fn file(&self) -> &std::fs::File {
        &self.file
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `bytes` at `offset`, a region of the file not written before, leaving out every
    /// block of the file system's size that is all zeros: the file is new, so an unwritten block
    /// reads as zeros, and a sparse file holds it as a hole, which costs neither a copy nor the
    /// disk (an untrained rule's weights are 0, 91% of pursuit 1v3's blocks after 200
    /// episodes). The bytes read back are the same.
    pub fn write_new_at(&self, bytes: &[u8], offset: u64) -> std::io::Result<()> {
        use std::os::unix::fs::{FileExt, MetadataExt};
        let block = match self.file.metadata()?.blksize() {
            size @ 512..=1_048_576 if size.is_power_of_two() => size,
            _ => 4096,
        };
        // In 256-byte steps, so that a block of weights is told from zeros by its first bytes.
        let is_zero = |piece: &[u8]| {
            piece
                .chunks(256)
                .all(|bytes| bytes.iter().fold(0, |any, &b| any | b) == 0)
        };
        // Pieces end on block boundaries of the file; the first and last may be partial.
        let mut start = 0;
        while start < bytes.len() {
            let file_at = offset + start as u64;
            let piece = ((block - file_at % block) as usize).min(bytes.len() - start);
            if is_zero(&bytes[start..start + piece]) {
                start += piece;
                continue;
            }
            // A run of blocks that are not all zeros, written in one call.
            let mut end = start + piece;
            while end < bytes.len() {
                let next = (block as usize).min(bytes.len() - end);
                if is_zero(&bytes[end..end + next]) {
                    break;
                }
                end += next;
            }
            self.file.write_all_at(&bytes[start..end], file_at)?;
            start = end;
        }
        Ok(())
    }

    /// Starts writing `len` bytes from `offset` to the disk, without waiting (Linux; elsewhere
    /// nothing), so that the disk works while the caller writes the next bytes and `commit`
    /// waits only for the last. A hint: an error here would come back from `commit`.
    pub fn start_writeback(&self, offset: u64, len: u64) {
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            let (Ok(offset), Ok(len)) = (i64::try_from(offset), i64::try_from(len)) else {
                return;
            };
            // SAFETY: sync_file_range reads no memory of ours; the descriptor is our open file.
            unsafe {
                libc::sync_file_range(
                    self.file.as_raw_fd(),
                    offset,
                    len,
                    libc::SYNC_FILE_RANGE_WRITE,
                )
            };
        }
        #[cfg(not(target_os = "linux"))]
        let _ = (offset, len);
    }

    /// Makes the bytes durable, then puts the file in place.
    pub fn commit(mut self) -> Result<()> {
        self.file.sync_all().map_err(|e| Error::io(&self.path, e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `path` atomically (`AtomicFile`), through a buffer.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let file = AtomicFile::create(path)?;
    let mut buffered = std::io::BufWriter::new(file.file());
    write(&mut buffered)
        .and_then(|()| buffered.flush())
        .map_err(|e| Error::io(path, e))?;
    drop(buffered);
    file.commit()
}
