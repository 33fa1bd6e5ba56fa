//! `xpdcs sweep`: run the grid of an experiment file's `[sweep]` table in parallel, whole
//! on this machine or as one shard of a cluster's job array (`--shard K/N`, then
//! `xpdcs sweep merge`).

mod merge;
mod outdir;
mod shard;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use clap::{Args, Subcommand};
use xpdcs_control::Laws;
use xpdcs_sweep::shard::ShardId;
use xpdcs_sweep::{CellOutcome, Grid, Overrides, SweepOptions};

use super::CliError;
use super::output::Writer;
use super::progress::{Bar, with_bar};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub action: Option<SweepCommand>,
    /// An experiment file with a [sweep] table (configs/fig5.toml, configs/network-study.toml).
    #[arg(required = true)]
    pub config: Option<PathBuf>,
    /// Where the CSV, the Markdown table and the figures go [default: sweeps/<config name>;
    /// with --shard K/N: sweeps/<config name>.shard-K-of-N].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Cells run at once, each on its own core [default: the machine's cores, or in a
    /// Slurm task its SLURM_CPUS_PER_TASK].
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
    /// Run only shard K of N: a share of the cells of near-equal cost (cycles x events),
    /// the same on every machine. Writes a shard directory (its cells' results and
    /// shard.json) for `xpdcs sweep merge`.
    #[arg(long, value_name = "K/N", value_parser = ShardId::parse)]
    pub shard: Option<ShardId>,
    /// With --shard: keep the cells --out already holds and run only the others (after a
    /// crash, a kill or a preemption). Without a shard there, the shard starts afresh.
    #[arg(long, requires = "shard")]
    pub resume: bool,
    /// Print the cells (of the shard, with --shard) and their predicted wall time on
    /// --jobs cores, and run nothing.
    #[arg(long)]
    pub estimate: bool,
}

#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Put the shards of one sweep together: checks that they are all of one config and
    /// one grid, that no shard is missing and that every cell is there once, then writes
    /// results.csv, results.md and the figures, byte for byte what the whole sweep writes.
    Merge(merge::MergeArgs),
}

/// The most cells run at once: each is a thread holding a whole run.
const MAX_JOBS: usize = 256;

pub fn run(args: &SweepArgs, laws: &Laws) -> Result<(), CliError> {
    // From here a signal stops the sweep between cells instead of killing it mid-write.
    xpdcs_runtime::catch_termination();
    if let Some(SweepCommand::Merge(merge)) = &args.action {
        return merge::run(merge, laws);
    }
    let config = args
        .config
        .as_deref()
        .expect("clap requires a config without a subcommand");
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
    let jobs = jobs(args.jobs)?;
    let overrides = Overrides {
        laws: args.law.clone(),
        omega: args.omega.clone(),
        duration_s: args.duration,
    };
    let grid = Grid::load(config, &overrides, laws).map_err(|e| CliError::Input(e.to_string()))?;
    let sweep = Sweep {
        config,
        overrides,
        grid,
        jobs,
    };
    if args.estimate {
        return shard::estimate(&sweep, args.shard);
    }
    match args.shard {
        Some(id) => shard::run(&sweep, id, args),
        None => whole(&sweep, args),
    }
}

/// A loaded sweep: its config, the command line's narrowing, every cell checked, and the
/// cores to run them on.
struct Sweep<'a> {
    config: &'a Path,
    overrides: Overrides,
    grid: Grid,
    jobs: usize,
}

/// `--jobs`, or the cores Slurm gave this task, or the machine's.
fn jobs(asked: Option<usize>) -> Result<usize, CliError> {
    if let Some(j) = asked.filter(|j| !(1..=MAX_JOBS).contains(j)) {
        return Err(CliError::Input(format!(
            "--jobs {j}: allowed 1 to {MAX_JOBS} (default: the machine's cores; each job holds a run in memory)"
        )));
    }
    let slurm = std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|n| n.trim().parse::<usize>().ok())
        .filter(|n| (1..=MAX_JOBS).contains(n));
    Ok(asked
        .or(slurm)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())))
}

/// The whole grid on this machine.
fn whole(sweep: &Sweep, args: &SweepArgs) -> Result<(), CliError> {
    let grid = &sweep.grid;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(sweep.config, &sweep.overrides));
    let destination = Destination::prepare(&out, args.logs)?;
    let all: Vec<usize> = (0..grid.cells.len()).collect();
    let simulated = simulated_s(grid, &all);
    errln!(
        "sweep of {} cells from {} ({simulated:.0} simulated s) on {} threads...",
        grid.cells.len(),
        sweep.config.display(),
        sweep.jobs
    );
    let started = Instant::now();
    let results = run_cells(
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
    failures(grid, &results)
}

/// Simulated seconds in cells `which`.
fn simulated_s(grid: &Grid, which: &[usize]) -> f64 {
    which.iter().map(|&i| grid.cells[i].duration_s).sum()
}

/// Run cells `which` on `jobs` threads with a progress bar and a line per finished cell;
/// `keep(index, outcome, wall_s)` is called as each ends (a shard stores it there). The
/// first error `keep` returns fails the sweep once the running cells are done.
fn run_cells(
    grid: &Grid,
    which: &[usize],
    jobs: usize,
    logs: Option<PathBuf>,
    keep: impl Fn(usize, &CellOutcome, f64) -> Result<(), String> + Sync,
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
    let kept: Mutex<Result<(), String>> = Mutex::new(Ok(()));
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
        .map_err(CliError::Run)?;
    Ok(results)
}

/// A failed run for every failed cell, as the whole sweep and the merge report them.
fn failures(grid: &Grid, results: &[CellOutcome]) -> Result<(), CliError> {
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

/// Where a sweep's results go, checked before any cell runs (finding it unusable after an
/// hour of cells would lose them), with the staging directory beside it that the results
/// are built in. Once they are whole they replace what an earlier sweep wrote there
/// ([`outdir::replace`]): it never mixes two sweeps' files, nor touches one that no sweep
/// wrote.
struct Destination {
    out: PathBuf,
    staging: PathBuf,
    /// The staging directory's `logs/`, when cells write logs.
    logs: Option<PathBuf>,
}

impl Destination {
    fn prepare(out: &Path, logs: bool) -> Result<Destination, CliError> {
        let out = outdir::resolved(out)?;
        outdir::replaceable(&out)?;
        outdir::remove_abandoned(&out);
        let staging = outdir::staging_dir(&out, "partial");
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
    fn finish(
        self,
        grid: &Grid,
        inputs: &[PathBuf],
        results: &[CellOutcome],
        interrupted: bool,
    ) -> Result<(PathBuf, Vec<PathBuf>), CliError> {
        let target = if interrupted {
            outdir::staging_dir(&self.out, "interrupted")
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
            CliError::Run(e)
        })?;
        // A refused move keeps the results in the staging directory, and says where.
        outdir::replace(&self.staging, &target, &writer).map_err(CliError::Run)?;
        let files = files
            .iter()
            .map(|f| target.join(f.strip_prefix(&self.staging).unwrap_or(f)))
            .collect();
        Ok((target, files))
    }
}

/// `sweeps/<config name>`, or for a grid narrowed on the command line a directory named
/// after the narrowing (`sweeps/fig5-law-pd-omega-2-duration-2`), so that it never
/// replaces the whole grid's results.
fn default_out(config: &Path, o: &Overrides) -> PathBuf {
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
