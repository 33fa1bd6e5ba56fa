//! The figures of a sweep that varies the network: tracking error and achieved rate
//! against the requested control rate, latency against link speed, and the topologies
//! side by side. Each line is one topology x protocol; everything else a figure holds
//! fixed is in its title and file name.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use xpdcs_runtime::Outcome;

use crate::error::FileError;
use crate::grid::{Cell, Grid};
use crate::groups::{Dims, Varies, file_name};
use crate::plot::{self, Panel, Scale, Series};
use crate::runner::{CellOutcome, CellResult};
use crate::table::Behaviour;

/// The rate the latency and topology figures are drawn at: the grid's nearest to the
/// paper's 800 Hz (below it nothing is overloaded; far above it everything is).
const PAPER_RATE_HZ: f64 = 800.0;

/// The most lines a figure draws: more and the colours no longer tell them apart.
const MAX_LINES: usize = 8;

/// What tells a figure's lines apart.
#[derive(Debug, Clone, Copy)]
struct Lines {
    topology: bool,
    protocol: bool,
}

impl Lines {
    /// Topology x protocol when that is few enough lines, else the protocols of one
    /// topology per figure.
    fn of(grid: &Grid, varies: &Varies) -> Lines {
        let mut seen: Vec<(String, String, &str)> = Vec::new();
        for c in &grid.cells {
            let line = (
                c.topology.clone(),
                c.network.channel_label(),
                c.network.exchange,
            );
            if !seen.contains(&line) {
                seen.push(line);
            }
        }
        Lines {
            topology: varies.topology && seen.len() <= MAX_LINES,
            protocol: true,
        }
    }

    /// One line per topology, the protocol fixed per figure.
    const TOPOLOGIES: Lines = Lines {
        topology: true,
        protocol: false,
    };
}

/// A line's label: the topology and protocol parts the grid varies, or the law's name.
fn line_name(varies: &Varies, lines: Lines, cell: &Cell) -> String {
    let mut parts = Vec::new();
    if varies.topology && lines.topology {
        parts.push(cell.topology.clone());
    }
    if varies.channel && lines.protocol {
        parts.push(cell.network.channel_label());
    }
    if varies.exchange && lines.protocol {
        parts.push(cell.network.exchange.to_string());
    }
    if parts.is_empty() {
        cell.law_name().to_uppercase()
    } else {
        parts.join(" ")
    }
}

/// A figure's x axis: the network coordinate it does not hold fixed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Axis {
    Rate,
    Link,
}

/// The coordinates a figure holds fixed: the law, and everything but its x axis and what
/// tells its lines apart.
fn fixed(varies: &Varies, lines: Lines, cell: &Cell, x: Axis) -> Vec<String> {
    let mut parts = vec![cell.law_name().to_uppercase()];
    if varies.topology && !lines.topology {
        parts.push(format!("{} network", cell.topology));
    }
    parts.extend(varies.network_parts(
        cell,
        Dims {
            rate: x != Axis::Rate,
            link: x != Axis::Link,
            protocol: !lines.protocol,
            cpus: true,
        },
    ));
    if let Some(v) = &cell.variant {
        parts.push(v.clone());
    }
    if varies.duration {
        parts.push(format!("{} s", cell.duration_s));
    }
    if varies.omega {
        parts.push(format!("ω = {} rad/s", cell.omega.unwrap_or_default()));
    }
    parts
}

/// Cells partitioned by `key`, in order of first appearance.
fn partition<'a>(
    cells: impl Iterator<Item = (usize, &'a Cell)>,
    key: impl Fn(&Cell) -> String,
) -> Vec<(String, Vec<usize>)> {
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, cell) in cells {
        let k = key(cell);
        let slot = *index.entry(k.clone()).or_insert_with(|| {
            out.push((k, Vec::new()));
            out.len() - 1
        });
        out[slot].1.push(i);
    }
    out
}

/// The lines of one figure: (label, the cells of each line with their results).
fn lines<'a>(
    grid: &'a Grid,
    results: &'a [CellOutcome],
    varies: &Varies,
    by: Lines,
    members: &[usize],
) -> Vec<(String, Vec<(&'a Cell, &'a CellResult)>)> {
    partition(members.iter().map(|&i| (i, &grid.cells[i])), |c| {
        line_name(varies, by, c)
    })
    .into_iter()
    .map(|(name, cells)| {
        let done = cells
            .iter()
            .filter_map(|&i| results[i].as_ref().ok().map(|r| (&grid.cells[i], r)))
            .collect();
        (name, done)
    })
    .collect()
}

