//! A sweep cut into shards for a cluster (`xpdcs sweep --shard K/N`), and the shards put
//! back together (`xpdcs sweep merge`).
//!
//! A shard is a directory: `shard.json` (which grid, which cells) and one
//! `cells/NNNNN.json` per finished cell, written whole as each cell ends so that a
//! preempted shard resumes where it stopped. The merge rebuilds the grid from the config
//! the shards name, checks that they are all of it, and writes what the whole sweep would
//! write, byte for byte: a cell's result is deterministic and stored without loss.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{FileError, ShardDamage};
use crate::grid::{Cell, Grid, Overrides};
use crate::runner::{CellFailure, CellOutcome, CellResult};

/// The file that makes a directory a shard.
pub const MANIFEST: &str = "shard.json";
/// The directory of a shard's finished cells.
pub const CELLS: &str = "cells";
/// What `shard.json` says it is, so that no other JSON file is taken for one.
const FORMAT: &str = "xpdcs sweep shard 1";
/// The most shards a sweep is cut into (a Slurm array's usual ceiling is far above the
/// cell limit; more shards than cells leaves some empty, which merge accepts).
pub const MAX_SHARDS: usize = crate::grid::MAX_CELLS;

/// Shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardId {
    pub index: usize,
    pub count: usize,
}

impl ShardId {
    /// Parse `K/N`, 1 <= K <= N <= [`MAX_SHARDS`].
    pub fn parse(text: &str) -> Result<ShardId, ShardIdError> {
        let usage = || ShardIdError {
            given: text.to_string(),
        };
        let (k, n) = text.split_once('/').ok_or_else(usage)?;
        let index: usize = k.trim().parse().map_err(|_| usage())?;
        let count: usize = n.trim().parse().map_err(|_| usage())?;
        if index == 0 || index > count || count > MAX_SHARDS {
            return Err(usage());
        }
        Ok(ShardId { index, count })
    }
}

/// A shard's number that is not `K/N` with 1 <= K <= N <= [`MAX_SHARDS`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardIdError {
    /// The text as given.
    pub given: String,
}

impl std::fmt::Display for ShardIdError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "'{}' is not K/N: give the shard's number and the shard count, 1 <= K <= N <= {}, e.g. --shard 2/4 (in a Slurm array: --shard $((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT)",
            self.given, MAX_SHARDS
        )
    }
}

impl std::error::Error for ShardIdError {}

impl std::fmt::Display for ShardId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A cell's estimated work: its cycles, and the engine events of one cycle (the sample,
/// then per periodic channel its output and every hop of every packet).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cost {
    pub cycles: u64,
    pub events_per_cycle: u64,
}

/// The cost model's terms, ns on this project's 2-core machine running two cells at once:
/// a cell's setup, each cycle's plant and law, and each engine event. Fitted to the 1712
/// completed cells of configs/network-study.toml by least squares on the relative error
/// (median 10 %, the sum within 2.5 %; EXPERIMENTS.md).
const CELL_NS: u64 = 1_300_000;
const CYCLE_NS: u64 = 11_400;
const EVENT_NS: u64 = 75;

impl Cost {
    /// What `cell` will cost to run.
    pub fn of(cell: &Cell) -> Cost {
        let cycles = (cell.duration_s * cell.bound.topology.rate_hz).round() as u64;
        let plan =
            xpdcs_runtime::plan(cell.bound.clone(), &cell.experiment, cell.duration_s, false);
        let events_per_cycle = match plan {
            Ok(plan) => {
                1 + plan
                    .channels()
                    .iter()
                    .filter(|c| c.periodic)
                    .map(|c| 1 + (c.hops.len() * c.parts) as u64)
                    .sum::<u64>()
            }
            // A cell the plan refuses fails at once.
            Err(_) => {
                return Cost {
                    cycles: 0,
                    events_per_cycle: 0,
                };
            }
        };
        Cost {
            cycles,
            events_per_cycle,
        }
    }

    /// Predicted wall nanoseconds on one core: a cell at 25.6 kHz costs about 32 times the
    /// same cell at 800 Hz, a chain's cell more than a star's.
    pub fn ns(&self) -> u64 {
        CELL_NS + self.cycles * (CYCLE_NS + EVENT_NS * self.events_per_cycle)
    }
}

