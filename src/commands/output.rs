//! The one rule for everything a command writes: an output never replaces or deletes a file
//! that xpdcs did not write, nor any of the command's inputs, however the path is spelt
//! (`.`, `..`, a symlink, a hard link).
//!
//! - A single file (`run --out`, `recover -o`) may replace only an MCAP log whose header
//!   names xpdcs as its writer ([`xpdcs_log::written_by_xpdcs`]).
//! - A directory of files (`export --csv`, `sweep --out`) keeps a manifest, [`MANIFEST`],
//!   of the files xpdcs wrote into it; only those may be replaced or removed.

use std::collections::BTreeSet;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use super::CliError;

/// The manifest of an output directory: one path a line, relative to the directory.
pub const MANIFEST: &str = ".xpdcs-files";

/// Whether `a` and `b` are the same file (one inode), whatever their spelling.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// What writes: "run", "export", ... for the messages.
#[derive(Debug, Clone, Copy)]
pub struct Writer<'a> {
    /// The command: "run", "export", "recovery", "sweep".
    pub command: &'a str,
    /// Its output option, e.g. "--out".
    pub flag: &'a str,
    /// The files it reads, none of which it may write.
    pub inputs: &'a [&'a Path],
}

/// `target`, which the writer's option `given` leads to, is none of its inputs.
fn not_an_input(w: &Writer, given: &Path, target: &Path) -> Result<(), CliError> {
    match w.inputs.iter().find(|i| same_file(target, i)) {
        Some(input) => Err(CliError::Input(format!(
            "{} {}: {}is an input of this {} ({}); writing would replace it: choose another path",
            w.flag,
            given.display(),
            if given == target {
                String::new()
            } else {
                format!("{} ", target.display())
            },
            w.command,
            input.display()
        ))),
        None => Ok(()),
    }
}

/// Refuse a single-file output that cannot take a file, names an input, or would replace a
/// file xpdcs did not write.
pub fn file(w: &Writer, out: &Path) -> Result<(), CliError> {
    let bad = |what: String| CliError::Input(format!("{} {}: {what}", w.flag, out.display()));
    if out.as_os_str().is_empty() || out.file_name().is_none() {
        return Err(bad("names no file; give a path such as run.mcap".into()));
    }
    if let Ok(meta) = std::fs::metadata(out)
        && !meta.is_file()
    {
        return Err(bad(
            "exists and is not a regular file; name a new or existing .mcap file".into(),
        ));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(bad(format!(
            "its directory {} does not exist; create it first",
            parent.display()
        )));
    }
    not_an_input(w, out, out)?;
    if out.exists() && !xpdcs_log::written_by_xpdcs(out) {
        return Err(bad(
            "exists and is not a log xpdcs wrote, so it is not replaced: move it, or name a new file".into(),
        ));
    }
    Ok(())
}

/// The files xpdcs wrote into an output directory, by its manifest.
#[derive(Debug, Default)]
pub struct Manifest {
    files: BTreeSet<String>,
}

impl Manifest {
    /// The manifest of `dir` (empty where it has none).
    pub fn of(dir: &Path) -> Manifest {
        let text = std::fs::read_to_string(dir.join(MANIFEST)).unwrap_or_default();
        Manifest {
            files: text
                .lines()
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect(),
        }
    }

    /// Whether xpdcs wrote `relative` there.
    pub fn lists(&self, relative: &str) -> bool {
        self.files.contains(relative)
    }

    /// The listed files.
    pub fn files(&self) -> impl Iterator<Item = &str> {
        self.files.iter().map(String::as_str)
    }

    /// Record `relative` as written by xpdcs.
    pub fn add(&mut self, relative: &str) {
        self.files.insert(relative.to_string());
    }

    /// Write the manifest into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), CliError> {
        let mut text = String::new();
        for f in &self.files {
            text.push_str(f);
            text.push('\n');
        }
        let path = dir.join(MANIFEST);
        std::fs::write(&path, text).map_err(|e| CliError::Run(format!("{}: {e}", path.display())))
    }
}

/// `target` (a file xpdcs is about to write into `dir`) may be written: it does not exist,
/// or the manifest lists it, and it is none of `inputs`.
pub fn may_write_in(
    w: &Writer,
    dir: &Path,
    manifest: &Manifest,
    relative: &str,
) -> Result<PathBuf, CliError> {
    let target = dir.join(relative);
    not_an_input(w, dir, &target)?;
    if std::fs::symlink_metadata(&target).is_ok() && !manifest.lists(relative) {
        return Err(CliError::Input(format!(
            "{} {}: {} exists and xpdcs did not write it (it is not in {MANIFEST}), so it is not replaced: move it, or name another directory",
            w.flag,
            dir.display(),
            target.display()
        )));
    }
    Ok(target)
}
