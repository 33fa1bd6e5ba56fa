//! `xpdcs sweep CONFIG --shard K/N`: one shard of a sweep, for a cluster's job array, and
//! `--estimate`, what a shard (or the whole sweep) would run and for how long.

use std::path::{Path, PathBuf};
use std::time::Instant;

use xpdcs_sweep::Grid;
use xpdcs_sweep::shard::{self, Cost, ShardId, ShardManifest};

use super::cells::{self, Sweep};
use super::outdir;
use crate::commands::CliError;

/// The cells of shard `id` (all of them without one), and every cell's cost.
fn planned(grid: &Grid, id: Option<ShardId>) -> (Vec<usize>, Vec<Cost>) {
    let costs: Vec<Cost> = grid.cells.iter().map(Cost::of).collect();
    let cells = match id {
        Some(id) => shard::partition(&ns(&costs), id.count).swap_remove(id.index - 1),
        None => (0..grid.cells.len()).collect(),
    };
    (cells, costs)
}

fn ns(costs: &[Cost]) -> Vec<u64> {
    costs.iter().map(Cost::ns).collect()
}

/// Predicted wall seconds of `cells` on `jobs` threads: their costs spread as the runner
/// takes them, the longest thread's sum.
fn predicted_wall_s(cells: &[usize], costs: &[Cost], jobs: usize) -> f64 {
    let mine: Vec<u64> = cells.iter().map(|&i| costs[i].ns()).collect();
    let busiest = shard::partition(&mine, jobs.max(1))
        .iter()
        .map(|t| t.iter().map(|&k| mine[k]).sum::<u64>())
        .max()
        .unwrap_or(0);
    busiest as f64 * 1e-9
}

/// `--estimate`: the cells and their predicted wall time, nothing run.
pub fn estimate(sweep: &Sweep, id: Option<ShardId>) -> Result<(), CliError> {
    let grid = &sweep.grid;
    let (cells, costs) = planned(grid, id);
    let what = id.map_or("the whole sweep".to_string(), |id| format!("shard {id}"));
    outln!(
        "{what} of {}: {} of {} cells",
        sweep.config.display(),
        cells.len(),
        grid.cells.len()
    );
    for &i in &cells {
        let c = costs[i];
        outln!(
            "  {i:>5}  {}  {} cycles x {} events, {:.3} s predicted",
            grid.cells[i].label(),
            c.cycles,
            c.events_per_cycle,
            c.ns() as f64 * 1e-9
        );
    }
    let cpu: u64 = cells.iter().map(|&i| costs[i].ns()).sum();
    outln!(
        "predicted: {:.1} CPU s, {:.1} s wall on {} threads (one core of this project's 2-core machine per thread; scale for yours)",
        cpu as f64 * 1e-9,
        predicted_wall_s(&cells, &costs, sweep.jobs),
        sweep.jobs,
    );
    Ok(())
}

/// Run shard `id` into its directory, each cell stored as it ends.
pub fn run(
    sweep: &Sweep,
    id: ShardId,
    out: Option<&Path>,
    logs: bool,
    resume: bool,
) -> Result<(), CliError> {
    let grid = &sweep.grid;
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| {
        let whole = cells::default_out(sweep.config, &sweep.overrides);
        let name = whole
            .file_name()
            .map_or("sweep".into(), |n| n.to_string_lossy().into_owned());
        whole.with_file_name(format!("{name}.shard-{}-of-{}", id.index, id.count))
    });
    let out = outdir::resolved(&out)?;
    let costs = ns(&grid.cells.iter().map(Cost::of).collect::<Vec<_>>());
    let mut manifest = ShardManifest::plan(sweep.config, grid, &sweep.overrides, id, &costs)
        .map_err(CliError::input)?;
    let cells = manifest.cells.clone();
    let earlier = prepare(&out, &manifest, resume)?;
    manifest.wall_s = earlier.as_ref().map_or(0.0, |m| m.wall_s);
    manifest.save(&out).map_err(CliError::run)?;
    let done = shard::stored_cells(&out, &manifest, grid).map_err(CliError::input)?;
    let todo: Vec<usize> = cells
        .iter()
        .zip(&done)
        .filter(|(_, d)| d.is_none())
        .map(|(&i, _)| i)
        .collect();
    let logs = logs.then(|| out.join("logs"));
    if let Some(logs) = &logs {
        std::fs::create_dir_all(logs)
            .map_err(|e| CliError::Input(format!("--out {}: {e}", logs.display())))?;
    }
    errln!(
        "shard {id} of {}: {} of {} cells ({:.0} simulated s), {} already done, on {} threads...",
        sweep.config.display(),
        todo.len(),
        cells.len(),
        cells::simulated_s(grid, &todo),
        cells.len() - todo.len(),
        sweep.jobs
    );
    let started = Instant::now();
    let results = cells::run_cells(grid, &todo, sweep.jobs, logs, |i, outcome, wall| {
        // A cell a signal stopped has no result: a resumed shard runs it again.
        let stopped = matches!(outcome, Err(f) if f.outcome == xpdcs_runtime::Outcome::Interrupted);
        if stopped {
            return Ok(());
        }
        shard::store(&out, grid, i, outcome, wall)
    });
    manifest.wall_s += started.elapsed().as_secs_f64();
    manifest.save(&out).map_err(CliError::run)?;
    let results = results?;
    let unfinished = results
        .iter()
        .filter(|r| matches!(r, Err(f) if f.outcome == xpdcs_runtime::Outcome::Interrupted))
        .count();
    let failed = results.len() - unfinished - results.iter().filter(|r| r.is_ok()).count();
    outln!(
        "shard {id}: {} of {} cells done in {:.1} s wall this run ({:.1} s in all); wrote {}",
        cells.len() - unfinished,
        cells.len(),
        started.elapsed().as_secs_f64(),
        manifest.wall_s,
        out.display()
    );
    if failed > 0 {
        // A cell that diverged or failed is a result, a row of the merged table, as in a
        // whole sweep; the merge reports it and exits 1. The shard itself is complete.
        outln!("{failed} of its cells failed; `xpdcs sweep merge` lists them");
    }
    if unfinished > 0 {
        return Err(CliError::Run(format!(
            "interrupted by a signal: {unfinished} of shard {id}'s {} cells have no result; rerun the same command with --resume to run only those",
            cells.len()
        )));
    }
    Ok(())
}

