//! Library errors. Every variant names the file (when there is one) and says what is wrong
//! and, where it helps, what to do about it, so the CLI can print it as one line.

use std::path::{Path, PathBuf};

/// Result alias for the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in lavascape's library code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A file was read but its contents are not what lavascape can use.
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
    /// A parameter, option or scene value is out of range.
    #[error("{0}")]
    Invalid(String),
    /// The run was interrupted (Ctrl-C or SIGTERM) after saving a checkpoint.
    #[error("interrupted: the campaign's state is saved in {}; continue with --resume", checkpoint.display())]
    Interrupted { checkpoint: PathBuf },
}

impl Error {
    /// A format error for `path` with a message.
    pub fn format(path: &Path, message: impl Into<String>) -> Self {
        Error::Format {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// An I/O error for `path`.
    pub fn io(path: &Path, error: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            error,
        }
    }

    /// An invalid-input error.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid(message.into())
    }
}
