//! Why a sweep's files could not be read, written or drawn. Each text is a whole sentence
//! that names the file, as the CLI prints it.

use std::fmt;
use std::path::PathBuf;

/// A file of the sweep (its tables, figures, shard manifests and cell results) that could
/// not be read, written or drawn.
#[derive(Debug)]
pub enum FileError {
    /// The file system refused to create, write or rename `path`.
    Write {
        /// The file or directory.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// `path` could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: xpdcs_files::ReadError,
    },
    /// `path` is relative and the working directory is unknown.
    Absolute {
        /// The path as given.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// The plotting library failed to draw the figure `path`.
    Figure {
        /// The figure's file.
        path: PathBuf,
        /// The plotting library's own words (its error type is generic over the backend).
        reason: String,
    },
    /// A shard's file holds what no shard of this sweep wrote.
    Shard {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        damage: ShardDamage,
    },
    /// A cell's result holds a number a shard cannot keep exactly.
    Inexact {
        /// The cell's index in the grid.
        index: usize,
        /// The cell's label.
        label: String,
    },
}

/// What is wrong with a shard's file.
#[derive(Debug)]
pub enum ShardDamage {
    /// `shard.json` does not parse as a manifest.
    NotAManifest(serde_json::Error),
    /// A manifest of another format version.
    Format {
        /// The format it says it is.
        found: String,
        /// The format this build writes.
        expected: &'static str,
    },
    /// A cell's file does not parse.
    Damaged(serde_json::Error),
    /// A whole cell file, of another cell than its name says.
    Foreign {
        /// The cell it should hold.
        index: usize,
        /// The cell it holds.
        holds: usize,
        /// The label of the cell it holds.
        label: String,
    },
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FileError::Write { path, source } | FileError::Absolute { path, source } => {
                write!(f, "{}: {source}", path.display())
            }
            FileError::Read { path, source } => write!(f, "{}: {source}", path.display()),
            FileError::Figure { path, reason } => {
                write!(f, "{}: cannot draw the plot: {reason}", path.display())
            }
            FileError::Shard { path, damage } => {
                write!(f, "{}: ", path.display())?;
                match damage {
                    ShardDamage::NotAManifest(e) => write!(
                        f,
                        "not a shard's manifest ({e}); a shard directory is what `xpdcs sweep --shard K/N --out DIR` wrote"
                    ),
                    ShardDamage::Format { found, expected } => write!(
                        f,
                        "written as '{found}', not '{expected}': rerun the shard with this xpdcs"
                    ),
                    ShardDamage::Damaged(e) => write!(
                        f,
                        "damaged ({e}); delete it and rerun the shard with --resume"
                    ),
                    ShardDamage::Foreign {
                        index,
                        holds,
                        label,
                    } => write!(
                        f,
                        "holds cell {holds} ({label}), not cell {index} of this grid"
                    ),
                }
            }
            FileError::Inexact { index, label } => write!(
                f,
                "cell {index} ({label}): its result holds a value JSON cannot keep exactly (NaN or infinity)"
            ),
        }
    }
}

impl std::error::Error for FileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FileError::Write { source, .. } | FileError::Absolute { source, .. } => Some(source),
            FileError::Read { source, .. } => Some(source),
            FileError::Shard {
                damage: ShardDamage::NotAManifest(e) | ShardDamage::Damaged(e),
                ..
            } => Some(e),
            _ => None,
        }
    }
}

impl FileError {
    /// A closure for `map_err` that names `path` in a write error.
    pub(crate) fn writing(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> FileError {
        let path = path.to_path_buf();
        move |source| FileError::Write { path, source }
    }

    /// A closure for `map_err` that names `path` in a read error.
    pub(crate) fn reading(
        path: &std::path::Path,
    ) -> impl FnOnce(xpdcs_files::ReadError) -> FileError {
        let path = path.to_path_buf();
        move |source| FileError::Read { path, source }
    }
}
