//! `xpdcs sweep`: run the grid of an experiment file's `[sweep]` table in parallel, whole
//! on this machine or as one shard of a cluster's job array (`--shard K/N`, then
//! `xpdcs sweep merge`).

mod cells;
mod merge;
mod outdir;
mod shard;
mod whole;

use std::path::PathBuf;

use clap::{Args, Subcommand};
use xpdcs_control::Laws;
use xpdcs_sweep::shard::ShardId;
use xpdcs_sweep::{Grid, Overrides};

use super::CliError;
use cells::Sweep;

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
    /// Run only shard K of N: a share of the cells of near-equal predicted cost (cycles x
    /// engine events, and each cycle's plant), the same on every machine. Writes a shard directory (its cells' results and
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
        Some(id) => shard::run(&sweep, id, args.out.as_deref(), args.logs, args.resume),
        None => whole::run(&sweep, args.out.as_deref(), args.logs),
    }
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