/// One figure's cells: its file-name group, its title's words and its lines.
struct FigureCells<'a> {
    group: String,
    words: String,
    members: Vec<usize>,
    lines: Vec<(String, Vec<(&'a Cell, &'a CellResult)>)>,
}

/// The figures of one kind: the kept cells grouped by what the figure holds fixed.
fn figure_cells<'a>(
    grid: &'a Grid,
    results: &'a [CellOutcome],
    varies: &Varies,
    by: Lines,
    x: Axis,
    keep: impl Fn(&Cell) -> bool,
) -> Vec<FigureCells<'a>> {
    let kept = grid.cells.iter().enumerate().filter(|(_, c)| keep(c));
    partition(kept, |c| fixed(varies, by, c, x).join(" "))
        .into_iter()
        .map(|(group, members)| FigureCells {
            words: fixed(varies, by, &grid.cells[members[0]], x).join(", "),
            lines: lines(grid, results, varies, by, &members),
            group,
            members,
        })
        .collect()
}

/// The rate above which the static model's cycle no longer fits its period (1 / its
/// cycle, which does not depend on the rate), from a line's first cell that has one.
fn predicted_limit_hz(cells: &[(&Cell, &CellResult)]) -> Option<f64> {
    cells
        .iter()
        .find_map(|(c, _)| c.predicted_cycle_s)
        .filter(|s| *s > 0.0)
        .map(|s| 1.0 / s)
}

/// Points (x, y) of a line, sorted by x.
fn points<'a>(
    cells: &[(&'a Cell, &'a CellResult)],
    keep: impl Fn(&CellResult) -> bool,
    x: impl Fn(&Cell) -> f64,
    y: impl Fn(&Cell, &CellResult) -> f64,
) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = cells
        .iter()
        .filter(|(_, r)| keep(r))
        .map(|(c, r)| (x(c), y(c, r)))
        .collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    p
}

fn completed(r: &CellResult) -> bool {
    r.summary.outcome == Outcome::Completed
}

/// The requested rate of the grid nearest to the paper's, on a log scale.
fn reference_rate(grid: &Grid) -> f64 {
    grid.cells
        .iter()
        .map(|c| c.network.rate_hz)
        .min_by(|a, b| {
            let d = |r: f64| (r / PAPER_RATE_HZ).ln().abs();
            d(*a).total_cmp(&d(*b))
        })
        .unwrap_or(PAPER_RATE_HZ)
}

