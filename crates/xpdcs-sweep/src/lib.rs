//! `xpdcs sweep`: a grid of experiments (laws x omega x durations x topologies x
//! variants of gains, drives, payloads...) read from an experiment file's `[sweep]` table,
//! run in parallel, and written up as a CSV, a Markdown table and the paper's figures.

mod error;
pub mod grid;
mod groups;
pub mod network;
pub mod plot;
pub mod runner;
pub mod shard;
mod study;
pub mod table;

use std::path::{Path, PathBuf};

pub use error::{FileError, ShardDamage};
pub use grid::{Cell, Grid, Overrides};
pub use runner::{CellFailure, CellOutcome, CellResult, SweepOptions};

pub use groups::slug;
use groups::{Varies, file_name, groups};

/// One number of a cell's result for a joint (a norm the figures plot).
type Norm = dyn Fn(&CellResult, usize) -> f64;

/// Write `results.csv`, `results.md` and the figures into `dir`; returns the files.
pub fn write_outputs(
    grid: &Grid,
    results: &[CellOutcome],
    dir: &Path,
) -> Result<Vec<PathBuf>, FileError> {
    std::fs::create_dir_all(dir).map_err(FileError::writing(dir))?;
    let mut written = Vec::new();
    let mut write = |name: &str, text: String| -> Result<(), FileError> {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(FileError::writing(&path))?;
        written.push(path);
        Ok(())
    };
    write("results.csv", table::csv(grid, results))?;
    write("results.md", table::markdown(grid, results))?;
    let link0 = &grid.joint_names[grid.link0];
    let link1 = &grid.joint_names[grid.link1];
    let varies = Varies::of(grid);
    // Figure 4: link 0's error against time, the laws of each group side by side. A grid
    // over network coordinates would give hundreds: its topology figures stand for them.
    let per_group = !varies.network();
    for (g, members) in &groups(grid, &varies, true, |_| per_group) {
        let series: Vec<(String, &[f64], &[f64])> = members
            .iter()
            .map(|&i| (&grid.cells[i], &results[i]))
            .filter_map(|(c, r)| r.as_ref().ok().map(|r| (c, r)))
            .map(|(c, r)| {
                (
                    c.law_name().to_uppercase(),
                    r.trace_t.as_slice(),
                    r.trace_error[grid.link0].as_slice(),
                )
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        // A short run is drawn sample by sample, as figure 4; a long one as its envelope.
        let window = members
            .iter()
            .find_map(|&i| results[i].as_ref().ok().and_then(|r| r.window_s));
        let words = varies.group_title(&grid.cells[members[0]], true);
        let (path, title, y_label) = match window {
            None => (
                dir.join(file_name("fig4", g)),
                format!("Link 0 ({link0}) position error against time{words}"),
                "position error (rad)".to_string(),
            ),
            Some(w) => (
                dir.join(file_name("envelope", g)),
                format!("Link 0 ({link0}): largest |error| per {w:.2} s{words}"),
                "max |position error| (rad)".to_string(),
            ),
        };
        plot::time_series(&path, title.trim(), &y_label, &series, window.is_some())?;
        written.push(path);
    }
    // Figures 5 and 6: each law's L2 norm against omega, for link 0 and link 1.
    for (f, members) in &groups(grid, &varies, false, |c| c.omega.is_some()) {
        let in_family: Vec<(&Cell, &CellResult)> = members
            .iter()
            .map(|&i| (&grid.cells[i], &results[i]))
            .filter_map(|(c, r)| r.as_ref().ok().map(|r| (c, r)))
            .collect();
        let omegas = {
            let mut w: Vec<u64> = in_family
                .iter()
                .map(|(c, _)| c.omega.unwrap_or(0.0).to_bits())
                .collect();
            w.sort_unstable();
            w.dedup();
            w.len()
        };
        if omegas < 2 {
            continue;
        }
        // The paper's norm, and the settled RMS that leaves out the start-up transient.
        let l2 = |r: &CellResult, j: usize| r.summary.joints[j].l2_paper;
        let settled = |r: &CellResult, j: usize| r.settled_rms[j];
        let figures: [(&str, usize, &str, &Norm, &str); 4] = [
            (
                "fig5",
                grid.link0,
                link0,
                &l2,
                "L2, eq. 11 as printed (rad)",
            ),
            (
                "fig6",
                grid.link1,
                link1,
                &l2,
                "L2, eq. 11 as printed (rad)",
            ),
            (
                "fig5-settled",
                grid.link0,
                link0,
                &settled,
                "RMS of the second half (rad)",
            ),
            (
                "fig6-settled",
                grid.link1,
                link1,
                &settled,
                "RMS of the second half (rad)",
            ),
        ];
        for (figure, joint, name, norm, y_label) in figures {
            let mut laws: Vec<&str> = Vec::new();
            for (c, _) in &in_family {
                if !laws.contains(&c.law_name()) {
                    laws.push(c.law_name());
                }
            }
            let series: Vec<(String, Vec<(f64, f64)>)> = laws
                .iter()
                .map(|law| {
                    let points = in_family
                        .iter()
                        .filter(|(c, _)| c.law_name() == *law)
                        .map(|(c, r)| (c.omega.unwrap_or(0.0), norm(r, joint)))
                        .collect();
                    (law.to_uppercase(), points)
                })
                .collect();
            let path = dir.join(file_name(figure, f));
            let link = if joint == grid.link0 { 0 } else { 1 };
            let what = if figure.ends_with("settled") {
                "settled RMS"
            } else {
                "L2 norm"
            };
            let words = varies.group_title(in_family[0].0, false);
            let title = format!("{what}: link {link} ({name}) position error{words}");
            plot::norm_vs_omega(&path, title.trim(), y_label, &series)?;
            written.push(path);
        }
    }
    written.extend(study::figures(grid, results, &varies, dir)?);
    Ok(written)
}
