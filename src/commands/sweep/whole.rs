//! The whole grid on this machine.

use std::path::Path;
use std::time::Instant;

use super::cells::{self, Sweep};
use super::outdir::Destination;
use crate::commands::CliError;

/// The whole grid on this machine.
pub fn run(sweep: &Sweep, out: Option<&Path>, logs: bool) -> Result<(), CliError> {
    let grid = &sweep.grid;
    let out = out.map_or_else(
        || cells::default_out(sweep.config, &sweep.overrides),
        Path::to_path_buf,
    );
    let destination = Destination::prepare(&out, logs)?;
    let all: Vec<usize> = (0..grid.cells.len()).collect();
    let simulated = cells::simulated_s(grid, &all);
    errln!(
        "sweep of {} cells from {} ({simulated:.0} simulated s) on {} threads...",
        grid.cells.len(),
        sweep.config.display(),
        sweep.jobs
    );
    let started = Instant::now();
    let results = cells::run_cells(
        grid,
        &all,
        sweep.jobs,
        destination.logs.clone(),
        |_, _, _| Ok(()),
    )?;
    let wall = started.elapsed().as_secs_f64();
    let interrupted = xpdcs_runtime::termination_requested();
    let (target, files) = destination.finish(grid, &grid.inputs(), &results, interrupted)?;
    out!("{}", xpdcs_sweep::table::markdown(grid, &results));
    outln!(
        "\n{} cells, {simulated:.0} simulated s in {wall:.1} s wall ({:.1} simulated s per wall s) on {} threads",
        grid.cells.len(),
        simulated / wall,
        sweep.jobs
    );
    for f in files {
        outln!("wrote {}", f.display());
    }
    if interrupted {
        let finished = results.iter().filter(|r| r.is_ok()).count();
        return Err(CliError::Run(format!(
            "interrupted by a signal: {finished} of {} cells finished; their results are in {} ({} is unchanged)",
            grid.cells.len(),
            target.display(),
            out.display()
        )));
    }
    cells::failures(grid, &results)
}
