//! Where a sweep's results go, and what it may replace there: a directory that is new,
//! empty, or an earlier sweep's (its manifest lists what xpdcs wrote). Results are built in
//! a staging directory beside it and moved in when whole.

use std::path::{Path, PathBuf};

use xpdcs_sweep::{CellOutcome, Grid};

use crate::commands::CliError;
use crate::commands::output::{self, Manifest, Writer};

/// Where a sweep's results go, checked before any cell runs (finding it unusable after an
/// hour of cells would lose them), with the staging directory beside it that the results
/// are built in. Once they are whole they replace what an earlier sweep wrote there
/// ([`replace`]): it never mixes two sweeps' files, nor touches one that no sweep
/// wrote.
pub struct Destination {
    out: PathBuf,
    pub staging: PathBuf,
    /// The staging directory's `logs/`, when cells write logs.
    pub logs: Option<PathBuf>,
}

impl Destination {
    pub fn prepare(out: &Path, logs: bool) -> Result<Destination, CliError> {
        let out = resolved(out)?;
        replaceable(&out)?;
        remove_abandoned(&out);
        let staging = staging_dir(&out, "partial");
        let logs = logs.then(|| staging.join("logs"));
        for dir in [Some(&staging), logs.as_ref()].into_iter().flatten() {
            std::fs::create_dir_all(dir).map_err(|e| {
                CliError::Input(format!(
                    "--out {}: cannot create {}: {e}",
                    out.display(),
                    dir.display()
                ))
            })?;
        }
        Ok(Destination { out, staging, logs })
    }

    /// Write the tables and figures of `results` and move them in: into the results
    /// directory, or for an interrupted sweep beside it (`DIR.interrupted`), which then
    /// stays as it was. No output may replace one of `inputs`. Returns where they went,
    /// and the files.
    pub fn finish(
        self,
        grid: &Grid,
        inputs: &[PathBuf],
        results: &[CellOutcome],
        interrupted: bool,
    ) -> Result<(PathBuf, Vec<PathBuf>), CliError> {
        let target = if interrupted {
            staging_dir(&self.out, "interrupted")
        } else {
            self.out.clone()
        };
        let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
        let writer = Writer {
            command: "sweep",
            flag: "--out",
            inputs: &inputs,
        };
        let files = xpdcs_sweep::write_outputs(grid, results, &self.staging).map_err(|e| {
            let _ = std::fs::remove_dir_all(&self.staging);
            CliError::run(e)
        })?;
        // A refused move keeps the results in the staging directory, and says where.
        replace(&self.staging, &target, &writer)?;
        let files = files
            .iter()
            .map(|f| target.join(f.strip_prefix(&self.staging).unwrap_or(f)))
            .collect();
        Ok((target, files))
    }
}

/// A directory beside `out` for this sweep's files: `.<name>.<what>-<pid>` while it is
/// written, `<name>.interrupted` for the cells of an interrupted sweep.
fn staging_dir(out: &Path, what: &str) -> PathBuf {
    let name = out
        .file_name()
        .map_or("sweep".into(), |n| n.to_string_lossy().into_owned());
    let file = if what == "interrupted" {
        format!("{name}.interrupted")
    } else {
        format!(".{name}.{what}-{}", std::process::id())
    };
    out.parent().unwrap_or(Path::new(".")).join(file)
}

/// `out` as an absolute path without `.`, `..` or symlinks in it (so that its staging
/// directory is beside it, never inside): its longest existing part resolved, the rest
/// (directories the sweep will create) appended.
pub fn resolved(out: &Path) -> Result<PathBuf, CliError> {
    let refuse = |why: String| CliError::Input(format!("--out {}: {why}", out.display()));
    let mut existing = if out.as_os_str().is_empty() {
        Path::new(".")
    } else {
        out
    };
    let mut rest = Vec::new();
    let real = loop {
        match existing.canonicalize() {
            Ok(real) => break real,
            Err(e) => {
                let (Some(name), Some(parent)) = (existing.file_name(), existing.parent()) else {
                    return Err(refuse(format!("cannot be used: {e}")));
                };
                rest.push(name.to_owned());
                existing = if parent.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    parent
                };
            }
        }
    };
    let resolved = rest.iter().rev().fold(real, |p, name| p.join(name));
    if resolved.parent().is_none() {
        return Err(refuse(
            "is the root directory; name a directory for the results".into(),
        ));
    }
    Ok(resolved)
}

