//! Run a grid's cells in parallel, each inline on its own thread (one core per cell is
//! the fastest mode: no wake-ups, no context switches) and each deterministic.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use xpdcs_control::Setpoint;
use xpdcs_runtime::Progress;
use xpdcs_runtime::{IsolationMode, RunOptions, Summary};

use crate::grid::{Cell, Grid};

/// At most this many points of each joint's error are kept for the plots.
pub const TRACE_POINTS: usize = 4000;

/// Runs up to this long (s) are plotted sample by sample, as figure 4; longer ones as the
/// largest |e| of each window of `ENVELOPE_WINDOW_S`.
pub const RAW_TRACE_MAX_S: f64 = 20.0;
pub const ENVELOPE_WINDOW_S: f64 = 2.0;

/// How a cell ended: its result, or why it has none.
pub type CellOutcome = Result<CellResult, CellFailure>;

/// A cell without a result: how it ended (diverged, interrupted, failed) and the message.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CellFailure {
    pub outcome: xpdcs_runtime::Outcome,
    pub message: String,
}

impl std::fmt::Display for CellFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl CellFailure {
    fn failed(message: String) -> CellFailure {
        CellFailure {
            outcome: xpdcs_runtime::Outcome::Failed,
            message,
        }
    }
}

/// What one cell produced.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CellResult {
    pub summary: Summary,
    /// Simulated time (s) and, per joint, the tracking error (rad) at each sample, or for
    /// runs longer than `TRACE_POINTS` cycles the largest |e| of each window that starts
    /// there (`window_s`): a raw trace of 300 s would alias the oscillation.
    pub trace_t: Vec<f64>,
    pub trace_error: Vec<Vec<f64>>,
    pub window_s: Option<f64>,
    /// Per joint: RMS error over the second half of the run, rad. The whole-run norms
    /// weigh the start-up transient (the arm starts at rest, the reference does not);
    /// this is the tracking once it has settled (and ANLCT has learned).
    pub settled_rms: Vec<f64>,
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub jobs: usize,
    /// Write each cell's MCAP log into this directory.
    pub logs: Option<PathBuf>,
}

/// One counter of completed cycles per cell, for a progress display.
pub fn counters(grid: &Grid) -> Vec<Progress> {
    grid.cells.iter().map(|_| Progress::default()).collect()
}

/// A log file name for a cell: its index and label, filesystem-safe.
pub fn log_name(index: usize, cell: &Cell) -> String {
    format!("{index:02}-{}.mcap", crate::slug(&cell.label()))
}

fn run_cell(cell: &Cell, log: Option<PathBuf>, progress: Progress) -> CellOutcome {
    let options = RunOptions {
        log,
        progress: Some(progress),
        ..RunOptions::new(IsolationMode::Inline)
    };
    let outcome =
        xpdcs_runtime::run(cell.bound.clone(), &cell.experiment, options).map_err(|e| {
            CellFailure {
                outcome: xpdcs_runtime::Outcome::of_error(&e),
                message: e.to_string(),
            }
        })?;
    // The error trace, from the plant's true positions and the reference at each sample.
    let n = cell.experiment.robot.dof();
    let cycles = outcome.record.true_q.len() / n.max(1);
    let period = outcome.plan.period();
    let envelope = cycles as f64 * period > RAW_TRACE_MAX_S;
    // Raw samples (every `step`-th) for a short run; for a long one, windows of whole
    // periods of link 0's reference, about `ENVELOPE_WINDOW_S` long, so that every window
    // holds the same phases and the envelope shows convergence, not a beat against the
    // oscillation.
    let step = if envelope {
        cycles
            .div_ceil(TRACE_POINTS)
            .max((envelope_window_s(cell) / period).round() as usize)
    } else {
        cycles.div_ceil(TRACE_POINTS).max(1)
    };
    let mut setpoints = vec![Setpoint::default(); n];
    let mut trace_t = Vec::with_capacity(cycles / step + 1);
    let mut trace_error: Vec<Vec<f64>> = vec![Vec::with_capacity(cycles / step + 1); n];
    // An envelope keeps whole windows only: a short last one would dip for want of peaks.
    let windows = if envelope {
        (cycles / step).max(1) * step
    } else {
        cycles
    };
    for start in (0..windows).step_by(step) {
        trace_t.push(start as f64 * period);
        let window = if envelope {
            start..(start + step).min(cycles)
        } else {
            start..start + 1
        };
        for trace in trace_error.iter_mut() {
            trace.push(0.0);
        }
        for k in window {
            cell.experiment
                .reference
                .sample(k as f64 * period, &mut setpoints);
            for (j, trace) in trace_error.iter_mut().enumerate() {
                let e = outcome.record.true_q[k * n + j] - setpoints[j].position;
                let slot = trace.last_mut().expect("pushed above");
                *slot = if envelope { slot.max(e.abs()) } else { e };
            }
        }
    }
    let mut settled = vec![0.0; n];
    let from = cycles / 2;
    for k in from..cycles {
        cell.experiment
            .reference
            .sample(k as f64 * period, &mut setpoints);
        for j in 0..n {
            let e = outcome.record.true_q[k * n + j] - setpoints[j].position;
            settled[j] += e * e;
        }
    }
    let settled_rms = settled
        .iter()
        .map(|s| (s / (cycles - from).max(1) as f64).sqrt())
        .collect();
    Ok(CellResult {
        summary: outcome.summary,
        settled_rms,
        trace_t,
        trace_error,
        window_s: envelope.then_some(step as f64 * period),
    })
}

