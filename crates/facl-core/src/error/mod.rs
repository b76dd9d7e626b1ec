//! Errors as values. Bad input names the file, the key and what is allowed (exit status 2);
//! anything that goes wrong while running exits with status 1; a run stopped by a signal after
//! saving a checkpoint exits with status 75.

pub mod check;
pub mod gpu;

pub use gpu::{GpuError, GpuErrorKind};

use std::path::{Path, PathBuf};

/// The engine's results: an [`Error`] unless said otherwise.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A problem with one key of an input, before the file it came from is known.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyError {
    /// The key, dotted as a user writes it (`learning.gamma`, `inputs[0].range`).
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl KeyError {
    /// An error about `key`.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }

    /// The error as one of `file`'s.
    pub fn in_file(self, file: &Path) -> Error {
        Error::BadInput {
            file: file.to_path_buf(),
            key: self.key,
            message: self.message,
        }
    }
}

/// The key of an error about a whole input file rather than one of its keys.
pub const WHOLE_FILE: &str = "(file)";

/// What names an input path, for the message when the path cannot be read.
#[derive(Debug, Clone, Copy)]
pub enum NamedBy<'a> {
    /// A command-line argument, such as `--init` or `CONFIG`.
    Arg(&'a str),
    /// A key of another input file, such as `experiment.target` of an experiment file.
    Key(&'a Path, &'a str),
}

/// Everything that can go wrong, each with the context a user needs to act on it; its kind
/// sets the CLI's exit status ([`Error::exit_code`]).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A key of an input file that is wrong: its file, key and what is allowed.
    #[error("{}: {key}: {message}", file.display())]
    BadInput {
        /// The file the key is in.
        file: PathBuf,
        /// The dotted key.
        key: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A command-line argument the command cannot take, named as typed (`--set game.penalt=0.3`).
    #[error("{argument}: {message}")]
    BadArgument {
        /// The argument as typed.
        argument: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A file that cannot be read or written.
    #[error("{}: {source}{}", path.display(), io_hint(source))]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A failure of the work itself, in a sentence (not the input's fault).
    #[error("{0}")]
    Run(String),
    /// The GPU path failed; its kind says whether the device is to blame (`--backend auto`
    /// then trains on the CPU path).
    #[error("{0}")]
    Gpu(#[from] GpuError),
    /// A signal stopped the command after it saved its work; the same command with `--resume`
    /// goes on from there (exit status [`INTERRUPTED_EXIT`]).
    #[error("{0}")]
    Interrupted(String),
}

impl From<GpuErrorKind> for Error {
    fn from(kind: GpuErrorKind) -> Self {
        Self::Gpu(kind.into())
    }
}

/// Exit status of a command stopped by SIGTERM or SIGINT after writing a checkpoint: sysexits'
/// `EX_TEMPFAIL`, "try again later", which a batch system's requeue can test for.
pub const INTERRUPTED_EXIT: i32 = 75;

/// What to do about an I/O error the user can fix. Files are written under temporary names and
/// renamed into place, so a failed write has left the earlier files as they were.
fn io_hint(source: &std::io::Error) -> &'static str {
    if is_disk_full(source) {
        "; the files already there are as they were: free space on that filesystem (or choose \
         another --out) and run the command again, with --resume to go on from its last \
         checkpoint or --force to start over"
    } else {
        ""
    }
}

/// A full filesystem or quota, also where the error comes wrapped in another `io::Error`.
fn is_disk_full(error: &std::io::Error) -> bool {
    use std::io::ErrorKind;
    matches!(
        error.kind(),
        ErrorKind::StorageFull | ErrorKind::QuotaExceeded
    ) || error
        .get_ref()
        .and_then(|inner| inner.downcast_ref::<std::io::Error>())
        .is_some_and(is_disk_full)
}

impl Error {
    /// An error about `key` of `file`.
    pub fn bad_input(file: &Path, key: impl Into<String>, message: impl Into<String>) -> Self {
        KeyError::new(key, message).in_file(file)
    }

    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// A user-supplied input that cannot be read is bad input: the message names the path,
    /// what names it and the reason. Any other error passes through, so a loader's whole result
    /// can go through this.
    pub fn named_by(self, named_by: NamedBy) -> Self {
        // A file that reads but is not what it should be is named by what named it too.
        if let Self::BadInput { file, key, message } = &self
            && key == WHOLE_FILE
        {
            return match named_by {
                NamedBy::Arg(arg) => Self::bad_input(file, arg, message.clone()),
                NamedBy::Key(other, key) => {
                    Self::bad_input(other, key, format!("{}: {message}", file.display()))
                }
            };
        }
        let Self::Io { path, source } = self else {
            return self;
        };
        match named_by {
            NamedBy::Arg(arg) => Self::bad_input(&path, arg, format!("cannot read: {source}")),
            NamedBy::Key(file, key) => Self::bad_input(
                file,
                key,
                format!("cannot read {}: {source}", path.display()),
            ),
        }
    }

    /// A GPU error said to be on adapter `name` (where it names none yet); any other error
    /// passes through.
    pub fn on_adapter(self, name: &str) -> Self {
        match self {
            Self::Gpu(error) => Self::Gpu(error.on(name)),
            other => other,
        }
    }

    /// Exit status of the CLI for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::BadInput { .. }
            | Self::BadArgument { .. }
            | Self::Gpu(GpuError {
                kind: GpuErrorKind::BadOption { .. },
                ..
            }) => 2,
            Self::Io { .. } | Self::Run(_) | Self::Gpu(_) => 1,
            Self::Interrupted(_) => INTERRUPTED_EXIT,
        }
    }
}

/// serde's type names in a user's words: "expected f32" → "expected a number"; a long value it
/// repeats is shortened (`crate::text::echo`).
pub fn plain_types(message: &str) -> String {
    let mut out = crate::text::echo_quoted(message);
    for (rust, words) in [
        ("f32", "a number"),
        ("f64", "a number"),
        ("u8", "a whole number ≥ 0"),
        ("u16", "a whole number ≥ 0"),
        ("u32", "a whole number ≥ 0"),
        ("u64", "a whole number ≥ 0"),
        ("usize", "a whole number ≥ 0"),
        ("i32", "a whole number"),
        ("i64", "a whole number"),
    ] {
        out = out.replace(&format!("expected {rust}"), &format!("expected {words}"));
    }
    out
}