/// Write the network figures of `grid` into `dir`; returns the files.
pub(crate) fn figures(
    grid: &Grid,
    results: &[CellOutcome],
    varies: &Varies,
    dir: &Path,
) -> Result<Vec<PathBuf>, FileError> {
    let mut written = Vec::new();
    // Every network figure has a log x axis and is named by its kind and group.
    let mut draw = |kind: &str,
                    group: &str,
                    title: String,
                    x_label: &str,
                    panels: &[Panel],
                    marks: &[(usize, f64)]| {
        let path = dir.join(file_name(kind, group));
        plot::network(&path, &title, x_label, Scale::Log, panels, marks)?;
        written.push(path);
        Ok::<(), FileError>(())
    };
    let link0 = &grid.joint_names[grid.link0];
    let link1 = &grid.joint_names[grid.link1];
    let by = Lines::of(grid, varies);
    if varies.rate {
        for figure in figure_cells(grid, results, varies, by, Axis::Rate, |_| true) {
            let FigureCells {
                group,
                words,
                members,
                lines,
            } = figure;
            let rate = |c: &Cell| c.network.rate_hz;
            let marks: Vec<(usize, f64)> = lines
                .iter()
                .enumerate()
                .filter_map(|(i, (_, cells))| predicted_limit_hz(cells).map(|f| (i, f)))
                .collect();
            let settled = |j: usize| -> Series {
                lines
                    .iter()
                    .map(|(name, cells)| {
                        let y = |_: &Cell, r: &CellResult| r.settled_rms[j];
                        (name.clone(), points(cells, completed, rate, y))
                    })
                    .collect()
            };
            let panels = [
                Panel {
                    y_label: format!("link 0 ({link0}) settled RMS (rad)"),
                    scale: Scale::Log,
                    series: settled(grid.link0),
                },
                Panel {
                    y_label: format!("link 1 ({link1}) settled RMS (rad)"),
                    scale: Scale::Log,
                    series: settled(grid.link1),
                },
            ];
            draw(
                "rate-error",
                &group,
                format!("Tracking against the control rate: {words}"),
                "requested control rate (Hz)",
                &panels,
                &marks,
            )?;
            let mut achieved: Series = lines
                .iter()
                .map(|(name, cells)| {
                    let y = |_: &Cell, r: &CellResult| r.summary.achieved_rate_hz;
                    (name.clone(), points(cells, |_| true, rate, y))
                })
                .collect();
            let requested: Vec<(f64, f64)> = {
                let mut r: Vec<f64> = members.iter().map(|&i| rate(&grid.cells[i])).collect();
                r.sort_by(f64::total_cmp);
                r.dedup();
                r.into_iter().map(|x| (x, x)).collect()
            };
            achieved.push(("as requested".into(), requested));
            draw(
                "achieved-rate",
                &group,
                format!("Achieved against requested rate: {words}"),
                "requested control rate (Hz)",
                &[Panel {
                    y_label: "commands applied per second and joint (Hz)".into(),
                    scale: Scale::Log,
                    series: achieved,
                }],
                &marks,
            )?;
        }
    }
    let at_rate = reference_rate(grid);
    let at_reference = |c: &Cell| c.network.rate_hz == at_rate;
    if varies.link {
        for figure in figure_cells(grid, results, varies, by, Axis::Link, at_reference) {
            let FigureCells {
                group,
                words,
                lines,
                ..
            } = figure;
            let mbps = |c: &Cell| c.network.link_mbps;
            type Pick = fn(&Behaviour) -> Option<(f64, f64)>;
            let panel = |what: &str, pick: Pick, p99: bool| Panel {
                y_label: format!("{what} {} (s)", if p99 { "p99" } else { "p50" }),
                scale: Scale::Log,
                series: lines
                    .iter()
                    .map(|(name, cells)| {
                        let y = |c: &Cell, r: &CellResult| {
                            pick(&Behaviour::of(c, &r.summary))
                                .map_or(f64::NAN, |(p50, p99_)| if p99 { p99_ } else { p50 })
                        };
                        (name.clone(), points(cells, |_| true, mbps, y))
                    })
                    .collect(),
            };
            let state: Pick = |b| b.state;
            let command: Pick = |b| b.command;
            let panels = [
                panel("slowest state", state, false),
                panel("slowest state", state, true),
                panel("slowest command", command, false),
                panel("slowest command", command, true),
            ];
            draw(
                "latency",
                &group,
                format!("Emulated latency against link speed: {words}"),
                "link speed (Mbit/s)",
                &panels,
                &[],
            )?;
        }
    }
    if varies.topology {
        // Every topology in one figure, at the reference rate: tracking and the largest
        // sample-to-application delay against link speed, where topologies part. Linear
        // axes: the networks differ by percents, which a decade-wide log axis hides.
        // One line per topology, unless topology x protocol is few enough lines.
        let by = if by.topology { by } else { Lines::TOPOLOGIES };
        for figure in figure_cells(grid, results, varies, by, Axis::Link, at_reference) {
            let FigureCells {
                group,
                words,
                lines,
                ..
            } = figure;
            let mbps = |c: &Cell| c.network.link_mbps;
            let series = |y: &dyn Fn(&Cell, &CellResult) -> f64| -> Series {
                lines
                    .iter()
                    .map(|(name, cells)| (name.clone(), points(cells, completed, mbps, y)))
                    .collect()
            };
            let panels = [
                Panel {
                    y_label: format!("link 0 ({link0}) settled RMS (rad)"),
                    scale: Scale::Linear,
                    series: series(&|_, r| r.settled_rms[grid.link0]),
                },
                Panel {
                    y_label: format!("link 1 ({link1}) settled RMS (rad)"),
                    scale: Scale::Linear,
                    series: series(&|_, r| r.settled_rms[grid.link1]),
                },
                Panel {
                    y_label: "largest sample to command (s)".into(),
                    scale: Scale::Linear,
                    series: series(&|c, r| Behaviour::of(c, &r.summary).apply_max_s),
                },
            ];
            draw(
                "topologies",
                &group,
                format!("The networks side by side: {words}"),
                "link speed (Mbit/s)",
                &panels,
                &[],
            )?;
        }
    }
    Ok(written)
}