/// Cut the grid's cells into `count` shards of near-equal cost: the costliest cell first,
/// each to the shard with the least cost so far (ties to the lower shard, equal costs in
/// cell order), so every machine computes the same partition. Each shard's cells are
/// returned in cell order.
pub fn partition(costs: &[u64], count: usize) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0u64; count];
    let mut shards = vec![Vec::new(); count];
    for i in order {
        let lightest = (0..count)
            .min_by_key(|&s| (load[s], s))
            .expect("at least one shard");
        load[lightest] += costs[i];
        shards[lightest].push(i);
    }
    for cells in &mut shards {
        cells.sort_unstable();
    }
    shards
}

/// 64-bit FNV-1a, folded over several pieces.
fn fnv1a(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// What a grid is: the bytes of every file it was read from, the command line's overrides
/// and every cell's label and duration. Two shards of one fingerprint are of one sweep.
pub fn fingerprint(grid: &Grid, overrides: &Overrides) -> Result<String, FileError> {
    let mut h = FNV_OFFSET;
    for input in grid.inputs() {
        let bytes = std::fs::read(&input).map_err(|e| FileError::Read {
            path: input.clone(),
            source: xpdcs_files::ReadError::Io(e),
        })?;
        h = fnv1a(h, &(bytes.len() as u64).to_le_bytes());
        h = fnv1a(h, &bytes);
    }
    h = fnv1a(h, format!("{overrides:?}").as_bytes());
    for cell in &grid.cells {
        h = fnv1a(h, cell.label().as_bytes());
        h = fnv1a(h, &cell.duration_s.to_bits().to_le_bytes());
    }
    Ok(format!("{h:016x}"))
}

/// The command line's overrides, as a shard keeps them for the merge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredOverrides {
    pub laws: Option<Vec<String>>,
    pub omega: Option<Vec<f64>>,
    pub duration_s: Option<f64>,
}

impl From<&Overrides> for StoredOverrides {
    fn from(o: &Overrides) -> Self {
        StoredOverrides {
            laws: o.laws.clone(),
            omega: o.omega.clone(),
            duration_s: o.duration_s,
        }
    }
}

impl From<&StoredOverrides> for Overrides {
    fn from(o: &StoredOverrides) -> Self {
        Overrides {
            laws: o.laws.clone(),
            omega: o.omega.clone(),
            duration_s: o.duration_s,
        }
    }
}

/// `shard.json`: which sweep, which of its cells, and how long this shard has run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardManifest {
    pub format: String,
    /// The program that ran it: shards of two builds may not agree to the bit.
    pub written_by: String,
    /// The experiment file, absolute: the merge reads the grid from it again.
    pub config: PathBuf,
    /// The experiment file as the command line gave it: the tables name it so.
    pub config_as_given: PathBuf,
    pub overrides: StoredOverrides,
    pub fingerprint: String,
    /// Cells in the whole grid.
    pub grid_cells: usize,
    pub shard: ShardId,
    /// This shard's cells (indices into the grid), in cell order.
    pub cells: Vec<usize>,
    /// The predicted wall time of those cells on one core, ns ([`Cost::ns`]).
    pub cost_ns: u64,
    /// Wall seconds spent running this shard, over every run that resumed it.
    pub wall_s: f64,
}

impl ShardManifest {
    /// The manifest of shard `id` of `grid`, read from `config` (as the command line gave
    /// it) with `overrides`; `costs` are its cells' [`Cost::ns`].
    pub fn plan(
        config: &Path,
        grid: &Grid,
        overrides: &Overrides,
        id: ShardId,
        costs: &[u64],
    ) -> Result<ShardManifest, FileError> {
        let cells = partition(costs, id.count).swap_remove(id.index - 1);
        Ok(ShardManifest {
            format: FORMAT.into(),
            written_by: xpdcs_log::LIBRARY.into(),
            config: std::path::absolute(config).map_err(|source| FileError::Absolute {
                path: config.to_path_buf(),
                source,
            })?,
            config_as_given: config.to_path_buf(),
            overrides: overrides.into(),
            fingerprint: fingerprint(grid, overrides)?,
            grid_cells: grid.cells.len(),
            shard: id,
            cost_ns: cells.iter().map(|&i| costs[i]).sum(),
            cells,
            wall_s: 0.0,
        })
    }

