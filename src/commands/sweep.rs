//! `xpdcs sweep`: run the grid of an experiment file's `[sweep]` table in parallel.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use xpdcs_control::Laws;
use xpdcs_sweep::{Grid, Overrides, SweepOptions};

use super::CliError;
use super::output::{self, Manifest, Writer};
use super::progress::{Bar, with_bar};

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// An experiment file with a [sweep] table (configs/fig5.toml, configs/network-study.toml).
    pub config: PathBuf,
    /// Where the CSV, the Markdown table and the figures go [default: sweeps/<config name>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Cells run at once, each on its own core [default: the machine's cores].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Only these registered laws, instead of the file's sweep.laws (e.g. pd,nlct).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LAWS",
        visible_alias = "laws"
    )]
    pub law: Option<Vec<String>>,
    /// Only these omegas (rad/s), instead of the file's sweep.omega (e.g. 2,8).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "W",
        allow_negative_numbers = true
    )]
    pub omega: Option<Vec<f64>>,
    /// Every cell this long (s), instead of the file's durations.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Also write each cell's MCAP log into <out>/logs (off by default: a 300 s cell's
    /// log is about 29 MB, and logging adds about 7 % to a cell's run time).
    #[arg(long)]
    pub logs: bool,
}

/// The most cells run at once: each is a thread holding a whole run.
const MAX_JOBS: usize = 256;

pub fn run(args: &SweepArgs, laws: &Laws) -> Result<(), CliError> {
    // From here a signal stops the sweep between cells instead of killing it mid-write.
    xpdcs_runtime::catch_termination();
    let omega = xpdcs_control::config::OMEGA;
    if let Some(w) = args.omega.iter().flatten().find(|w| !omega.admits(**w)) {
        return Err(CliError::Input(format!(
            "--omega {}: {} (the paper uses 2,4,6,8)",
            xpdcs_toml::readable(*w),
            omega.describe()
        )));
    }
    if let Some(d) = args.duration {
        super::run::check_duration(d)?;
    }
    if let Some(j) = args.jobs.filter(|j| !(1..=MAX_JOBS).contains(j)) {
        return Err(CliError::Input(format!(
            "--jobs {j}: allowed 1 to {MAX_JOBS} (default: the machine's cores; each job holds a run in memory)"
        )));
    }
    let overrides = Overrides {
        laws: args.law.clone(),
        omega: args.omega.clone(),
        duration_s: args.duration,
    };
    let grid =
        Grid::load(&args.config, &overrides, laws).map_err(|e| CliError::Input(e.to_string()))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&args.config, &overrides));
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    // The output directory before any cell runs: finding it unusable after an hour of cells
    // would lose them. Cells are written to a staging directory beside it, whose files
    // replace what an earlier sweep wrote there once the sweep is done (`replace`): it never
    // mixes two sweeps' files, nor touches one that no sweep wrote.
    let out = resolved(&out)?;
    replaceable(&out)?;
    remove_abandoned(&out);
    let staging = staging_dir(&out, "partial");
    let logs = args.logs.then(|| staging.join("logs"));
    for dir in [Some(&staging), logs.as_ref()].into_iter().flatten() {
        std::fs::create_dir_all(dir).map_err(|e| {
            CliError::Input(format!(
                "--out {}: cannot create {}: {e}",
                out.display(),
                dir.display()
            ))
        })?;
    }
    let simulated: f64 = grid.cells.iter().map(|c| c.duration_s).sum();
    errln!(
        "sweep of {} cells from {} ({simulated:.0} simulated s) on {jobs} threads...",
        grid.cells.len(),
        args.config.display()
    );
    let counters = xpdcs_sweep::runner::counters(&grid);
    let bar = Bar {
        counters: &counters,
        runs: grid
            .cells
            .iter()
            .map(|c| (c.bound.topology.rate_hz, c.duration_s))
            .collect(),
    };
    let started = Instant::now();
    let total = grid.cells.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let options = SweepOptions { jobs, logs };
    let results = with_bar(bar, || {
        xpdcs_sweep::runner::run(&grid, &options, &counters, |i, result, wall| {
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            let cell = &grid.cells[i];
            let what = match result {
                Ok(r) => {
                    let e0 = &r.summary.joints[grid.link0];
                    let e1 = &r.summary.joints[grid.link1];
                    format!("link 0 RMS {:.3e}, link 1 RMS {:.3e} rad", e0.rms, e1.rms)
                }
                Err(e) => format!("FAILED: {e}"),
            };
            // \r and padding overwrite the progress bar's line on a terminal.
            errln!(
                "\r[{n}/{total}] {}: {what} ({wall:.1} s){:20}",
                cell.label(),
                ""
            );
        })
    });
    let wall = started.elapsed().as_secs_f64();
    let interrupted = xpdcs_runtime::termination_requested();
    // An interrupted sweep's cells go beside the results, which stay as they were.
    let target = if interrupted {
        staging_dir(&out, "interrupted")
    } else {
        out.clone()
    };
    let inputs = grid.inputs();
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let writer = Writer {
        command: "sweep",
        flag: "--out",
        inputs: &inputs,
    };
    let files = xpdcs_sweep::write_outputs(&grid, &results, &staging).map_err(|e| {
        let _ = std::fs::remove_dir_all(&staging);
        CliError::Run(e)
    })?;
    // A refused move keeps the results in the staging directory, and says where.
    replace(&staging, &target, &writer).map_err(CliError::Run)?;
    let files: Vec<PathBuf> = files
        .iter()
        .map(|f| target.join(f.strip_prefix(&staging).unwrap_or(f)))
        .collect();
    out!("{}", xpdcs_sweep::table::markdown(&grid, &results));
    outln!(
        "\n{total} cells, {simulated:.0} simulated s in {wall:.1} s wall ({:.1} simulated s per wall s) on {jobs} threads",
        simulated / wall
    );
    for f in files {
        outln!("wrote {}", f.display());
    }
    if interrupted {
        let finished = results.iter().filter(|r| r.is_ok()).count();
        return Err(CliError::Run(format!(
            "interrupted by a signal: {finished} of {total} cells finished; their results are in {} ({} is unchanged)",
            target.display(),
            out.display()
        )));
    }
    let failed: Vec<String> = grid
        .cells
        .iter()
        .zip(&results)
        .filter_map(|(c, r)| r.as_ref().err().map(|e| format!("{}: {e}", c.label())))
        .collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Run(format!(
            "{} of {total} cells failed:\n  {}",
            failed.len(),
            failed.join("\n  ")
        )))
    }
}