/// Make `out` ready for the shard `manifest` describes, and return the manifest of the
/// run it resumes. `out` must be new, empty, or a shard's directory; with `resume` a shard
/// of the same grid and partition keeps its cells, without it a shard's cells are removed
/// (only the files a shard writes).
fn prepare(
    out: &Path,
    manifest: &ShardManifest,
    resume: bool,
) -> Result<Option<ShardManifest>, CliError> {
    let refuse = |why: String| CliError::Input(format!("--out {}: {why}", out.display()));
    if out.exists() && !out.is_dir() {
        return Err(refuse(
            "exists and is not a directory; a shard writes into a directory".into(),
        ));
    }
    let empty = !out.exists() || std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_none());
    let earlier = if empty {
        None
    } else {
        match ShardManifest::read(out).map_err(CliError::input)? {
            Some(m) => Some(m),
            None => {
                return Err(refuse(
                    "holds files but no shard.json; a shard writes into a new directory, an empty one or an earlier shard's".into(),
                ));
            }
        }
    };
    std::fs::create_dir_all(out).map_err(|e| refuse(format!("cannot create it: {e}")))?;
    let Some(earlier) = earlier else {
        return Ok(None);
    };
    let same = earlier.fingerprint == manifest.fingerprint
        && earlier.shard == manifest.shard
        && earlier.cells == manifest.cells
        && earlier.written_by == manifest.written_by;
    if resume && !same {
        return Err(refuse(format!(
            "holds shard {} of another grid, partition or build ({}); resume it with the command that made it, or drop --resume to start this shard afresh there",
            earlier.shard, earlier.fingerprint
        )));
    }
    // A kill mid-write leaves a cell's temporary file: never a result, so always removed.
    for relative in shard_files(out) {
        let temporary = relative
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if temporary || !resume {
            let _ = std::fs::remove_file(out.join(relative));
        }
    }
    Ok(resume.then_some(earlier))
}

/// The files a shard writes in its directory: cells/NNNNN.json (written as
/// cells/.NNNNN.json.PID first) and logs/*.mcap; the manifest is rewritten in place.
fn shard_files(dir: &Path) -> Vec<PathBuf> {
    outdir::files_under(dir)
        .into_iter()
        .filter(|f| {
            let cell = f.strip_prefix("cells/").is_some_and(is_cell_file);
            let log = f.starts_with("logs/") && f.ends_with(".mcap") && !f[5..].contains('/');
            cell || log
        })
        .map(PathBuf::from)
        .collect()
}

/// `NNNNN.json`, or the temporary `.NNNNN.json.PID` it is written as.
fn is_cell_file(name: &str) -> bool {
    let whole = match name.strip_prefix('.') {
        Some(temporary) => temporary.rsplit_once('.').map(|(whole, _pid)| whole),
        None => Some(name),
    };
    whole
        .and_then(|w| w.strip_suffix(".json"))
        .is_some_and(|n| n.len() == 5 && n.bytes().all(|b| b.is_ascii_digit()))
}
