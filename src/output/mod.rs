//! What a command writes. A directory's record (`status.json`, the `record` module) is its first
//! file and lists every entry facl writes there; then a run's `episodes.csv`,
//! `weights.safetensors` and `run.json`, and the record again saying how the command ended.
//! Every file is written to a temporary name in the same directory and renamed into place, so a
//! killed command leaves a file either complete or absent. Before any work, a command checks
//! that its files fit in the free space of their filesystem (`check_space`).

pub mod episodes;
mod new_file;
mod positioned;
mod record;
pub mod run_info;
pub mod weights;

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

pub use new_file::NewFile;
pub use record::{
    Command, Difference, LOCK, Opened, OutDir, Record, Request, STATUS, Start, State,
    first_difference,
};

/// A sweep's manifest (the `sweep` module writes and reads it).
pub const SWEEP_MANIFEST: &str = "sweep.json";

/// The directory, inside a run's output directory, that holds its stages' checkpoints (the
/// `checkpoint` module writes and reads them).
pub const CHECKPOINT_DIR: &str = "checkpoint";

/// Whether `name` is an `AtomicFile`'s temporary name: a file a killed command was writing.
pub fn is_temporary(name: &std::ffi::OsStr) -> bool {
    name.to_str().is_some_and(|n| n.contains(".tmp-"))
}

/// Room for a command's small files (`status.json`, `run.json`, `metrics.json`, reports) in the
/// estimates given to `check_space`.
pub const SMALL_FILES_BYTES: u64 = 1 << 20;

/// Room for one figure: the engine's PNGs take 40–120 KiB.
pub const FIGURE_BYTES: u64 = 1 << 20;

/// Refuses, before any work, a command whose files (`needed` bytes, of which `largest` says what
/// takes the most) do not fit in the free space of the filesystem that will hold `dir` (with
/// `force`, what emptying a directory facl wrote would remove counts as free). Where the free
/// space cannot be known, nothing is refused.
pub fn check_space(dir: &Path, force: bool, needed: u64, largest: &str) -> Result<()> {
    let Some(Filesystem { free, size, below }) = filesystem(dir) else {
        return Ok(());
    };
    if size == 0 {
        return Err(Error::bad_input(dir, "--out", holds_no_files(&below)));
    }
    let reclaimable = if force {
        record::removable_bytes(dir)
    } else {
        0
    };
    if needed > free + reclaimable {
        let size = |b: u64| bytesize::ByteSize::b(b).display().iec().to_string();
        return Err(Error::bad_input(
            dir,
            "--out",
            format!(
                "the command writes about {} ({needed} bytes) but its filesystem has {} ({} bytes) free{}; free space there or choose another --out (the largest outputs: {largest})",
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

/// What `statvfs` says of the filesystem holding a path.
struct Filesystem {
    /// Bytes free for an unprivileged user.
    free: u64,
    /// Bytes in all: 0 for a filesystem of the kernel's (`/proc`, `/sys`), which holds no files.
    size: u64,
    /// The path or, where it does not exist yet, its nearest existing ancestor.
    below: PathBuf,
}

/// Why an output cannot go below `dir`, on a filesystem of size 0 ("0 B free" would send the
/// user to free space that does not exist).
fn holds_no_files(dir: &Path) -> String {
    format!(
        "{} is on a filesystem that holds no files (its size is 0, as /proc's and /sys's); choose \
         another --out",
        dir.display()
    )
}

/// Refuses an output below a filesystem that holds no files (`check_space` refuses a
/// directory's, `NewFile` a single file's).
pub fn check_storage(dir: &Path) -> std::result::Result<(), String> {
    match filesystem(dir) {
        Some(fs) if fs.size == 0 => Err(holds_no_files(&fs.below)),
        _ => Ok(()),
    }
}

/// The filesystem holding `path` or, where `path` does not exist yet, its nearest existing
/// ancestor.
fn filesystem(path: &Path) -> Option<Filesystem> {
    let existing = path
        .ancestors()
        .find(|p| p.exists() && !p.as_os_str().is_empty());
    let existing = existing.unwrap_or(Path::new("."));
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let name = std::ffi::CString::new(existing.as_os_str().as_bytes()).ok()?;
        // SAFETY: an all-zero statvfs is valid; statvfs writes only into it.
        let mut stats: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(name.as_ptr(), &mut stats) } != 0 {
            return None;
        }
        let frsize = stats.f_frsize as u64;
        Some(Filesystem {
            free: stats.f_bavail as u64 * frsize,
            size: stats.f_blocks as u64 * frsize,
            below: existing.to_path_buf(),
        })
    }
    #[cfg(windows)]
    {
        use std::os::windows::ffi::OsStrExt;
        // Windows asks of a directory, not a file.
        let directory = match existing.parent() {
            Some(parent) if existing.is_file() && !parent.as_os_str().is_empty() => parent,
            _ if existing.is_file() => Path::new("."),
            _ => existing,
        };
        let name: Vec<u16> = directory.as_os_str().encode_wide().chain([0]).collect();
        let (mut free, mut size) = (0u64, 0u64);
        // SAFETY: the name is NUL-terminated; the call writes only the counts it is given.
        let asked = unsafe {
            windows_sys::Win32::Storage::FileSystem::GetDiskFreeSpaceExW(
                name.as_ptr(),
                &mut free,
                &mut size,
                std::ptr::null_mut(),
            )
        };
        (asked != 0).then(|| Filesystem {
            free,
            size,
            below: existing.to_path_buf(),
        })
    }
}

/// Bytes of the file at `path`, or of the files below it where it is a directory (links not
/// followed).
fn bytes_below_or_of(path: &Path) -> u64 {
    let Ok(metadata) = path.symlink_metadata() else {
        return 0;
    };
    if !metadata.is_dir() {
        return if metadata.is_file() {
            metadata.len()
        } else {
            0
        };
    }
    let Ok(entries) = std::fs::read_dir(path) else {
        return 0;
    };
    entries
        .flatten()
        .map(|entry| bytes_below_or_of(&entry.path()))
        .sum()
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
        let block = positioned::block_size(&self.file)?;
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
            positioned::write_all_at(&self.file, &bytes[start..end], file_at)?;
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
