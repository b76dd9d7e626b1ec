//! The one check every single-file output (`export --out`, `surface --out`, `plan --wgsl`,
//! `bench --json-out` and `--plot`, `transfer --out`) passes before the command does any work:
//! a file the command did not write in this invocation is replaced only with `--force`, and one
//! of the command's own inputs never, so nothing a user types loses their files.

use std::path::Path;

use crate::error::{Error, Result};

/// A file one command writes whole: `path`, given by `flag`.
#[derive(Clone, Copy, Debug)]
pub struct NewFile<'a> {
    pub flag: &'a str,
    pub path: &'a Path,
}

impl<'a> NewFile<'a> {
    pub fn new(flag: &'a str, path: &'a Path) -> Self {
        Self { flag, path }
    }

    /// Refuses a name without the `.png` extension: the figures are PNG only, and bytes of one
    /// format under another's name (`s.jpg`) mislead every viewer.
    pub fn png(&self) -> Result<()> {
        let is_png = self
            .path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if is_png {
            return Ok(());
        }
        Err(Error::bad_input(
            self.path,
            self.flag,
            format!(
                "facl writes figures as PNG only; give {} a name ending in .png",
                self.flag
            ),
        ))
    }

    /// Refuses, as bad input naming the flag: a path that is a directory, whose directory does
    /// not exist, is a file or cannot be written in; a path that is one of `inputs` (flag and
    /// path of each, compared as files: a link to an input is the input), `force` or not; and
    /// an existing file without `force`.
    pub fn check(&self, force: bool, inputs: &[(&str, &Path)]) -> Result<()> {
        let bad = |message: String| Error::bad_input(self.path, self.flag, message);
        if self.path.is_dir() {
            return Err(bad(format!(
                "is a directory; {} names the file to write",
                self.flag
            )));
        }
        let dir = match self.path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() => dir,
            _ => Path::new("."),
        };
        match std::fs::metadata(dir) {
            Ok(meta) if meta.is_dir() => {}
            Ok(_) => return Err(bad(format!("{} is a file, not a directory", dir.display()))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(bad(format!(
                    "directory {} does not exist; create it or choose another {}",
                    dir.display(),
                    self.flag
                )));
            }
            Err(e) => return Err(bad(format!("cannot reach {}: {e}", dir.display()))),
        }
        for &(flag, input) in inputs {
            if same_file(self.path, input) {
                return Err(bad(format!(
                    "is the command's own input ({flag} {}); write to another file",
                    input.display()
                )));
            }
        }
        // A dangling link exists too: the rename would replace it.
        if self.path.symlink_metadata().is_ok() && !force {
            return Err(bad(format!(
                "exists; pass --force to replace it, or choose another {}",
                self.flag
            )));
        }
        super::check_storage(dir).map_err(bad)?;
        // Found now rather than after the work (a bench takes minutes).
        let probe = dir.join(format!(".facl-write-check-{}", std::process::id()));
        std::fs::File::create(&probe)
            .and_then(|_| std::fs::remove_file(&probe))
            .map_err(|e| bad(format!("cannot write in {}: {e}", dir.display())))
    }
}

/// Whether `a` and `b` are one file (links followed): the same device and inode on unix,
/// elsewhere the same canonical path. A path that does not exist is no file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(a), Ok(b)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return a.dev() == b.dev() && a.ino() == b.ino();
        }
    }
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