/// `sweeps/<config name>`, or for a grid narrowed on the command line a directory named
/// after the narrowing (`sweeps/fig5-law-pd-omega-2-duration-2`), so that it never
/// replaces the whole grid's results.
fn default_out(config: &std::path::Path, o: &Overrides) -> PathBuf {
    let mut name = config
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    if let Some(laws) = &o.laws {
        name.push_str(&format!("-law-{}", laws.join("-")));
    }
    if let Some(omega) = &o.omega {
        let w: Vec<String> = omega.iter().map(|w| xpdcs_toml::readable(*w)).collect();
        name.push_str(&format!("-omega-{}", w.join("-")));
    }
    if let Some(d) = o.duration_s {
        name.push_str(&format!("-duration-{}", xpdcs_toml::readable(d)));
    }
    PathBuf::from("sweeps").join(name)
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
fn resolved(out: &Path) -> Result<PathBuf, CliError> {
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
fn files_under(dir: &Path) -> Vec<String> {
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
fn replace(staging: &Path, target: &Path, writer: &Writer) -> Result<(), String> {
    let new = files_under(staging);
    let mut manifest = Manifest::default();
    for f in &new {
        manifest.add(f);
    }
    if !target.exists() {
        manifest.save(staging)?;
        return std::fs::rename(staging, target).map_err(|e| format!("{}: {e}", target.display()));
    }
    let old = sweep_files(target).unwrap_or_default();
    for f in &new {
        output::may_write_in(writer, target, &old, f)
            .map_err(|e| format!("{e}\n  the sweep's results are in {}", staging.display()))?;
    }
    for f in old.files().filter(|f| !manifest.lists(f)) {
        let _ = std::fs::remove_file(target.join(f));
    }
    for f in &new {
        let to = target.join(f);
        if let Some(dir) = to.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        std::fs::rename(staging.join(f), &to).map_err(|e| format!("{}: {e}", to.display()))?;
    }
    manifest.save(target)?;
    std::fs::remove_dir_all(staging).map_err(|e| format!("{}: {e}", staging.display()))
}
