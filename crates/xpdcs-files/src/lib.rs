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

/// Why a file could not be read, as a sentence to follow `"cannot read <file>: "`.
pub fn read(path: &Path, max_bytes: u64) -> Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    if !meta.is_file() {
        return Err(
            "cannot read the file: it is not a regular file (a directory, FIFO or device)".into(),
        );
    }
    if meta.len() > max_bytes {
        return Err(format!(
            "cannot read the file: it has {} bytes, more than the {max_bytes} accepted",
            meta.len()
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(max_bytes + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot read the file: {e}"))?;
    // A file that grew while it was read is cut at the limit, not read without end.
    if bytes.len() as u64 > max_bytes {
        return Err(format!(
            "cannot read the file: it grew past the {max_bytes} bytes accepted"
        ));
    }
    Ok(bytes)
}

/// A text input: [`read`] within `max_bytes`, as UTF-8.
pub fn read_text(path: &Path, max_bytes: u64) -> Result<String, String> {
    String::from_utf8(read(path, max_bytes)?)
        .map_err(|e| format!("cannot read the file: it is not UTF-8 text ({e})"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        for path in ["/dev/zero", "/dev/null", "/"] {
            let err = read(Path::new(path), 1 << 20).unwrap_err();
            assert!(err.contains("not a regular file"), "{path}: {err}");
        }
    }

    #[test]
    fn a_file_over_the_limit_is_refused() {
        let path = std::env::temp_dir().join(format!("xpdcs-files-{}", std::process::id()));
        std::fs::write(&path, [0u8; 100]).unwrap();
        assert!(read(&path, 99).unwrap_err().contains("100 bytes"));
        assert_eq!(read(&path, 100).unwrap().len(), 100);
        std::fs::remove_file(&path).ok();
    }
}