    /// The manifest of the shard in `dir`, or None if `dir` holds none; an error if it holds
    /// a `shard.json` that is not one.
    pub fn read(dir: &Path) -> Result<Option<ShardManifest>, FileError> {
        let path = dir.join(MANIFEST);
        if !path.is_file() {
            return Ok(None);
        }
        let text = xpdcs_files::read_text(&path, 64 << 20).map_err(FileError::reading(&path))?;
        let manifest: ShardManifest =
            serde_json::from_str(&text).map_err(|e| FileError::Shard {
                path: path.clone(),
                damage: ShardDamage::NotAManifest(e),
            })?;
        if manifest.format != FORMAT {
            return Err(FileError::Shard {
                path,
                damage: ShardDamage::Format {
                    found: manifest.format,
                    expected: FORMAT,
                },
            });
        }
        Ok(Some(manifest))
    }

    /// Write it whole (a temporary file renamed over the old one).
    pub fn save(&self, dir: &Path) -> Result<(), FileError> {
        let text = serde_json::to_string_pretty(self).expect("plain data");
        write_whole(&dir.join(MANIFEST), &text)
    }
}

/// One finished cell as a shard keeps it: its result and how long it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredCell {
    pub index: usize,
    /// The cell's label, so that a file put in the wrong shard is caught.
    pub label: String,
    pub wall_s: f64,
    pub outcome: Result<CellResult, CellFailure>,
}

/// The file of cell `index` in shard directory `dir`.
pub fn cell_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(CELLS).join(format!("{index:05}.json"))
}

/// The log of cell `index` that shard directory `dir` holds, if the shard wrote one
/// (`--logs`), under the name the whole sweep gives it.
pub fn cell_log(dir: &Path, grid: &Grid, index: usize) -> Option<PathBuf> {
    let log = dir
        .join("logs")
        .join(crate::runner::log_name(index, &grid.cells[index]));
    log.is_file().then_some(log)
}

/// Keep cell `index`'s outcome in `dir`, whole or not at all. The JSON holds every number
/// to the bit (shortest round-trip form); a value JSON cannot hold (NaN, inf) is an error
/// here rather than a different merge later.
pub fn store(
    dir: &Path,
    grid: &Grid,
    index: usize,
    outcome: &CellOutcome,
    wall_s: f64,
) -> Result<(), FileError> {
    let stored = StoredCell {
        index,
        label: grid.cells[index].label(),
        wall_s,
        outcome: outcome.clone(),
    };
    let text = serde_json::to_string(&stored).expect("plain data");
    let back: Result<StoredCell, _> = serde_json::from_str(&text);
    if !back.is_ok_and(|b| b.outcome == stored.outcome) {
        return Err(FileError::Inexact {
            index,
            label: stored.label,
        });
    }
    write_whole(&cell_path(dir, index), &text)
}

/// The finished cells of the shard in `dir` that `manifest` lists, by index. A damaged or
/// foreign cell file is an error naming it.
pub fn stored_cells(
    dir: &Path,
    manifest: &ShardManifest,
    grid: &Grid,
) -> Result<Vec<Option<StoredCell>>, FileError> {
    let mut cells = Vec::with_capacity(manifest.cells.len());
    for &index in &manifest.cells {
        let path = cell_path(dir, index);
        if !path.is_file() {
            cells.push(None);
            continue;
        }
        let text = xpdcs_files::read_text(&path, 1 << 30).map_err(FileError::reading(&path))?;
        let stored: StoredCell = serde_json::from_str(&text).map_err(|e| FileError::Shard {
            path: path.clone(),
            damage: ShardDamage::Damaged(e),
        })?;
        let label = grid.cells.get(index).map(Cell::label);
        if stored.index != index || label.as_deref() != Some(stored.label.as_str()) {
            return Err(FileError::Shard {
                path,
                damage: ShardDamage::Foreign {
                    index,
                    holds: stored.index,
                    label: stored.label,
                },
            });
        }
        cells.push(Some(stored));
    }
    Ok(cells)
}

/// Write `text` to `path` through a temporary file beside it, so that a kill mid-write
/// leaves the old file or none, never half of one.
fn write_whole(path: &Path, text: &str) -> Result<(), FileError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(FileError::writing(dir))?;
    let name = path
        .file_name()
        .map_or("file".into(), |n| n.to_string_lossy().into_owned());
    let temporary = dir.join(format!(".{name}.{}", std::process::id()));
    std::fs::write(&temporary, text)
        .and_then(|()| std::fs::rename(&temporary, path))
        .map_err(|source| {
            let _ = std::fs::remove_file(&temporary);
            FileError::Write {
                path: path.to_path_buf(),
                source,
            }
        })
}

