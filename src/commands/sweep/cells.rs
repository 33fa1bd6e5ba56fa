//! What a whole sweep, a shard and a merge share: the loaded grid, running a list of its
//! cells with a progress bar, the failed cells, and the default results directory.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use xpdcs_sweep::{CellOutcome, FileError, Grid, Overrides, SweepOptions};

use crate::commands::CliError;
use crate::commands::progress::{Bar, with_bar};

/// A loaded sweep: its config, the command line's narrowing, every cell checked, and the
/// cores to run them on.
pub struct Sweep<'a> {
    pub config: &'a Path,
    pub overrides: Overrides,
    pub grid: Grid,
    pub jobs: usize,
}

/// Simulated seconds in cells `which`.
pub fn simulated_s(grid: &Grid, which: &[usize]) -> f64 {
    which.iter().map(|&i| grid.cells[i].duration_s).sum()
}

/// Run cells `which` on `jobs` threads with a progress bar and a line per finished cell;
/// `keep(index, outcome, wall_s)` is called as each ends (a shard stores it there). The
/// first error `keep` returns fails the sweep once the running cells are done.
pub fn run_cells(
    grid: &Grid,
    which: &[usize],
    jobs: usize,
    logs: Option<PathBuf>,
    keep: impl Fn(usize, &CellOutcome, f64) -> Result<(), FileError> + Sync,
) -> Result<Vec<CellOutcome>, CliError> {
    let counters = xpdcs_sweep::runner::counters(grid);
    let bar = Bar {
        counters: &which
            .iter()
            .map(|&i| counters[i].clone())
            .collect::<Vec<_>>(),
        runs: which
            .iter()
            .map(|&i| &grid.cells[i])
            .map(|c| (c.bound.topology.rate_hz, c.duration_s))
            .collect(),
    };
    let total = which.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let kept: Mutex<Result<(), FileError>> = Mutex::new(Ok(()));
    let options = SweepOptions { jobs, logs };
    let results = with_bar(bar, || {
        xpdcs_sweep::runner::run(grid, which, &options, &counters, |i, result, wall| {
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
            if let Err(e) = keep(i, result, wall) {
                let mut first = kept.lock().expect("no panic holds it");
                if first.is_ok() {
                    *first = Err(e);
                }
            }
        })
    });
    kept.into_inner()
        .expect("workers are done")
        .map_err(CliError::run)?;
    Ok(results)
}

/// A failed run for every failed cell, as the whole sweep and the merge report them.
pub fn failures(grid: &Grid, results: &[CellOutcome]) -> Result<(), CliError> {
    let failed: Vec<String> = grid
        .cells
        .iter()
        .zip(results)
        .filter_map(|(c, r)| r.as_ref().err().map(|e| format!("{}: {e}", c.label())))
        .collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Run(format!(
            "{} of {} cells failed:\n  {}",
            failed.len(),
            grid.cells.len(),
            failed.join("\n  ")
        )))
    }
}

/// `sweeps/<config name>`, or for a grid narrowed on the command line a directory named
/// after the narrowing (`sweeps/fig5-law-pd-omega-2-duration-2`), so that it never
/// replaces the whole grid's results.
pub fn default_out(config: &Path, o: &Overrides) -> PathBuf {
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
