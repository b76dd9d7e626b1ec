//! Errors as values. Bad input names the file, the key and what is allowed (exit status 2);
//! anything that goes wrong while running exits with status 1.

use std::path::{Path, PathBuf};

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A problem with one key of an input, before the file it came from is known.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyError {
    pub key: String,
    pub message: String,
}

impl KeyError {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }

    pub fn in_file(self, file: &Path) -> Error {
        Error::BadInput {
            file: file.to_path_buf(),
            key: self.key,
            message: self.message,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{}: {key}: {message}", file.display())]
    BadInput {
        file: PathBuf,
        key: String,
        message: String,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Run(String),
}

impl Error {
    pub fn bad_input(file: &Path, key: impl Into<String>, message: impl Into<String>) -> Self {
        KeyError::new(key, message).in_file(file)
    }

    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Exit status of the CLI for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::BadInput { .. } => 2,
            Self::Io { .. } | Self::Run(_) => 1,
        }
    }
}
