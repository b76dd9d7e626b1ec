//! What a run writes: `episodes.csv`, `weights.safetensors`, `run.json`. Every file is written
//! to a temporary name in the same directory and renamed into place, so a killed run leaves a
//! file either complete or absent; an existing non-empty output directory is kept unless the
//! user asks to overwrite it.

pub mod episodes;
pub mod run_info;
pub mod weights;

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// Makes `dir` ready for a run's files: created if missing; refused if it is a file, or if it
/// holds anything and `force` is not set.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::bad_input(
            dir,
            "--out",
            "exists and is not a directory",
        ));
    }
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        if entries.next().is_some() && !force {
            return Err(Error::bad_input(
                dir,
                "--out",
                "directory exists and is not empty; pass --force to overwrite its files",
            ));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Writes `path` atomically: the bytes go to `path.tmp-<pid>` first and are renamed into place.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp-{}",
        path.extension().and_then(|e| e.to_str()).unwrap_or(""),
        std::process::id()
    ));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut buffered = std::io::BufWriter::new(file);
        write(&mut buffered)?;
        let file = buffered.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}
