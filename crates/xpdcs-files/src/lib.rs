//! Reading the files a user names: only regular files (a FIFO blocks forever, `/dev/zero`
//! never ends), and never more than a stated size, checked before reading. Every input of
//! xpdcs (topologies, experiments, URDF, logs) is read here.

use std::io::Read;
use std::path::Path;

/// The largest TOML input (a topology or an experiment; the shipped ones have 2 kB). The
/// TOML parser holds about 24 bytes per byte of text.
pub const MAX_TOML_BYTES: u64 = 1 << 20;

/// The largest URDF input: 20,000 links take about 5 MiB.
pub const MAX_URDF_BYTES: u64 = 32 << 20;

/// The largest log read (`report` holds it whole): about 2.6 simulated hours of a logged
/// run on the star.
pub const MAX_LOG_BYTES: u64 = 4 << 30;

/// Why a file could not be read. Its text is a sentence to follow `"<file>: "`.
#[derive(Debug)]
pub enum ReadError {
    /// The file system refused: it does not exist, or may not be read.
    Io(std::io::Error),
    /// A directory, FIFO or device: never read, since one may block or never end.
    NotAFile,
    /// Larger than the limit (`size` before reading, or the limit plus one when it grew
    /// while read).
    TooLarge {
        /// Its size, bytes.
        size: u64,
        /// The limit, bytes.
        limit: u64,
        /// It grew past the limit while it was read.
        grew: bool,
    },
    /// Not UTF-8 text, where text was wanted.
    NotText(std::string::FromUtf8Error),
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("cannot read the file: ")?;
        match self {
            ReadError::Io(e) => write!(f, "{e}"),
            ReadError::NotAFile => {
                f.write_str("it is not a regular file (a directory, FIFO or device)")
            }
            ReadError::TooLarge {
                limit, grew: true, ..
            } => write!(f, "it grew past the {limit} bytes accepted"),
            ReadError::TooLarge { size, limit, .. } => {
                write!(f, "it has {size} bytes, more than the {limit} accepted")
            }
            ReadError::NotText(e) => write!(f, "it is not UTF-8 text ({e})"),
        }
    }
}

impl std::error::Error for ReadError {}

/// The bytes of the regular file `path`, at most `max_bytes` of them.
pub fn read(path: &Path, max_bytes: u64) -> Result<Vec<u8>, ReadError> {
    let meta = std::fs::metadata(path).map_err(ReadError::Io)?;
    if !meta.is_file() {
        return Err(ReadError::NotAFile);
    }
    if meta.len() > max_bytes {
        return Err(ReadError::TooLarge {
            size: meta.len(),
            limit: max_bytes,
            grew: false,
        });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(max_bytes + 1).read_to_end(&mut bytes))
        .map_err(ReadError::Io)?;
    // A file that grew while it was read is cut at the limit, not read without end.
    if bytes.len() as u64 > max_bytes {
        return Err(ReadError::TooLarge {
            size: bytes.len() as u64,
            limit: max_bytes,
            grew: true,
        });
    }
    Ok(bytes)
}

/// A text input: [`read`] within `max_bytes`, as UTF-8.
pub fn read_text(path: &Path, max_bytes: u64) -> Result<String, ReadError> {
    String::from_utf8(read(path, max_bytes)?).map_err(ReadError::NotText)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        for path in ["/dev/zero", "/dev/null", "/"] {
            let err = read(Path::new(path), 1 << 20).unwrap_err();
            assert!(matches!(err, ReadError::NotAFile), "{path}: {err}");
            assert!(
                err.to_string().contains("not a regular file"),
                "{path}: {err}"
            );
        }
    }

    #[test]
    fn a_file_over_the_limit_is_refused() {
        let path = std::env::temp_dir().join(format!("xpdcs-files-{}", std::process::id()));
        std::fs::write(&path, [0u8; 100]).unwrap();
        let err = read(&path, 99).unwrap_err();
        assert!(
            matches!(
                err,
                ReadError::TooLarge {
                    size: 100,
                    limit: 99,
                    grew: false
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("100 bytes"), "{err}");
        assert_eq!(read(&path, 100).unwrap().len(), 100);
        std::fs::remove_file(&path).ok();
    }
}
