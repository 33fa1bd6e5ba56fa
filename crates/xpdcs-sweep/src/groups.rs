//! Which dimensions a grid varies, and the groups of cells one figure compares.

use crate::grid::{Cell, Grid};

/// Which dimensions of the grid take more than one value: found once, so that naming a
/// cell's group is constant time (a scan per cell made the write-up cubic in cells).
pub(crate) struct Varies {
    pub topology: bool,
    pub duration: bool,
    pub omega: bool,
    pub rate: bool,
    pub link: bool,
    pub channel: bool,
    pub exchange: bool,
    pub cpus: bool,
}

impl Varies {
    pub(crate) fn of(grid: &Grid) -> Varies {
        let differs = |f: &dyn Fn(&Cell) -> u64| {
            let first = grid.cells.first().map(f);
            grid.cells.iter().any(|c| Some(f(c)) != first)
        };
        let first_topology = grid.cells.first().map(|c| &c.topology);
        Varies {
            topology: grid
                .cells
                .iter()
                .any(|c| Some(&c.topology) != first_topology),
            duration: differs(&|c| c.duration_s.to_bits()),
            omega: differs(&|c| c.omega.map_or(u64::MAX, f64::to_bits)),
            rate: differs(&|c| c.network.rate_hz.to_bits()),
            link: differs(&|c| c.network.link_mbps.to_bits()),
            channel: grid
                .cells
                .iter()
                .any(|c| c.network.channel_label() != grid.cells[0].network.channel_label()),
            exchange: grid
                .cells
                .iter()
                .any(|c| c.network.exchange != grid.cells[0].network.exchange),
            cpus: grid.cells.iter().any(|c| {
                c.network.swept_cpus != grid.cells[0].network.swept_cpus
                    || c.network.controller_cpu != grid.cells[0].network.controller_cpu
            }),
        }
    }

    /// Whether the grid varies a network coordinate (a topology's key, not the topology).
    pub(crate) fn network(&self) -> bool {
        self.rate || self.link || self.channel || self.exchange || self.cpus
    }

    /// The network coordinates the grid varies, as words: "400 Hz", "5 Mbit/s",
    /// "buffered-4", "seq", "ctrl on modern". `with` picks which to name.
    pub(crate) fn network_parts(&self, cell: &Cell, with: Dims) -> Vec<String> {
        let n = &cell.network;
        let mut parts = Vec::new();
        if with.rate && self.rate {
            parts.push(format!("{} Hz", n.rate_hz));
        }
        if with.link && self.link {
            parts.push(format!("{} Mbit/s", n.link_mbps));
        }
        if with.protocol && self.channel {
            parts.push(n.channel_label());
        }
        if with.protocol && self.exchange {
            parts.push(n.exchange.to_string());
        }
        if with.cpus && self.cpus {
            if n.swept_cpus.is_empty() {
                parts.push(format!("controller on {}", n.controller_cpu));
            }
            for (node, cpu) in &n.swept_cpus {
                parts.push(format!("{node} on {cpu}"));
            }
        }
        parts
    }

    /// What distinguishes a cell from the others besides its law, naming only the
    /// dimensions the grid varies ("" when it varies only the law).
    pub(crate) fn group_name(&self, cell: &Cell, with_omega: bool) -> String {
        let mut parts = Vec::new();
        if self.topology {
            parts.push(cell.topology.clone());
        }
        parts.extend(self.network_parts(cell, Dims::ALL));
        if let Some(v) = &cell.variant {
            parts.push(v.clone());
        }
        if self.duration {
            parts.push(format!("{}s", cell.duration_s));
        }
        if with_omega && self.omega {
            parts.push(format!("omega{}", cell.omega.unwrap_or_default()));
        }
        parts.join(" ")
    }

    /// The same in words, for a figure's title: ", paper drives, omega = 8 rad/s".
    pub(crate) fn group_title(&self, cell: &Cell, with_omega: bool) -> String {
        let mut parts = Vec::new();
        if self.topology {
            parts.push(format!("{} network", cell.topology));
        }
        parts.extend(self.network_parts(cell, Dims::ALL));
        if let Some(v) = &cell.variant {
            parts.push(v.clone());
        }
        if self.duration {
            parts.push(format!("{} s", cell.duration_s));
        }
        if with_omega && self.omega {
            parts.push(format!("ω = {} rad/s", cell.omega.unwrap_or_default()));
        }
        parts.iter().map(|p| format!(", {p}")).collect()
    }
}

/// Which network dimensions a name or a grouping includes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dims {
    pub rate: bool,
    pub link: bool,
    pub protocol: bool,
    pub cpus: bool,
}

impl Dims {
    pub(crate) const ALL: Dims = Dims {
        rate: true,
        link: true,
        protocol: true,
        cpus: true,
    };
}

/// The cells of each group, groups in order of first appearance.
pub(crate) fn groups(
    grid: &Grid,
    varies: &Varies,
    with_omega: bool,
    keep: impl Fn(&Cell) -> bool,
) -> Vec<(String, Vec<usize>)> {
    let mut index: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, cell) in grid.cells.iter().enumerate().filter(|(_, c)| keep(c)) {
        let name = varies.group_name(cell, with_omega);
        let slot = *index.entry(name.clone()).or_insert_with(|| {
            out.push((name, Vec::new()));
            out.len() - 1
        });
        out[slot].1.push(i);
    }
    out
}

pub(crate) fn file_name(prefix: &str, group: &str) -> String {
    if group.is_empty() {
        format!("{prefix}.svg")
    } else {
        format!("{prefix}-{}.svg", slug(group))
    }
}

/// A file-name part: letters, digits and dots; apostrophes go ("paper's" is "papers"); any
/// other run of characters becomes one '-'.
pub fn slug(text: &str) -> String {
    let mut out = String::new();
    for c in text.chars().filter(|c| !matches!(c, '\'' | '\u{2019}')) {
        if c.is_ascii_alphanumeric() || c == '.' {
            out.push(c);
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    out.trim_matches('-').to_string()
}
