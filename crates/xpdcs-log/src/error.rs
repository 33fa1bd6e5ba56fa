//! Why a log could not be written ([`LogError`]) or read ([`ReadError`]), by what failed.

use std::path::PathBuf;

use crate::check::Corruption;

/// A log that cannot be written, by what failed.
#[derive(Debug, Clone, PartialEq)]
pub enum LogError {
    /// The file could not be created, written, finished or moved into place.
    File {
        /// The log's path (`--out`).
        path: PathBuf,
        /// Why, as the file system or the MCAP writer said it.
        reason: String,
    },
    /// The logger thread could not start, stopped after an earlier error, or panicked.
    Logger(String),
    /// A record the log cannot hold: a topic it does not have, a message its schema does
    /// not fit. The run's own records never are one; a caller of this API may hand one.
    Record(String),
    /// The live server (`--live`) could not be started.
    Live(String),
}

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LogError::File { path, reason } => write!(f, "{}: {reason}", path.display()),
            LogError::Logger(m) | LogError::Record(m) | LogError::Live(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for LogError {}

/// Why a log, or what is made from it, could not be read or written, by what failed.
#[derive(Debug)]
pub enum ReadError {
    /// The file itself: missing, not a regular file, too large.
    File(xpdcs_files::ReadError),
    /// Its bytes are damaged: where, and what ([`crate::check::check`]).
    Corrupt(Corruption),
    /// The MCAP reader failed on bytes the check passed: the file's error, contained
    /// ([`crate::check::contained`]), never a crash.
    Reader(String),
    /// A whole MCAP file that is not what was asked for: a message its schema does not
    /// decode, no run metadata, a topic it does not have, a layout of another version.
    Content(String),
    /// What the reader writes (`export`'s CSVs, `recover`'s log) could not be written.
    Output {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::File(e) => write!(f, "{e}"),
            ReadError::Corrupt(c) => write!(f, "{c}"),
            ReadError::Reader(m) => write!(f, "corrupted: the MCAP reader failed on it ({m})"),
            ReadError::Content(m) => f.write_str(m),
            ReadError::Output { path, reason } => write!(f, "{}: {reason}", path.display()),
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ReadError::File(e) => Some(e),
            ReadError::Corrupt(c) => Some(c),
            _ => None,
        }
    }
}

impl From<xpdcs_files::ReadError> for ReadError {
    fn from(e: xpdcs_files::ReadError) -> Self {
        ReadError::File(e)
    }
}

impl From<Corruption> for ReadError {
    fn from(c: Corruption) -> Self {
        ReadError::Corrupt(c)
    }
}
