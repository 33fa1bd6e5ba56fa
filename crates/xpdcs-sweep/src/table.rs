//! The sweep's tables: a CSV for tools and a Markdown table for people. Neither holds a
//! wall time, so equal sweeps write equal bytes.

use std::fmt::Write as _;

use crate::grid::Grid;
use crate::runner::CellOutcome;

/// One row per cell: its coordinates (the network's among them), then per joint L2 (eq. 11
/// as printed), RMS, max |e| and the RMS of the run's second half, then the network's
/// behaviour: the static model's slack and cycle (from the sample to its last activity; the
/// cycle fits its period if it is no longer), the achieved rate, the emulated latency of the
/// slowest state and command channel, the largest sample-to-application delay, late
/// commands, unused samples, the controller's CPU use, the trajectory fingerprint, and the
/// cell's outcome (`completed`, `safe-stop`, `deadlock`, or without numbers `diverged`,
/// `interrupted`, `failed`) with its message.
pub fn csv(grid: &Grid, results: &[CellOutcome]) -> String {
    let swept: Vec<&str> = grid
        .cells
        .first()
        .map(|c| {
            c.network
                .swept_cpus
                .iter()
                .map(|(n, _)| n.as_str())
                .collect()
        })
        .unwrap_or_default();
    let mut s = String::from(
        "cell,law,omega,topology,variant,rate_hz,link_mbps,channel,depth,exchange,controller_cpu",
    );
    for node in &swept {
        let _ = write!(s, ",{node}_cpu");
    }
    s.push_str(",duration_s");
    for j in &grid.joint_names {
        let _ = write!(s, ",{j}_l2_paper,{j}_rms,{j}_max_abs,{j}_rms_settled");
    }
    s.push_str(",predicted_slack_s,predicted_cycle_s,achieved_rate_hz,state_p50_s,state_p99_s,command_p50_s,command_p99_s,apply_max_s,late_commands,unused_samples,controller_cpu_busy,trajectory_fnv1a,outcome,message\n");
    let numbers = 4 * grid.joint_names.len() + 12;
    for (i, (cell, result)) in grid.cells.iter().zip(results).enumerate() {
        let n = &cell.network;
        let _ = write!(
            s,
            "{i},{},{},{},{},{},{},{},{},{},{}",
            cell.law_name(),
            cell.omega.map_or(String::new(), |w| w.to_string()),
            field(&cell.topology),
            field(&cell.variant.clone().unwrap_or_default()),
            n.rate_hz,
            n.link_mbps,
            n.channel,
            n.depth.map_or(String::new(), |d| d.to_string()),
            n.exchange,
            n.controller_cpu,
        );
        for (_, cpu) in &n.swept_cpus {
            let _ = write!(s, ",{cpu}");
        }
        let _ = write!(s, ",{}", cell.duration_s);
        let r = match result {
            Ok(r) => r,
            Err(failure) => {
                let _ = writeln!(
                    s,
                    "{},{},{}",
                    ",".repeat(numbers),
                    failure.outcome.as_str(),
                    quoted(&failure.message)
                );
                continue;
            }
        };
        for (j, settled) in r.summary.joints.iter().zip(&r.settled_rms) {
            let _ = write!(
                s,
                ",{:e},{:e},{:e},{:e}",
                j.l2_paper, j.rms, j.max_abs, settled
            );
        }
        let b = Behaviour::of(cell, &r.summary);
        let optional = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
        // The static model has no slack for a cycle that deadlocks: an empty field.
        let _ = writeln!(
            s,
            ",{},{},{:e},{},{},{},{},{:e},{},{},{:e},{},{},",
            optional(r.summary.slack_s),
            optional(cell.predicted_cycle_s),
            r.summary.achieved_rate_hz,
            optional(b.state.map(|c| c.0)),
            optional(b.state.map(|c| c.1)),
            optional(b.command.map(|c| c.0)),
            optional(b.command.map(|c| c.1)),
            b.apply_max_s,
            r.summary.late_commands,
            r.summary.unused_samples,
            b.controller_cpu_busy,
            r.summary.trajectory_fnv1a,
            r.summary.outcome.as_str()
        );
    }
    s
}