/// Why a set of shards cannot be merged.
#[derive(Debug)]
pub enum MergeError {
    /// A directory is no shard, or the shards are not of one grid: exit 2.
    Input(String),
    /// A shard, or some of a shard's cells, are missing: exit 1.
    Incomplete(String),
    /// A shard's file cannot be read, or is not a shard's: exit 2.
    File(FileError),
}

/// The shards, checked to be one whole sweep.
#[derive(Debug)]
pub struct Merged {
    pub manifests: Vec<(PathBuf, ShardManifest)>,
    /// Every cell of the grid, in cell order.
    pub cells: Vec<StoredCell>,
}

/// Check that `dirs` are the shards of one sweep of `grid` (read from the config their
/// manifests name), each present once and each complete, and gather their cells.
pub fn gather(
    dirs: &[(PathBuf, ShardManifest)],
    grid: &Grid,
    fingerprint: &str,
) -> Result<Merged, MergeError> {
    let (first_dir, first) = &dirs[0];
    let count = first.shard.count;
    let mut by_shard: Vec<Option<usize>> = vec![None; count];
    for (d, (dir, m)) in dirs.iter().enumerate() {
        let other = |what: &str| {
            MergeError::Input(format!(
                "{} is a shard of another {what} than {}: merge the shards of one sweep",
                dir.display(),
                first_dir.display()
            ))
        };
        if m.config != first.config
            || m.config_as_given != first.config_as_given
            || m.overrides != first.overrides
        {
            return Err(other("config"));
        }
        if m.shard.count != count || m.grid_cells != first.grid_cells {
            return Err(other("partition"));
        }
        if m.written_by != first.written_by {
            return Err(other("build"));
        }
        if m.fingerprint != fingerprint {
            return Err(MergeError::Input(format!(
                "{}: its grid ({}) is not the one {} gives now ({fingerprint}): the config, a topology or a robot changed since it ran; rerun the shards",
                dir.display(),
                m.fingerprint,
                m.config.display()
            )));
        }
        match by_shard[m.shard.index - 1] {
            Some(e) => {
                return Err(MergeError::Input(format!(
                    "{} and {} are both shard {}",
                    dirs[e].0.display(),
                    dir.display(),
                    m.shard
                )));
            }
            None => by_shard[m.shard.index - 1] = Some(d),
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|&s| by_shard[s].is_none())
        .map(|s| format!("{}/{count}", s + 1))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Incomplete(format!(
            "shard{} {} of the sweep {} missing: no directory given holds {}; run {} and merge again (nothing was written)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            if missing.len() == 1 { "is" } else { "are" },
            if missing.len() == 1 { "it" } else { "them" },
            if missing.len() == 1 { "it" } else { "them" },
        )));
    }
    // The partition is recomputed, so that a shard cannot claim cells of another.
    let costs: Vec<u64> = grid.cells.iter().map(|c| Cost::of(c).ns()).collect();
    let planned = partition(&costs, count);
    let mut cells: Vec<Option<StoredCell>> = vec![None; grid.cells.len()];
    for (s, d) in by_shard.iter().enumerate() {
        let (dir, m) = &dirs[d.expect("checked above")];
        if m.cells != planned[s] {
            return Err(MergeError::Input(format!(
                "{}: its cells are not shard {}'s of this grid: rerun it",
                dir.display(),
                m.shard
            )));
        }
        let stored = stored_cells(dir, m, grid).map_err(MergeError::File)?;
        let unfinished: Vec<String> = m
            .cells
            .iter()
            .zip(&stored)
            .filter(|(_, c)| c.is_none())
            .map(|(i, _)| i.to_string())
            .collect();
        if !unfinished.is_empty() {
            return Err(MergeError::Incomplete(format!(
                "shard {} ({}) is unfinished: {} of its {} cells have no result (cells {}); rerun it with --resume and merge again (nothing was written)",
                m.shard,
                dir.display(),
                unfinished.len(),
                m.cells.len(),
                abbreviated(&unfinished)
            )));
        }
        for (&i, c) in m.cells.iter().zip(stored) {
            cells[i] = c;
        }
    }
    Ok(Merged {
        manifests: dirs.to_vec(),
        cells: cells
            .into_iter()
            .map(|c| c.expect("every shard's cells are present and the partition covers the grid"))
            .collect(),
    })
}

/// "1, 2, 3, ... (40 in all)" for long lists.
fn abbreviated(items: &[String]) -> String {
    if items.len() <= 8 {
        items.join(", ")
    } else {
        format!("{}, ... ({} in all)", items[..8].join(", "), items.len())
    }
}