/// The envelope's window for `cell`: a whole number of periods of figure 5's link-0 sine
/// (eq. 14, 2 pi / (alpha omega)) near `ENVELOPE_WINDOW_S`, or that when it has no omega.
fn envelope_window_s(cell: &Cell) -> f64 {
    match cell.omega {
        Some(w) if w > 0.0 => {
            let p = std::f64::consts::TAU / (xpdcs_control::PAPER_FIG5_ALPHA * w);
            p * (ENVELOPE_WINDOW_S / p).round().max(1.0)
        }
        _ => ENVELOPE_WINDOW_S,
    }
}

/// What a cell that never started says: a signal stopped the sweep first.
pub const NOT_RUN: &str = "not run: the sweep was interrupted by a signal";

/// A cell run so that nothing in it takes the sweep down: its panic is its failure.
fn isolated(cell: &Cell, log: Option<PathBuf>, progress: Progress) -> CellOutcome {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_cell(cell, log, progress)
    }))
    .unwrap_or_else(|payload| {
        Err(CellFailure::failed(format!(
            "the cell panicked: {}",
            xpdcs_runtime::panic_message(payload.as_ref())
        )))
    })
}

/// Run the grid's cells `which` (indices, in this order) on `options.jobs` threads;
/// `on_done(index, result, wall_s)` is called as each finishes. Results come back in the
/// order of `which`. After SIGINT or SIGTERM no cell starts (the running ones stop at their
/// next check), and the rest are [`NOT_RUN`].
pub fn run(
    grid: &Grid,
    which: &[usize],
    options: &SweepOptions,
    progress: &[Progress],
    on_done: impl Fn(usize, &CellOutcome, f64) + Sync,
) -> Vec<CellOutcome> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<CellOutcome>>> = Mutex::new(vec![None; which.len()]);
    let jobs = options.jobs.clamp(1, which.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    if xpdcs_runtime::termination_requested() {
                        break;
                    }
                    let slot = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = which.get(slot) else {
                        break;
                    };
                    let cell = &grid.cells[i];
                    let log = options.logs.as_ref().map(|d| d.join(log_name(i, cell)));
                    let started = Instant::now();
                    let result = isolated(cell, log, progress[i].clone());
                    on_done(i, &result, started.elapsed().as_secs_f64());
                    results.lock().expect("no worker panics holding it")[slot] = Some(result);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("workers are done")
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(not_run())))
        .collect()
}

/// The failure of a cell that never started.
pub fn not_run() -> CellFailure {
    CellFailure {
        outcome: xpdcs_runtime::Outcome::Interrupted,
        message: NOT_RUN.to_string(),
    }
}