/// What a cell's network did, from its summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Behaviour {
    /// Emulated (p50, p99) latency of the state channel with the largest p99, s.
    pub state: Option<(f64, f64)>,
    /// The same for the command (torque) channels.
    pub command: Option<(f64, f64)>,
    /// The largest delay from a sample to its command's application, any joint, s.
    pub apply_max_s: f64,
    /// The fraction of virtual time the controller's CPU was busy.
    pub controller_cpu_busy: f64,
}

impl Behaviour {
    pub fn of(cell: &crate::Cell, summary: &xpdcs_runtime::Summary) -> Behaviour {
        // Channel names are `Channel::label`'s: "state<j>", "torque<j>".
        let slowest = |prefix: &str| {
            summary
                .channels
                .iter()
                .filter(|c| c.channel.starts_with(prefix) && c.messages > 0)
                .map(|c| (c.emulated_p50_s, c.emulated_p99_s))
                .reduce(|a, b| if b.1 > a.1 { b } else { a })
        };
        let t = &cell.bound.topology;
        let controller = &t.nodes[t.controller()].name;
        Behaviour {
            state: slowest("state"),
            command: slowest("torque"),
            apply_max_s: summary
                .joints
                .iter()
                .map(|j| j.apply_delay_max_s)
                .fold(0.0, f64::max),
            controller_cpu_busy: summary
                .nodes
                .iter()
                .find(|n| &n.name == controller)
                .map_or(0.0, |n| n.cpu_busy),
        }
    }
}

/// A name as a CSV field: as it is, or quoted if it holds a comma, a quote or a line break.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        quoted(text)
    } else {
        text.to_string()
    }
}

/// A CSV field in quotes, its quotes doubled (RFC 4180); line breaks become spaces.
fn quoted(text: &str) -> String {
    format!(
        "\"{}\"",
        text.replace('"', "\"\"").replace(['\n', '\r'], " ")
    )
}

/// The same cells as a Markdown table, the paper's link 0 and link 1 first.
pub fn markdown(grid: &Grid, results: &[CellOutcome]) -> String {
    let first = [grid.link0, grid.link1];
    let mut order: Vec<usize> = first.to_vec();
    order.dedup();
    order.extend((0..grid.joint_names.len()).filter(|j| !first.contains(j)));
    let paper = |j: usize| {
        if j == grid.link0 {
            " (link 0)"
        } else if j == grid.link1 {
            " (link 1)"
        } else {
            ""
        }
    };
    let mut s = format!(
        "Tracking error per cell of `{}`, in rad: L2 is eq. 11 as printed, (1/t)(integral e^2 dt)^(1/2); RMS and max |e| over the whole run; settled is the RMS of its second half.\n\n| law | omega (rad/s) | topology | network | variant | t (s) |",
        grid.source.display()
    );
    for &j in &order {
        let _ = write!(
            s,
            " {}{} L2 | RMS | max | settled |",
            grid.joint_names[j],
            paper(j)
        );
    }
    s.push_str(" late | rate (Hz) | outcome |\n|---|---|---|---|---|---|");
    s.push_str(&"---|---|---|---|".repeat(order.len()));
    s.push_str("---|---|---|\n");
    for (cell, result) in grid.cells.iter().zip(results) {
        let network = cell.edit.label();
        let _ = write!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            cell.law_name(),
            cell.omega.map_or("-".into(), |w| w.to_string()),
            cell.topology,
            if network.is_empty() { "-" } else { &network },
            cell.variant.clone().unwrap_or("-".into()),
            cell.duration_s
        );
        match result {
            Ok(r) => {
                for &j in &order {
                    let e = &r.summary.joints[j];
                    let _ = write!(
                        s,
                        " {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
                        e.l2_paper, e.rms, e.max_abs, r.settled_rms[j]
                    );
                }
                let _ = writeln!(
                    s,
                    " {} | {} | {} |",
                    r.summary.late_commands,
                    r.summary.achieved_rate_hz,
                    r.summary.outcome.as_str()
                );
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    " {}: {} |",
                    e.outcome.as_str(),
                    e.message.replace('|', "/")
                );
            }
        }
    }
    s
}
