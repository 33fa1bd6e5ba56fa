//! `xpdcs sweep merge DIR... --out OUT`: the shards of one sweep, checked and written up
//! as the whole sweep would have been.

use std::path::PathBuf;

use clap::Args;
use xpdcs_control::Laws;
use xpdcs_sweep::shard::{self, MergeError, ShardManifest};
use xpdcs_sweep::{CellOutcome, Grid, Overrides};

use super::cells;
use super::outdir::Destination;
use crate::commands::CliError;

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard directories (`xpdcs sweep --shard K/N --out DIR`), every shard once, in any
    /// order.
    #[arg(required = true, value_name = "DIR")]
    pub shards: Vec<PathBuf>,
    /// Where the CSV, the Markdown table and the figures go [default: the whole sweep's,
    /// sweeps/<config name>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn run(args: &MergeArgs, laws: &Laws) -> Result<(), CliError> {
    let mut shards: Vec<(PathBuf, ShardManifest)> = Vec::with_capacity(args.shards.len());
    for dir in &args.shards {
        match ShardManifest::read(dir).map_err(CliError::input)? {
            Some(m) => shards.push((dir.clone(), m)),
            None => {
                return Err(CliError::Input(format!(
                    "{}: no shard.json: not a shard directory (`xpdcs sweep CONFIG --shard K/N --out DIR` makes one)",
                    dir.display()
                )));
            }
        }
    }
    let first = &shards[0].1;
    let overrides = Overrides::from(&first.overrides);
    let grid = Grid::load(&first.config, &overrides, laws).map_err(|e| {
        CliError::Input(format!(
            "the shards' config, {}, no longer loads: {e}",
            first.config.display()
        ))
    })?;
    let fingerprint = shard::fingerprint(&grid, &overrides).map_err(CliError::input)?;
    let merged = shard::gather(&shards, &grid, &fingerprint).map_err(|e| match e {
        MergeError::Input(m) => CliError::Input(m),
        MergeError::Incomplete(m) => CliError::Run(m),
        MergeError::File(e) => CliError::input(e),
    })?;
    let logs: Vec<(usize, PathBuf)> = merged
        .manifests
        .iter()
        .flat_map(|(dir, m)| {
            m.cells
                .iter()
                .filter_map(|&i| shard::cell_log(dir, &grid, i).map(|l| (i, l)))
        })
        .collect();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| cells::default_out(&first.config, &overrides));
    let destination = Destination::prepare(&out, !logs.is_empty())?;
    // The cells' logs, as the whole sweep writes them into its logs/.
    if let Some(dir) = &destination.logs {
        for (i, log) in &logs {
            let to = dir.join(xpdcs_sweep::runner::log_name(*i, &grid.cells[*i]));
            std::fs::copy(log, &to).map_err(|e| {
                let _ = std::fs::remove_dir_all(&destination.staging);
                CliError::Run(format!("{} -> {}: {e}", log.display(), to.display()))
            })?;
        }
    }
    let cpu_s: f64 = merged.cells.iter().map(|c| c.wall_s).sum();
    let results: Vec<CellOutcome> = merged.cells.into_iter().map(|c| c.outcome).collect();
    // The tables name the config as the shards' command line did, as the whole sweep's do.
    let inputs = grid.inputs();
    let grid = Grid {
        source: first.config_as_given.clone(),
        ..grid
    };
    let (_, files) = destination.finish(&grid, &inputs, &results, false)?;
    out!("{}", xpdcs_sweep::table::markdown(&grid, &results));
    let (longest_dir, longest) = merged
        .manifests
        .iter()
        .max_by(|a, b| a.1.wall_s.total_cmp(&b.1.wall_s))
        .expect("at least one shard");
    let shortest = merged
        .manifests
        .iter()
        .map(|(_, m)| m.wall_s)
        .fold(f64::INFINITY, f64::min);
    outln!(
        "\n{} shards, {} cells: {cpu_s:.1} CPU s in the cells; longest shard {} ({}) {:.1} s wall, shortest {shortest:.1} s",
        merged.manifests.len(),
        grid.cells.len(),
        longest.shard,
        longest_dir.display(),
        longest.wall_s
    );
    for f in files {
        outln!("wrote {}", f.display());
    }
    cells::failures(&grid, &results)
}