/// The files of `dir` a sweep wrote: its manifest's, or in a directory from before
/// manifests that holds a results.csv, what sweeps wrote then (results.*, figures, logs/).
fn sweep_files(dir: &Path) -> Option<Manifest> {
    if dir.join(output::MANIFEST).is_file() {
        return Some(Manifest::of(dir));
    }
    if !dir.join("results.csv").is_file() {
        return None;
    }
    let mut m = Manifest::default();
    for relative in files_under(dir) {
        let ours = relative == "results.csv"
            || relative == "results.md"
            || (relative.ends_with(".svg") && !relative.contains('/'))
            || (relative.starts_with("logs/") && relative.ends_with(".mcap"));
        if ours {
            m.add(&relative);
        }
    }
    Some(m)
}

/// Every regular file under `dir`, as a path relative to it with '/' separators.
pub fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(dir.join(&rel)) else {
            continue;
        };
        for e in entries.flatten() {
            let path = rel.join(e.file_name());
            match e.file_type() {
                Ok(t) if t.is_dir() => stack.push(path),
                Ok(t) if t.is_file() => out.push(path.to_string_lossy().replace('\\', "/")),
                _ => {}
            }
        }
    }
    out.sort();
    out
}

/// `out` may take a sweep's results: it does not exist, or it is an empty directory or a
/// sweep's (it has a manifest, or a results.csv from before manifests). Anything else is
/// the user's, and is refused.
fn replaceable(out: &Path) -> Result<(), CliError> {
    if !out.exists() {
        return Ok(());
    }
    let refuse = |why: &str| {
        Err(CliError::Input(format!(
            "--out {}: {why}; a sweep writes into a new directory, an empty one or a previous sweep's",
            out.display()
        )))
    };
    if !out.is_dir() {
        return refuse("exists and is not a directory");
    }
    let empty = std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_none());
    if empty || sweep_files(out).is_some() {
        Ok(())
    } else {
        refuse("is a directory that holds no sweep's results.csv or .xpdcs-files")
    }
}

/// Staging directories of sweeps that were killed (their process is gone) beside `out`:
/// sweeps made them, and no sweep will finish them.
fn remove_abandoned(out: &Path) {
    let (Some(parent), Some(name)) = (out.parent(), out.file_name()) else {
        return;
    };
    let prefix = format!(".{}.partial-", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let dead = file
            .strip_prefix(&prefix)
            .and_then(|pid| pid.parse::<u32>().ok())
            .is_some_and(|pid| {
                pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists()
            });
        if dead && e.file_type().is_ok_and(|t| t.is_dir()) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Move the finished `staging` directory's files into `target`: the files an earlier
/// sweep wrote there are replaced or removed, every other file stays, and a file of the
/// same name that a sweep did not write stops the move (`staging` then keeps the results).
fn replace(staging: &Path, target: &Path, writer: &Writer) -> Result<(), CliError> {
    let failed = |path: &Path, e: std::io::Error| CliError::Run(format!("{}: {e}", path.display()));
    let new = files_under(staging);
    let mut manifest = Manifest::default();
    for f in &new {
        manifest.add(f);
    }
    if !target.exists() {
        manifest.save(staging)?;
        return std::fs::rename(staging, target).map_err(|e| failed(target, e));
    }
    let old = sweep_files(target).unwrap_or_default();
    for f in &new {
        output::may_write_in(writer, target, &old, f).map_err(|e| {
            CliError::Run(format!(
                "{e}\n  the sweep's results are in {}",
                staging.display()
            ))
        })?;
    }
    for f in old.files().filter(|f| !manifest.lists(f)) {
        let _ = std::fs::remove_file(target.join(f));
    }
    for f in &new {
        let to = target.join(f);
        if let Some(dir) = to.parent() {
            std::fs::create_dir_all(dir).map_err(|e| failed(dir, e))?;
        }
        std::fs::rename(staging.join(f), &to).map_err(|e| failed(&to, e))?;
    }
    manifest.save(target)?;
    std::fs::remove_dir_all(staging).map_err(|e| failed(staging, e))
}
