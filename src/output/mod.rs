//! What a run writes: `episodes.csv`, `weights.safetensors`, `run.json`. Every file is written
//! to a temporary name in the same directory and renamed into place, so a killed run leaves a
//! file either complete or absent; an existing non-empty output directory is kept unless the
//! user asks to start over (`--force`), which empties it only when facl wrote it.

pub mod episodes;
pub mod run_info;
pub mod weights;

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The files by which a directory is known to be facl's: every run and experiment ends with
/// `run.json`; a sweep (and a merge) writes `sweep.json` before anything else.
pub const MARKERS: [&str; 2] = [run_info::RUN_INFO, crate::sweep::MANIFEST];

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
